"""The half-pair momentum pass (backends.cpu.momentum_pass_half, neighbours.half_pair_list) against
the full-list one (backends.cpu.momentum_pass): the same dv and dtau up to round-off, momentum
conservation of its fluid-fluid part, results independent of the thread count.

The two passes add the same pair terms (one function, rows.pair_acceleration) in another order, so
dv agrees to round-off only: sums of ~100 terms with cancellation give ~1e-15 of max |dv - g|
(measured 5e-16 on the drop below); 1e-12 is round-off only, while a missing, doubled or
wrong-signed pair gives O(1e-3) or more. dtau is per particle and must be bitwise the same.
"""

import numba
import numpy as np
import pytest

from vesph import physics as ph
from vesph.backends import cpu
from vesph.backends.cpu import MOMENTUM_CHUNKS
from vesph.bench import bench_case
from vesph.geometry import FLUID
from vesph.neighbours import build_neighbour_list, half_pair_list
from vesph.params import tuples_of
from vesph.simulation import Simulation

DX = 1e-3
H = 1.5 * DX
RHO0 = 1000.0
C = 12.5


@pytest.fixture(scope="module", autouse=True)
def _restore_numba_threads():
    """Simulation and these tests set numba's thread count process-wide; give it back."""
    n = numba.get_num_threads()
    yield
    numba.set_num_threads(n)


def _cloud_rates(seed=5, n_side=8, period=(0.0, 0.0, 0.0), gravity=(0.0, 0.0, 0.0)):
    """A jittered lattice of fluid particles (random v, rho, tau) through the passes up to the
    stress pass; returns the arguments of both momentum passes."""
    rng = np.random.default_rng(seed)
    g = np.arange(n_side, dtype=np.float64)
    I, J, K = np.meshgrid(g, g, g, indexing="ij")
    x = (np.stack([I.ravel(), J.ravel(), K.ravel()], axis=1) + 0.5) * DX
    x += rng.uniform(-0.2, 0.2, x.shape) * DX
    n = x.shape[0]
    period = np.asarray(period, dtype=np.float64)
    v = rng.normal(0.0, 0.5, (n, 3))
    rho = RHO0 + rng.uniform(-5.0, 5.0, n)
    tau = rng.normal(0.0, 50.0, (n, 6))
    kind = np.full(n, FLUID, np.int8)
    start, nbr = build_neighbour_list(x, kind, n, n, 2.2 * H, 2.2 * H, np.zeros(3), period)
    w_dx = ph.kernel_w(DX, H)
    a = dict(x=x, v=v, rho=rho, tau=tau, start=start, nbr=nbr, period=period, mass=RHO0 * DX ** 3,
             h=H, c=C, rho0=RHO0, eta_s=0.4, b=0.5, w_dx=w_dx, n_exp=ph.kernel_w(0.0, H) / w_dx,
             wall_tension=True, alpha=0.1, gravity=gravity, eta_p=3.6, lambda1=0.02, epsilon=0.25)
    st, rt, mat, ker, opt, geo, wl, nl = tuples_of(a)
    cpu.pressure_pass(n, st, mat, opt)
    cpu.gradient_pass(n, n, nl, st, rt, geo, wl, ker, mat, opt)
    cpu.stress_pass(n, st, mat, opt)
    assert 0 < st.has_tension.sum() < n            # both branches of the f_ij^n term are taken
    return n, nl, (st, geo, ker, mat, opt)


def _both(n, nl, args, n_chunks=MOMENTUM_CHUNKS):
    from vesph.params import Rates

    st, geo, ker, mat, opt = args
    full = Rates(np.zeros((n, 3)), np.zeros(n), np.zeros((n, 6)), np.zeros((0, 6)))
    half = Rates(np.zeros((n, 3)), np.zeros(n), np.zeros((n, 6)), np.zeros((0, 6)))
    cpu.momentum_pass(n, nl, st, full, geo, ker, mat, opt)
    hs, hn, bounds, band_off, band_end = half_pair_list(n, nl.start, nl.nbr, n_chunks)
    buf = np.full((band_off[-1], 3), np.nan)       # the pass must clear its scratch itself
    cpu.momentum_pass_half(n, (hs, hn, bounds, band_off, band_end, buf), st, half, geo, ker, mat,
                           opt)
    return (full.dv, full.dtau), (half.dv, half.dtau)


@pytest.mark.parametrize("n_chunks", [1, 3, MOMENTUM_CHUNKS])
def test_half_list_lists_each_fluid_pair_once(n_chunks):
    n, nl, _ = _cloud_rates()
    start, nbr = nl
    hs, hn, bounds, band_off, band_end = half_pair_list(n, start, nbr, n_chunks)
    full = {(i, int(j)) for i in range(n) for j in nbr[start[i]:start[i + 1]]}
    half = [(i, int(j)) for i in range(n) for j in hn[hs[i]:hs[i + 1]]]
    assert len(half) == len(set(half)) == len(full) // 2
    assert {(min(p), max(p)) for p in full} == set(half)
    assert bounds[0] == 0 and bounds[-1] == n and (np.diff(bounds) >= 0).all()
    assert (band_end >= bounds[1:]).all() and (np.diff(band_off) == band_end - bounds[:-1]).all()
    for ch in range(n_chunks):       # every j a chunk writes lies in its band
        rows = range(bounds[ch], bounds[ch + 1])
        js = [int(j) for i in rows for j in hn[hs[i]:hs[i + 1]]]
        assert not js or max(js) < band_end[ch]


@pytest.mark.parametrize("period", [(0.0, 0.0, 0.0), (8 * DX, 8 * DX, 0.0)])
def test_half_pass_matches_full_pass_on_a_cloud(period):
    n, nl, args = _cloud_rates(period=period, gravity=(0.0, 0.0, -9.81))
    (dv_f, dtau_f), (dv_h, dtau_h) = _both(n, nl, args)
    scale = np.abs(dv_f - args[1].gravity).max()
    assert scale > 0.0
    assert np.abs(dv_h - dv_f).max() < 1e-12 * scale
    assert np.array_equal(dtau_h, dtau_f)


def test_half_pass_conserves_momentum():
    # no gravity, no wall: the fluid-fluid terms cancel pair by pair (Newton's third law),
    # here by construction (+a to i, -a to j), so the total force is round-off of the sums
    n, nl, args = _cloud_rates()
    (dv_f, _), (dv_h, _) = _both(n, nl, args)
    force = args[2].mass * dv_h
    scale = np.abs(force).sum(axis=0)
    assert (scale > 0).all()
    assert (np.abs(force.sum(axis=0)) < 1e-12 * scale).all()


def _drop_rates(half, threads=1, wall_tension=True):
    # the dx = 2 mm benchmark drop just above the wall, jittered, with random velocities and a
    # random polymer stress, numerics of drop-ptt (artificial viscosity on)
    numba.set_num_threads(threads)
    case = bench_case("drop-ptt", 2e-3, ["numerics.threads=0",
                                         f"numerics.half_pairs={'momentum' if half else 'none'}",
                                         f"numerics.wall_tension={str(wall_tension).lower()}"])
    sim = Simulation(case)
    rng = np.random.default_rng(11)
    nf = sim.n_fluid
    sim.x[:nf] += rng.uniform(-0.2, 0.2, (nf, 3)) * case.numerics.dx
    sim.v[:nf] += rng.normal(0.0, 0.3, (nf, 3))
    sim.tau[:nf] = rng.normal(0.0, 50.0, (nf, 6))
    sim.update_neighbours(force=True)
    sim.compute_rates()
    return sim


@pytest.mark.parametrize("wall_tension", [True, False])
def test_half_pass_matches_full_pass_on_a_drop_at_the_wall(wall_tension):
    full = _drop_rates(False, wall_tension=wall_tension)
    half = _drop_rates(True, wall_tension=wall_tension)
    nf = full.n_fluid
    nl = full.backend.nl
    assert (nl.nbr[nl.start[0]:nl.start[nf]] >= nf).any()     # fluid-wall pairs too
    assert full.case.numerics.wall_tension is wall_tension
    scale = np.abs(full.dv - full.gravity).max()
    assert np.abs(half.dv - full.dv).max() < 1e-12 * scale
    assert np.array_equal(half.dtau, full.dtau)


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 numba threads")
def test_half_pass_does_not_depend_on_the_thread_count():
    one = _drop_rates(True, threads=1)
    two = _drop_rates(True, threads=2)
    assert np.array_equal(one.dv, two.dv)


def _drop_gradient(half_gradient):
    numba.set_num_threads(1)
    case = bench_case("drop-ptt", 2e-3, ["numerics.threads=0", "numerics.density_diffusion=0.1",
                                         "numerics.wall_viscous=wall-gradient",
                                         f"numerics.half_pairs={'all' if half_gradient else 'momentum'}"])
    sim = Simulation(case)
    rng = np.random.default_rng(12)
    nf = sim.n_fluid
    sim.x[:nf] += rng.uniform(-0.2, 0.2, (nf, 3)) * case.numerics.dx
    sim.v[:nf] += rng.normal(0.0, 0.3, (nf, 3))
    sim.rho[:nf] += rng.uniform(-3.0, 3.0, nf)
    sim.update_neighbours(force=True)
    sim.compute_rates()
    return sim


def test_half_gradient_pass_matches_full_pass():
    # cpu.gradient_pass_half (numerics.half_pairs = "all"): L (corrected), drho with
    # density diffusion to round-off; the wall rows are the full pass's own loop, bitwise the same
    full = _drop_gradient(False)
    half = _drop_gradient(True)
    nf = full.n_fluid
    assert full.case.numerics.gradient_correction
    for name in ("L", "drho"):
        a, b = getattr(full, name)[:nf], getattr(half, name)[:nf]
        assert np.abs(a).max() > 0.0
        assert np.abs(a - b).max() < 1e-12 * np.abs(a).max(), name
    for name in ("p", "tau"):
        assert np.array_equal(getattr(full, name)[nf:], getattr(half, name)[nf:]), name
    assert np.array_equal(full.L[nf:full.n_rows], half.L[nf:half.n_rows])


def test_cached_kernel_momentum_matches_the_uncached_pass():
    # numerics.half_pairs = "all": the momentum pass takes grad W and f^n of each pair from the
    # gradient pass's cache (cpu.momentum_pass_cached); "momentum" computes them again per pair
    plain = _drop_gradient(False)
    cached = _drop_gradient(True)
    nf = plain.n_fluid
    assert cached.has_tension[:nf].mean() > 0.2 and cached.opt.use_art
    g = plain.gravity
    scale = np.abs(plain.dv - g).max()
    assert scale > 0.0
    assert np.abs(plain.dv - cached.dv).max() < 1e-12 * scale
    assert np.abs(plain.dtau - cached.dtau).max() < 1e-12 * np.abs(plain.dtau).max()
    # the cache holds the kernel values the uncached pass computes, pair by pair
    b = cached.backend
    hstart, hnbr = b.hl[0], b.hl[1]
    kgf, kfn = b._pair_cache()
    rows_of = np.repeat(np.arange(nf), np.diff(hstart))
    d = cached.x[rows_of] - cached.x[hnbr]
    r = np.sqrt((d * d).sum(axis=1))
    inside = r < 2.0 * cached.h
    assert 0.3 < inside.mean() < 1.0
    dwdr = np.array([ph.kernel_dwdr(q, cached.h) for q in r[inside]])
    # to round-off of the largest (the passes fuse multiply-adds, cpu.VECTOR_MATH, Python does
    # not; near r = 2h, dW/dr ~ (2 - q)^2 amplifies an ulp of r, so not relative per pair)
    ref = dwdr / r[inside]
    assert np.abs(kgf[: r.size][inside] - ref).max() < 1e-14 * np.abs(ref).max()
    assert (kgf[: r.size][~inside] == 0.0).all()
    fn = np.array([ph.artificial_stress_factor(ph.kernel_w(q, cached.h), cached.w_dx, cached.n_exp)
                   for q in r[inside]])
    assert np.abs(kfn[: r.size][inside] - fn).max() < 1e-14 * np.abs(fn).max()


def test_half_shift_pass_matches_full_pass():
    # numerics.half_pairs = "all": particle shifting (cpu.shift_pass_half) with each fluid pair
    # once gives the full pass's shift and its rho and tau corrections to round-off
    out = {}
    for half in (False, True):
        sim = _drop_gradient(half)
        rng = np.random.default_rng(3)          # a polymer stress and density that vary in space
        nf = sim.n_fluid
        sim.tau[:nf] += rng.normal(0.0, 10.0, (nf, 6))
        sim.rho[:nf] += rng.uniform(-3.0, 3.0, nf)
        assert sim.shift.correct and sim.opt.polymer
        sim.backend.shift()
        out[half] = (sim.x.copy(), sim.rho.copy(), sim.tau.copy(), sim.dr.copy(),
                     sim.dphi.copy())
    for name, a, b in zip(("x", "rho", "tau", "dr", "dphi"), out[False], out[True]):
        assert np.abs(a).max() > 0.0, name
        assert np.abs(a - b).max() < 1e-12 * np.abs(a).max(), name
    dr, dphi = out[False][3], out[False][4]
    assert np.count_nonzero(dr[:, 0]) > 0.5 * dr.shape[0]      # most particles move
    assert np.count_nonzero(dphi[:, 1:]) > 0                   # tau is corrected


def test_fast_pow_is_pow_to_round_off():
    # vesph.fastpow.pow_pos, the CPU's f^n of eq. 13 (vectorised): x ** n to 1e-14 relative
    from vesph.backends.cpu import stress_factor_row

    rng = np.random.default_rng(1)
    x = np.concatenate([np.exp(rng.uniform(-40.0, 0.7, 20000)), [1.0, 0.5, 2.0, 1e-17]])
    for n in (1.7999999999999998, 1.0, 4.0, 2.5):
        out = x * 0.75
        stress_factor_row(out, 0, x.size, 0.75, n)
        assert np.abs(out / x ** n - 1.0).max() < 1e-14 * max(1.0, n)
