"""Validation case 2: the SPH velocity gradient (eq. 11) and divergence (eq. 9) on a particle block.

The solver's own neighbour list and gradient pass (:func:`vesph.backends.cpu.gradient_pass`) are applied to
linear and quadratic velocity fields on a cube of particles (a perfect lattice, or one jittered
by a fraction of dx), and compared with the exact gradient at the particles farther than 2h from
the cube's faces (away from the free surface). The cube's side is fixed, so halving dx doubles
the particles per side.
"""

import numpy as np

from ..backends import cpu
from ..params import tuples_of
from ..geometry import FLUID
from ..neighbours import build_neighbour_list

SIDE = 0.01        # m, side of the particle cube
RHO0 = 1000.0      # kg/m^3
H_FACTOR = 1.5


def particle_block(dx, jitter=0.0, seed=0):
    """Positions (N, 3) of a cube of side SIDE at spacing dx, jittered uniformly by +-jitter*dx."""
    n = int(round(SIDE / dx)) + 1
    g = np.arange(n) * dx
    X, Y, Z = np.meshgrid(g, g, g, indexing="ij")
    x = np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)
    if jitter > 0:
        x = x + np.random.default_rng(seed).uniform(-jitter, jitter, x.shape) * dx
    return x


def fields(x, kind):
    """(v (N, 3), exact grad v (N, 3, 3)) for kind 'linear' or 'quadratic' (m/s, 1/s)."""
    G = np.array([[0.3, -1.2, 0.5], [0.8, 0.1, -0.4], [-0.6, 0.9, 0.7]]) * 100.0   # tr G != 0
    c = np.array([SIDE / 2] * 3)
    r = x - c
    if kind == "linear":
        return r @ G.T, np.broadcast_to(G, (x.shape[0], 3, 3)).copy()
    Q = np.stack([G, G.T, G @ G / 100.0]) * 100.0   # v_a = r . Q_a r
    v = np.einsum("ni,aij,nj->na", r, Q, r)
    grad = np.einsum("aij,nj->nai", Q + Q.transpose(0, 2, 1), r)
    return v, grad


def gradient_errors(dx, kind, correct, jitter=0.0):
    """Relative L2 errors of L (eq. 11, corrected or not) and of div v (eq. 9) over the interior.

    Returns (error of L, error of div v), both normalised by the RMS of the exact |grad v|.
    """
    x = particle_block(dx, jitter)
    n = x.shape[0]
    h = H_FACTOR * dx
    kind_arr = np.full(n, FLUID, np.int8)
    v, exact = fields(x, kind)
    no_box = np.zeros(3)                          # not periodic
    start, nbr = build_neighbour_list(x, kind_arr, n, n, 2.0 * h, 2.0 * h, no_box, no_box)
    rho = np.full(n, RHO0)
    p = np.zeros(n)
    tau = np.zeros((n, 6))
    L = np.zeros((n, 9))
    drho = np.zeros(n)
    st, rt, mat, ker, opt, geo, wl, nl = tuples_of(dict(
        x=x, v=v, rho=rho, p=p, tau=tau, L=L, drho=drho, start=start, nbr=nbr, h=h,
        mass=RHO0 * dx ** 3, rho0=RHO0, c=12.5, correct=correct))
    cpu.gradient_pass(n, n, nl, st, rt, geo, wl, ker, mat, opt)
    inner = np.all((x > 2 * h + x.min(0)) & (x < x.max(0) - 2 * h), axis=1)
    Lm = L.reshape(n, 3, 3)[inner]
    ex = exact[inner]
    scale = np.sqrt((ex ** 2).sum(axis=(1, 2)).mean())
    err_L = np.sqrt(((Lm - ex) ** 2).sum(axis=(1, 2)).mean()) / scale
    div_est = -drho[inner] / RHO0                 # eq. 9: d rho/dt = -rho div v
    div_exact = np.trace(ex, axis1=1, axis2=2)
    err_div = np.sqrt(((div_est - div_exact) ** 2).mean()) / scale
    return err_L, err_div


def convergence_table(spacings=(1e-3, 5e-4, 2.5e-4)):
    """Rows (kind, correct, jitter, dx, err_L, err_div) over the spacings."""
    rows = []
    for kind in ("linear", "quadratic"):
        for jitter in (0.0, 0.1):
            for correct in (False, True):
                for dx in spacings:
                    eL, ed = gradient_errors(dx, kind, correct, jitter)
                    rows.append((kind, correct, jitter, dx, eL, ed))
    return rows


def observed_order(errors, spacings):
    """Least-squares slope of log(error) against log(dx)."""
    return float(np.polyfit(np.log(spacings), np.log(errors), 1)[0])
