"""The lattice's imprint on a drop, measured on every history row (issue 13): anisotropy, paired
fraction and the continuum width.

A drop spreading on a wall is axisymmetric; a cubic initial lattice can leave a four-fold imprint
(lobes along the lattice diagonals, seams along x and y) and pair particles up. Three measures,
taken over the fluid particles only (wall particles never count), seen from above (z plays no
part), about the drop's vertical axis through ``drop.center`` (its x and y):

- ``window_radii``: the largest distance r = sqrt((x - cx)^2 + (y - cy)^2) from the axis of the
  fluid particle centres in each of ``N_WINDOWS`` = 24 azimuthal windows, window k holding the
  particles whose azimuth phi = atan2(y - cy, x - cx) is within WINDOW_HALF_WIDTH = 3.75 degrees
  of k * 15 degrees (windows 7.5 degrees wide, centred every 15 degrees, k = 0 on +x): both lattice
  axes and both diagonals are window centres.
- ``anisotropy`` = (max_k r_k - min_k r_k) / mean_k r_k over the 24 windows: 0 for a round drop,
  0.357 for the outline of a square (:func:`square_anisotropy`); NaN while a window holds no fluid.
- ``paired_fraction``: the fraction of fluid particles with another fluid particle closer than
  dx / 2 (:func:`vesph.clumping.clump_fraction`; 0 on a lattice, each pair adds two particles).
- ``width_continuum`` = 2 * mean_k r_k + dx: the diameter of the fluid's outer extent, averaged
  over the azimuth, plus half a particle spacing on each side (a particle centre at the edge stands
  for fluid out to dx / 2 beyond it). On a round drop it is width_r + dx; on a four-lobed one it
  typically lies between width_x + dx (along a lattice axis, where the radius is smallest) and width_r + dx.

For the channel and the layer (periodic boxes, no drop axis) anisotropy and width_continuum are
NaN; paired_fraction is measured as for the drop (pairs across a periodic boundary not counted).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .clumping import clump_fraction

N_WINDOWS = 24
WINDOW_STEP_DEG = 360.0 / N_WINDOWS        # 15 degrees between window centres
WINDOW_HALF_WIDTH_DEG = 3.75               # windows 7.5 degrees wide
COLUMNS = ("width_continuum", "anisotropy", "paired_fraction")


@nb.njit(cache=True)
def _window_radii(x, n, cx, cy, n_windows, half_width, out):
    step = 2.0 * math.pi / n_windows
    for k in range(n_windows):
        out[k] = -1.0
    for i in range(n):
        ddx = np.float64(x[i, 0]) - cx
        ddy = np.float64(x[i, 1]) - cy
        phi = math.atan2(ddy, ddx)
        k = int(math.floor(phi / step + 0.5))          # the nearest window centre
        if abs(phi - k * step) <= half_width:
            k = k % n_windows
            r = math.sqrt(ddx * ddx + ddy * ddy)
            if r > out[k]:
                out[k] = r


def window_radii(x: np.ndarray, center) -> np.ndarray:
    """(24,) m: the largest distance from the vertical axis through center (its x, y) of the points
    x (n, 3) in each azimuthal window (module docstring); -1 for a window without a point."""
    x = np.ascontiguousarray(x)
    out = np.empty(N_WINDOWS)
    _window_radii(x, x.shape[0], float(center[0]), float(center[1]), N_WINDOWS,
                  math.radians(WINDOW_HALF_WIDTH_DEG), out)
    return out


def anisotropy_of(radii: np.ndarray) -> float:
    """(max - min) / mean of the window radii; NaN if a window is empty (radius < 0) or all are 0."""
    if radii.min() < 0.0 or not radii.mean() > 0.0:
        return math.nan
    return float((radii.max() - radii.min()) / radii.mean())


def anisotropy(x: np.ndarray, center) -> float:
    """The anisotropy (module docstring) of the points x (n, 3) about the axis through center."""
    return anisotropy_of(window_radii(x, center))


def square_anisotropy() -> float:
    """The anisotropy (0.3566) of the outline of a square of side a centred on the axis, its sides
    along x and y: a window whose centre is theta off the nearest axis reaches
    (a/2) / cos(min(theta + 3.75 deg, 45 deg)), its edge farthest from the axis (the diagonal
    windows reach the corner, a / sqrt(2))."""
    step, half = math.radians(WINDOW_STEP_DEG), math.radians(WINDOW_HALF_WIDTH_DEG)
    radii = []
    for k in range(N_WINDOWS):
        phi = k * step
        # the farthest point of the square's outline within the window: at the angle, within
        # +-half of the centre, that is farthest from the nearest axis direction
        off = min(abs(math.remainder(phi, math.pi / 2)) + half, math.pi / 4)
        radii.append(0.5 / math.cos(off))
    r = np.array(radii)
    return float((r.max() - r.min()) / r.mean())


def history_measures(x_fluid: np.ndarray, dx: float, center, drop: bool) -> dict:
    """The history columns COLUMNS of the fluid positions x_fluid (n_fluid, 3) m."""
    paired = clump_fraction(np.asarray(x_fluid, dtype=np.float64), dx)
    if not drop:
        return {"width_continuum": math.nan, "anisotropy": math.nan, "paired_fraction": paired}
    radii = window_radii(x_fluid, center)
    width = 2.0 * float(radii.mean()) + dx if radii.min() >= 0.0 else math.nan
    return {"width_continuum": width, "anisotropy": anisotropy_of(radii),
            "paired_fraction": paired}
