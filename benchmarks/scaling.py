"""Cost against size: `vesph bench` from dx = 1e-3 to 4e-4 (4 to 65 thousand fluid particles).

    python benchmarks/scaling.py [--case drop-ptt] [--dx 1e-3 7e-4 5e-4 4e-4] [--steps 40] [--repeat 3]

Each dx runs in a fresh process (so that its peak memory is its own). Prints fluid-particle-steps/s,
its ratio to the first row (linear cost: a constant rate), ms per phase, array bytes per particle
and the peak resident memory. Never gates CI.
"""

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from vesph.bench import TABLE_PHASES


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--case", default="drop-ptt")
    ap.add_argument("--dx", type=float, nargs="+", default=[1e-3, 7e-4, 5e-4, 4e-4])
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", default=None, help="write all rows as JSON")
    ap.add_argument("--before", default=None, help="shell command run before each dx (e.g. one "
                    "that pauses other work on the machine)")
    ap.add_argument("--after", default=None, help="shell command run after each dx")
    a = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for dx in a.dx:
            out = Path(tmp) / f"{dx:g}.json"
            if a.before:
                subprocess.run(a.before, shell=True, check=True)
            try:
                subprocess.run([sys.executable, "-m", "vesph.cli", "bench", a.case, "--dx", str(dx),
                                "--steps", str(a.steps), "--repeat", str(a.repeat), "--out",
                                str(out)], check=True, stdout=subprocess.DEVNULL)
            finally:
                if a.after:
                    subprocess.run(a.after, shell=True, check=True)
            rows += json.loads(out.read_text())
    r0 = rows[0]["fluid_particle_steps_per_s"]
    c0 = rows[0]["fluid_particle_steps_per_cpu_s"]
    print(f"{a.case}: {a.steps} steps x {a.repeat} blocks per dx, {rows[0]['threads']} threads")
    print(f"{'dx':>8} {'fluid':>7} {'total':>7} {'fp-steps/s':>10} {'ratio':>6} {'per CPU-s':>9} "
          f"{'ratio':>6} {'ms/step':>8} "
          + "".join(f"{k:>9}" for k in TABLE_PHASES) + f" {'nbrs':>5} "
          f"{'B/part':>7} {'peak MiB':>8}")
    for r in rows:
        ph = r["phase_ms"]
        print(f"{r['dx']:>8.3g} {r['n_fluid']:>7} {r['n_total']:>7} "
              f"{r['fluid_particle_steps_per_s']:>10.3g} {r['fluid_particle_steps_per_s'] / r0:>6.2f} "
              f"{r['fluid_particle_steps_per_cpu_s']:>9.3g} "
              f"{r['fluid_particle_steps_per_cpu_s'] / c0:>6.2f} "
              f"{r['step_ms']:>8.1f} " + "".join(f"{ph.get(k, 0):>9.2f}" for k in TABLE_PHASES)
              + f" {r['neighbours_per_fluid']:>5.0f} "
              f"{r['state_bytes_per_particle']:>7.0f} {r['peak_rss_mib']:>8.0f}")
    if a.out:
        Path(a.out).write_text(json.dumps(rows, indent=2) + "\n")


if __name__ == "__main__":
    main()
