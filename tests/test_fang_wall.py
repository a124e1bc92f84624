"""Tests of the fang2006 wall (wall.boundary = "fang2006", docs/walls.md): mirror points, the
Shepard interpolation at them, the no-slip wall velocity, a short drop run, and the improved wall
left as it was."""

import numba
import numpy as np
import pytest

from vesph.backends import cpu
from vesph.params import Neighbours, tuples_of
from vesph.wall_setup import mirror_points
from vesph.case import load_case
from vesph.neighbours import build_point_list
from vesph.simulation import Simulation

DX = 1e-3
H = 1.5 * DX
RHO0 = 1000.0
MASS = RHO0 * DX ** 3
ONE_THREAD = "numerics.threads=1"
CONTACT = ["numerics.dx=2e-3", "drop.center=[0,0,0.014]", "drop.velocity=[0,0,-1.26]", ONE_THREAD]


@pytest.fixture(scope="module", autouse=True)
def _restore_numba_threads():
    n = numba.get_num_threads()
    yield
    numba.set_num_threads(n)


def test_mirror_points_reflect_every_wall_particle():
    sim = Simulation(load_case("drop-newtonian", CONTACT + ["wall.boundary=fang2006"]))
    lay = sim.layout
    nf, dx = sim.n_fluid, sim.case.numerics.dx
    assert sim.wl.fang_mirror.shape == (lay.n_wall_on + lay.n_wall_out, 3)
    wall = sim.x[nf:]
    # same x, y (exactly: the reflection does not touch them)
    assert np.array_equal(sim.wl.fang_mirror[:, :2], wall[:, :2])
    on = slice(0, lay.n_wall_on)
    out = slice(lay.n_wall_on, None)
    assert (sim.wl.fang_mirror[on, 2] == dx).all()                       # wall-on: one dx inside
    assert np.array_equal(sim.wl.fang_mirror[out, 2], -wall[out, 2])     # wall-out: reflection in z = 0
    # the layers -dx, -2dx, -3dx map to +dx, +2dx, +3dx, one wall-on count each
    levels, counts = np.unique(np.round(sim.wl.fang_mirror[out, 2] / dx).astype(int), return_counts=True)
    assert levels.tolist() == [1, 2, 3] and (counts == lay.n_wall_on).all()


def _block_and_wall(z_wall, n_side=9, n_up=9):
    """A fluid lattice x, y in [-4dx, 4dx], z in [dx, n_up dx] and one wall particle at (0, 0, z_wall)."""
    g = np.arange(n_side) - n_side // 2
    I, J, K = np.meshgrid(g, g, np.arange(1, n_up + 1), indexing="ij")
    xf = np.stack([I.ravel(), J.ravel(), K.ravel()], axis=1) * DX
    x = np.concatenate([xf, [[0.0, 0.0, z_wall]]])
    return x, xf.shape[0]


def _interpolate(x, nf, p, tau, v, wall_gradient=False):
    """fang_wall_pass for the single wall particle nf; returns its p, tau, v, L."""
    points = np.empty((1, 3))
    mirror_points(x, nf, DX, points)
    start, nbr = build_point_list(points, x, np.arange(nf, dtype=np.int64), 2.0 * H, np.zeros(3),
                                  np.zeros(3))
    rho = np.full(x.shape[0], RHO0)
    L = np.zeros((x.shape[0], 9))
    st, _, mat, ker, opt, geo, wl, _ = tuples_of(dict(
        x=x, v=v, rho=rho, p=p, tau=tau, L=L, start=None, nbr=None, h=H, mass=MASS, rho0=RHO0,
        c=12.5, n_fluid=nf, n_rows=nf, fang_mirror=points, fang_rho_static=np.zeros(1),
        wall_compression=False, wall_gradient=wall_gradient, correct=True))
    cpu.fang_wall_pass(nf, Neighbours(start, nbr), st, geo, wl, ker, mat, opt)
    return p[nf], tau[nf], v[nf], L[nf], points[0]


def test_shepard_at_mirror_point_reproduces_constant_and_linear_fields():
    # wall-out particle at z = -3dx: mirror (0, 0, 3dx); its support (r < 2h = 3dx) reaches
    # z > 0 only, and the block holds z = dx .. 9dx: a full, symmetric support (no free surface)
    x, nf = _block_and_wall(-3 * DX)
    lin = lambda X: 2.0 + 300.0 * X[:, 0] - 500.0 * X[:, 1] + 700.0 * X[:, 2]   # noqa: E731
    p = np.zeros(nf + 1)
    p[:nf] = lin(x[:nf])
    tau = np.zeros((nf + 1, 6))
    tau[:nf, 0] = 5.0                     # constant
    tau[:nf, 3] = -lin(x[:nf])            # linear
    v = np.zeros((nf + 1, 3))
    v[:nf] = [0.1, -0.2, -1.0]            # constant velocity
    pw, tw, vw, _, m = _interpolate(x, nf, p, tau, v)
    assert m.tolist() == [0.0, 0.0, 3 * DX]
    want = lin(m[None, :])[0]             # 2 + 700 * 3e-3 = 4.1
    assert pw == pytest.approx(want, rel=1e-12)
    assert tw[0] == pytest.approx(5.0, rel=1e-13)
    assert tw[3] == pytest.approx(-want, rel=1e-12)
    assert tw[[1, 2, 4, 5]].tolist() == [0.0] * 4
    # the wall particle moves with minus the interpolated velocity (no slip on z = 0)
    assert vw == pytest.approx([-0.1, 0.2, 1.0], rel=1e-13)


def test_wall_on_mirror_point_constant_exact_linear_z_biased():
    # wall-on particle at z = 0: mirror (0, 0, dx); below it no fluid, so Shepard (zeroth order)
    # reproduces constants and fields linear in x, y (symmetric support) but not in z: it returns
    # the field at the Shepard centroid of the support, above dx
    x, nf = _block_and_wall(0.0)
    p = np.zeros(nf + 1)
    p[:nf] = 7.0 + 300.0 * x[:nf, 0] - 500.0 * x[:nf, 1]
    tau = np.zeros((nf + 1, 6))
    tau[:nf, 2] = 1000.0 * x[:nf, 2]
    v = np.zeros((nf + 1, 3))
    v[:nf, 0] = 0.5
    pw, tw, vw, _, m = _interpolate(x, nf, p, tau, v)
    assert m.tolist() == [0.0, 0.0, DX]
    assert pw == pytest.approx(7.0, rel=1e-12)
    assert vw == pytest.approx([-0.5, 0.0, 0.0], abs=1e-15)
    assert tw[2] > 1000.0 * DX * 1.2       # biased upward (measured 1.62 dx), not dx


def test_wall_velocity_gradient_is_the_mirror_image():
    # v = (a z, 0, 0): shear, L_xz = a at the mirror point; the image v_w = -v(x, y, -z) has the
    # same L_xz (dv_x/dz keeps its sign), so the wall carries the fluid's shear rate
    x, nf = _block_and_wall(-3 * DX)
    v = np.zeros((nf + 1, 3))
    v[:nf, 0] = 40.0 * x[:nf, 2]
    _, _, vw, L, _ = _interpolate(x, nf, np.zeros(nf + 1), np.zeros((nf + 1, 6)), v,
                                  wall_gradient=True)
    assert vw[0] == pytest.approx(-40.0 * 3 * DX, rel=1e-12)
    assert L[2] == pytest.approx(40.0, rel=1e-10)           # L_xz
    assert np.abs(np.delete(L, 2)).max() < 1e-9


def test_fang_drop_run_stays_above_wall_and_conserves_mass():
    sim = Simulation(load_case("drop-oldroyd-b", CONTACT + ["wall.boundary=fang2006"]))
    nf = sim.n_fluid
    x_wall = sim.x[nf:].copy()
    d0 = sim.diagnostics()
    mass0 = d0["mass"]
    for _ in range(300):
        sim.step()
    d = sim.diagnostics()
    assert d["n_below_wall"] == 0 and d["n_nonfinite"] == 0
    assert (sim.x[:nf, 2] > 0.0).all()
    assert d["mass"] == mass0 == nf * sim.mass            # exactly: fixed particle masses
    assert np.array_equal(sim.x[nf:], x_wall)              # wall particles never move
    # the wall under the drop moves (no-slip image), the wall far from it does not
    speed = np.linalg.norm(sim.v[nf:], axis=1)
    far = np.hypot(x_wall[:, 0], x_wall[:, 1]) > 0.02
    assert speed.max() > 0.1 and (speed[far] == 0.0).all()
    # it began to spread (measured 1.007 times its start, D - dx in shells, D on the lattice)
    assert d["width_r"] > 1.004 * d0["width_r"]


def test_improved_wall_unchanged_by_fang_code():
    # regression values of this 150-step run measured before the fang2006 wall was added
    # (commit c942cbf); they agreed bitwise (np.array_equal of x, v, rho, p, tau, L) after it.
    # rel 1e-12 leaves room for another CPU's round-off only. The paper's improved wall (the
    # default scheme takes the consistent wall since, tests/test_reference_states.py holds both;
    # and the drop's isotropy remedies and the wall-audit terms of issue 13, held at the values of
    # then: lattice, components, no shift, no hydrostatic terms, the full wall-on L)
    case = load_case("drop-oldroyd-b", CONTACT + ["numerics.wall_velocity=zero",
                                                  "numerics.wall_polymer_stress=shepard",
                                                  "numerics.packing=lattice", "numerics.shifting=0",
                                                  "numerics.artificial_stress_frame=components",
                                                  "numerics.wall_hydrostatic=false",
                                                  "numerics.density_diffusion_hydrostatic=false",
                                                  "numerics.wall_no_slip_gradient=false"])
    sim = Simulation(case)
    for _ in range(150):
        sim.step()
    assert np.abs(sim.x).sum() == pytest.approx(140.6093143585125, rel=1e-12)
    assert np.abs(sim.v).sum() == pytest.approx(661.4821699286579, rel=1e-12)
    assert np.abs(sim.p).sum() == pytest.approx(952748.5000325113, rel=1e-12)
    assert np.abs(sim.tau).sum() == pytest.approx(8330.968059715644, rel=1e-12)
    assert (sim.v[sim.n_fluid:] == 0.0).all()


def test_fang_run_resumes_bit_for_bit():
    # the wall's v, p, tau, L and the mirror lists are re-derived from the fluid state alone
    over = CONTACT + ["wall.boundary=fang2006"]
    straight = Simulation(load_case("drop-oldroyd-b", over))
    for _ in range(60):
        straight.step()
    first = Simulation(load_case("drop-oldroyd-b", over))
    for _ in range(30):
        first.step()
    resumed = Simulation(load_case("drop-oldroyd-b", over))
    resumed.restore_state(first.checkpoint_state())
    for _ in range(30):
        resumed.step()
    for name in ("x", "v", "rho", "p", "tau", "L"):
        assert np.array_equal(getattr(straight, name), getattr(resumed, name)), name
