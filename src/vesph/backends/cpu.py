"""CPU backend: numba ``prange`` loops over the rows of :mod:`vesph.rows`, on the host arrays.

Nothing here computes physics: each pass loops over its rows and calls the one row body of
:mod:`vesph.rows` that the CUDA backend calls too. What is the CPU's own: the Verlet neighbour
list of :mod:`vesph.neighbours` (radius 2h + skin, rebuilt when a particle has moved skin / 2),
and the half-pair passes, which evaluate each fluid-fluid pair once and add its term to both
rows (Newton's third law) through fixed row chunks' scratch bands, so that the sums do not
depend on the thread count. Arguments are the named tuples of :mod:`vesph.params`.
"""

import numba as nb
import numpy as np

from .. import rows
from ..neighbours import build_neighbour_list, build_point_list, half_pair_list
from ..params import Neighbours
from ..branchless import select
from ..fastpow import pow_pos
from ..physics import (add9, artificial_stress_factor, density_diffusion_pair, hydrostatic_density_step, kernel_dwdr,
                       kernel_w, like, separation, velocity_gradient_pair)

# The full-list pair passes are compiled so that LLVM vectorises their neighbour loops (the rows
# write their options as selects): error_model "numpy" (no division check, which is a branch per
# pair) and the fast-math flags that let a sum be reordered (reassoc) and a multiply-add be fused
# (contract). Round-off only (docs/performance.md). Not "nnan" / "ninf": a NaN must still reach
# the blow-up check. Not "nsz" (nor "arcp"): with it, a run whose passes were compiled in this
# process and one that loaded them from numba's cache differed at round-off (measured), which
# breaks the bitwise resume of a run.
VECTOR_MATH = {"reassoc", "contract"}
# Every pass of this backend is compiled with them, not only the pair passes: a per-particle body
# (the stress rate) gives the same bits whichever pass calls it (tests/test_half_pairs.py).
PASS_OPTIONS = dict(parallel=True, cache=True, error_model="numpy", fastmath=VECTOR_MATH)

# The options this backend runs (see vesph.backends.SUPPORTED): all of them.
SUPPORTS = {"periodic": True, "fang2006": True, "wall_velocity=mirror": True,
            "wall_polymer_stress=constitutive": True, "half_pairs": True,
            "shifting": True, "artificial_stress_frame=principal": True,
            **{f"model={m}": True for m in ("ptt-exponential", "giesekus", "fene-p", "fene-cr")}}


@nb.njit(**PASS_OPTIONS)
def pressure_pass(n_fluid, st, mat, opt):
    """rows.pressure_row for the fluid."""
    for i in nb.prange(n_fluid):
        rows.pressure_row(i, st, mat, opt)


@nb.njit(**PASS_OPTIONS)
def kernel_sums_pass(n_fluid, nl, x, period, rho, ker, mass_sum, volume_sum):
    """rows.kernel_sums_row for the fluid, into mass_sum and volume_sum (n_fluid,)."""
    for i in nb.prange(n_fluid):
        num, den = rows.kernel_sums_row(i, nl, x, period, rho, ker)
        mass_sum[i] = num
        volume_sum[i] = den


@nb.njit(**PASS_OPTIONS)
def fang_wall_pass(first_wall, pl, st, geo, wl, ker, mat, opt):
    """rows.fang_row for every wall particle (pl: the mirror points' fluid neighbours)."""
    for k in nb.prange(wl.fang_mirror.shape[0]):
        rows.fang_row(k, first_wall, pl, st, geo, wl, ker, mat, opt)


@nb.njit(**PASS_OPTIONS)
def mirror_velocity_pass(first_out, pl, st, geo, wl, ker):
    """rows.mirror_velocity_row for every wall-out particle (pl: its mirror point's fluid neighbours)."""
    for k in nb.prange(wl.out_mirror.shape[0]):
        rows.mirror_velocity_row(k, first_out, pl, wl.out_mirror, st, geo, ker)


@nb.njit(**PASS_OPTIONS)
def gradient_pass(n_fluid, n_rows, nl, st, rt, geo, wl, ker, mat, opt):
    """rows.fluid_gradient_row for the fluid rows and rows.wall_on_row for rows n_fluid .. n_rows-1."""
    # two loops: each is split evenly between the threads (one loop over both gave one thread
    # all the fluid and the other the mostly idle wall)
    for i in nb.prange(n_fluid):
        rows.fluid_gradient_row(i, n_fluid, nl, st, rt, geo, ker, mat, opt)
    for i in nb.prange(n_fluid, n_rows):
        rows.wall_on_row(i, n_fluid, nl, st, geo, wl, ker, mat, opt)


@nb.njit(**PASS_OPTIONS)
def advanced_pressure_pass(n_fluid, st, rt, mat, opt):
    """rows.advanced_pressure_row for the fluid (numerics.pressure_density = "advanced")."""
    for i in nb.prange(n_fluid):
        rows.advanced_pressure_row(i, st, rt, mat, opt)


@nb.njit(**PASS_OPTIONS)
def wall_on_pass(n_fluid, n_rows, nl, st, geo, wl, ker, mat, opt):
    """rows.wall_on_row for rows n_fluid .. n_rows-1: the gradient pass's wall loop, on its own
    after the advanced pressure (Simulation.gradient_rows)."""
    for i in nb.prange(n_fluid, n_rows):
        rows.wall_on_row(i, n_fluid, nl, st, geo, wl, ker, mat, opt)


@nb.njit(**PASS_OPTIONS)
def copy_wall_out_pass(first_out, link, st):
    """rows.copy_wall_out_row for every wall-out particle."""
    for k in nb.prange(link.shape[0]):
        rows.copy_wall_out_row(k, first_out, link, st)


@nb.njit(**PASS_OPTIONS)
def stress_pass(n, st, mat, opt):
    """rows.stress_row for particles 0 .. n-1."""
    for i in nb.prange(n):
        rows.stress_row(i, st, mat, opt)


@nb.njit(**PASS_OPTIONS)
def momentum_pass(n_fluid, nl, st, rt, geo, ker, mat, opt):
    """rows.momentum_row for the fluid (every listed pair, from both sides)."""
    for i in nb.prange(n_fluid):
        rows.momentum_row(i, n_fluid, nl, st, rt, geo, ker, mat, opt)


@nb.njit(**PASS_OPTIONS)
def surface_normal_pass(n_fluid, nl, st, geo, ker, wl, sf):
    """rows.surface_normal_row over the fluid (fluid.surface_tension)."""
    for i in nb.prange(n_fluid):
        rows.surface_normal_row(i, n_fluid, nl, st, geo, ker, wl, sf)


@nb.njit(**PASS_OPTIONS)
def curvature_pass(n_fluid, nl, st, geo, ker, opt, sf):
    """rows.curvature_row over the fluid, after every normal is known."""
    for i in nb.prange(n_fluid):
        rows.curvature_row(i, n_fluid, nl, st, geo, ker, opt, sf)


@nb.njit(**PASS_OPTIONS)
def surface_force_pass(n_fluid, st, rt, sf):
    """rows.surface_force_row over the fluid, after the momentum pass."""
    for i in nb.prange(n_fluid):
        rows.surface_force_row(i, st, rt, sf)


@nb.njit(**PASS_OPTIONS)
def wall_stress_rate_pass(n_fluid, st, rt, wl, mat, opt):
    """rows.wall_stress_rate_row for every wall-on particle (constitutive wall-on stress)."""
    for k in nb.prange(rt.dtau_wall.shape[0]):
        rows.wall_stress_rate_row(k, n_fluid, st, rt, wl, mat, opt)


@nb.njit(**PASS_OPTIONS)
def kick_pass(n_fluid, half_dt, st, rt, mat, opt):
    """rows.kick_row for the fluid and rows.wall_kick_row for the constitutive wall-on stress."""
    for i in nb.prange(n_fluid):
        rows.kick_row(i, half_dt, st, rt, mat, opt)
    for k in nb.prange(rt.dtau_wall.shape[0]):
        rows.wall_kick_row(k, n_fluid, half_dt, st, rt, mat, opt)


@nb.njit(**PASS_OPTIONS)
def drift_pass(n_fluid, dt, st, geo, periodic):
    """rows.drift_row, then (periodic) rows.wrap_row, for the fluid."""
    for i in nb.prange(n_fluid):
        rows.drift_row(i, dt, st)
    if periodic:
        for i in nb.prange(n_fluid):
            rows.wrap_row(i, st.x, geo)


@nb.njit(**PASS_OPTIONS)
def shift_field_pass(n_fluid, st, mat, field):
    """rows.shift_field_row for the fluid: psi = log c, the field the shift corrects with
    log-conformation."""
    for i in nb.prange(n_fluid):
        rows.shift_field_row(i, st, mat, field)


@nb.njit(**PASS_OPTIONS)
def shift_pass(n_fluid, nl, st, geo, ker, mat, opt, wl, shift, field, dr, dphi, periodic):
    """rows.shifting_row for the fluid (every shift from the unshifted state), then
    rows.apply_shift_row and (periodic) rows.wrap_row. field: st.tau, or psi of
    :func:`shift_field_pass` with log-conformation."""
    for i in nb.prange(n_fluid):
        rows.shifting_row(i, n_fluid, nl, st, geo, ker, opt, wl, shift, field, dr, dphi)
    for i in nb.prange(n_fluid):
        rows.apply_shift_row(i, st, mat, opt, shift, field, dr, dphi)
    if periodic:
        for i in nb.prange(n_fluid):
            rows.wrap_row(i, st.x, geo)


@nb.njit(**PASS_OPTIONS)
def max_displacement(n_fluid, x, x_ref, period):
    """Largest |x_i - x_ref_i| over the fluid, m (nearest image along periodic axes)."""
    d2 = 0.0
    for i in nb.prange(n_fluid):
        d2 = max(d2, rows.displacement2_row(i, x, x_ref, period))
    return np.sqrt(d2)


# --------------------------------------------------------------------------------------------
# Half-pair passes: each fluid-fluid pair once (CPU only; on the GPU a pair's two terms would
# race, and one thread per row needs no scratch)
# --------------------------------------------------------------------------------------------

GRADIENT_COLUMNS = 19     # gradient_pass_half's scratch: L (9), M (9), d rho/dt (1) of a row


@nb.njit(**PASS_OPTIONS)
def _reduce_bands(n_fluid, bounds, band_off, band_end, buf, dv, st, rt, geo, mat, opt):
    """The second half of a half-pair momentum pass: dv_i = g + the entries of row i in the
    chunks' bands of buf, in chunk order (:func:`momentum_pass_half`); then d tau_i/dt."""
    n_chunks = bounds.shape[0] - 1
    for i in nb.prange(n_fluid):
        ax = geo.gravity[0]
        ay = geo.gravity[1]
        az = geo.gravity[2]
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
        if opt.polymer:
            rows.stress_rate_row(i, st, rt, mat, opt)


@nb.njit(**PASS_OPTIONS)
def momentum_pass_half(n_fluid, hl, st, rt, geo, ker, mat, opt):
    """:func:`momentum_pass` with each fluid-fluid pair evaluated once: the same dv and dtau up to
    round-off (the order of the sums).

    hl = (hstart, hnbr, bounds, band_off, band_end, buf): :func:`vesph.neighbours.half_pair_list`
    and the (n, 3) scratch. Chunk ch of the fixed row chunks ``bounds`` adds its pairs' terms to
    its band buf[band_off[ch]:band_off[ch + 1]] (rows bounds[ch] .. band_end[ch] - 1): +a to row
    i, -a to row j; then dv_i = g + the bands' entries of i in chunk order.
    """
    hstart, hnbr, bounds, band_off, band_end, buf = hl
    # the arrays out of their tuples once, here (see vesph.rows: per pair it costs); and a
    # setitem on rt.dv inside prange itself was lost (numba 0.6x parfors)
    x, v, rho, p, _, _, s, R, has_tension = st
    period = geo.period
    dv = rt.dv
    h = ker.h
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
                a = rows.pair_acceleration(i, j, dx, dy, dz, r, n_fluid, v, rho, p, s, R,
                                           has_tension, ker, mat, opt)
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
    _reduce_bands(n_fluid, bounds, band_off, band_end, buf, dv, st, rt, geo, mat, opt)


@nb.njit(error_model="numpy", fastmath=VECTOR_MATH, cache=True)
def stress_factor_row(kfn, lo, hi, w_dx, n_exp):
    """kfn[lo:hi] = (kfn / w_dx)^n_exp in place (W_ij in, f_ij^n of eq. 13 out): one loop that
    LLVM vectorises (vesph.fastpow; error_model "numpy": no division check in the loop)."""
    seg = kfn[lo:hi]     # indices from 0 (a range(lo, hi) index may be negative: not vectorised)
    for k in range(seg.shape[0]):
        seg[k] = pow_pos(seg[k] / w_dx, n_exp)


@nb.njit(**PASS_OPTIONS)
def pair_cache_pass(hl, x, period, ker, use_art, kgf, kfn):
    """The pair cache of :func:`momentum_pass_cached` for the positions x, entry k of the half
    list hl: kgf[k] = dW/dr / r (1/m^5; 0 beyond 2h) and, with use_art, kfn[k] = f_ij^n of eq. 13
    (1 beyond 2h: never used). Straight loops over each row, which LLVM vectorises (f^n by
    vesph.fastpow): the kernel once per pair and step, without the half-pair gradient pass."""
    hstart, hnbr, bounds = hl[0], hl[1], hl[2]
    h = ker.h
    w_dx = ker.w_dx
    n_exp = ker.n_exp
    z = like(h, 0.0)
    one = like(h, 1.0)
    support = like(h, 2.0) * h
    for ch in nb.prange(bounds.shape[0] - 1):
        for i in range(bounds[ch], bounds[ch + 1]):
            # row i's slices, indexed from 0; the distances first (a gather), then the kernel
            # in loops over contiguous slices only: LLVM vectorises those (a store in a loop with
            # gathers is not, it cannot bound the gathered addresses to rule out aliasing)
            lo, hi = hstart[i], hstart[i + 1]
            nbr, gf, fn = hnbr[lo:hi], kgf[lo:hi], kfn[lo:hi]
            for k in range(gf.shape[0]):
                gf[k] = separation(x, i, nbr[k], period)[3]
            # one loop for both with use_art (a third pass over the slice measured 10% slower)
            if use_art:
                for k in range(gf.shape[0]):
                    r = gf[k]
                    inside = r < support
                    gf[k] = select(inside, kernel_dwdr(r, h) / r, z)
                    fn[k] = select(inside, artificial_stress_factor(kernel_w(r, h), w_dx, n_exp),
                                   one)
            else:
                for k in range(gf.shape[0]):
                    r = gf[k]
                    gf[k] = select(r < support, kernel_dwdr(r, h) / r, z)


@nb.njit(**PASS_OPTIONS)
def momentum_pass_cached(n_fluid, hl, st, rt, geo, ker, mat, opt, kgf, kfn):
    """:func:`momentum_pass_half` with the kernel of each pair taken from the cache that
    :func:`pair_cache_pass` (or, with half_pairs = "all", :func:`gradient_pass_half`) filled for
    these positions in this rate evaluation (grad W =
    kgf x_ij, the same bits; f_ij^n = kfn, vesph.fastpow's): no sqrt, kernel or pow per pair.
    The same dv and dtau up to round-off (f^n's)."""
    hstart, hnbr, bounds, band_off, band_end, buf = hl
    x, v, rho, p, _, _, s, R, has_tension = st    # out of their tuples once (momentum_pass_half)
    period = geo.period
    dv = rt.dv
    h = ker.h
    z = like(h, 0.0)
    use_art = opt.use_art
    n_chunks = bounds.shape[0] - 1
    for ch in nb.prange(n_chunks):
        off = band_off[ch] - bounds[ch]
        for q in range(band_off[ch], band_off[ch + 1]):
            buf[q, 0] = z
            buf[q, 1] = z
            buf[q, 2] = z
        for i in range(bounds[ch], bounds[ch + 1]):
            ax = z
            ay = z
            az = z
            tension_i = has_tension[i]
            for k in range(hstart[i], hstart[i + 1]):
                f = kgf[k]
                if f == z:      # beyond 2h (within it dW/dr < 0)
                    continue
                j = hnbr[k]
                dx, dy, dz, _ = separation(x, i, j, period)
                fn = z
                if use_art and (tension_i or has_tension[j]):
                    fn = kfn[k]
                a = rows.pair_acceleration_g(i, j, dx, dy, dz, f * dx, f * dy, f * dz, fn, n_fluid,
                                             v, rho, p, s, R, ker, mat, opt)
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
    _reduce_bands(n_fluid, bounds, band_off, band_end, buf, dv, st, rt, geo, mat, opt)


@nb.njit(**PASS_OPTIONS)
def gradient_pass_half(n_fluid, n_rows, nl, hl, gbuf, st, rt, geo, wl, ker, mat, opt, kgf, kfn):
    """:func:`gradient_pass` with each fluid-fluid pair evaluated once: the same L, drho (and
    wall-on rows) up to round-off. hl as in :func:`momentum_pass_half`; gbuf (n,
    GRADIENT_COLUMNS) scratch. For the pair (i, j), j > i, both fluid, with g = grad_i W_ij:
    continuity m v_ij . g for both; diffusion with (rho_i, rho_j, V_j) for i and (rho_j, rho_i,
    V_i) for j; L and M: velocity_gradient_pair with V_i for j. Wall neighbours add to the fluid
    row only; the correction is applied to each row's total after the reduction.

    The pair cache for :func:`momentum_pass_cached` (the kernel once per pair and step), entry k
    of the half list hl: kgf[k] = dW/dr / r (1/m^5; 0 beyond 2h) and, with opt.use_art,
    kfn[k] = f_ij^n (eq. 13); both of at least hl's length.
    """
    hstart, hnbr, bounds, band_off, band_end, _ = hl
    buf = gbuf
    L = st.L        # as in momentum_pass_half: the arrays out of their tuples once
    drho = rt.drho
    x = st.x
    v = st.v
    period = geo.period
    h = ker.h
    mass = ker.mass
    rho = st.rho
    w_dx = ker.w_dx
    n_exp = ker.n_exp
    z = like(h, 0.0)
    support = like(h, 2.0) * h
    n_chunks = bounds.shape[0] - 1
    for ch in nb.prange(n_chunks):
        off = band_off[ch] - bounds[ch]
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
                    kgf[k] = z
                    if opt.use_art:
                        kfn[k] = w_dx   # f = 1: a placeholder, never used
                    continue
                dwdr = kernel_dwdr(r, h)
                f = dwdr / r            # as physics.kernel_gradient
                kgf[k] = f
                if opt.use_art:
                    kfn[k] = kernel_w(r, h)
                dc, lt, mt, gx, gy, gz, vx, vy, vz = rows.gradient_pair_g(i, j, dx, dy, dz, f * dx,
                                                                          f * dy, f * dz, v, rho,
                                                                          ker, opt)
                fluid_j = j < n_fluid
                if opt.wall_own_velocity and not fluid_j:
                    dc = rows.continuity_pair(mass, v[i, 0], v[i, 1], v[i, 2], f * dx, f * dy,
                                              f * dz)
                d += dc
                vol = mass / rho[j]
                dh = z
                if opt.delta > z and fluid_j:
                    if opt.diffusion_hydrostatic:
                        dh = hydrostatic_density_step(mat.rho0, mat.c, geo.gravity, dx, dy, dz)
                    d += density_diffusion_pair(opt.delta, h, mat.c, rho[i], rho[j], dh, vol, r,
                                                dwdr)
                lsum = add9(lsum, lt)
                if opt.correct:
                    msum = add9(msum, mt)
                if fluid_j:
                    q = off + j
                    dj = dc
                    if opt.delta > z:
                        dj += density_diffusion_pair(opt.delta, h, mat.c, rho[j], rho[i], -dh,
                                                     vol_i, r, dwdr)
                    buf[q, 18] += dj
                    lj = velocity_gradient_pair(vol_i, -vx, -vy, -vz, gx, gy, gz)
                    for a in range(9):
                        buf[q, a] += lj[a]
                    if opt.correct:
                        mj = velocity_gradient_pair(vol_i, -dx, -dy, -dz, gx, gy, gz)
                        for a in range(9):
                            buf[q, 9 + a] += mj[a]
            q = off + i
            for a in range(9):
                buf[q, a] += lsum[a]
                buf[q, 9 + a] += msum[a]
            buf[q, 18] += d
            if opt.use_art:
                stress_factor_row(kfn, hstart[i], hstart[i + 1], w_dx, n_exp)
    for i in nb.prange(n_fluid, n_rows):
        rows.wall_on_row(i, n_fluid, nl, st, geo, wl, ker, mat, opt)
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
        rows._store_gradient(i, lsum, msum, opt.correct, opt.det_min, L)
        drho[i] = d


SHIFT_COLUMNS = 33        # shift_pass_half's scratch: rows.shifting_sums_pair (12), grad rho (3), grad tau (18)


@nb.njit(**PASS_OPTIONS)
def shift_pass_half(n_fluid, hl, sbuf, st, geo, ker, mat, opt, wl, shift, field, dr, dphi,
                    periodic):
    """:func:`shift_pass` with each fluid-fluid pair evaluated once: the same dr and dphi up to
    round-off. hl as in :func:`momentum_pass_half`; sbuf (n, SHIFT_COLUMNS) scratch. For the pair
    (i, j), j > i, both fluid, with g = grad_i W_ij: row i takes the terms of rows.shifting_row
    with w = V_j g, row j those with u = V_i g and grad_j W_ji = -g: minus the first six of
    rows.shifting_sums_pair (fw u, u), the same m terms (x_ji (x) -g = x_ij (x) g) and the same
    corrections ((phi_i - phi_j) (-g) = (phi_j - phi_i) g). Wall neighbours add to the fluid row
    only. Then rows.store_shift, rows.apply_shift_row and (periodic) rows.wrap_row."""
    hstart, hnbr, bounds, band_off, band_end, _ = hl
    buf = sbuf
    x = st.x
    rho = st.rho
    period = geo.period
    mass = ker.mass
    z = like(ker.h, 0.0)
    support = like(ker.h, 2.0) * ker.h
    correct = shift.correct
    polymer = opt.polymer and correct
    n_chunks = bounds.shape[0] - 1
    for ch in nb.prange(n_chunks):
        off = band_off[ch] - bounds[ch]
        for q in range(band_off[ch], band_off[ch + 1]):
            for a in range(SHIFT_COLUMNS):
                buf[q, a] = z
        for i in range(bounds[ch], bounds[ch + 1]):
            sums = (z, z, z, z, z, z, z, z, z, z, z, z)
            rx = ry = rz = z
            gtau = (z, z, z, z, z, z, z, z, z, z, z, z, z, z, z, z, z, z)
            vol_i = mass / rho[i]
            for k in range(hstart[i], hstart[i + 1]):
                j = hnbr[k]
                dx, dy, dz, r = separation(x, i, j, period)
                if r >= support or r == z:
                    continue
                gx, gy, gz, fw = rows.shifting_kernel(dx, dy, dz, r, ker)
                vol = rows.shift_wall_volume(mass / rho[j], j, n_fluid, opt, wl)
                wx = vol * gx
                wy = vol * gy
                wz = vol * gz
                sums = rows.add12(sums, rows.shifting_sums_pair(dx, dy, dz, wx, wy, wz, fw))
                if j >= n_fluid:
                    continue
                q = off + j
                ux = vol_i * gx
                uy = vol_i * gy
                uz = vol_i * gz
                t = rows.shifting_sums_pair(dx, dy, dz, ux, uy, uz, fw)
                # constant indices: a loop index into a tuple costs a stack copy per pair
                buf[q, 0] -= t[0]; buf[q, 1] -= t[1]; buf[q, 2] -= t[2]
                buf[q, 3] -= t[3]; buf[q, 4] -= t[4]; buf[q, 5] -= t[5]
                buf[q, 6] += t[6]; buf[q, 7] += t[7]; buf[q, 8] += t[8]
                buf[q, 9] += t[9]; buf[q, 10] += t[10]; buf[q, 11] += t[11]
                if correct:
                    dp = rho[j] - rho[i]
                    rx += dp * wx
                    ry += dp * wy
                    rz += dp * wz
                    buf[q, 12] += dp * ux
                    buf[q, 13] += dp * uy
                    buf[q, 14] += dp * uz
                    if polymer:
                        gtau = rows.add18(gtau, rows.field_gradient_pair(field, i, j, wx, wy, wz))
                        t = rows.field_gradient_pair(field, i, j, ux, uy, uz)
                        buf[q, 15] += t[0]; buf[q, 16] += t[1]; buf[q, 17] += t[2]
                        buf[q, 18] += t[3]; buf[q, 19] += t[4]; buf[q, 20] += t[5]
                        buf[q, 21] += t[6]; buf[q, 22] += t[7]; buf[q, 23] += t[8]
                        buf[q, 24] += t[9]; buf[q, 25] += t[10]; buf[q, 26] += t[11]
                        buf[q, 27] += t[12]; buf[q, 28] += t[13]; buf[q, 29] += t[14]
                        buf[q, 30] += t[15]; buf[q, 31] += t[16]; buf[q, 32] += t[17]
            q = off + i
            for a in range(12):
                buf[q, a] += sums[a]
            buf[q, 12] += rx
            buf[q, 13] += ry
            buf[q, 14] += rz
            for a in range(18):
                buf[q, 15 + a] += gtau[a]
    for i in nb.prange(n_fluid):
        own = 0         # the row of i in its own chunk's band holds the total (no other i writes it)
        while bounds[own + 1] <= i:
            own += 1
        p = band_off[own] - bounds[own] + i
        for ch in range(own):
            if i < band_end[ch]:
                q = band_off[ch] - bounds[ch] + i
                for a in range(SHIFT_COLUMNS):
                    buf[p, a] += buf[q, a]
        t = buf[p]
        rows.store_shift(i, shift, (t[0], t[1], t[2], t[3], t[4], t[5], t[6], t[7], t[8], t[9],
                                    t[10], t[11]), t[12], t[13], t[14],
                         (t[15], t[16], t[17], t[18], t[19], t[20], t[21], t[22], t[23], t[24],
                          t[25], t[26], t[27], t[28], t[29], t[30], t[31], t[32]), dr, dphi)
    for i in nb.prange(n_fluid):
        rows.apply_shift_row(i, st, mat, opt, shift, field, dr, dphi)
    if periodic:
        for i in nb.prange(n_fluid):
            rows.wrap_row(i, st.x, geo)


# --------------------------------------------------------------------------------------------
# The backend object: the passes of vesph.scheme on the host arrays of a Simulation
# --------------------------------------------------------------------------------------------

LIST_CELL_DIVISIONS = 3   # the neighbour search's cells: radius / 3 (vesph.neighbours.build_neighbour_list;
                          # one scan at dx = 5e-4, one thread: 108 ms with cells of the radius, 81 with / 2, 69 with / 3)
MOMENTUM_CHUNKS = 16      # row chunks of the half-pair passes: fixed, so that results do not
                          # depend on the number of threads; more than the threads, for balance


_M_TRIM_THRESHOLD = -1      # glibc's mallopt parameters (malloc.h)
_M_MMAP_THRESHOLD = -3
_malloc_tuned = False


def keep_freed_memory():
    """Ask glibc's malloc to keep freed blocks up to 32 MiB in the heap instead of giving them back
    to the system (mallopt M_MMAP_THRESHOLD, M_TRIM_THRESHOLD), once per process: the neighbour
    lists (about 17 MiB at dx = 5e-4) are allocated afresh at every rebuild, and fresh pages from the
    system are zeroed by the kernel at their first touch. Measured at dx = 5e-4, 2 threads: a
    rebuild of the lists 103 -> 73 ms (median of 5). Nothing happens where glibc is not the C
    library. Larger arrays are always mapped afresh (glibc's limit)."""
    global _malloc_tuned
    if _malloc_tuned:
        return
    _malloc_tuned = True
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt(_M_MMAP_THRESHOLD, 32 * 2**20)
        libc.mallopt(_M_TRIM_THRESHOLD, 2**30)
    except (OSError, AttributeError):
        pass


class CpuBackend:
    """Runs the passes of :func:`vesph.scheme.rate_passes` on the CPU.

    The state is the Simulation's host arrays (its ``st``, ``rt`` tuples); this object holds the
    Verlet lists: ``nl`` (fluid and wall-on rows), ``pl_fang`` / ``pl_out`` (the fluid neighbours
    of the fang2006 and wall-out mirror points), ``hl`` (the half list of the fluid rows).
    """

    name = "cpu"

    def __init__(self, sim):
        keep_freed_memory()
        self.sim = sim
        self.nl = None
        self.hl = None
        self.pl_fang = self.pl_out = None
        self._gbuf = self._sbuf = None
        self._kgf = self._kfn = None
        nf = sim.n_fluid
        self._mass_sum = np.zeros(nf, sim.dtype)
        self._volume_sum = np.zeros(nf, sim.dtype)

    # -- memory: the host arrays are the state -----------------------------------------------
    def upload(self, names=None):
        """Nothing to do: the Simulation's arrays are the state."""

    def download(self, names=None):
        """Nothing to do: the Simulation's arrays are the state."""

    def synchronize(self):
        """Nothing to do: every pass has finished when it returns."""

    # -- the passes of vesph.scheme -----------------------------------------------------------
    def neighbours(self, force=False):
        """Rebuild the Verlet lists (radius 2h + skin) once a fluid particle has moved skin / 2."""
        s = self.sim
        if (not force and self.nl is not None
                and max_displacement(s.n_fluid, s.x, s.x_ref, s.period) < 0.5 * s.skin):
            return
        s.before_rebuild()
        nf = s.n_fluid
        s.x_ref[:] = s.x[:nf]
        radius = 2.0 * s.h + s.skin
        hint = None if self.nl is None else np.diff(self.nl.start)
        start, nbr = build_neighbour_list(s.x, s.kind, nf, s.list_rows, radius,
                                          radius / LIST_CELL_DIVISIONS, s.box_origin, s.period,
                                          hint)
        self.nl = Neighbours(start, nbr)
        if s.half_momentum:     # each fluid-fluid pair once
            hstart, hnbr, bounds, band_off, band_end = half_pair_list(nf, start, nbr,
                                                                      MOMENTUM_CHUNKS)
            if self.hl is None or self.hl[-1].shape[0] < band_off[-1]:
                buf = np.empty((int(band_off[-1] * 1.25) + 64, 3), s.dtype)   # grows rarely
            else:
                buf = self.hl[-1]
            self.hl = (hstart, hnbr, bounds, band_off, band_end, buf)
        fluid = np.arange(nf, dtype=np.int64)
        if s.fang:      # the mirror points' fluid neighbours, with the same radius and skin
            self.pl_fang = Neighbours(*build_point_list(s.wl.fang_mirror, s.x, fluid, radius,
                                                        s.box_origin, s.period))
        if s.wall_mirror:
            self.pl_out = Neighbours(*build_point_list(s.wl.out_mirror, s.x, fluid, radius,
                                                       s.box_origin, s.period))
        s.n_neighbour_builds += 1

    def kernel_sums(self):
        s = self.sim
        kernel_sums_pass(s.n_fluid, self.nl, s.x, s.period, s.rho, s.ker, self._mass_sum,
                         self._volume_sum)
        return self._mass_sum, self._volume_sum

    def summation_density(self):
        s = self.sim
        num, _ = self.kernel_sums()
        s.rho[: s.n_fluid] = num * s.typed(s.summation_scale)

    def pressure(self):
        s = self.sim
        pressure_pass(s.n_fluid, s.st, s.mat, s.opt)

    def fang_wall(self):
        s = self.sim
        fang_wall_pass(s.n_fluid, self.pl_fang, s.st, s.geo, s.wl, s.ker, s.mat, s.opt)

    def mirror_velocity(self):
        s = self.sim
        mirror_velocity_pass(s.n_rows, self.pl_out, s.st, s.geo, s.wl, s.ker)

    def gradient(self):
        s = self.sim
        if s.half_gradient:
            gradient_pass_half(s.n_fluid, s.gradient_rows, self.nl, self.hl, self._gradient_scratch(),
                               s.st, s.rt, s.geo, s.wl, s.ker, s.mat, s.opt, *self._pair_cache())
        else:
            gradient_pass(s.n_fluid, s.gradient_rows, self.nl, s.st, s.rt, s.geo, s.wl, s.ker, s.mat,
                          s.opt)

    def advanced_pressure(self):
        s = self.sim
        advanced_pressure_pass(s.n_fluid, s.st, s.rt, s.mat, s.opt)

    def wall_on(self):
        s = self.sim
        wall_on_pass(s.n_fluid, s.list_rows, self.nl, s.st, s.geo, s.wl, s.ker, s.mat, s.opt)

    def copy_wall_out(self):
        s = self.sim
        copy_wall_out_pass(s.n_rows, s.wl.link, s.st)

    def stress(self):
        s = self.sim
        stress_pass(s.x.shape[0], s.st, s.mat, s.opt)

    def momentum(self):
        s = self.sim
        if s.half_gradient:         # the kernel of each pair from the gradient pass
            momentum_pass_cached(s.n_fluid, self.hl, s.st, s.rt, s.geo, s.ker, s.mat, s.opt,
                                 *self._pair_cache())
        elif s.half_momentum:       # the kernel of each pair of the half list, vectorised
            kgf, kfn = self._pair_cache()
            pair_cache_pass(self.hl, s.x, s.period, s.ker, s.opt.use_art, kgf, kfn)
            momentum_pass_cached(s.n_fluid, self.hl, s.st, s.rt, s.geo, s.ker, s.mat, s.opt, kgf,
                                 kfn)
        else:
            momentum_pass(s.n_fluid, self.nl, s.st, s.rt, s.geo, s.ker, s.mat, s.opt)

    def surface_normal(self):
        s = self.sim
        surface_normal_pass(s.n_fluid, self.nl, s.st, s.geo, s.ker, s.wl, s.sf)

    def curvature(self):
        s = self.sim
        curvature_pass(s.n_fluid, self.nl, s.st, s.geo, s.ker, s.opt, s.sf)

    def surface_force(self):
        s = self.sim
        surface_force_pass(s.n_fluid, s.st, s.rt, s.sf)

    def wall_stress_rate(self):
        s = self.sim
        wall_stress_rate_pass(s.n_fluid, s.st, s.rt, s.wl, s.mat, s.opt)

    # -- the stages of the step ---------------------------------------------------------------
    def kick(self, half_dt):
        s = self.sim
        kick_pass(s.n_fluid, s.typed(half_dt), s.st, s.rt, s.mat, s.opt)

    def drift(self, dt):
        s = self.sim
        drift_pass(s.n_fluid, s.typed(dt), s.st, s.geo, s.periodic)

    def shift(self):
        """numerics.shifting: every fluid particle shifted (shift_pass), on the list that
        Simulation.step has brought up to date after the drift."""
        s = self.sim
        field = s.tau
        if s.shift_field.shape[0]:          # log-conformation: the shift corrects psi = log c
            field = s.shift_field
            shift_field_pass(s.n_fluid, s.st, s.mat, field)
        wl = s.wl if s.opt.wall_wetted else None    # None: the loops without the dry wall's weights
        if s.half_gradient:
            shift_pass_half(s.n_fluid, self.hl, self._shift_scratch(), s.st, s.geo, s.ker, s.mat,
                            s.opt, wl, s.shift, field, s.dr, s.dphi, s.periodic)
        else:
            shift_pass(s.n_fluid, self.nl, s.st, s.geo, s.ker, s.mat, s.opt, wl, s.shift, field,
                       s.dr, s.dphi, s.periodic)

    def density_filter(self):
        """Shepard filter: rho_i = sum_j m_j W_ij / sum_j (m_j / rho_j) W_ij."""
        s = self.sim
        num, den = self.kernel_sums()
        s.rho[: s.n_fluid] = num / den

    def _pair_cache(self):
        """(kgf, kfn): the pair cache of gradient_pass_half, one entry per pair of the half list."""
        need = self.hl[1].shape[0]
        if self._kgf is None or self._kgf.shape[0] < need:
            n = int(need * 1.1) + 64                                      # grows rarely
            self._kgf = np.empty(n, self.sim.dtype)
            self._kfn = np.empty(n if self.sim.opt.use_art else 0, self.sim.dtype)
        return self._kgf, self._kfn

    def _shift_scratch(self):
        need = int(self.hl[3][-1])
        if self._sbuf is None or self._sbuf.shape[0] < need:
            self._sbuf = np.empty((int(need * 1.25) + 64, SHIFT_COLUMNS), self.sim.dtype)
        return self._sbuf

    def _gradient_scratch(self):
        need = int(self.hl[3][-1])
        if self._gbuf is None or self._gbuf.shape[0] < need:
            self._gbuf = np.empty((int(need * 1.25) + 64, GRADIENT_COLUMNS), self.sim.dtype)
        return self._gbuf
