"""Validation case 4 (hydrostatic layer): the layer starts and stays near rho0 g (H + dx/2 - z)."""

import numpy as np
import pytest

from vesph.case import CaseError
from vesph.simulation import Simulation
from vesph.validation import hydrostatic as Hy

SCALE = Hy.RHO * Hy.GRAVITY * Hy.H          # rho0 g H = 196 Pa


def test_hydrostatic_start():
    case = Hy.layer_case(6, 0.01, Hy.LAYER_NUMERICS)
    sim = Simulation(case)
    nf = sim.n_fluid
    ref = Hy.hydrostatic_pressure(sim.x[:nf, 2], Hy.H, case.numerics.dx)
    assert np.abs(sim.p[:nf] - ref).max() < 1e-9 * SCALE
    assert sim.p[:nf].max() == pytest.approx(Hy.RHO * Hy.GRAVITY * (Hy.H - case.numerics.dx / 2))


def test_hydrostatic_needs_the_layer():
    with pytest.raises(CaseError, match="initial_pressure"):
        from vesph.case import case_from_dict

        case_from_dict({"geometry": {"initial_pressure": "hydrostatic"}})


def test_layer_stays_at_rest_at_coarse_dx():
    # H / dx = 6 (384 fluid particles) for 0.04 s (400 steps at dt = 0.1 h / c), the default
    # scheme. Measured: no particle below z = 0.5 dx; speeds <= 1.2e-3 m/s = 0.0026 sqrt(g H);
    # layer pressures within 0.029 rho0 g H (the top layer; 0.014 below it), their depth mean
    # within 0.0016. Before the delta-SPH term left the hydrostatic difference out
    # (numerics.density_diffusion_hydrostatic) and the wall pressure had its hydrostatic term
    # (numerics.wall_hydrostatic) the wall layer was 13% low at H/dx = 10 (docs/validation.md).
    case = Hy.layer_case(6, 0.04, Hy.LAYER_NUMERICS)
    r = Hy.run_layer(case, samples=10)
    e = Hy.errors(r, case)
    assert r["n_below_wall"] == 0 and r["min_z"] > 0.5 * case.numerics.dx
    assert r["max_speed"].max() < 0.005 * e["speed_scale"]
    assert e["p_max_error"] < 0.05 and e["p_max_error_below_top"] < 0.025
    ref = Hy.hydrostatic_pressure(r["z"], Hy.H, case.numerics.dx)
    assert abs(np.mean(r["p"] - ref)) < 0.01 * SCALE


@pytest.mark.slow
def test_layer_at_the_finest_resolution():
    """The stated tolerance: every layer's mean pressure within 2% of rho0 g H at H / dx = 16."""
    r = Hy.run_config(16)
    case = Hy.layer_case(16, Hy.T_END, Hy.LAYER_NUMERICS)
    e = Hy.errors(r, case)
    assert r["n_below_wall"] == 0
    assert e["p_max_error"] < Hy.TOLERANCE
