"""Tests of the engine: the CPU passes (vesph.backends.cpu), the Simulation step and a short run (vesph.run).

Sizes are kept small (a 512-particle cloud, a dx = 2 mm drop of 515 particles) so that the whole
file runs in seconds once numba's cache is warm.
"""

import json
import xml.etree.ElementTree as ET

import numba
import numpy as np
import pytest

import vesph
from vesph.backends import cpu
from vesph.params import tuples_of
from vesph import physics as ph
from vesph.case import load_case
from vesph.geometry import FLUID
from vesph.neighbours import build_neighbour_list
from vesph.simulation import Simulation


# --------------------------------------------------------------------------------------------
# Pairwise momentum conservation of the interior force (eq. 15)
# --------------------------------------------------------------------------------------------

DX = 1e-3
H = 1.5 * DX
RHO0 = 1000.0
C = 12.5


def _cloud(seed=3, n_side=8):
    """A jittered cubic lattice of fluid particles with random v, rho near rho0 and random tau."""
    rng = np.random.default_rng(seed)
    g = np.arange(n_side, dtype=np.float64)
    I, J, K = np.meshgrid(g, g, g, indexing="ij")
    x = np.stack([I.ravel(), J.ravel(), K.ravel()], axis=1) * DX
    x += rng.uniform(-0.2, 0.2, x.shape) * DX
    n = x.shape[0]
    return {
        "x": x,
        "v": rng.normal(0.0, 0.5, (n, 3)),
        "rho": RHO0 + rng.uniform(-5.0, 5.0, n),
        "tau": rng.normal(0.0, 50.0, (n, 6)),
        "kind": np.full(n, FLUID, np.int8),
    }


def _rates(cloud, b=0.5, gravity=(0.0, 0.0, 0.0)):
    """All fluid rates of the cloud through the CPU passes; returns the dict of arrays."""
    x, kind = cloud["x"], cloud["kind"]
    n = x.shape[0]
    no_box = np.zeros(3)                          # not periodic
    start, nbr = build_neighbour_list(x, kind, n, n, 2.0 * H, 2.0 * H, no_box, no_box)
    w_dx = ph.kernel_w(DX, H)
    a = dict(cloud)
    a.update(
        n=n, n_fluid=n, n_rows=n, start=start, nbr=nbr, period=no_box, mass=RHO0 * DX ** 3, h=H, c=C,
        rho0=RHO0, p=np.zeros(n), L=np.zeros((n, 9)), drho=np.zeros(n),
        s=np.zeros((n, 6)), R=np.zeros((n, 6)), has_tension=np.zeros(n, np.bool_),
        dv=np.zeros((n, 3)), dtau=np.zeros((n, 6)),
        # numerics: no density diffusion; the wall options are irrelevant without wall rows
        delta=0.0, wall_gradient=False, wall_compression=False, rho_wall_static=np.zeros(n),
        wstart=np.zeros(1, np.int64), wnbr=np.empty(0, np.int32), shepard_tau=True,
        correct=True,    # the corrected eq. 11 (momentum conservation below holds with any L)
        clip_negative=False, wall_tension=True,
        alpha=0.1,       # artificial viscosity on: its pair term is antisymmetric too
        eta_s=0.4, b=b, b_shear=b, w_dx=w_dx, n_exp=ph.kernel_w(0.0, H) / w_dx, use_art=b > 0.0,
        gravity=np.asarray(gravity, dtype=np.float64), polymer=True, eta_p=3.6, lambda1=0.02,
        epsilon=0.25,
    )
    st, rt, mat, ker, opt, geo, wl, nl = tuples_of(a)
    cpu.pressure_pass(n, st, mat, opt)
    cpu.gradient_pass(n, n, nl, st, rt, geo, wl, ker, mat, opt)
    cpu.stress_pass(n, st, mat, opt)
    cpu.momentum_pass(n, nl, st, rt, geo, ker, mat, opt)
    return a


def test_interior_force_conserves_momentum():
    a = _rates(_cloud())
    n = a["n"]
    # the cloud is a real test: ~70 neighbours per particle, artificial stress active on most
    # particles but not all (both branches of the f_ij^n term are taken)
    assert np.diff(a["start"]).mean() > 40
    assert 0 < a["has_tension"].sum() < n
    assert np.abs(a["R"]).max() > 0.0
    force = a["mass"] * a["dv"]
    scale = np.abs(force).sum(axis=0)
    assert (scale > 0).all()
    # each pair term is antisymmetric (A_ij = A_ji, grad_i W_ij = -grad_j W_ji), so the forces
    # cancel pair by pair: what is left is round-off of ~70 N terms (measured ~1e-17 relative);
    # 1e-12 relative to sum |m a_i| is round-off only, a non-symmetric term gives O(1e-2) or more
    assert (np.abs(force.sum(axis=0)) < 1e-12 * scale).all()


def test_interior_force_not_conserved_if_gravity():
    # the same sum with gravity g is N m g (a check that the sum above measures something)
    a = _rates(_cloud(), gravity=(0.0, 0.0, -9.81))
    total = (a["mass"] * a["dv"]).sum(axis=0)
    want = a["n"] * a["mass"] * -9.81
    scale = np.abs(a["mass"] * a["dv"]).sum(axis=0)
    assert abs(total[2] - want) < 1e-12 * scale[2]       # round-off, as above
    assert (np.abs(total[:2]) < 1e-12 * scale[:2]).all()


def test_uniform_velocity_has_zero_gradient_and_density_rate():
    # Galilean invariance of eqs. 9 and 11: v_ij = 0 exactly for a uniform v, so L = 0 and
    # d rho/dt = 0 exactly (no tolerance needed)
    cloud = _cloud()
    cloud["v"] = np.tile([0.3, -0.2, 1.0], (cloud["x"].shape[0], 1))
    a = _rates(cloud)
    assert (a["L"] == 0.0).all()
    assert (a["drho"] == 0.0).all()


# --------------------------------------------------------------------------------------------
# Wall particles stay put
# --------------------------------------------------------------------------------------------

# One numba thread for these small cases: on a shared 2-core machine the per-pass thread barriers
# dominate (measured 600 steps: 2 s with 1 thread, 10 s with 2 under load). The results do not
# depend on the thread count (the neighbour order, hence every sum, is fixed).
ONE_THREAD = "numerics.threads=1"
COARSE = ["numerics.dx=2e-3", "drop.center=[0,0,0.0125]", "run.t_end=0.002", ONE_THREAD]


@pytest.fixture(scope="module", autouse=True)
def _restore_numba_threads():
    """Simulation sets numba's thread count process-wide; give later tests their default back."""
    n = numba.get_num_threads()
    yield
    numba.set_num_threads(n)


def test_wall_particles_do_not_move():
    sim = Simulation(load_case("drop-oldroyd-b", COARSE))
    nf = sim.n_fluid
    x0 = sim.x.copy()
    v0 = sim.v.copy()
    rho_wall0 = sim.rho[nf:].copy()
    mass0 = sim.diagnostics()["mass"]
    for _ in range(20):
        sim.step()
    assert sim.step_count == 20
    # exactly: wall particles are never integrated (no tolerance); the wall-on layer is at rest,
    # the wall-out particles carry the no-slip image velocity of the consistent wall (the
    # default) but never move
    assert np.array_equal(sim.x[nf:], x0[nf:])
    assert (sim.v[nf:sim.n_rows] == 0.0).all() and np.array_equal(sim.v[nf:sim.n_rows],
                                                                 v0[nf:sim.n_rows])
    assert sim.case.numerics.wall_velocity == "mirror" and np.abs(sim.v[sim.n_rows:]).max() > 0.0
    # fixed density rho0 (the paper's section 2.3)
    assert (rho_wall0 == sim.case.fluid.rho0).all()
    assert np.array_equal(sim.rho[nf:], rho_wall0)
    # fluid mass n_fluid * m: exactly constant
    assert sim.diagnostics()["mass"] == mass0 == nf * sim.mass
    # ... while the fluid did move (20 steps at ~1 m/s: ~0.2 mm, 0.1 dx)
    assert np.abs(sim.x[:nf] - x0[:nf]).max() > 0.05 * sim.case.numerics.dx
    assert np.isfinite(sim.x[:nf]).all() and np.isfinite(sim.v[:nf]).all()


# --------------------------------------------------------------------------------------------
# A short coarse drop run through vesph.run
# --------------------------------------------------------------------------------------------

RUN_DX = 2e-3
D = 0.02
RUN_OVERRIDES = [
    f"numerics.dx={RUN_DX}",
    f"drop.center=[0,0,{D / 2 + 2 * RUN_DX}]",   # bottom 2 dx above the wall: contact at once
    "run.t_end=0.006",                              # 600 steps of 1e-5 s: contact, some spreading
    "run.output_every=1e-4",
    "run.snapshot_every=2e-3",
    # the lattice, invariant under x <-> y (test_run_is_symmetric_in_x_and_y; the default shell
    # packing's random rotations are not)
    "numerics.packing=lattice",
    ONE_THREAD,
]


@pytest.fixture(scope="module")
def drop_run(tmp_path_factory):
    case = load_case("drop-oldroyd-b", RUN_OVERRIDES)
    result = vesph.run(case, tmp_path_factory.mktemp("drop") / "run", progress=False)
    return case, result


def test_run_history_is_sane(drop_run):
    case, result = drop_run
    hist = vesph.read_history(result.path)
    steps = hist["step"]
    assert steps[0] == 0 and steps[-1] == 600
    assert len(steps) == 61                                  # every 1e-4 s = 10 steps
    for name, col in hist.items():
        assert np.isfinite(col).all(), name
    # the drop reached the wall and spread: width grows by > 5% (measured 17% at step 600)
    # and the top came down; without that the wall assertions below would be vacuous
    assert hist["width_x"][-1] > 1.05 * D
    assert hist["height"][-1] < hist["height"][0] - 2 * RUN_DX
    # mass exactly constant
    assert (hist["mass"] == hist["mass"][0]).all()


def test_run_no_particle_crosses_the_wall(drop_run):
    _, result = drop_run
    hist = vesph.read_history(result.path)
    bad = hist["step"][hist["n_below_wall"] != 0]
    assert bad.size == 0, (f"fluid particles below z = 0 from step {bad[0]}: "
                           f"{hist['n_below_wall'][hist['n_below_wall'] != 0].tolist()}")


def test_run_is_symmetric_in_x_and_y(drop_run):
    _, result = drop_run
    hist = vesph.read_history(result.path)
    # the set-up (drop, lattice, wall, gravity; eq. 14 in principal axes and the shifting are
    # frame invariant) is invariant under x <-> y; only the order of
    # floating-point sums differs (cells are visited x-major), which perturbs at round-off and
    # grows over the run (measured 1.7e-16 relative at 600 steps, 7e-15 at 1200). 1e-9 relative leaves 5 orders
    # of margin and still catches any genuine x/y asymmetry (which starts at O(dx) = 1e-1 D).
    np.testing.assert_allclose(hist["width_x"], hist["width_y"], rtol=1e-9, atol=0)


def test_run_folder_contents(drop_run):
    case, result = drop_run
    path = result.path
    meta = json.loads((path / "run.json").read_text())
    assert meta["status"] == "completed"
    assert meta["timings"]["steps"] == 600
    assert meta["fluid_particle_steps_per_s"] > 0
    assert meta["particles"]["fluid"] == result.simulation.n_fluid
    # snapshots.pvd lists exactly the .vtu files on disk, with their times
    root = ET.parse(path / "snapshots.pvd").getroot()
    listed = {ds.attrib["file"]: float(ds.attrib["timestep"]) for ds in root.iter("DataSet")}
    on_disk = {f"snapshots/{p.name}" for p in (path / "snapshots").glob("*.vtu")}
    assert set(listed) == on_disk
    assert len(on_disk) == 4                                 # steps 0, 200, 400, 600
    for rel, t in listed.items():
        step = int(rel.split("_")[-1].split(".")[0])
        assert t == pytest.approx(step * 1e-5, rel=1e-12)   # t = step * dt, round-off only
        assert (path / rel).stat().st_size > 0
    # case.toml reads back to the same case
    assert load_case(path / "case.toml") == case


def test_run_final_state_matches_history(drop_run):
    _, result = drop_run
    sim = result.simulation
    hist = vesph.read_history(result.path)
    xf = sim.x[: sim.n_fluid]
    # the last history row is the final state (written with repr: exact round trip)
    assert hist["width_x"][-1] == xf[:, 0].max() - xf[:, 0].min()
    assert hist["height"][-1] == xf[:, 2].max()
    assert sim.t == pytest.approx(0.006, rel=1e-12)
    assert hist["t"][-1] == sim.t
