"""The measured curve of a fit: a CSV of the spread diameter against time.

:func:`read_curve` reads the columns a fit file names (``[data]`` of :mod:`vesph.fit`), converts
them to T = t V / D and d / D with the case's V and D, and refuses, with one line naming the file,
the column and what is wrong, a file that is missing, unreadable, too short, non-numeric or not
strictly increasing in time. :func:`curve_from_run` writes a run's continuum width as such a CSV
(the curves of ``studies/`` were made this way)::

    python -m vesph.fit_data RUN_DIR OUT.csv
"""

from __future__ import annotations

import csv
import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .case import CaseError, _shown

__all__ = ["Curve", "CurveError", "MIN_POINTS", "curve_from_run", "read_curve"]

MIN_POINTS = 3


class CurveError(CaseError):
    """A bad measured curve; ``str(e)`` is a one-line, user-facing message."""


@dataclass
class Curve:
    """A measured curve in the solver's units: T = t V / D, width / D and its uncertainty (or None)."""

    T: np.ndarray
    width_D: np.ndarray
    sigma_D: np.ndarray | None
    path: Path


def _column(rows: list[list[str]], numbers: list[int], header: list[str], name: str, origin: str,
            key: str) -> np.ndarray:
    if name not in header:
        raise CurveError(f"{origin}: no column {name!r} (named by [data] {key}); the file's columns: "
                         f"{', '.join(repr(h) for h in header)}")
    j = header.index(name)
    values = []
    for line, row in zip(numbers, rows):
        cell = row[j].strip() if j < len(row) else ""
        try:
            v = float(cell)
        except ValueError:
            raise CurveError(f"{origin}: line {line}, column {name!r} = {_shown(cell)!r}: must be a "
                             "number") from None
        if not math.isfinite(v):
            raise CurveError(f"{origin}: line {line}, column {name!r} = {cell}: must be finite")
        values.append(v)
    return np.array(values, dtype=float)


def read_curve(path: str | os.PathLike, time: str, time_unit: str, diameter: str,
               diameter_unit: str, D: float, V: float, uncertainty: str | None = None,
               time_shift_T: float = 0.0) -> Curve:
    """Read the curve: ``time`` in ``time_unit`` ("s" or "T"), ``diameter`` in ``diameter_unit``
    ("m" or "D"), the optional ``uncertainty`` column in the diameter's unit (> 0). D (m) and V
    (m/s) convert to T and d/D; ``time_shift_T`` is added to every T (the impact's T when the
    data's time starts at the impact)."""
    path = Path(path)
    origin = _shown(os.fspath(path))
    if not path.exists():
        raise CurveError(f"{origin}: no such file (the curve named by [data] file)")
    if path.is_dir():
        raise CurveError(f"{origin}: is a directory, not a curve CSV file ([data] file)")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise CurveError(f"{origin}: not a UTF-8 text file; the curve must be a CSV") from None
    except OSError as exc:
        raise CurveError(f"{origin}: cannot read: {exc.strerror or exc}") from None
    kept = [(k, ln) for k, ln in enumerate(text.splitlines(), 1)
            if ln.strip() and not ln.lstrip().startswith("#")]
    numbers = [k for k, _ in kept][1:]          # the file's line number of each data row
    lines = [ln for _, ln in kept]
    if not lines:
        raise CurveError(f"{origin}: empty: needs a header line naming the columns and at least "
                         f"{MIN_POINTS} rows")
    try:
        table = list(csv.reader(lines))
    except csv.Error as exc:
        raise CurveError(f"{origin}: not a readable CSV file: {exc}") from None
    header = [h.strip() for h in table[0]]
    rows = table[1:]
    t = _column(rows, numbers, header, time, origin, "time")
    d = _column(rows, numbers, header, diameter, origin, "diameter")
    s = _column(rows, numbers, header, uncertainty, origin, "uncertainty") if uncertainty else None
    if len(t) < MIN_POINTS:
        raise CurveError(f"{origin}: too short: {len(t)} rows; a curve needs at least {MIN_POINTS}")
    steps = np.diff(t)
    if (steps <= 0).any():
        k = int(np.argmax(steps <= 0))
        raise CurveError(f"{origin}: column {time!r} is not increasing: line {numbers[k + 1]} has "
                         f"{t[k + 1]:g} after {t[k]:g}; sort the rows by time, one row per time")
    if (d <= 0).any():
        k = int(np.argmax(d <= 0))
        raise CurveError(f"{origin}: line {numbers[k]}, column {diameter!r} = {d[k]:g}: a diameter "
                         "must be > 0")
    if s is not None and (s <= 0).any():
        k = int(np.argmax(s <= 0))
        raise CurveError(f"{origin}: line {numbers[k]}, column {uncertainty!r} = {s[k]:g}: an "
                         "uncertainty must be > 0")
    T = t * V / D if time_unit == "s" else t.copy()
    scale = 1.0 / D if diameter_unit == "m" else 1.0
    return Curve(T=T + time_shift_T, width_D=d * scale, sigma_D=None if s is None else s * scale,
                 path=path)


def curve_from_run(run_dir: str | os.PathLike, out: str | os.PathLike) -> Path:
    """Write the continuum width of a run folder (:func:`vesph.fit_loss.model_width_D`) as a CSV
    with the columns ``T`` and ``width_D``."""
    from .case import load_case
    from .fit_loss import MODEL_WIDTH, model_width_D
    from .output import read_history

    run_dir = Path(run_dir)
    case = load_case(run_dir / "case.toml")
    hist = read_history(run_dir)
    w = model_width_D(hist, case)
    out = Path(out)
    with out.open("w", encoding="utf-8") as f:
        fl = case.fluid
        f.write(f"# vesph run {case.name}: model {fl.model}, lambda1 = {fl.lambda1:g} s, epsilon = "
                f"{fl.epsilon:g}, eta_p = {fl.eta_p:g} Pa s, dx = {case.numerics.dx:g} m, "
                f"scheme {case.numerics.scheme}\n# continuum width against T: {MODEL_WIDTH}\n")
        f.write("T,width_D\n")
        for T, v in zip(hist["T"], w):
            f.write(f"{T:.6g},{v:.6g}\n")
    return out


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: python -m vesph.fit_data RUN_DIR OUT.csv")
    print(curve_from_run(sys.argv[1], sys.argv[2]))
