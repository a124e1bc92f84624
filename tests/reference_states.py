"""Reference states of the engine: 150 steps of six small cases, stored for regression tests.

``python tests/reference_states.py write`` writes tests/data/reference_states.npz from the code
as it is (run it only when a change of results is intended and explained in the commit);
``python tests/reference_states.py check [--atol-rel X]`` compares the current code with it.
Each case: a dx = 2 mm drop touching the wall (the wall passes act from step 0), or the periodic
channel of validation case 3 at H/dx = 10. Stored per case: x, v, rho, p, tau, L of every particle.
"""

import sys
from pathlib import Path

import numpy as np

STEPS = 150
FILE = Path(__file__).parent / "data" / "reference_states.npz"
FIELDS = ("x", "v", "rho", "p", "tau", "L")

DROP = ["numerics.dx=2e-3", "drop.center=[0.0, 0.0, 0.0125]", "wall.half_width=0.02",
        "run.t_end=0.01", "numerics.threads=2"]
CASES = {
    "oldroyd-b": ("drop-oldroyd-b", []),
    "ptt-fang2006": ("drop-ptt", ["wall.boundary=fang2006"]),
    "ptt-float32": ("drop-ptt", ["numerics.precision=float32"]),
    "newtonian-paper": ("drop-newtonian", ["numerics.scheme=paper"]),
    "oldroyd-b-paper-wall": ("drop-oldroyd-b", ["numerics.wall_velocity=zero",
                                                "numerics.wall_polymer_stress=shepard"]),
}


def _channel():
    from vesph.validation import poiseuille as P

    num = {"artificial_viscosity": 0.0, "artificial_stress_b": 0.0,
           "artificial_stress_components": "all", "solvent_viscosity": "stress", "h_factor": 1.5,
           "wall_velocity": "mirror", "wall_polymer_stress": "constitutive",
           "dt": 0.1 * 1.5 * P.H / 10 / P.SOUND_SPEED}
    return P.channel_case("oldroyd-b", 10, 0.01, num)


def case_of(name):
    from vesph.case import load_case

    if name == "channel":
        return _channel()
    preset, extra = CASES[name]
    return load_case(preset, DROP + extra)


def names():
    return list(CASES) + ["channel"]


def state_after(name, steps=STEPS):
    """The fields of FIELDS after ``steps`` steps of case ``name`` (dict of arrays)."""
    from vesph.simulation import Simulation

    sim = Simulation(case_of(name))
    for _ in range(steps):
        sim.step()
    sim.sync_host()
    return {f: np.array(getattr(sim, f)) for f in FIELDS}


def main(argv):
    mode = argv[1] if len(argv) > 1 else "check"
    if mode == "write":
        out = {}
        for name in names():
            for f, a in state_after(name).items():
                out[f"{name}/{f}"] = a
            print("done", name, flush=True)
        FILE.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(FILE, **out)
        print("wrote", FILE)
        return 0
    ref = np.load(FILE)
    bad = 0
    for name in names():
        st = state_after(name)
        for f in FIELDS:
            a, b = st[f], ref[f"{name}/{f}"]
            same = np.array_equal(a, b)
            scale = max(float(np.abs(b).max()), 1e-300)
            rel = float(np.abs(a.astype(np.float64) - b).max()) / scale
            print(f"{name:22s} {f:4s} bitwise={same} max|diff|/max|ref|={rel:.3g}", flush=True)
            bad += not same
    print("all bitwise equal" if not bad else f"{bad} fields differ")
    return 0 if not bad else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv))
