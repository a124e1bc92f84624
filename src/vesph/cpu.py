"""CPU backend: numba-parallel loops over particles that call the physics of :mod:`vesph.physics`.

Loops, not physics, live here. One time step evaluates the rates in these passes (sync points
between them), see :meth:`vesph.simulation.Simulation.compute_rates`:

1. ``fluid_pressure``      p_i = EOS(rho_i) for fluid particles.
2. ``gradient_pass``       fluid rows: velocity gradient L (eq. 11) and d rho/dt (eq. 9);
                           wall-on rows: Shepard p and tau (eq. 16) and, optionally, L (SPEC section 4).
3. ``copy_wall_out``       wall-out particles take p, tau (and L) of their linked wall-on particle.
4. ``stress_pass``         every particle: s = sigma / rho^2 (eq. 3) and R (eq. 14).
5. ``momentum_pass_half``  fluid rows: dv/dt (eq. 15) and d tau/dt (eq. 12), each fluid-fluid pair
                           once (``momentum_pass``: the same from the full list, both sides).

Precision: the passes take arrays and float scalars of one type (numerics.precision); their
constants and accumulators are ``like(h, ...)`` of that type, so float32 runs add in float32 as
the GPU does, and float64 runs are unchanged bit for bit. The diagnostics add in float64.

With ``wall.boundary = "fang2006"`` passes 2 and 3 do no wall work; instead ``fang_wall_pass``
(after pass 1) gives every wall particle the Shepard p, tau and the no-slip velocity (and, optionally,
L) at its mirror point in the fluid (SPEC section 5).
"""

import numba as nb
import numpy as np

from .physics import (add9, artificial_stress, artificial_stress_factor, artificial_viscosity_pair,
                      continuity_pair, corrected_gradient, density_diffusion_pair, eos_pressure,
                      kernel_dwdr, kernel_gradient, kernel_w, like, minimum_image, mirror_gradient,
                      mirror_point, momentum_pair, no_slip_gradient, no_slip_velocity, pair_stress, ptt_stress_rate,
                      separation, separation_to, shepard_weight, total_stress, wall_shepard_pressure,
                      velocity_gradient_pair)


# Below this det M a particle has too few neighbours for the gradient correction (M = I in a full kernel).
CORRECTION_DET_MIN = 0.05


@nb.njit(parallel=True, cache=True)
def fluid_pressure(n_fluid, rho, rho0, c, clip_negative, p):
    """p[:n_fluid] = EOS(rho), Pa; with clip_negative, max(EOS(rho), 0) (numerics.negative_pressure)."""
    for i in nb.prange(n_fluid):
        p[i] = eos_pressure(rho[i], rho0, c)
        if clip_negative and p[i] < 0.0:
            p[i] = 0.0


@nb.njit(cache=True)
def _wall_gradient_term(dx, dy, dz, r, h, vol, vx, vy, vz, correct, lsum, msum):
    """lsum (eq. 11) and msum (correction matrix) of a wall-on row, whose own v is 0, with the
    term of a neighbour at x_ij = (dx, dy, dz), |x_ij| = r, of volume vol and velocity v added."""
    gx, gy, gz = kernel_gradient(dx, dy, dz, r, h)
    lsum = add9(lsum, velocity_gradient_pair(vol, vx, vy, vz, gx, gy, gz))
    if correct:
        msum = add9(msum, velocity_gradient_pair(vol, -dx, -dy, -dz, gx, gy, gz))
    return lsum, msum


@nb.njit(cache=True)
def _gradient_row(i, n_fluid, start, nbr, x, period, v, rho, p, tau, mass, h, c, delta, wall_gradient,
                  wall_compression, rho0, rho_wall_static, wstart, wnbr, shepard_tau, correct, L,
                  drho):
    """One row of :func:`gradient_pass`."""
    z = like(h, 0.0)
    support = like(h, 2.0) * h
    lsum = (z, z, z, z, z, z, z, z, z)   # sum of eq. 11 terms
    msum = lsum                          # correction matrix M
    if i < n_fluid:
        d = z
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            dx, dy, dz, r = separation(x, i, j, period)
            if r >= support:   # a pair of the Verlet skin, outside the support
                continue
            gx, gy, gz = kernel_gradient(dx, dy, dz, r, h)
            vx = v[i, 0] - v[j, 0]
            vy = v[i, 1] - v[j, 1]
            vz = v[i, 2] - v[j, 2]
            d += continuity_pair(mass, vx, vy, vz, gx, gy, gz)
            if delta > 0.0 and j < n_fluid:
                d += density_diffusion_pair(delta, h, c, rho[i], rho[j], mass / rho[j], r,
                                            kernel_dwdr(r, h))
            vol = mass / rho[j]
            lsum = add9(lsum, velocity_gradient_pair(vol, -vx, -vy, -vz, gx, gy, gz))
            if correct:
                msum = add9(msum, velocity_gradient_pair(vol, -dx, -dy, -dz, gx, gy, gz))
        drho[i] = d
    else:
        # wall-on row: neighbours are fluid only (see neighbours.py)
        wsum = z
        ps = z
        rho_sum = rho_wall_static[i]
        t0 = t1 = t2 = t3 = t4 = t5 = z
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            dx, dy, dz, r = separation(x, i, j, period)
            if r >= support:
                continue
            wk = kernel_w(r, h)
            w = shepard_weight(mass, rho[j], wk)
            rho_sum += mass * wk
            wsum += w
            ps += w * p[j]
            if shepard_tau:
                t0 += w * tau[j, 0]; t1 += w * tau[j, 1]; t2 += w * tau[j, 2]
                t3 += w * tau[j, 3]; t4 += w * tau[j, 4]; t5 += w * tau[j, 5]
            if wall_gradient:
                lsum, msum = _wall_gradient_term(dx, dy, dz, r, h, mass / rho[j], v[j, 0], v[j, 1],
                                                 v[j, 2], correct, lsum, msum)
        if wall_gradient:
            # the wall's own particles within 2h, whose wall-out members move with the mirror
            # velocity (numerics.wall_velocity = "mirror"; an empty list otherwise), so that the
            # correction matrix has a full support
            row = i - n_fluid
            for k in range(wstart[row], wstart[row + 1]):
                j = wnbr[k]
                dx, dy, dz, r = separation(x, i, j, period)
                if r >= support:
                    continue
                lsum, msum = _wall_gradient_term(dx, dy, dz, r, h, mass / rho[j], v[j, 0], v[j, 1],
                                                 v[j, 2], correct, lsum, msum)
        if wsum > 0.0:
            inv = like(h, 1.0) / wsum
            p[i] = wall_shepard_pressure(ps, inv, rho_sum, rho0, c, wall_compression)
            if shepard_tau:
                tau[i, 0] = t0 * inv; tau[i, 1] = t1 * inv; tau[i, 2] = t2 * inv
                tau[i, 3] = t3 * inv; tau[i, 4] = t4 * inv; tau[i, 5] = t5 * inv
        else:
            p[i] = 0.0
            if shepard_tau:
                for a in range(6):
                    tau[i, a] = 0.0
    if correct:
        lsum = corrected_gradient(lsum[0], lsum[1], lsum[2], lsum[3], lsum[4], lsum[5], lsum[6],
                                  lsum[7], lsum[8], msum[0], msum[1], msum[2], msum[3], msum[4],
                                  msum[5], msum[6], msum[7], msum[8], CORRECTION_DET_MIN)
    for a in range(9):
        L[i, a] = lsum[a]


@nb.njit(parallel=True, cache=True)
def gradient_pass(n_fluid, n_rows, start, nbr, x, period, v, rho, p, tau, mass, h, c, delta,
                  wall_gradient, wall_compression, rho0, rho_wall_static, wstart, wnbr, shepard_tau,
                  correct, L, drho):
    """Velocity gradient and continuity for fluid rows; Shepard p, tau (and L) for wall-on rows.

    L: (N, 9) 1/s, drho: (N,) kg/m^3/s, written for rows; p (Pa) and tau (N, 6) Pa written for wall-on rows.
    wall_compression: a wall-on particle's pressure is at least the EOS pressure of its summation
    density (rho_wall_static, the wall's own part, plus the fluid's), see numerics.wall_pressure.
    wstart, wnbr: wall particles whose terms the wall-on rows' L adds after its fluid neighbours'
    (row k = wall-on particle n_fluid + k; numerics.wall_velocity = "mirror": those within 2h,
    else an empty list). shepard_tau False: the wall-on tau is state of its own
    (numerics.wall_polymer_stress = "constitutive") and is left alone.
    correct: apply the kernel gradient correction to L (numerics.gradient_correction).
    """
    # fluid rows and wall-on rows in separate loops: each is split evenly between the threads
    # (one loop over both gave one thread all the fluid and the other the mostly idle wall)
    for i in nb.prange(n_fluid):
        _gradient_row(i, n_fluid, start, nbr, x, period, v, rho, p, tau, mass, h, c, delta, wall_gradient,
                      wall_compression, rho0, rho_wall_static, wstart, wnbr, shepard_tau, correct, L,
                      drho)
    for i in nb.prange(n_fluid, n_rows):
        _gradient_row(i, n_fluid, start, nbr, x, period, v, rho, p, tau, mass, h, c, delta, wall_gradient,
                      wall_compression, rho0, rho_wall_static, wstart, wnbr, shepard_tau, correct, L,
                      drho)


GRADIENT_COLUMNS = 19     # gradient_pass_half's scratch: L (9), M (9), d rho/dt (1) of a row


@nb.njit(parallel=True, cache=True)
def gradient_pass_half(n_fluid, n_rows, start, nbr, hstart, hnbr, bounds, band_off, band_end, buf, x,
                       period, v, rho, p, tau, mass, h, c, delta, wall_gradient, wall_compression,
                       rho0, rho_wall_static, wstart, wnbr, shepard_tau, correct, L, drho):
    """:func:`gradient_pass` with each fluid-fluid pair evaluated once: the same L, drho (and the
    wall rows' p, tau, L) up to round-off (the order of the sums).

    hstart .. band_end: :func:`vesph.neighbours.half_pair_list` as in :func:`momentum_pass_half`;
    buf: (n, GRADIENT_COLUMNS) scratch. For the pair (i, j), j > i, both fluid, with x_ij, v_ij
    and g = grad_i W_ij = -grad_j W_ji:
      continuity (eq. 9)   m v_ij . g for both i and j (v_ji . grad_j W_ji = v_ij . g);
      diffusion            density_diffusion_pair with (rho_i, rho_j, V_j) for i, (rho_j, rho_i, V_i) for j;
      L (eq. 11), M        V_j (v_j - v_i) x g for i and V_i (v_i - v_j) x (-g) = V_i (v_j - v_i) x g
                           for j (and x in place of v for M), i.e. velocity_gradient_pair with V_i.
    Wall neighbours (j >= n_fluid) add to the fluid row only, as in gradient_pass; wall-on rows
    are the unchanged rows of gradient_pass (full list). The correction M^-1 is applied to each
    row's total after the reduction.
    """
    z = like(h, 0.0)
    support = like(h, 2.0) * h
    n_chunks = bounds.shape[0] - 1
    for ch in nb.prange(n_chunks):
        off = band_off[ch] - bounds[ch]          # buf row of particle i: off + i
        for q in range(band_off[ch], band_off[ch + 1]):
            for a in range(GRADIENT_COLUMNS):
                buf[q, a] = z
        for i in range(bounds[ch], bounds[ch + 1]):
            lsum = (z, z, z, z, z, z, z, z, z)
            msum = lsum
            d = z
            vol_i = mass / rho[i]
            for k in range(hstart[i], hstart[i + 1]):
                j = hnbr[k]
                dx, dy, dz, r = separation(x, i, j, period)
                if r >= support:
                    continue
                gx, gy, gz = kernel_gradient(dx, dy, dz, r, h)
                vx = v[i, 0] - v[j, 0]
                vy = v[i, 1] - v[j, 1]
                vz = v[i, 2] - v[j, 2]
                dc = continuity_pair(mass, vx, vy, vz, gx, gy, gz)
                d += dc
                vol = mass / rho[j]
                fluid_j = j < n_fluid
                dwdr = z
                if delta > 0.0 and fluid_j:
                    dwdr = kernel_dwdr(r, h)
                    d += density_diffusion_pair(delta, h, c, rho[i], rho[j], vol, r, dwdr)
                lsum = add9(lsum, velocity_gradient_pair(vol, -vx, -vy, -vz, gx, gy, gz))
                if correct:
                    msum = add9(msum, velocity_gradient_pair(vol, -dx, -dy, -dz, gx, gy, gz))
                if fluid_j:
                    q = off + j
                    dj = dc
                    if delta > 0.0:
                        dj += density_diffusion_pair(delta, h, c, rho[j], rho[i], vol_i, r, dwdr)
                    buf[q, 18] += dj
                    lj = velocity_gradient_pair(vol_i, -vx, -vy, -vz, gx, gy, gz)
                    for a in range(9):
                        buf[q, a] += lj[a]
                    if correct:
                        mj = velocity_gradient_pair(vol_i, -dx, -dy, -dz, gx, gy, gz)
                        for a in range(9):
                            buf[q, 9 + a] += mj[a]
            q = off + i
            for a in range(9):
                buf[q, a] += lsum[a]
                buf[q, 9 + a] += msum[a]
            buf[q, 18] += d
    for i in nb.prange(n_fluid, n_rows):
        _gradient_row(i, n_fluid, start, nbr, x, period, v, rho, p, tau, mass, h, c, delta, wall_gradient,
                      wall_compression, rho0, rho_wall_static, wstart, wnbr, shepard_tau, correct, L,
                      drho)
    for i in nb.prange(n_fluid):
        lsum = (z, z, z, z, z, z, z, z, z)
        msum = lsum
        d = z
        for ch in range(n_chunks):
            if bounds[ch] > i:
                break
            if i < band_end[ch]:
                q = band_off[ch] - bounds[ch] + i
                lsum = add9(lsum, (buf[q, 0], buf[q, 1], buf[q, 2], buf[q, 3], buf[q, 4], buf[q, 5],
                                   buf[q, 6], buf[q, 7], buf[q, 8]))
                msum = add9(msum, (buf[q, 9], buf[q, 10], buf[q, 11], buf[q, 12], buf[q, 13],
                                   buf[q, 14], buf[q, 15], buf[q, 16], buf[q, 17]))
                d += buf[q, 18]
        if correct:
            lsum = corrected_gradient(lsum[0], lsum[1], lsum[2], lsum[3], lsum[4], lsum[5], lsum[6],
                                      lsum[7], lsum[8], msum[0], msum[1], msum[2], msum[3], msum[4],
                                      msum[5], msum[6], msum[7], msum[8], CORRECTION_DET_MIN)
        for a in range(9):
            L[i, a] = lsum[a]
        drho[i] = d


@nb.njit(parallel=True, cache=True)
def copy_wall_out(first_out, link, p, tau, L):
    """Wall-out particle first_out + k copies p, tau and L of wall-on particle link[k] (homogeneous Neumann)."""
    for k in nb.prange(link.shape[0]):
        i = first_out + k
        j = link[k]
        p[i] = p[j]
        for a in range(6):
            tau[i, a] = tau[j, a]
        for a in range(9):
            L[i, a] = L[j, a]


@nb.njit(parallel=True, cache=True)
def mirror_velocity_pass(first_out, start, nbr, points, x, period, v, rho, mass, h):
    """numerics.wall_velocity = "mirror": wall-out particle first_out + k moves with the no-slip
    image (physics.no_slip_velocity) of the fluid's Shepard velocity (eq. 16 weights) at
    points[k], its mirror point through its linked wall-on particle; 0 where no fluid is near.

    start, nbr: fluid neighbours of each point (neighbours.build_point_list); v (N, 3) m/s is
    written for the wall-out rows only. The velocity is then linear through the wall (zero on
    it), so eq. 11 near and at the wall sees a consistent field instead of a step to v = 0.
    """
    for k in nb.prange(points.shape[0]):
        i = first_out + k
        z = like(h, 0.0)
        support = like(h, 2.0) * h
        wsum = u0 = u1 = u2 = z
        for q in range(start[k], start[k + 1]):
            j = nbr[q]
            r = separation_to(points, k, x, j, period)[3]
            if r >= support:   # a pair of the Verlet skin, outside the support
                continue
            w = shepard_weight(mass, rho[j], kernel_w(r, h))
            wsum += w
            u0 += w * v[j, 0]; u1 += w * v[j, 1]; u2 += w * v[j, 2]
        vw = (z, z, z)
        if wsum > z:
            inv = like(h, 1.0) / wsum
            vw = no_slip_velocity(u0 * inv, u1 * inv, u2 * inv)
        v[i, 0] = vw[0]; v[i, 1] = vw[1]; v[i, 2] = vw[2]


@nb.njit(parallel=True, cache=True)
def mirror_points(x, first_wall, dx, out):
    """out[k] = the mirror point (physics.mirror_point) of wall particle first_wall + k; (n_wall, 3) m."""
    for k in nb.prange(out.shape[0]):
        i = first_wall + k
        m = mirror_point(x[i, 0], x[i, 1], x[i, 2], dx)
        out[k, 0] = m[0]
        out[k, 1] = m[1]
        out[k, 2] = m[2]


@nb.njit(parallel=True, cache=True)
def point_density(points, start, nbr, x, period, mass, h, out):
    """out[k] = sum over the listed particles j of points[k] of m W(|points_k - x_j|), kg/m^3."""
    for k in nb.prange(points.shape[0]):
        acc = 0.0
        for q in range(start[k], start[k + 1]):
            acc += mass * kernel_w(separation_to(points, k, x, nbr[q], period)[3], h)
        out[k] = acc


@nb.njit(cache=True)
def _fang_row(k, first_wall, start, nbr, points, x, period, v, rho, p, tau, mass, h, c, rho0,
              rho_mirror_static, compression, wall_gradient, correct, L):
    """One wall particle of :func:`fang_wall_pass`."""
    i = first_wall + k
    z = like(h, 0.0)
    support = like(h, 2.0) * h
    wsum = z
    ps = z
    rho_sum = rho_mirror_static[k]
    t0 = t1 = t2 = t3 = t4 = t5 = z
    u0 = u1 = u2 = z
    for q in range(start[k], start[k + 1]):
        j = nbr[q]
        r = separation_to(points, k, x, j, period)[3]
        if r >= support:   # a pair of the Verlet skin, outside the support
            continue
        wk = kernel_w(r, h)
        w = shepard_weight(mass, rho[j], wk)
        rho_sum += mass * wk
        wsum += w
        ps += w * p[j]
        t0 += w * tau[j, 0]; t1 += w * tau[j, 1]; t2 += w * tau[j, 2]
        t3 += w * tau[j, 3]; t4 += w * tau[j, 4]; t5 += w * tau[j, 5]
        u0 += w * v[j, 0]; u1 += w * v[j, 1]; u2 += w * v[j, 2]
    lsum = (z, z, z, z, z, z, z, z, z)
    if wsum > z:
        inv = like(h, 1.0) / wsum
        p[i] = wall_shepard_pressure(ps, inv, rho_sum, rho0, c, compression)
        tau[i, 0] = t0 * inv; tau[i, 1] = t1 * inv; tau[i, 2] = t2 * inv
        tau[i, 3] = t3 * inv; tau[i, 4] = t4 * inv; tau[i, 5] = t5 * inv
        u0 *= inv; u1 *= inv; u2 *= inv       # the fluid velocity at the mirror point
        vw = no_slip_velocity(u0, u1, u2)
        v[i, 0] = vw[0]; v[i, 1] = vw[1]; v[i, 2] = vw[2]
        if wall_gradient:
            # eq. 11 at the mirror point, then the image of that gradient at the wall particle
            msum = lsum
            for q in range(start[k], start[k + 1]):
                j = nbr[q]
                dx, dy, dz, r = separation_to(points, k, x, j, period)
                if r >= support or r == z:   # a particle on the point: grad W(0) = 0
                    continue
                gx, gy, gz = kernel_gradient(dx, dy, dz, r, h)
                vol = mass / rho[j]
                lsum = add9(lsum, velocity_gradient_pair(vol, v[j, 0] - u0, v[j, 1] - u1,
                                                         v[j, 2] - u2, gx, gy, gz))
                if correct:
                    msum = add9(msum, velocity_gradient_pair(vol, -dx, -dy, -dz, gx, gy, gz))
            if correct:
                lsum = corrected_gradient(lsum[0], lsum[1], lsum[2], lsum[3], lsum[4], lsum[5],
                                          lsum[6], lsum[7], lsum[8], msum[0], msum[1], msum[2],
                                          msum[3], msum[4], msum[5], msum[6], msum[7], msum[8],
                                          CORRECTION_DET_MIN)
            lsum = mirror_gradient(lsum[0], lsum[1], lsum[2], lsum[3], lsum[4], lsum[5], lsum[6],
                                   lsum[7], lsum[8])
    else:
        p[i] = z
        for a in range(6):
            tau[i, a] = z
        for a in range(3):
            v[i, a] = z
    for a in range(9):
        L[i, a] = lsum[a]


@nb.njit(parallel=True, cache=True)
def fang_wall_pass(first_wall, start, nbr, points, x, period, v, rho, p, tau, mass, h, c, rho0,
                   rho_mirror_static, compression, wall_gradient, correct, L):
    """The fang2006 wall (SPEC section 5): wall particle i = first_wall + k takes the Shepard
    average (eq. 16) of p (Pa) and tau (Pa) of the fluid around its mirror point points[k], and
    the no-slip velocity -v of the Shepard velocity there (m/s).

    start, nbr: fluid neighbours of each mirror point (neighbours.build_point_list). compression:
    p is at least the EOS pressure of the summation density at the mirror point (the fluid's part
    plus rho_mirror_static[k], the wall's), as numerics.wall_pressure = "shepard-compression" does
    at a wall-on particle. wall_gradient: L (N, 9) of the wall particle is the image
    (physics.mirror_gradient) of eq. 11 at the mirror point (corrected if ``correct``), else 0.
    Needs the fluid's p of this step (fluid_pressure), so it runs before gradient_pass.
    """
    for k in nb.prange(points.shape[0]):
        _fang_row(k, first_wall, start, nbr, points, x, period, v, rho, p, tau, mass, h, c, rho0,
                  rho_mirror_static, compression, wall_gradient, correct, L)


@nb.njit(parallel=True, cache=True)
def stress_pass(n, p, tau, L, rho, eta_s, b, b_shear, s, R, has_tension):
    """s = sigma / rho^2 (eq. 3) and R (eq. 14) for particles 0..n-1; both (N, 6).

    has_tension[i]: some component of R_i is non-zero (lets the momentum pass skip f_ij^n).
    """
    for i in nb.prange(n):
        sg = total_stress(p[i], tau[i, 0], tau[i, 1], tau[i, 2], tau[i, 3], tau[i, 4], tau[i, 5],
                          eta_s, L[i, 0], L[i, 1], L[i, 2], L[i, 3], L[i, 4], L[i, 5], L[i, 6],
                          L[i, 7], L[i, 8])
        ra = artificial_stress(sg[0], sg[1], sg[2], sg[3], sg[4], sg[5], rho[i], b, b_shear)
        inv_rho2 = like(eta_s, 1.0) / (rho[i] * rho[i])
        any_r = False
        for a in range(6):
            s[i, a] = sg[a] * inv_rho2
            R[i, a] = ra[a]
            any_r = any_r or ra[a] != 0.0
        has_tension[i] = any_r


@nb.njit(inline="always")
def _pair_acceleration(i, j, dx, dy, dz, r, n_fluid, v, rho, p, s, R, has_tension, mass, h, w_dx,
                       n_exp, use_art, wall_tension, alpha, c):
    """The j-term of dv_i/dt (eq. 15) for the pair at x_ij = (dx, dy, dz), r < 2h; m/s^2.

    For two fluid particles the term of j is minus that of i (A_ij, f_ij^n and Pi_ij are
    symmetric in i, j, grad_j W_ji = -grad_i W_ij, and all masses are ``mass``), which
    :func:`momentum_pass_half` uses. One function for both passes, so that they add the same terms.
    """
    z = like(h, 0.0)
    gx, gy, gz = kernel_gradient(dx, dy, dz, r, h)
    fn = z
    if use_art and (has_tension[i] or has_tension[j]):
        fn = artificial_stress_factor(kernel_w(r, h), w_dx, n_exp)
    # s holds -p/rho^2 on its diagonal; replacing p by max(p, 0) adds min(p, 0)/rho^2
    dp = z
    if not wall_tension and j >= n_fluid:
        dp = min(p[i], z) / (rho[i] * rho[i]) + min(p[j], z) / (rho[j] * rho[j])
    if alpha > 0.0:
        # -m Pi grad W is the pressure-like term of an isotropic A = -Pi I
        dp -= artificial_viscosity_pair(alpha, h, c, rho[i], rho[j], v[i, 0] - v[j, 0],
                                        v[i, 1] - v[j, 1], v[i, 2] - v[j, 2], dx, dy, dz)
    return momentum_pair(mass,
                         pair_stress(s[i, 0], s[j, 0], R[i, 0], R[j, 0], fn) + dp,
                         pair_stress(s[i, 1], s[j, 1], R[i, 1], R[j, 1], fn) + dp,
                         pair_stress(s[i, 2], s[j, 2], R[i, 2], R[j, 2], fn) + dp,
                         pair_stress(s[i, 3], s[j, 3], R[i, 3], R[j, 3], fn),
                         pair_stress(s[i, 4], s[j, 4], R[i, 4], R[j, 4], fn),
                         pair_stress(s[i, 5], s[j, 5], R[i, 5], R[j, 5], fn),
                         gx, gy, gz)


@nb.njit(inline="always")
def _stress_rate_row(i, tau, L, eta_p, lambda1, epsilon, dtau):
    """d tau_i/dt (eq. 12) into dtau[i]."""
    t = ptt_stress_rate(tau[i, 0], tau[i, 1], tau[i, 2], tau[i, 3], tau[i, 4], tau[i, 5],
                        L[i, 0], L[i, 1], L[i, 2], L[i, 3], L[i, 4], L[i, 5], L[i, 6],
                        L[i, 7], L[i, 8], eta_p, lambda1, epsilon)
    for a in range(6):
        dtau[i, a] = t[a]


@nb.njit(parallel=True, cache=True)
def momentum_pass(n_fluid, start, nbr, x, period, v, rho, p, tau, L, s, R, has_tension, mass, h, w_dx,
                  n_exp, use_art, wall_tension, alpha, c, gravity, polymer, eta_p, lambda1, epsilon,
                  dv, dtau):
    """dv/dt (eq. 15, m/s^2) and, if ``polymer``, d tau/dt (eq. 12, Pa/s) for fluid rows.

    Every listed pair of a row (the full list); :func:`momentum_pass_half` is the same sum with
    each fluid-fluid pair evaluated once. wall_tension False: in fluid-wall pairs the pressures
    enter as max(p, 0), so that a wall pushes but never pulls on the fluid (numerics.wall_tension).
    """
    support = like(h, 2.0) * h
    for i in nb.prange(n_fluid):
        ax = gravity[0]
        ay = gravity[1]
        az = gravity[2]
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            dx, dy, dz, r = separation(x, i, j, period)
            if r >= support:
                continue
            a = _pair_acceleration(i, j, dx, dy, dz, r, n_fluid, v, rho, p, s, R, has_tension, mass,
                                   h, w_dx, n_exp, use_art, wall_tension, alpha, c)
            ax += a[0]
            ay += a[1]
            az += a[2]
        dv[i, 0] = ax
        dv[i, 1] = ay
        dv[i, 2] = az
        if polymer:
            _stress_rate_row(i, tau, L, eta_p, lambda1, epsilon, dtau)


@nb.njit(parallel=True, cache=True)
def momentum_pass_half(n_fluid, hstart, hnbr, bounds, band_off, band_end, buf, x, period, v, rho, p,
                       tau, L, s, R, has_tension, mass, h, w_dx, n_exp, use_art, wall_tension, alpha,
                       c, gravity, polymer, eta_p, lambda1, epsilon, dv, dtau):
    """:func:`momentum_pass` with each fluid-fluid pair evaluated once (half the kernel and f_ij^n
    evaluations): the same dv and dtau up to round-off (the order of the sums).

    hstart, hnbr, bounds, band_off, band_end: :func:`vesph.neighbours.half_pair_list` (rows list
    their neighbours j > i: every wall neighbour, which acts on the fluid side only, and the
    fluid ones after i). The rows are split into the fixed chunks ``bounds`` (not one per thread,
    so that the sums do not depend on the thread count); chunk ch adds the terms of its pairs to
    its own band buf[band_off[ch]:band_off[ch + 1]] (rows bounds[ch] .. band_end[ch] - 1, (n, 3)
    scratch of dv's dtype): +a to row i, -a to row j (Newton's third law, no races between
    chunks). Then dv_i = g + the bands' entries of i in chunk order.
    """
    z = like(h, 0.0)
    support = like(h, 2.0) * h
    n_chunks = bounds.shape[0] - 1
    for ch in nb.prange(n_chunks):
        off = band_off[ch] - bounds[ch]          # buf row of particle i: off + i
        for q in range(band_off[ch], band_off[ch + 1]):
            buf[q, 0] = z
            buf[q, 1] = z
            buf[q, 2] = z
        for i in range(bounds[ch], bounds[ch + 1]):
            ax = z
            ay = z
            az = z
            for k in range(hstart[i], hstart[i + 1]):
                j = hnbr[k]
                dx, dy, dz, r = separation(x, i, j, period)
                if r >= support:
                    continue
                a = _pair_acceleration(i, j, dx, dy, dz, r, n_fluid, v, rho, p, s, R, has_tension,
                                       mass, h, w_dx, n_exp, use_art, wall_tension, alpha, c)
                ax += a[0]
                ay += a[1]
                az += a[2]
                if j < n_fluid:
                    buf[off + j, 0] -= a[0]
                    buf[off + j, 1] -= a[1]
                    buf[off + j, 2] -= a[2]
            buf[off + i, 0] += ax
            buf[off + i, 1] += ay
            buf[off + i, 2] += az
    for i in nb.prange(n_fluid):
        ax = gravity[0]
        ay = gravity[1]
        az = gravity[2]
        for ch in range(n_chunks):
            if bounds[ch] > i:
                break
            if i < band_end[ch]:
                q = band_off[ch] - bounds[ch] + i
                ax += buf[q, 0]
                ay += buf[q, 1]
                az += buf[q, 2]
        dv[i, 0] = ax
        dv[i, 1] = ay
        dv[i, 2] = az
        if polymer:
            _stress_rate_row(i, tau, L, eta_p, lambda1, epsilon, dtau)


@nb.njit(parallel=True, cache=True)
def kernel_sums(n_fluid, start, nbr, x, period, rho, mass, h, mass_sum, volume_sum):
    """Over i itself and its neighbours (fluid and wall): mass_sum_i = sum_j m_j W_ij (kg/m^3, the
    summation density) and volume_sum_i = sum_j (m_j / rho_j) W_ij (dimensionless, the Shepard
    normaliser). Both (n_fluid,). Used by numerics.density = "summation" and the density filter."""
    w0 = kernel_w(like(h, 0.0), h)
    for i in nb.prange(n_fluid):
        num = mass * w0
        den = shepard_weight(mass, rho[i], w0)
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            w = kernel_w(separation(x, i, j, period)[3], h)
            num += mass * w
            den += shepard_weight(mass, rho[j], w)
        mass_sum[i] = num
        volume_sum[i] = den


@nb.njit(parallel=True, cache=True)
def kick(n_fluid, half_dt, v, dv, rho, drho, kick_rho, tau, dtau, polymer):
    """Half kick of v, rho (if kick_rho: continuity density) and tau (if polymer) of the fluid."""
    for i in nb.prange(n_fluid):
        for a in range(3):
            v[i, a] += half_dt * dv[i, a]
        if kick_rho:
            rho[i] += half_dt * drho[i]
        if polymer:
            for a in range(6):
                tau[i, a] += half_dt * dtau[i, a]


@nb.njit(parallel=True, cache=True)
def wall_stress_rate(n_fluid, tau, L, normal, eta_p, lambda1, epsilon, dtau_wall):
    """numerics.wall_polymer_stress = "constitutive": d tau/dt (eq. 12, Pa/s) of wall-on particle
    n_fluid + k into dtau_wall[k] (n_wall_on, 6), from its tau and the no-slip part
    (physics.no_slip_gradient, normal[k] the unit normal into the fluid) of its L. A wall particle
    does not move, so its material derivative is the partial one. The full SPH L of the wall-on
    particle also holds d(v.n)/dn of the mirrored normal velocity, which stretched tau_nn into a
    tension that pulled fluid into the wall (measured: the drop at dx = 5e-4)."""
    for k in nb.prange(dtau_wall.shape[0]):
        i = n_fluid + k
        lw = no_slip_gradient(L[i, 0], L[i, 1], L[i, 2], L[i, 3], L[i, 4], L[i, 5], L[i, 6],
                              L[i, 7], L[i, 8], normal[k, 0], normal[k, 1], normal[k, 2])
        t = ptt_stress_rate(tau[i, 0], tau[i, 1], tau[i, 2], tau[i, 3], tau[i, 4], tau[i, 5],
                            lw[0], lw[1], lw[2], lw[3], lw[4], lw[5], lw[6], lw[7], lw[8],
                            eta_p, lambda1, epsilon)
        for a in range(6):
            dtau_wall[k, a] = t[a]


@nb.njit(parallel=True, cache=True)
def drift(n_fluid, dt, x, v):
    """x += dt v for the fluid."""
    for i in nb.prange(n_fluid):
        for a in range(3):
            x[i, a] += dt * v[i, a]


@nb.njit(parallel=True, cache=True)
def diagnostics(n_fluid, x, v, rho, rho0, mass, axis_x, axis_y):
    """History quantities over the fluid (SPEC section 7).

    Returns (xmin, xmax, ymin, ymax, rmax, zmax, n_below, vmax, kinetic energy J, max |rho/rho0-1|, n_bad)
    where n_bad counts non-finite positions, velocities or densities.
    """
    xmin = np.inf; xmax = -np.inf; ymin = np.inf; ymax = -np.inf
    rmax2 = 0.0; zmax = -np.inf; v2max = 0.0; ke = 0.0; derr = 0.0
    n_below = 0
    n_bad = 0
    for i in nb.prange(n_fluid):
        xi = x[i, 0]; yi = x[i, 1]; zi = x[i, 2]
        v2 = v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1] + v[i, 2] * v[i, 2]
        if not (np.isfinite(xi) and np.isfinite(yi) and np.isfinite(zi) and np.isfinite(v2)
                and np.isfinite(rho[i])):
            n_bad += 1
            continue
        xmin = min(xmin, xi); xmax = max(xmax, xi)
        ymin = min(ymin, yi); ymax = max(ymax, yi)
        zmax = max(zmax, zi)
        rmax2 = max(rmax2, (xi - axis_x) ** 2 + (yi - axis_y) ** 2)
        v2max = max(v2max, v2)
        ke += 0.5 * mass * v2
        derr = max(derr, abs(rho[i] / rho0 - 1.0))
        if zi < 0.0:
            n_below += 1
    return (xmin, xmax, ymin, ymax, np.sqrt(rmax2), zmax, n_below, np.sqrt(v2max), ke, derr, n_bad)


@nb.njit(parallel=True, cache=True)
def wrap_periodic(n_fluid, x, origin, period):
    """Put the fluid back into the periodic box: x_a in [origin_a, origin_a + period_a) along each
    axis with period_a > 0 (m); other axes are left alone."""
    for i in nb.prange(n_fluid):
        for a in range(3):
            if period[a] > 0.0:
                x[i, a] -= period[a] * np.floor((x[i, a] - origin[a]) / period[a])


@nb.njit(parallel=True, cache=True)
def max_displacement(n_fluid, x, x_ref, period):
    """Largest |x_i - x_ref_i| over the fluid, m (nearest image along periodic axes, see
    :func:`vesph.physics.minimum_image`: a particle wrapped across the box has not moved far)."""
    d2 = 0.0
    for i in nb.prange(n_fluid):
        dx = minimum_image(x[i, 0] - x_ref[i, 0], period[0])
        dy = minimum_image(x[i, 1] - x_ref[i, 1], period[1])
        dz = minimum_image(x[i, 2] - x_ref[i, 2], period[2])
        d2 = max(d2, dx * dx + dy * dy + dz * dz)
    return np.sqrt(d2)


@nb.njit(parallel=True, cache=True)
def static_self_density(rows, start, nbr, x, period, mass, h, out):
    """out[rows[k]] = sum over i itself and its listed neighbours of m W_ij, kg/m^3 (the wall's own
    contribution to the summation density of a wall particle; walls do not move)."""
    w0 = kernel_w(0.0, h)
    for k in nb.prange(rows.shape[0]):
        i = rows[k]
        acc = mass * w0
        for q in range(start[k], start[k + 1]):
            j = nbr[q]
            acc += mass * kernel_w(separation(x, i, j, period)[3], h)
        out[i] = acc
