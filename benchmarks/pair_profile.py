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
from vesph import cpu, simulation
from vesph.bench import bench_case
dx = float(sys.argv[1]); settle = int(sys.argv[2]); reps = int(sys.argv[3])
case = bench_case("drop-ptt", dx)
sim = simulation.Simulation(case)
for _ in range(settle):
    sim.step()
s = sim; n = case.numerics
L = np.zeros_like(s.L); drho = np.zeros_like(s.drho); p = s.p.copy(); tau = s.tau.copy()
dv = np.zeros_like(s.dv); dtau = np.zeros_like(s.dtau)
def G(g=cpu.gradient_pass, correct=n.gradient_correction, delta=n.density_diffusion):
    return lambda: g(s.n_fluid, s.n_rows, s._start, s._nbr, s.x, s.period, s.v, s.rho, p, tau, s.mass, s.h,
            n.sound_speed, delta, n.wall_viscous == "wall-gradient",
            n.wall_pressure == "shepard-compression", case.fluid.rho0, s.rho_wall_static,
            *s._wall_list, not s.wall_tau, correct, L, drho)
def M(m=cpu.momentum_pass, use_art=n.artificial_stress_b > 0.0, alpha=n.artificial_viscosity, polymer=s.polymer):
    return lambda: m(s.n_fluid, s._start, s._nbr, s.x, s.period, s.v, s.rho, s.p, s.tau, s.L, s.s, s.R,
            s.has_tension, s.mass, s.h, s.w_dx, s.n_exp, use_art,
            n.wall_tension, alpha, n.sound_speed, s.gravity, polymer,
            case.fluid.eta_p, case.fluid.lambda1, case.fluid.epsilon, dv, dtau)
def H(use_art=n.artificial_stress_b > 0.0, alpha=n.artificial_viscosity, polymer=s.polymer):
    return lambda: cpu.momentum_pass_half(s.n_fluid, *s._half, s.x, s.period, s.v, s.rho, s.p, s.tau, s.L, s.s,
            s.R, s.has_tension, s.mass, s.h, s.w_dx, s.n_exp, use_art,
            n.wall_tension, alpha, n.sound_speed, s.gravity, polymer,
            case.fluid.eta_p, case.fluid.lambda1, case.fluid.epsilon, dv, dtau)
gbuf = np.empty((s._half[3][-1], cpu.GRADIENT_COLUMNS))
def GH():
    return lambda: cpu.gradient_pass_half(s.n_fluid, s.n_rows, s._start, s._nbr, *s._half[:5], gbuf, s.x, s.period,
            s.v, s.rho, p, tau, s.mass, s.h, n.sound_speed, n.density_diffusion, n.wall_viscous == "wall-gradient",
            n.wall_pressure == "shepard-compression", case.fluid.rho0, s.rho_wall_static, *s._wall_list,
            not s.wall_tau, n.gradient_correction, L, drho)
V = {"gradient": G(), "gradient half-pair": GH(), "gradient no correction": G(correct=False), "gradient no diffusion": G(delta=0.0),
     "momentum": M(), "momentum no art. stress": M(use_art=False), "momentum no art. visc.": M(alpha=0.0),
     "momentum half-pair": H(), "half-pair no art. stress": H(use_art=False),
     "half list (from full)": lambda: simulation.half_pair_list(s.n_fluid, s._start, s._nbr,
                                                               simulation.MOMENTUM_CHUNKS),
     "nbr list": lambda: simulation.build_neighbour_list(s.x, s.kind, s.n_fluid, s.n_rows, 2*s.h+s.skin, 2*s.h+s.skin,
                                                      s.box_origin, s.period),
     "nbr list, one scan (hint)": lambda: simulation.build_neighbour_list(s.x, s.kind, s.n_fluid, s.n_rows,
                                                      2*s.h+s.skin, 2*s.h+s.skin, s.box_origin, s.period,
                                                      np.diff(s._start))}
for f in V.values(): f()
T = {k: [] for k in V}; Wall = {k: [] for k in V}
for _ in range(reps):
    for k, f in V.items():
        w0 = time.perf_counter(); t0 = time.process_time(); f()
        T[k].append(time.process_time() - t0); Wall[k].append(time.perf_counter() - w0)
npairs = s._start[s.n_fluid] - s._start[0]
print(f"dx {dx}: {s.n_fluid} fluid, {s.x.shape[0]} total, {npairs/s.n_fluid:.0f} listed/fluid, tension share {s.has_tension[:s.n_fluid].mean():.2f}, threads {nb.get_num_threads()}")
for k, t in T.items():
    print(f"  {k:<26} {min(t)*1e3:8.2f} ms  {min(t)/npairs*1e9:6.1f} ns/listed pair  (CPU median {np.median(t)*1e3:7.2f}, wall median {np.median(Wall[k])*1e3:7.2f} ms)")
