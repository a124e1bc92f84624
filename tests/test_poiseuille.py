"""Validation case 3 (start-up plane Poiseuille flow): the series, and vesph's channel against it."""

import numpy as np
import pytest

from vesph.validation import poiseuille as P

OB = P.parameters("oldroyd-b")


def _fd_oldroyd_b(z_out, t_out, n=100, dt=1e-4):
    """Independent check of the series: the 1D channel PDE rho u_t = rho g + eta_s u_zz + tau_z,
    lambda1 tau_t = eta_p u_z - tau (u at nodes, tau at mid-points, Heun's method), m/s."""
    dz = P.H / n
    z = dz * np.arange(n + 1)
    u = np.zeros(n + 1)
    tau = np.zeros(n)
    nu_s, rho = OB["eta_s"] / P.RHO, P.RHO

    def rates(u, tau):
        du = np.zeros_like(u)
        du[1:-1] = (P.G + nu_s * (u[2:] - 2 * u[1:-1] + u[:-2]) / dz ** 2
                    + (tau[1:] - tau[:-1]) / (rho * dz))
        dtau = (OB["eta_p"] * np.diff(u) / dz - tau) / OB["lambda1"]
        return du, dtau

    out, t = [], 0.0
    for target in t_out:
        while t < target - 1e-12:
            h = min(dt, target - t)
            a1, b1 = rates(u, tau)
            a2, b2 = rates(u + h * a1, tau + h * b1)
            u, tau = u + 0.5 * h * (a1 + a2), tau + 0.5 * h * (b1 + b2)
            t += h
        out.append(np.interp(z_out, z, u))
    return np.array(out)


def test_series_oldroyd_b_matches_finite_differences():
    z = np.array([0.1, 0.25, 0.5]) * P.H
    t = np.array([0.1, 0.4, 0.8, 1.5])
    fd = _fd_oldroyd_b(z, t)
    series = P.startup_velocity(z[None, :], t[:, None], P.H, P.G, P.RHO, **OB)
    # the centreline overshoots to 2.2 U0: a wrong mode equation would be off by O(U0)
    assert series[1, 2] > 2.0 * P.U0
    assert np.abs(fd - series).max() < 1e-3 * P.U0


def test_series_limits():
    z = np.linspace(0.0, P.H, 11)
    t = np.array([0.02, 0.1, 0.3])
    newt = P.startup_velocity(z[None, :], t[:, None], P.H, P.G, P.RHO, P.ETA0)
    # lambda1 -> 0: the Oldroyd-B series becomes the Newtonian one (viscosity eta_s + eta_p)
    small = P.startup_velocity(z[None, :], t[:, None], P.H, P.G, P.RHO, OB["eta_s"], OB["eta_p"], 1e-7)
    assert np.abs(small - newt).max() < 1e-5 * P.U0
    # t -> infinity: the steady parabola, U0 on the centreline
    late = P.startup_velocity(z, 40.0, P.H, P.G, P.RHO, **OB)
    assert np.abs(late - P.steady_velocity(z, P.H, P.G, P.ETA0 / P.RHO)).max() < 1e-6 * P.U0
    assert P.steady_velocity(P.H / 2, P.H, P.G, P.ETA0 / P.RHO) == pytest.approx(P.U0, rel=1e-12)
    # t = 0: at rest; walls: no slip at all times
    assert np.abs(P.startup_velocity(z, 0.0, P.H, P.G, P.RHO, **OB)).max() < 1e-6 * P.U0
    assert abs(P.startup_velocity(P.H, 0.5, P.H, P.G, P.RHO, **OB)) < 1e-12


def test_newtonian_channel_follows_the_series_at_coarse_dx():
    # H / dx = 10, to t = 0.1 s (576 fluid particles), the default scheme (in a channel the
    # Laplacian solvent and no artificial viscosity, vesph.case.CONFINED_FLOW). Early on the core
    # accelerates at g and only the wall layers feel the walls. Measured: 0.0024 U0 (L2 over
    # time), 0.0033 U0 at most, |w| <= 0.0009 U0; with the stress form and alpha = 0.2 (the
    # drop's) it was 0.008, 0.020 and 0.028 U0, which the bounds (5x, 3x, 2x those) still admit.
    case = P.channel_case("newtonian", 10, 0.1, {"artificial_stress_b": 0.0})
    r = P.run_channel(case, samples=10)
    e = P.errors(r, "newtonian")
    assert e["centre_l2"] < 0.04
    assert e["centre_max"] < 0.06
    # mirror symmetry about the mid-plane: the top wall is the bottom one mirrored
    u = r["u"][-1]
    assert np.abs(u - u[::-1]).max() < 1e-9 * P.U0
    assert u[len(u) // 2] > 0.5 * P.U0          # it did move: 0.62 U0 by the series
    assert r["n_below_wall"] == 0 and r["max_abs_w"] < 0.05 * P.U0


def test_oldroyd_b_channel_overshoot_with_the_consistent_set_up_at_coarse_dx():
    # H / dx = 10 to t = 0.6 s (1000 steps of 576 fluid particles): the start-up overshoot of
    # Waters & King (2.22 U0 at 0.396 s) with the consistent set-up (P.SETUPS, docs/validation.md
    # case 3). Measured: centreline L2 0.098 U0, profile L2 0.093 U0, peak 2.086 U0 at 0.416 s,
    # |w| <= 0.031 U0; with the paper's wall (b = 0) the same run gives 0.167 and 0.336 U0 and
    # overshoots to 2.363 U0. The bounds are the measured values plus about 30%.
    case = P.channel_case("oldroyd-b", 10, 0.6, {**P.CHANNEL_NUMERICS, "artificial_viscosity": 0.2,
                                                 **P.SETUPS["consistent"]})
    r = P.run_channel(case, samples=30)
    e = P.errors(r, "oldroyd-b")
    assert e["centre_l2"] < 0.13 and e["profile_l2"] < 0.12
    assert abs(e["peak"] - e["ref_peak"]) < 0.2 and abs(e["peak_t"] - e["ref_peak_t"]) < 0.05
    u = r["u"][-1]
    assert np.abs(u - u[::-1]).max() < 1e-6 * P.U0            # the two walls alike
    assert r["n_below_wall"] == 0 and r["max_abs_w"] < 0.04 * P.U0


@pytest.mark.slow
def test_oldroyd_b_startup_at_the_finest_resolution():
    """The must-show: Oldroyd-B centreline within 5% (L2 over 0-2 s, of U0) at H / dx = 30, the
    finest run, with the consistent set-up (measured 0.038; 0.045 at H/dx = 20, 0.067 at 10;
    the paper's wall gave 0.58 at 30, docs/validation.md case 3)."""
    r = P.run_config("oldroyd-b", 30, 0.2, extra=P.SETUPS["consistent"])
    assert P.errors(r, "oldroyd-b")["centre_l2"] < 0.05


@pytest.mark.slow
def test_oldroyd_b_startup_with_the_default_scheme():
    """Issue 13: the default scheme within 2% at H / dx = 30 (centreline L2 over 0-2 s, of U0):
    measured 0.0096 (0.0085 at 20); the confined-flow numerics of vesph.case.CONFINED_FLOW."""
    r = P.run_config("oldroyd-b", 30, None, extra=P.SETUPS["default"])
    assert P.errors(r, "oldroyd-b")["centre_l2"] < 0.02


def test_lattice_moment_of_the_kernel_is_one_at_the_channels_smoothing_length():
    # sum_j V_j x_ji (x) grad_i W_ij over a cubic lattice (V = dx^3), which the stress divergence
    # and the Laplacian take to be I: 1.0101 I at the paper's h = 1.5 dx, I to 1e-3 at 1.6 dx
    # (vesph.case.CONFINED_FLOW's h_factor; docs/validation.md, case 3)
    from vesph.physics import kernel_gradient

    g = np.arange(-5, 6, dtype=float)
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    r = np.linalg.norm(x, axis=1)
    x, r = x[r > 0], r[r > 0]
    for h, want, tol in ((1.5, 1.0101, 1e-4), (1.6, 1.0, 1e-3)):
        m = np.zeros((3, 3))
        for xi, ri in zip(x, r):           # x_ij = -x_j for particle i at the origin
            gr = np.array(kernel_gradient(-xi[0], -xi[1], -xi[2], ri, h))
            m += np.outer(xi, gr)
        assert np.allclose(np.diag(m), want, atol=tol), (h, np.diag(m))
        assert np.abs(m - np.diag(np.diag(m))).max() < 1e-12


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="measured 0.072 U0 at H/dx = 30 (filtered): the improved "
                   "wall lets the fluid slip (docs/validation.md, case 3)")
def test_newtonian_startup_at_the_finest_resolution():
    r = P.run_config("newtonian", 30, 0.2)
    assert P.errors(r, "newtonian")["centre_l2_filtered"] < 0.05
