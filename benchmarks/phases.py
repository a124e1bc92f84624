"""Time per phase of one vesph step on the CPU (medians over repeated calls).

    python benchmarks/phases.py [--case drop-ptt] [--dx 1e-3] [--steps 200] [--settle 3000]

The drop is started just above the wall with its impact speed and advanced ``settle`` steps so that
the timings include the wall interaction; then each pass is timed on that state. Prints a table of
milliseconds per call and pairs per fluid particle. Never gates CI.
"""

import argparse
import statistics
import time

import numpy as np

from vesph import cpu
from vesph.case import load_case
from vesph.neighbours import build_neighbour_list
from vesph.simulation import Simulation


def timed(fn, repeat):
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples) * 1e3


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--case", default="drop-ptt")
    ap.add_argument("--dx", type=float, default=1e-3)
    ap.add_argument("--settle", type=int, default=1500)
    ap.add_argument("--repeat", type=int, default=30)
    a = ap.parse_args()
    D = 0.02
    case = load_case(a.case, [f"numerics.dx={a.dx}", f"drop.center=[0,0,{D / 2 + 2 * a.dx}]",
                              "drop.velocity=[0,0,-1.26]"])
    sim = Simulation(case)
    for _ in range(a.settle):
        sim.step()
    n = case.numerics
    s = sim
    rows = {
        "neighbour list": lambda: build_neighbour_list(s.x, s.kind, s.n_fluid, s.n_rows,
                                                       2 * s.h + s.skin, 2 * s.h + s.skin,
                                                       s.box_origin, s.period),
        "gradient pass": lambda: cpu.gradient_pass(
            s.n_fluid, s.n_rows, s._start, s._nbr, s.x, s.period, s.v, s.rho, s.p, s.tau, s.mass, s.h,
            n.sound_speed, n.density_diffusion, n.wall_viscous == "wall-gradient",
            n.wall_pressure == "shepard-compression", case.fluid.rho0, s.rho_wall_static,
            *s._wall_list, not s.wall_tau, n.gradient_correction, s.L, s.drho),
        "stress pass": lambda: cpu.stress_pass(s.x.shape[0], s.p, s.tau, s.L, s.rho,
                                               s.eta_solvent, n.artificial_stress_b, s.b_shear,
                                               s.s, s.R,
                                               s.has_tension),
        "momentum pass": lambda: cpu.momentum_pass(
            s.n_fluid, s._start, s._nbr, s.x, s.period, s.v, s.rho, s.p, s.tau, s.L, s.s, s.R,
            s.has_tension, s.mass, s.h, s.w_dx, s.n_exp, n.artificial_stress_b > 0.0,
            n.wall_tension, n.artificial_viscosity, n.sound_speed, s.gravity, s.polymer,
            case.fluid.eta_p, case.fluid.lambda1, case.fluid.epsilon, s.dv, s.dtau),
        "whole step": s.step,
    }
    pairs = (s._start[s.n_fluid] - s._start[0]) / s.n_fluid
    print(f"{a.case} dx={a.dx:g}: {s.n_fluid} fluid, {s.x.shape[0]} total, {pairs:.0f} listed "
          f"neighbours per fluid particle, T = {s.t * 1.0 / D:.2f}")
    for name, fn in rows.items():
        fn()
        print(f"  {name:<16} {timed(fn, a.repeat):8.2f} ms")
    step_ms = timed(s.step, a.repeat)
    print(f"  fluid-particle-steps/s {s.n_fluid / (step_ms / 1e3):.3g}")


if __name__ == "__main__":
    main()
