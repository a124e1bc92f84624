"""The constitutive models of fluid.model (docs/numerics.md, "Constitutive models"): their case
keys, presets and stress-rate functions, and the fast part of validation case 1 for each
(docs/validation.md): steady shear against closed forms or scipy's fsolve, steady uniaxial
extension against fsolve, start-up of shear and extension against scipy's solve_ivp, all
integrated by vesph's own stress-rate row and kick."""

import math

import numpy as np
import pytest

import vesph
from vesph import physics
from vesph.case import CaseError
from vesph.validation import constitutive as cm

NEW_MODELS = ("ptt-exponential", "giesekus", "fene-p", "fene-cr")


# --- case keys ------------------------------------------------------------------------------

@pytest.mark.parametrize("sets, words", [
    (["fluid.model=giesekus", "fluid.alpha=1.5"], ["[fluid] alpha = 1.5", "0 <= alpha <= 1",
                                                   "Giesekus mobility"]),
    (["fluid.model=giesekus", "fluid.alpha=-0.1"], ["0 <= alpha <= 1"]),
    (["fluid.model=fene-p", "fluid.L2=3"], ["[fluid] L2 = 3", "must be > 3", "extensibility"]),
    (["fluid.model=fene-cr"], ["L2 = 0", "must be > 3 for model 'fene-cr'"]),
    (["fluid.model=ptt", "fluid.epsilon=0.1", "fluid.xi=1.5"], ["0 <= xi <= 1", "slip"]),
    # a key of another model: refused with the models that use it
    (["fluid.model=ptt", "fluid.epsilon=0.1", "fluid.alpha=0.2"],
     ["model 'ptt' does not use alpha", "'giesekus'"]),
    (["fluid.model=giesekus", "fluid.alpha=0.2", "fluid.L2=50"],
     ["does not use L2", "'fene-p' and 'fene-cr'"]),
    (["fluid.model=fene-p", "fluid.L2=50", "fluid.epsilon=0.2"], ["does not use epsilon"]),
    (["fluid.xi=0.1"], ["model 'oldroyd-b' does not use xi"]),
])
def test_model_keys_are_validated_with_one_line_messages(sets, words):
    with pytest.raises(CaseError) as e:
        vesph.load_case("drop-oldroyd-b", sets)
    msg = str(e.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, msg


def test_presets_of_the_new_models():
    g = vesph.load_case("drop-giesekus")
    assert (g.fluid.model, g.fluid.alpha, g.fluid.L2, g.fluid.epsilon) == ("giesekus", 0.1, 0, 0)
    f = vesph.load_case("drop-fene-p")
    assert (f.fluid.model, f.fluid.L2, f.fluid.alpha) == ("fene-p", 100.0, 0)
    # the paper's fluid otherwise: same eta_s, eta_p, lambda1 as drop-ptt
    p = vesph.load_case("drop-ptt")
    for c in (g, f):
        assert (c.fluid.eta_s, c.fluid.eta_p, c.fluid.lambda1) == (p.fluid.eta_s, p.fluid.eta_p,
                                                                   p.fluid.lambda1)


def test_resolved_case_of_a_new_model_reads_back(tmp_path):
    from vesph.case import case_to_toml

    c = vesph.load_case("drop-ptt", ["fluid.model=ptt-exponential", "fluid.xi=0.05"])
    path = tmp_path / "case.toml"
    path.write_text(case_to_toml(c))
    assert vesph.load_case(path) == c


# --- the stress-rate functions --------------------------------------------------------------

def _rate(model, tau, L, eta_p=3.6, lambda1=0.02, **p):
    args = (*tau, *np.asarray(L, float).ravel(), eta_p, lambda1)
    if model == "ptt":
        return np.array(physics.ptt_stress_rate(*args, p.get("epsilon", 0.0), p.get("xi", 0.0)))
    if model == "ptt-exponential":
        return np.array(physics.ptt_exponential_stress_rate(*args, p["epsilon"], p.get("xi", 0.0)))
    if model == "giesekus":
        return np.array(physics.giesekus_stress_rate(*args, p["alpha"]))
    if model == "fene-p":
        return np.array(physics.fene_p_stress_rate(*args, p["L2"]))
    return np.array(physics.fene_cr_stress_rate(*args, p["L2"]))


PARAMS = {"ptt": {"epsilon": 0.25, "xi": 0.1}, "ptt-exponential": {"epsilon": 0.25, "xi": 0.1},
          "giesekus": {"alpha": 0.3}, "fene-p": {"L2": 20.0}, "fene-cr": {"L2": 20.0}}


@pytest.mark.parametrize("model", list(PARAMS))
def test_rate_matches_the_matrix_form_on_random_states(model):
    """The scalar function of vesph.physics against the matrix form of the validation module
    (for FENE: d tau/dt = d tau(c)/dc . dc/dt, by a centred difference of tau(c) along dc/dt)."""
    rng = np.random.default_rng(3)
    p = PARAMS[model]
    for _ in range(5):
        L = rng.standard_normal((3, 3)) * 30.0
        if model in ("fene-p", "fene-cr"):
            A = rng.standard_normal((3, 3)) * 0.5
            C = np.eye(3) + A @ A.T                     # positive definite, tr c < L^2
            T = cm.reference_stress(model, C, 3.6, 0.02, **p)
            dC = cm.reference_rhs(model, C, L, 3.6, 0.02, **p)
            e = 1e-6
            ref = (cm.reference_stress(model, C + e * dC, 3.6, 0.02, **p)
                   - cm.reference_stress(model, C - e * dC, 3.6, 0.02, **p)) / (2 * e)
            tol = 1e-7
        else:
            A = rng.standard_normal((3, 3)) * 20.0
            T = A + A.T
            ref = cm.reference_rhs(model, T, L, 3.6, 0.02, **p)
            tol = 1e-12
        tau = [T[i, j] for i, j in cm._PAIRS]
        ours = _rate(model, tau, L, **p)
        want = np.array([ref[i, j] for i, j in cm._PAIRS])
        assert np.abs(ours - want).max() <= tol * np.abs(want).max()


@pytest.mark.parametrize("model", NEW_MODELS)
def test_rest_is_a_steady_state(model):
    assert np.all(_rate(model, [0.0] * 6, np.zeros(9), **PARAMS[model]) == 0.0)


def test_fene_conformation_is_identity_at_rest_and_inverts_tau():
    for fn in (physics.fene_p_conformation, physics.fene_cr_conformation):
        c = fn(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 3.6, 0.02, 100.0)
        assert np.allclose(c[:6], [1, 1, 1, 0, 0, 0], atol=1e-15)
    C = np.array([[5.0, 1.0, 0.5], [1.0, 2.0, 0.2], [0.5, 0.2, 1.5]])
    for model, fn in (("fene-p", physics.fene_p_conformation),
                      ("fene-cr", physics.fene_cr_conformation)):
        T = cm.reference_stress(model, C, 3.6, 0.02, L2=30.0)
        c = fn(*[T[i, j] for i, j in cm._PAIRS], 3.6, 0.02, 30.0)
        assert np.allclose(c[:6], [C[i, j] for i, j in cm._PAIRS], rtol=1e-12)
        assert math.isclose(c[6], 30.0 / (30.0 - np.trace(C)), rel_tol=1e-12)


# --- validation case 1, every model ---------------------------------------------------------

@pytest.mark.parametrize("label, model, params", cm.FLUIDS, ids=[f[0] for f in cm.FLUIDS])
def test_steady_shear_matches_reference(label, model, params):
    # Wi = 2: past the onset of thinning for every model; at steady state vesph's KDK has no
    # truncation error left (round-off only)
    r = cm.model_steady_shear(model, 2.0, **params)
    ref = r["closed"] if r["closed"] is not None else r["solve"]
    assert np.allclose(r["vesph"], ref, rtol=1e-9, atol=0)
    if r["closed"] is not None:       # the closed form and the matrix-form solve agree
        assert np.allclose(r["solve"], r["closed"], rtol=1e-9, atol=0)


@pytest.mark.parametrize("label, model, params",
                         [f for f in cm.FLUIDS if f[1] != "oldroyd-b"], ids=[f[0] for f in cm.FLUIDS[1:]])
def test_steady_extension_matches_reference_and_is_bounded(label, model, params):
    # at Wi_ext = 10 the stress is steady to round-off after 40 lambda1
    ours, ref = cm.model_steady_extension(model, 10.0, t_end=40 * 0.02, **params)
    assert abs(ours - ref) <= 1e-9 * abs(ref)
    # bounded (Oldroyd-B has no steady state past Wi_ext = 1/2), below the high-rate limits
    # 2 eta_p / alpha (Giesekus), 2 eta_p / epsilon (PTT) and 2 eta_p L^2 (FENE)
    p = params.get("alpha", params.get("epsilon"))
    limit = 2 * 3.6 * params["L2"] if "L2" in params else 2 * 3.6 / p
    assert 0 < ours < limit


@pytest.mark.parametrize("label, model, params", cm.FLUIDS, ids=[f[0] for f in cm.FLUIDS])
def test_startup_matches_solve_ivp(label, model, params):
    # shear at Wi = 2, extension at Wi_ext = 1 (past the coil-stretch transition; Oldroyd-B,
    # unbounded there, at 0.3); KDK is first order: measured 0.4-3e-4 at dt = 1e-5
    e = cm.model_startup_errors(model, wi_shear=2.0, wi_ext=0.3 if model == "oldroyd-b" else 1.0,
                                **params)
    bad = {k: v for k, v in e.items() if "curves" not in k and not v < 1e-3}
    assert not bad, bad


# --- log-conformation (numerics.stress_formulation) -----------------------------------------

def test_symmetric_eigen_matches_numpy_also_for_repeated_eigenvalues():
    rng = np.random.default_rng(5)
    mats = [np.eye(3), np.diag([2.0, 2.0, 5.0]), np.zeros((3, 3))]
    for _ in range(50):
        A = rng.standard_normal((3, 3))
        mats.append(A + A.T)
    Q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    mats.append(Q @ np.diag([1.0, 1.0 + 1e-9, 3.0]) @ Q.T)
    for A in mats:
        e = physics.symmetric_eigen(A[0, 0], A[1, 1], A[2, 2], A[0, 1], A[0, 2], A[1, 2])
        w = np.array(e[:3])
        V = np.array(e[3:]).reshape(3, 3)
        assert np.allclose(np.sort(w), np.linalg.eigvalsh(A), rtol=0, atol=1e-13 * max(1, np.abs(A).max()))
        assert np.allclose(V @ np.diag(w) @ V.T, A, atol=1e-13 * max(1, np.abs(A).max()))
        assert np.allclose(V.T @ V, np.eye(3), atol=1e-13)


def _logm(C):
    w, V = np.linalg.eigh(C)
    return V @ np.diag(np.log(w)) @ V.T


@pytest.mark.parametrize("model, params", [("oldroyd-b", {}), ("ptt", {"epsilon": 0.25}),
                                           ("ptt-exponential", {"epsilon": 0.25}),
                                           ("giesekus", {"alpha": 0.3}), ("fene-p", {"L2": 20.0}),
                                           ("fene-cr", {"L2": 20.0})])
def test_log_conformation_rate_is_the_derivative_of_log_c(model, params):
    """d psi/dt of rows.log_conformation_stress_rate against d/dt log c(t) of the model's
    conformation equation (the matrix form), by a centred difference of the matrix logarithm."""
    from vesph import rows
    from vesph.params import tuples_of

    rng = np.random.default_rng(11)
    _, _, mat, *_ = tuples_of(dict(x=np.zeros((1, 3)), h=1.0, mass=1.0, start=None, nbr=None,
                                   model=model, eta_p=3.6, lambda1=0.02,
                                   epsilon=params.get("epsilon", 0.0),
                                   alpha=params.get("alpha", 0.0), l2=params.get("L2", 0.0)))
    for k in range(5):
        A = rng.standard_normal((3, 3)) * 0.6
        C = np.eye(3) + A @ A.T
        if k == 0:
            C = np.eye(3)                                  # the state at rest: degenerate
        L = rng.standard_normal((3, 3)) * 30.0
        if model in ("fene-p", "fene-cr"):
            T = cm.reference_stress(model, C, 3.6, 0.02, **params)
            dC = cm.reference_rhs(model, C, L, 3.6, 0.02, **params)
        else:
            T = 3.6 / 0.02 * (C - np.eye(3))
            dT = cm.reference_rhs(model, T, L, 3.6, 0.02, **params)
            dC = 0.02 / 3.6 * dT
        e = 1e-6
        want = (_logm(C + e * dC) - _logm(C - e * dC)) / (2 * e)
        tau = [T[i, j] for i, j in cm._PAIRS]
        ours = np.array(rows.log_conformation_stress_rate(*tau, *L.ravel(), mat))
        want6 = np.array([want[i, j] for i, j in cm._PAIRS])
        assert np.abs(ours - want6).max() <= 1e-6 * np.abs(want6).max()


@pytest.mark.parametrize("label, model, params", [f for f in cm.FLUIDS if "xi" not in f[2]],
                         ids=[f[0] for f in cm.FLUIDS if "xi" not in f[2]])
def test_log_conformation_startup_matches_solve_ivp_and_direct(label, model, params):
    wi_ext = 0.3 if model == "oldroyd-b" else 1.0
    log = cm.model_startup_errors(model, wi_ext=wi_ext, formulation="log-conformation", **params)
    bad = {k: v for k, v in log.items() if "curves" not in k and not v < 1e-3}
    assert not bad, bad     # measured 0.7-4.6e-4
    direct = cm.model_startup_errors(model, wi_ext=wi_ext, **params)
    for flow in ("shear", "extension"):
        a, b, ref = log[f"{flow} curves"][1], direct[f"{flow} curves"][1], log[f"{flow} curves"][2]
        assert np.abs(a - b).max() < 1e-3 * np.abs(ref).max()


def test_log_conformation_refuses_the_ptt_slip():
    with pytest.raises(CaseError, match="stress_formulation.*xi"):
        vesph.load_case("drop-ptt", ["fluid.xi=0.1", "numerics.stress_formulation=log-conformation"])


# --- the conformation's smallest eigenvalue: history column and health check ----------------

def test_history_eigenvalue_and_the_positive_definiteness_check():
    from vesph.simulation import BlowUpError, Simulation

    sim = Simulation(vesph.load_case("drop-fene-p", ["numerics.dx=4e-3",
                                                     "numerics.conformation_check=stop"]))
    d = sim.diagnostics()
    assert d["min_conformation_eigenvalue"] == pytest.approx(1.0, abs=1e-14)   # at rest, c = I
    sim.check_health(d)
    sim.tau[3] = [-900.0, 0.0, 0.0, 0.0, 0.0, 0.0]       # c_xx = (a - 5)/f < 0
    d = sim.diagnostics()
    assert d["min_conformation_eigenvalue"] < 0
    with pytest.raises(BlowUpError) as e:
        sim.check_health(d)
    msg = str(e.value)
    assert "positive definite" in msg and "log-conformation" in msg and "\n" not in msg
    off = Simulation(vesph.load_case("drop-fene-p", ["numerics.dx=4e-3",
                                                     "numerics.conformation_check=off"]))
    off.tau[3] = [-900.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    d = off.diagnostics()
    assert d["min_conformation_eigenvalue"] < 0
    off.check_health(d)                                   # goes on
    # the default, "warn": one warning naming it, the run goes on; a later blow-up names it
    from vesph.runner import StabilityWarning

    warn = Simulation(vesph.load_case("drop-fene-p", ["numerics.dx=4e-3"]))
    warn.tau[3] = [-900.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    d = warn.diagnostics()
    with pytest.warns(StabilityWarning, match="no longer positive definite"):
        warn.check_health(d)
    warn.x[5] = [1.0e3, 0.0, 0.0]                          # then a particle escapes
    with pytest.raises(BlowUpError, match="lost positive definiteness.*log-conformation"):
        warn.check_health(warn.diagnostics())
    newt = Simulation(vesph.load_case("drop-newtonian", ["numerics.dx=4e-3"]))
    assert math.isnan(newt.diagnostics()["min_conformation_eigenvalue"])


def test_resume_upgrades_a_history_without_the_eigenvalue_column(tmp_path):
    """A run folder from before issue 15 (16 columns): resume adds the column, NaN in old rows."""
    from vesph.output import HISTORY_COLUMNS, RunFolder, read_history

    cols = HISTORY_COLUMNS[:16]
    (tmp_path / "history.csv").write_text(",".join(cols) + "\n" + ",".join(["0"] * 16) + "\n")
    with RunFolder(tmp_path, resume=True) as rf:
        rf.append_history({c: 1 for c in HISTORY_COLUMNS})
    h = read_history(tmp_path)
    assert list(h) == list(HISTORY_COLUMNS) and HISTORY_COLUMNS[16] == "min_conformation_eigenvalue"
    assert math.isnan(h["min_conformation_eigenvalue"][0]) and h["min_conformation_eigenvalue"][1] == 1


def test_the_model_study_loads():
    from pathlib import Path

    from vesph.study import load_study

    s = load_study(Path(__file__).parent.parent / "studies" / "models.toml")
    models = [c.fluid.model for c in s.cases]
    assert sorted(models) == sorted(["newtonian", "oldroyd-b", "ptt", "ptt-exponential",
                                     "giesekus", "fene-p", "fene-cr"])
    # fixed zero-shear viscosity and relaxation time
    assert {(c.fluid.eta_s, c.fluid.eta_p, c.fluid.lambda1) for c in s.cases} == {(0.4, 3.6, 0.02)}


@pytest.mark.parametrize("preset, formulation", [("drop-giesekus", "direct"),
                                                 ("drop-fene-p", "log-conformation")])
def test_new_presets_step_on_the_wall(preset, formulation):
    """A few steps of each new preset, the drop one dx above the wall-on layer (fluid-wall pairs
    at once): the polymer stress grows, c stays positive definite, nothing blows up."""
    from vesph.simulation import Simulation

    sim = Simulation(vesph.load_case(preset, [
        "numerics.dx=2.5e-3", "drop.diameter=0.0125", "drop.center=[0,0,0.00875]",
        "wall.half_width=0.00625", "wall.layers=2",
        f"numerics.stress_formulation={formulation}"]))
    for _ in range(20):
        sim.step()
    d = sim.diagnostics()
    sim.check_health(d)
    assert np.abs(sim.tau[: sim.n_fluid]).max() > 0
    assert 0 < d["min_conformation_eigenvalue"] < 1
