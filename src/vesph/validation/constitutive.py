"""Validation case 1: the constitutive models in homogeneous flow (no SPH sums).

The solver's stress-rate row (:func:`vesph.rows.stress_rate_row`, which calls the model's function
of :mod:`vesph.physics`) is driven by a prescribed, uniform velocity gradient and integrated with
the solver's own kick (:func:`vesph.rows.kick_row`) in the order of
:meth:`vesph.simulation.Simulation.step`: half kick with the stored rate, (no drift), a new rate
at the half-kicked state, half kick. The references are independent of vesph.physics: closed-form
Oldroyd-B, Giesekus, FENE-P and FENE-CR solutions, each model's equations written here in
matrix form (for the FENE models in the conformation tensor c, not in tau as vesph integrates
them), solved for the steady state with scipy's fsolve and in time with scipy's solve_ivp.
"""

import numba as nb
import numpy as np

from .. import rows
from ..params import tuples_of

# symmetric storage order of vesph: xx, yy, zz, xy, xz, yz
_PAIRS = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))

# the fluid of the paper's drop (Xu, Peng & Deng 2015): the validation's eta_p and lambda1
ETA_P, LAMBDA1 = 3.6, 0.02

# the model parameters of the validation: (label, fluid.model, parameters); each a typical value
# (docs/validation.md), with a second value where a parameter changes the kind of response
FLUIDS = (
    ("Oldroyd-B", "oldroyd-b", {}),
    ("PTT, epsilon = 0.25", "ptt", {"epsilon": 0.25}),
    ("PTT, epsilon = 0.25, xi = 0.1", "ptt", {"epsilon": 0.25, "xi": 0.1}),
    ("exp. PTT, epsilon = 0.25", "ptt-exponential", {"epsilon": 0.25}),
    ("exp. PTT, epsilon = 0.25, xi = 0.1", "ptt-exponential", {"epsilon": 0.25, "xi": 0.1}),
    ("Giesekus, alpha = 0.1", "giesekus", {"alpha": 0.1}),
    ("Giesekus, alpha = 0.5", "giesekus", {"alpha": 0.5}),
    ("FENE-P, L^2 = 100", "fene-p", {"L2": 100.0}),
    ("FENE-P, L^2 = 10", "fene-p", {"L2": 10.0}),
    ("FENE-CR, L^2 = 100", "fene-cr", {"L2": 100.0}),
)


@nb.njit(cache=True)
def _rate(st, rt, mat, opt):
    """The solver's stress-rate row (eq. 12) of the one particle."""
    rows.stress_rate_row(0, st, rt, mat, opt)


@nb.njit(cache=True)
def _integrate(st, rt, mat, opt, half_dt, n_steps, every, out):
    """The KDK steps of Simulation.step for one particle without a drift: out[k] = tau after
    k * every steps (out[0]: the initial tau)."""
    tau = st.tau
    rows.stress_rate_row(0, st, rt, mat, opt)
    for a in range(6):
        out[0, a] = tau[0, a]
    for k in range(1, n_steps + 1):
        rows.kick_row(0, half_dt, st, rt, mat, opt)
        rows.stress_rate_row(0, st, rt, mat, opt)
        rows.kick_row(0, half_dt, st, rt, mat, opt)
        if k % every == 0:
            for a in range(6):
                out[k // every, a] = tau[0, a]


def integrate_homogeneous(L, eta_p, lambda1, epsilon, dt, n_steps, every=1, model="oldroyd-b",
                          **params):
    """Integrate d tau/dt for a constant velocity gradient L (3x3, 1/s) from tau = 0.

    ``model`` is a fluid.model, ``params`` its other keys (alpha, L2, xi) and ``formulation``
    (numerics.stress_formulation, "direct" or "log-conformation"). Returns
    (t (n_out,), tau (n_out, 6)) sampled every ``every`` steps, s and Pa.
    """
    return _integrate_homogeneous(L, eta_p, lambda1, epsilon, dt, n_steps, every, model, **params)


def _run(model, L, dt, n_steps, every, eta_p=ETA_P, lambda1=LAMBDA1, epsilon=0.0, **params):
    """integrate_homogeneous with the model's keys as keywords (epsilon among them)."""
    return _integrate_homogeneous(L, eta_p, lambda1, epsilon, dt, n_steps, every, model, **params)


def _integrate_homogeneous(L, eta_p, lambda1, epsilon, dt, n_steps, every, model,
                           formulation="direct", **params):
    Lf = np.ascontiguousarray(np.asarray(L, dtype=np.float64).reshape(1, 9))
    tau = np.zeros((1, 6))
    st, rt, mat, _, opt, _, _, _ = tuples_of(dict(
        x=np.zeros((1, 3)), tau=tau, L=Lf, h=1.0, mass=1.0, start=None, nbr=None, eta_p=eta_p,
        lambda1=lambda1, epsilon=epsilon, model=model, alpha=params.get("alpha", 0.0),
        l2=params.get("L2", 0.0), xi=params.get("xi", 0.0), polymer=True, kick_rho=False,
        log_conformation=formulation == "log-conformation"))
    out = np.zeros((n_steps // every + 1, 6))
    _integrate(st, rt, mat, opt, 0.5 * dt, n_steps, every, out)
    return every * dt * np.arange(out.shape[0]), out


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


# ---------------------------------------------------------------------------------------------
# Every model in matrix form (independent of vesph.physics): the state S is tau for the PTT
# family and Giesekus, the conformation tensor c for the FENE models (rheoTool guide; Alves,
# Oliveira & Pinho 2021)
# ---------------------------------------------------------------------------------------------

def _uses_conformation(model):
    return model in ("fene-p", "fene-cr")


def reference_rhs(model, S, L, eta_p, lambda1, epsilon=0.0, xi=0.0, alpha=0.0, L2=0.0):
    """dS/dt (3x3) of the state S under a constant velocity gradient L (3x3, 1/s)."""
    D = 0.5 * (L + L.T)
    I = np.eye(3)
    uc = L @ S + S @ L.T
    if model in ("oldroyd-b", "ptt", "ptt-exponential"):
        z = lambda1 * epsilon / eta_p * np.trace(S)
        f = np.exp(z) if model == "ptt-exponential" else 1.0 + z
        return uc - xi * (D @ S + S @ D) - f / lambda1 * S + 2.0 * eta_p / lambda1 * D
    if model == "giesekus":
        return uc - S / lambda1 - alpha / eta_p * S @ S + 2.0 * eta_p / lambda1 * D
    f = L2 / (L2 - np.trace(S))
    if model == "fene-p":
        return uc - (f * S - L2 / (L2 - 3.0) * I) / lambda1
    if model == "fene-cr":
        return uc - f / lambda1 * (S - I)
    raise ValueError(f"unknown model {model!r}")


def reference_stress(model, S, eta_p, lambda1, L2=0.0, **_):
    """tau (3x3, Pa) of the state S."""
    if not _uses_conformation(model):
        return S
    f = L2 / (L2 - np.trace(S))
    if model == "fene-p":
        return eta_p / lambda1 * (f * S - L2 / (L2 - 3.0) * np.eye(3))
    return eta_p / lambda1 * f * (S - np.eye(3))


def _sym6(T):
    return np.array([T[i, j] for i, j in _PAIRS])


def _unsym6(u):
    T = np.empty((3, 3))
    for a, (i, j) in enumerate(_PAIRS):
        T[i, j] = T[j, i] = u[a]
    return T


def startup_reference(model, L, t, eta_p=ETA_P, lambda1=LAMBDA1, **params):
    """tau (len(t), 6) in vesph order (Pa) of a start-up from rest under the constant L, by
    scipy's solve_ivp (DOP853, rtol 1e-11) on the model's matrix equation."""
    from scipy.integrate import solve_ivp

    L = np.asarray(L, dtype=np.float64)
    S0 = np.eye(3) if _uses_conformation(model) else np.zeros((3, 3))

    def rhs(_, u):
        return _sym6(reference_rhs(model, _unsym6(u), L, eta_p, lambda1, **params))

    sol = solve_ivp(rhs, (0.0, float(t[-1])), _sym6(S0), method="DOP853", t_eval=t, rtol=1e-11,
                    atol=1e-13)
    if not sol.success:
        raise RuntimeError(f"solve_ivp: {sol.message}")
    return np.array([_sym6(reference_stress(model, _unsym6(u), eta_p, lambda1, **params))
                     for u in sol.y.T])


def steady_reference(model, L_of, wi, eta_p=ETA_P, lambda1=LAMBDA1, **params):
    """Steady tau (6,) in vesph order (Pa) under L = L_of(wi / lambda1): scipy's fsolve on the
    model's matrix equation, started from the solve_ivp state at t = 60 lambda1 (so on the
    branch a start-up from rest reaches: c positive definite, tr c < L^2 for the FENE models)."""
    from scipy.integrate import solve_ivp
    from scipy.optimize import fsolve

    L = L_of(wi / lambda1)
    S0 = np.eye(3) if _uses_conformation(model) else np.zeros((3, 3))

    def residual(v):
        return _sym6(reference_rhs(model, _unsym6(v), L, eta_p, lambda1, **params))

    sol = solve_ivp(lambda _, v: residual(v), (0.0, 60.0 * lambda1), _sym6(S0), method="LSODA",
                    rtol=1e-6, atol=1e-9)
    u, _, ier, msg = fsolve(residual, sol.y[:, -1], full_output=True, xtol=1e-13)
    # fsolve may report slow progress at a converged root: judge by the residual, relative to
    # the size of the terms (|L| |S|)
    scale = np.abs(L).max() * max(np.abs(u).max(), 1.0)
    if ier != 1 and np.abs(residual(u)).max() > 1e-11 * scale:
        raise RuntimeError(f"{model} steady state at Wi = {wi:g}: {msg}")
    S = _unsym6(u)
    c = S if _uses_conformation(model) else np.eye(3) + lambda1 / eta_p * S
    if np.linalg.eigvalsh(c).min() <= 0.0:
        raise RuntimeError(f"{model} steady state at Wi = {wi:g}: conformation not positive definite")
    return _sym6(reference_stress(model, S, eta_p, lambda1, **params))


# closed-form steady shear: polymer viscosity eta (Pa s) and first normal-stress coefficient
# Psi1 (Pa s^2) at Wi = lambda1 * shear rate

def giesekus_steady_shear(wi, alpha, eta_p=ETA_P, lambda1=LAMBDA1):
    """Giesekus (Bird, Armstrong & Hassager 1987, Table 4.3-2; Giesekus 1982), 0 < alpha < 1:
    eta/eta_p = (1 - g)^2 / (1 + (1 - 2 alpha) g), Psi1/(2 eta_p lambda1) = g (1 - alpha g) /
    (Wi^2 alpha (1 - g)), g = (1 - chi)/(1 + (1 - 2 alpha) chi),
    chi^2 = (sqrt(1 + 16 alpha (1 - alpha) Wi^2) - 1) / (8 alpha (1 - alpha) Wi^2)."""
    a = alpha
    chi = np.sqrt((np.sqrt(1.0 + 16.0 * a * (1.0 - a) * wi ** 2) - 1.0) / (8.0 * a * (1.0 - a) * wi ** 2))
    g = (1.0 - chi) / (1.0 + (1.0 - 2.0 * a) * chi)
    return (eta_p * (1.0 - g) ** 2 / (1.0 + (1.0 - 2.0 * a) * g),
            2.0 * eta_p * lambda1 * g * (1.0 - a * g) / (wi ** 2 * a * (1.0 - g)))


def fene_p_steady_shear(wi, L2, eta_p=ETA_P, lambda1=LAMBDA1):
    """FENE-P, f = L^2/(L^2 - tr c), a = L^2/(L^2 - 3): steady shear has c_yy = c_zz = a/f,
    c_xy = Wi a/f^2, c_xx = (a + 2 Wi^2 a/f^2)/f, and tr c = L^2 (1 - 1/f) gives the cubic
    f^3 - a f^2 - 2 a Wi^2 / L^2 = 0 (one real root > a); eta = eta_p a/f, Psi1 = 2 eta_p lambda1 a/f^2."""
    a = L2 / (L2 - 3.0)
    r = np.roots([1.0, -a, 0.0, -2.0 * a * wi ** 2 / L2])
    f = max(z.real for z in r if abs(z.imag) < 1e-9 * abs(z))
    return eta_p * a / f, 2.0 * eta_p * lambda1 * a / f ** 2


def fene_cr_steady_shear(wi, L2, eta_p=ETA_P, lambda1=LAMBDA1):
    """FENE-CR: lambda1/f tau_nabla + tau = 2 eta_p D with f steady, so eta = eta_p and
    Psi1 = 2 eta_p lambda1 / f; c_xx = 1 + 2 Wi^2/f^2 gives (L^2 - 3) f^2 - L^2 f - 2 Wi^2 = 0."""
    f = (L2 + np.sqrt(L2 ** 2 + 8.0 * (L2 - 3.0) * wi ** 2)) / (2.0 * (L2 - 3.0))
    return eta_p, 2.0 * eta_p * lambda1 / f


def steady_shear_closed_form(model, wi, eta_p=ETA_P, lambda1=LAMBDA1, **params):
    """(eta, Psi1) of the closed forms, or None for a model without one (the PTT family)."""
    if model == "oldroyd-b":
        return eta_p, 2.0 * eta_p * lambda1
    if model == "giesekus":
        return giesekus_steady_shear(wi, params["alpha"], eta_p, lambda1)
    if model == "fene-p":
        return fene_p_steady_shear(wi, params["L2"], eta_p, lambda1)
    if model == "fene-cr":
        return fene_cr_steady_shear(wi, params["L2"], eta_p, lambda1)
    return None


# ---------------------------------------------------------------------------------------------
# Every model: vesph against the references
# ---------------------------------------------------------------------------------------------

def vesph_steady(model, L_of, wi, dt=1e-5, t_end=None, eta_p=ETA_P, lambda1=LAMBDA1,
                 formulation="direct", **params):
    """vesph's tau (6,) after t_end (default 40 lambda1: steady to round-off) under L_of(Wi/lambda1)."""
    n = int(round((t_end or 40 * lambda1) / dt))
    _, tau = _run(model, L_of(wi / lambda1), dt, n, n, eta_p, lambda1, formulation=formulation,
                  **params)
    return tau[-1]


def model_steady_shear(model, wi, formulation="direct", **params):
    """Steady shear at Wi: {"vesph": (eta, Psi1), "solve": (eta, Psi1) of fsolve,
    "closed": (eta, Psi1) of the closed form or None}; eta in Pa s, Psi1 in Pa s^2."""
    rate = wi / LAMBDA1

    def material(tau):
        return tau[3] / rate, (tau[0] - tau[1]) / rate ** 2

    return {"vesph": material(vesph_steady(model, shear_gradient, wi, formulation=formulation,
                                           **params)),
            "solve": material(steady_reference(model, shear_gradient, wi, **params)),
            "closed": steady_shear_closed_form(model, wi, **params)}


def model_steady_extension(model, wi_ext, formulation="direct", t_end=400 * LAMBDA1, **params):
    """Steady uniaxial extensional viscosity (tau_xx - tau_yy)/rate (Pa s) at Wi_ext = lambda1
    rate: (vesph after t_end, fsolve); the Oldroyd-B reference is the closed form
    3 eta_p /((1 - 2 Wi)(1 + Wi)) (Wi_ext < 1/2). t_end = 400 lambda1 reaches the steady state
    to round-off also near Wi_ext = 1/2, where it is approached slowly."""
    rate = wi_ext / LAMBDA1
    ours = vesph_steady(model, extension_gradient, wi_ext, t_end=t_end,
                        formulation=formulation, **params)
    if model == "oldroyd-b":
        ref = 3.0 * ETA_P / ((1.0 - 2.0 * wi_ext) * (1.0 + wi_ext))
    else:
        t = steady_reference(model, extension_gradient, wi_ext, **params)
        ref = (t[0] - t[1]) / rate
    return (ours[0] - ours[1]) / rate, ref


def model_startup_errors(model, wi_shear=2.0, wi_ext=1.0, dt=1e-5, t_end=None,
                         formulation="direct", **params):
    """Start-up from rest, vesph's KDK at dt against solve_ivp, over t_end (default 8 lambda1):
    max |error| relative to the largest magnitude of the reference, for tau_xy and N1 in shear
    at Wi = wi_shear and for tau_xx - tau_yy in uniaxial extension at Wi_ext = wi_ext.
    Oldroyd-B in extension at Wi_ext >= 1/2 grows without bound: use wi_ext < 1/2 there."""
    t_end = t_end or 8 * LAMBDA1
    n = int(round(t_end / dt))
    every = max(1, n // 200)
    out = {}
    for flow, L, wi in (("shear", shear_gradient, wi_shear), ("extension", extension_gradient, wi_ext)):
        t, tau = _run(model, L(wi / LAMBDA1), dt, n, every, formulation=formulation, **params)
        ref = startup_reference(model, L(wi / LAMBDA1), t, **params)
        if flow == "shear":
            for name, a, b in (("tau_xy", tau[:, 3], ref[:, 3]),
                               ("N1", tau[:, 0] - tau[:, 1], ref[:, 0] - ref[:, 1])):
                out[f"shear {name}"] = np.abs(a - b).max() / np.abs(b).max()
        else:
            a, b = tau[:, 0] - tau[:, 1], ref[:, 0] - ref[:, 1]
            out["extension tau_xx - tau_yy"] = np.abs(a - b).max() / np.abs(b).max()
        out[f"{flow} curves"] = (t, tau, ref)
    return out
