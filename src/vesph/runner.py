"""Run a case into a self-describing run folder: the time loop's bookkeeping and I/O.

``run(case, out)`` writes ``case.toml``, ``history.csv`` (one row per ``run.output_every``),
``snapshots/*.vtu`` with ``snapshots.pvd`` (every ``run.snapshot_every``) and ``run.json``
(versions, machine, timings, counts, throughput, status). Each file is written so that an
interruption at any moment leaves it valid (see :mod:`vesph.output`).
"""

import datetime as _dt
import math
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

from .case import case_to_toml
from .geometry import count_particles
from .output import HISTORY_COLUMNS, RunFolder, machine_info
from .simulation import BlowUpError, Simulation
from .stability import choose_dt, violated_bounds


class StabilityWarning(UserWarning):
    """dt exceeds one of the stability bounds of SPEC section 6."""


@dataclass
class RunResult:
    """What a finished run leaves: its folder, the final simulation state and run.json's content."""

    path: Path
    simulation: Simulation
    meta: dict


def default_out_dir(case) -> Path:
    """runs/<case name>-<timestamp>."""
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{case.name}-{stamp}"


def warn_stability(case) -> list[str]:
    """Warn (StabilityWarning) for each bound that the case's dt exceeds; returns the messages."""
    dt = choose_dt(case)
    msgs = [f"dt = {dt:.3g} s exceeds the {b.name} stability bound {b.dt_max:.3g} s ({b.formula}); "
            f"the run may blow up: lower numerics.dt or use numerics.dt = \"auto\""
            for b in violated_bounds(case, dt)]
    for m in msgs:
        warnings.warn(m, StabilityWarning, stacklevel=2)
    return msgs


def _steps_every(interval: float, dt: float) -> int:
    return max(1, int(round(interval / dt)))


def run(case, out=None, *, force=False, progress=True, command=None) -> RunResult:
    """Run ``case`` (a :class:`vesph.case.Case`) into the folder ``out`` (default runs/<name>-<time>).

    Raises :class:`vesph.output.OutputError` for an unusable folder (before anything runs) and
    :class:`vesph.simulation.BlowUpError` if the run goes unstable (after writing the failing
    state as a snapshot and run.json with status "failed").
    """
    out = Path(out) if out is not None else default_out_dir(case)
    folder = RunFolder(out, force=force)
    stability_msgs = warn_stability(case)
    folder.write_case(case_to_toml(case))
    meta = {"vesph_run_format": 1, "case": case.name, "status": "running",
            "command": command if command is not None else sys.argv,
            "started": _dt.datetime.now().isoformat(timespec="seconds"),
            "machine": machine_info(), "particles": count_particles(case),
            "stability_warnings": stability_msgs}
    folder.write_run_json(meta)

    t0 = time.perf_counter()
    sim = Simulation(case)        # builds particles and the first rates (JIT compile on a first run)
    setup_s = time.perf_counter() - t0
    dt = sim.dt
    n_steps = int(math.ceil(case.run.t_end / dt - 1e-9))
    every_out = _steps_every(case.run.output_every, dt)
    every_snap = _steps_every(case.run.snapshot_every, dt)
    meta.update({"dt": dt, "n_steps": n_steps, "threads": _threads(),
                 "timings": {"setup_s": setup_s}})

    loop_s = 0.0
    bar = _Progress(progress, case.run.t_end, sim.n_fluid)
    try:
        with bar:
            diag = sim.diagnostics()
            _record(folder, sim, diag, 0.0, snapshot=True)
            t_loop = time.perf_counter()
            while sim.step_count < n_steps:
                sim.step()
                k = sim.step_count
                last = k == n_steps
                if k % every_out == 0 or k % every_snap == 0 or last or k % HEALTH_EVERY == 0:
                    diag = sim.diagnostics()
                    try:
                        sim.check_health(diag)
                    except BlowUpError:
                        loop_s = time.perf_counter() - t_loop
                        folder.write_snapshot(k, sim.t, sim.snapshot_fields())
                        raise
                    if k % every_out == 0 or last:
                        loop_s = time.perf_counter() - t_loop
                        _record(folder, sim, diag, loop_s, snapshot=(k % every_snap == 0 or last))
                        bar.update(sim.t, k, loop_s)
            loop_s = time.perf_counter() - t_loop
    except BlowUpError as err:
        meta.update(status="failed", error=str(err))
        raise
    except KeyboardInterrupt:
        meta.update(status="interrupted")
        raise
    finally:
        steps = sim.step_count
        meta["timings"].update(loop_s=loop_s, steps=steps,
                               neighbour_builds=sim.n_neighbour_builds)
        meta["fluid_particle_steps_per_s"] = (sim.n_fluid * steps / loop_s) if loop_s > 0 else None
        meta["finished"] = _dt.datetime.now().isoformat(timespec="seconds")
        if meta["status"] == "running":
            meta["status"] = "completed"
        folder.write_run_json(meta)
        folder.close()
    return RunResult(path=out, simulation=sim, meta=meta)


HEALTH_EVERY = 50   # steps between blow-up checks (NaN, density, escaped particles)


def _record(folder, sim, diag, loop_s, snapshot):
    row = {k: diag[k] for k in HISTORY_COLUMNS if k != "wall_s"}
    row["wall_s"] = loop_s
    folder.append_history(row)
    if snapshot:
        folder.write_snapshot(sim.step_count, sim.t, sim.snapshot_fields())


def _threads() -> int:
    import numba

    return numba.get_num_threads()


class _Progress:
    """A rich progress bar over simulated time with ETA and fluid-particle-steps per second."""

    def __init__(self, enabled, t_end, n_fluid):
        self.enabled = enabled
        self.n_fluid = n_fluid
        self.t_end = t_end
        if enabled:
            from rich.progress import (BarColumn, Progress, TextColumn, TimeElapsedColumn,
                                       TimeRemainingColumn)

            self._p = Progress(TextColumn("[bold]vesph[/]"), BarColumn(),
                               TextColumn("t = {task.fields[t]:.4f} / {task.total:.4f} s"),
                               TextColumn("{task.fields[rate]}"), TimeElapsedColumn(),
                               TextColumn("ETA"), TimeRemainingColumn(), transient=False)
            self._task = None

    def __enter__(self):
        if self.enabled:
            self._p.__enter__()
            self._task = self._p.add_task("run", total=self.t_end, t=0.0, rate="")
        return self

    def __exit__(self, *exc):
        if self.enabled:
            self._p.__exit__(*exc)

    def update(self, t, steps, loop_s):
        if self.enabled:
            rate = f"{self.n_fluid * steps / loop_s:.3g} particle-steps/s" if loop_s > 0 else ""
            self._p.update(self._task, completed=t, t=t, rate=rate)
