"""Isotropy and clumping of a drop run, from its snapshots (issue 13, item 3).

    python benchmarks/isotropy_of_run.py RUN [RUN ...] [--T 2.5 4] [--all] [--md]

For each snapshot nearest to the requested T = t V / D:
  aniso  = (max - min) / mean over 24 azimuthal windows (7.5 deg wide, centred every 15 deg,
           about the drop axis through drop.center) of the fluid's largest radius in the window;
  paired = fraction of fluid particles with another fluid particle closer than dx / 2;
  2rmax, 2rmin, 2rmean = twice the largest, smallest, mean window radius over D;
  r_ax / r_diag = mean window radius on the lattice axes (0, 90, 180, 270 deg) / on the diagonals
           (45, 135, ...), over D (a four-fold imprint has r_ax != r_diag);
  the same anisotropy about the axis through the fluid's xy centroid (the drop drifts sideways by
  ~0.1-0.2 dx in every run measured, which the fixed axis reads as a mode-1 anisotropy), the drift,
  and the Fourier amplitudes 2 |<r e^{i m phi}>| / <r> of modes m = 1, 2, 4 of the window radii
  about the centroid (m = 4: the cubic lattice's imprint).
Then from history.csv: max width_x/D and its T, the contraction minimum after it and its T,
the largest n_below_wall, steps, wall_s, wall_s / step.
"""

import argparse
import sys
import tomllib
from pathlib import Path

import numpy as np

from vesph.clumping import clump_fraction
from vesph.vtu import nearest_snapshot, read_pvd, read_vtu
from vesph.output import read_history

N_WIN = 24
HALF_WIDTH = np.radians(7.5) / 2.0


def anisotropy(xf, axis):
    dx = xf[:, 0] - axis[0]
    dy = xf[:, 1] - axis[1]
    r = np.hypot(dx, dy)
    phi = np.arctan2(dy, dx)
    rmax = np.zeros(N_WIN)
    for k in range(N_WIN):
        c = np.radians(15.0 * k)
        d = np.abs((phi - c + np.pi) % (2 * np.pi) - np.pi)
        sel = d <= HALF_WIDTH
        rmax[k] = r[sel].max() if sel.any() else 0.0
    return (rmax.max() - rmax.min()) / rmax.mean(), rmax


def measure(run, Ts, show_all=False):
    run = Path(run)
    case = tomllib.loads((run / "case.toml").read_text())
    D = case["drop"]["diameter"]
    V = float(np.linalg.norm(case["drop"]["velocity"]))
    axis = case["drop"]["center"][:2]
    dx = case["numerics"]["dx"]
    snaps = read_pvd(run)
    rows = []
    want = [T * D / V for T in Ts]
    if show_all:
        want = [t for t, _ in snaps]
    for t in want:
        ts, path = nearest_snapshot(snaps, t)
        if abs(ts - t) > 1e-4:
            rows.append((t * V / D, None))
            continue
        d = read_vtu(path)
        xf = d["x"][d["kind"] == 0]
        a, rmax = anisotropy(xf, axis)
        pf = clump_fraction(xf, dx)
        r_ax = rmax[0::6].mean() / D
        r_diag = rmax[3::6].mean() / D
        c = xf[:, :2].mean(axis=0)
        a_c, rmax_c = anisotropy(xf, c)
        phi = np.radians(15.0 * np.arange(N_WIN))
        modes = [2.0 * abs(np.mean(rmax_c * np.exp(1j * m * phi))) / rmax_c.mean() for m in (1, 2, 4)]
        rows.append((ts * V / D, (a, pf, r_ax, r_diag, 2 * rmax.max() / D, 2 * rmax.min() / D,
                                  2 * rmax.mean() / D, a_c, (c - np.asarray(axis)) / dx, modes)))
    out = {"run": str(run), "rows": rows}
    try:
        h = read_history(run)
        T = h["T"]; w = h["width_x"] / D
        imax = int(np.argmax(np.where(T < 3.0, w, -1)))
        after = np.arange(len(T)) > imax
        imin = int(np.argmin(np.where(after & (T < 4.5), w, np.inf)))
        steps = int(h["step"][-1])
        out.update(wmax=(w[imax], T[imax]), wmin=(w[imin], T[imin]),
                   n_below=int(h["n_below_wall"].max()), steps=steps, wall_s=float(h["wall_s"][-1]),
                   ms_per_step=1e3 * float(h["wall_s"][-1]) / max(steps, 1), T_end=float(T[-1]),
                   max_derr=float(h["max_density_error"].max()))
    except Exception as exc:          # noqa: BLE001 (a run still going or failed)
        out["history_error"] = str(exc)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--T", nargs="+", type=float, default=[2.5, 4.0])
    ap.add_argument("--all", action="store_true", help="every snapshot")
    ap.add_argument("--md", action="store_true", help="one markdown table row per run (T = 2.5, 4)")
    a = ap.parse_args(argv)
    if a.md:
        return table(a.runs)
    for run in a.runs:
        o = measure(run, a.T, a.all)
        print(f"== {o['run']}")
        for T, r in o["rows"]:
            if r is None:
                print(f"  T={T:5.2f}  (no snapshot)")
            else:
                print(f"  T={T:5.2f}  aniso={100*r[0]:5.2f}%  paired={100*r[1]:5.2f}%  "
                      f"r_axis/D={r[2]:.4f} r_diag/D={r[3]:.4f}  2rmax/D={r[4]:.3f} 2rmin/D={r[5]:.3f} 2rmean/D={r[6]:.3f}\n"
                      f"           about the fluid centroid (drift {r[8][0]:+.3f}, {r[8][1]:+.3f} dx): "
                      f"aniso={100*r[7]:5.2f}%  modes 1/2/4 = {100*r[9][0]:.2f}/{100*r[9][1]:.2f}/{100*r[9][2]:.2f}%")
        if "wmax" in o:
            print(f"  width_x/D max {o['wmax'][0]:.3f} at T={o['wmax'][1]:.2f}; min {o['wmin'][0]:.3f} "
                  f"at T={o['wmin'][1]:.2f}; n_below_wall max {o['n_below']}; max density err "
                  f"{o['max_derr']:.3f}; T_end {o['T_end']:.2f}; {o['steps']} steps, "
                  f"{o['wall_s']:.0f} s, {o['ms_per_step']:.1f} ms/step")
        else:
            print("  history:", o.get("history_error"))



def table(runs, Ts=(2.5, 4.0)):
    """Markdown rows: run | aniso (axis) T=2.5, 4 | aniso (centroid) | paired | max width | min width | n_below | ms/step."""
    print("| run | aniso about drop.center, T = 2.5 / 4 | about the centroid | drift at T = 4 (dx) | paired T = 2.5 / 4 "
          "| max width_x/D (T) | min width_x/D (T) | 2 r_mean/D T = 2.5 / 4 | n_below_wall | max rho err | ms/step |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for run in runs:
        o = measure(run, list(Ts))
        r = [x[1] for x in o["rows"]]
        f = lambda k, s=100: " / ".join("-" if x is None else f"{s * x[k]:.2f}" for x in r)
        drift = "-" if r[-1] is None else f"{r[-1][8][0]:+.2f}, {r[-1][8][1]:+.2f}"
        rm = " / ".join("-" if x is None else f"{x[6]:.3f}" for x in r)
        print(f"| {Path(run).name} | {f(0)}% | {f(7)}% | {drift} | {f(1)}% | {o['wmax'][0]:.3f} ({o['wmax'][1]:.2f}) "
              f"| {o['wmin'][0]:.3f} ({o['wmin'][1]:.2f}) | {rm} | {o['n_below']} | {o['max_derr']:.3f} | {o['ms_per_step']:.0f} |")


if __name__ == "__main__":
    sys.exit(main())
