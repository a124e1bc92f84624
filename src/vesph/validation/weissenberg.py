"""Validation case 7: the drop at high Weissenberg number, direct against log-conformation.

    python -m vesph.validation.weissenberg RUN_DIR ... [--plot docs/validation/weissenberg.png]
        [--markdown docs/validation.md]

Each RUN_DIR is a run folder of the drop (a preset at some fluid.lambda1 and
numerics.stress_formulation, docs/validation.md case 7 has the commands). Prints one markdown
table row per run (model, Wi = lambda1 V / D, formulation, how it ended, the maximum width and
the minimum after it (the continuum width of vesph.widths),
the smallest conformation eigenvalue) and, for each Wi run in both formulations, the relative
difference of their widths over the time both ran; plots the width and the smallest
eigenvalue of c against T. With ``--markdown`` the table replaces the part between
``<!-- BEGIN generated: case 7 -->`` and its END marker in that file.
"""

import argparse
import json
import re
from pathlib import Path

import numpy as np

from ..case import load_case
from ..output import read_history
from ..widths import continuum_width_D


def summary(run_dir):
    """The facts of one run folder: a dict (model, Wi, formulation, T reached, status, ...)."""
    run_dir = Path(run_dir)
    case = load_case(run_dir / "case.toml")
    h = read_history(run_dir)
    meta = json.loads((run_dir / "run.json").read_text())
    speed = float(np.linalg.norm(case.drop.velocity))
    T = h["T"]
    w = continuum_width_D(h, case)        # vesph.widths: the width used everywhere
    after = T >= 1.0                      # the impact: the spreading starts about T = 1
    k = int(np.argmax(np.where(after, w, -np.inf)))
    later = np.arange(T.size) > k         # the contraction after the first maximum
    m = int(np.argmin(np.where(later, w, np.inf))) if later[k + 1:].any() and k + 1 < T.size else k
    status = meta.get("status", "?")
    error = meta.get("error") or ""
    return {"dir": run_dir, "model": case.fluid.model,
            "wi": case.fluid.lambda1 * speed / case.drop.diameter,
            "formulation": case.numerics.stress_formulation, "T": T, "width": w,
            "eig": h["min_conformation_eigenvalue"], "T_end": float(T[-1]),
            "t_end_case": case.run.t_end * speed / case.drop.diameter, "status": status,
            "positive_definite_loss": "positive definite" in error,
            "max_width": float(w[k]), "T_max": float(T[k]),
            "min_width": float(w[m]) if m > k else float("nan"), "T_min": float(T[m]),
            "min_eig": float(np.nanmin(h["min_conformation_eigenvalue"])), "error": error}


def table(runs):
    """Markdown lines: one row per run, then the width differences of matching pairs."""
    lines = ["| model | Wi | formulation | ended | max width / D (T) | min width / D after it (T) "
             "| smallest eigenvalue of c |",
             "|---|---|---|---|---|---|---|"]
    for r in sorted(runs, key=lambda r: (r["model"], r["wi"], r["formulation"])):
        if r["status"] == "completed":
            ended = f"survives to T = {r['T_end']:.2f} (the run's end)"
        elif r["positive_definite_loss"]:
            m = re.search(r"at step (\d+), t = \S+ s \(T = ([\d.]+)\).*?fluid (-?[\d.e+-]+)",
                          r["error"])
            at = f"T = {m.group(2)}: smallest eigenvalue {m.group(3)}" if m else ""
            ended = f"**fails** at {at}: c not positive definite"
        elif r["status"] == "failed":
            ended = f"**fails at T = {r['T_end']:.2f}**"
        else:
            ended = f"running / stopped at T = {r['T_end']:.2f} of {r['t_end_case']:.2f}"
        low = (f"{r['min_width']:.4f} ({r['T_min']:.2f})" if np.isfinite(r["min_width"])
               and r["T_min"] < r["T_end"] - 1e-9 else "-")
        lines.append(f"| {r['model']} | {r['wi']:g} | {r['formulation']} | {ended} | "
                     f"{r['max_width']:.4f} ({r['T_max']:.2f}) | {low} | {r['min_eig']:.3g} |")
    lines.append("")
    for a in runs:
        for b in runs:
            if (a["model"], a["wi"]) == (b["model"], b["wi"]) and a["formulation"] == "direct" \
                    and b["formulation"] == "log-conformation":
                n = min(len(a["T"]), len(b["T"]))
                d = np.abs(a["width"][:n] - b["width"][:n]) / b["width"][:n]
                lines.append(f"- {a['model']}, Wi = {a['wi']:g}: the widths of direct and "
                             f"log-conformation differ by at most {d.max():.3%} (to T = "
                             f"{a['T'][n - 1]:.2f}); maximum widths {a['max_width']:.4f} and "
                             f"{b['max_width']:.4f}.")
    return lines


def plot(runs, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    keys = sorted({(r["model"], r["wi"]) for r in runs})     # one colour per model and Wi
    for r in sorted(runs, key=lambda r: (r["model"], r["wi"], r["formulation"])):
        style = "-" if r["formulation"] == "direct" else "--"
        label = f"{r['model']}, Wi = {r['wi']:g}, {r['formulation']}"
        line, = ax[0].plot(r["T"], r["width"], style, label=label,
                           color=f"C{keys.index((r['model'], r['wi'])) % 10}")
        ax[1].plot(r["T"], r["eig"], style, color=line.get_color(), label=label)
        if r["positive_definite_loss"]:
            ax[0].plot(r["T"][-1], r["width"][-1], "x", color=line.get_color(), ms=9)
    ax[0].set(xlabel="T = t V / D", ylabel="continuum width / D (vesph.widths)",
              title="Drop width (x: the run stopped)")
    ax[0].legend(fontsize=7)
    ax[1].axhline(0.0, color="k", lw=0.6)
    ax[1].set(xlabel="T = t V / D", ylabel="smallest eigenvalue of c over the fluid",
              title="Positive definiteness (history.csv)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--plot", type=Path, default=None)
    ap.add_argument("--markdown", type=Path, default=None)
    a = ap.parse_args()
    runs = [summary(d) for d in a.runs]
    lines = table(runs)
    print("\n".join(lines))
    if a.markdown:
        from .report import replace_generated

        a.markdown.write_text(replace_generated(a.markdown.read_text(), "case 7",
                                                "\n".join(lines), a.markdown))
    if a.plot:
        plot(runs, a.plot)
        print(a.plot)


if __name__ == "__main__":
    main()
