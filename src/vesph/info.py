"""What a case will cost, without running it: counts, h, mass, stability bounds, memory, time.

The time is the run's fluid-particle-steps over a rate measured on this machine: the `vesph
bench` row (kept in the user's cache, :func:`vesph.bench.record_rate`) of the same thread count
nearest in dx, or a probe (`vesph info --probe`, :func:`probe_rate`); without either, the
nominal :data:`NOMINAL_RATE`.
"""

import math
import os

import numpy as np

from .geometry import count_particles, particle_mass
from .stability import choose_dt, stability_bounds

# Floats and flag bytes held per particle by the engine (x, v, p, rho, tau, L, s, R; bool flags),
# in the float type of numerics.precision.
FLOATS_PER_PARTICLE = 3 + 3 + 1 + 1 + 6 + 9 + 6 + 6
FLAG_BYTES_PER_PARTICLE = 2
# Per fluid particle: the rates and x_ref (3 + 1 + 6 + 3 floats) and the CPU's half-pair scratch
# (19 + 3 columns, each row in about 2.5 chunk bands with room to grow: measured 460-740 B).
FLOATS_PER_FLUID = 13 + 2.5 * 22
# Bytes per neighbour-list entry of a fluid row (a sphere of radius 2h + skin): the full list
# (int32), the half list (int32 for half of them) and the pair cache of the half-pair passes
# (grad W and f^n, two floats for half of them, 10% room).
BYTES_PER_PAIR = 4 + 2
CACHE_FLOATS_PER_PAIR = 1.1
# Wall particles each wall-on row sums over (numerics.wall_velocity = "mirror"), int32 each.
WALL_PAIRS_PER_WALL_ON = 63
# Fluid-particle-steps per second of the CPU engine on a 2-core machine: the README's main job
# (drop-oldroyd-b, dx = 1e-3, to T = 4) measured 2.88e5 in run.json on an idle machine; a little
# below that, to leave room for a loaded machine (docs/performance.md).
NOMINAL_RATE = 2.5e5
PROBE_DX = 1e-3      # the coarsest spacing a probe runs at (about 4,000 fluid particles: seconds)


def run_threads(case) -> int:
    """The threads a run of ``case`` gets: numerics.threads, 0 = every usable core (no more than
    the usable cores: numba's limit)."""
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 1
    return min(case.numerics.threads, cores) if case.numerics.threads > 0 else cores


def estimate_rate(case, folder=None):
    """(fluid-particle-steps/s, where it comes from) for ``case``: the cached bench row of this
    machine (folder: the cache, default vesph.bench.rate_cache_dir()) with the run's thread count
    nearest to its dx (then the newest); if none has that count, the nearest row of another,
    scaled by the ratio of the thread counts; or NOMINAL_RATE."""
    from .bench import measured_rates

    rows = measured_rates(folder)
    threads = run_threads(case)
    same = [e for e in rows if e.get("threads") == threads]
    rows = same or rows
    if not rows:
        return NOMINAL_RATE, "nominal (no `vesph bench` figure of this machine cached)"
    dx = case.numerics.dx
    # the file lists rows oldest first: among equally near rows the newest
    _, best = min(enumerate(rows), key=lambda ke: (abs(math.log(float(ke[1]["dx"]) / dx)), -ke[0]))
    rate = float(best["fluid_particle_steps_per_s"])
    source = (f"measured: `vesph bench {best['case']} --dx {best['dx']:g}` on this machine, "
              f"{best['threads']} threads, {best.get('when', '?')}")
    if not same:
        rate *= threads / max(int(best.get("threads", 1)), 1)
        source += f"; scaled to {_threads_text(threads)}"
    return rate, source


def probe_rate(case_source, overrides=(), folder=None) -> float:
    """Measure the rate now: a short `vesph bench` of ``case_source`` (a preset or a TOML file)
    at dx = max(its dx, PROBE_DX), kept in the cache like any bench row. Returns fp-steps/s."""
    from .bench import record_rate, run_bench
    from .case import load_case

    over = [o for o in overrides if not o.replace(" ", "").startswith("numerics.dx=")]
    dx = max(load_case(case_source, list(overrides)).numerics.dx, PROBE_DX)
    result = run_bench(case_source, dx, steps=20, repeat=1, warmup=3, overrides=over)
    record_rate(result, folder)
    return result.fluid_particle_steps_per_s


def case_summary(case, rate=None, rate_source=None) -> dict:
    """Counts, h (m), particle mass (kg), dt (s), bounds, steps, memory (bytes) and cost (s) at
    ``rate`` fluid-particle-steps/s (default: :func:`estimate_rate`)."""
    if rate is None:
        rate, rate_source = estimate_rate(case)
    counts = count_particles(case)
    n = case.numerics
    dt = choose_dt(case)
    steps = int(math.ceil(case.run.t_end / dt - 1e-9))
    pairs_per_row = 4.0 / 3.0 * math.pi * (2.0 * n.h_factor * 1.1) ** 3   # (2h + skin)^3 / dx^3
    fb = np.dtype(n.dtype).itemsize
    per_particle = FLOATS_PER_PARTICLE * fb + FLAG_BYTES_PER_PARTICLE
    per_fluid = (FLOATS_PER_FLUID * fb
                 + pairs_per_row * (BYTES_PER_PAIR + CACHE_FLOATS_PER_PAIR * fb))
    memory = (counts["total"] * per_particle + counts["fluid"] * per_fluid
              + counts["wall-on"] * WALL_PAIRS_PER_WALL_ON * 4)
    return {"counts": counts, "h": n.h, "mass": particle_mass(case, counts["fluid"]), "dt": dt,
            "bounds": stability_bounds(case), "steps": steps, "memory_bytes": memory,
            "fluid_particle_steps": counts["fluid"] * steps,
            "estimated_s": counts["fluid"] * steps / rate, "rate": rate,
            "rate_source": rate_source or "given"}


def dimensionless_numbers(case) -> dict:
    """The drop's Re = rho0 V D / eta0, We = rho0 V^2 D / sigma, Wi = lambda1 V / D (a polymer),
    Oh = eta0 / sqrt(rho0 sigma D) and Fr = V^2 / (|g| D), with V = |drop.velocity|, D the
    diameter and eta0 = eta_s + eta_p; inf where sigma or g is 0, and {} for a case without a drop."""
    if case.geometry.kind != "drop":
        return {}
    f, D = case.fluid, case.drop.diameter
    V = math.sqrt(sum(v * v for v in case.drop.velocity))
    g = math.sqrt(sum(gi * gi for gi in case.numerics.gravity))
    sigma = f.surface_tension
    out = {"Re": f.rho0 * V * D / f.eta_total,
           "We": f.rho0 * V * V * D / sigma if sigma > 0 else math.inf}
    if f.model != "newtonian":
        out["Wi"] = f.lambda1 * V / D
    out["Oh"] = f.eta_total / math.sqrt(f.rho0 * sigma * D) if sigma > 0 else math.inf
    out["Fr"] = V * V / (g * D) if g > 0 else math.inf
    return out


def format_summary(case, rate=None, rate_source=None) -> str:
    """The text `vesph info` prints."""
    s = case_summary(case, rate, rate_source)
    c = s["counts"]
    lines = [f"case {case.name}: model {case.fluid.model}, wall {case.wall.boundary}, "
             f"scheme {case.numerics.scheme}",
             f"  particles   fluid {c['fluid']}   wall-on {c['wall-on']}   wall-out {c['wall-out']}"
             f"   total {c['total']}",
             f"  dx {case.numerics.dx:.4g} m   h {s['h']:.4g} m   particle mass {s['mass']:.4g} kg"]
    numbers = dimensionless_numbers(case)
    if numbers:
        lines.append("  numbers     " + "   ".join(f"{k} {v:.4g}" for k, v in numbers.items())
                     + "   (V = |drop.velocity|, D = drop.diameter, eta0 = eta_s + eta_p)")
    wetting = wetting_text(case)
    if wetting:
        lines.append("  surface     " + wetting)
    lines.append(f"  dt {s['dt']:.4g} s"
                 + ("  (auto: the smallest bound)" if case.numerics.dt == "auto" else ""))
    for b in s["bounds"]:
        ok = "ok" if s["dt"] <= b.dt_max else "EXCEEDED"
        lines.append(f"  bound {b.name:<11} dt <= {b.dt_max:.4g} s  ({b.formula})  {ok}"
                     f" (dt / bound = {s['dt'] / b.dt_max:.2f})")
    lines += [f"  steps {s['steps']} to t_end = {case.run.t_end:g} s",
              f"  memory about {s['memory_bytes'] / 2**20:.0f} MiB of arrays (and about 170 MiB "
              f"for Python and numba)",
              f"  cost {s['fluid_particle_steps']:.3g} fluid-particle-steps: about "
              f"{_duration(s['estimated_s'])} on {_threads_text(run_threads(case))} at {s['rate']:.3g} per second",
              f"    (rate {s['rate_source']})"]
    return "\n".join(lines)


def wetting_text(case) -> str:
    """The surface tension and the wall's contact angle as `vesph info` prints them ("" without
    surface tension): sigma N/m, the angle in degrees, its model and how it acts."""
    sigma = case.fluid.surface_tension
    if sigma <= 0:
        return ""
    w = case.wall
    return (f"sigma {sigma:.4g} N/m   contact angle {w.contact_angle:g} deg "
            f"({w.contact_angle_model}, {w.contact_angle_method})")


def _threads_text(n: int) -> str:
    return "1 CPU thread" if n == 1 else f"{n} CPU threads"


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"
