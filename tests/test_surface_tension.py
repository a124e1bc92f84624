"""Surface tension (fluid.surface_tension, wall.contact_angle): the continuum surface force of
vesph.physics.surface_tension_acceleration with its normals and curvature (vesph.rows).

The static drop: R = 1 mm of a Newtonian fluid (rho0 = 1000 kg/m^3, eta = 0.05 Pa s,
sigma = 0.07 N/m), no gravity, far above a small wall, c = 5 m/s, dt = 5e-6 s (a third of the
acoustic bound: at the bound itself, 0.4 h / c, the static drop rings up within 2 ms whatever
sigma). Its Young-Laplace pressure is 2 sigma / R = 140 Pa. The fast test runs R / dx = 8
(2,145 particles); docs/validation.md runs R / dx = 20.
"""

import math

import numpy as np
import pytest

from vesph import load_case
from vesph.case import CaseError
from vesph.info import dimensionless_numbers
from vesph.params import hoffman_inverse
from vesph.physics import (contact_angle_normal, contact_line_speed, dynamic_contact_angle,
                           hoffman, surface_curvature)
from vesph.scheme import rate_passes
from vesph.simulation import Simulation
from vesph.stability import stability_bounds

R, SIGMA, ETA = 1e-3, 0.07, 0.05


def static_drop(n_per_radius, *extra):
    dx = R / n_per_radius
    return load_case("drop-newtonian", [
        f"numerics.dx={dx}", f"fluid.eta_s={ETA}", "fluid.eta_p=0.0",
        f"fluid.surface_tension={SIGMA}", f"drop.diameter={2 * R}",
        f"drop.center=[0.0, 0.0, {R + 10 * dx}]", "drop.velocity=[0.0, 0.0, 0.0]",
        f"wall.half_width={R + 2 * dx}", "numerics.gravity=[0.0, 0.0, 0.0]",
        "numerics.sound_speed=5.0", "numerics.dt=5e-6", "run.t_end=0.002", *extra])


def test_contact_angle_normal_turns_the_normal_to_the_angle():
    # a normal pointing out of the drop's side and a little into the wall (z = 0, fluid above)
    for theta in (30.0, 60.0, 90.0, 120.0, 150.0):
        t = math.radians(theta)
        u = contact_angle_normal(1.0, 0.0, -0.2, 0.0, 0.0, 3.0, math.cos(t), math.sin(t))
        assert np.allclose(u, (math.sin(t), 0.0, math.cos(t)), atol=1e-14)
    # no part along the wall: left alone
    assert np.allclose(contact_angle_normal(0.0, 0.0, 2.0, 0.0, 0.0, 1.0, 0.5, 0.866), (0, 0, 1))


def test_kistler_dynamic_angle():
    # Hoffman's function: 0 at 0, rising to pi; hoffman_inverse is its inverse
    assert hoffman(0.0) == 0.0 and hoffman(1e6) > math.radians(178.0)
    xs = np.linspace(0.0, 5.0, 200)
    assert np.all(np.diff([hoffman(x) for x in xs]) > 0)
    for theta in (30.0, 60.0, 90.0, 120.0, 150.0):
        t = math.radians(theta)
        xa, xr = hoffman_inverse(t), hoffman_inverse(math.pi - t)
        assert hoffman(xa) == pytest.approx(t, abs=1e-12)
        # at rest the static angle; advancing larger, receding smaller, both monotone in Ca
        assert dynamic_contact_angle(0.0, xa, xr) == pytest.approx(t, abs=1e-12)
        cas = np.linspace(-1.0, 1.0, 101)
        angles = np.array([dynamic_contact_angle(ca, xa, xr) for ca in cas])
        assert np.all(np.diff(angles) > 0) and 0.0 < angles.min() and angles.max() < math.pi
    # Kistler's value for a 90 degree liquid advancing at Ca = 0.33 (the Laan et al. impacts):
    # x = 0.3744, y = x / (1 + 1.31 x^0.99) = 0.2504, arccos(1 - 2 tanh(5.16 y^0.706)) = 156.8 deg
    assert math.degrees(dynamic_contact_angle(0.33, hoffman_inverse(math.pi / 2),
                                              hoffman_inverse(math.pi / 2))) == pytest.approx(156.8, abs=0.05)


def test_contact_angle_model_default_and_a_run_folder_of_before(tmp_path):
    """The default is Kistler's dynamic angle; a run folder's case.toml written before the key
    existed ran the static angle, and resumes so (the stored Laan impacts' case.toml)."""
    from pathlib import Path

    from vesph.case import case_to_toml

    assert load_case("drop-ptt-capillary").wall.contact_angle_model == "kistler"
    stored = (Path(__file__).parent.parent / "docs" / "validation" / "data" / "laan-impacts"
              / "laan-impacts-we10-re30" / "case.toml")
    assert load_case(stored).wall.contact_angle_model == "static"
    text = case_to_toml(load_case("drop-ptt-capillary"))
    path = tmp_path / "case.toml"
    path.write_text(text)                               # a resolved case of now: as it says
    assert load_case(path).wall.contact_angle_model == "kistler"
    # numerics.wall_dry_pressure likewise: "gas" by default, "fluid" in a case.toml of before it
    assert load_case("drop-ptt-capillary").numerics.wall_dry_pressure == "gas"
    assert load_case(stored).numerics.wall_dry_pressure == "fluid"
    assert load_case(path).numerics.wall_dry_pressure == "gas"


def test_contact_line_speed_is_the_velocity_along_the_wall():
    # normal out of the drop's side (+x) and into the wall; fluid moving outward: advancing
    assert contact_line_speed(1.0, 0.0, -0.2, 0.0, 0.0, 3.0, 0.5, 0.3, -7.0) == pytest.approx(0.5)
    assert contact_line_speed(1.0, 0.0, -0.2, 0.0, 0.0, 3.0, -0.5, 0.0, 0.0) == pytest.approx(-0.5)
    # no part of the normal along the wall, or no wall: no contact line
    assert contact_line_speed(0.0, 0.0, 2.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0) == 0.0
    assert contact_line_speed(1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0) == 0.0


def _rolling_cap_normals(monkeypatch, speed, option):
    """A 90 degree lattice hemisphere (R / dx = 8) under Kistler's angle (90 at rest), its lowest
    layer at rest and the layers above moving outward at ``speed`` m/s (the no-slip wall holds
    the contact line's own particles while the fluid above rolls it forward), with
    numerics.contact_line_speed = ``option``: the z parts of its contact rows' unit normals."""
    sim, x, _ = _cap_setup(monkeypatch, 90.0, 90.0, extra=[
        "wall.contact_angle_model=kistler", f"numerics.contact_line_speed={option}"])
    nf = sim.n_fluid
    dx = sim.case.numerics.dx
    r = np.hypot(x[:, 0], x[:, 1])
    up = x[:, 2] > 1.5 * dx
    sim.v[:nf, 0] = np.where(up, speed * x[:, 0] / np.maximum(r, 1e-12), 0.0)
    sim.v[:nf, 1] = np.where(up, speed * x[:, 1] / np.maximum(r, 1e-12), 0.0)
    sim.compute_rates()
    rim = sim.sf.contact & (np.linalg.norm(sim.sf.unit, axis=1) > 0.5)
    assert rim.sum() > 20
    return sim.sf.unit[rim, 2]


def test_contact_line_speed_by_neighbours_sees_the_fluid_rolling_over_the_wall(monkeypatch):
    """With the lowest layer held and the fluid above it moving outward at 0.5 m/s (Ca = 0.36 at
    that speed), the row's own velocity gives the contact line no speed: the angle at rest, 90
    degrees, so the unit normals of its 84 contact rows lie along the wall (z parts within
    2e-16); the kernel average of the fluid's velocity gives it part of that speed, and Kistler's
    advancing angle tilts every contact row's normal down into the wall (measured z parts -0.722
    to -0.710: 135-136 degrees). At rest both give the same normals, bit for bit."""
    own = _rolling_cap_normals(monkeypatch, 0.5, "particle")
    rolled = _rolling_cap_normals(monkeypatch, 0.5, "neighbours")
    assert np.abs(own).max() < 1e-12
    assert rolled.max() < -0.6
    assert np.array_equal(_rolling_cap_normals(monkeypatch, 0.0, "particle"),
                          _rolling_cap_normals(monkeypatch, 0.0, "neighbours"))


def test_contact_line_speed_default_and_a_run_folder_of_before(tmp_path):
    """A run folder's case.toml written before numerics.contact_line_speed ran the row's own
    velocity and resumes so (the stored Laan impacts'); the key is recorded and read back."""
    from pathlib import Path

    from vesph.case import case_to_toml

    stored = (Path(__file__).parent.parent / "docs" / "validation" / "data" / "laan-impacts"
              / "laan-impacts-we10-re30" / "case.toml")
    assert load_case(stored).numerics.contact_line_speed == "particle"
    for option in ("particle", "neighbours"):
        path = tmp_path / f"{option}.toml"
        path.write_text(case_to_toml(load_case(
            "drop-ptt-capillary", [f"numerics.contact_line_speed={option}"])))
        assert load_case(path).numerics.contact_line_speed == option
    with pytest.raises(CaseError, match="contact_line_speed"):
        load_case("drop-ptt-capillary", ["numerics.contact_line_speed=edge"])


def test_clipped_pressure_is_refused_with_surface_tension():
    """numerics.negative_pressure = 'clip' cannot give the negative p = sigma kappa of a concave
    surface: with fluid.surface_tension > 0 it is a one-line error naming the key and the fix."""
    with pytest.raises(CaseError) as err:
        load_case("drop-ptt-capillary", ["numerics.negative_pressure=clip"])
    msg = str(err.value)
    assert "[numerics] negative_pressure = 'clip'" in msg and "'keep'" in msg and "\n" not in msg
    assert load_case("drop-ptt", ["numerics.negative_pressure=clip"]).numerics.negative_pressure == "clip"


def test_surface_curvature_follows_a_sphere_outward():
    # the mean curvature 2 / r at r = 0.9 mm, taken 0.1 mm out: 2 / 1 mm; concave likewise
    k, kc = 2.0 / 0.9e-3, -2.0 / 1.1e-3
    assert surface_curvature(k, 0.1e-3, k) == pytest.approx(2.0 / 1e-3, rel=1e-12)
    assert surface_curvature(kc, 0.1e-3, kc) == pytest.approx(-2.0 / 1e-3, rel=1e-12)
    # a change of kappa with the followed kbar held: slope 1 / (1 + d kbar / 2), not its square
    dk = 1e-3 * k
    slope = (surface_curvature(k + dk, 0.1e-3, k) - surface_curvature(k, 0.1e-3, k)) / dk
    assert slope == pytest.approx(0.9, rel=1e-9)


def test_curvature_of_the_packed_sphere_at_its_surface():
    """Every particle with a normal, on the shell-packed sphere at t = 0: the surface curvature
    (|n|-weighted mean of rows.curvature_row's, div u taken out by physics.surface_curvature) is
    2 / R within 2% (the rows' own scatter is +-10% at R / dx = 12)."""
    sim = Simulation(static_drop(12))
    sf = sim.sf
    has = sf.kappa != 0
    w = np.linalg.norm(sf.normal[has], axis=1)
    k = sf.kappa[has]
    assert has.sum() > 0.15 * sim.n_fluid
    assert (k * w).sum() / w.sum() == pytest.approx(2.0 / R, rel=0.02)
    # the interior has no normal: only the outer two shells
    r = np.linalg.norm(sim.x[:sim.n_fluid] - np.array(sim.case.drop.center), axis=1)
    assert r[has].min() > R - 3 * sim.case.numerics.dx


def test_static_drop_holds_the_laplace_pressure():
    """R / dx = 8 to t = 2 ms: the mean pressure inside r < R / 2 is 2 sigma / R within 5%
    (measured 0.986 at 1.6 ms, 0.962 at 16 ms), and the rms velocity, the spurious current, is
    below 3e-3 of the capillary velocity sigma / eta (measured 1.4e-3 at this resolution)."""
    sim = Simulation(static_drop(8))
    nf = sim.n_fluid
    for _ in range(400):
        sim.step()
    x = sim.x[:nf]
    r = np.linalg.norm(x - x.mean(axis=0), axis=1)
    p_in = sim.p[:nf][r < 0.5 * R].mean()
    assert p_in == pytest.approx(2 * SIGMA / R, rel=0.05)
    v_rms = np.sqrt((sim.v[:nf] ** 2).sum(axis=1).mean())
    assert v_rms < 3e-3 * SIGMA / ETA
    assert np.isfinite(sim.v[:nf]).all()


@pytest.mark.parametrize("layers, low, high", [(5, 0.92, 1.02), (6, 0.97, 1.07), (8, 1.0, 1.1)])
def test_a_sheets_rim_pulls_with_taylor_culick_force(monkeypatch, layers, low, high):
    """A flat disk sheet at rest (radius 2 mm, ``layers`` lattice layers of dx = 0.1 mm, p = 0): the
    surface force summed along the radius is the Taylor-Culick pull of its rim, 2 sigma per unit
    length of the rim (times 1 + e / (2 R) for the rim's own curvature in the sheet's plane), the
    same for any shape of the rim. Measured 0.972, 1.024, 1.058 at 5, 6, 8 layers (the corners of
    the lattice's square edge, 1.089 at 12); thinner sheets fall short (0.395, 0.654, 0.905 at 2,
    3, 4 layers: the kernel's support spans both surfaces; docs/validation.md case 8)."""
    import vesph.geometry as geometry
    dx, rd, zc = 1e-4, 2e-3, 3e-3
    i = (np.arange(-22, 22) + 0.5) * dx
    gx, gy, gz = np.meshgrid(i, i, (np.arange(layers) - (layers - 1) / 2) * dx + zc, indexing="ij")
    x = np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)
    x = x[np.hypot(x[:, 0], x[:, 1]) < rd]
    monkeypatch.setattr(geometry, "_drop", lambda case: x)
    case = load_case("drop-newtonian", [
        f"numerics.dx={dx}", "fluid.eta_p=0.0", f"fluid.surface_tension={SIGMA}",
        "numerics.packing=lattice", "drop.diameter=2e-3", f"drop.center=[0.0, 0.0, {zc}]",
        "drop.velocity=[0.0, 0.0, 0.0]", "wall.half_width=1.1e-3",
        "numerics.gravity=[0.0, 0.0, 0.0]", "numerics.threads=1"])
    sim = Simulation(case)
    nf = sim.n_fluid
    sim.rho[:nf] = case.fluid.rho0
    sim.compute_rates()
    r = np.hypot(x[:, 0], x[:, 1])
    pull = -sim.mass * ((sim.dv[:nf, 0] * x[:, 0] + sim.dv[:nf, 1] * x[:, 1]) / r).sum()
    e = layers * dx
    ratio = pull / (2 * SIGMA * 2 * math.pi * rd * (1 + e / (2 * rd)))
    assert low < ratio < high
    # and no net force on the sheet
    assert np.abs(sim.mass * sim.dv[:nf].sum(axis=0)).max() < 1e-12 * pull


def test_a_drop_starts_with_its_laplace_pressure():
    sim = Simulation(static_drop(6))
    assert np.allclose(sim.p[:sim.n_fluid], 4 * SIGMA / (2 * R), rtol=1e-9)


def test_surface_tension_off_adds_no_pass():
    case = load_case("drop-ptt")
    assert case.fluid.surface_tension == 0.0
    assert not {"surface_normal", "curvature", "surface_force"} & set(rate_passes(case))
    on = rate_passes(static_drop(6))
    assert on.index("surface_normal") < on.index("curvature") < on.index("momentum") \
        < on.index("surface_force")


def test_capillary_bound_and_the_dimensionless_numbers():
    case = load_case("drop-ptt", ["fluid.surface_tension=0.07"])
    cap = [b for b in stability_bounds(case) if b.name == "capillary"]
    h = case.numerics.h
    assert cap and cap[0].dt_max == pytest.approx(0.25 * math.sqrt(1000.0 * h ** 3 / (2 * math.pi * 0.07)))
    assert not [b for b in stability_bounds(load_case("drop-ptt")) if b.name == "capillary"]
    num = dimensionless_numbers(case)
    # V = 1 m/s, D = 0.02 m, eta0 = 4 Pa s, lambda1 = 0.02 s, g = 9.81 m/s^2
    assert num["Re"] == pytest.approx(1000 * 1 * 0.02 / 4.0)
    assert num["We"] == pytest.approx(1000 * 1 * 0.02 / 0.07)
    assert num["Wi"] == pytest.approx(1.0)
    assert num["Oh"] == pytest.approx(4.0 / math.sqrt(1000 * 0.07 * 0.02))
    assert num["Fr"] == pytest.approx(1 / (9.81 * 0.02))
    assert dimensionless_numbers(load_case("drop-ptt"))["We"] == math.inf


@pytest.mark.parametrize("key, value, words", [
    ("fluid.surface_tension", "-0.01", "[fluid] surface_tension"),
    ("wall.contact_angle", "0.0", "[wall] contact_angle"),
    ("wall.contact_angle", "200.0", "[wall] contact_angle"),
])
def test_bad_surface_keys_are_one_line(key, value, words):
    with pytest.raises(CaseError) as err:
        load_case("drop-ptt", [f"{key}={value}"])
    msg = str(err.value)
    assert words in msg and "\n" not in msg


def test_laan_fit_of_the_maximum_spread():
    """Laan et al. (2014): beta Re^(-1/5) = P^(1/2) / (1.24 + P^(1/2)), P = We Re^(-2/5); at
    We = Re = 100, P = 15.85 and beta = 2.512 * 3.981 / 5.221 = 1.915."""
    from vesph.validation.capillary import cap_angle, laan_beta, roisman_beta

    assert laan_beta(100.0, 100.0) == pytest.approx(1.9153, abs=1e-4)
    # without surface tension (We = inf) the fit's viscous limit Re^(1/5), not nan
    assert laan_beta(math.inf, 100.0) == pytest.approx(100.0 ** 0.2, rel=1e-12)
    assert laan_beta(0.0, 100.0) == 0.0     # a drop at rest: no spread, not a ZeroDivisionError
    # Roisman (2009): 0.87 Re^(1/5) - 0.40 Re^(2/5) We^(-1/2) = 2.1853 - 0.2524 at We = Re = 100
    assert roisman_beta(100.0, 100.0) == pytest.approx(1.9330, abs=1e-4)
    # a hemisphere of radius a: H = a, V = 2/3 pi a^3: 90 degrees
    assert cap_angle(1e-3, 2.0 / 3.0 * math.pi * 1e-9) == pytest.approx(90.0, abs=1e-9)


def test_capillary_results_file_keeps_every_call(tmp_path):
    """vesph.validation.capillary --results: a later call adds its runs; the same case, R / dx and
    angle replaces the earlier one."""
    from vesph.validation.capillary import merge_results, table

    f = tmp_path / "capillary.json"
    lap = {"case": "laplace", "R/dx": 8, "particles": 2145, "p_over_laplace": 0.97,
           "spurious": 1e-3, "t": np.arange(3.0), "series": np.ones(3)}
    merge_results(f, [lap])
    ses = {"case": "sessile", "R/dx": 8, "particles": 2145, "angle": 60.0, "measured": 63.0,
           "t": np.arange(3.0), "series": np.ones(3)}
    out = merge_results(f, [ses, {**lap, "p_over_laplace": 0.99}])
    assert [r["case"] for r in out] == ["laplace", "sessile"]
    assert out[0]["p_over_laplace"] == 0.99 and isinstance(out[0]["t"], np.ndarray)
    text = table(out)
    assert "0.9900 x 2 sigma / R" in text and "63.0 deg" in text and "+3.0 deg" in text
    # a run with other case keys (--set) is a result of its own, kept beside the default's
    keyed = {**ses, "measured": 66.0, "keys": ["numerics.contact_rows=height", "numerics.dx=1e-4"]}
    out = merge_results(f, [keyed])
    assert [r.get("keys") for r in out] == [None, None, keyed["keys"]]
    assert "(numerics.contact_rows=height, numerics.dx=1e-4)" in table(out)


def _lattice_cap(angle, n_per_radius=8, volume=4.0 / 3.0 * math.pi * R ** 3):
    """The particles of a cubic lattice (spacing dx = R / n, layers z = dx, 2 dx, ...) inside the
    spherical cap of ``volume`` (m^3; the sessile drop's 4 pi R^3 / 3 unless given) that meets the
    wall's surface z = dx / 2 at ``angle`` degrees: (x (n, 3) m, dx m, the volume m^3)."""
    dx = R / n_per_radius
    c = math.cos(math.radians(angle))
    rs = (3 * volume / (math.pi * (2 - 3 * c + c ** 3))) ** (1 / 3)
    zc = 0.5 * dx - rs * c
    m = int(rs / dx) + 2
    g = np.arange(-m, m + 1) * dx
    gx, gy, gz = np.meshgrid(g, g, np.arange(1, 2 * m + 2) * dx, indexing="ij")
    x = np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)
    return x[np.linalg.norm(x - [0.0, 0.0, zc], axis=1) <= rs * (1 + 1e-12)], dx, volume


def _cap_setup(monkeypatch, shape_angle, contact_angle, n_per_radius=8, extra=()):
    """A lattice spherical cap at rest on the wall (the hemisphere's volume, meeting the wall
    surface z = dx / 2 at shape_angle, with its Laplace pressure 2 sigma / Rs) under
    wall.contact_angle = contact_angle (the static angle unless ``extra`` says otherwise), its
    rates not yet computed: (sim, x of the fluid, Rs)."""
    import vesph.geometry as geometry
    from vesph.physics import eos_density
    from vesph.validation.capillary import case_of
    x, dx, _ = _lattice_cap(shape_angle, n_per_radius, 2.0 / 3.0 * math.pi * R ** 3)
    th = math.radians(shape_angle)
    rs = (2 * R ** 3 / (2 - 3 * math.cos(th) + math.cos(th) ** 3)) ** (1 / 3)
    monkeypatch.setattr(geometry, "_drop", lambda case: x)
    case = case_of("sessile", n_per_radius, contact_angle, threads=1,
                   extra=["numerics.packing=lattice", "wall.contact_angle_model=static", *extra])
    sim = Simulation(case)
    nf = sim.n_fluid
    sim.rho[:nf] = eos_density(2 * SIGMA / rs, case.fluid.rho0, case.numerics.sound_speed)
    return sim, x, rs


def _cap_sim(monkeypatch, shape_angle, contact_angle, n_per_radius=8, extra=()):
    """:func:`_cap_setup` with its rates computed."""
    sim, x, rs = _cap_setup(monkeypatch, shape_angle, contact_angle, n_per_radius, extra)
    sim.compute_rates()
    return sim, x, rs


def _cap_pull(monkeypatch, shape_angle, contact_angle, n_per_radius=8, extra=()):
    """:func:`_cap_sim`'s x force on the cap's x > 0 half, in sigma pi Rs."""
    sim, x, rs = _cap_sim(monkeypatch, shape_angle, contact_angle, n_per_radius, extra)
    right = x[:, 0] > 1e-12
    return sim.mass * sim.dv[:sim.n_fluid][right, 0].sum() / (SIGMA * math.pi * rs)


def test_contact_angle_pulls_a_hemisphere_towards_young(monkeypatch):
    """A 90 degree lattice hemisphere (R / dx = 8) feels little net pull at wall.contact_angle = 90
    and Young's unbalanced pull 2 sigma R cos(theta) on each half at 60 and 120 degrees,
    +-0.318 sigma pi R. Measured -0.058, +0.281, -0.375: the pull 1.03 of Young's, 1.07 towards
    wetting and 1.00 against it. With the Shepard pressure on the dry wall too
    (numerics.wall_dry_pressure = "fluid") -0.068, +0.228, -0.343, 0.90. Before the contact row's
    curvature took the turn's part out of the depth correction (physics.contact_curvature) it was
    -0.041, +0.267, -0.270 with "gas": 0.84 of Young's, 0.97 towards wetting and 0.72 against;
    with the curvature's usual correction threshold at the contact line as well (det A = 0.01-0.04
    there, below 0.05, so the raw sum, half the curvature) +0.039, +0.214, -0.110: 0.51 of
    Young's, and biased to spread (docs/numerics.md, "Contact angle")."""
    young = 2 * math.cos(math.radians(60.0)) / math.pi
    strength = {}
    for dry in ("gas", "fluid"):
        extra = [f"numerics.wall_dry_pressure={dry}"]
        f90 = _cap_pull(monkeypatch, 90.0, 90.0, extra=extra)
        f60 = _cap_pull(monkeypatch, 90.0, 60.0, extra=extra)
        f120 = _cap_pull(monkeypatch, 90.0, 120.0, extra=extra)
        assert abs(f90) < 0.075
        assert f60 > f90 > f120
        strength[dry] = (f60 - f120) / (2 * young)
        if dry == "gas":      # as strong against wetting as towards it (0.72 against 0.97 before)
            assert abs((f60 - f90) - (f90 - f120)) / young < 0.12
    assert strength["gas"] > 0.95 and strength["fluid"] > 0.85
    assert strength["gas"] > strength["fluid"] + 0.08


def test_dry_wall_pressure_applies_with_surface_tension_on_the_improved_wall():
    """numerics.wall_dry_pressure = "gas" is in effect only where it is defined: surface tension
    on the improved wall (params.wall_wetted); elsewhere the scheme is the one before it."""
    from vesph.params import wall_wetted
    assert wall_wetted(load_case("drop-ptt-capillary"))
    assert not wall_wetted(load_case("drop-ptt-capillary", ["numerics.wall_dry_pressure=fluid"]))
    assert not wall_wetted(load_case("drop-ptt"))
    assert not wall_wetted(load_case("drop-ptt-capillary", [
        "wall.boundary=fang2006", "numerics.wall_velocity=zero", "numerics.wall_polymer_stress=shepard"]))


def test_contact_cos_at_height_is_a_caps_normal_at_that_height():
    """physics.contact_cos_at_height: on a sphere of radius Rs meeting the wall's plane at theta,
    the outward normal at height z above the plane has elevation asin(cos(theta) + z / Rs);
    Brackbill's wall value at z = 0, clipped to [-1, 1]."""
    from vesph.physics import contact_cos_at_height
    rs = 7e-4
    for theta in (60.0, 90.0, 120.0):
        c = math.cos(math.radians(theta))
        zc = -rs * c                                # the centre's height above the plane
        for z in (0.0, 5e-5, 1.2e-4):
            x = math.sqrt(rs * rs - (z - zc) ** 2)  # the surface point at height z
            elevation = math.atan2(z - zc, x)
            assert contact_cos_at_height(c, z, 2.0 / rs) == pytest.approx(math.sin(elevation), abs=1e-12)
        assert contact_cos_at_height(c, 0.0, 2.0 / rs) == c
    assert contact_cos_at_height(0.9, 1.0, 1.0) == 1.0 and contact_cos_at_height(-0.9, 1.0, -1.0) == -1.0


def test_contact_rows_by_height_balance_the_equilibrium_caps(monkeypatch):
    """numerics.contact_rows = "height": a lattice cap of exactly the contact angle, at rest with
    its Laplace pressure (R / dx = 8), feels no net pull on its x > 0 half. Measured +0.004,
    -0.009, +0.002 sigma pi Rs at 60, 90, 120 degrees, against -0.041, -0.058, -0.011 with the
    rows by distance, whose turn to the wall's angle a layer above the wall leaves each cap an
    inward pull (the cap of 60 and 90 degrees settles 4-5 degrees high); Young's pull on the
    90 degree hemisphere is unchanged, 1.02 of Young's against 1.03."""
    height = ["numerics.contact_rows=height"]
    for angle in (60.0, 90.0, 120.0):
        assert abs(_cap_pull(monkeypatch, angle, angle, extra=height)) < 0.02
    assert _cap_pull(monkeypatch, 90.0, 90.0) < -0.04          # by distance (the default)
    young = 2 * math.cos(math.radians(60.0)) / math.pi
    strength = (_cap_pull(monkeypatch, 90.0, 60.0, extra=height)
                - _cap_pull(monkeypatch, 90.0, 120.0, extra=height)) / (2 * young)
    assert 0.95 < strength < 1.1


def test_wall_colour_pulls_a_hemisphere_towards_young(monkeypatch):
    """wall.contact_angle_method = "colour": the wall counts in the surface normal by 1 + cos theta,
    so the wetted wall carries Young's energy -sigma cos theta per area. A lattice cap of 150
    degrees at rest under 150 degrees feels no net pull on its x > 0 half (measured -0.012 sigma
    pi Rs), and the 90 degree hemisphere feels Young's pull 2 cos(theta) / pi: -0.338, -0.505,
    -0.516 at 120, 150, 180 degrees against -0.318, -0.551, -0.637 (1.06, 0.92, 0.81 of Young's);
    the 120 degree cap is pulled in by -0.100 (it over-repels between 90 and 120 degrees, where
    the normals turned to the angle, the default, balance their caps: docs/numerics.md)."""
    colour = ["wall.contact_angle_method=colour"]
    assert abs(_cap_pull(monkeypatch, 150.0, 150.0, extra=colour)) < 0.03
    pulls = [_cap_pull(monkeypatch, 90.0, a, extra=colour) for a in (120.0, 150.0, 180.0)]
    assert 0.0 > pulls[0] > pulls[1] > pulls[2]
    young150 = 2 * math.cos(math.radians(150.0)) / math.pi
    assert abs(pulls[1] / young150 - 1.0) < 0.15


def test_wall_colour_of_180_degrees_makes_the_wetted_wall_a_free_surface(monkeypatch):
    """At 180 degrees by the wall's colour the wall counts as gas in the surface normal: the cap's
    lowest layer, on the wall, has the outward normal of a free surface (down; measured |n| h =
    0.623 inside half the radius), where with the turned normals the wall fills its kernel
    (|n| h = 0.002, no normal: params.NORMAL_MIN is 0.1), and no row is turned (sf.contact all
    false)."""
    sim, x, _ = _cap_sim(monkeypatch, 90.0, 180.0, extra=["wall.contact_angle_method=colour"])
    h = sim.h
    low = x[:, 2] < x[:, 2].min() + 1e-9
    inner = low & (np.hypot(x[:, 0], x[:, 1]) < 0.5 * R)
    n = sim.sf.normal
    assert not sim.sf.contact.any()
    assert (n[inner, 2] * h < -0.5).all() and (np.abs(n[inner, :2]) * h < 0.1).all()
    ref, xr, _ = _cap_sim(monkeypatch, 90.0, 180.0)
    assert (np.linalg.norm(ref.sf.normal[inner], axis=1) * h < 0.1).all()
    assert ref.sf.contact.any()


def test_wall_colour_needs_a_static_angle_of_90_degrees_or_more():
    """The colour 1 + cos theta lies in 0..1: a wetting angle or Kistler's dynamic angle with
    wall.contact_angle_method = "colour" is refused, naming the key and the fix."""
    with pytest.raises(CaseError, match=r"\[wall\] contact_angle = 60.*contact_angle >= 90"):
        load_case("drop-ptt-capillary", ["wall.contact_angle_method=colour",
                                         "wall.contact_angle_model=static",
                                         "wall.contact_angle=60"])
    with pytest.raises(CaseError, match=r"\[wall\] contact_angle_model = 'kistler'"):
        load_case("drop-ptt-capillary", ["wall.contact_angle_method=colour",
                                         "wall.contact_angle=150"])
    case = load_case("drop-ptt-capillary", ["wall.contact_angle_method=colour",
                                            "wall.contact_angle_model=static",
                                            "wall.contact_angle=180"])
    from vesph.params import wall_colour
    assert wall_colour(case) == 0.0 and wall_colour(load_case("drop-ptt-capillary")) == 1.0


def test_contact_rows_by_height_apply_on_the_improved_wall_only():
    """params.contact_by_height: numerics.contact_rows = "height" with surface tension on the
    improved wall (whose wall-on particles have normals); the default is the rows by distance."""
    from vesph.params import contact_by_height
    assert load_case("drop-ptt-capillary").numerics.contact_rows == "distance"
    assert contact_by_height(load_case("drop-ptt-capillary", ["numerics.contact_rows=height"]))
    assert not contact_by_height(load_case("drop-ptt", ["numerics.contact_rows=height"]))
    assert not contact_by_height(load_case("drop-ptt-capillary", [
        "numerics.contact_rows=height", "wall.boundary=fang2006", "numerics.wall_velocity=zero",
        "numerics.wall_polymer_stress=shepard"]))
    with pytest.raises(CaseError, match="contact_rows"):
        load_case("drop-ptt-capillary", ["numerics.contact_rows=nearest"])


def test_dry_wall_carries_the_gas_pressure(monkeypatch):
    """numerics.wall_dry_pressure = "gas" on the 90 degree hemisphere: a wall-on particle under
    the drop is wetted (share 1, its Shepard pressure), one beyond the contact line partly or not
    at all, and its pressure is the Shepard pressure ("fluid") times that share."""
    gas, x, rs = _cap_sim(monkeypatch, 90.0, 90.0)
    fluid, _, _ = _cap_sim(monkeypatch, 90.0, 90.0, extra=["numerics.wall_dry_pressure=fluid"])
    nf, nr = gas.n_fluid, gas.n_rows
    wet = gas.wl.wet
    assert wet.shape == (nr - nf,) and fluid.wl.wet.shape == (0,)
    r = np.hypot(gas.x[nf:nr, 0], gas.x[nf:nr, 1])
    inside, beyond = r < rs - 2 * gas.h, r > rs + 2 * gas.h
    assert inside.sum() > 50 and beyond.sum() > 50
    # 1 but for the drop's compression (its rho raised to the Laplace pressure's, on the lattice)
    rho = gas.rho[:nf].max()
    assert np.allclose(wet[inside], gas.case.fluid.rho0 / rho, rtol=1e-9)
    assert np.all(wet[beyond] == 0.0)
    edge = (wet > 0.05) & (wet < 0.95)
    assert edge.sum() > 20 and np.all((r[edge] > rs - 2 * gas.h) & (r[edge] < rs + 2 * gas.h))
    p_gas, p_fluid = gas.p[nf:nr], fluid.p[nf:nr]
    assert np.allclose(p_gas[wet > 0], wet[wet > 0] * p_fluid[wet > 0], rtol=1e-9)


def test_cap_height_skips_a_particle_thrown_off():
    """vesph.validation.capillary.cap_height: the top particle's z above the wall's surface
    z = dx / 2 (lattice layers z = dx .. k dx are k dx high: their top surface is at k dx + dx / 2),
    and a lone particle above the drop is not its top."""
    from vesph.validation.capillary import cap_height
    dx = 1e-4
    g = np.arange(-4, 5) * dx
    gx, gy, gz = np.meshgrid(g, g, np.arange(1, 7) * dx, indexing="ij")
    x = np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)
    assert cap_height(x, dx) == pytest.approx(6 * dx, rel=1e-12)
    thrown = np.vstack([x, [[0.0, 0.0, 20 * dx]]])
    assert cap_height(thrown, dx) == pytest.approx(6 * dx, rel=1e-12)


def test_a_validation_run_that_blows_up_keeps_its_samples():
    """vesph.validation.capillary._run with keep_blow_up: the samples up to a blow-up, and its
    message on sim.blew_up; without it the error is raised."""
    from vesph.simulation import BlowUpError
    from vesph.validation.capillary import _run, table

    class Sim:
        dt, t, blew_up = 1.0, 0.0, None

        def step(self):
            if self.t >= 3.0:
                raise BlowUpError("a particle left the domain")
            self.t += 1.0

    sim = Sim()
    t, out = _run(sim, 10.0, lambda s: s.t, every=1, keep_blow_up=True)
    assert list(t) == [0.0, 1.0, 2.0, 3.0] and sim.blew_up == "a particle left the domain"
    with pytest.raises(BlowUpError):
        _run(Sim(), 10.0, lambda s: s.t, every=1)
    row = {"case": "sessile", "R/dx": 8, "particles": 2145, "angle": 60.0, "measured": 69.0,
           "blew_up": 0.0623}
    assert "blew up at 62.3 ms" in table([row])


def test_shifting_without_a_speed_is_warned():
    """A drop at rest (drop.velocity = 0) with the default shifting_speed = "drop" is shifted by
    nothing: vesph.runner.warn_stability says so and names the capillary speed; the sessile
    validation case (its own speed) and a falling drop are not warned."""
    from vesph.runner import StabilityWarning, warn_stability
    from vesph.validation.capillary import case_of
    with pytest.warns(StabilityWarning, match=r"shifting_speed = 0\.265 \(the capillary speed"):
        msgs = warn_stability(static_drop(6))
    assert any("shifts nothing" in m for m in msgs)
    for case in (case_of("sessile", 6, 90.0), load_case("drop-ptt-capillary")):
        assert not any("shifts nothing" in m for m in warn_stability(case))


@pytest.mark.parametrize("half_pairs", ["auto", pytest.param("all", marks=pytest.mark.slow)])
def test_dry_wall_weighs_the_shift_as_its_pressure_pushes(monkeypatch, half_pairs):
    """numerics.wall_dry_pressure = "gas": a wall particle enters the shift's sums with its volume
    times (1 + its wetted share) / 2 (rows.shift_wall_volume), as its pressure pushes. So the
    shift of the 90 degree hemisphere equals the unweighted shift of a wall whose densities are
    divided by that factor (both pair loops: the full list's and the half list's), and it differs
    from the unweighted shift by more than 2% of the largest shift near the contact line only
    (measured: up to 20%, at r = 0.8 Rs in the bottom layer)."""
    sim, x, rs = _cap_sim(monkeypatch, 90.0, 90.0, extra=[f"numerics.half_pairs={half_pairs}"])
    nf, nr, wl = sim.n_fluid, sim.n_rows, sim.wl
    share = np.concatenate([wl.wet, wl.wet[wl.link - nf]])
    assert share.shape == (sim.rho.shape[0] - nf,) and share.min() == 0.0
    saved = sim.x.copy(), sim.rho.copy(), sim.tau.copy()

    def shift():
        sim.backend.shift()
        dr = sim.dr.copy()
        sim.x[:], sim.rho[:], sim.tau[:] = saved
        return dr

    gas = shift()
    wetted = sim.opt
    sim.opt = wetted._replace(wall_wetted=False)
    plain = shift()
    sim.rho[nf:] = saved[1][nf:] / ((1.0 + share) / 2.0)
    scaled = shift()
    sim.opt = wetted
    scale = np.abs(gas).max()
    assert scale > 0.0
    np.testing.assert_allclose(gas, scaled, rtol=0, atol=1e-12 * scale)
    d = np.abs(gas - plain).max(axis=1) / scale
    r = np.hypot(x[:, 0], x[:, 1])
    dx = sim.case.numerics.dx
    moved = d > 0.02        # the wall under the drop is wetted: share rho0 / rho, near 1
    assert d.max() > 0.1 and moved.sum() > 20
    assert np.all((r[moved] > rs - 3 * sim.h) & (x[moved, 2] < 2.5 * dx))


def test_the_n2_modes_stiffness_converges_to_the_continuums():
    """The n = 2 mode's restoring force of the discrete drop at rest (a spheroid of the sphere's
    volume, vesph.validation.capillary.mode_stiffness) against -sigma dA/ds. The deformation is
    sudden, so the followed curvature (numerics.curvature_memory) keeps the sphere's denominator:
    0.954 / 0.964 at R / dx = 8 (s = -0.02 / +0.02) and 0.9995 at 12 (24 December). With each
    step's own curvature (curvature_memory = 0) they were 0.812-0.816 and 0.887-0.897, whose
    square roots were the oscillation's 9.3% and 7.2% deficit (docs/validation.md case 8)."""
    from vesph.validation.capillary import mode_stiffness
    coarse = [mode_stiffness(8, s, threads=1)["ratio"] for s in (-0.02, 0.02)]
    fine = mode_stiffness(12, 0.02, threads=1)["ratio"]
    assert all(0.93 < r < 0.99 for r in coarse)
    assert 0.98 < fine < 1.02 and fine > max(coarse) + 0.02
    old = mode_stiffness(8, 0.02, threads=1, extra=("numerics.curvature_memory=0",))["ratio"]
    assert 0.78 < old < 0.85


def test_the_followed_curvature_relaxes_over_its_capillary_times():
    """physics.followed_curvature: one step moves kbar by dt / (c sqrt(rho0 / (sigma k^3))) of the
    way (k the larger curvature); n steps at a held kappa leave (1 - a)^n of the gap; no history
    (kbar = 0) or no memory (rate 1e30, c = 0) gives kappa itself, bit for bit."""
    from vesph.physics import followed_curvature
    sigma, rho0, c, dt = 0.07, 1000.0, 20.0, 1e-6
    rate = dt * math.sqrt(sigma / rho0) / c
    kappa, kbar = 2500.0, 2000.0
    a = dt / (c * math.sqrt(rho0 / (sigma * kappa ** 3)))
    assert followed_curvature(kbar, kappa, rate) == pytest.approx(kbar + a * (kappa - kbar), rel=1e-14)
    k = kbar
    for _ in range(1000):
        k = followed_curvature(k, kappa, rate)
    assert kappa - k == pytest.approx((1 - a) ** 1000 * (kappa - kbar), rel=1e-9)
    # concave (kappa < 0) alike; a shrinking curvature is followed at the larger one's rate
    assert followed_curvature(-kbar, -kappa, rate) == pytest.approx(-(kbar + a * (kappa - kbar)), rel=1e-14)
    assert followed_curvature(kappa, kbar, rate) == pytest.approx(kappa - a * (kappa - kbar), rel=1e-14)
    assert followed_curvature(0.0, 1234.5, rate) == 1234.5
    assert followed_curvature(kbar, 1234.5, 1e30) == 1234.5


def test_curvature_memory_default_and_a_run_folder_of_before(tmp_path):
    """numerics.curvature_memory is 20 by default and recorded; a run folder's case.toml written
    before the key ran each step's own curvature and resumes so (the stored Laan impacts')."""
    from pathlib import Path

    from vesph.case import case_to_toml

    assert load_case("drop-ptt-capillary").numerics.curvature_memory == 20.0
    stored = (Path(__file__).parent.parent / "docs" / "validation" / "data" / "laan-impacts"
              / "laan-impacts-we10-re30" / "case.toml")
    assert load_case(stored).numerics.curvature_memory == 0.0
    text = case_to_toml(load_case("drop-ptt-capillary"))
    assert "curvature_memory = 20.0" in text
    path = tmp_path / "case.toml"
    path.write_text(text)
    assert load_case(path).numerics.curvature_memory == 20.0
    with pytest.raises(CaseError, match="curvature_memory"):
        load_case("drop-ptt-capillary", ["numerics.curvature_memory=-1"])




def test_centroid_angle_reads_lattice_caps_that_the_top_misreads():
    """vesph.validation.capillary.centroid_angle on lattice caps of 60 / 90 / 120 degrees at
    R / dx = 8 (the sessile case's resolution): within 0.75 degrees (measured 60.6 / 90.6 / 120.5;
    59.8-60.7, 89.7-90.7 and 119.9-120.5 over 20 random offsets of the lattice in x and y; at
    R / dx = 12 within 0.5), where the top particle's
    height (cap_angle of cap_height) reads 55.3 / 89.1 / 123.5: where the lattice's top layer falls
    moves it by up to half a spacing, 5.6 degrees. A thrown-off particle is not counted."""
    from vesph.validation.capillary import (cap_angle, cap_centroid_height, cap_height,
                                            centroid_angle)
    assert cap_centroid_height(90.0, 2.0 / 3.0 * math.pi) == pytest.approx(3.0 / 8.0, rel=1e-12)
    assert cap_centroid_height(179.99, 4.0 / 3.0 * math.pi) == pytest.approx(1.0, rel=1e-6)
    top = {}
    for angle in (60.0, 90.0, 120.0):
        x, dx, volume = _lattice_cap(angle)
        assert centroid_angle(x, dx, volume) == pytest.approx(angle, abs=0.75)
        thrown = np.vstack([x, [[30 * dx, 0.0, dx]]])
        assert centroid_angle(thrown, dx, volume) == centroid_angle(x, dx, volume)
        top[angle] = cap_angle(cap_height(x, dx), volume)
    assert top[60.0] < 56.0 and top[120.0] > 123.0
    # the sessile case's start, a sphere one spacing above the wall: no cap, 180 as cap_angle's
    x, dx, volume = _lattice_cap(90.0)
    g = np.arange(-9, 10) * dx
    gx, gy, gz = np.meshgrid(g, g, g, indexing="ij")
    ball = np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)
    ball = ball[np.linalg.norm(ball, axis=1) <= 8 * dx] + [0.0, 0.0, 9 * dx]
    assert centroid_angle(ball, dx, volume) == 180.0


def test_capillary_table_names_the_extra_keys_and_both_sessile_measures():
    """The case-8 table shows a sessile row's angle by the top and by the centroid, and the case
    keys a run was given with --set; a row stored before the centroid measure has the first only."""
    from vesph.validation.capillary import table
    row = {"case": "sessile", "R/dx": 8, "particles": 2145, "angle": 60.0, "measured": 64.3,
           "measured_centroid": 66.7, "keys": ["numerics.contact_rows=height"]}
    text = table([row, {k: v for k, v in row.items() if k not in ("measured_centroid", "keys")}])
    lines = text.splitlines()
    assert ("| sessile drop (numerics.contact_rows=height) | 8 | 2145 | 64.3 deg by the top, "
            "66.7 by the centroid | 60 deg | +4.3 / +6.7 deg |") == lines[2]
    assert lines[3] == "| sessile drop | 8 | 2145 | 64.3 deg by the top | 60 deg | +4.3 deg |"
