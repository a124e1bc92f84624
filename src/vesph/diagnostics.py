"""History quantities over the fluid (README, history.csv), added in float64 on the host."""

import numba as nb
import numpy as np

from . import rows
from .physics import symmetric_eigen


@nb.njit(parallel=True, cache=True)
def fluid_diagnostics(n_fluid, x, v, rho, rho0, mass, axis_x, axis_y):
    """(xmin, xmax, ymin, ymax, rmax, zmax, n_below, vmax, kinetic energy J, max |rho/rho0-1|, n_bad)
    of the fluid, m, m/s, J; rmax is the largest distance from the vertical axis (axis_x, axis_y);
    n_bad counts non-finite positions, velocities or densities."""
    xmin = np.inf; xmax = -np.inf; ymin = np.inf; ymax = -np.inf
    rmax2 = 0.0; zmax = -np.inf; v2max = 0.0; ke = 0.0; derr = 0.0
    n_below = 0
    n_bad = 0
    for i in nb.prange(n_fluid):
        xi = x[i, 0]; yi = x[i, 1]; zi = x[i, 2]
        v2 = v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1] + v[i, 2] * v[i, 2]
        if not (np.isfinite(xi) and np.isfinite(yi) and np.isfinite(zi) and np.isfinite(v2)
                and np.isfinite(rho[i])):
            n_bad += 1
            continue
        xmin = min(xmin, xi); xmax = max(xmax, xi)
        ymin = min(ymin, yi); ymax = max(ymax, yi)
        zmax = max(zmax, zi)
        rmax2 = max(rmax2, (xi - axis_x) ** 2 + (yi - axis_y) ** 2)
        v2max = max(v2max, v2)
        ke += 0.5 * mass * v2
        derr = max(derr, abs(rho[i] / rho0 - 1.0))
        if zi < 0.0:
            n_below += 1
    return (xmin, xmax, ymin, ymax, np.sqrt(rmax2), zmax, n_below, np.sqrt(v2max), ke, derr, n_bad)


@nb.njit(parallel=True, cache=True)
def min_conformation_eigenvalue(n_fluid, tau, mat):
    """The smallest eigenvalue over the fluid of the conformation tensor c of tau
    (rows.conformation for mat.model; 1 at rest), dimensionless; <= 0 once c has lost positive
    definiteness (direct stress integration at high Weissenberg numbers). Non-finite tau rows
    are skipped (a NaN reaches v and rho within a step, where n_bad counts it)."""
    wmin = np.inf
    for i in nb.prange(n_fluid):
        c = rows.conformation(tau[i, 0], tau[i, 1], tau[i, 2], tau[i, 3], tau[i, 4], tau[i, 5],
                              mat)
        e = symmetric_eigen(c[0], c[1], c[2], c[3], c[4], c[5])
        w = min(e[0], min(e[1], e[2]))
        if np.isfinite(w):
            wmin = min(wmin, w)
    return wmin
