"""The paper's Table 1: CPU time of 100 and 200 steps, improved wall against the fang2006 wall.

    python benchmarks/table1_walls.py [--dx 1e-3] [--threads 1] [--repeat 3] [--out DIR]
                                      [--models newtonian oldroyd-b] [--phases flight contact]

Both walls, both models, in the same process on the same machine, as a ratio fang2006 / improved
(the paper: about 2.7 to 2.8). Two phases, because vesph leaves wall particles far from the fluid
out of its loops (neighbours.active_particles) while the paper's loops take every wall particle:

* ``flight``:  from t = 0 with the preset's drop (1 cm above the wall): the paper's first steps;
  no wall particle is near the fluid, so neither wall has work to do;
* ``contact``: the drop started 2 dx above the wall with the impact speed 1.26 m/s (as
  vesph.bench) and advanced ``--settle`` steps, so that it presses on the wall; every
  repeat restarts from that state (Simulation.restore_state).

JIT compilation is excluded (each model and wall is run a few steps on a coarse drop first).
The two walls alternate repeat by repeat; the table gives the fastest repeat (the least disturbed
by other load) and the ratio of the medians too.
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
        return int(np.count_nonzero(np.diff(sim.backend.pl_fang.start)))
    return int(np.count_nonzero(np.diff(sim.backend.nl.start[sim.n_fluid:sim.n_rows + 1])))


def time_steps(sim, n_steps):
    """Cumulative (CPU seconds of this process, wall-clock seconds) after each count in STEPS
    (n_steps = max(STEPS)). CPU time is what the paper reports; on a shared machine it is also
    less disturbed by other processes than the wall clock."""
    marks = {}
    c0 = time.process_time()
    t0 = time.perf_counter()
    for k in range(1, n_steps + 1):
        sim.step()
        if k in STEPS:
            marks[k] = (time.process_time() - c0, time.perf_counter() - t0)
    return marks


class Runner:
    """One model, wall and phase: a fresh Simulation per repeat (flight) or one settled state that
    every repeat restarts from (contact)."""

    def __init__(self, model, wall, phase, a):
        self.case = load_case(PRESETS[model], overrides(a.dx, a.threads, wall, phase))
        self.phase = phase
        self.sim = Simulation(self.case)
        if phase == "contact":
            for _ in range(a.settle):
                self.sim.step()
            self.state = self.sim.checkpoint_state()
        self.fresh = True

    def once(self):
        """(CPU s, wall s) of 100 and 200 steps ({steps: (cpu, wall)}) from the phase's start."""
        if not self.fresh:
            if self.phase == "flight":
                self.sim = Simulation(self.case)
            else:
                self.sim.restore_state(self.state)
        self.fresh = False
        return time_steps(self.sim, max(STEPS))

    def counts(self):
        sim = self.sim
        return {"n_fluid": sim.n_fluid, "n_wall": sim.x.shape[0] - sim.n_fluid,
                "wall_in_loops": wall_rows_in_use(sim), "T_end": sim.diagnostics()["T"]}


def measure(model, phase, a):
    """{wall: ({steps: [seconds of each repeat]}, counts)}; the walls alternate repeat by repeat,
    so that a change of the machine's load falls on both."""
    runners = {wall: Runner(model, wall, phase, a) for wall in WALLS}
    samples = {wall: {k: [] for k in STEPS} for wall in WALLS}
    for _ in range(a.repeat):
        for wall in WALLS:
            for k, sec in runners[wall].once().items():
                samples[wall][k].append(sec)
    return {wall: (samples[wall], runners[wall].counts()) for wall in WALLS}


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
            res = measure(model, phase, a)
            for k in STEPS:
                imp = [c for c, _ in res["improved"][0][k]]
                fang = [c for c, _ in res["fang2006"][0][k]]
                imp_w = [w for _, w in res["improved"][0][k]]
                fang_w = [w for _, w in res["fang2006"][0][k]]
                rows.append({"phase": phase, "model": model, "steps": k,
                             "improved_cpu_s": min(imp), "fang2006_cpu_s": min(fang),
                             "ratio": min(fang) / min(imp),
                             "ratio_median": statistics.median(fang) / statistics.median(imp),
                             "improved_wall_s": min(imp_w), "fang2006_wall_s": min(fang_w),
                             "ratio_wall": min(fang_w) / min(imp_w),
                             "n_fluid": res["improved"][1]["n_fluid"],
                             "n_wall": res["improved"][1]["n_wall"],
                             "wall_in_loops_improved": res["improved"][1]["wall_in_loops"],
                             "wall_in_loops_fang2006": res["fang2006"][1]["wall_in_loops"],
                             "T_end": res["improved"][1]["T_end"]})
    load1 = os.getloadavg()
    print(f"Table 1, dx = {a.dx:g} m, threads = {a.threads}: CPU seconds, fastest of {a.repeat} "
          f"(ratio of medians, and of wall-clock times, in brackets); "
          f"load average {load0[0]:.2f} before, {load1[0]:.2f} after")
    print(f"{'phase':<8} {'model':<10} {'steps':>5} {'improved s':>11} {'fang2006 s':>11} "
          f"{'ratio':>6} {'(median)':>8} {'(wall)':>7} {'wall rows imp/fang':>19}  T at end")
    for r in rows:
        print(f"{r['phase']:<8} {r['model']:<10} {r['steps']:>5} {r['improved_cpu_s']:>11.3f} "
              f"{r['fang2006_cpu_s']:>11.3f} {r['ratio']:>6.2f} {'(%.2f)' % r['ratio_median']:>8} "
              f"{'(%.2f)' % r['ratio_wall']:>7} "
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
