"""The wall's fixed arrays, computed once on the host from the layout (the wall never moves).

Static sums in float64 from the float64 layout, stored in the run's float type by the caller:
the wall's own part of the summation density of each wall-on particle and of each fang2006
mirror point, the wall-wall list of the wall-on rows (numerics.wall_velocity = "mirror"), the
wall-on normals, and the mirror points of the fang2006 wall and of the wall-out particles.
"""

import numba as nb
import numpy as np

from .neighbours import build_pair_list, build_point_list
from .physics import kernel_w, mirror_point, separation, separation_to


@nb.njit(parallel=True, cache=True)
def static_self_density(rows, start, nbr, x, period, mass, h, out):
    """out[rows[k]] = sum over i itself and its listed neighbours of m W_ij, kg/m^3."""
    w0 = kernel_w(0.0, h)
    for k in nb.prange(rows.shape[0]):
        i = rows[k]
        acc = mass * w0
        for q in range(start[k], start[k + 1]):
            acc += mass * kernel_w(separation(x, i, nbr[q], period)[3], h)
        out[i] = acc


@nb.njit(parallel=True, cache=True)
def point_density(points, start, nbr, x, period, mass, h, out):
    """out[k] = sum over the listed particles j of points[k] of m W(|points_k - x_j|), kg/m^3."""
    for k in nb.prange(points.shape[0]):
        acc = 0.0
        for q in range(start[k], start[k + 1]):
            acc += mass * kernel_w(separation_to(points, k, x, nbr[q], period)[3], h)
        out[k] = acc


@nb.njit(parallel=True, cache=True)
def mirror_points(x, first_wall, dx, out):
    """out[k] = the mirror point (physics.mirror_point) of wall particle first_wall + k; (n_wall, 3) m."""
    for k in nb.prange(out.shape[0]):
        m = mirror_point(x[first_wall + k, 0], x[first_wall + k, 1], x[first_wall + k, 2], dx)
        out[k, 0] = m[0]
        out[k, 1] = m[1]
        out[k, 2] = m[2]


def wall_on_static(x, kind, n_fluid, n_rows, mass, h, origin, period):
    """(rho_static (N,) kg/m^3: the wall's own part of each wall-on particle's summation density,
    0 elsewhere; start, nbr: the wall particles within 2h of each wall-on row)."""
    out = np.zeros(x.shape[0])
    rows = np.arange(n_fluid, n_rows, dtype=np.int64)
    cand = np.arange(n_fluid, x.shape[0], dtype=np.int64)
    start, nbr = np.zeros(rows.size + 1, np.int64), np.empty(0, np.int32)
    if rows.size:
        start, nbr = build_pair_list(x, kind, rows, cand, 2.0 * h, origin, period)
        static_self_density(rows, start, nbr, x, period, mass, h, out)
    return out, start, nbr


def fang_static(x, n_fluid, dx, mass, h, origin, period):
    """(mirror (n_wall, 3) m: the fang2006 mirror points; rho (n_wall,) kg/m^3: the wall's part
    of the summation density there)."""
    mirror = np.empty((x.shape[0] - n_fluid, 3))
    mirror_points(x, n_fluid, dx, mirror)
    cand = np.arange(n_fluid, x.shape[0], dtype=np.int64)
    start, nbr = build_point_list(mirror, x, cand, 2.0 * h, origin, period)
    rho = np.zeros(mirror.shape[0])
    point_density(mirror, start, nbr, x, period, mass, h, rho)
    return mirror, rho


def wall_on_normals(x, link, n_fluid, n_rows):
    """(n_wall_on, 3) unit normals into the fluid, from each wall-on particle's first wall-out:
    n = (x_on - x_out) / |x_on - x_out|."""
    normal = np.zeros((n_rows - n_fluid, 3))
    k_on = link - n_fluid
    on, first = np.unique(k_on, return_index=True)
    d = x[link[first]] - x[n_rows + first]
    normal[on] = d / np.linalg.norm(d, axis=1)[:, None]
    return normal


def out_mirror_points(x, link, n_rows):
    """(n_wall_out, 3) m: each wall-out particle mirrored through its linked wall-on particle."""
    return 2.0 * x[link] - x[n_rows:]
