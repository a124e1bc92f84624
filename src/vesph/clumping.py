"""Particle clumping, the mark of the tensile instability (the paper's Fig. 1: without artificial
stress, b = 0, particles pair up and clump where the fluid is stretched).

``clump_fraction(x, dx)`` is the fraction of particles that have another particle closer than
``CLUMP_DISTANCE * dx``; on a lattice it is 0, in a settled weakly compressible flow nearly 0
(neighbours stay about dx apart), and each clumped pair adds two particles.
"""

from __future__ import annotations

import numpy as np

from .geometry import FLUID
from .neighbours import build_neighbour_list

CLUMP_DISTANCE = 0.5      # in units of dx: closer than this, two particles count as clumped


def clumped(x: np.ndarray, dx: float, distance: float = CLUMP_DISTANCE) -> np.ndarray:
    """(n,) bool: particle i of x (n, 3) m has another particle closer than distance * dx (m).

    Uses vesph's own cell list (neighbours.build_neighbour_list, cells of side dx).
    """
    x = np.ascontiguousarray(x, dtype=np.float64)
    n = x.shape[0]
    if n < 2:
        return np.zeros(n, bool)
    none = np.zeros(3)        # not periodic (the drop)
    start, _ = build_neighbour_list(x, np.full(n, FLUID, np.int8), n, n, distance * dx, dx, none,
                                    none)
    return np.diff(start) > 0


def clump_fraction(x: np.ndarray, dx: float, distance: float = CLUMP_DISTANCE) -> float:
    """Fraction (0..1) of the particles x (n, 3) m with another particle closer than distance * dx."""
    n = x.shape[0]
    return float(np.count_nonzero(clumped(x, dx, distance)) / n) if n else 0.0
