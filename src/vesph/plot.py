"""PNG plots of a run folder or a study folder (matplotlib, Agg backend).

``plot(path)`` writes into the folder:

* ``width_height.png``: the continuum width / D (vesph.widths) and height/D against T = tV/D (one curve per case of a study;
  an optional reference width/D curve, a two-column T, width/D text file, in black);
* ``isotropy.png``: the lattice's imprint against T, one curve per case (history.csv's
  ``anisotropy`` and ``paired_fraction``, vesph.isotropy), with issue 13's bars (2% and 5%)
  dashed; not written for runs whose history predates these columns;
* ``S_vs_<key>.png`` (a study with one swept key): S = (d_max - d_min)/d_max against that key;
* ``top_view.png`` (a run) or ``top_view_<case>.png`` (each case of a study): the fluid particles
  seen from above at the snapshots nearest the chosen T (each snapshot once: T values past the
  run's last snapshot share its panel, with a :class:`PlotNote` warning), coloured by height, with the wall's
  square outline (the paper's Fig. 5); each panel's title gives the clumped fraction of the
  particles (vesph.clumping, the paper's Fig. 1).
"""

from __future__ import annotations

import json
import math
import os
import warnings
from pathlib import Path
from typing import Sequence

import numpy as np

from .case import CaseError, load_case
from .clumping import clump_fraction
from .widths import continuum_width_D
from .output import CASE_FILE, HISTORY_FILE, OutputError, read_history

__all__ = ["PlotError", "PlotNote", "plot", "DEFAULT_TOP_VIEW_T"]

DEFAULT_TOP_VIEW_T = (2.5, 3.0, 5.0, 10.0)


class PlotError(OutputError):
    """A folder that cannot be plotted, or a bad reference file; one line."""


class PlotNote(UserWarning):
    """Something asked that the folder does not hold (a top view past the run's end); skipped."""


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _load_run_case(folder: Path):
    try:
        return load_case(folder / CASE_FILE)
    except CaseError as err:
        raise PlotError(f"cannot plot '{folder}': {err}") from None


def _label(params: dict) -> str:
    return ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}"
                     for k, v in params.items())


def _runs(path: Path) -> tuple[str, list[tuple[str, Path, dict]], list[str] | None]:
    """("run" | "study", [(label, run folder, parameters)], swept keys or None)."""
    from .study import STUDY_JSON

    if (path / CASE_FILE).is_file():
        return "run", [(path.name, path, {})], None
    if (path / STUDY_JSON).is_file():
        try:
            info = json.loads((path / STUDY_JSON).read_text(encoding="utf-8"))
            cases = [(c["name"], path / c["name"], c.get("parameters") or {})
                     for c in info["cases"]]
            swept = list(info.get("swept") or [])
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise PlotError(f"cannot plot '{path}': unreadable {STUDY_JSON} ({exc})") from None
        return "study", cases, swept
    what = "no such folder" if not path.exists() else f"neither {CASE_FILE} nor {STUDY_JSON} in it"
    raise PlotError(f"cannot plot '{path}': not a run or study folder ({what}); give the --out "
                    "folder of `vesph run` or `vesph study`")


def _reference(path: Path) -> tuple[np.ndarray, np.ndarray]:
    try:
        data = np.loadtxt(path, comments="#", delimiter=None, ndmin=2)
    except OSError as exc:
        raise PlotError(f"--reference '{path}': cannot read: {exc.strerror or exc}") from None
    except ValueError:
        try:
            data = np.loadtxt(path, comments="#", delimiter=",", ndmin=2)
        except ValueError as exc:
            raise PlotError(f"--reference '{path}': not a two-column T, width/D text file "
                            f"({exc})") from None
    if data.ndim != 2 or data.shape[1] < 2 or data.shape[0] < 1:
        raise PlotError(f"--reference '{path}': expected two columns (T, width/D), got shape "
                        f"{data.shape}")
    return data[:, 0], data[:, 1]


def _history_plot(runs, out: Path, reference: Path | None) -> Path:
    plt = _pyplot()
    fig, (ax_w, ax_h) = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    drawn = 0
    for label, folder, params in runs:
        if not (folder / HISTORY_FILE).is_file():
            continue
        case = _load_run_case(folder)
        hist = read_history(folder)
        if hist["T"].size == 0:
            continue
        D = case.drop.diameter
        name = _label(params) if params else label
        ax_w.plot(hist["T"], continuum_width_D(hist, case), label=name)
        ax_h.plot(hist["T"], hist["height"] / D, label=name)
        drawn += 1
    if drawn == 0:
        plt.close(fig)
        raise PlotError(f"cannot plot '{out}': no run in it has a history yet")
    if reference is not None:
        Tr, wr = _reference(reference)
        ax_w.plot(Tr, wr, color="black", lw=2, label=f"reference ({reference.name})")
    ax_w.set(xlabel="T = tV/D", ylabel="continuum width / D", title="spreading width")
    ax_h.set(xlabel="T = tV/D", ylabel="height / D", title="height")
    for ax in (ax_w, ax_h):
        ax.grid(alpha=0.3)
    ax_w.legend(fontsize=8)
    target = out / "width_height.png"
    fig.savefig(target, dpi=120)
    plt.close(fig)
    return target


ANISOTROPY_BAR = 0.02      # issue 13: the window radii within 2% of each other
PAIRED_BAR = 0.05          # issue 13: fewer than 5% of the fluid particles paired


def _isotropy_plot(runs, out: Path) -> Path | None:
    """isotropy.png: anisotropy and paired fraction (%) against T; None if no history has them."""
    plt = _pyplot()
    fig, (ax_a, ax_p) = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    drawn = 0
    for label, folder, params in runs:
        if not (folder / HISTORY_FILE).is_file():
            continue
        hist = read_history(folder)
        if hist["T"].size == 0 or "anisotropy" not in hist or "paired_fraction" not in hist:
            continue
        name = _label(params) if params else label
        ax_a.plot(hist["T"], 100 * hist["anisotropy"], label=name)
        ax_p.plot(hist["T"], 100 * hist["paired_fraction"], label=name)
        drawn += 1
    if drawn == 0:
        plt.close(fig)
        return None
    ax_a.axhline(100 * ANISOTROPY_BAR, color="black", ls="--", lw=1, label="bar (2%)")
    ax_p.axhline(100 * PAIRED_BAR, color="black", ls="--", lw=1, label="bar (5%)")
    ax_a.set(xlabel="T = tV/D", ylabel="anisotropy (%)",
             title="(max - min) / mean of the largest radius in 24 windows")
    ax_p.set(xlabel="T = tV/D", ylabel="paired fluid particles (%)",
             title="fluid particles with a neighbour closer than dx / 2")
    for ax in (ax_a, ax_p):
        ax.grid(alpha=0.3)
        ax.set_ylim(bottom=0)
    ax_a.legend(fontsize=8)
    ax_p.legend(handles=ax_p.get_lines()[-1:], fontsize=8)     # the bar
    target = out / "isotropy.png"
    fig.savefig(target, dpi=120)
    plt.close(fig)
    return target


def _s_plot(out: Path, key: str) -> Path | None:
    from .study import SUMMARY_JSON

    try:
        rows = json.loads((out / SUMMARY_JSON).read_text(encoding="utf-8"))["rows"]
    except (OSError, ValueError, KeyError):
        return None
    pts = [(r.get(key), r.get("S")) for r in rows]
    if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x, _ in pts):
        return None     # S against a non-numeric key: not a curve
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 4.2), constrained_layout=True)
    have = sorted((x, s) for x, s in pts if s is not None)
    if have:
        ax.plot([x for x, _ in have], [s for _, s in have], "o-", color="tab:blue")
    else:
        ax.text(0.5, 0.5, "no case has a contraction minimum yet\n(runs too short?)",
                ha="center", va="center", transform=ax.transAxes)
        xs = [x for x, _ in pts]
        ax.set_xlim(min(xs) - 0.05 * (abs(min(xs)) or 1), max(xs) + 0.05 * (abs(max(xs)) or 1))
    ax.set(xlabel=key, ylabel="S = (d_max - d_min) / d_max", title=f"contraction S against {key}")
    ax.grid(alpha=0.3)
    target = out / f"S_vs_{key}.png"
    fig.savefig(target, dpi=120)
    plt.close(fig)
    return target


def _close(T_at: float, T: float) -> bool:
    """Whether the snapshot at T_at stands for the asked T (within 5%)."""
    return abs(T_at - T) <= 0.05 * max(T, 1e-12)


def _frames(snaps, Ts: Sequence[float], time_unit: float, folder: Path):
    """(asked Ts, snapshot T, fluid positions) of each panel: the snapshot nearest each asked T,
    each snapshot drawn once for all the asked T it stands for (so an asked T past the run's last
    snapshot shares the last snapshot's panel; a :class:`PlotNote` says so)."""
    from .vtu import nearest_snapshot, read_vtu

    asked: dict[Path, list[float]] = {}
    at: dict[Path, float] = {}
    for T in Ts:
        t, path = nearest_snapshot(snaps, T * time_unit)
        asked.setdefault(path, []).append(T)
        at[path] = t / time_unit
    T_last = snaps[-1][0] / time_unit
    beyond = [T for T in Ts if T > T_last and not _close(T_last, T)]
    if beyond:
        warnings.warn(PlotNote(
            f"{folder}: top view at T = {', '.join(f'{T:g}' for T in beyond)}: past the run's "
            f"last snapshot, T = {T_last:.3g}, which is drawn once instead"), stacklevel=3)
    frames = []
    for path, Ts_here in asked.items():
        fields = read_vtu(path)
        fluid = fields["kind"] == 0 if "kind" in fields else np.ones(len(fields["x"]), bool)
        frames.append((Ts_here, at[path], fields["x"][fluid]))
    return frames


def _top_view(folder: Path, target: Path, Ts: Sequence[float], title: str) -> Path | None:
    from .vtu import read_pvd

    if not (folder / "snapshots.pvd").is_file():
        return None
    case = _load_run_case(folder)
    snaps = read_pvd(folder)
    if not snaps:
        return None
    D = case.drop.diameter
    speed = math.sqrt(sum(c * c for c in case.drop.velocity)) or 1.0
    half = case.wall.half_width
    frames = _frames(snaps, Ts, D / speed, folder)
    plt = _pyplot()
    n = len(frames)
    cols = min(n, 4)
    rows = math.ceil(n / cols)
    panel = 3.2
    fig, axes = plt.subplots(rows, cols, figsize=(panel * cols + 1.0, panel * rows + 0.4),
                             squeeze=False, constrained_layout=True)
    dx = case.numerics.dx
    zmax = max((x[:, 2].max() for _, _, x in frames if len(x)), default=D) * 1e3
    # marker about one particle spacing wide: the panel spans 2 half_width (+ margin)
    pts_per_m = panel * 72 * 0.8 / (2.1 * half)
    size = max(0.5, (case.numerics.dx * pts_per_m) ** 2)
    sc = None
    for ax, (T_asked, T_at, x) in zip(axes.flat, frames):
        order = np.argsort(x[:, 2])          # the highest particles drawn last: seen from above
        x = x[order]
        sc = ax.scatter(x[:, 0] * 1e3, x[:, 1] * 1e3, c=x[:, 2] * 1e3, s=size, cmap="viridis",
                        vmin=0.0, vmax=zmax, linewidths=0)
        h = half * 1e3
        ax.plot([-h, h, h, -h, -h], [-h, -h, h, h, -h], color="black", lw=1)
        ax.set_xlim(-1.05 * h, 1.05 * h)
        ax.set_ylim(-1.05 * h, 1.05 * h)
        ax.set_aspect("equal")
        far = [T for T in T_asked if not _close(T_at, T)]
        note = f" (asked {', '.join(f'{T:g}' for T in far)})" if far else ""
        clump = f", clumped {100 * clump_fraction(x, dx):.1f}%" if len(x) else ""
        ax.set_title(f"T = {T_at:.3g}{note}{clump}", fontsize=10)
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("y (mm)")
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    if sc is not None:
        fig.colorbar(sc, ax=axes, shrink=0.8, label="height z (mm)")
    fig.suptitle(title)
    fig.savefig(target, dpi=120)
    plt.close(fig)
    return target


def plot(path: str | os.PathLike, reference: str | os.PathLike | None = None,
         top_view_T: Sequence[float] = DEFAULT_TOP_VIEW_T) -> list[Path]:
    """Write the PNGs of a run or study folder into it; returns their paths."""
    out = Path(path)
    kind, runs, swept = _runs(out)
    ref = Path(reference) if reference is not None else None
    if ref is not None and not ref.is_file():
        raise PlotError(f"--reference '{ref}': no such file")
    written = [_history_plot(runs, out, ref)]
    iso = _isotropy_plot(runs, out)
    if iso is not None:
        written.append(iso)
    if kind == "study" and swept and len(swept) == 1:
        s_png = _s_plot(out, swept[0])
        if s_png is not None:
            written.append(s_png)
    if top_view_T:
        for label, folder, params in runs:
            target = out / ("top_view.png" if kind == "run" else f"top_view_{label}.png")
            title = f"{label}: fluid seen from above" if kind == "run" else \
                f"{_label(params) or label}: fluid seen from above"
            png = _top_view(folder, target, list(top_view_T), title)
            if png is not None:
                written.append(png)
    return written
