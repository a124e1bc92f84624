"""The `vesph` command line: run, resume, info, presets, show, study, fit, plot, bench."""

import os
import sys
import warnings
from pathlib import Path
from typing import List, Optional

import typer

from .case import CaseError, load_case, preset_names, preset_text

try:                             # typer renders help with rich markup, where "[sweep]" is a tag
    from rich.markup import escape as _literal
except ImportError:              # plain click help: brackets print as they are
    def _literal(text: str) -> str:
        return text

app = typer.Typer(add_completion=False, pretty_exceptions_enable=False, no_args_is_help=True,
                  help="vesph: viscoelastic free-surface SPH (Xu, Peng & Deng 2015 drop impact).")

SET_HELP = "Override a case value, e.g. --set numerics.dx=1e-3 (value parsed as TOML; a bare word is a string). Repeatable."


def _fail(message: str, code: int = 2) -> None:
    typer.echo(f"vesph: error: {message}", err=True)
    raise typer.Exit(code)


def _load(case: str, overrides: Optional[List[str]]):
    try:
        return load_case(case, overrides or ())
    except CaseError as err:
        _fail(str(err))


@app.command()
def run(case: str = typer.Argument(..., help="A preset name (see `vesph presets`) or a case TOML file."),
        set_: Optional[List[str]] = typer.Option(None, "--set", help=SET_HELP),
        out: Optional[Path] = typer.Option(None, "--out", help="Run folder (default runs/<case>-<timestamp>)."),
        force: bool = typer.Option(False, "--force", help="Overwrite an existing run folder."),
        quiet: bool = typer.Option(False, "--quiet", help="No progress bar."),
        device: Optional[str] = typer.Option(None, "--device", help="cpu or cuda: overrides numerics.device.")):
    """Run a case and write its run folder."""
    from .output import OutputError
    from .runner import StabilityWarning, run as run_case
    from .simulation import BlowUpError

    c = _load(case, list(set_ or ()) + ([f"numerics.device={device}"] if device is not None else []))
    if c.numerics.device == "cuda":
        from .device import DeviceError, check_device

        try:
            check_device()
        except DeviceError as err:
            _fail(str(err))
    _execute(lambda: run_case(c, out, force=force, progress=not quiet, command=sys.argv))


@app.command()
def resume(run_dir: Path = typer.Argument(..., help="The folder of an interrupted or finished run (its --out)."),
           set_: Optional[List[str]] = typer.Option(None, "--set", help="Only run.t_end=SECONDS: extend the run (or shorten an interrupted one) to this end, bit for bit as a run straight to it."),
           quiet: bool = typer.Option(False, "--quiet", help="No progress bar.")):
    """Continue an interrupted run from its last checkpoint (checkpoint.h5) to run.t_end, or extend a run with --set run.t_end=..."""
    from .runner import resume as resume_run

    _execute(lambda: resume_run(run_dir, overrides=list(set_ or ()), progress=not quiet,
                                command=sys.argv), resumed=True)


def _execute(start, resumed=False) -> None:
    """Run ``start()`` (run or resume) and turn every way it can end into one line and an exit code:
    0 done, 2 bad input (case, folder, checkpoint), 3 blow-up, 128 + signal number if interrupted."""
    from .checkpoint import CheckpointError
    from .output import OutputError
    from .runner import RunInterrupted, StabilityWarning
    from .simulation import BlowUpError

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", StabilityWarning)
        try:
            result = start()
        except (OutputError, CaseError, CheckpointError) as err:
            _fail(str(err))
        except BlowUpError as err:
            _fail(f"{err}. The run folder keeps the history, the last good checkpoint and the "
                  "failing state as its last snapshot.", 3)
        except RunInterrupted as err:
            typer.echo(f"vesph: {err}", err=True)
            raise typer.Exit(err.exit_code)
        except KeyboardInterrupt:
            _fail("interrupted; the run folder keeps everything written so far.", 130)
        except Exception as err:     # a bug: one line, the traceback only with VESPH_DEBUG=1
            if os.environ.get("VESPH_DEBUG"):
                raise
            _fail(f"internal error {type(err).__name__}: {err} (rerun with VESPH_DEBUG=1 for the "
                  "traceback and please report it)", 1)
        finally:
            for w in caught:
                typer.echo(f"vesph: warning: {w.message}", err=True)
    meta = result.meta
    if resumed and meta["resumes"][-1]["from_step"] >= meta["n_steps"]:
        typer.echo(f"vesph: {result.path} is already complete ({meta['n_steps']} steps); "
                   "nothing to resume")
        return
    rate = meta["fluid_particle_steps_per_s"]
    done = "resumed and finished" if resumed else "finished"
    if resumed and "t_end_to" in meta["resumes"][-1]:
        done = f"extended to t_end = {meta['resumes'][-1]['t_end_to']:g} s, resumed and finished"
    typer.echo(f"vesph: {done} {meta['timings']['steps']} steps in {meta['timings']['loop_s']:.1f} s "
               f"({rate:.3g} fluid-particle-steps/s); results in {result.path}"
               if rate is not None else f"vesph: {done} at step {meta['timings']['steps']}; "
               f"results in {result.path}")


@app.command()
def info(case: str = typer.Argument(..., help="A preset name or a case TOML file."),
         set_: Optional[List[str]] = typer.Option(None, "--set", help=SET_HELP),
         probe: bool = typer.Option(False, "--probe", help="Measure the rate first: a few seconds of steps of this case at dx = max(dx, 1e-3), kept like a `vesph bench` figure.")):
    """Print particle counts, h, mass, stability bounds, memory and cost, without running.

    The cost is estimated from the rate `vesph bench` (or --probe) last measured on this machine."""
    from .info import format_summary, probe_rate

    c = _load(case, set_)
    rate = source = None
    if probe:
        try:
            rate = probe_rate(case, list(set_ or ()))
        except CaseError as err:
            _fail(str(err))
        source = "measured now by --probe"
    typer.echo(format_summary(c, rate, source))


@app.command()
def presets():
    """List the built-in cases."""
    for name in preset_names():
        c = load_case(name)
        # the model's own parameter (fluid.alpha, L2 or epsilon)
        key = {"giesekus": "alpha", "fene-p": "L2", "fene-cr": "L2"}.get(c.fluid.model, "epsilon")
        param = f"{key} {getattr(c.fluid, key):g}"
        if c.fluid.surface_tension > 0:
            param += f"  sigma {c.fluid.surface_tension:g} N/m"
        typer.echo(f"{name:<18} model {c.fluid.model:<15} {param:<28} dx {c.numerics.dx:g} m"
                   f"  t_end {c.run.t_end:g} s")


@app.command()
def show(preset: str = typer.Argument(..., help="A preset name.")):
    """Print a preset's TOML, to copy and edit."""
    try:
        typer.echo(preset_text(preset), nl=False)
    except CaseError as err:
        _fail(str(err))


@app.command()
def study(file: Path = typer.Argument(..., help=_literal("A study TOML file (name, base, set, [sweep] or [[case]]).")),
          workers: int = typer.Option(1, "--workers", min=1, help="Cases run at once on local processes; each gets cores // workers numba threads."),
          out: Optional[Path] = typer.Option(None, "--out", help="Study folder (default runs/<study name>)."),
          dask: Optional[str] = typer.Option(None, "--dask", help=_literal("Run the cases on the Dask scheduler at this address (pip install 'vesph[study]'); the --out folder must be shared with the workers.")),
          quiet: bool = typer.Option(False, "--quiet", help="No progress output.")):
    """Run every case of a study (skipping completed ones) and write summary.csv / summary.json."""
    from .study import load_study, run_study

    try:
        s = load_study(file)
        result = run_study(s, out, workers=workers, dask_address=dask, progress=not quiet)
    except CaseError as err:             # StudyError is a CaseError
        _fail(str(err))
    except KeyboardInterrupt:
        _fail("interrupted; rerun the same command to finish the remaining cases.", 130)
    typer.echo(f"vesph: study {s.name}: {len(result.ran)} ran, {len(result.skipped)} skipped, "
               f"{len(result.failed)} not completed; summary in {result.summary_csv}")
    if result.failed:
        typer.echo(f"vesph: not completed: {', '.join(result.failed)} (see {result.summary_csv})",
                   err=True)
        raise typer.Exit(3)


@app.command()
def fit(file: Path = typer.Argument(..., help="A fit TOML file: base, set and the tables data, parameter, loss, budget (docs/fit.md)."),
        workers: int = typer.Option(1, "--workers", min=1, help="Evaluations run at once on local processes (set the budget table's batch to match)."),
        out: Optional[Path] = typer.Option(None, "--out", help="Fit folder (default runs/<fit name>)."),
        dask: Optional[str] = typer.Option(None, "--dask", help="Run the evaluations on the Dask scheduler at this address (needs dask.distributed, the study extra); the --out folder must be shared with the workers."),
        quiet: bool = typer.Option(False, "--quiet", help="No progress output.")):
    """Fit case parameters to a measured spreading curve; writes fit.json, fit_curve.png, fit_loss.png."""
    from .fit import load_fit, run_fit
    from .fit_optimiser import OptimiserMissing

    try:
        f = load_fit(file)
        result = run_fit(f, out, workers=workers, dask_address=dask, progress=not quiet)
    except CaseError as err:             # FitError and CurveError are CaseErrors
        _fail(str(err))
    except OptimiserMissing as err:
        _fail(str(err))
    except KeyboardInterrupt:
        _fail("interrupted; rerun the same command to continue: completed evaluations are kept.", 130)
    best = result.best
    if best is None:
        _fail(f"fit {f.name}: no evaluation completed; see {result.fit_json}", 3)
    values = ", ".join(f"{k} = {v:.6g}" for k, v in best["parameters"].items())
    typer.echo(f"vesph: fit {f.name}: best {values} (loss {best['loss']:.4g}, {best['run']}); "
               f"{len(result.ran)} ran, {len(result.skipped)} skipped, {len(result.failed)} failed "
               f"in {result.wall_s:.0f} s; results in {result.fit_json}")


@app.command()
def bench(cases: Optional[List[str]] = typer.Argument(None, help="Preset names or case TOML files (default drop-ptt)."),
          dx: Optional[List[float]] = typer.Option(None, "--dx", help="Particle spacing, m (repeatable; default 1e-3)."),
          steps: int = typer.Option(100, "--steps", min=1, help="Steps per timed block."),
          repeat: int = typer.Option(3, "--repeat", min=1, help="Timed blocks; the median block is reported."),
          warmup: int = typer.Option(10, "--warmup", min=1, help="Untimed steps first (JIT compilation, first neighbour list)."),
          set_: Optional[List[str]] = typer.Option(None, "--set", help=SET_HELP),
          out: Optional[Path] = typer.Option(None, "--out", help="Also write the rows to this .json or .csv file.")):
    """Time full CPU steps of a drop just above the wall: fluid-particle-steps/s, ms per phase, memory.

    Each row is kept in the user's cache for `vesph info`'s cost estimate."""
    from .bench import format_table, record_rate, run_bench, write_results

    results = []
    for name in cases or ["drop-ptt"]:
        for d in dx or [1e-3]:
            try:
                results.append(run_bench(name, d, steps=steps, repeat=repeat, warmup=warmup,
                                         overrides=list(set_ or ())))
            except CaseError as err:
                _fail(str(err))
            try:            # for `vesph info`'s cost estimate; a read-only cache is no error
                record_rate(results[-1])
            except OSError:
                pass
    typer.echo(format_table(results))
    if out is not None:
        typer.echo(f"vesph: wrote {write_results(results, out)}")


def _parse_Ts(text: str) -> List[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        _fail(f"--top-view-T {text!r}: must be comma-separated numbers, e.g. 2.5,3,5,10")
    if any(not (v >= 0) for v in values):
        _fail(f"--top-view-T {text!r}: the T values must be >= 0")
    return values


@app.command()
def plot(folder: Path = typer.Argument(..., help="A run folder (vesph run --out) or a study folder (vesph study --out)."),
         reference: Optional[Path] = typer.Option(None, "--reference", help="A two-column T, width/D text file drawn as a black line."),
         top_view_t: str = typer.Option("2.5,3,5,10", "--top-view-T", help="T values of the top views (comma-separated; empty: none)."),
         ):
    """Write PNGs into the folder: width/D and height/D against T, S against the swept key, top views."""
    from .output import OutputError
    from .plot import PlotNote, plot as plot_folder

    Ts = _parse_Ts(top_view_t)
    with warnings.catch_warnings(record=True) as notes:
        warnings.simplefilter("always", PlotNote)
        try:
            paths = plot_folder(folder, reference=reference, top_view_T=Ts)
        except (OutputError, CaseError) as err:
            _fail(str(err))
    for w in notes:
        kind = "note" if issubclass(w.category, PlotNote) else "warning"
        typer.echo(f"vesph: {kind}: {w.message}", err=True)
    for p in paths:
        typer.echo(str(p))


def main() -> None:
    app()


if __name__ == "__main__":
    main()
