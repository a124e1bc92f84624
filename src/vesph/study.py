"""Studies: a family of cases described as data (a TOML study file), run and summarised together.

A study file::

    name = "epsilon-sweep"
    base = "drop-ptt"               # a preset name or a case file (relative to the study file)
    set = ["numerics.dx=1e-3"]      # overrides applied to every case (optional)
    [sweep]                         # one or more keys -> lists; the cases are the cartesian product
    "fluid.epsilon" = [0.1, 0.5]

or, instead of ``[sweep]``, ``[[case]]`` tables each with ``name = "..."`` and ``set = [...]``.

:func:`load_study` validates it (one-line :class:`StudyError` messages naming the file, the key,
the bad value and what is allowed) and resolves every case; :func:`run_study` runs each case into
``out_dir/<case name>/`` (skipping the ones already completed with the same case), on local
processes or a Dask cluster, and writes ``summary.csv`` and ``summary.json``.
"""

from __future__ import annotations

import csv
import difflib
import hashlib
import io
import itertools
import json
import math
import os
import re
import sys
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .case import Case, CaseError, _fmt, _toml_value, case_from_dict, case_to_dict, case_to_toml
from .case import load_case, preset_names, read_toml_file
from .checkpoint import CHECKPOINT_FILE, CheckpointError, read_checkpoint
from .output import CASE_FILE, HISTORY_FILE, RUN_JSON_FILE, _atomic_write, read_history
from .widths import continuum_width_D

__all__ = ["Study", "StudyError", "StudyResult", "load_study", "run_study", "summary_rows",
           "STUDY_JSON", "SUMMARY_CSV", "SUMMARY_JSON"]

STUDY_KEYS = ("name", "base", "set", "sweep", "case")
CASE_TABLE_KEYS = ("name", "set")
STUDY_JSON = "study.json"      # written at the start of run_study: the study's cases
SUMMARY_CSV = "summary.csv"
SUMMARY_JSON = "summary.json"
METRIC_COLUMNS = ("max_width_D", "T_max", "min_width_D", "T_min", "S", "final_height_D",
                  "clump_fraction",
                  "loop_s", "fluid_particle_steps_per_s", "status", "action", "error")
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*$")
_MAX_NAME = 64   # as vesph.case.Case.name
_NAME_TEXT = "up to 64 letters, digits, '.', '_', '-', starting with a letter or digit"


class StudyError(CaseError):
    """A bad study file; ``str(e)`` is a one-line, user-facing message."""


@dataclass
class Study:
    """A loaded study: its resolved cases (named ``<study>-<key>_<value>...``) in file order."""

    name: str
    path: Path                      # the study file
    base: str                       # as written in the file
    overrides: list[str]            # the study's ``set``
    swept: list[str]                # the parameter keys that vary ("section.key")
    cases: list[Case]
    parameters: list[dict[str, Any]] = field(default_factory=list)  # per case: key -> value


@dataclass
class StudyResult:
    """What :func:`run_study` did: the folder, the summary rows and which cases ran or were skipped."""

    out_dir: Path
    rows: list[dict[str, Any]]
    ran: list[str]
    skipped: list[str]
    failed: list[str]

    @property
    def summary_csv(self) -> Path:
        return self.out_dir / SUMMARY_CSV

    @property
    def summary_json(self) -> Path:
        return self.out_dir / SUMMARY_JSON


# --- loading -----------------------------------------------------------------


def _case_keys() -> list[str]:
    """Every ``section.key`` a case has."""
    return [f"{s}.{k}" for s, f in Case.model_fields.items() if s != "name"
            for k in f.annotation.model_fields]


def _check_name(value: Any, origin: str, where: str) -> str:
    if not isinstance(value, str) or not _NAME_RE.match(value) or len(value) > _MAX_NAME:
        raise StudyError(f"{origin}: {where} = {_fmt(value)}: must be a name: {_NAME_TEXT}")
    return value


def _check_set(value: Any, origin: str, where: str) -> list[str]:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise StudyError(f"{origin}: {where} = {_fmt(value)}: must be a list of "
                         "\"section.key=value\" strings, e.g. [\"numerics.dx=1e-3\"]")
    return list(value)


def _check_key(key: str, origin: str) -> None:
    keys = _case_keys()
    if key not in keys:
        close = difflib.get_close_matches(key, keys, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        sections = ", ".join(s for s in Case.model_fields if s != "name")
        raise StudyError(f"{origin}: [sweep] {key!r}: not a case key; allowed: section.key with "
                         f"section one of {sections} (see `vesph show drop-ptt`){hint}")


def _name_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        short = format(value, "g")
        return short if float(short) == value else repr(value)
    if isinstance(value, list):
        return "_".join(_name_value(v) for v in value)
    return str(value)


def _safe_name(text: str) -> str:
    """``text`` as a case name (and folder name): other characters become '_', long names are
    cut and given a hash so that they stay unique."""
    name = re.sub(r"[^A-Za-z0-9._-]", "_", text)
    if not name[:1].isalnum():
        name = "c" + name
    if len(name) > _MAX_NAME:
        digest = hashlib.sha1(text.encode()).hexdigest()[:8]
        name = name[: _MAX_NAME - 9] + "-" + digest
    return name


def _read_study(path: Path, origin: str) -> dict[str, Any]:
    return read_toml_file(path, origin, "study file", StudyError)


def _base_source(base: Any, path: Path, origin: str) -> str | Path:
    if not isinstance(base, str) or not base:
        raise StudyError(f"{origin}: base = {_fmt(base)}: must be a preset name "
                         f"({', '.join(preset_names())}) or a case file path")
    if base in preset_names():
        return base
    file = Path(base)
    if not file.is_absolute():
        file = path.parent / file
    if not file.is_file():
        close = difflib.get_close_matches(base, preset_names(), n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise StudyError(f"{origin}: base = {_fmt(base)}: not a preset ({', '.join(preset_names())}) "
                         f"nor a case file (no file '{file}'){hint}")
    return file


def _load_one(source, overrides: list[str], labels: dict[str, str], origin: str, what: str) -> Case:
    """load_case with the study's messages: the file, the case, and which entry set the value."""
    try:
        return load_case(source, overrides)
    except CaseError as err:
        msg = str(err)
        for item, label in labels.items():
            if msg.startswith(f"--set {item}:"):
                msg = label + msg[len(f"--set {item}") :]
                break
        raise StudyError(f"{origin}: {what}: {msg}") from None


def load_study(path: str | os.PathLike) -> Study:
    """Load and validate a study file; every case is resolved (and validated) here."""
    path = Path(path)
    origin = os.fspath(path)
    data = _read_study(path, origin)
    for key in data:
        if key not in STUDY_KEYS:
            close = difflib.get_close_matches(key, STUDY_KEYS, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise StudyError(f"{origin}: unknown key {key!r}; allowed: {', '.join(STUDY_KEYS)}{hint}")
    for key in ("name", "base"):
        if key not in data:
            raise StudyError(f"{origin}: missing key {key!r} (a study needs name, base and "
                             "[sweep] or [[case]])")
    name = _check_name(data["name"], origin, "name")
    source = _base_source(data["base"], path, origin)
    common = _check_set(data.get("set", []), origin, "set")
    labels = {item: f"set item {item!r}" for item in common}
    _load_one(source, common, labels, origin, f"base {data['base']!r} with set")  # check once
    has_sweep, has_cases = "sweep" in data, "case" in data
    if has_sweep == has_cases:
        raise StudyError(f"{origin}: a study needs either a [sweep] table or [[case]] tables"
                         + (", not both" if has_sweep else ""))

    variants: list[tuple[str, list[str], dict[str, str]]] = []   # (name suffix, overrides, labels)
    if has_sweep:
        sweep = data["sweep"]
        if not isinstance(sweep, dict):
            raise StudyError(f"{origin}: sweep = {_fmt(sweep)}: must be a table [sweep] of "
                             "\"section.key\" = [values]")
        if not sweep:
            raise StudyError(f"{origin}: [sweep] is empty: give at least one \"section.key\" = "
                             "[value, ...], e.g. \"fluid.epsilon\" = [0.1, 0.5]")
        for key, values in sweep.items():
            _check_key(key, origin)
            if not isinstance(values, list) or not values:
                raise StudyError(f"{origin}: [sweep] {key} = {_fmt(values)}: must be a non-empty "
                                 "list of values, e.g. [0.1, 0.5]")
            seen = set()
            for v in values:
                if _toml_value(v) in seen:
                    raise StudyError(f"{origin}: [sweep] {key} = {_fmt(values)}: the value "
                                     f"{_toml_value(v)} is given twice")
                seen.add(_toml_value(v))
        swept = list(sweep)
        for combo in itertools.product(*(sweep[k] for k in swept)):
            items = [f"{k}={_toml_value(v)}" for k, v in zip(swept, combo)]
            suffix = "-".join(f"{k}={_name_value(v)}" for k, v in zip(swept, combo))
            variants.append((suffix, items,
                             {it: f"[sweep] {k} = {_toml_value(v)}"
                              for it, k, v in zip(items, swept, combo)}))
    else:
        tables = data["case"]
        if not isinstance(tables, list) or not tables or not all(isinstance(t, dict) for t in tables):
            raise StudyError(f"{origin}: case = {_fmt(tables)}: must be [[case]] tables, each with "
                             "name = \"...\" and set = [\"section.key=value\", ...]")
        swept = []
        names = set()
        for i, table in enumerate(tables, 1):
            where = f"[[case]] #{i}"
            for key in table:
                if key not in CASE_TABLE_KEYS:
                    raise StudyError(f"{origin}: {where}: unknown key {key!r}; allowed: "
                                     f"{', '.join(CASE_TABLE_KEYS)}")
            if "name" not in table:
                raise StudyError(f"{origin}: {where}: missing key 'name'")
            cname = _check_name(table["name"], origin, f"{where} name")
            if cname in names:
                raise StudyError(f"{origin}: {where} name = {_fmt(cname)}: given twice; case "
                                 "names must differ")
            names.add(cname)
            items = _check_set(table.get("set", []), origin, f"{where} set")
            for item in items:
                key = item.partition("=")[0].strip()
                if key and key != "name" and key not in swept:
                    swept.append(key)
            variants.append((cname, items, {it: f"{where} set item {it!r}" for it in items}))

    cases, parameters, seen_names = [], [], {}
    for suffix, items, item_labels in variants:
        cname = _safe_name(f"{name}-{suffix}")
        if cname in seen_names:
            cname = _safe_name(f"{name}-{suffix}-{len(cases) + 1}")
        seen_names[cname] = suffix
        case = _load_one(source, [*common, *items, f'name="{cname}"'], {**labels, **item_labels},
                         origin, f"case {cname!r}")
        resolved = case_to_dict(case)
        params = {}
        for key in swept:
            section, _, k = key.partition(".")
            table = resolved.get(section)
            params[key] = table.get(k) if isinstance(table, dict) else None
        cases.append(case)
        parameters.append(params)
    return Study(name=name, path=path, base=data["base"], overrides=common, swept=swept,
                 cases=cases, parameters=parameters)


# --- running -----------------------------------------------------------------


def _usable_cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _comparable(case_toml: str) -> dict | None:
    """The case of a case.toml text without numerics.threads (which does not change the results),
    or None if it is not a valid case."""
    try:
        data = case_to_dict(case_from_dict(tomllib.loads(case_toml), origin="case.toml"))
    except (tomllib.TOMLDecodeError, CaseError):
        return None
    data["numerics"].pop("threads", None)
    return data


def _shorter(have: dict | None, want: dict | None) -> bool:
    """The _comparable cases ``have`` and ``want`` differ only in a shorter run.t_end of ``have``."""
    if have is None or want is None or not have["run"]["t_end"] < want["run"]["t_end"]:
        return False
    return ({**have, "run": {**have["run"], "t_end": 0}} ==
            {**want, "run": {**want["run"], "t_end": 0}})


def folder_state(folder: Path, case: Case) -> str:
    """"done" (run.json says completed and case.toml is this case, up to numerics.threads),
    "empty" (no folder or nothing in it), "resumable" (this case, interrupted or killed while
    running, with a checkpoint: continue it), "extendable" (this case but for a shorter run.t_end,
    completed or interrupted, with a checkpoint: vesph resume to the case's t_end) or "stale"
    (anything else: rerun with force)."""
    if not folder.is_dir() or not any(folder.iterdir()):
        return "empty"
    try:
        meta = json.loads((folder / RUN_JSON_FILE).read_text(encoding="utf-8"))
        text = (folder / CASE_FILE).read_text(encoding="utf-8")
    except (OSError, ValueError):
        return "stale"
    if not isinstance(meta, dict):
        return "stale"
    same = _comparable(text) == _comparable(case_to_toml(case))
    if same and meta.get("status") == "completed":
        return "done"
    if same and meta.get("status") in ("interrupted", "running") and \
            (folder / CHECKPOINT_FILE).is_file():
        return "resumable"
    if _shorter(_comparable(text), _comparable(case_to_toml(case))) and \
            meta.get("status") in ("completed", "interrupted", "running") and \
            (folder / CHECKPOINT_FILE).is_file():
        return "extendable"
    return "stale"


def _with_threads(case: Case, threads: int) -> Case:
    data = case_to_dict(case)
    data["numerics"]["threads"] = threads
    return case_from_dict(data, origin=case.name)


def _run_case(case_toml: str, folder: str, mode: str, progress: bool,
              threads: int | None = None) -> dict[str, Any]:
    """Run one case (a resolved case.toml text) into ``folder``; never raises for a failed run.

    mode: "fresh" (empty folder), "force" (overwrite what is there), "resume" (continue the
    folder's interrupted run from its checkpoint; a checkpoint that cannot be used means a fresh
    run with force) or "extend" (the same, to the case's run.t_end, later than the folder's). The function the local processes and Dask workers execute. ``threads`` 0
    means: on a Dask worker, the worker's cores divided by its number of task threads.
    """
    from .output import OutputError
    from .runner import RunInterrupted, resume, run

    t0 = time.perf_counter()
    case = case_from_dict(tomllib.loads(case_toml), origin=f"{folder}/{CASE_FILE}")
    if threads == 0 and case.numerics.threads == 0:
        try:
            from distributed import get_worker

            worker = get_worker()
            slots = getattr(worker, "nthreads", None) or worker.state.nthreads
        except Exception:   # not on a Dask worker
            slots = 1
        case = _with_threads(case, max(1, _usable_cpus() // max(1, int(slots))))
    result = {"name": case.name, "status": "completed", "error": None}
    command = ["vesph", "study", case.name]
    try:
        resumed = False
        if mode in ("resume", "extend"):
            try:
                resume(folder, progress=progress, command=command,
                       t_end=case.run.t_end if mode == "extend" else None)
                resumed = True
                result["extended"] = mode == "extend"
            except (CheckpointError, OutputError, CaseError):
                mode = "force"
        if not resumed:
            run(case, folder, force=mode == "force", progress=progress, command=command)
        result["resumed"] = resumed
    except RunInterrupted as err:
        result.update(status="interrupted", error=str(err))
    except Exception as err:   # BlowUpError, OutputError, ...: recorded, the study goes on
        result.update(status="failed", error=f"{type(err).__name__}: {err}")
    result["wall_s"] = time.perf_counter() - t0
    return result


def _say(progress: bool, text: str) -> None:
    if progress:
        print(f"vesph study: {text}", file=sys.stderr, flush=True)


def _dask_client(address: str):
    try:
        from distributed import Client
    except ImportError:
        raise StudyError("running a study on a Dask cluster needs dask.distributed: "
                         "pip install 'vesph[study]'") from None
    try:
        return Client(address, timeout="30s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise StudyError(f"cannot connect to the Dask scheduler at {address!r}: {exc}") from None


def run_study(study: Study, out_dir: str | os.PathLike | None = None, workers: int = 1,
              dask_address: str | None = None, progress: bool = True) -> StudyResult:
    """Run every case of ``study`` into ``out_dir/<case name>/`` and write the summary.

    A case whose folder holds a completed run of the same case (case.toml equal up to
    numerics.threads) is skipped; one of the same case that was interrupted or killed is
    resumed from its checkpoint; one of the same case but a shorter run.t_end, completed or
    interrupted, is extended to the case's t_end from its checkpoint (vesph resume --set
    run.t_end, bit for bit the run straight to it; action "extended"); any other non-empty
    folder is rerun with force=True. Cases run
    one after the other in this process (workers=1), on ``workers`` local 'spawn' processes, or
    on the Dask cluster at ``dask_address`` (out_dir must then be on a file system the workers
    share). A case left at numerics.threads = 0 gets max(1, cpus // workers) numba threads. A
    failed case is recorded in the summary (status "failed", its error), not raised.
    ``progress`` prints a line per case on stderr; the totals are the returned StudyResult's.
    """
    if not isinstance(workers, int) or workers < 1:
        raise StudyError(f"workers = {workers!r}: must be an integer >= 1")
    out = Path(out_dir) if out_dir is not None else Path("runs") / study.name
    out.mkdir(parents=True, exist_ok=True)
    _write_json(out / STUDY_JSON, {
        "study": study.name, "study_file": os.fspath(study.path.resolve()), "base": study.base,
        "set": study.overrides, "swept": study.swept,
        "cases": [{"name": c.name, "parameters": p, "diameter": c.drop.diameter}
                  for c, p in zip(study.cases, study.parameters)]})
    threads = max(1, _usable_cpus() // workers)
    jobs, skipped, outcome = [], [], {}
    for case in study.cases:
        folder = out / case.name
        state = folder_state(folder, case)
        if state == "done":
            skipped.append(case.name)
            outcome[case.name] = {"action": "skipped", "error": None}
            continue
        if case.numerics.threads == 0 and dask_address is None:
            case = _with_threads(case, threads)
        mode = {"empty": "fresh", "stale": "force", "resumable": "resume",
                "extendable": "extend"}[state]
        jobs.append((case.name, case_to_toml(case), folder, mode))
    _say(progress, f"{study.name}: {len(study.cases)} cases, {len(skipped)} already completed, "
         f"{len(jobs)} to run" + (f" ({', '.join(skipped)} skipped)" if skipped else ""))

    def record(res: dict[str, Any], k: int) -> None:
        outcome[res["name"]] = {"action": "extended" if res.get("extended") else
                                "resumed" if res.get("resumed") else "ran",
                                "error": res["error"]}
        _say(progress, f"[{k}/{len(jobs)}] {res['name']}: {res['status']} in "
             f"{res.get('wall_s', 0.0):.1f} s" + (f": {res['error']}" if res["error"] else ""))

    try:
        if not jobs:
            pass
        elif dask_address is not None:
            client = _dask_client(dask_address)
            try:
                from distributed import as_completed

                futures = {client.submit(_run_case, text, os.fspath(folder.resolve()), mode, False,
                                         0, pure=False, key=f"vesph-{name}"): name
                           for name, text, folder, mode in jobs}
                for k, fut in enumerate(as_completed(futures), 1):
                    try:
                        res = fut.result()
                    except Exception as err:     # the worker died or could not run it
                        res = {"name": futures[fut], "status": "failed",
                               "error": f"{type(err).__name__}: {err}"}
                    record(res, k)
            finally:
                client.close()
        elif workers == 1:
            for k, (name, text, folder, mode) in enumerate(jobs, 1):
                _say(progress, f"[{k}/{len(jobs)}] {name}: " +
                     {"resume": "resuming from its checkpoint",
                      "extend": "extending it from its checkpoint to run.t_end"}.get(mode, "running"))
                res = _run_case(text, os.fspath(folder), mode, progress)
                record(res, k)
                if res["status"] == "interrupted":     # Ctrl-C / SIGTERM: stop the study too
                    raise KeyboardInterrupt(res["error"])
        else:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor, as_completed

            ctx = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=ctx) as pool:
                futures = {pool.submit(_run_case, text, os.fspath(folder), mode, False): name
                           for name, text, folder, mode in jobs}
                try:
                    for k, fut in enumerate(as_completed(futures), 1):
                        try:
                            res = fut.result()
                        except Exception as err:     # e.g. BrokenProcessPool: a worker died
                            res = {"name": futures[fut], "status": "failed",
                                   "error": f"{type(err).__name__}: {err}"}
                        record(res, k)
                except KeyboardInterrupt:
                    pool.shutdown(wait=True, cancel_futures=True)
                    raise
    finally:
        rows = summary_rows(study, out, outcome)
        write_summary(out, study.swept, rows)
    ran = [n for n, o in outcome.items() if o["action"] in ("ran", "resumed", "extended")]
    failed = [r["case"] for r in rows if r["status"] != "completed"]
    # the closing "N ran, M skipped" line is the caller's (`vesph study` prints it once)
    return StudyResult(out_dir=out, rows=rows, ran=ran, skipped=skipped, failed=failed)


# --- summary -----------------------------------------------------------------


def impact_T(case: Case) -> float:
    """T = t V / D at which the drop, falling freely without gravity, would touch the wall."""
    v = case.drop.velocity
    speed = math.sqrt(sum(c * c for c in v))
    bottom = case.drop.center[2] - case.drop.diameter / 2
    if v[2] >= 0 or speed == 0:
        return 0.0
    return (bottom / -v[2]) * speed / case.drop.diameter


def run_metrics(folder: Path, case: Case) -> dict[str, Any]:
    """The summary metrics of one run folder (None where they cannot be had)."""
    from .validation.drop import extrema

    row: dict[str, Any] = {c: None for c in METRIC_COLUMNS}
    try:
        meta = json.loads((folder / RUN_JSON_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        meta = {}
    row["status"] = meta.get("status", "not run") if isinstance(meta, dict) else "not run"
    if isinstance(meta, dict):
        row["loop_s"] = (meta.get("timings") or {}).get("loop_s")
        row["fluid_particle_steps_per_s"] = meta.get("fluid_particle_steps_per_s")
        row["error"] = meta.get("error")
    if not (folder / HISTORY_FILE).is_file():
        return row
    try:
        hist = read_history(folder)
    except Exception:
        return row
    if hist["T"].size == 0:
        return row
    D = case.drop.diameter
    T, w = hist["T"], continuum_width_D(hist, case)
    ex = extrema(T, w, t_impact=impact_T(case))
    if ex is None:       # fewer than 3 rows after the impact: the largest width so far
        k = int(w.argmax())
        ex = (T[k], w[k], None, None)
    t_max, w_max, t_min, w_min = ex
    row.update(max_width_D=float(w_max), T_max=float(t_max),
               min_width_D=None if w_min is None else float(w_min),
               T_min=None if t_min is None else float(t_min),
               S=None if w_min is None else float((w_max - w_min) / w_max),
               final_height_D=float(hist["height"][-1] / D))
    row["clump_fraction"] = final_clump_fraction(folder, case)
    return row


def final_clump_fraction(folder: Path, case: Case) -> float | None:
    """vesph.clumping.clump_fraction of the fluid positions in the run's checkpoint.h5 (the last
    step it reached: a run writes one at its end), or None without a readable checkpoint."""
    from .clumping import clump_fraction

    try:
        x = read_checkpoint(folder / CHECKPOINT_FILE).arrays["x"]
    except (CheckpointError, KeyError, OSError):
        return None
    return clump_fraction(x, case.numerics.dx)


def summary_rows(study: Study, out: Path, outcome: dict[str, dict] | None = None) -> list[dict]:
    """One row per case: name, swept values, metrics, status and what run_study did."""
    outcome = outcome or {}
    rows = []
    for case, params in zip(study.cases, study.parameters):
        row = {"case": case.name, **params, **run_metrics(out / case.name, case)}
        done = outcome.get(case.name, {})
        row["action"] = done.get("action", "not run")
        row["error"] = done.get("error") or row["error"]
        rows.append(row)
    return rows


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ""
    if isinstance(value, (list, dict)):
        return json.dumps(value)
    return str(value)


def _jsonable(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _write_json(path: Path, data: Any) -> None:
    _atomic_write(path, (json.dumps(data, indent=2, allow_nan=False) + "\n").encode("utf-8"))


def write_summary(out: Path, swept: list[str], rows: list[dict]) -> None:
    """summary.csv (empty cells where there is no value) and summary.json, written atomically."""
    columns = ["case", *swept, *METRIC_COLUMNS]
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([_cell(row.get(c)) for c in columns])
    _atomic_write(out / SUMMARY_CSV, buf.getvalue().encode("utf-8"))
    _write_json(out / SUMMARY_JSON, {"columns": columns, "swept": swept,
                                     "rows": [{c: _jsonable(r.get(c)) for c in columns}
                                              for r in rows]})
