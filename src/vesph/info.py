"""What a case will cost, without running it: counts, h, mass, stability bounds, memory, time."""

import math

import numpy as np

from .geometry import count_particles, particle_mass
from .stability import choose_dt, stability_bounds

# Floats and flag bytes held per particle by the engine (x, v, p, rho, tau, L, s, R; bool flags),
# in the float type of numerics.precision.
FLOATS_PER_PARTICLE = 3 + 3 + 1 + 1 + 6 + 9 + 6 + 6
FLAG_BYTES_PER_PARTICLE = 2
# Bytes per neighbour-list entry (int32), and entries per fluid row: a sphere of radius 2h + skin.
BYTES_PER_PAIR = 4
# Fluid-particle-steps per second of the CPU engine on a 2-core machine: the README's main job
# (drop-oldroyd-b, dx = 1e-3, to T = 4) measured 2.88e5 in run.json on an idle machine; a little
# below that, to leave room for a loaded machine (docs/performance.md).
NOMINAL_RATE = 2.5e5


def case_summary(case) -> dict:
    """Counts, h (m), particle mass (kg), dt (s), bounds, steps, memory (bytes) and cost (s)."""
    counts = count_particles(case)
    n = case.numerics
    dt = choose_dt(case)
    steps = int(math.ceil(case.run.t_end / dt - 1e-9))
    pairs_per_row = 4.0 / 3.0 * math.pi * (2.0 * n.h_factor * 1.1) ** 3   # (2h + skin)^3 / dx^3
    per_particle = FLOATS_PER_PARTICLE * np.dtype(n.dtype).itemsize + FLAG_BYTES_PER_PARTICLE
    memory = (counts["total"] * per_particle
              + (counts["fluid"] + counts["wall-on"]) * pairs_per_row * BYTES_PER_PAIR)
    return {"counts": counts, "h": n.h, "mass": particle_mass(case, counts["fluid"]), "dt": dt,
            "bounds": stability_bounds(case), "steps": steps, "memory_bytes": memory,
            "fluid_particle_steps": counts["fluid"] * steps,
            "estimated_s": counts["fluid"] * steps / NOMINAL_RATE}


def format_summary(case) -> str:
    """The text `vesph info` prints."""
    s = case_summary(case)
    c = s["counts"]
    lines = [f"case {case.name}: model {case.fluid.model}, wall {case.wall.boundary}, "
             f"scheme {case.numerics.scheme}",
             f"  particles   fluid {c['fluid']}   wall-on {c['wall-on']}   wall-out {c['wall-out']}"
             f"   total {c['total']}",
             f"  dx {case.numerics.dx:.4g} m   h {s['h']:.4g} m   particle mass {s['mass']:.4g} kg",
             f"  dt {s['dt']:.4g} s" + ("  (auto: the smallest bound)" if case.numerics.dt == "auto" else "")]
    for b in s["bounds"]:
        ok = "ok" if s["dt"] <= b.dt_max else "EXCEEDED"
        lines.append(f"  bound {b.name:<11} dt <= {b.dt_max:.4g} s  ({b.formula})  {ok}"
                     f" (dt / bound = {s['dt'] / b.dt_max:.2f})")
    lines += [f"  steps {s['steps']} to t_end = {case.run.t_end:g} s",
              f"  memory about {s['memory_bytes'] / 2**20:.0f} MiB",
              f"  cost {s['fluid_particle_steps']:.3g} fluid-particle-steps: about "
              f"{_duration(s['estimated_s'])} on 2 CPU cores at {NOMINAL_RATE:.2g} per second"]
    return "\n".join(lines)


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"
