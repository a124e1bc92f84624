"""numerics.wall_velocity = "mirror" and numerics.wall_polymer_stress = "constitutive": the
improved wall made consistent in shear (docs/walls.md), checked on the channel of validation
case 3 with the steady Poiseuille state imposed, where every rate is known."""

import numpy as np
import pytest

from vesph.case import CaseError, case_from_dict
from vesph.checkpoint import read_checkpoint, write_checkpoint
from vesph.neighbours import build_point_list
from vesph.simulation import Simulation
from vesph.validation import poiseuille as P

CONSISTENT = {"wall_velocity": "mirror", "wall_polymer_stress": "constitutive"}
PAPER_WALL = {"wall_velocity": "zero", "wall_polymer_stress": "shepard"}


def _steady(model, numerics, n=10):
    """A Simulation of the channel (H/dx = n, b = 0, alpha = 0) holding the steady Poiseuille
    state (u, and for Oldroyd-B tau_xz = eta_p u', tau_xx = 2 lambda1 eta_p u'^2), its rates
    evaluated; returns (sim, dv_x / g averaged per fluid layer 1.., exact du/dz at z = 0)."""
    num = {"artificial_viscosity": 0.0, "artificial_stress_b": 0.0, "solvent_viscosity": "stress",
           "h_factor": 1.5, "dt": 0.1 * 1.5 * P.H / n / P.SOUND_SPEED, **numerics}
    sim = Simulation(P.channel_case(model, n, 0.01, num))
    par, nu0 = P.parameters(model), P.ETA0 / P.RHO
    nf, nr = sim.n_fluid, sim.n_rows

    def rate(z):
        return P.G * (P.H - 2.0 * z) / (2.0 * nu0)

    z = sim.x[:nf, 2]
    sim.v[:nf, 0] = P.steady_velocity(z, P.H, P.G, nu0)
    for rows, zz in ((slice(0, nf), z), (slice(nf, nr), sim.x[nf:nr, 2])):
        tau = sim.tau if rows.start == 0 or not sim.wall_tau else None
        if tau is None:                       # the wall-on tau is state of its own
            tau, rows = sim.tau_wall, slice(None)
        tau[rows, 4] = par["eta_p"] * rate(zz)
        tau[rows, 0] = 2.0 * par["lambda1"] * par["eta_p"] * rate(zz) ** 2
    sim.compute_rates()
    layer = np.rint(z / sim.case.numerics.dx).astype(int)
    per_layer = np.array([sim.dv[layer == k, 0].mean() for k in range(1, n)]) / P.G
    return sim, per_layer, rate(0.0)


@pytest.mark.parametrize("model", ["newtonian", "oldroyd-b"])
def test_steady_channel_is_nearly_steady_with_the_consistent_wall(model):
    # Measured at H/dx = 10 (dv_x / g of fluid layers 1, 2; 0 = steady):
    #   paper's wall (v = 0, Shepard tau):  Newtonian +1.253, +0.392;  Oldroyd-B +0.605, +0.116
    #   mirror velocity:                    Newtonian +0.179, +0.001;  Oldroyd-B +0.497, +0.077
    #   mirror + constitutive wall tau:                                Oldroyd-B +0.087, -0.009
    # the bulk layers carry -0.010 either way (the SPH stress divergence at this dx).
    _, old, _ = _steady(model, PAPER_WALL)
    sim, new, exact = _steady(model, CONSISTENT)
    assert old[0] > 0.5 and old[-1] > 0.5                 # the slip that case 3 measured
    bound = 0.25 if model == "newtonian" else 0.15
    assert abs(new[0]) < bound and abs(new[-1]) < bound   # the first layer of each wall
    assert np.abs(new[1:-1]).max() < 0.03
    # the wall-on velocity gradient: 0.44 of the exact du/dz with v = 0 on the wall-out
    # particles (half a kernel), 0.95 with their mirror velocity (the corrected full support)
    bottom = np.arange(sim.n_fluid, sim.n_rows)[sim.x[sim.n_fluid:sim.n_rows, 2] < 0.5 * P.H]
    assert 0.9 < sim.L[bottom, 2].mean() / exact < 1.05
    # wall-out particles move against the fluid at their mirror point: u(z) = -u(-z), to within
    # the Shepard average's one-sided bias: measured u_out / -u(-z) = 1.30 / 1.06 / 0.97 at
    # depth dx / 2 dx / 3 dx (the mirror point one dx inside has no fluid below it)
    out = np.arange(sim.n_rows, sim.x.shape[0])
    low = out[sim.x[out, 2] < 0.0]
    nu0 = P.ETA0 / P.RHO
    ratio = sim.v[low, 0] / -P.steady_velocity(-sim.x[low, 2], P.H, P.G, nu0)
    assert 0.9 < ratio.min() and ratio.max() < 1.35


def test_mirror_velocity_of_a_uniform_flow_is_its_image():
    # a uniform fluid velocity: the Shepard average at a point with fluid around it is exact,
    # so each wall-out particle gets -U (no slip: the velocity is zero halfway, on the wall)
    sim = Simulation(P.channel_case("newtonian", 10, 0.01, {"wall_velocity": "mirror"}))
    U = np.array([2e-4, -1e-4, 3e-5])
    sim.v[: sim.n_fluid] = U
    sim.compute_rates()
    np.testing.assert_allclose(sim.v[sim.n_rows:], np.broadcast_to(-U, (sim.x.shape[0] - sim.n_rows, 3)),
                               rtol=1e-12, atol=0.0)
    assert np.all(sim.v[sim.n_fluid:sim.n_rows] == 0.0)   # the wall-on particles stay at rest


def test_periodic_point_list_finds_the_nearest_images():
    rng = np.random.default_rng(3)
    period = np.array([1.0, 0.8, 0.0])
    origin = np.array([0.0, 0.0, 0.0])
    x = np.column_stack([rng.random(400), 0.8 * rng.random(400), 0.5 * rng.random(400)])
    points = np.column_stack([rng.random(60), 0.8 * rng.random(60), 0.5 * rng.random(60)])
    radius = 0.15
    start, nbr = build_point_list(points, x, np.arange(400, dtype=np.int64), radius, origin, period)
    for k in range(60):
        d = points[k] - x
        d[:, :2] -= period[:2] * np.floor(d[:, :2] / period[:2] + 0.5)
        want = np.flatnonzero((d ** 2).sum(axis=1) < radius ** 2)
        assert sorted(nbr[start[k]:start[k + 1]].tolist()) == want.tolist()
    # not periodic: only the particles in the box itself
    start0, nbr0 = build_point_list(points, x, np.arange(400, dtype=np.int64), radius, origin,
                                    np.zeros(3))
    assert start0[-1] < start[-1]


def test_consistent_wall_channel_checkpoint_resumes_bitwise(tmp_path):
    case = P.channel_case("oldroyd-b", 10, 0.01, {"artificial_stress_b": 0.0, **CONSISTENT})
    a = Simulation(case)
    for _ in range(30):
        a.step()
    from vesph.case import case_to_toml

    write_checkpoint(tmp_path / "c.h5", a.checkpoint_state(), case_to_toml(case))
    ck = read_checkpoint(tmp_path / "c.h5")
    assert ck.arrays["tau_wall"].shape == (a.n_rows - a.n_fluid, 6)
    assert np.abs(ck.arrays["tau_wall"]).max() > 0.0     # the wall stress did build up
    b = Simulation(case)
    b.restore_state(ck.state())
    for _ in range(30):
        a.step()
        b.step()
    for name in ("x", "v", "rho", "tau", "tau_wall", "L"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


@pytest.mark.parametrize("numerics, wall, words", [
    ({"wall_velocity": "mirror"}, {"boundary": "fang2006"}, "wall_velocity = 'mirror'"),
    ({"half_pairs": "momentum", "device": "cuda"}, {}, "not supported by device = 'cuda'"),
    ({"wall_polymer_stress": "constitutive", "wall_viscous": "zero"}, {}, "wall_viscous = 'wall-gradient'"),
    ({"wall_velocity": "zero"}, {}, "together or not at all"),
    ({"wall_polymer_stress": "shepard"}, {}, "together or not at all"),
])
def test_consistent_wall_options_refuse_what_they_cannot_do(numerics, wall, words):
    data = {"fluid": {"model": "oldroyd-b"}, "numerics": {"dx": 1e-3, **numerics}, "wall": wall}
    with pytest.raises(CaseError) as err:
        case_from_dict(data, origin="test")
    assert words in str(err.value)


def test_no_slip_gradient_keeps_only_the_tangential_velocity_derivative_along_the_normal():
    from vesph.physics import no_slip_gradient

    rng = np.random.default_rng(5)
    L = rng.normal(size=(3, 3))
    for n in (np.array([0.0, 0.0, 1.0]), rng.normal(size=3)):
        n = n / np.linalg.norm(n)
        Lw = np.array(no_slip_gradient(*L.ravel(), *n)).reshape(3, 3)
        t = np.cross(n, rng.normal(size=3))              # a direction along the wall
        assert np.allclose(Lw @ t, 0.0, atol=1e-14)      # no derivative along the wall
        assert abs(n @ Lw @ n) < 1e-14                   # d(v.n)/dn = 0: impermeable
        g = L @ n
        assert np.allclose(Lw @ n, g - (n @ g) * n, atol=1e-14)   # the shear rate is kept
    # the plane wall z = 0: only L_xz and L_yz survive
    Lw = np.array(no_slip_gradient(*L.ravel(), 0.0, 0.0, 1.0)).reshape(3, 3)
    want = np.zeros((3, 3))
    want[0, 2], want[1, 2] = L[0, 2], L[1, 2]
    assert np.array_equal(Lw, want)


def test_wall_velocity_continuity_takes_the_walls_own_velocity():
    """numerics.wall_velocity_continuity = "wall" (Adami, Hu & Adams 2012): a wall neighbour moving
    with its mirror velocity enters continuity with v = 0, while the velocity gradient keeps it."""
    from vesph import rows
    from vesph.params import tuples_of
    from vesph.physics import continuity_pair, kernel_gradient

    x = np.array([[0.0, 0.0, 1.0e-3], [0.0, 0.0, 0.0]])
    v = np.array([[0.1, 0.0, -1.0], [0.3, 0.0, 0.5]])          # j: a wall-out particle's image
    common = dict(x=x, v=v, rho=np.full(2, 1000.0), h=1.5e-3, mass=1e-6,
                  start=np.array([0, 1, 1]), nbr=np.array([1], np.int32), n_fluid=1, n_rows=2,
                  correct=False)
    out = {}
    for own in (False, True):
        values = dict(common, v=v.copy(), wall_own_velocity=own)
        st, rt, mat, ker, opt, geo, wl, nl = tuples_of(values)
        rows.fluid_gradient_row(0, 1, nl, st, rt, geo, ker, mat, opt)
        out[own] = (rt.drho[0], st.L[0].copy())
    g = kernel_gradient(0.0, 0.0, 1.0e-3, 1.0e-3, 1.5e-3)
    assert out[True][0] == pytest.approx(continuity_pair(1e-6, 0.1, 0.0, -1.0, *g), rel=1e-14)
    assert out[False][0] == pytest.approx(continuity_pair(1e-6, -0.2, 0.0, -1.5, *g), rel=1e-14)
    np.testing.assert_array_equal(out[True][1], out[False][1])   # L: the mirror velocity
