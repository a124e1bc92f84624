"""Validation case 1: the constitutive model in homogeneous flow (no SPH sums).

The stress-rate function of the solver (:func:`vesph.physics.ptt_stress_rate`) is driven by a
prescribed, uniform velocity gradient and integrated with the solver's own kick
(:func:`vesph.rows.kick_row`) in the order of :meth:`vesph.simulation.Simulation.step`: half kick with
the stored rate, (no drift), a new rate at the half-kicked state, half kick. The references are
independent: closed-form Oldroyd-B solutions, and a scipy root solve of the steady PTT equations
written here in matrix form.
"""

import numba as nb
import numpy as np

from .. import rows
from ..backends import cpu
from ..params import tuples_of

# symmetric storage order of vesph: xx, yy, zz, xy, xz, yz
_PAIRS = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


@nb.njit(cache=True)
def _rate(st, rt, mat):
    """The solver's stress-rate row (eq. 12) of the one particle."""
    rows.stress_rate_row(0, st, rt, mat)


def integrate_homogeneous(L, eta_p, lambda1, epsilon, dt, n_steps, every=1):
    """Integrate d tau/dt for a constant velocity gradient L (3x3, 1/s) from tau = 0.

    Returns (t (n_out,), tau (n_out, 6)) sampled every ``every`` steps, s and Pa.
    """
    Lf = np.ascontiguousarray(np.asarray(L, dtype=np.float64).reshape(1, 9))
    tau = np.zeros((1, 6))
    st, rt, mat, _, opt, _, _, _ = tuples_of(dict(
        x=np.zeros((1, 3)), tau=tau, L=Lf, h=1.0, mass=1.0, start=None, nbr=None, eta_p=eta_p,
        lambda1=lambda1, epsilon=epsilon, polymer=True, kick_rho=False))
    half_dt = 0.5 * dt
    _rate(st, rt, mat)
    ts, taus = [0.0], [tau[0].copy()]
    for k in range(1, n_steps + 1):
        cpu.kick_pass(1, half_dt, st, rt, opt)
        _rate(st, rt, mat)
        cpu.kick_pass(1, half_dt, st, rt, opt)
        if k % every == 0:
            ts.append(k * dt)
            taus.append(tau[0].copy())
    return np.array(ts), np.array(taus)


def shear_gradient(rate):
    """L for simple shear v_x = rate * y."""
    L = np.zeros((3, 3))
    L[0, 1] = rate
    return L


def extension_gradient(rate):
    """L for uniaxial extension at rate (1/s) along x."""
    return np.diag([rate, -0.5 * rate, -0.5 * rate])


# ---------------------------------------------------------------------------------------------
# Independent references
# ---------------------------------------------------------------------------------------------

def oldroyd_b_shear_startup(t, rate, eta_p, lambda1):
    """Closed-form start-up of simple shear for Oldroyd-B (polymer part): (tau_xy, N1), Pa.

    tau_xy = eta_p g (1 - e^{-t/l}),  N1 = 2 eta_p l g^2 [1 - e^{-t/l} (1 + t/l)]  (Bird et al. 1987).
    """
    s = t / lambda1
    return (eta_p * rate * (1.0 - np.exp(-s)),
            2.0 * eta_p * lambda1 * rate ** 2 * (1.0 - np.exp(-s) * (1.0 + s)))


def oldroyd_b_extension_startup(t, rate, eta_p, lambda1):
    """Closed-form start-up of uniaxial extension for Oldroyd-B: tau_xx - tau_yy, Pa.

    tau_xx = 2 eta_p e/(1 - 2 l e) (1 - exp(-(1 - 2 l e) t/l)),
    tau_yy = -eta_p e/(1 + l e) (1 - exp(-(1 + l e) t/l)).
    """
    a = 1.0 - 2.0 * lambda1 * rate
    b = 1.0 + lambda1 * rate
    txx = 2.0 * eta_p * rate / a * (1.0 - np.exp(-a * t / lambda1))
    tyy = -eta_p * rate / b * (1.0 - np.exp(-b * t / lambda1))
    return txx - tyy


def ptt_steady_state(L, eta_p, lambda1, epsilon, guess=None):
    """Steady polymer stress of the linear PTT model for a constant L, by scipy root finding.

    Solves f(tr tau) tau = lambda1 (L tau + tau L^T) + eta_p (L + L^T) for the 3x3 symmetric tau,
    f = 1 + (lambda1 epsilon / eta_p) tr tau, written here in matrix form, independent of
    vesph.physics. Returns tau in vesph order (6,), Pa.
    """
    from scipy.optimize import fsolve

    L = np.asarray(L, dtype=np.float64)
    D2 = eta_p * (L + L.T)

    def unpack(u):
        T = np.empty((3, 3))
        for a, (i, j) in enumerate(_PAIRS):
            T[i, j] = T[j, i] = u[a]
        return T

    def residual(u):
        T = unpack(u)
        f = 1.0 + lambda1 * epsilon / eta_p * np.trace(T)
        R = f * T - lambda1 * (L @ T + T @ L.T) - D2
        return np.array([R[i, j] for i, j in _PAIRS])

    if guess is None:
        guess = np.array([D2[i, j] for i, j in _PAIRS])
    u, info, ier, msg = fsolve(residual, guess, full_output=True, xtol=1e-13)
    # the physical root has a positive-definite conformation tensor c = I + (lambda1 / eta_p) tau
    conformation = np.eye(3) + lambda1 / eta_p * unpack(u)
    if ier != 1 or np.linalg.eigvalsh(conformation).min() <= 0.0:
        raise RuntimeError(f"PTT steady state: no physical root found ({msg})")
    return u


def ptt_steady_shear_reference(wi, eta_p, lambda1, epsilon):
    """Steady PTT shear stress at Wi by continuation in Wi from 0.05 (avoids spurious roots)."""
    u = None
    for w in np.geomspace(0.05, wi, 25) if wi > 0.05 else [wi]:
        u = ptt_steady_state(shear_gradient(w / lambda1), eta_p, lambda1, epsilon, guess=u)
    return u


# ---------------------------------------------------------------------------------------------
# The comparisons (used by the tests and by the report)
# ---------------------------------------------------------------------------------------------

def shear_startup_error(rate=50.0, eta_p=3.6, lambda1=0.02, dt=1e-5, t_end=0.1):
    """Max error of tau_xy and N1 over the start-up, relative to their final values."""
    t, tau = integrate_homogeneous(shear_gradient(rate), eta_p, lambda1, 0.0, dt,
                                   int(round(t_end / dt)), every=10)
    txy, n1 = oldroyd_b_shear_startup(t, rate, eta_p, lambda1)
    return (np.abs(tau[:, 3] - txy).max() / abs(txy[-1]),
            np.abs(tau[:, 0] - tau[:, 1] - n1).max() / abs(n1[-1]))


def extension_startup_error(rate=10.0, eta_p=3.6, lambda1=0.02, dt=1e-5, t_end=0.1):
    """Max error of tau_xx - tau_yy over the start-up, relative to its final value."""
    t, tau = integrate_homogeneous(extension_gradient(rate), eta_p, lambda1, 0.0, dt,
                                   int(round(t_end / dt)), every=10)
    ref = oldroyd_b_extension_startup(t, rate, eta_p, lambda1)
    return np.abs(tau[:, 0] - tau[:, 1] - ref).max() / abs(ref[-1])


def ptt_steady_shear(wi, epsilon, eta_p=3.6, lambda1=0.02, dt=1e-5):
    """(vesph steady tau, scipy steady tau) in simple shear at Wi = lambda1 * rate."""
    rate = wi / lambda1
    L = shear_gradient(rate)
    _, tau = integrate_homogeneous(L, eta_p, lambda1, epsilon, dt, int(round(30 * lambda1 / dt)),
                                   every=int(round(30 * lambda1 / dt)))
    return tau[-1], ptt_steady_shear_reference(wi, eta_p, lambda1, epsilon)


def extensional_viscosity(wi_ext, epsilon, eta_p=3.6, lambda1=0.02, dt=1e-5, t_end=0.3):
    """Polymer extensional viscosity (tau_xx - tau_yy)/rate at t_end (Pa s) in uniaxial extension."""
    rate = wi_ext / lambda1
    _, tau = integrate_homogeneous(extension_gradient(rate), eta_p, lambda1, epsilon, dt,
                                   int(round(t_end / dt)), every=int(round(t_end / dt)))
    return (tau[-1, 0] - tau[-1, 1]) / rate
