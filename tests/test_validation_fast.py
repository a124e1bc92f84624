"""Fast validation cases 1 and 2 (docs/validation.md): constitutive model and SPH operators."""

import numpy as np
import pytest

from vesph.validation import constitutive as cm
from vesph.validation import operators as op


def test_oldroyd_b_shear_startup_matches_closed_form():
    # KDK with the stored rate is first order in dt for the stress (measured: 9.3e-5 at dt = 1e-5,
    # 1.9e-4 at 2e-5); 2e-4 leaves a factor 2 of margin at the paper's dt
    e_xy, e_n1 = cm.shear_startup_error(rate=50.0, dt=1e-5)
    assert e_xy < 2e-4 and e_n1 < 2e-4


def test_stress_integration_is_first_order_in_dt():
    e1 = cm.shear_startup_error(dt=2e-5)[0]
    e2 = cm.shear_startup_error(dt=1e-5)[0]
    assert 1.8 < e1 / e2 < 2.2


def test_oldroyd_b_extension_startup_matches_closed_form():
    assert cm.extension_startup_error(rate=10.0, dt=1e-5) < 2e-4


@pytest.mark.parametrize("wi", [0.5, 2.0, 10.0])
@pytest.mark.parametrize("epsilon", [0.01, 0.25, 1.0])
def test_ptt_steady_shear_matches_algebraic_solution(wi, epsilon):
    # at steady state the time integration has no truncation error left: round-off only
    ours, ref = cm.ptt_steady_shear(wi, epsilon)
    assert np.abs(ours - ref).max() < 1e-9 * np.abs(ref).max()
    # the PTT shear viscosity thins below eta_p (the test is not trivially Oldroyd-B)
    assert ref[3] / (wi / 0.02) < 3.6


def test_ptt_extensional_viscosity_bounded_oldroyd_b_diverges():
    # Oldroyd-B: steady extensional viscosity diverges at Wi_ext = 1/2; below it is finite
    ob_below = cm.extensional_viscosity(0.4, 0.0)
    ob_above = cm.extensional_viscosity(1.0, 0.0, t_end=0.3)
    ptt_above = cm.extensional_viscosity(1.0, 0.25, t_end=0.3)
    ptt_longer = cm.extensional_viscosity(1.0, 0.25, t_end=0.6)
    assert ob_below < 100.0
    assert ob_above > 1e6                              # grows like exp((2 Wi - 1) t / lambda1)
    assert ptt_above < 50.0                            # bounded ...
    assert abs(ptt_longer - ptt_above) < 1e-6 * ptt_above   # ... and steady


def test_corrected_gradient_exact_for_linear_field_on_jittered_particles():
    err_L, _ = op.gradient_errors(1e-3, "linear", correct=True, jitter=0.1)
    assert err_L < 1e-12


def test_raw_gradient_has_the_lattice_sum_error():
    # eq. 11 on a perfect lattice misses by the cubic spline's lattice-sum deficit at h = 1.5 dx
    # (about 1%), independent of dx: a regression value, measured 1.012e-2
    errs = [op.gradient_errors(dx, "linear", correct=False)[0] for dx in (1e-3, 5e-4)]
    assert 0.009 < errs[0] < 0.011 and abs(errs[0] - errs[1]) < 1e-4


def test_corrected_gradient_converges_for_quadratic_field():
    spacings = (1e-3, 5e-4)
    errs = [op.gradient_errors(dx, "quadratic", correct=True, jitter=0.1)[0] for dx in spacings]
    assert op.observed_order(errs, spacings) > 0.9
