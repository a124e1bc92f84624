"""The paper's Table 1: CPU time of 100 and 200 steps, improved wall against the fang2006 wall.

    python benchmarks/table1_walls.py [--dx 1e-3] [--threads 1] [--repeat 3] [--out DIR]
                                      [--models newtonian oldroyd-b] [--phases flight contact]

Both walls, both models, in the same process on the same machine, as a ratio fang2006 / improved
(the paper: about 2.7 to 2.8). Two phases, because vesph leaves wall particles far from the fluid
out of its loops (neighbours.active_particles) while the paper's loops take every wall particle:

* ``flight``:  from t = 0 with the preset's drop (1 cm above the wall): the paper's first steps;
  no wall particle is near the fluid, so neither wall has work to do;
* ``contact``: the drop started 2 dx above the wall with the impact speed 1.26 m/s (as
  benchmarks/phases.py) and advanced ``--settle`` steps, so that it presses on the wall; every
  repeat restarts from that state (Simulation.restore_state).

JIT compilation is excluded (each model and wall is run a few steps on a coarse drop first).
Prints the table; writes table1_walls.csv and table1_walls.json (with machine, load and settings)
into --out. Never gates CI.
"""

import argparse
import csv
import json
import os
import statistics
import time
from pathlib import Path

import numpy as np

from vesph.case import load_case
from vesph.output import machine_info
from vesph.simulation import Simulation

D = 0.02
PRESETS = {"newtonian": "drop-newtonian", "oldroyd-b": "drop-oldroyd-b"}
WALLS = ("improved", "fang2006")
STEPS = (100, 200)


def overrides(dx, threads, wall, phase):
    out = [f"numerics.dx={dx}", f"numerics.threads={threads}", f"wall.boundary={wall}"]
    if phase == "contact":
        out += [f"drop.center=[0,0,{D / 2 + 2 * dx}]", "drop.velocity=[0,0,-1.26]"]
    return out


def wall_rows_in_use(sim) -> int:
    """Wall particles that took part in this step's wall loop (a non-empty fluid neighbour row)."""
    if sim.fang:
        return int(np.count_nonzero(np.diff(sim._mstart)))
    return int(np.count_nonzero(np.diff(sim._start[sim.n_fluid:sim.n_rows])))


def time_steps(sim, n_steps):
    """Cumulative wall-clock seconds after each count in STEPS (n_steps = max(STEPS))."""
    marks = {}
    t0 = time.perf_counter()
    for k in range(1, n_steps + 1):
        sim.step()
        if k in STEPS:
            marks[k] = time.perf_counter() - t0
    return marks


def measure(model, wall, phase, a):
    """Median seconds of 100 and 200 steps over --repeat runs, and counts."""
    samples = {k: [] for k in STEPS}
    state = None
    for _ in range(a.repeat):
        if phase == "flight" or state is None:
            sim = Simulation(load_case(PRESETS[model], overrides(a.dx, a.threads, wall, phase)))
            if phase == "contact":
                for _ in range(a.settle):
                    sim.step()
                state = sim.checkpoint_state()
        else:
            sim.restore_state(state)
        for k, s in time_steps(sim, max(STEPS)).items():
            samples[k].append(s)
    return ({k: statistics.median(v) for k, v in samples.items()},
            {"n_fluid": sim.n_fluid, "n_wall": sim.x.shape[0] - sim.n_fluid,
             "wall_in_loops": wall_rows_in_use(sim), "T_end": sim.diagnostics()["T"]})


def warm_up(models):
    for model in models:
        for wall in WALLS:
            sim = Simulation(load_case(PRESETS[model], overrides(2e-3, 1, wall, "contact")))
            for _ in range(3):
                sim.step()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dx", type=float, default=1e-3)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--settle", type=int, default=500,
                    help="steps of the contact phase before timing (500 at dx = 1 mm: T = 0.3)")
    ap.add_argument("--models", nargs="+", default=list(PRESETS), choices=list(PRESETS))
    ap.add_argument("--phases", nargs="+", default=["flight", "contact"],
                    choices=["flight", "contact"])
    ap.add_argument("--out", default=".")
    a = ap.parse_args()
    warm_up(a.models)
    load0 = os.getloadavg()
    rows = []
    for phase in a.phases:
        for model in a.models:
            res = {wall: measure(model, wall, phase, a) for wall in WALLS}
            for k in STEPS:
                imp, fang = res["improved"][0][k], res["fang2006"][0][k]
                rows.append({"phase": phase, "model": model, "steps": k, "improved_s": imp,
                             "fang2006_s": fang, "ratio": fang / imp,
                             "n_fluid": res["improved"][1]["n_fluid"],
                             "n_wall": res["improved"][1]["n_wall"],
                             "wall_in_loops_improved": res["improved"][1]["wall_in_loops"],
                             "wall_in_loops_fang2006": res["fang2006"][1]["wall_in_loops"],
                             "T_end": res["improved"][1]["T_end"]})
    load1 = os.getloadavg()
    print(f"Table 1, dx = {a.dx:g} m, threads = {a.threads}, median of {a.repeat}; "
          f"load average {load0[0]:.2f} before, {load1[0]:.2f} after")
    print(f"{'phase':<8} {'model':<10} {'steps':>5} {'improved s':>11} {'fang2006 s':>11} "
          f"{'ratio':>6} {'wall rows imp/fang':>19}  T at end")
    for r in rows:
        print(f"{r['phase']:<8} {r['model']:<10} {r['steps']:>5} {r['improved_s']:>11.3f} "
              f"{r['fang2006_s']:>11.3f} {r['ratio']:>6.2f} "
              f"{r['wall_in_loops_improved']:>9}/{r['wall_in_loops_fang2006']:<9} {r['T_end']:.2f}")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "table1_walls.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    meta = {"dx": a.dx, "threads": a.threads, "repeat": a.repeat, "settle": a.settle,
            "load_average_before": load0, "load_average_after": load1,
            "machine": machine_info(), "rows": rows}
    (out / "table1_walls.json").write_text(json.dumps(meta, indent=1))
    print(f"wrote {out / 'table1_walls.csv'} and {out / 'table1_walls.json'}")


if __name__ == "__main__":
    main()
