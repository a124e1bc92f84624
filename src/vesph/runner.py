"""Run a case into a self-describing run folder: the time loop's bookkeeping and I/O.

``run(case, out)`` writes ``case.toml``, ``history.csv`` (one row per ``run.output_every``),
``snapshots/*.vtu`` with ``snapshots.pvd`` (every ``run.snapshot_every``) and ``run.json``
(versions, machine, timings, counts, throughput, status). Each file is written so that an
interruption at any moment leaves it valid (see :mod:`vesph.output`).
"""

import datetime as _dt
import json
import math
import signal
import sys
import threading
import time
import tomllib
import warnings
from dataclasses import dataclass
from pathlib import Path

from . import _testhooks
from .case import CaseError, case_from_dict, case_to_dict, case_to_toml, load_case
from .checkpoint import CHECKPOINT_FILE, CheckpointError, check_against, read_checkpoint, write_checkpoint
from .geometry import count_particles
from .isotropy import history_measures
from .output import (CASE_FILE, HISTORY_COLUMNS, RUN_JSON_FILE, OutputError, RunFolder, git_commit,
                     machine_info)
from .params import shift_of
from .simulation import BlowUpError, Simulation
from .stability import choose_dt, violated_bounds


class StabilityWarning(UserWarning):
    """dt exceeds one of the stability bounds (docs/numerics.md, "Time integration")."""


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


def shifting_note(case) -> list[str]:
    """The message, if any, of a drop case whose particle shifting is on but shifts nothing: its
    speed U (params.shift_of) is 0, as numerics.shifting_speed = "drop" gives for a drop at rest
    (docs/validation.md case 8: without shifting a sessile drop's contact line crowds into the
    wall and throws particles off)."""
    n = case.numerics
    if case.geometry.kind != "drop" or n.shifting <= 0.0 or shift_of(case, 1.0)["D"] != 0.0:
        return []
    f = case.fluid
    if f.surface_tension > 0.0:
        speed = (2.0 * f.surface_tension / (f.rho0 * case.drop.diameter)) ** 0.5
        hint = f"{speed:.3g} (the capillary speed sqrt(sigma / (rho0 R)))"
    else:
        hint = "a speed of the flow, m/s"
    return [f"numerics.shifting = {n.shifting:g} shifts nothing: numerics.shifting_speed = "
            f"{n.shifting_speed!r} gives U = 0 (\"drop\" is |drop.velocity|); a drop at rest needs a "
            f"speed (without one a drop on the wall crowds its contact line into the wall and "
            f"throws particles off): set numerics.shifting_speed = {hint}"]


def warn_stability(case) -> list[str]:
    """Warn (StabilityWarning) for each bound that the case's dt exceeds, and for particle
    shifting that shifts nothing (:func:`shifting_note`); returns the messages."""
    dt = choose_dt(case)
    msgs = [f"dt = {dt:.3g} s exceeds the {b.name} stability bound {b.dt_max:.3g} s ({b.formula}); "
            f"the run may blow up: lower numerics.dt or use numerics.dt = \"auto\""
            for b in violated_bounds(case, dt)] + shifting_note(case)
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
    if case.numerics.device == "cuda":
        from .device import check_device

        check_device()            # vesph.device.DeviceError before any run folder is written
    folder = RunFolder(out, force=force)
    stability_msgs = warn_stability(case)
    case_text = case_to_toml(case)
    folder.write_case(case_text)
    meta = {"vesph_run_format": 1, "case": case.name, "status": "running",
            **_provenance(command, case_text),
            "particles": count_particles(case), "stability_warnings": stability_msgs}
    folder.write_run_json(meta)
    return _time_loop(folder, case, case_text, meta, progress, checkpoint=None)


# the case keys that `vesph resume --set` may change: they do not change the part already computed
RESUME_KEYS = ("run.t_end",)


def _n_steps(t_end: float, dt: float) -> int:
    """The steps of a run to t_end: ceil(t_end / dt), a hair's tolerance for t_end = k dt."""
    return int(math.ceil(t_end / dt - 1e-9))


def _case_diff(a, b, ignore=()) -> list[str]:
    """The keys ("[section] key", "name") in which two cases differ, less ``ignore`` ("section.key")."""
    a, b = case_to_dict(a), case_to_dict(b)
    return [f"[{s}] {k}" for s in a if isinstance(a[s], dict) for k in a[s]
            if a[s][k] != b.get(s, {}).get(k) and f"{s}.{k}" not in ignore] + \
        (["name"] if a["name"] != b["name"] else [])


def _resume_key(item: str) -> str:
    target = item.partition("=")[0]
    return ".".join(part.strip() for part in target.strip().split("."))


def resume(run_dir, *, overrides=(), t_end=None, progress=True, command=None) -> RunResult:
    """Continue the run in ``run_dir`` from its last checkpoint (checkpoint.h5) to run.t_end.

    The continuation is bit for bit the uninterrupted run: history rows and snapshots after the
    checkpoint's step are dropped first, so the folder ends with neither duplicates nor gaps.

    ``overrides`` (``"run.t_end=0.1"``, as ``vesph resume --set``) or ``t_end`` (s) extend a
    completed or interrupted run, or shorten an interrupted one, to a new end: the folder then
    ends exactly as a run straight to that end (the old end's extra history row and snapshot,
    written only because it was the last step, are dropped), case.toml and run.json say the new
    end, and run.json's ``resumes`` records the change. Only the keys RESUME_KEYS may be set; a
    new end before the checkpoint (the part already computed) is refused.

    Raises :class:`vesph.output.OutputError` (not a run folder), :class:`vesph.case.CaseError`
    (a bad case.toml, a bad or refused override) or :class:`vesph.checkpoint.CheckpointError` (a
    missing, corrupt, foreign or incompatible checkpoint) before anything in the folder is changed.
    """
    path = Path(run_dir)
    if not (path / CASE_FILE).is_file():
        what = "no such folder" if not path.exists() else f"no {CASE_FILE} in it"
        raise OutputError(f"cannot resume '{path}': not a run folder ({what}); "
                          "give the --out folder of a vesph run")
    overrides = list(overrides) + ([f"run.t_end={float(t_end)!r}"] if t_end is not None else [])
    case = load_case(path / CASE_FILE, overrides)     # a bad key or value: CaseError, as vesph run
    for item in overrides:
        if _resume_key(item) not in RESUME_KEYS:
            raise CaseError(f"--set {item}: vesph resume cannot change {_resume_key(item)}: it "
                            "would change the part of the run already computed (only "
                            f"{', '.join(RESUME_KEYS)} can be changed); start a new run with vesph run")
    new_end = any(_resume_key(item) == "run.t_end" for item in overrides)
    ckpt = read_checkpoint(path / CHECKPOINT_FILE)
    try:
        stored = case_from_dict(tomllib.loads(ckpt.case_toml), origin=f"{ckpt.path} (case_toml)")
    except (tomllib.TOMLDecodeError, CaseError) as exc:
        raise CheckpointError(f"checkpoint '{ckpt.path}': its case is not valid: {exc}") from None
    # with --set run.t_end the new end replaces both case.toml's and the checkpoint's (they may
    # differ if an earlier extension was killed between writing the two)
    diff = _case_diff(stored, case, ignore=RESUME_KEYS if new_end else ())
    if diff:
        hint = (f"; to extend the run: vesph resume {path} --set run.t_end={case.run.t_end:g}"
                if diff == ["[run] t_end"] else "")
        raise CheckpointError(f"checkpoint '{ckpt.path}' was written for another case than "
                              f"'{path / CASE_FILE}' (they differ in {', '.join(diff)}); "
                              "restore case.toml or start a new run" + hint)
    dt = choose_dt(case)
    n_new, n_old = _n_steps(case.run.t_end, dt), _n_steps(stored.run.t_end, dt)
    if n_new < ckpt.step or (n_new == ckpt.step and n_old != ckpt.step):
        raise CaseError(f"run.t_end = {case.run.t_end:g} s: the run is already at step {ckpt.step} "
                        f"(its checkpoint, t = {ckpt.t:.6g} s) and it would end at step {n_new}: "
                        f"give run.t_end > {ckpt.t:.6g} s (the part already computed stays)")
    meta = _read_meta(path)
    meta.update(status="running", **_provenance(command, case_to_toml(case)))
    entry = {"from_step": ckpt.step, "from_t": ckpt.t, "started": meta["started"],
             "command": meta["command"]}
    if case.run.t_end != stored.run.t_end:
        entry.update(t_end_from=stored.run.t_end, t_end_to=case.run.t_end)
    meta.setdefault("resumes", []).append(entry)
    return _time_loop(path, case, case_to_toml(case), meta, progress, checkpoint=ckpt)


def _time_loop(out, case, case_text, meta, progress, *, checkpoint) -> RunResult:
    """The time loop of run() (``checkpoint`` None: a fresh RunFolder ``out``) and resume()."""
    resuming = checkpoint is not None
    folder = out
    sim = None
    loop_s = 0.0
    try:
        t0 = time.perf_counter()
        sim = Simulation(case)    # builds particles and the first rates (JIT compile on a first run)
        if resuming:
            check_against(checkpoint, sim)
            sim.restore_state(checkpoint.state())
            loop_s = checkpoint.loop_s
            folder = RunFolder(out, resume=True)      # only now, when the checkpoint fits
            folder.truncate_after(checkpoint.step)
            k = checkpoint.step
            if k < _n_steps(case.run.t_end, sim.dt):
                # a run extended past an old end (or one interrupted after its last step and then
                # extended): the old end's row and snapshot, written because it was the last
                # step, are not on the schedule of a run that goes on
                every_out = _steps_every(case.run.output_every, sim.dt)
                every_snap = _steps_every(case.run.snapshot_every, sim.dt)
                folder.forget_step(k, row=k % every_out != 0,
                                   snapshot=k % every_out != 0 or k % every_snap != 0)
        setup_s = time.perf_counter() - t0
    except BaseException as err:
        if not resuming:
            meta.update(status="interrupted" if isinstance(err, KeyboardInterrupt) else "failed",
                        error=f"during setup: {type(err).__name__}: {err}")
            folder.write_run_json(meta)
            folder.close()
        raise
    dt = sim.dt
    n_steps = _n_steps(case.run.t_end, dt)
    every_out = _steps_every(case.run.output_every, dt)
    every_snap = _steps_every(case.run.snapshot_every, dt)
    every_ckpt = _steps_every(case.run.checkpoint_every, dt)
    ckpt_path = folder.path / CHECKPOINT_FILE
    meta.update({"dt": dt, "n_steps": n_steps, "threads": _threads(),
                 "timings": {"setup_s": setup_s, "checkpoint_s": 0.0}, "checkpoints": 0})
    last_ckpt = {"step": checkpoint.step if resuming else -1, "wall": time.perf_counter()}

    def write_ckpt(loop_s):
        c0 = time.perf_counter()
        write_checkpoint(ckpt_path, sim.checkpoint_state(), case_text, loop_s=loop_s,
                         threads=_threads())
        last_ckpt.update(step=sim.step_count, wall=time.perf_counter())
        meta["timings"]["checkpoint_s"] += last_ckpt["wall"] - c0
        meta["checkpoints"] += 1
        meta["last_checkpoint"] = {"step": sim.step_count, "t": sim.t}
        folder.write_run_json(meta)

    def healthy_or_snapshot(diag):
        try:
            sim.check_health(diag)
        except BlowUpError:
            folder.write_snapshot(sim.step_count, sim.t, sim.snapshot_fields())
            raise    # the last good checkpoint stays: the failing state is never checkpointed

    bar = _Progress(progress, case.run.t_end, sim.n_fluid)
    stop = _StopOnSignal()
    loop_s0 = loop_s
    try:
        with stop, bar:
            t_loop = time.perf_counter() - loop_s0    # loop_s continues a resumed run's wall_s
            if not resuming:
                diag = sim.diagnostics()
                _record(folder, sim, diag, 0.0, snapshot=True)
                write_ckpt(0.0)
            elif checkpoint.case_toml != case_text:
                # a new run.t_end: the same state under the new case first, then case.toml, so
                # that a plain vesph resume after a kill from here on finds the two agreeing
                write_ckpt(loop_s0)
                folder.write_case(case_text)
            while True:
                if stop.signum is not None:
                    if last_ckpt["step"] != sim.step_count:
                        healthy_or_snapshot(sim.diagnostics())
                        loop_s = time.perf_counter() - t_loop
                        write_ckpt(loop_s)
                    raise RunInterrupted(stop.signum, sim.step_count, sim.t, folder.path)
                if sim.step_count >= n_steps:
                    break
                sim.step()
                k = sim.step_count
                _testhooks.after_step(k)
                last = k == n_steps
                ckpt_due = (k % every_ckpt == 0 or last
                            or time.perf_counter() - last_ckpt["wall"] >= case.run.checkpoint_wall_s)
                if (k % every_out == 0 or k % every_snap == 0 or last or k % HEALTH_EVERY == 0
                        or ckpt_due):
                    diag = sim.diagnostics()
                    loop_s = time.perf_counter() - t_loop
                    healthy_or_snapshot(diag)
                    if k % every_out == 0 or last:
                        loop_s = time.perf_counter() - t_loop
                        _record(folder, sim, diag, loop_s, snapshot=(k % every_snap == 0 or last))
                        bar.update(sim.t, k, loop_s)
                    if ckpt_due:
                        write_ckpt(time.perf_counter() - t_loop)
            loop_s = time.perf_counter() - t_loop
    except BlowUpError as err:
        meta.update(status="failed", error=str(err))
        raise
    except RunInterrupted as err:
        meta.update(status="interrupted", interrupted={"signal": err.signal_name, "step": err.step,
                                                       "t": err.t})
        raise
    except KeyboardInterrupt:
        meta.update(status="interrupted")
        raise
    except Exception as err:
        meta.update(status="failed", error=f"{type(err).__name__}: {err}")
        raise
    finally:
        steps = sim.step_count
        meta["timings"].update(loop_s=loop_s, steps=steps,
                               neighbour_builds=sim.n_neighbour_builds)
        meta["fluid_particle_steps_per_s"] = (sim.n_fluid * steps / loop_s) if loop_s > 0 else None
        meta["finished"] = _dt.datetime.now().isoformat(timespec="seconds")
        if meta["status"] == "running":
            meta["status"] = "completed"
        try:
            folder.write_run_json(meta)
        except OutputError:
            if meta["status"] == "completed":
                raise
            # a full disk also fails run.json: keep the error that stopped the run
        finally:
            folder.close()
    return RunResult(path=folder.path, simulation=sim, meta=meta)


class RunInterrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM stopped the time loop; a checkpoint of the current step was written."""

    def __init__(self, signum, step, t, path):
        self.signum, self.step, self.t, self.path = signum, step, t, Path(path)
        self.signal_name = signal.Signals(signum).name
        self.exit_code = 128 + signum
        super().__init__(f"interrupted at step {step} (t = {t:.6g} s); resume with: "
                         f"vesph resume {self.path}")


class _StopOnSignal:
    """Within the block, SIGINT and SIGTERM only set ``signum`` (the time loop then checkpoints
    and stops); the previous handlers come back on exit. Outside the main thread (where Python
    cannot install handlers) it does nothing."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self.signum = None
        self._old = {}

    def _handler(self, signum, frame):
        if self.signum is None:
            self.signum = signum

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for s in self.SIGNALS:
                self._old[s] = signal.signal(s, self._handler)
        return self

    def __exit__(self, *exc):
        for s, handler in self._old.items():
            signal.signal(s, handler)
        self._old = {}


def _provenance(command, case_text) -> dict:
    """Who ran what where: versions, git commit, machine, command line and the resolved case."""
    from . import __version__

    mi = machine_info()
    return {"vesph_version": __version__, "git_commit": git_commit(),
            "versions": mi.get("versions"), "machine": mi,
            "command": list(command) if command is not None else list(sys.argv),
            "started": _dt.datetime.now().isoformat(timespec="seconds"), "case_toml": case_text}


def _read_meta(path: Path) -> dict:
    """run.json of a run folder, or a fresh dict if it is missing or unreadable (kill -9 safe)."""
    try:
        meta = json.loads((path / RUN_JSON_FILE).read_text(encoding="utf-8"))
        return meta if isinstance(meta, dict) else {}
    except (OSError, ValueError):
        return {"vesph_run_format": 1}


HEALTH_EVERY = 50   # steps between blow-up checks (NaN, density, escaped particles)


def _record(folder, sim, diag, loop_s, snapshot):
    c = sim.case
    row = {k: diag[k] for k in HISTORY_COLUMNS if k in diag}
    row["wall_s"] = loop_s
    # the lattice's imprint (vesph.isotropy), from the fluid positions diagnostics() just read
    row.update(history_measures(sim.x[: sim.n_fluid], c.numerics.dx, c.drop.center,
                                c.geometry.kind == "drop"))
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
