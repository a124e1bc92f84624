"""Figures and tables of docs/paper.md from the study folders of the paper's studies.

    vesph study studies/fig1-artificial-stress.toml --workers 2 --out runs/fig1-artificial-stress
    vesph study studies/fig4-convergence.toml --workers 2 --out runs/fig4-convergence
    vesph study studies/fig6-epsilon.toml --workers 2 --out runs/fig6-epsilon
    vesph study studies/epsilon-sweep-5e-4.toml --workers 1 --out runs/epsilon-sweep-5e-4
    python benchmarks/table1_walls.py --out runs/table1            (Table 1)
    python docs/paper_report.py --runs runs > paper_tables.md

Writes the PNGs into docs/paper/ (through ``vesph.plot`` and two figures of its own: Fig. 4 by
model with the reference, and the successive-resolution differences), copies each case's
history.csv into docs/paper/data/<study>/ (small; enough to redraw every curve), and prints the
markdown tables that docs/paper.md quotes. A study that is missing is skipped with a note.
"""

import argparse
import json
import shutil
import sys
from pathlib import Path

import numpy as np

from vesph.case import load_case
from vesph.output import read_history
from vesph.plot import plot
from vesph.validation.drop import extrema, reference_width
from vesph.widths import continuum_width_D

OUT = Path(__file__).resolve().parent / "paper"


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _summary(study_dir):
    return json.loads((study_dir / "summary.json").read_text())["rows"]


def _fmt(v, spec=".3f"):
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "-"
    return format(v, spec) if isinstance(v, float) else str(v)


def _keep_histories(study_dir, name):
    target = OUT / "data" / name
    target.mkdir(parents=True, exist_ok=True)
    for row in _summary(study_dir):
        src = study_dir / row["case"] / "history.csv"
        if src.is_file():
            shutil.copyfile(src, target / f"{row['case']}.csv")


def _copy(png, name):
    shutil.copyfile(png, OUT / name)
    return name


def fig1(study_dir):
    print("## Fig. 1: artificial stress b = 0 against b = 0.5\n")
    for png in plot(study_dir, top_view_T=(2.0, 2.5, 3.5, 4.0)):
        if png.name.startswith("top_view_"):
            b = png.stem.rsplit("_", 1)[-1]
            print(f"![b = {b}](paper/{_copy(png, f'fig1_top_view_b{b}.png')})\n")
    rows = _summary(study_dir)
    keys = [k for k in ("clump_fraction",) if k in rows[0]]
    print("| b | max width/D (T) | min width/D (T) | final height/D | " +
          " | ".join(keys) + (" |" if keys else "|"))
    print("|---|---|---|---|" + "---|" * len(keys))
    for r in rows:
        extra = " | ".join(_fmt(r.get(k), ".4f") for k in keys)
        print(f"| {r['numerics.artificial_stress_b']} | {_fmt(r['max_width_D'])} ({_fmt(r['T_max'], '.2f')}) "
              f"| {_fmt(r['min_width_D'])} ({_fmt(r['T_min'], '.2f')}) | {_fmt(r['final_height_D'])} | "
              + extra + (" |" if keys else "|"))
    print()
    _keep_histories(study_dir, "fig1")


def fig4(study_dir):
    print("## Fig. 4: width against T, Newtonian and Oldroyd-B, three resolutions\n")
    rows = _summary(study_dir)
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True, sharey=True)
    curves = {}
    for r in rows:
        folder = study_dir / r["case"]
        if not (folder / "history.csv").is_file():
            continue
        case = load_case(folder / "case.toml")
        h = read_history(folder)
        D = case.drop.diameter
        curves.setdefault(r["fluid.model"], []).append((case.numerics.dx, h["T"], continuum_width_D(h, case)))
    Tr, wr = reference_width()
    for ax, model in zip(axes, ("newtonian", "oldroyd-b")):
        for dx, T, w in sorted(curves.get(model, []), reverse=True):
            ax.plot(T, w, label=f"dx = {dx * 1e3:g} mm")
        if model == "oldroyd-b":
            ax.plot(Tr, wr, "k-", lw=2, label="Figueiredo et al. 2016 (FD)")
        ax.set(xlabel="T = tV/D", title=model, xlim=(0, 5))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_ylabel("width / D (particle centres)")
    fig.savefig(OUT / "fig4_width.png", dpi=120)
    plt.close(fig)
    print("![Fig. 4](paper/fig4_width.png)\n")
    print("| model | dx (mm) | max width/D (T) | min width/D (T) | width/D at the end (T = 4) | "
          "max abs. difference of width/D to the next finer dx, T <= 4 |")
    print("|---|---|---|---|---|---|")
    for model in ("newtonian", "oldroyd-b"):
        cs = sorted(curves.get(model, []), reverse=True)
        for k, (dx, T, w) in enumerate(cs):
            ex = extrema(T, w)
            diff = "-"
            if k + 1 < len(cs):
                _, T2, w2 = cs[k + 1]
                top = min(T[-1], T2[-1])
                sel = T <= top
                diff = f"{np.abs(w[sel] - np.interp(T[sel], T2, w2)).max():.3f}"
            mx = f"{ex[1]:.3f} ({ex[0]:.2f})" if ex else "-"
            mn = f"{ex[3]:.3f} ({ex[2]:.2f})" if ex and ex[2] is not None else "none"
            print(f"| {model} | {dx * 1e3:g} | {mx} | {mn} | {w[-1]:.3f} | {diff} |")
    print()
    _keep_histories(study_dir, "fig4")


def fig567(study_dir):
    print(f"## Figs. 5-7: the epsilon sweep ({study_dir.name})\n")
    prefix = f"{study_dir.name}-fluid.epsilon_"
    for png in plot(study_dir, top_view_T=(2.5, 3.0, 5.0, 10.0)):
        name = png.name.replace(prefix, "eps").replace("fluid.epsilon", "epsilon")
        _copy(png, f"fig567_{name}")
        print(f"- paper/fig567_{name}")
    print("\n| epsilon | max width/D (T) | min width/D (T) | S | width/D at T = 10 | height/D at T = 10 |")
    print("|---|---|---|---|---|---|")
    for r in _summary(study_dir):
        h = read_history(study_dir / r["case"])
        D = 0.02
        print(f"| {r['fluid.epsilon']} | {_fmt(r['max_width_D'])} ({_fmt(r['T_max'], '.2f')}) | "
              f"{_fmt(r['min_width_D'])} ({_fmt(r['T_min'], '.2f')}) | {_fmt(r['S'])} | "
              f"{h['width_x'][-1] / D:.3f} | {h['height'][-1] / D:.3f} |")
    print()
    _keep_histories(study_dir, "fig567")


def _completed(study_file, study_dir, data_name):
    """(case, parameters, run_metrics row, history) of each case of studies/``study_file`` that
    completed in ``study_dir`` (its summary need not exist yet); each history.csv copied into
    docs/paper/data/``data_name``/."""
    from vesph.study import load_study, run_metrics

    study = load_study(Path(__file__).resolve().parent.parent / "studies" / study_file)
    target = OUT / "data" / data_name
    target.mkdir(parents=True, exist_ok=True)
    for case, params in zip(study.cases, study.parameters):
        folder = study_dir / case.name
        try:
            done = json.loads((folder / "run.json").read_text())["status"] == "completed"
        except (OSError, ValueError, KeyError):
            done = False
        if done:
            shutil.copyfile(folder / "history.csv", target / f"{case.name}.csv")
            yield case, params, run_metrics(folder, case), read_history(folder)


def fig567_finer(study_dir):
    """The cases of the dx = 1e-3 sweep that completed (its summary need not exist yet)."""
    print("\n| epsilon (dx = 1e-3) | max width/D (T) | min width/D (T) | S | width/D at T = 10 | height/D at T = 10 |")
    print("|---|---|---|---|---|---|")
    for case, params, r, h in _completed("fig6-epsilon.toml", study_dir, "fig567-dx1e-3"):
        print(f"| {params['fluid.epsilon']} | {_fmt(r['max_width_D'])} ({_fmt(r['T_max'], '.2f')}) | "
              f"{_fmt(r['min_width_D'])} ({_fmt(r['T_min'], '.2f')}) | {_fmt(r['S'])} | "
              f"{h['width_x'][-1] / 0.02:.3f} | {h['height'][-1] / 0.02:.3f} |")
    print()


def fig6_default(study_dir):
    """Fig. 6 with the default scheme at dx = 5e-4 (studies/epsilon-sweep-5e-4.toml, issue 13):
    the continuum width against T for every completed case, S against epsilon; each history
    copied into the paper's data folder under the study's name."""
    rows = sorted(((params["fluid.epsilon"], r, h["T"], continuum_width_D(h, case))
                   for case, params, r, h in _completed("epsilon-sweep-5e-4.toml", study_dir,
                                                        "epsilon-sweep-5e-4")),
                  key=lambda row: row[0])
    print("## Fig. 6 with the default scheme, dx = 5e-4 (continuum width)\n")
    print("| epsilon | max width/D (T) | min width/D (T) | S |")
    print("|---|---|---|---|")
    for eps, r, _, _ in rows:
        print(f"| {eps:g} | {_fmt(r['max_width_D'])} ({_fmt(r['T_max'], '.2f')}) | "
              f"{_fmt(r['min_width_D'])} ({_fmt(r['T_min'], '.2f')}) | {_fmt(r['S'])} |")
    print()
    if not rows:
        return
    plt = _pyplot()
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for eps, _, T, w in rows:
        ax[0].plot(T, w, label=f"epsilon = {eps:g}")
    ax[0].set(xlabel="T = t V / D", ylabel="continuum width / D",
              title="PTT drop, default scheme, dx = 5e-4 m")
    ax[0].legend(fontsize=8)
    eps = [r[0] for r in rows]
    ax[1].semilogx(eps, [r[1]["S"] for r in rows], "o-")
    ax[1].set(xlabel="epsilon", ylabel="S = (d_max - d_min) / d_max (eq. 17)",
              title="contraction against epsilon")
    fig.tight_layout()
    fig.savefig(OUT / "fig6_default_dx5e-4.png", dpi=110)
    plt.close(fig)
    print("- paper/fig6_default_dx5e-4.png\n")


def table1(path):
    print("## Table 1\n")
    data = json.loads(path.read_text())
    print("```\n" + json.dumps(data, indent=1)[:4000] + "\n```\n")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=Path, default=Path("runs"), help="folder holding the study folders")
    args = ap.parse_args(argv)
    OUT.mkdir(exist_ok=True)
    for name, fn in (("fig1-artificial-stress", fig1), ("fig4-convergence", fig4),
                     ("fig6-epsilon-quick", fig567)):
        d = args.runs / name
        if (d / "summary.json").is_file():
            fn(d)
        else:
            print(f"<!-- {d}: no summary.json, skipped -->\n", file=sys.stderr)
    if (args.runs / "fig6-epsilon").is_dir():
        fig567_finer(args.runs / "fig6-epsilon")
    if (args.runs / "epsilon-sweep-5e-4").is_dir():
        fig6_default(args.runs / "epsilon-sweep-5e-4")
    t1 = args.runs / "table1" / "table1.json"
    if t1.is_file():
        table1(t1)


if __name__ == "__main__":
    main()
