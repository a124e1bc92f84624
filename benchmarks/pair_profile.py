"""Profile of the pair passes: CPU time (time.process_time, robust to other load on the machine)
of each pass with parts of it switched off, and ns per listed pair.

    NUMBA_NUM_THREADS=1 python benchmarks/pair_profile.py DX SETTLE_STEPS REPEATS   # e.g. 5e-4 40 5

drop-ptt, started just above the wall (vesph.bench.bench_case) and advanced SETTLE_STEPS steps;
the minimum over REPEATS interleaved calls of the CPU time of all threads (and the medians of
CPU and wall-clock time). ns per listed pair: per pair of the
full list (the half-pair momentum pass evaluates about half of them). Never gates CI.
"""
import sys, time
import numba as nb, numpy as np
from vesph import simulation
from vesph.backends import cpu
from vesph.neighbours import build_neighbour_list, half_pair_list
from vesph.bench import bench_case
dx = float(sys.argv[1]); settle = int(sys.argv[2]); reps = int(sys.argv[3])
case = bench_case("drop-ptt", dx)
sim = simulation.Simulation(case)
for _ in range(settle):
    sim.step()
s = sim; b = sim.backend
L = np.zeros_like(s.L); drho = np.zeros_like(s.drho); p = s.p.copy(); tau = s.tau.copy()
st = s.st._replace(L=L, p=p, tau=tau)     # the gradient pass writes these: on copies
rt = s.rt._replace(dv=np.zeros_like(s.dv), drho=drho, dtau=np.zeros_like(s.dtau))
def G(**opt):
    o = s.opt._replace(**opt)
    return lambda: cpu.gradient_pass(s.n_fluid, s.list_rows, b.nl, st, rt, s.geo, s.wl, s.ker, s.mat, o)
def M(**opt):
    o = s.opt._replace(**opt)
    return lambda: cpu.momentum_pass(s.n_fluid, b.nl, s.st, rt, s.geo, s.ker, s.mat, o)
def H(**opt):
    o = s.opt._replace(**opt)
    return lambda: cpu.momentum_pass_half(s.n_fluid, b.hl, s.st, rt, s.geo, s.ker, s.mat, o)
gbuf = np.empty((b.hl[3][-1], cpu.GRADIENT_COLUMNS))
zero = s.typed(0.0)
def GH(**opt):
    o = s.opt._replace(**opt)
    return lambda: cpu.gradient_pass_half(s.n_fluid, s.list_rows, b.nl, b.hl, gbuf, st, rt, s.geo, s.wl,
                                          s.ker, s.mat, o, *b._pair_cache())
def MC():
    return lambda: cpu.momentum_pass_cached(s.n_fluid, b.hl, s.st, rt, s.geo, s.ker, s.mat, s.opt,
                                            *b._pair_cache())
field = s.tau if not s.shift_field.shape[0] else s.shift_field
saved = (s.x.copy(), s.rho.copy(), s.tau.copy())
def SH(half):
    """The shift pass (it moves the particles: the state is put back after each call)."""
    def f():
        if half:
            cpu.shift_pass_half(s.n_fluid, b.hl, b._shift_scratch(), s.st, s.geo, s.ker, s.mat, s.opt,
                                None, s.shift, field, s.dr, s.dphi, s.periodic)
        else:
            cpu.shift_pass(s.n_fluid, b.nl, s.st, s.geo, s.ker, s.mat, s.opt, None, s.shift, field, s.dr,
                           s.dphi, s.periodic)
        s.x[:], s.rho[:], s.tau[:] = saved
    return f
def PC():
    return lambda: cpu.pair_cache_pass(b.hl, s.x, s.period, s.ker, s.opt.use_art, *b._pair_cache())
V = {"gradient": G(), "gradient half-pair": GH(), "gradient half, no f^n cache": GH(use_art=False),
     "gradient half, no correction": GH(correct=False), "gradient half, no diffusion": GH(delta=zero), "gradient no correction": G(correct=False),
     "gradient no diffusion": G(delta=zero),
     "momentum": M(), "momentum no art. stress": M(use_art=False), "momentum no art. visc.": M(alpha=zero),
     "momentum half-pair": H(), "pair cache (half list)": PC(), "momentum cached": MC(),
     "shift": SH(False), "shift half-pair": SH(True), "half-pair no art. stress": H(use_art=False),
     "half list (from full)": lambda: half_pair_list(s.n_fluid, b.nl.start, b.nl.nbr, cpu.MOMENTUM_CHUNKS),
     "nbr list": lambda: build_neighbour_list(s.x, s.kind, s.n_fluid, s.n_rows, 2*s.h+s.skin, 2*s.h+s.skin,
                                              s.box_origin, s.period),
     "nbr list, one scan (hint)": lambda: build_neighbour_list(s.x, s.kind, s.n_fluid, s.n_rows,
                                              2*s.h+s.skin, 2*s.h+s.skin, s.box_origin, s.period,
                                              np.diff(b.nl.start))}
for f in V.values(): f()
T = {k: [] for k in V}; Wall = {k: [] for k in V}
for _ in range(reps):
    for k, f in V.items():
        w0 = time.perf_counter(); t0 = time.process_time(); f()
        T[k].append(time.process_time() - t0); Wall[k].append(time.perf_counter() - w0)
npairs = b.nl.start[s.n_fluid] - b.nl.start[0]
print(f"dx {dx}: {s.n_fluid} fluid, {s.x.shape[0]} total, {npairs/s.n_fluid:.0f} listed/fluid, tension share {s.has_tension[:s.n_fluid].mean():.2f}, threads {nb.get_num_threads()}")
for k, t in T.items():
    print(f"  {k:<26} {min(t)*1e3:8.2f} ms  {min(t)/npairs*1e9:6.1f} ns/listed pair  (CPU median {np.median(t)*1e3:7.2f}, wall median {np.median(Wall[k])*1e3:7.2f} ms)")
