"""The drop's spread width: one definition for history.csv, the plots, the validation and `vesph fit`.

The continuum width is the diameter of the fluid's outer extent, averaged over the azimuth, plus half
a particle spacing on each side (a particle centre at the edge stands for fluid out to dx / 2
beyond it): history.csv's ``width_continuum`` = 2 mean_k r_k + dx, r_k the largest distance of a
fluid particle centre from the drop's axis in each of 24 azimuthal windows (:mod:`vesph.isotropy`).
A round drop at rest gives its diameter D on any packing; on a drop with a four-fold lattice imprint
it lies between width_x + dx (along a lattice axis) and the diagonal extent + dx.

History files written before the column existed have no ``width_continuum``: for them the width is
``width_x + dx`` (the particle-centre extent along x plus one spacing), which :func:`continuum_width`
says through its second return value.
"""

from __future__ import annotations

import numpy as np

COLUMN = "width_continuum"
DEFINITION = "width_continuum / D = (2 mean_k r_k + dx) / D over 24 azimuthal windows"
FALLBACK = "(width_x + dx) / D"


def continuum_width(hist: dict[str, np.ndarray], dx: float) -> tuple[np.ndarray, str]:
    """(width m per history row, the definition used): ``width_continuum``, or ``width_x + dx`` for
    a history without that column (or with it all NaN, e.g. a run that was not a drop)."""
    w = hist.get(COLUMN)
    if w is not None and np.isfinite(w).any():
        return np.asarray(w, dtype=float), DEFINITION
    return np.asarray(hist["width_x"], dtype=float) + dx, FALLBACK


def continuum_width_D(hist: dict[str, np.ndarray], case) -> np.ndarray:
    """The continuum width / D of a run's history rows (``case``: the run's Case)."""
    return continuum_width(hist, case.numerics.dx)[0] / case.drop.diameter
