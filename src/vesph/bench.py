"""`vesph bench`: CPU throughput of full time steps, the time per phase and the memory per particle.

A benchmark case is a preset with the drop started just above the wall (centre at D/2 + 2 dx) with
the preset's velocity, so that the wall takes part from the first step. After ``warmup`` steps
(JIT compilation, first neighbour list) and on to the list's first rebuild (at most
``WARMUP_REBUILD_STEPS`` more), ``repeat`` blocks of ``steps`` full steps are timed: every pass,
the neighbour-list rebuilds and integration, with the history diagnostics and the health check
at the runner's rate (every ``runner.HEALTH_EVERY`` steps). The figure reported is the
median block's fluid-particle-steps/s. The time per phase comes from timing each pass of the steps
themselves (:attr:`vesph.simulation.Simulation.profile`: the passes of :mod:`vesph.scheme` and
the kicks and drift), so the phases add up to the step and "other" is what is left (the
diagnostics, Python overhead).

Every row `vesph bench` measures is also kept in the user's cache (:func:`record_rate`,
:func:`measured_rates`), so that `vesph info` can estimate a run's cost from a rate measured on
this machine rather than a nominal one.
"""

import csv
import json
import os
import resource
import socket
import statistics
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from . import simulation
from .case import load_case

@dataclass
class BenchResult:
    """One benchmark row. Times in ms per step (phases averaged over all timed steps)."""

    case: str
    dx: float
    n_fluid: int
    n_total: int
    steps: int
    repeat: int
    threads: int
    fluid_particle_steps_per_s: float      # over the median block time
    block_rates: list
    step_ms: float                          # median block, ms per step
    # per second of CPU time of all threads (time.process_time): what a step costs whatever the
    # other load on the machine; on n otherwise idle cores the wall rate is at most n times this
    fluid_particle_steps_per_cpu_s: float
    phase_ms: dict                          # label -> ms per step (mean over all timed steps)
    neighbour_builds: int                   # during the timed steps
    neighbours_per_fluid: float             # listed (radius 2h + skin), at the end
    state_bytes_per_particle: float         # every array the Simulation holds / n_total
    peak_rss_mib: float                     # the process's peak resident memory so far
    extra: dict = field(default_factory=dict)


WARMUP_REBUILD_STEPS = 500   # at most this many more warm-up steps, waiting for the first rebuild


def bench_case(name, dx, overrides=()):
    """The case ``name`` at spacing dx with the drop just above the wall (see the module docstring),
    on the CPU (benchmarks/gpu_bench.py times the CUDA backend)."""
    over = [*overrides, "numerics.device=cpu"]
    base = load_case(name, [f"numerics.dx={dx}", *over])
    D = base.drop.diameter
    cx, cy = base.drop.center[0], base.drop.center[1]
    return load_case(name, [f"numerics.dx={dx}", f"drop.center=[{cx},{cy},{D / 2 + 2 * dx}]",
                            *over])


def state_bytes(sim) -> int:
    """Bytes of every numpy array a Simulation holds (state, rates, neighbour lists, layout)."""
    seen = {}
    for obj in (sim, sim.layout, sim.backend):
        for v in vars(obj).values():
            for a in (v if isinstance(v, tuple) else (v,)):     # e.g. the lists' tuples
                if isinstance(a, np.ndarray):
                    seen[id(a)] = a.nbytes
    return sum(seen.values())


def _steps(sim, n, health_every):
    for _ in range(n):
        sim.step()
        if sim.step_count % health_every == 0:
            sim.check_health(sim.diagnostics())


def run_bench(name="drop-ptt", dx=1e-3, steps=100, repeat=3, warmup=10, overrides=()) -> BenchResult:
    """Benchmark one case on the CPU; see the module docstring."""
    import numba as nb

    from .runner import HEALTH_EVERY

    case = bench_case(name, dx, overrides)
    sim = simulation.Simulation(case)
    _steps(sim, warmup, HEALTH_EVERY)
    # and on to the first rebuild: it compiles the list's builder for a second signature (the
    # previous list's row lengths as a hint), 12 s on a cold cache, which had fallen in the timed
    # steps and made their phase table's mean (not the median rate) wrong
    for _ in range(WARMUP_REBUILD_STEPS):
        if sim.n_neighbour_builds >= 2:
            break
        _steps(sim, 1, HEALTH_EVERY)
    rates, block_s, block_cpu = [], [], []
    builds0 = sim.n_neighbour_builds
    sim.profile, sim.timings = True, {}
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        _steps(sim, steps, HEALTH_EVERY)
        dt = time.perf_counter() - t0
        block_s.append(dt)
        block_cpu.append(time.process_time() - c0)
        rates.append(sim.n_fluid * steps / dt)
    sim.profile = False
    n_timed = steps * repeat
    phase_ms = {k: v / n_timed * 1e3 for k, v in sim.timings.items() if v > 0.0}
    phase_ms["other"] = sum(block_s) / n_timed * 1e3 - sum(phase_ms.values())
    nf = sim.n_fluid
    return BenchResult(
        case=name, dx=dx, n_fluid=nf, n_total=int(sim.x.shape[0]), steps=steps, repeat=repeat,
        threads=nb.get_num_threads(),
        fluid_particle_steps_per_s=nf * steps / statistics.median(block_s),
        fluid_particle_steps_per_cpu_s=nf * steps / statistics.median(block_cpu),
        block_rates=rates, step_ms=statistics.median(block_s) / steps * 1e3, phase_ms=phase_ms,
        neighbour_builds=sim.n_neighbour_builds - builds0,
        neighbours_per_fluid=float(sim.backend.nl.start[nf] - sim.backend.nl.start[0]) / nf,
        state_bytes_per_particle=state_bytes(sim) / sim.x.shape[0],
        peak_rss_mib=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)


RATE_FILE = "measured_rates.json"     # in rate_cache_dir(): the last bench row per (machine, code, case, dx, threads)


def rate_cache_dir() -> Path:
    """The user's cache folder of vesph ($XDG_CACHE_HOME/vesph, else ~/.cache/vesph)."""
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "vesph"


def _rate_entry(r: BenchResult) -> dict:
    from . import COMPILED_SOURCE_DIGEST

    return {"host": socket.gethostname(), "cpu_count": os.cpu_count(), "code": COMPILED_SOURCE_DIGEST,
            "case": r.case, "dx": r.dx,
            "threads": r.threads, "n_fluid": r.n_fluid, "steps": r.steps * r.repeat,
            "fluid_particle_steps_per_s": r.fluid_particle_steps_per_s,
            "fluid_particle_steps_per_cpu_s": r.fluid_particle_steps_per_cpu_s,
            "when": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}


def record_rate(result: BenchResult, folder=None) -> Path:
    """Keep ``result``'s rate in the cache (folder: default :func:`rate_cache_dir`), replacing an
    earlier row of the same machine, case, dx and thread count. Returns the file."""
    path = Path(folder or rate_cache_dir()) / RATE_FILE
    entry = _rate_entry(result)
    key = ("host", "code", "case", "dx", "threads")
    rows = [e for e in measured_rates(path.parent, this_machine=False)
            if tuple(e.get(k) for k in key) != tuple(entry[k] for k in key)]
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(rows + [entry], indent=1) + "\n")
    tmp.replace(path)            # atomic: a reader never sees half a file
    return path


def measured_rates(folder=None, this_machine=True) -> list:
    """The cached bench rows (dicts of :func:`record_rate`), by default only those of this machine
    and of this code (vesph.COMPILED_SOURCE_DIGEST: a rate measured before an upgrade or an edit
    of the passes is not this code's); [] without a cache or with an unreadable one."""
    path = Path(folder or rate_cache_dir()) / RATE_FILE
    try:
        rows = json.loads(path.read_text())
    except (OSError, ValueError):
        return []
    if not isinstance(rows, list):
        return []
    rows = [e for e in rows if isinstance(e, dict) and e.get("fluid_particle_steps_per_s", 0) > 0]
    if this_machine:
        from . import COMPILED_SOURCE_DIGEST

        host = socket.gethostname()
        rows = [e for e in rows
                if e.get("host") == host and e.get("code") == COMPILED_SOURCE_DIGEST]
    return rows


TABLE_PHASES = ("neighbours", "gradient", "stress", "momentum", "surface", "shift", "other")
# the table's "surface" column: the passes of fluid.surface_tension (vesph.scheme)
SURFACE_PASSES = ("surface_normal", "curvature", "surface_force")


def _phase(r, p):
    if p == "surface":
        return sum(r.phase_ms.get(q, 0.0) for q in SURFACE_PASSES)
    return r.phase_ms.get(p, 0.0)


def format_table(results) -> str:
    """A plain-text table of BenchResults: one row per case and dx."""
    head = (f"{'case':<15} {'dx':>8} {'fluid':>7} {'total':>7} {'fp-steps/s':>10} {'per CPU-s':>9} "
            f"{'ms/step':>8} "
            + " ".join(f"{p.split()[0][:9]:>9}" for p in TABLE_PHASES)
            + f" {'nbrs':>5} {'B/part':>7} {'peak MiB':>8}")
    lines = [head]
    for r in results:
        lines.append(f"{r.case:<15} {r.dx:>8.3g} {r.n_fluid:>7} {r.n_total:>7} "
                     f"{r.fluid_particle_steps_per_s:>10.3g} {r.fluid_particle_steps_per_cpu_s:>9.3g} "
                     f"{r.step_ms:>8.2f} "
                     + " ".join(f"{_phase(r, p):>9.2f}" for p in TABLE_PHASES)
                     + f" {r.neighbours_per_fluid:>5.0f} {r.state_bytes_per_particle:>7.0f}"
                     f" {r.peak_rss_mib:>8.0f}")
    lines.append("fp-steps/s: fluid-particle-steps per wall-clock second; per CPU-s: per second of "
                 "CPU time of all threads; phases in ms per step (wall clock; neighbour list: "
                 "amortised over its rebuilds); nbrs: listed neighbours per fluid particle; "
                 "B/part: array bytes per particle")
    return "\n".join(lines)


def write_results(results, path) -> Path:
    """Write BenchResults as JSON (path ending .json) or CSV (anything else, phases as columns)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rows = [asdict(r) for r in results]
    if path.suffix == ".json":
        path.write_text(json.dumps(rows, indent=2) + "\n")
        return path
    labels = sorted({k for r in rows for k in r["phase_ms"]})
    keys = [k for k in rows[0] if k not in ("phase_ms", "block_rates", "extra")]
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(keys + [f"{p} ms" for p in labels])
        for r in rows:
            w.writerow([r[k] for k in keys] + [r["phase_ms"].get(p, 0.0) for p in labels])
    return path
