"""The isotropy remedies of the vesph scheme (docs/isotropy.md): the shell packing of the drop,
eq. 14 in principal axes (Gray, Monaghan & Swift 2001) and particle shifting (Sun et al. 2017)."""

import math

import numba
import numpy as np
import pytest

from vesph import physics as ph
from vesph import rows
from vesph.backends import cpu
from vesph.case import load_case
from vesph.geometry import FLUID, build_layout, count_particles, particle_mass, shell_count
from vesph.isotropy import anisotropy
from vesph.neighbours import build_neighbour_list
from vesph.params import Material, Shift, tuples_of, typed_tuple
from vesph.simulation import Simulation

DROP = ["numerics.dx=2e-3", "drop.center=[0.0, 0.0, 0.0125]", "wall.half_width=0.02",
        "numerics.threads=2"]


@pytest.fixture(scope="module", autouse=True)
def _restore_numba_threads():
    n = numba.get_num_threads()
    yield
    numba.set_num_threads(n)


# -- the shell packing -----------------------------------------------------------------------

@pytest.mark.parametrize("dx", ["1e-3", "7e-4"])
def test_shell_packing_count_mass_and_volume(dx):
    case = load_case("drop-oldroyd-b", [f"numerics.dx={dx}"])
    assert case.numerics.packing == "shells"           # the vesph scheme's default
    lay = build_layout(case)
    D, R, h = case.drop.diameter, case.drop.diameter / 2, float(dx)
    n = lay.n_fluid
    # N = round(V / dx^3), and `vesph info` counts what a run builds
    assert n == shell_count(D, h) == round(math.pi / 6 * D ** 3 / h ** 3)
    assert count_particles(case) == {"fluid": n, "wall-on": lay.n_wall_on,
                                     "wall-out": lay.n_wall_out, "total": lay.n_total}
    # the mass is exact: n m = rho0 V_sphere
    assert math.isclose(n * particle_mass(case, n), case.fluid.rho0 * math.pi / 6 * D ** 3, rel_tol=1e-14)
    xf = lay.x[:n] - np.array(case.drop.center)
    r = np.linalg.norm(xf, axis=1)
    K = round(R / h)
    a = R / K
    # every particle on a shell (k + 1/2) a, each shell's count in proportion to its volume
    k = np.round(r / a - 0.5).astype(int)
    np.testing.assert_allclose(r, (k + 0.5) * a, rtol=1e-12)
    counts = np.bincount(k, minlength=K)
    share = (np.arange(1, K + 1) ** 3 - np.arange(K) ** 3) / K ** 3 * n
    assert np.abs(counts - share).max() < 1.0
    # a round, centred drop: the centroid within 1% of dx of the centre, the T = 0 anisotropy
    # 0.15% (the cubic lattice: 5.9%)
    assert np.linalg.norm(xf.mean(axis=0)) < 0.01 * h
    assert anisotropy(lay.x[:n], case.drop.center) < 0.005
    assert xf[:, 2].min() + case.drop.center[2] > 0.0
    # the paper's scheme keeps the lattice
    paper = load_case("drop-oldroyd-b", [f"numerics.dx={dx}", "numerics.scheme=paper"])
    assert paper.numerics.packing == "lattice"
    assert count_particles(paper)["fluid"] != n


# -- eq. 14 in principal axes ---------------------------------------------------------------

def _matrix(s):
    xx, yy, zz, xy, xz, yz = s
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def _six(m):
    return (m[0, 0], m[1, 1], m[2, 2], m[0, 1], m[0, 2], m[1, 2])


def test_principal_equals_components_for_a_diagonal_stress():
    rho, b = 1010.0, 0.5
    for diag in ((3.0, -2.0, 5.0), (-1.0, -2.0, -3.0), (4.0, 4.0, 1.0), (2.0, -1.0, -1.0)):
        s = diag + (0.0, 0.0, 0.0)
        got = ph.principal_artificial_stress(*s, rho, b)
        want = ph.artificial_stress(*s, rho, b, b)
        # equal up to round-off (the two-positive branch forms sigma - l0 v0 v0^T)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-14 * np.abs(want).max() + 1e-300)


@pytest.mark.parametrize("signs", [(1, 1, 1), (1, -1, -1), (1, 1, -1), (-1, -1, -1)])
def test_principal_artificial_stress_is_rotation_invariant(signs):
    rng = np.random.default_rng(sum(signs) + 7)
    rho, b = 990.0, 0.5
    for _ in range(20):
        lam = np.array(signs) * rng.uniform(0.5, 3.0, 3) * 100.0
        q0, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        sigma = q0 @ np.diag(lam) @ q0.T
        # the closed form: R = -b sigma_+ / rho^2
        want = -b / rho ** 2 * (q0 @ np.diag(np.maximum(lam, 0.0)) @ q0.T)
        got = _matrix(ph.principal_artificial_stress(*_six(sigma), rho, b))
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max() + 1e-300)
        # R(Q sigma Q^T) = Q R(sigma) Q^T, a reflection included
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        q[:, 0] *= -1.0
        rot = _matrix(ph.principal_artificial_stress(*_six(q @ sigma @ q.T), rho, b))
        np.testing.assert_allclose(rot, q @ got @ q.T, rtol=0,
                                   atol=1e-12 * np.abs(got).max() + 1e-300)


def _mean_sideways(frame, steps=10):
    """mean dv_x, mean dv_y and mean |dv_x| (m/s^2) of the lattice drop in contact after ``steps``."""
    sim = Simulation(load_case("drop-oldroyd-b", DROP + [
        "numerics.packing=lattice", "numerics.shifting=0",
        f"numerics.artificial_stress_frame={frame}"]))
    for _ in range(steps):
        sim.step()
    dv = sim.dv
    return dv[:, 0].mean(), dv[:, 1].mean(), np.abs(dv[:, 0]).mean()


def test_principal_axes_keep_a_mirror_symmetric_drop_on_its_axis():
    # the lattice drop is mirror symmetric in x and y: its net sideways force must vanish. Eq. 14
    # component by component acts on sigma_xy only where it is positive, which a reflection does
    # not preserve (measured 1e-6 of mean |dv_x|); in principal axes it is round-off (< 1e-14)
    ax, ay, scale = _mean_sideways("principal")
    assert abs(ax) < 1e-12 * scale and abs(ay) < 1e-12 * scale
    ax, ay, scale = _mean_sideways("components")
    assert abs(ax) > 1e-7 * scale and abs(ay) > 1e-7 * scale


# -- particle shifting ------------------------------------------------------------------------

DX = 1e-3
H = 1.5 * DX


def _cloud(jitter, n_side=10, seed=3):
    rng = np.random.default_rng(seed)
    g = np.arange(n_side, dtype=np.float64)
    I, J, K = np.meshgrid(g, g, g, indexing="ij")
    x = np.stack([I.ravel(), J.ravel(), K.ravel()], axis=1) * DX
    x += rng.uniform(-jitter, jitter, x.shape) * DX
    n = x.shape[0]
    start, nbr = build_neighbour_list(x, np.full(n, FLUID, np.int8), n, n, 2.2 * H, 2.2 * H,
                                      np.zeros(3), np.zeros(3))
    return x, start, nbr


def _shift(x, start, nbr, rho, tau, D=0.2 * H * H, correct=True):
    n = x.shape[0]
    a = dict(x=x, rho=rho, tau=tau, start=start, nbr=nbr, mass=1000.0 * DX ** 3, h=H,
             w_dx=ph.kernel_w(DX, H))
    st, rt, mat, ker, opt, geo, wl, nl = tuples_of(a)
    shift = typed_tuple(Shift, np.float64, D=D, dx=DX, correct=correct)
    dr, dphi = np.zeros((n, 3)), np.zeros((n, 7))
    cpu.shift_pass(n, nl, st, geo, ker, mat, opt, None, shift, st.tau, dr, dphi, False)
    return dr


def _interior(x, n_side=10):
    lo, hi = 3 * DX, (n_side - 4) * DX
    return ((x > lo) & (x < hi)).all(axis=1)


def test_shifting_leaves_a_lattice_and_moves_the_fields_with_the_particles():
    # a perfect lattice: no shift in its interior (grad C = 0 in a full support)
    x, start, nbr = _cloud(0.0)
    n = x.shape[0]
    dr = _shift(x, start, nbr, np.full(n, 1000.0), np.zeros((n, 6)))
    inner = _interior(x)
    assert np.abs(dr[inner]).max() < 1e-12 * DX
    assert np.abs(dr).max() > 1e-4 * DX               # the cloud's faces do move (the test can fail)
    assert np.abs(dr).max() <= 0.1 * DX * (1 + 1e-12)
    # a jittered lattice with linear rho and tau: the corrected fields are the fields at the new
    # positions (the first-order Taylor term is exact for a linear field, up to the raw SPH
    # gradient's error), and the shift orders the interior (the spread of grad C falls)
    x, start, nbr = _cloud(0.15)
    x0 = x.copy()
    grad = np.array([2.0e3, -1.0e3, 0.5e3])                   # kg/m^3 per m
    rho = 1000.0 + x @ grad
    tau = np.outer(x @ grad, np.arange(1.0, 7.0))
    dr = _shift(x, start, nbr, rho, tau)
    inner = _interior(x0)
    moved = np.linalg.norm(dr[inner], axis=1)
    assert moved.mean() > 1e-3 * DX
    np.testing.assert_allclose(x, x0 + dr, rtol=0, atol=1e-18)
    want = 1000.0 + x[inner] @ grad
    change = np.abs(dr[inner] @ grad).max()
    assert np.abs(rho[inner] - want).max() < 0.1 * change
    assert np.abs(tau[inner, 5] - 6.0 * (x[inner] @ grad)).max() < 0.6 * change


def _conformation_min(tau, mat):
    c = rows.conformation(*tau, mat)
    return ph.sym3_eigenvalues(*c)[0]


def test_shift_correction_keeps_the_conformation_positive_definite():
    # direct integration: the linear correction tau += dr . grad tau is refused where it would
    # take c's smallest eigenvalue below half of its value (rows.shift_tau_guarded); with
    # log-conformation psi = log c is corrected instead, and c = exp(psi) stays positive definite
    mat = typed_tuple(Material, np.float64, rho0=1000.0, c=12.5, eta_s=0.4, eta_p=3.6,
                      lambda1=0.02, epsilon=0.0, model=0, alpha=0.0, l2=0.0, xi=0.0)
    tau = np.array([[50.0, 10.0, 20.0, 30.0, 0.0, 0.0]])
    before = _conformation_min(tau[0], mat)
    assert before > 0.0
    small = np.zeros((1, 7))
    small[0, 1:] = [1.0, -1.0, 0.5, 0.2, 0.0, 0.0]
    t = tau.copy()
    rows.shift_tau_guarded(0, t, small, mat)
    np.testing.assert_array_equal(t, tau + small[:, 1:])          # a small correction: applied
    big = np.zeros((1, 7))
    big[0, 1:] = [-300.0, 0.0, 0.0, 80.0, 0.0, 0.0]                # c would lose definiteness
    assert _conformation_min(tau[0] + big[0, 1:], mat) < 0.0
    t = tau.copy()
    rows.shift_tau_guarded(0, t, big, mat)
    np.testing.assert_array_equal(t, tau)                         # refused: tau as it was
    # log-conformation: psi = log c (tr psi = log det c), and a large correction of psi keeps
    # c = exp(psi) positive definite
    st, _, _, _, opt, *_ = tuples_of(dict(x=np.zeros((1, 3)), tau=tau.copy(), h=H, mass=1.0,
                                          start=np.zeros(2, np.int64), nbr=np.zeros(0, np.int32),
                                          log_conformation=True))
    field = np.zeros((1, 6))
    rows.shift_field_row(0, st, mat, field)
    c = rows.conformation(*tau[0], mat)
    cm = np.array([[c[0], c[3], c[4]], [c[3], c[1], c[5]], [c[4], c[5], c[2]]])
    assert field[0, :3].sum() == pytest.approx(np.log(np.linalg.det(cm)), rel=1e-12)
    shift = typed_tuple(Shift, np.float64, D=0.0, dx=DX, correct=True)
    dphi = np.array([[0.0, -3.0, 0.0, 0.0, 2.0, 0.0, 0.0]])
    rows.apply_shift_row(0, st, mat, opt, shift, field, np.zeros((1, 3)), dphi)
    assert _conformation_min(st.tau[0], mat) > 0.0
    assert np.abs(st.tau[0] - tau[0]).max() > 1.0                 # it did change tau


def test_shifting_run_conserves_mass_and_particles():
    case = load_case("drop-oldroyd-b", DROP)
    assert case.numerics.shifting == 2.0 and case.numerics.shifting_correct
    sim = Simulation(case)
    m0 = sim.diagnostics()["mass"]
    for _ in range(5):
        sim.step()
    d = sim.diagnostics()
    assert d["mass"] == m0 == sim.n_fluid * sim.mass
    assert d["n_nonfinite"] == 0
    assert np.abs(sim.dr).max() > 1e-6 * case.numerics.dx      # the shift did act


# -- where the remedies apply (vesph.case) ------------------------------------------------------

def _channel(**numerics):
    from vesph.validation import poiseuille as P

    return P.channel_case("oldroyd-b", 10, 0.01, numerics)


def test_the_scheme_applies_the_remedies_to_the_drop_only():
    n = load_case("drop-oldroyd-b", DROP).numerics
    assert (n.packing, n.artificial_stress_frame, n.shifting) == ("shells", "principal", 2.0)
    n = load_case("drop-oldroyd-b", DROP + ["numerics.scheme=paper"]).numerics
    assert (n.packing, n.artificial_stress_frame, n.shifting) == ("lattice", "components", 0.0)
    n = load_case("drop-oldroyd-b", DROP + ["numerics.scheme=paper",
                                            "numerics.shifting=1.5"]).numerics
    assert n.shifting == 1.5                           # an explicit value wins
    n = _channel().numerics
    assert (n.packing, n.artificial_stress_frame, n.shifting) == ("lattice", "components", 0.0)
    assert _channel(artificial_stress_frame="principal").numerics.artificial_stress_frame == "principal"
    n = _channel(artificial_stress_components="normal").numerics
    assert n.artificial_stress_frame == "components"
    assert _channel(shifting=2.0, shifting_speed=1e-3).numerics.shifting == 2.0


def test_the_scheme_gives_a_channel_the_confined_flow_numerics():
    # no free surface: the Laplacian solvent, no artificial viscosity, eq. 14 on the normal
    # components (vesph.case.CONFINED_FLOW, docs/validation.md case 3); not the drop, not the
    # paper's scheme, and a key the case gives wins
    from vesph.case import CONFINED_FLOW

    n = _channel().numerics
    assert {k: getattr(n, k) for k in CONFINED_FLOW} == CONFINED_FLOW
    n = load_case("drop-oldroyd-b", DROP).numerics
    assert (n.solvent_viscosity, n.artificial_viscosity, n.artificial_stress_components) == \
        ("stress", 0.2, "all")
    n = _channel(scheme="paper").numerics
    assert (n.solvent_viscosity, n.artificial_viscosity, n.artificial_stress_components) == \
        ("stress", 0.0, "all")
    n = _channel(artificial_viscosity=0.2, solvent_viscosity="stress").numerics
    assert (n.solvent_viscosity, n.artificial_viscosity, n.artificial_stress_components) == \
        ("stress", 0.2, "normal")


def test_a_resolved_channel_case_without_the_solvent_key_resumes_in_stress_form(tmp_path):
    from vesph.case import case_to_toml

    text = case_to_toml(_channel())
    old = "\n".join(line for line in text.splitlines()
                    if line.split("=")[0].strip() != "solvent_viscosity") + "\n"
    path = tmp_path / "case.toml"
    path.write_text(old)
    n = load_case(path).numerics
    assert n.solvent_viscosity == "stress" and n.artificial_viscosity == 0.0   # as it ran


@pytest.mark.parametrize("numerics, words", [
    ({"packing": "shells"}, ("packing", "shells", "lattice")),
    ({"shifting": 2.0}, ("shifting_speed", "m/s")),
    ({"artificial_stress_components": "normal", "artificial_stress_frame": "principal"},
     ("artificial_stress_frame", "components")),
])
def test_remedies_where_they_do_not_apply_are_one_line_errors(numerics, words):
    from vesph.case import CaseError

    with pytest.raises(CaseError) as err:
        _channel(**numerics)
    text = str(err.value)
    assert all(w in text for w in words), text


def test_a_resolved_case_of_before_the_remedies_resumes_as_it_ran(tmp_path):
    # a run folder's case.toml written before these keys existed: every [numerics] key of then
    # and none of the new ones; it ran the lattice, components, no shifting
    from vesph.case import case_to_toml

    text = case_to_toml(load_case("drop-oldroyd-b", DROP))
    new = ("packing", "artificial_stress_frame", "shifting", "shifting_speed", "shifting_correct",
           "density_diffusion_hydrostatic", "wall_hydrostatic", "wall_no_slip_gradient",
           "stress_formulation")
    old = "\n".join(line for line in text.splitlines()
                    if not line.split("=")[0].strip() in new) + "\n"
    path = tmp_path / "case.toml"
    path.write_text(old)
    n = load_case(path).numerics
    assert (n.packing, n.artificial_stress_frame, n.shifting) == ("lattice", "components", 0.0)
    assert not (n.wall_hydrostatic or n.density_diffusion_hydrostatic or n.wall_no_slip_gradient)
    path.write_text(text)                               # a resolved case of now: as it says
    n = load_case(path).numerics
    assert (n.packing, n.artificial_stress_frame, n.shifting) == ("shells", "principal", 2.0)
