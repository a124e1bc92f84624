"""Fits: material parameters from a measured spreading curve (``vesph fit FIT.toml``).

A fit file::

    name = "ptt-recovery"
    base = "drop-ptt"                    # a preset or a case file (relative to the fit file)
    set = ["numerics.dx=1.4e-3", "run.t_end=0.1"]

    [data]                               # the measured curve, a CSV with a header line
    file = "data/ptt-recovery.csv"       # relative to the fit file
    time = "T"                           # the time column ...
    time_unit = "T"                      # ... in "s" or "T" (T = t V / D)
    time_origin = "start"                # "start" (the case's t = 0) or "impact"
    diameter = "width_D"                 # the spread diameter column ...
    diameter_unit = "D"                  # ... in "m" or "D" (d / D)
    uncertainty = "sigma"                # optional: a column of per-point uncertainty (diameter's unit)

    [[parameter]]                        # one table per fitted case key
    key = "fluid.lambda1"
    min = 0.005
    max = 0.08
    scale = "log"                        # "log" or "linear"

    [loss]
    window = [1.5, 5.0]                  # T range compared
    tolerance = 0.1                      # uncertainty estimate: evaluations with loss <= (1 + tolerance) * best

    [budget]
    evaluations = 40                     # runs in all
    batch = 2                            # runs proposed together (run at once with --workers 2)
    initial = 8                          # the first runs: a space-filling design
    method = "gp"                        # "gp" (bayesian-optimization) or "tpe" (optuna)
    seed = 0

:func:`load_fit` validates it (one-line :class:`FitError` messages naming the file, the key, the bad
value and what is allowed) and reads the curve; :func:`run_fit` runs the evaluations with
:func:`vesph.study.run_study` into ``out_dir/<fit>-NNN/`` (a run folder each), batch by batch,
and writes ``fit.json``, ``fit_curve.png`` and ``fit_loss.png``. Run it again after a kill and it
proposes the same points (:mod:`vesph.fit_optimiser`), skips the completed runs and resumes the
interrupted one.
"""

from __future__ import annotations

import difflib
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Callable, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, Strict, ValidationError, model_validator

from .case import Case, CaseError, _fmt, _toml_value, load_case
from .fit_data import Curve, read_curve
from .fit_loss import MODEL_WIDTH, LossError, curve_loss, model_width_D
from .fit_optimiser import METHODS, propose, require
from .output import RUN_JSON_FILE, read_history
from .study import (Study, StudyError, _base_source, _case_keys, _check_name, _check_set, _load_one,
                    _read_study, _write_json, impact_T, run_study)

__all__ = ["Fit", "FitError", "FitResult", "FIT_JSON", "FIT_CURVE_PNG", "FIT_LOSS_PNG",
           "load_fit", "run_fit"]

FIT_JSON = "fit.json"
FIT_CURVE_PNG = "fit_curve.png"
FIT_LOSS_PNG = "fit_loss.png"
_MAX_EVALUATIONS = 1000


class FitError(StudyError):
    """A bad fit file or curve; ``str(e)`` is a one-line, user-facing message."""


# --- the fit file model ------------------------------------------------------


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)


class DataSpec(_Model):
    file: str = Field(description="the curve CSV, relative to the fit file")
    time: str = Field(description="name of the time column")
    time_unit: Literal["s", "T"] = Field(description="unit of the time column: s or T = t V / D")
    time_origin: Literal["start", "impact"] = Field(
        "start", description="t = 0 of the data: the case's start or the impact")
    diameter: str = Field(description="name of the spread diameter column")
    diameter_unit: Literal["m", "D"] = Field(description="unit of the diameter: m or d / D")
    uncertainty: str | None = Field(None, description="name of the per-point uncertainty column")


class Parameter(_Model):
    key: str = Field(description="a case key, section.key, e.g. fluid.lambda1")
    min: float = Field(description="lower bound")
    max: float = Field(description="upper bound")
    scale: Literal["log", "linear"] = Field("log", description="search scale")


class LossSpec(_Model):
    window: Annotated[tuple[float, float], Strict(False)] = Field(description="[T_start, T_end] compared")
    tolerance: float = Field(0.1, gt=0, description="relative loss tolerance of the uncertainty "
                                                    "estimate")


class Budget(_Model):
    evaluations: int = Field(ge=1, le=_MAX_EVALUATIONS, description="runs in all")
    batch: int = Field(2, ge=1, le=64, description="runs proposed together")
    initial: int = Field(8, ge=1, description="runs of the initial space-filling design")
    method: Literal[METHODS] = Field("gp", description="optimiser")
    seed: int = Field(0, ge=0, description="seed of the optimiser")


class FitFile(_Model):
    name: str
    base: str
    set: list[str] = Field(default_factory=list)
    data: DataSpec
    parameter: list[Parameter] = Field(min_length=1)
    loss: LossSpec
    budget: Budget

    @model_validator(mode="after")
    def _check(self) -> "FitFile":
        a, b = self.loss.window
        if not (0 <= a < b):
            raise ValueError(f"[loss] window = {_fmt([a, b])}: must be [T_start, T_end] with "
                             "0 <= T_start < T_end")
        return self


_SECTIONS = {"data": DataSpec, "parameter": Parameter, "loss": LossSpec, "budget": Budget}


def _message(err: dict, data: dict, origin: str) -> str:
    """One line for the first pydantic error of a fit file."""
    loc, kind = err["loc"], err["type"]
    if kind == "value_error":
        return f"{origin}: {err['msg'].removeprefix('Value error, ')}"
    top = FitFile.model_fields
    head = loc[0] if loc else None
    if head not in top:
        close = difflib.get_close_matches(str(head), list(top), n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        return f"{origin}: unknown key {head!r}; allowed: {', '.join(top)}{hint}"
    if kind == "missing" and len(loc) == 1:
        return f"{origin}: missing {'table [' + head + ']' if head in _SECTIONS else 'key ' + repr(head)}"
    model = _SECTIONS.get(head)
    where, rest = (f"[{head}]", loc[1:])
    if head == "parameter" and rest and isinstance(rest[0], int):
        where, rest = f"[[parameter]] #{rest[0] + 1}", rest[1:]
    if model is None or not rest:
        what = {"data": "a table [data]", "loss": "a table [loss]", "budget": "a table [budget]",
                "parameter": "one or more [[parameter]] tables", "name": "a name (a string)",
                "base": "a preset name or a case file path", "set": "a list of "
                "\"section.key=value\" strings"}.get(head, "valid")
        return f"{origin}: {head} = {_fmt(err.get('input'))}: must be {what}"
    key = rest[0]
    if kind == "extra_forbidden" or key not in model.model_fields:
        close = difflib.get_close_matches(str(key), list(model.model_fields), n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        return (f"{origin}: {where} unknown key {key!r}; allowed: "
                f"{', '.join(model.model_fields)}{hint}")
    f = model.model_fields[key]
    if kind == "missing":
        return f"{origin}: {where} missing key {key!r} ({f.description})"
    ctx = err.get("ctx") or {}
    if kind == "literal_error":
        text = "must be one of " + ctx.get("expected", "")
    elif kind in ("greater_than", "greater_than_equal", "less_than_equal", "less_than"):
        op = {"greater_than": ">", "greater_than_equal": ">=", "less_than_equal": "<=",
              "less_than": "<"}[kind]
        limit = next(iter(ctx.values()))
        text = f"must be {op} {limit}"
    elif kind in ("float_type", "finite_number"):
        text = "must be a finite number"
    elif kind == "int_type":
        text = "must be an integer"
    elif kind == "string_type":
        text = "must be a string"
    elif kind in ("tuple_type", "too_short", "too_long"):
        text = "must be a list of 2 numbers"
    else:
        text = err["msg"]
    value = err.get("input")
    return f"{origin}: {where} {key} = {_fmt(value)}: {text} ({f.description})"


@dataclass
class Fit:
    """A loaded fit: the validated file, the base case (with the fit's overrides) and the curve."""

    name: str
    path: Path
    spec: FitFile
    source: Any                    # the base: a preset name or a case file path
    base_case: Case
    curve: Curve
    params: list[Parameter]

    @property
    def keys(self) -> list[str]:
        return [p.key for p in self.params]


@dataclass
class FitResult:
    out_dir: Path
    evaluations: list[dict[str, Any]]
    best: dict[str, Any] | None
    ran: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    failed: list[str] = field(default_factory=list)
    wall_s: float = 0.0

    @property
    def fit_json(self) -> Path:
        return self.out_dir / FIT_JSON


def _check_parameter(p: Parameter, k: int, fit_origin: str, source, common: list[str],
                     labels: dict[str, str]) -> None:
    where = f"[[parameter]] #{k}"
    keys = _case_keys()
    if p.key not in keys:
        close = difflib.get_close_matches(p.key, keys, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise FitError(f"{fit_origin}: {where} key = {p.key!r}: not a case key (section.key, see "
                       f"`vesph show drop-ptt`){hint}")
    if p.min >= p.max:
        raise FitError(f"{fit_origin}: {where} ({p.key}) min = {p.min:g}, max = {p.max:g}: the "
                       "bounds are reversed or equal; min must be < max")
    if p.scale == "log" and p.min <= 0:
        raise FitError(f"{fit_origin}: {where} ({p.key}) min = {p.min:g}: scale 'log' needs "
                       "bounds > 0; use scale = \"linear\" or a positive min")
    for bound, value in (("min", p.min), ("max", p.max)):   # the case model's own limits
        item = f"{p.key}={_toml_value(value)}"
        try:
            load_case(source, [*common, item])
        except CaseError as err:
            msg = str(err)
            prefix = f"--set {item}: "
            msg = msg[len(prefix):] if msg.startswith(prefix) else msg
            raise FitError(f"{fit_origin}: {where} ({p.key}) {bound} = {value:g}: the case "
                           f"refuses it: {msg}") from None


def load_fit(path: str | os.PathLike) -> Fit:
    """Load and validate a fit file and read its curve; every problem is one FitError line."""
    try:
        return _load_fit(path)
    except FitError:
        raise
    except CaseError as err:     # StudyError, CurveError, CaseError: the same one line
        raise FitError(str(err)) from None


def _load_fit(path: str | os.PathLike) -> Fit:
    path = Path(path)
    origin = os.fspath(path)
    data = _read_study(path, origin)
    try:
        spec = FitFile.model_validate(data)
    except ValidationError as exc:
        errors = exc.errors(include_url=False)    # an unknown key first: it explains a missing one
        errors.sort(key=lambda e: e["type"] != "extra_forbidden")
        raise FitError(_message(errors[0], data, origin)) from None
    except ValueError as exc:
        raise FitError(f"{origin}: {exc}") from None
    name = _check_name(spec.name, origin, "name")
    source = _base_source(spec.base, path, origin)
    common = _check_set(spec.set, origin, "set")
    labels = {item: f"set item {item!r}" for item in common}
    base_case = _load_one(source, common, labels, origin, f"base {spec.base!r} with set")
    seen = set()
    for k, p in enumerate(spec.parameter, 1):
        if p.key in seen:
            raise FitError(f"{origin}: [[parameter]] #{k} key = {p.key!r}: given twice")
        seen.add(p.key)
        _check_parameter(p, k, origin, source, common, labels)
    b = spec.budget
    if b.batch > b.evaluations:
        raise FitError(f"{origin}: [budget] batch = {b.batch}: must be <= evaluations "
                       f"({b.evaluations})")
    D = base_case.drop.diameter
    V = math.sqrt(sum(v * v for v in base_case.drop.velocity))
    T_end = base_case.run.t_end * V / D
    w0, w1 = spec.loss.window
    if w1 > T_end * (1 + 1e-9):
        raise FitError(f"{origin}: [loss] window = {_fmt([w0, w1])}: ends after the case's "
                       f"run.t_end (T = {T_end:.4g}); shorten the window or raise run.t_end")
    d = spec.data
    file = Path(d.file)
    if not file.is_absolute():
        file = path.parent / file
    shift = impact_T(base_case) if d.time_origin == "impact" else 0.0
    curve = read_curve(file, d.time, d.time_unit, d.diameter, d.diameter_unit, D=D, V=V,
                       uncertainty=d.uncertainty, time_shift_T=shift)
    n_in = int(((curve.T >= w0) & (curve.T <= w1)).sum())
    if n_in < 3:
        raise FitError(f"{origin}: [loss] window = {_fmt([w0, w1])}: holds {n_in} of the curve's "
                       f"points (T {curve.T[0]:.4g} to {curve.T[-1]:.4g}); it needs at least 3")
    return Fit(name=name, path=path, spec=spec, source=source, base_case=base_case, curve=curve,
               params=list(spec.parameter))


# --- evaluations -------------------------------------------------------------


def _eval_name(fit: Fit, k: int) -> str:
    return f"{fit.name[:59]}-{k:03d}"


def _eval_cases(fit: Fit, points: list[list[float]], start: int) -> list[Case]:
    """The cases of the evaluations ``start``, ``start + 1``, ... at ``points``."""
    common = list(fit.spec.set)
    cases = []
    for k, x in enumerate(points, start):
        items = [f"{p.key}={_toml_value(float(v))}" for p, v in zip(fit.params, x)]
        cases.append(_load_one(fit.source, [*common, *items, f'name="{_eval_name(fit, k)}"'], {},
                               os.fspath(fit.path), f"evaluation {k}"))
    return cases


def evaluation_loss(fit: Fit, folder: Path, case: Case) -> tuple[float | None, str, str | None]:
    """(loss or None, status, error) of one evaluation's run folder."""
    try:
        meta = json.loads((folder / RUN_JSON_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None, "not run", None
    status = meta.get("status", "unknown") if isinstance(meta, dict) else "unknown"
    error = meta.get("error") if isinstance(meta, dict) else None
    if status != "completed":
        return None, status, error if isinstance(error, str) else None
    try:
        hist = read_history(folder)
        loss = curve_loss(hist["T"], model_width_D(hist, case), fit.curve.T, fit.curve.width_D,
                          fit.curve.sigma_D, tuple(fit.spec.loss.window))
    except LossError as err:
        return None, "failed", f"loss: {err}"
    except Exception as err:   # an unreadable history
        return None, "failed", f"loss: {type(err).__name__}: {err}"
    if not math.isfinite(loss):
        return None, "failed", "loss: not finite (NaN in the width)"
    return loss, "completed", None


def _evaluations(fit: Fit, out: Path, points, cases, actions: dict[str, str]) -> list[dict]:
    rows = []
    for k, (x, case) in enumerate(zip(points, cases)):
        loss, status, error = evaluation_loss(fit, out / case.name, case)
        rows.append({"index": k, "run": case.name, "parameters": dict(zip(fit.keys, x)),
                     "loss": loss, "status": status, "error": error,
                     "action": actions.get(case.name, "not run")})
    return rows


def uncertainty(fit: Fit, rows: list[dict]) -> dict[str, Any]:
    """The range of each parameter over the evaluations whose loss is within the tolerance of the
    best: loss <= (1 + tolerance) * best loss."""
    tol = fit.spec.loss.tolerance
    ok = [r for r in rows if r["loss"] is not None]
    if not ok:
        return {"tolerance": tol, "rule": "loss <= (1 + tolerance) * best loss", "n": 0,
                "ranges": None}
    best = min(r["loss"] for r in ok)
    near = [r for r in ok if r["loss"] <= (1 + tol) * best]
    return {"tolerance": tol, "rule": "loss <= (1 + tolerance) * best loss",
            "loss_limit": (1 + tol) * best, "n": len(near),
            "ranges": {key: [min(r["parameters"][key] for r in near),
                             max(r["parameters"][key] for r in near)] for key in fit.keys},
            "note": "over the evaluated points only: with few points near the optimum the range "
                    "is a lower bound of the true one"}


def _summary(fit: Fit, rows, out: Path, wall_s: float, done: bool) -> dict[str, Any]:
    ok = [r for r in rows if r["loss"] is not None]
    best = min(ok, key=lambda r: r["loss"]) if ok else None
    s = fit.spec
    return {
        "fit": fit.name, "fit_file": os.fspath(fit.path.resolve()), "base": s.base, "set": s.set,
        "data": {**s.data.model_dump(), "points": int(fit.curve.T.size)},
        "parameters": [p.model_dump() for p in fit.params],
        "loss": {"definition": "rms over the data points with T in the window of (model - data)"
                               + (" / uncertainty" if fit.curve.sigma_D is not None else "")
                               + ", the model interpolated linearly onto the data's T"
                               + ("" if fit.curve.sigma_D is not None else "; in units of D"),
                 "model_width": MODEL_WIDTH, "window": list(s.loss.window),
                 "failed_told_as": "2 x the largest loss before it"},
        "budget": s.budget.model_dump(),
        "complete": done,
        "best": None if best is None else {"run": best["run"], "index": best["index"],
                                           "parameters": best["parameters"], "loss": best["loss"]},
        "uncertainty": uncertainty(fit, rows),
        "n_evaluations": len(rows), "n_failed": sum(r["loss"] is None for r in rows),
        "wall_s_this_call": wall_s,
        "evaluations": rows,
    }


def _say(progress: bool, text: str) -> None:
    if progress:
        print(f"vesph fit: {text}", file=sys.stderr, flush=True)


def run_fit(fit: Fit, out_dir: str | os.PathLike | None = None, workers: int = 1,
            dask_address: str | None = None, progress: bool = True,
            after_batch: Callable[[list[dict]], None] | None = None,
            plots: bool = True) -> FitResult:
    """Run the fit into ``out_dir`` (default runs/<fit name>) and write fit.json and the plots.

    Batch b's points come from :func:`vesph.fit_optimiser.propose` given the losses of batches
    < b as read from their run folders; the batch runs with :func:`vesph.study.run_study` (which
    skips completed folders and resumes interrupted ones). ``after_batch(evaluations)`` is called
    after each batch with the evaluation rows so far (a test's hook: raising in it stops the fit
    as a kill would).
    """
    t0 = time.perf_counter()
    require(fit.spec.budget.method)
    out = Path(out_dir) if out_dir is not None else Path("runs") / fit.name
    out.mkdir(parents=True, exist_ok=True)
    b = fit.spec.budget
    points: list[list[float]] = []
    losses: list[float | None] = []
    cases: list[Case] = []
    actions: dict[str, str] = {}
    ran, skipped, rows = [], [], []
    try:
        while len(points) < b.evaluations:
            n = min(b.batch, b.evaluations - len(points))
            batch_index = len(points) // b.batch
            new = propose(b.method, fit.params, [list(x) for x in points], list(losses), n,
                          b.seed, batch_index, b.initial)
            new_cases = _eval_cases(fit, new, len(points))
            _say(progress, f"batch {batch_index + 1}: " + "; ".join(
                f"{c.name} " + ", ".join(f"{k} = {v:.5g}" for k, v in zip(fit.keys, x))
                for c, x in zip(new_cases, new)))
            points += new
            cases += new_cases
            study = Study(name=fit.name, path=fit.path, base=fit.spec.base,
                          overrides=list(fit.spec.set), swept=fit.keys, cases=list(cases),
                          parameters=[dict(zip(fit.keys, x)) for x in points])
            result = run_study(study, out, workers=workers, dask_address=dask_address,
                               progress=False)
            for row in result.rows:
                if row["case"] in {c.name for c in new_cases}:
                    actions[row["case"]] = row["action"]
            ran += [r for r in result.ran if r not in ran]
            skipped += [s for s in result.skipped if s in {c.name for c in new_cases}]
            rows = _evaluations(fit, out, points, cases, actions)
            losses = [r["loss"] for r in rows]
            _write_json(out / FIT_JSON, _summary(fit, rows, out, time.perf_counter() - t0,
                                                 len(points) >= b.evaluations))
            for r in rows[-n:]:
                _say(progress, f"[{r['index'] + 1}/{b.evaluations}] {r['run']} "
                     + ", ".join(f"{k} = {v:.5g}" for k, v in r["parameters"].items())
                     + (f": loss {r['loss']:.5g}" if r["loss"] is not None
                        else f": {r['status']}" + (f" ({r['error']})" if r["error"] else ""))
                     + f" [{r['action']}]")
            if any(r["status"] == "interrupted" for r in rows[-n:]):
                raise KeyboardInterrupt("an evaluation was interrupted")
            if after_batch is not None:
                after_batch(rows)
    finally:
        if rows and plots:
            try:
                plot_fit(fit, out, rows)
            except Exception as err:   # a plot must not lose the fit
                _say(progress, f"warning: the plots failed: {type(err).__name__}: {err}")
    wall = time.perf_counter() - t0
    summary = _summary(fit, rows, out, wall, True)
    _write_json(out / FIT_JSON, summary)
    return FitResult(out_dir=out, evaluations=rows, best=summary["best"], ran=ran,
                     skipped=skipped, failed=[r["run"] for r in rows if r["loss"] is None],
                     wall_s=wall)


# --- plots -------------------------------------------------------------------


def plot_fit(fit: Fit, out: Path, rows: list[dict]) -> list[Path]:
    """fit_curve.png (the data and the best run's model width) and fit_loss.png (the loss over
    the evaluated parameters)."""
    from .plot import _pyplot

    plt = _pyplot()
    from matplotlib.ticker import NullFormatter

    paths = []
    ok = [r for r in rows if r["loss"] is not None]
    w0, w1 = fit.spec.loss.window
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    c = fit.curve
    if c.sigma_D is not None:
        ax.errorbar(c.T, c.width_D, yerr=c.sigma_D, fmt="o", ms=3, color="k", label="data")
    else:
        ax.plot(c.T, c.width_D, "o", ms=3, color="k", label="data")
    if ok:
        best = min(ok, key=lambda r: r["loss"])
        from .case import load_case

        folder = out / best["run"]
        hist = read_history(folder)
        w = model_width_D(hist, load_case(folder / "case.toml"))
        label = ", ".join(f"{k.split('.')[-1]} = {v:.4g}" for k, v in best["parameters"].items())
        ax.plot(hist["T"], w, "-", color="C3", label=f"best run: {label} (loss {best['loss']:.3g})")
    ax.axvspan(w0, w1, color="0.9", zorder=-1, label="loss window")
    ax.set_xlabel("T = t V / D")
    ax.set_ylabel("width / D")
    ax.set_title(f"fit {fit.name}\nmodel: {MODEL_WIDTH}", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    paths.append(out / FIT_CURVE_PNG)
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)

    keys = fit.keys
    fail = [r for r in rows if r["loss"] is None]
    if len(keys) == 2:
        fig, ax = plt.subplots(figsize=(6.0, 4.8))
        if ok:
            xs = [r["parameters"][keys[0]] for r in ok]
            ys = [r["parameters"][keys[1]] for r in ok]
            ls = [r["loss"] for r in ok]
            sc = ax.scatter(xs, ys, c=np.log10(ls), cmap="viridis_r", s=30)
            fig.colorbar(sc, ax=ax, label="log10 loss")
            best = min(ok, key=lambda r: r["loss"])
            ax.plot(best["parameters"][keys[0]], best["parameters"][keys[1]], "*", ms=16,
                    mfc="none", mec="r", label="best")
        if fail:
            ax.plot([r["parameters"][keys[0]] for r in fail],
                    [r["parameters"][keys[1]] for r in fail], "x", color="r", label="failed")
        for axis, p in zip("xy", fit.params):
            getattr(ax, f"set_{axis}scale")("log" if p.scale == "log" else "linear")
            getattr(ax, f"set_{axis}label")(p.key)
            getattr(ax, f"set_{axis}lim")(p.min, p.max)
            getattr(ax, f"{axis}axis").set_minor_formatter(NullFormatter())
        ax.legend(fontsize=8)
    else:
        fig, axes = plt.subplots(1, len(keys), figsize=(4.6 * len(keys), 4.0), squeeze=False)
        for ax, p in zip(axes[0], fit.params):
            ax.plot([r["parameters"][p.key] for r in ok], [r["loss"] for r in ok], "o", ms=4)
            if fail:
                top = max([r["loss"] for r in ok], default=1.0)
                ax.plot([r["parameters"][p.key] for r in fail], [top] * len(fail), "x",
                        color="r", label="failed")
                ax.legend(fontsize=8)
            if ok:
                best = min(ok, key=lambda r: r["loss"])
                ax.plot(best["parameters"][p.key], best["loss"], "*", ms=14, mfc="none",
                        mec="r", label="best")
                ax.legend(fontsize=8)
            ax.set_xscale("log" if p.scale == "log" else "linear")
            ax.set_yscale("log")
            ax.xaxis.set_minor_formatter(NullFormatter())
            ax.set_xlabel(p.key)
            ax.set_ylabel("loss")
            ax.set_xlim(p.min, p.max)
    fig.suptitle(f"fit {fit.name}: loss of the {len(rows)} evaluations")
    fig.tight_layout()
    paths.append(out / FIT_LOSS_PNG)
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)
    return paths
