"""Validation case 5: the Oldroyd-B drop's width against Figueiredo et al. (2016).

The reference (digitised, shipped in ``data/``) is the continuum width of the drop. vesph's
continuum width is :mod:`vesph.widths`' (history.csv's ``width_continuum``: the azimuthally averaged
outer extent of the particle centres plus dx); the particle-centre width_x is reported beside it.
"""

from importlib import resources

import numpy as np

from ..output import read_history
from ..widths import continuum_width


def reference_width():
    """(T, width/D) of Figueiredo, Oishi, Afonso, Tasso & Cuminato (2016), Int. J. Multiphase Flow 84."""
    text = resources.files(__package__).joinpath("data/figueiredo2016_oldroyd_b_width.txt").read_text()
    data = np.loadtxt(text.splitlines(), comments="#")
    return data[:, 0], data[:, 1]


def extrema(T, w, t_impact=1.3):
    """(T_max, w_max, T_min, w_min): the first maximum after impact and the following minimum.

    None for the minimum when the curve has not turned back up by its end (no contraction minimum).
    """
    after = T > t_impact
    Ta, wa = T[after], w[after]
    if wa.size < 3:
        return None
    imax = next((k for k in range(1, wa.size - 1) if wa[k] >= wa[k - 1] and wa[k] > wa[k + 1]),
                int(np.argmax(wa)))
    tail = wa[imax:]
    imin = next((k for k in range(1, tail.size - 1) if tail[k] <= tail[k - 1] and tail[k] < tail[k + 1]),
                None)
    if imin is None:
        return Ta[imax], wa[imax], None, None
    return Ta[imax], wa[imax], Ta[imax + imin], tail[imin]


def fitted_minimum_time(T, w, window):
    """T of the vertex of a quadratic least-squares fit of w(T) over ``window`` = (T_lo, T_hi).

    The contraction minimum is a flat trough: the digitised reference has one point in it (its
    neighbours 0.17 and 0.28 T away), so the lowest sample places the reference's minimum only to
    within its spacing. Fitting the same parabola to both curves over the same window compares like
    with like. None if fewer than 4 samples fall in the window or the fit does not open upwards.
    """
    sel = (T >= window[0]) & (T <= window[1])
    if sel.sum() < 4:
        return None
    a, b, _ = np.polyfit(T[sel], w[sel], 2)
    return float(-b / (2 * a)) if a > 0 else None


def reference_minimum_fit():
    """((T_lo, T_hi), T): the window of :func:`fitted_minimum_time`, the reference's lowest point
    +- 0.6, and the reference's fitted minimum in it."""
    Tr, wr = reference_width()
    t_min = extrema(Tr, wr)[2]
    window = (t_min - 0.6, t_min + 0.6)
    return window, fitted_minimum_time(Tr, wr, window)


def wall_label(numerics) -> str:
    """'paper wall', 'consistent wall' (numerics.wall_velocity = "mirror" and wall_polymer_stress =
    "constitutive", docs/walls.md) or the two keys' values; the artificial stress's components
    when not "all"."""
    key = (numerics.wall_velocity, numerics.wall_polymer_stress)
    names = {("zero", "shepard"): "paper wall", ("mirror", "constitutive"): "consistent wall"}
    label = names.get(key, f"wall_velocity {key[0]}, wall_polymer_stress {key[1]}")
    if numerics.artificial_stress_components != "all":
        label += f", artificial stress on the {numerics.artificial_stress_components} components"
    return label


def compare(run_dir, diameter=0.02, dx=None, window=(1.5, 5.0)):
    """Metrics of a run against the reference: dict with extrema and the error over ``window``.

    dx: particle spacing (m), read from the run's case.toml when None.
    """
    from pathlib import Path

    from ..case import load_case

    num = load_case(Path(run_dir) / "case.toml").numerics
    if dx is None:
        dx = num.dx
    h = read_history(run_dir)
    T = h["T"]
    out = {"dx": dx, "T_end": float(T[-1]), "wall": wall_label(num)}
    Tr, wr = reference_width()
    fit_window, ref_fit = reference_minimum_fit()
    continuum, out["continuum_definition"] = continuum_width(h, dx)
    for label, w in (("centre", h["width_x"] / diameter), ("continuum", continuum / diameter)):
        ex = extrema(T, w)
        sel = (T >= window[0]) & (T <= min(window[1], T[-1], Tr[-1]))
        err = w[sel] - np.interp(T[sel], Tr, wr)
        out[label] = {"extrema": ex, "max_abs_error": float(np.abs(err).max()),
                      "rms_error": float(np.sqrt((err ** 2).mean())), "window": (window[0], float(T[sel][-1])),
                      "T_min_fit": fitted_minimum_time(T, w, fit_window) if T[-1] >= fit_window[1] else None}
    out["reference"] = {"extrema": extrema(Tr, wr), "T_min_fit": ref_fit, "fit_window": fit_window}
    return out


SELF_CONVERGENCE_T = (1.0, 2.0, 3.0, 4.0)   # the T at which self_convergence reports the width


def self_convergence(run_dirs, at=SELF_CONVERGENCE_T):
    """A resolution study of one drop case without a reference curve (the Newtonian drop).

    run_dirs: run folders of the same case at several ``numerics.dx``. Returns one dict per run,
    coarsest first: model (fluid.model), dx (m), T_end, T, w, H (the history rows' T, continuum width / D and height /
    D), width (w at each T of ``at``, NaN past the run's end), height_end (height / D at the runs'
    common last T), max (T, width/D) of the largest w, anisotropy and paired (history.csv's at
    T = 2.5 and 4, NaN if absent or past the end), below (the most fluid particles below the wall
    in any row), and step: the largest |w| difference to the next finer run over their common
    rows (None for the finest). The steps shrinking from coarse to fine is the convergence check.
    """
    from pathlib import Path

    from ..case import load_case
    from ..widths import continuum_width_D

    runs = []
    for d in run_dirs:
        case = load_case(Path(d) / "case.toml")
        runs.append((case, read_history(d), Path(d)))
    runs.sort(key=lambda r: -r[0].numerics.dx)
    T_common = min(float(h["T"][-1]) for _, h, _ in runs)

    nan = float("nan")

    def at_T(T, y, t):
        return float(np.interp(t, T, y)) if T[0] <= t <= T[-1] else nan

    rows = []
    for case, h, d in runs:
        T = h["T"]
        w = continuum_width_D(h, case)
        height = h["height"] / case.drop.diameter
        k = int(np.argmax(w))
        rows.append({
            "run": d.name, "model": case.fluid.model, "dx": case.numerics.dx, "T_end": float(T[-1]),
            "T": T, "w": w, "H": height,
            "width": [at_T(T, w, t) for t in at],
            "height_end": at_T(T, height, T_common),
            "max": (float(T[k]), float(w[k])),
            "anisotropy": [at_T(T, h["anisotropy"], t) if "anisotropy" in h else nan for t in (2.5, 4.0)],
            "paired": [at_T(T, h["paired_fraction"], t) if "paired_fraction" in h else nan
                       for t in (2.5, 4.0)],
            "below": int(np.max(h["n_below_wall"])),
            "T_common": T_common})
    for coarse, fine in zip(rows, rows[1:]):
        sel = coarse["T"] <= min(coarse["T_end"], fine["T_end"])
        coarse["step"] = float(np.abs(coarse["w"][sel] - np.interp(coarse["T"][sel], fine["T"], fine["w"])).max())
    rows[-1]["step"] = None
    return rows
