"""Every per-particle and per-pair body of a time step, written once for both backends.

Each function here updates one row (one particle, or one point of a wall) and is compiled for
the CPU (inlined into the numba ``prange`` loops of :mod:`vesph.backends.cpu`) and for the GPU
(as a CUDA device function called by the kernels of :mod:`vesph.backends.cuda`) from this one
source: they are ``register_jitable`` functions, like the physics of :mod:`vesph.physics` they
call. A backend only loops over the rows and says where the arrays live.

Arguments are the named tuples of :mod:`vesph.params` (``st`` State, ``rt`` Rates, ``mat``
Material, ``ker`` Kernel, ``opt`` Options, ``geo`` Geometry, ``wl`` Walls, ``nl`` Neighbours).
Rule of speed: a row unpacks the arrays it reads from the tuples once, before its neighbour loop,
and the per-pair bodies take arrays, not tuples (taking an array out of a tuple is a new
reference, counted atomically by numba: per pair, that doubled the momentum pass).
Neighbour lists hold every particle within 2h plus a skin; pairs beyond 2h are skipped, so the
skin changes nothing but the order in which terms are added. Equation numbers are those of
Xu, Peng & Deng (2015), see docs/numerics.md.
"""

import math

from numba.extending import overload, register_jitable

from .physics import (laplacian_viscosity_pair, add9, artificial_stress, artificial_stress_factor, artificial_viscosity_pair,
                      continuity_pair, corrected_gradient, density_diffusion_pair, eos_pressure,
                      kernel_dwdr, kernel_gradient, kernel_w, like, minimum_image, mirror_gradient,
                      momentum_pair, no_slip_gradient, no_slip_velocity, pair_stress,
                      principal_artificial_stress, separation, separation_to,
                      shepard_weight, shifting_weight, surface_shift, sym3_eigenvalues,
                      total_stress, velocity_gradient_pair, wall_shepard_pressure, wetted_share, hydrostatic_density_step,
                      contact_angle_normal, contact_cos_at_height, contact_line_speed, dynamic_contact_angle,
                      contact_curvature, followed_curvature, surface_curvature,
                      surface_tension_acceleration,
                      unit_vector, pair_distance)
from .physics import (fene_cr_conformation, fene_cr_log_source, fene_cr_stress_rate,
                      fene_p_conformation, fene_p_log_source, fene_p_stress_rate,
                      giesekus_log_source, giesekus_stress_rate, log_conformation_rate,
                      ptt_exponential_stress_rate, ptt_log_source, ptt_stress_rate,
                      spectral_compose, symmetric_eigen)
from .branchless import select
from .params import MODEL_FENE_CR, MODEL_FENE_P, MODEL_GIESEKUS, MODEL_PTT_EXPONENTIAL


def pair_body(fn):
    """A per-pair body, called once per neighbour: inlined into the CPU loops (numba IR inlining:
    measured 103 -> 74 ms for the half-pair momentum pass at dx = 5e-4, one thread; the gradient
    pair bodies gain nothing from it, 83 -> 89 ms, and stay plain), a device function on the GPU
    (numba-cuda does not type IR-inlined overloads). One source for both. Only for bodies that
    return values: a body that writes into an array of a tuple, inlined into a ``prange`` loop,
    lost its writes (numba 0.6x parfors; seen with momentum_row)."""
    def implementation(*args, **kwargs):
        return fn
    overload(fn, jit_options={}, strict=False, target="cpu", inline="always")(implementation)
    overload(fn, jit_options={}, strict=False, target="cuda")(implementation)
    return fn


@register_jitable
def _zero9(z):
    return (z, z, z, z, z, z, z, z, z)


@register_jitable
def _store_gradient(i, lsum, msum, correct, det_min, L):
    """L[i] = lsum, or lsum M^-1 with the gradient correction (M = msum)."""
    if correct:
        lsum = corrected_gradient(lsum[0], lsum[1], lsum[2], lsum[3], lsum[4], lsum[5], lsum[6],
                                  lsum[7], lsum[8], msum[0], msum[1], msum[2], msum[3], msum[4],
                                  msum[5], msum[6], msum[7], msum[8], det_min)
    for a in range(9):
        L[i, a] = lsum[a]


# --------------------------------------------------------------------------------------------
# Density and pressure
# --------------------------------------------------------------------------------------------


@register_jitable
def _pressure_of(rho, mat, opt):
    """EOS(rho) (eq. 8), Pa; max(EOS, 0) with numerics.negative_pressure = "clip"."""
    p = eos_pressure(rho, mat.rho0, mat.c)
    if opt.clip_negative and p < like(mat.rho0, 0.0):
        p = like(mat.rho0, 0.0)
    return p


@register_jitable
def pressure_row(i, st, mat, opt):
    """p_i = EOS(rho_i) (eq. 8), Pa; max(EOS, 0) with numerics.negative_pressure = "clip"."""
    st.p[i] = _pressure_of(st.rho[i], mat, opt)


@register_jitable
def advanced_pressure_row(i, st, rt, mat, opt):
    """numerics.pressure_density = "advanced", after the gradient pass: p_i = EOS(rho_i + dt
    drho_i/dt) (eq. 8; dt = opt.pressure_dt), Pa, the pressure of the density that the next kick
    reaches. In the kick-drift-kick step rho is kicked with v, so the rates at x^(n+1) see
    rho^(n+1/2), and rho and v then advance each other from the same old values: a forward Euler
    step for sound waves (amplification sqrt(1 + (omega dt)^2) a step). With the advanced
    pressure, rho advances first and v then takes its new pressure: a symplectic Euler step,
    amplification 1 for omega dt < 2 (docs/numerics.md, "Time integration")."""
    st.p[i] = _pressure_of(st.rho[i] + opt.pressure_dt * rt.drho[i], mat, opt)


@register_jitable
def kernel_sums_row(i, nl, x, period, rho, ker):
    """(sum_j m W_ij kg/m^3, sum_j (m / rho_j) W_ij) over i itself and its listed neighbours: the
    summation density and the Shepard normaliser."""
    mass = ker.mass
    h = ker.h
    start, nbr = nl
    w0 = kernel_w(like(h, 0.0), h)
    num = mass * w0
    den = shepard_weight(mass, rho[i], w0)
    for k in range(start[i], start[i + 1]):
        j = nbr[k]
        w = kernel_w(separation(x, i, j, period)[3], h)
        num += mass * w
        den += shepard_weight(mass, rho[j], w)
    return num, den


# --------------------------------------------------------------------------------------------
# Velocity gradient (eq. 11) and continuity (eq. 9); wall-on rows (eq. 16)
# --------------------------------------------------------------------------------------------


@register_jitable
def gradient_pair(i, j, dx, dy, dz, r, v, rho, ker, opt):
    """The j-terms of fluid row i for the pair x_ij = (dx, dy, dz), r < 2h: the continuity term
    of d rho_i/dt (eq. 9), the eq. 11 term of L_i (9), the correction matrix term (9, for
    opt.correct), then grad_i W_ij (3) and v_ij (3). The j-side terms of a fluid pair follow from these
    (see :func:`vesph.backends.cpu.gradient_pass_half`)."""
    gx, gy, gz = kernel_gradient(dx, dy, dz, r, ker.h)
    return gradient_pair_g(i, j, dx, dy, dz, gx, gy, gz, v, rho, ker, opt)


@register_jitable
def gradient_pair_g(i, j, dx, dy, dz, gx, gy, gz, v, rho, ker, opt):
    """:func:`gradient_pair` with grad_i W_ij = (gx, gy, gz) given."""
    h = ker.h
    mass = ker.mass
    z = like(h, 0.0)
    vx = v[i, 0] - v[j, 0]
    vy = v[i, 1] - v[j, 1]
    vz = v[i, 2] - v[j, 2]
    dc = continuity_pair(mass, vx, vy, vz, gx, gy, gz)
    vol = mass / rho[j]
    lt = velocity_gradient_pair(vol, -vx, -vy, -vz, gx, gy, gz)
    mt = velocity_gradient_pair(vol, -dx, -dy, -dz, gx, gy, gz)    # used with opt.correct only
    return dc, lt, mt, gx, gy, gz, vx, vy, vz


@register_jitable
def fluid_gradient_row(i, n_fluid, nl, st, rt, geo, ker, mat, opt):
    """Fluid row i: L_i (eq. 11, corrected if opt.correct) and d rho_i/dt (eq. 9 plus the
    density diffusion of Molteni & Colagrossi 2009 with opt.delta > 0).

    The options enter the neighbour loop as selects, not branches: its body is one straight
    sequence, which LLVM vectorises across neighbours on the CPU (docs/performance.md). A pair of
    the Verlet skin (r >= 2h) is not skipped either: the kernel's gradient is 0 there, so its terms
    add 0, while a `continue` made LLVM guard each neighbour's loads by a branch per vector lane
    (the pass took 1.85 times as long on an AVX2 CPU: measured, docs/performance.md)."""
    h = ker.h
    mass = ker.mass
    z = like(h, 0.0)
    start, nbr = nl
    x = st.x
    v = st.v
    rho = st.rho
    period = geo.period
    gravity = geo.gravity
    own_wall = opt.wall_own_velocity
    diffuse = opt.delta > z
    hydrostatic = opt.diffusion_hydrostatic
    lsum = _zero9(z)
    msum = lsum
    d = z
    for k in range(start[i], start[i + 1]):
        j = nbr[k]
        dx, dy, dz, r = separation(x, i, j, period)   # r >= 2h: every term 0 (no branch)
        dc, lt, mt, gx, gy, gz, vx, vy, vz = gradient_pair(i, j, dx, dy, dz, r, v, rho, ker, opt)
        wall = j >= n_fluid
        dc_wall = continuity_pair(mass, v[i, 0], v[i, 1], v[i, 2], gx, gy, gz)
        d += select(own_wall & wall, dc_wall, dc)
        dh = hydrostatic_density_step(mat.rho0, mat.c, gravity, dx, dy, dz)
        dd = density_diffusion_pair(opt.delta, h, mat.c, rho[i], rho[j], select(hydrostatic, dh, z),
                                    mass / rho[j], r, kernel_dwdr(r, h))
        d += select(diffuse & (not wall), dd, z)
        lsum = add9(lsum, lt)
        msum = add9(msum, mt)
    rt.drho[i] = d
    _store_gradient(i, lsum, msum, opt.correct, opt.det_min, st.L)


@register_jitable
def _wall_gradient_term(dx, dy, dz, r, h, vol, vx, vy, vz, correct, lsum, msum):
    """lsum (eq. 11) and msum of a wall-on row, whose own v is 0, with the term of a neighbour at
    x_ij = (dx, dy, dz), |x_ij| = r, of volume vol and velocity v added."""
    gx, gy, gz = kernel_gradient(dx, dy, dz, r, h)
    lsum = add9(lsum, velocity_gradient_pair(vol, vx, vy, vz, gx, gy, gz))
    if correct:
        msum = add9(msum, velocity_gradient_pair(vol, -dx, -dy, -dz, gx, gy, gz))
    return lsum, msum


@register_jitable
def wall_on_row(i, n_fluid, nl, st, geo, wl, ker, mat, opt):
    """Wall-on row i (the improved wall): the Shepard p (eq. 16, with the compression floor of
    numerics.wall_pressure; with opt.wall_wetted times its wetted share, physics.wetted_share,
    stored in wl.wet) and, with opt.shepard_tau, tau of its fluid neighbours; with
    opt.wall_gradient its L (eq. 11) over the fluid and the wall particles of wl's list."""
    h = ker.h
    mass = ker.mass
    x = st.x
    v = st.v
    rho = st.rho
    tau = st.tau
    p = st.p
    period = geo.period
    start, nbr = nl
    z = like(h, 0.0)
    support = like(h, 2.0) * h
    lsum = _zero9(z)
    msum = lsum
    wsum = z
    ps = z
    rho_sum = wl.rho_static[i]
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
        pj = p[j]
        if opt.wall_hydrostatic:   # Adami, Hu & Adams (2012): + rho_j g . (x_w - x_j)
            pj += rho[j] * (geo.gravity[0] * dx + geo.gravity[1] * dy + geo.gravity[2] * dz)
        ps += w * pj
        if opt.shepard_tau:
            t0 += w * tau[j, 0]; t1 += w * tau[j, 1]; t2 += w * tau[j, 2]
            t3 += w * tau[j, 3]; t4 += w * tau[j, 4]; t5 += w * tau[j, 5]
        if opt.wall_gradient:
            lsum, msum = _wall_gradient_term(dx, dy, dz, r, h, mass / rho[j], v[j, 0], v[j, 1],
                                             v[j, 2], opt.correct, lsum, msum)
    if opt.wall_gradient:
        # the wall's own particles within 2h (numerics.wall_velocity = "mirror"; else an empty
        # row), whose wall-out members move with the mirror velocity: a full support for M
        row = i - n_fluid
        wstart = wl.start
        wnbr = wl.nbr
        # a row with no fluid neighbour and no moving wall neighbour has L = 0 M^-1 = 0 whatever
        # M: skip its sums (most wall-on rows are far from the drop: at dx = 5e-4, 157 of 14,641
        # rows have fluid neighbours, and their wall sums were 17% of the gradient pass)
        still = start[i] == start[i + 1]
        if still:
            for k in range(wstart[row], wstart[row + 1]):
                j = wnbr[k]
                if v[j, 0] != z or v[j, 1] != z or v[j, 2] != z:
                    still = False
                    break
        w_end = wstart[row] if still else wstart[row + 1]
        for k in range(wstart[row], w_end):
            j = wnbr[k]
            dx, dy, dz, r = separation(x, i, j, period)
            if r >= support:
                continue
            lsum, msum = _wall_gradient_term(dx, dy, dz, r, h, mass / rho[j], v[j, 0], v[j, 1],
                                             v[j, 2], opt.correct, lsum, msum)
    if wsum > z:
        inv = like(h, 1.0) / wsum
        share = like(h, 1.0)
        if opt.wall_wetted:   # numerics.wall_dry_pressure = "gas": the gas over its dry share
            share = wetted_share(wsum * ker.sum_scale, wl.rho_static[i] * ker.sum_scale / mat.rho0)
            wl.wet[i - n_fluid] = share
        p[i] = wall_shepard_pressure(ps, inv * share, rho_sum * ker.sum_scale, mat.rho0, mat.c,
                                     opt.wall_compression)
        if opt.shepard_tau:
            tau[i, 0] = t0 * inv; tau[i, 1] = t1 * inv; tau[i, 2] = t2 * inv
            tau[i, 3] = t3 * inv; tau[i, 4] = t4 * inv; tau[i, 5] = t5 * inv
    else:
        p[i] = z
        if opt.wall_wetted:
            wl.wet[i - n_fluid] = z
        if opt.shepard_tau:
            for a in range(6):
                tau[i, a] = z
    _store_gradient(i, lsum, msum, opt.correct, opt.det_min, st.L)
    if opt.wall_no_slip:
        # numerics.wall_no_slip_gradient: keep only the no-slip part t n^T of L, the one the wall's
        # polymer rate uses (wall_stress_rate_row), for the solvent stress 2 eta_s d too
        row = i - n_fluid
        L = st.L
        lw = no_slip_gradient(L[i, 0], L[i, 1], L[i, 2], L[i, 3], L[i, 4], L[i, 5], L[i, 6],
                              L[i, 7], L[i, 8], wl.normal[row, 0], wl.normal[row, 1],
                              wl.normal[row, 2])
        for a in range(9):
            L[i, a] = lw[a]


@register_jitable
def copy_wall_out_row(k, first_out, link, st):
    """Wall-out particle first_out + k takes p, tau and L of its wall-on particle link[k]."""
    i = first_out + k
    j = link[k]
    st.p[i] = st.p[j]
    for a in range(6):
        st.tau[i, a] = st.tau[j, a]
    for a in range(9):
        st.L[i, a] = st.L[j, a]


@register_jitable
def mirror_velocity_row(k, first_out, pl, points, st, geo, ker):
    """numerics.wall_velocity = "mirror": wall-out particle first_out + k moves with the no-slip
    image (physics.no_slip_velocity) of the fluid's Shepard velocity at points[k], its mirror
    point through its wall-on particle (0 where no fluid is near); pl: the points' fluid neighbours."""
    i = first_out + k
    h = ker.h
    v = st.v
    x = st.x
    rho = st.rho
    period = geo.period
    start, nbr = pl
    z = like(h, 0.0)
    support = like(h, 2.0) * h
    wsum = u0 = u1 = u2 = z
    for q in range(start[k], start[k + 1]):
        j = nbr[q]
        r = separation_to(points, k, x, j, period)[3]
        if r >= support:
            continue
        w = shepard_weight(ker.mass, rho[j], kernel_w(r, h))
        wsum += w
        u0 += w * v[j, 0]; u1 += w * v[j, 1]; u2 += w * v[j, 2]
    vw = (z, z, z)
    if wsum > z:
        inv = like(h, 1.0) / wsum
        vw = no_slip_velocity(u0 * inv, u1 * inv, u2 * inv)
    v[i, 0] = vw[0]; v[i, 1] = vw[1]; v[i, 2] = vw[2]


@register_jitable
def fang_row(k, first_wall, pl, st, geo, wl, ker, mat, opt):
    """The fang2006 wall: wall particle first_wall + k takes the Shepard p, tau (eq. 16) and the
    no-slip velocity -v of the fluid around its mirror point wl.fang_mirror[k] and, with
    opt.wall_gradient, the image (physics.mirror_gradient) of eq. 11 there (corrected if opt.correct)."""
    i = first_wall + k
    h = ker.h
    mass = ker.mass
    points = wl.fang_mirror
    x = st.x
    v = st.v
    rho = st.rho
    tau = st.tau
    p = st.p
    period = geo.period
    start, nbr = pl
    z = like(h, 0.0)
    support = like(h, 2.0) * h
    wsum = z
    ps = z
    rho_sum = wl.fang_rho_static[k]
    t0 = t1 = t2 = t3 = t4 = t5 = z
    u0 = u1 = u2 = z
    for q in range(start[k], start[k + 1]):
        j = nbr[q]
        r = separation_to(points, k, x, j, period)[3]
        if r >= support:
            continue
        wk = kernel_w(r, h)
        w = shepard_weight(mass, rho[j], wk)
        rho_sum += mass * wk
        wsum += w
        ps += w * p[j]
        t0 += w * tau[j, 0]; t1 += w * tau[j, 1]; t2 += w * tau[j, 2]
        t3 += w * tau[j, 3]; t4 += w * tau[j, 4]; t5 += w * tau[j, 5]
        u0 += w * v[j, 0]; u1 += w * v[j, 1]; u2 += w * v[j, 2]
    lsum = _zero9(z)
    if wsum > z:
        inv = like(h, 1.0) / wsum
        p[i] = wall_shepard_pressure(ps, inv, rho_sum * ker.sum_scale, mat.rho0, mat.c,
                                     opt.wall_compression)
        tau[i, 0] = t0 * inv; tau[i, 1] = t1 * inv; tau[i, 2] = t2 * inv
        tau[i, 3] = t3 * inv; tau[i, 4] = t4 * inv; tau[i, 5] = t5 * inv
        u0 *= inv; u1 *= inv; u2 *= inv       # the fluid velocity at the mirror point
        vw = no_slip_velocity(u0, u1, u2)
        v[i, 0] = vw[0]; v[i, 1] = vw[1]; v[i, 2] = vw[2]
        if opt.wall_gradient:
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
                if opt.correct:
                    msum = add9(msum, velocity_gradient_pair(vol, -dx, -dy, -dz, gx, gy, gz))
            if opt.correct:
                lsum = corrected_gradient(lsum[0], lsum[1], lsum[2], lsum[3], lsum[4], lsum[5],
                                          lsum[6], lsum[7], lsum[8], msum[0], msum[1], msum[2],
                                          msum[3], msum[4], msum[5], msum[6], msum[7], msum[8],
                                          opt.det_min)
            lsum = mirror_gradient(lsum[0], lsum[1], lsum[2], lsum[3], lsum[4], lsum[5], lsum[6],
                                   lsum[7], lsum[8])
    else:
        p[i] = z
        for a in range(6):
            tau[i, a] = z
        for a in range(3):
            v[i, a] = z
    for a in range(9):
        st.L[i, a] = lsum[a]


# --------------------------------------------------------------------------------------------
# Stress (eqs. 3, 14), momentum (eq. 15), stress rate (eq. 12)
# --------------------------------------------------------------------------------------------


@register_jitable
def stress_row(i, st, mat, opt):
    """s_i = sigma_i / rho_i^2 (eq. 3) and R_i (eq. 14: component by component, or with
    opt.principal in the principal axes of sigma, physics.principal_artificial_stress);
    has_tension_i: some R_i component is non-zero."""
    tau = st.tau
    L = st.L
    # numerics.solvent_viscosity = "laplacian": the solvent's stress is not in sigma; its force is
    # the pair term of physics.laplacian_viscosity_pair (pair_acceleration_g)
    eta = like(mat.eta_s, 0.0) if opt.solvent_laplacian else mat.eta_s
    sg = total_stress(st.p[i], tau[i, 0], tau[i, 1], tau[i, 2], tau[i, 3], tau[i, 4], tau[i, 5],
                      eta, L[i, 0], L[i, 1], L[i, 2], L[i, 3], L[i, 4], L[i, 5], L[i, 6],
                      L[i, 7], L[i, 8])
    rho = st.rho[i]
    if opt.principal:
        ra = principal_artificial_stress(sg[0], sg[1], sg[2], sg[3], sg[4], sg[5], rho, opt.b)
    else:
        ra = artificial_stress(sg[0], sg[1], sg[2], sg[3], sg[4], sg[5], rho, opt.b, opt.b_shear)
    z = like(mat.eta_s, 0.0)
    inv_rho2 = like(mat.eta_s, 1.0) / (rho * rho)
    any_r = False
    for a in range(6):
        st.s[i, a] = sg[a] * inv_rho2
        st.R[i, a] = ra[a]
        any_r = any_r or ra[a] != z
    st.has_tension[i] = any_r


@pair_body
def pair_acceleration(i, j, dx, dy, dz, r, n_fluid, v, rho, p, s, R, has_tension, ker, mat, opt):
    """The j-term of dv_i/dt (eq. 15) for the pair at x_ij = (dx, dy, dz), r < 2h; m/s^2.

    For two fluid particles the term of j is minus that of i (A_ij, f_ij^n and Pi_ij are
    symmetric in i, j, grad_j W_ji = -grad_i W_ij, all masses equal), which the half-pair pass uses.
    """
    h = ker.h
    z = like(h, 0.0)
    gx, gy, gz = kernel_gradient(dx, dy, dz, r, h)
    # f^n only where a particle has tension (a branch: the full-list momentum loop gathers a
    # boolean per pair and is not vectorised on the CPU anyway, docs/performance.md)
    fn = z
    if opt.use_art and (has_tension[i] or has_tension[j]):
        fn = artificial_stress_factor(kernel_w(r, h), ker.w_dx, ker.n_exp)
    return pair_acceleration_g(i, j, dx, dy, dz, gx, gy, gz, fn, n_fluid, v, rho, p, s, R, ker,
                               mat, opt)


@pair_body
def pair_acceleration_g(i, j, dx, dy, dz, gx, gy, gz, fn, n_fluid, v, rho, p, s, R, ker, mat,
                        opt):
    """:func:`pair_acceleration` with grad_i W_ij = (gx, gy, gz) and the artificial stress factor
    fn (f_ij^n of eq. 13, or 0 where neither particle has tension) given. The terms that an option
    or a wall neighbour turns off are branches: no CPU loop that calls it vectorises (the
    half-pair passes scatter; the full-list pass is the GPU's)."""
    h = ker.h
    z = like(h, 0.0)
    wall = j >= n_fluid
    vx = v[i, 0] - v[j, 0]
    vy = v[i, 1] - v[j, 1]
    vz = v[i, 2] - v[j, 2]
    # s holds -p/rho^2 on its diagonal; replacing p by max(p, 0) adds min(p, 0)/rho^2 (a wall
    # neighbour's, without opt.wall_tension). A branch, like the Laplacian solvent's below: the
    # CPU's momentum pass is scalar (its pairs scatter), and the branches skip 4 divisions a pair
    # (the pass 48 -> 42 ms, one thread, dx = 5e-4; the same bits)
    dp = z
    if wall and not opt.wall_tension:
        dp = min(p[i], z) / (rho[i] * rho[i]) + min(p[j], z) / (rho[j] * rho[j])
    # -m Pi grad W is the pressure-like term of an isotropic A = -Pi I (0 with opt.alpha = 0); a
    # wall neighbour moves with its own velocity 0 there with numerics.wall_velocity_continuity = "wall"
    own = opt.wall_own_velocity & wall
    dp -= artificial_viscosity_pair(opt.alpha, h, mat.c, rho[i], rho[j], select(own, v[i, 0], vx),
                                    select(own, v[i, 1], vy), select(own, v[i, 2], vz), dx, dy, dz)
    a = momentum_pair(ker.mass,
                      pair_stress(s[i, 0], s[j, 0], R[i, 0], R[j, 0], fn) + dp,
                      pair_stress(s[i, 1], s[j, 1], R[i, 1], R[j, 1], fn) + dp,
                      pair_stress(s[i, 2], s[j, 2], R[i, 2], R[j, 2], fn) + dp,
                      pair_stress(s[i, 3], s[j, 3], R[i, 3], R[j, 3], fn),
                      pair_stress(s[i, 4], s[j, 4], R[i, 4], R[j, 4], fn),
                      pair_stress(s[i, 5], s[j, 5], R[i, 5], R[j, 5], fn),
                      gx, gy, gz)
    # the Laplacian solvent (numerics.solvent_viscosity = "laplacian" only)
    if opt.solvent_laplacian:
        f = laplacian_viscosity_pair(ker.mass, mat.eta_s, h, rho[i], rho[j], dx, dy, dz, gx, gy,
                                     gz)
        return a[0] + f * vx, a[1] + f * vy, a[2] + f * vz
    return a


@register_jitable
def polymer_stress_rate(txx, tyy, tzz, txy, txz, tyz, lxx, lxy, lxz, lyx, lyy, lyz, lzx, lzy,
                        lzz, mat):
    """d tau/dt (Pa/s) of the polymer stress tau (six components) under L (nine, row by row):
    the stress-rate function of mat.model (fluid.model, vesph.params.MODEL_CODES)."""
    if mat.model == MODEL_GIESEKUS:
        return giesekus_stress_rate(txx, tyy, tzz, txy, txz, tyz, lxx, lxy, lxz, lyx, lyy, lyz,
                                    lzx, lzy, lzz, mat.eta_p, mat.lambda1, mat.alpha)
    if mat.model == MODEL_FENE_P:
        return fene_p_stress_rate(txx, tyy, tzz, txy, txz, tyz, lxx, lxy, lxz, lyx, lyy, lyz,
                                  lzx, lzy, lzz, mat.eta_p, mat.lambda1, mat.l2)
    if mat.model == MODEL_FENE_CR:
        return fene_cr_stress_rate(txx, tyy, tzz, txy, txz, tyz, lxx, lxy, lxz, lyx, lyy, lyz,
                                   lzx, lzy, lzz, mat.eta_p, mat.lambda1, mat.l2)
    if mat.model == MODEL_PTT_EXPONENTIAL:
        return ptt_exponential_stress_rate(txx, tyy, tzz, txy, txz, tyz, lxx, lxy, lxz, lyx, lyy,
                                           lyz, lzx, lzy, lzz, mat.eta_p, mat.lambda1,
                                           mat.epsilon, mat.xi)
    return ptt_stress_rate(txx, tyy, tzz, txy, txz, tyz, lxx, lxy, lxz, lyx, lyy, lyz, lzx, lzy,
                           lzz, mat.eta_p, mat.lambda1, mat.epsilon, mat.xi)


@register_jitable
def conformation(txx, tyy, tzz, txy, txz, tyz, mat):
    """The conformation tensor c (six components, dimensionless; I at rest) of the polymer
    stress tau (Pa) for mat.model: c = I + (lambda1/eta_p) tau (Oldroyd-B, PTT, Giesekus), or
    the FENE models' own relation (physics.fene_p_conformation, physics.fene_cr_conformation)."""
    if mat.model == MODEL_FENE_P:
        c = fene_p_conformation(txx, tyy, tzz, txy, txz, tyz, mat.eta_p, mat.lambda1, mat.l2)
        return c[0], c[1], c[2], c[3], c[4], c[5]
    if mat.model == MODEL_FENE_CR:
        c = fene_cr_conformation(txx, tyy, tzz, txy, txz, tyz, mat.eta_p, mat.lambda1, mat.l2)
        return c[0], c[1], c[2], c[3], c[4], c[5]
    b = mat.lambda1 / mat.eta_p
    one = like(b, 1.0)
    return one + b * txx, one + b * tyy, one + b * tzz, b * txy, b * txz, b * tyz


@register_jitable
def polymer_stress(cxx, cyy, czz, cxy, cxz, cyz, mat):
    """tau (Pa, six components) of the conformation c for mat.model, the inverse of
    :func:`conformation`: (eta_p/lambda1)(c - I), (eta_p/lambda1)(f c - a I) (FENE-P) or
    (eta_p/lambda1) f (c - I) (FENE-CR), f = L^2/(L^2 - tr c), a = L^2/(L^2 - 3)."""
    g = mat.eta_p / mat.lambda1
    one = like(g, 1.0)
    if mat.model == MODEL_FENE_P:
        f = mat.l2 / (mat.l2 - (cxx + cyy + czz))
        a = mat.l2 / (mat.l2 - like(g, 3.0))
        return (g * (f * cxx - a), g * (f * cyy - a), g * (f * czz - a), g * f * cxy,
                g * f * cxz, g * f * cyz)
    if mat.model == MODEL_FENE_CR:
        g = g * mat.l2 / (mat.l2 - (cxx + cyy + czz))
    return g * (cxx - one), g * (cyy - one), g * (czz - one), g * cxy, g * cxz, g * cyz


@register_jitable
def _log_source(w, trc, mat):
    """g(w)/w, the model's relaxation in the eigenbasis of c (physics.*_log_source), 1/s."""
    if mat.model == MODEL_GIESEKUS:
        return giesekus_log_source(w, mat.lambda1, mat.alpha)
    if mat.model == MODEL_FENE_P:
        return fene_p_log_source(w, trc, mat.lambda1, mat.l2)
    if mat.model == MODEL_FENE_CR:
        return fene_cr_log_source(w, trc, mat.lambda1, mat.l2)
    return ptt_log_source(w, trc, mat.lambda1, mat.epsilon, mat.model == MODEL_PTT_EXPONENTIAL)


@register_jitable
def log_conformation_stress_rate(txx, tyy, tzz, txy, txz, tyz, lxx, lxy, lxz, lyx, lyy, lyz,
                                 lzx, lzy, lzz, mat):
    """numerics.stress_formulation = "log-conformation": d psi/dt (1/s, six components) of
    psi = log c, c the conformation of tau (physics.log_conformation_rate)."""
    c = conformation(txx, tyy, tzz, txy, txz, tyz, mat)
    e = symmetric_eigen(c[0], c[1], c[2], c[3], c[4], c[5])
    trc = e[0] + e[1] + e[2]
    return log_conformation_rate(e, _log_source(e[0], trc, mat), _log_source(e[1], trc, mat),
                                 _log_source(e[2], trc, mat),
                                 lxx, lxy, lxz, lyx, lyy, lyz, lzx, lzy, lzz)


@register_jitable
def _tensor_rate(txx, tyy, tzz, txy, txz, tyz, lxx, lxy, lxz, lyx, lyy, lyz, lzx, lzy, lzz,
                 mat, opt):
    """The rate the kicks integrate: d tau/dt (direct) or d psi/dt (log-conformation)."""
    if opt.log_conformation:
        return log_conformation_stress_rate(txx, tyy, tzz, txy, txz, tyz, lxx, lxy, lxz, lyx,
                                            lyy, lyz, lzx, lzy, lzz, mat)
    return polymer_stress_rate(txx, tyy, tzz, txy, txz, tyz, lxx, lxy, lxz, lyx, lyy, lyz, lzx,
                               lzy, lzz, mat)


@register_jitable
def log_conformation_of(txx, tyy, tzz, txy, txz, tyz, mat):
    """psi = log c (six components) of the polymer stress tau (Pa), c = :func:`conformation`."""
    c = conformation(txx, tyy, tzz, txy, txz, tyz, mat)
    e = symmetric_eigen(c[0], c[1], c[2], c[3], c[4], c[5])
    return spectral_compose(e, math.log(e[0]), math.log(e[1]), math.log(e[2]))


@register_jitable
def stress_of_log_conformation(p0, p1, p2, p3, p4, p5, mat):
    """tau (Pa, six components) of psi = log c: c = exp(psi), then :func:`polymer_stress`."""
    q = symmetric_eigen(p0, p1, p2, p3, p4, p5)
    c = spectral_compose(q, math.exp(q[0]), math.exp(q[1]), math.exp(q[2]))
    return polymer_stress(c[0], c[1], c[2], c[3], c[4], c[5], mat)


@register_jitable
def log_conformation_kick(tau, i, h, d0, d1, d2, d3, d4, d5, mat):
    """tau[i] after psi = log c(tau[i]) += h d psi (d0..d5, 1/s, times h s): c = exp(psi) and
    tau = tau(c), so that c stays positive definite (Fattal & Kupferman 2004)."""
    psi = log_conformation_of(tau[i, 0], tau[i, 1], tau[i, 2], tau[i, 3], tau[i, 4], tau[i, 5],
                              mat)
    t = stress_of_log_conformation(psi[0] + h * d0, psi[1] + h * d1, psi[2] + h * d2,
                                   psi[3] + h * d3, psi[4] + h * d4, psi[5] + h * d5, mat)
    for a in range(6):
        tau[i, a] = t[a]


@register_jitable
def stress_rate_row(i, st, rt, mat, opt):
    """d tau_i/dt (eq. 12 and the other models of fluid.model; d psi_i/dt with
    log-conformation) of fluid particle i into rt.dtau[i], Pa/s (1/s)."""
    tau = st.tau
    L = st.L
    t = _tensor_rate(tau[i, 0], tau[i, 1], tau[i, 2], tau[i, 3], tau[i, 4], tau[i, 5],
                     L[i, 0], L[i, 1], L[i, 2], L[i, 3], L[i, 4], L[i, 5], L[i, 6],
                     L[i, 7], L[i, 8], mat, opt)
    for a in range(6):
        rt.dtau[i, a] = t[a]


@register_jitable
def momentum_row(i, n_fluid, nl, st, rt, geo, ker, mat, opt):
    """Fluid row i: dv_i/dt (eq. 15 plus gravity) over every listed neighbour and, for a polymer,
    d tau_i/dt (eq. 12)."""
    h = ker.h
    support = like(h, 2.0) * h
    start, nbr = nl
    x, v, rho, p, _, _, s, R, has_tension = st
    period = geo.period
    ax = geo.gravity[0]
    ay = geo.gravity[1]
    az = geo.gravity[2]
    for k in range(start[i], start[i + 1]):
        j = nbr[k]
        dx, dy, dz, r = separation(x, i, j, period)
        if r >= support:
            continue
        a = pair_acceleration(i, j, dx, dy, dz, r, n_fluid, v, rho, p, s, R, has_tension, ker, mat,
                              opt)
        ax += a[0]
        ay += a[1]
        az += a[2]
    rt.dv[i, 0] = ax
    rt.dv[i, 1] = ay
    rt.dv[i, 2] = az
    if opt.polymer:
        stress_rate_row(i, st, rt, mat, opt)


@register_jitable
def wall_stress_rate_row(k, n_fluid, st, rt, wl, mat, opt):
    """numerics.wall_polymer_stress = "constitutive": d tau/dt (eq. 12, Pa/s) of wall-on particle
    n_fluid + k into rt.dtau_wall[k], from its tau and the no-slip part (physics.no_slip_gradient)
    of its L. A wall particle does not move: its material derivative is the partial one. The
    full SPH L there also holds d(v.n)/dn of the mirrored normal velocity, which stretched tau_nn
    into a tension that pulled fluid into the wall (measured: the drop at dx = 5e-4)."""
    i = n_fluid + k
    L = st.L
    tau = st.tau
    lw = no_slip_gradient(L[i, 0], L[i, 1], L[i, 2], L[i, 3], L[i, 4], L[i, 5], L[i, 6],
                          L[i, 7], L[i, 8], wl.normal[k, 0], wl.normal[k, 1], wl.normal[k, 2])
    t = _tensor_rate(tau[i, 0], tau[i, 1], tau[i, 2], tau[i, 3], tau[i, 4], tau[i, 5],
                     lw[0], lw[1], lw[2], lw[3], lw[4], lw[5], lw[6], lw[7], lw[8], mat, opt)
    for a in range(6):
        rt.dtau_wall[k, a] = t[a]


# --------------------------------------------------------------------------------------------
# Particle shifting (numerics.shifting; Sun et al. 2017, free-surface treatment)
# --------------------------------------------------------------------------------------------


@register_jitable
def shifting_kernel(dx, dy, dz, r, ker):
    """grad_i W_ij (three components, 1/m^4) and the weight 1 + R (W_ij / W(dx))^4
    (physics.shifting_weight) of the pair at x_ij = (dx, dy, dz), 0 < r < 2h."""
    gx, gy, gz = kernel_gradient(dx, dy, dz, r, ker.h)
    return gx, gy, gz, shifting_weight(kernel_w(r, ker.h), ker.w_dx)


@register_jitable
def shifting_sums_pair(dx, dy, dz, wx, wy, wz, fw):
    """The pair's terms of the shift's first twelve sums, for w = V grad W (1/m): fw w (the
    shifting gradient), w (grad C), and -x (x) w symmetrised (sum V x_ji (x) grad_i W_ij,
    x_ji = -x_ij: m00, m11, m22, m01, m02, m12)."""
    half = like(wx, 0.5)
    return (fw * wx, fw * wy, fw * wz, wx, wy, wz, -(dx * wx), -(dy * wy), -(dz * wz),
            -(half * (dx * wy + dy * wx)), -(half * (dx * wz + dz * wx)),
            -(half * (dy * wz + dz * wy)))


@register_jitable
def field_gradient_pair(field, i, j, wx, wy, wz):
    """(field_j - field_i) w for the six components of field (n, 6): 18 terms, x y z each."""
    t0 = field[j, 0] - field[i, 0]
    t1 = field[j, 1] - field[i, 1]
    t2 = field[j, 2] - field[i, 2]
    t3 = field[j, 3] - field[i, 3]
    t4 = field[j, 4] - field[i, 4]
    t5 = field[j, 5] - field[i, 5]
    return (t0 * wx, t0 * wy, t0 * wz, t1 * wx, t1 * wy, t1 * wz, t2 * wx, t2 * wy, t2 * wz,
            t3 * wx, t3 * wy, t3 * wz, t4 * wx, t4 * wy, t4 * wz, t5 * wx, t5 * wy, t5 * wz)


@register_jitable
def add12(a, b):
    """Component-wise sum of two 12-tuples (the shift's sums)."""
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3], a[4] + b[4], a[5] + b[5],
            a[6] + b[6], a[7] + b[7], a[8] + b[8], a[9] + b[9], a[10] + b[10], a[11] + b[11])


@register_jitable
def add18(a, b):
    """Component-wise sum of two 18-tuples (the shift's grad tau)."""
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3], a[4] + b[4], a[5] + b[5],
            a[6] + b[6], a[7] + b[7], a[8] + b[8], a[9] + b[9], a[10] + b[10], a[11] + b[11],
            a[12] + b[12], a[13] + b[13], a[14] + b[14], a[15] + b[15], a[16] + b[16],
            a[17] + b[17])


@register_jitable
def wall_push_volume(vol, j, n_fluid, wl):
    """The volume (m^3) with which neighbour j, of volume vol, pushes where the dry wall carries
    the gas's pressure: a wall particle's vol (1 + its wetted share) / 2 (:func:`wall_share`), a
    fluid particle's vol. A select, not a branch (the loops that call it vectorise)."""
    return select(j >= n_fluid, vol * (like(vol, 1.0) + wall_share(j, n_fluid, wl)) * like(vol, 0.5),
                  vol)


@register_jitable
def shift_wall_volume(vol, j, n_fluid, opt, wl):
    """The volume (m^3) with which neighbour j, of volume vol, enters the shift's sums: with
    Options.wall_wetted :func:`wall_push_volume`, as in :func:`surface_normal_row`; else vol.
    wl = None (a CPU pass without that option) compiles to vol alone: numba prunes the branch at
    compile time."""
    if wl is None:
        return vol
    if opt.wall_wetted:     # the same for every pair: a branch outside the pair's selects
        return wall_push_volume(vol, j, n_fluid, wl)
    return vol


@register_jitable
def shifting_row(i, n_fluid, nl, st, geo, ker, opt, wl, shift, field, dr, dphi):
    """Fluid row i: its shift dr[i] (3, m) and the Taylor corrections dphi[i] (7): dr . grad rho
    and, for a polymer, dr . grad of ``field`` (6 components): tau (Pa), or with
    log-conformation psi = log c (:func:`shift_field_row`), whose correction keeps c positive
    definite (that of tau, near a steep stress at the free surface, did not: measured, docs/numerics.md).

    dr = -D sum_j V_j (1 + R (W_ij / W(dx))^4) grad_i W_ij over fluid and wall neighbours
    (D = shift.D = A h U dt, m^2; physics.shifting_weight), then physics.surface_shift with
    lambda = the smallest eigenvalue of the symmetric part of sum_j V_j x_ji (x) grad_i W_ij and
    grad C = sum_j V_j grad_i W_ij. With shift.correct, grad phi = sum_j V_j (phi_j - phi_i)
    grad_i W_ij over the fluid neighbours (raw, uncorrected; the wall's rho and tau are not the
    fluid's); else dphi[i] = 0. With opt.wall_wetted a wall neighbour's V_j is
    :func:`shift_wall_volume`'s; a CPU pass without it passes wl = None, which compiles the loop
    without that branch (it cost the vectorised loop 6%: measured, docs/numerics.md). The pair
    terms: :func:`shifting_sums_pair`, :func:`field_gradient_pair`."""
    mass = ker.mass
    z = like(ker.h, 0.0)
    start, nbr = nl
    x = st.x
    rho = st.rho
    period = geo.period
    sums = (z, z, z, z, z, z, z, z, z, z, z, z)      # shifting gradient, grad C, m
    rx = ry = rz = z                                 # grad rho
    gtau = (z, z, z, z, z, z, z, z, z, z, z, z, z, z, z, z, z, z)
    polymer = like(z, opt.polymer)
    for k in range(start[i], start[i + 1]):
        j = nbr[k]
        dx, dy, dz, r = separation(x, i, j, period)
        # no branch (fluid_gradient_row): a pair beyond 2h adds 0, one at r = 0 too (pair_distance)
        gx, gy, gz, fw = shifting_kernel(dx, dy, dz, pair_distance(r, ker.h), ker)
        vol = shift_wall_volume(mass / rho[j], j, n_fluid, opt, wl)
        wx = vol * gx
        wy = vol * gy
        wz = vol * gz
        sums = add12(sums, shifting_sums_pair(dx, dy, dz, wx, wy, wz, fw))
        # the fluid neighbours' terms with shift.correct, as products with 0 or 1, not a branch
        # (it vectorises; field has a row for every particle)
        c = like(z, shift.correct & (j < n_fluid))
        q = (rho[j] - rho[i]) * c
        rx += q * wx
        ry += q * wy
        rz += q * wz
        c = c * polymer
        gtau = add18(gtau, field_gradient_pair(field, i, j, c * wx, c * wy, c * wz))
    store_shift(i, shift, sums, rx, ry, rz, gtau, dr, dphi)


@register_jitable
def store_shift(i, shift, sums, rx, ry, rz, gtau, dr, dphi):
    """Row i's shift dr[i] and corrections dphi[i] from its sums (:func:`shifting_row`): sums the
    12 of :func:`shifting_sums_pair` (the shifting gradient, grad C, the symmetric part of
    sum_j V_j x_ji (x) grad_i W_ij), (rx, ry, rz) grad rho, gtau the 18 of
    :func:`field_gradient_pair`."""
    lam = sym3_eigenvalues(sums[6], sums[7], sums[8], sums[9], sums[10], sums[11])[0]
    ux, uy, uz = surface_shift(-shift.D * sums[0], -shift.D * sums[1], -shift.D * sums[2], lam,
                               sums[3], sums[4], sums[5], shift.dx)
    dr[i, 0] = ux
    dr[i, 1] = uy
    dr[i, 2] = uz
    dphi[i, 0] = ux * rx + uy * ry + uz * rz
    for a in range(6):
        dphi[i, 1 + a] = ux * gtau[3 * a] + uy * gtau[3 * a + 1] + uz * gtau[3 * a + 2]


@register_jitable
def shift_field_row(i, st, mat, field):
    """psi_i = log c(tau_i) (6 components) into field[i]: the field that the shift corrects with
    log-conformation (Fattal & Kupferman 2004)."""
    tau = st.tau
    psi = log_conformation_of(tau[i, 0], tau[i, 1], tau[i, 2], tau[i, 3], tau[i, 4], tau[i, 5],
                              mat)
    for a in range(6):
        field[i, a] = psi[a]


@register_jitable
def apply_shift_row(i, st, mat, opt, shift, field, dr, dphi):
    """x_i += dr_i; with shift.correct, rho_i += dr_i . grad rho_i and (a polymer) tau_i +=
    dr_i . grad tau_i, or with log-conformation tau_i = tau(exp(psi_i + dr_i . grad psi_i)) (the
    first-order Taylor term: the fields move with the particle)."""
    for a in range(3):
        st.x[i, a] += dr[i, a]
    if shift.correct:
        st.rho[i] += dphi[i, 0]
        if opt.polymer:
            if opt.log_conformation:
                t = stress_of_log_conformation(
                    field[i, 0] + dphi[i, 1], field[i, 1] + dphi[i, 2], field[i, 2] + dphi[i, 3],
                    field[i, 3] + dphi[i, 4], field[i, 4] + dphi[i, 5], field[i, 5] + dphi[i, 6],
                    mat)
                for a in range(6):
                    st.tau[i, a] = t[a]
            else:
                shift_tau_guarded(i, st.tau, dphi, mat)


@register_jitable
def conformation_min_eigenvalue(txx, tyy, tzz, txy, txz, tyz, mat):
    """The smallest eigenvalue of :func:`conformation` of tau (closed form), dimensionless."""
    c = conformation(txx, tyy, tzz, txy, txz, tyz, mat)
    return sym3_eigenvalues(c[0], c[1], c[2], c[3], c[4], c[5])[0]


@register_jitable
def shift_tau_guarded(i, tau, dphi, mat):
    """tau_i += dr_i . grad tau_i (direct integration) unless it would take the smallest
    eigenvalue of the conformation tensor below half of its value before: the linear correction
    of a steep stress at the free surface made c lose positive definiteness (measured: the
    Oldroyd-B drop, Wi = 1, dx = 1e-3, at T = 2.33; without the correction it kept it to T = 2.5).
    A particle whose correction is refused keeps its tau (the zeroth order) for this step."""
    t0 = tau[i, 0] + dphi[i, 1]
    t1 = tau[i, 1] + dphi[i, 2]
    t2 = tau[i, 2] + dphi[i, 3]
    t3 = tau[i, 3] + dphi[i, 4]
    t4 = tau[i, 4] + dphi[i, 5]
    t5 = tau[i, 5] + dphi[i, 6]
    before = conformation_min_eigenvalue(tau[i, 0], tau[i, 1], tau[i, 2], tau[i, 3], tau[i, 4],
                                         tau[i, 5], mat)
    after = conformation_min_eigenvalue(t0, t1, t2, t3, t4, t5, mat)
    if after >= like(after, 0.5) * before:
        tau[i, 0] = t0
        tau[i, 1] = t1
        tau[i, 2] = t2
        tau[i, 3] = t3
        tau[i, 4] = t4
        tau[i, 5] = t5


# --------------------------------------------------------------------------------------------
# Time integration (kick-drift-kick) and periodic wrap
# --------------------------------------------------------------------------------------------


# --------------------------------------------------------------------------------------------
# Surface tension (fluid.surface_tension; physics.surface_tension_acceleration): three passes,
# the normals, then the curvature from the normals, then the force after the momentum pass
# --------------------------------------------------------------------------------------------


@register_jitable
def wall_share(j, n_fluid, wl):
    """The wetted share (wl.wet, rows.wall_on_row) of wall particle j: its own for a wall-on
    particle, its wall-on particle's (wl.link) for a wall-out one. A select, not a branch (the
    loops that call it vectorise), so it reads both arrays for any j, at clamped indices: a fluid
    j reads wall-on row 0 (its caller's select drops it), a wall-on j wl.link[0] (the improved
    wall, the only one with wetted shares, has wall.layers >= 1 wall-out layers)."""
    k = max(j - n_fluid, 0)
    out = k - wl.wet.shape[0]
    return wl.wet[select(out >= 0, wl.link[max(out, 0)] - n_fluid, k)]


@register_jitable
def fluid_velocity_average(i, n_fluid, nl, st, geo, ker):
    """The Shepard average (eq. 16's weights, as :func:`kernel_sums_row`) sum_j V_j W_ij v_j /
    sum_j V_j W_ij (m/s, 3 floats) over fluid row i and its fluid neighbours (a wall particle's
    velocity is its image's, not the fluid's): the contact line's velocity of
    numerics.contact_line_speed = "neighbours"."""
    h = ker.h
    start, nbr = nl
    x = st.x
    v = st.v
    rho = st.rho
    w = shepard_weight(ker.mass, rho[i], kernel_w(like(h, 0.0), h))
    s = w
    vx = w * v[i, 0]
    vy = w * v[i, 1]
    vz = w * v[i, 2]
    for k in range(start[i], start[i + 1]):
        j = nbr[k]
        w = like(h, j < n_fluid) * shepard_weight(
            ker.mass, rho[j], kernel_w(separation(x, i, j, geo.period)[3], h))
        s += w
        vx += w * v[j, 0]
        vy += w * v[j, 1]
        vz += w * v[j, 2]
    return vx / s, vy / s, vz / s


@register_jitable
def surface_normal_row(i, n_fluid, nl, st, geo, ker, wl, sf):
    """Fluid row i: sf.normal[i] = n_i = -sum_j V_j grad_i W_ij over every neighbour, fluid and
    wall (1/m; the wall fills the kernel like fluid, so a wetted wall is no free surface; with
    sf.wetted a wall particle counts (1 + its wetted share) / 2 (:func:`wall_share`), as its
    pressure pushes, physics.surface_tension_acceleration), and
    sf.unit[i], its unit vector (0 where |n_i| < sf.n_min), turned to the contact angle
    (physics.contact_angle_normal) if a wall particle is within sf.wall_reach: the static angle, or
    with sf.dynamic Kistler's angle at the capillary number of v_i along the wall
    (physics.contact_line_speed, physics.dynamic_contact_angle; with sf.speed_by_neighbours, v_i
    is the kernel average sum_j V_j W_ij v_j / sum_j V_j W_ij over i and its fluid neighbours,
    numerics.contact_line_speed = "neighbours"); sf.contact[i] whether it is
    such a contact row. With sf.by_height (numerics.contact_rows = "height") a contact row is one
    less than sf.contact_height above the wall-on layer (x_ij along a wall-on neighbour's normal
    wl.normal, the least over them), turned to physics.contact_cos_at_height of its height above
    the wall's surface and its last curvature sf.kbar[i]. With wall.contact_angle_method =
    "colour" a wall particle counts in n_i by sf.wall_colour = 1 + cos theta of its count above
    (Young's energy of the wetted wall, docs/numerics.md "Contact angle") and no row is turned
    (not sf.turned)."""
    h = ker.h
    z = like(h, 0.0)
    start, nbr = nl
    x = st.x
    rho = st.rho
    period = geo.period
    nx = z
    ny = z
    nz = z
    wx = z
    wy = z
    wz = z
    near = z                    # 1 where a wall particle lies within sf.wall_reach
    height = like(h, 1e30)      # sf.by_height: the height above the wall-on layer
    normal_on = wl.normal
    for k in range(start[i], start[i + 1]):
        # no branch (fluid_gradient_row): a pair beyond 2h adds 0, one at r = 0 too (pair_distance)
        j = nbr[k]
        dx, dy, dz, r = separation(x, i, j, period)
        gx, gy, gz = kernel_gradient(dx, dy, dz, pair_distance(r, h), h)
        vol = ker.mass / rho[j]
        wall = j >= n_fluid
        fw = like(h, wall)
        wx -= fw * vol * gx
        wy -= fw * vol * gy
        wz -= fw * vol * gz
        near = max(near, like(h, wall & (r < sf.wall_reach) & (r > z)))
        if sf.by_height:    # x_ij along a wall-on neighbour's normal (not the wall-out's: deeper)
            kw = min(max(j - n_fluid, 0), normal_on.shape[0] - 1)
            up = dx * normal_on[kw, 0] + dy * normal_on[kw, 1] + dz * normal_on[kw, 2]
            on = wall & (j - n_fluid < normal_on.shape[0]) & (r < h + h)
            height = min(height, select(on, up, like(h, 1e30)))
        if sf.wetted:   # the wall's pressure push is (1 + share) / 2 of the fluid's
            vol = wall_push_volume(vol, j, n_fluid, wl)
        vol = vol * (like(h, 1.0) + fw * (sf.wall_colour - like(h, 1.0)))  # the wall's colour
        nx -= vol * gx
        ny -= vol * gy
        nz -= vol * gz
    near_wall = select(sf.by_height, height < sf.contact_height, near > z) and sf.turned
    sf.normal[i, 0] = nx
    sf.normal[i, 1] = ny
    sf.normal[i, 2] = nz
    sf.contact[i] = near_wall
    ux = z
    uy = z
    uz = z
    if nx * nx + ny * ny + nz * nz > sf.n_min * sf.n_min:
        if near_wall:
            cos_theta = sf.cos_theta
            sin_theta = sf.sin_theta
            if sf.dynamic:
                vx = st.v[i, 0]
                vy = st.v[i, 1]
                vz = st.v[i, 2]
                if sf.speed_by_neighbours:  # a second loop, over a contact row's neighbours only
                    vx, vy, vz = fluid_velocity_average(i, n_fluid, nl, st, geo, ker)
                u_cl = contact_line_speed(nx, ny, nz, wx, wy, wz, vx, vy, vz)
                theta = dynamic_contact_angle(sf.ca_per_speed * u_cl, sf.x_advancing, sf.x_receding)
                cos_theta = math.cos(theta)
                sin_theta = math.sin(theta)
            if sf.by_height:    # the angle of a cap of its curvature (last step's) at its height
                cos_theta = contact_cos_at_height(cos_theta, max(height - sf.wall_surface, z),
                                                  sf.kbar[i])
                sin_theta = math.sqrt(like(h, 1.0) - cos_theta * cos_theta)
            ux, uy, uz = contact_angle_normal(nx, ny, nz, wx, wy, wz, cos_theta, sin_theta)
        else:
            ux, uy, uz = unit_vector(nx, ny, nz)
    sf.unit[i, 0] = ux
    sf.unit[i, 1] = uy
    sf.unit[i, 2] = uz


@register_jitable
def curvature_row(i, n_fluid, nl, st, geo, ker, opt, sf):
    """Fluid row i with a unit normal: sf.kappa[i] = the mean curvature at the surface (1/m),
    physics.surface_curvature of div u, the divergence of the unit normal u: the corrected gradient
    over the fluid neighbours that have one, grad u = G A^-1 with G = sum_j V_j (u_j - u_i) (x)
    grad_i W_ij and A = sum_j V_j (x_j - x_i) (x) grad_i W_ij (exact for a linear u on a one-sided
    support; physics.corrected_gradient, which falls back to G where det A < opt.det_min, or
    < sf.det_min_contact at a contact row, sf.contact[i] of :func:`surface_normal_row`). At a
    contact row, whose own and neighbours' u are turned to the contact angle, the turn's part of
    div u is added untouched (physics.contact_curvature, with div of the unturned unit normals,
    :func:`raw_unit_normal`). sf.kbar[i]: div u followed over numerics.curvature_memory capillary
    times (physics.followed_curvature), the depth correction's denominator; this pass advances it,
    once a step. A contact row takes its own div of the unturned normals (no memory: the contact
    line's forces were measured and calibrated so, docs/numerics.md "Contact angle", and with the
    memory the 60 degree sessile drop settled 0.8 degrees higher). 0 without a normal."""
    h = ker.h
    z = like(h, 0.0)
    ux = sf.unit[i, 0]
    uy = sf.unit[i, 1]
    uz = sf.unit[i, 2]
    if ux == z and uy == z and uz == z:
        sf.kappa[i] = z
        sf.kbar[i] = z
        return
    start, nbr = nl
    x = st.x
    rho = st.rho
    period = geo.period
    u = sf.unit
    gsum = _zero9(z)
    asum = gsum
    graw = gsum                 # G of the unturned unit normals (a contact row only)
    contact = sf.contact[i]
    det_min = sf.det_min_contact if contact else opt.det_min
    rix = riy = riz = z         # the unturned unit normal, needed at a contact row only
    if contact:
        rix, riy, riz = raw_unit_normal(sf, i)
    for k in range(start[i], start[i + 1]):
        # no branch (fluid_gradient_row): a wall neighbour, one without a normal, one beyond 2h
        # or at r = 0 add 0 (its volume times 0; pair_distance). sf.unit has fluid rows only: a
        # wall neighbour reads the last one's (times 0)
        j = nbr[k]
        jf = min(j, n_fluid - 1)
        dx, dy, dz, r = separation(x, i, j, period)
        gx, gy, gz = kernel_gradient(dx, dy, dz, pair_distance(r, h), h)
        has_normal = (u[jf, 0] != z) | (u[jf, 1] != z) | (u[jf, 2] != z)
        vol = ker.mass / rho[j] * like(h, (j < n_fluid) & has_normal)
        gsum = add9(gsum, velocity_gradient_pair(vol, u[jf, 0] - ux, u[jf, 1] - uy, u[jf, 2] - uz,
                                                 gx, gy, gz))
        asum = add9(asum, velocity_gradient_pair(vol, -dx, -dy, -dz, gx, gy, gz))
        if contact:
            rjx, rjy, rjz = raw_unit_normal(sf, jf)
            graw = add9(graw, velocity_gradient_pair(vol, rjx - rix, rjy - riy, rjz - riz,
                                                     gx, gy, gz))
    g = corrected_gradient(gsum[0], gsum[1], gsum[2], gsum[3], gsum[4], gsum[5], gsum[6],
                           gsum[7], gsum[8], asum[0], asum[1], asum[2], asum[3], asum[4],
                           asum[5], asum[6], asum[7], asum[8], det_min)
    div = g[0] + g[4] + g[8]
    if contact:
        g = corrected_gradient(graw[0], graw[1], graw[2], graw[3], graw[4], graw[5], graw[6],
                               graw[7], graw[8], asum[0], asum[1], asum[2], asum[3], asum[4],
                               asum[5], asum[6], asum[7], asum[8], det_min)
        kbar = g[0] + g[4] + g[8]      # no memory at the contact line (its calibration's)
        sf.kappa[i] = contact_curvature(div, kbar, sf.depth)
    else:
        kbar = followed_curvature(sf.kbar[i], div, sf.memory_rate)
        sf.kappa[i] = surface_curvature(div, sf.depth, kbar)
    sf.kbar[i] = kbar


@register_jitable
def raw_unit_normal(sf, i):
    """The unit vector of sf.normal[i] (n_i of :func:`surface_normal_row`), not turned to the
    contact angle; (0, 0, 0) where n_i is. (physics.unit_vector, n (1 / |n|), rounds otherwise;
    the stored sessile results of docs/validation.md were computed with this n / |n|.)"""
    nx = sf.normal[i, 0]
    ny = sf.normal[i, 1]
    nz = sf.normal[i, 2]
    n = math.sqrt(nx * nx + ny * ny + nz * nz)
    if n > like(n, 0.0):
        return nx / n, ny / n, nz / n
    return nx, ny, nz


@register_jitable
def surface_force_row(i, st, rt, sf):
    """Fluid row i: dv_i/dt += -2 sigma kappa n_i / rho_i (physics.surface_tension_acceleration)
    with kappa_i the curvature at the surface (:func:`curvature_row`), after the momentum pass."""
    a = surface_tension_acceleration(sf.sigma, sf.kappa[i], st.rho[i], sf.normal[i, 0],
                                     sf.normal[i, 1], sf.normal[i, 2])
    rt.dv[i, 0] += a[0]
    rt.dv[i, 1] += a[1]
    rt.dv[i, 2] += a[2]


@register_jitable
def kick_row(i, half_dt, st, rt, mat, opt):
    """Half kick of v, rho (continuity density) and tau (a polymer; log c with log-conformation)
    of fluid particle i."""
    for a in range(3):
        st.v[i, a] += half_dt * rt.dv[i, a]
    if opt.kick_rho:
        st.rho[i] += half_dt * rt.drho[i]
    if opt.polymer:
        d = rt.dtau
        if opt.log_conformation:
            log_conformation_kick(st.tau, i, half_dt, d[i, 0], d[i, 1], d[i, 2], d[i, 3],
                                  d[i, 4], d[i, 5], mat)
        else:
            for a in range(6):
                st.tau[i, a] += half_dt * d[i, a]


@register_jitable
def wall_kick_row(k, n_fluid, half_dt, st, rt, mat, opt):
    """Half kick of the wall-on polymer stress of wall-on particle n_fluid + k (constitutive)."""
    i = n_fluid + k
    d = rt.dtau_wall
    if opt.log_conformation:
        log_conformation_kick(st.tau, i, half_dt, d[k, 0], d[k, 1], d[k, 2], d[k, 3], d[k, 4],
                              d[k, 5], mat)
    else:
        for a in range(6):
            st.tau[i, a] += half_dt * d[k, a]


@register_jitable
def drift_row(i, dt, st):
    """x_i += dt v_i."""
    for a in range(3):
        st.x[i, a] += dt * st.v[i, a]


@register_jitable
def wrap_row(i, x, geo):
    """Put particle i back into the periodic box [origin, origin + period) along each periodic axis."""
    for a in range(3):
        if geo.period[a] > like(geo.period[a], 0.0):
            x[i, a] -= geo.period[a] * like(x[i, a], math.floor((x[i, a] - geo.origin[a])
                                                                / geo.period[a]))


@register_jitable
def displacement2_row(i, x, x_ref, period):
    """|x_i - x_ref_i|^2 (m^2), the nearest image along periodic axes."""
    dx = minimum_image(x[i, 0] - x_ref[i, 0], period[0])
    dy = minimum_image(x[i, 1] - x_ref[i, 1], period[1])
    dz = minimum_image(x[i, 2] - x_ref[i, 2], period[2])
    return dx * dx + dy * dy + dz * dz
