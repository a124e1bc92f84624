"""Tests of vesph.physics: the kernel, the constitutive rate and the per-particle algebra (eqs. 3-15 of
Xu, Peng & Deng 2015, docs/numerics.md).

Every function of vesph.physics is a scalar ``register_jitable`` function, so these tests call it
from plain Python and compare against independent numpy / scipy computations.
"""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from vesph import physics as ph

# h of the paper's finest case (1.5 * 2.5e-4 m) and a unit h: the kernel must be right at any scale.
H_VALUES = [1.5 * 2.5e-4, 1.0]


def _sym(t):
    """3x3 symmetric matrix from the six components (xx, yy, zz, xy, xz, yz)."""
    xx, yy, zz, xy, xz, yz = t
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def _six(m):
    """The six components (xx, yy, zz, xy, xz, yz) of a 3x3 matrix."""
    return np.array([m[0, 0], m[1, 1], m[2, 2], m[0, 1], m[0, 2], m[1, 2]])


# --------------------------------------------------------------------------------------------
# Kernel
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("h", H_VALUES)
def test_kernel_lattice_sum_is_one(h):
    # sum over a cubic lattice of spacing s = h/10 of W dV. W is C2 with compact support, so the
    # lattice sum converges fast (measured error 4.5e-8 at s = h/10); 1e-3 (the brief's bound) is
    # far above that but far below any normalisation mistake (a wrong sigma is off by >= 10%).
    s = h / 10.0
    n = int(np.ceil(2.0 * h / s)) + 1
    g = np.arange(-n, n + 1) * s
    X, Y, Z = np.meshgrid(g, g, g, indexing="ij")
    r = np.sqrt(X * X + Y * Y + Z * Z).ravel()
    r = r[r < 2.0 * h * 1.01]   # the rest is outside the support (W = 0 tested below)
    total = sum(ph.kernel_w(ri, h) for ri in r) * s ** 3
    assert abs(total - 1.0) < 1e-3


@pytest.mark.parametrize("h", H_VALUES)
def test_kernel_radial_integral_is_one(h):
    # integral of 4 pi r^2 W over the support, split at the kink r = h; quad is accurate to
    # round-off on each (polynomial) piece, so 1e-10 leaves room for round-off only.
    f = lambda r: 4.0 * math.pi * r * r * ph.kernel_w(r, h)  # noqa: E731
    a, _ = quad(f, 0.0, h, epsabs=0.0, epsrel=1e-13)
    b, _ = quad(f, h, 2.0 * h, epsabs=0.0, epsrel=1e-13)
    assert abs(a + b - 1.0) < 1e-10
    # and nothing beyond the support
    c, _ = quad(f, 2.0 * h, 4.0 * h)
    assert c == 0.0


@pytest.mark.parametrize("h", H_VALUES)
def test_kernel_derivative_matches_finite_difference(h):
    # central difference with step e = 1e-6 h: truncation error ~ e^2 |W'''| ~ 1e-12 of the scale
    # |W'| ~ 1/(pi h^4), round-off ~ 1e-16 W / e ~ 1e-10 of it: 1e-7 of max |dW/dr| is safe, and a
    # wrong coefficient in dW/dr (e.g. -3q + 2.25q^2 vs -3q + 2.5q^2) is off by > 1e-2 of it.
    e = 1e-6 * h
    scale = 0.75 / (math.pi * h ** 4)          # max |dW/dr| (at q = 1 it is 0.75/(pi h^4))
    qs = np.concatenate([np.linspace(0.01, 1.99, 199), [0.5, 1.0 - 1e-3, 1.0 + 1e-3, 1.5]])
    for q in qs:
        r = q * h
        fd = (ph.kernel_w(r + e, h) - ph.kernel_w(r - e, h)) / (2.0 * e)
        assert abs(ph.kernel_dwdr(r, h) - fd) < 1e-7 * scale, q


@pytest.mark.parametrize("h", H_VALUES)
def test_kernel_vanishes_outside_support(h):
    # exactly zero (not just small) at and beyond q = 2: the neighbour sums rely on it
    for q in [2.0, 2.0 + 1e-12, 2.5, 3.0, 100.0]:
        assert ph.kernel_w(q * h, h) == 0.0
        assert ph.kernel_dwdr(q * h, h) == 0.0
    # just inside, W and dW/dr are positive / negative: the support is not too short
    assert ph.kernel_w(1.999 * h, h) > 0.0
    assert ph.kernel_dwdr(1.999 * h, h) < 0.0


@pytest.mark.parametrize("h", H_VALUES)
def test_kernel_continuous_at_q1_and_q2(h):
    # W and dW/dr either side of q = 1 and below q = 2, at a distance d = 1e-9 h. Both are
    # continuous, so the jumps are bounded by max|W'| 2d resp. max|W''| 2d, i.e. a few 1e-9 of the
    # scale; 1e-7 of the scale allows that and catches a jump from a wrong branch (~1e-2 or more).
    d = 1e-9
    w_scale = 1.0 / (math.pi * h ** 3)     # W(0)
    g_scale = 1.0 / (math.pi * h ** 4)
    assert abs(ph.kernel_w((1 - d) * h, h) - ph.kernel_w((1 + d) * h, h)) < 1e-7 * w_scale
    assert abs(ph.kernel_dwdr((1 - d) * h, h) - ph.kernel_dwdr((1 + d) * h, h)) < 1e-7 * g_scale
    assert abs(ph.kernel_w((2 - d) * h, h)) < 1e-7 * w_scale
    assert abs(ph.kernel_dwdr((2 - d) * h, h)) < 1e-7 * g_scale
    # the values at the knots themselves: W(q=1) = 0.25 sigma, dW/dr(q=1) = -0.75 sigma/h
    assert ph.kernel_w(h, h) == pytest.approx(0.25 * w_scale, rel=1e-14)   # round-off only
    assert ph.kernel_dwdr(h, h) == pytest.approx(-0.75 * g_scale, rel=1e-14)


def test_kernel_known_values():
    # W(0) = 1/(pi h^3), dW/dr(0) = 0, W(q = 1.5) = 0.25 * 0.5^3 / (pi h^3); round-off only.
    h = 2.0
    assert ph.kernel_w(0.0, h) == pytest.approx(1.0 / (math.pi * 8.0), rel=1e-14)
    assert ph.kernel_dwdr(0.0, h) == 0.0
    assert ph.kernel_w(3.0, h) == pytest.approx(0.25 * 0.125 / (math.pi * 8.0), rel=1e-14)
    assert ph.kernel_dwdr(3.0, h) == pytest.approx(-0.75 * 0.25 / (math.pi * 16.0), rel=1e-14)


@pytest.mark.parametrize("h", H_VALUES)
def test_kernel_gradient_direction(h):
    rng = np.random.default_rng(7)
    for _ in range(200):
        xij = rng.normal(size=3)
        xij *= rng.uniform(0.01, 2.2) * h / np.linalg.norm(xij)   # some outside the support too
        r = float(np.linalg.norm(xij))
        dwdr = ph.kernel_dwdr(r, h)
        assert dwdr <= 0.0
        g = np.array(ph.kernel_gradient(xij[0], xij[1], xij[2], r, h))
        # g = dW/dr x_ij / r: along x_ij (zero cross product), pointing to -x_ij, |g| = |dW/dr|;
        # all three identities hold to round-off (1e-12 of |dW/dr| max scale)
        scale = 1.0 / (math.pi * h ** 4)
        assert np.linalg.norm(np.cross(g, xij)) <= 1e-12 * scale * r
        assert float(g @ xij) <= 0.0
        assert np.linalg.norm(g) == pytest.approx(abs(dwdr), rel=1e-12, abs=1e-14 * scale)
        np.testing.assert_allclose(g, dwdr * xij / r, rtol=1e-13, atol=1e-14 * scale)


# --------------------------------------------------------------------------------------------
# PTT / Oldroyd-B stress rate (eq. 12)
# --------------------------------------------------------------------------------------------

ETA_P = 3.6
LAMBDA1 = 0.02


def _rate_formula(tau6, L, eta_p, lambda1, epsilon):
    """d tau/dt = L tau + tau L^T - f/lambda1 tau + eta_p/lambda1 (L + L^T), written out in numpy."""
    tau = _sym(tau6)
    f = 1.0 + lambda1 * epsilon / eta_p * np.trace(tau)
    return _six(L @ tau + tau @ L.T - f / lambda1 * tau + eta_p / lambda1 * (L + L.T))


def _rate_vesph(tau6, L, eta_p, lambda1, epsilon):
    return np.array(ph.ptt_stress_rate(*tau6, *L.ravel(), eta_p, lambda1, epsilon, 0.0))


def _random_state(seed):
    rng = np.random.default_rng(seed)
    L = rng.normal(scale=50.0, size=(3, 3))        # 1/s, non-symmetric
    tau6 = rng.normal(scale=200.0, size=6)          # Pa; trace non-zero, so f != 1 for PTT
    return tau6, L


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_ptt_rate_matches_matrix_formula(seed):
    tau6, L = _random_state(seed)
    got = _rate_vesph(tau6, L, ETA_P, LAMBDA1, 0.25)
    want = _rate_formula(tau6, L, ETA_P, LAMBDA1, 0.25)
    # the terms are up to ~1e5 Pa/s and cancel partly: compare to the largest term, round-off only
    scale = np.abs(want).max()
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * scale)
    # the PTT term matters here (else this test could not tell PTT from Oldroyd-B)
    assert np.abs(want - _rate_formula(tau6, L, ETA_P, LAMBDA1, 0.0)).max() > 1e-3 * scale


@pytest.mark.parametrize("seed", [4, 5])
def test_ptt_epsilon_zero_is_oldroyd_b(seed):
    tau6, L = _random_state(seed)
    tau = _sym(tau6)
    oldroyd = _six(L @ tau + tau @ L.T - tau / LAMBDA1 + ETA_P / LAMBDA1 * (L + L.T))
    got = _rate_vesph(tau6, L, ETA_P, LAMBDA1, 0.0)
    np.testing.assert_allclose(got, oldroyd, rtol=0, atol=1e-12 * np.abs(oldroyd).max())  # round-off


def test_ptt_simple_shear_from_rest():
    # v_x = gamma y: L_xy = dv_x/dy = gamma only; tau = 0 -> d tau_xy/dt = eta_p gamma / lambda1,
    # all other components exactly 0 (by hand: 3.6 * 10 / 0.02 = 1800 Pa/s)
    gamma = 10.0
    L = np.zeros((3, 3))
    L[0, 1] = gamma
    for eps in (0.0, 0.25):
        got = _rate_vesph(np.zeros(6), L, ETA_P, LAMBDA1, eps)
        assert got[3] == pytest.approx(1800.0, rel=1e-15)     # one multiply and one divide
        assert got[[0, 1, 2, 4, 5]].tolist() == [0.0] * 5


def test_oldroyd_b_steady_shear_has_zero_rate():
    # the steady simple-shear solution of Oldroyd-B, by hand: tau_xy = eta_p gamma,
    # tau_xx = 2 lambda1 eta_p gamma^2, others 0. With gamma = 10, eta_p = 3.6, lambda1 = 0.02:
    # tau_xy = 36 Pa, tau_xx = 14.4 Pa; then
    #   xx: 2 gamma tau_xy - tau_xx/lambda1 = 720 - 720 = 0
    #   xy: gamma tau_yy - tau_xy/lambda1 + eta_p gamma/lambda1 = 0 - 1800 + 1800 = 0
    # The rate is then 0 up to round-off of terms of 1800 Pa/s (1e-12 of it).
    gamma = 10.0
    L = np.zeros((3, 3))
    L[0, 1] = gamma
    tau6 = np.array([2 * LAMBDA1 * ETA_P * gamma ** 2, 0, 0, ETA_P * gamma, 0, 0])
    got = _rate_vesph(tau6, L, ETA_P, LAMBDA1, 0.0)
    np.testing.assert_allclose(got, 0.0, atol=1e-12 * 1800.0)
    # with PTT (epsilon > 0) the same state is not steady: f > 1 relaxes tau_xx and tau_xy faster
    got = _rate_vesph(tau6, L, ETA_P, LAMBDA1, 0.25)
    f = 1.0 + LAMBDA1 * 0.25 / ETA_P * tau6[0]
    assert got[0] == pytest.approx(-(f - 1.0) / LAMBDA1 * tau6[0], rel=1e-9)   # 720 - 720 f
    assert got[0] < 0.0


# --------------------------------------------------------------------------------------------
# Per-particle algebra
# --------------------------------------------------------------------------------------------


def test_eos_pressure_by_value():
    # p = c^2 (rho - rho0): 12.5^2 * 10 = 1562.5 Pa exactly (all values are exact in binary)
    assert ph.eos_pressure(1010.0, 1000.0, 12.5) == 1562.5
    assert ph.eos_pressure(990.0, 1000.0, 12.5) == -1562.5
    assert ph.eos_pressure(1000.0, 1000.0, 12.5) == 0.0
    assert ph.eos_pressure(1001.0, 1000.0, 2.0) == 4.0


def test_total_stress_by_value():
    rng = np.random.default_rng(11)
    p, eta_s = 123.0, 0.4
    tau6 = rng.normal(scale=100.0, size=6)
    L = rng.normal(scale=30.0, size=(3, 3))
    want = _six(-p * np.eye(3) + eta_s * (L + L.T) + _sym(tau6))
    got = np.array(ph.total_stress(p, *tau6, eta_s, *L.ravel()))
    np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-12)   # round-off of ~100 Pa terms
    # one component by hand: tau = 0, L_xy = 5, L_yx = 1, p = 2: sigma_xy = 0.4 * 6 = 2.4,
    # sigma_xx = -2, sigma_xz = 0
    L = np.zeros(9)
    L[1], L[3] = 5.0, 1.0
    s = ph.total_stress(2.0, 0, 0, 0, 0, 0, 0, 0.4, *L)
    assert s[0] == -2.0 and s[1] == -2.0 and s[2] == -2.0
    assert s[3] == pytest.approx(2.4, rel=1e-15) and s[4] == 0.0 and s[5] == 0.0


def test_artificial_stress_only_positive_components():
    rho, b = 1000.0, 0.5
    sigma = (200.0, -300.0, 0.0, 50.0, -1e-9, 4e6)
    R = ph.artificial_stress(*sigma, rho, b, b)
    # R = -b sigma / rho^2 for sigma > 0: -0.5 * 200 / 1e6 = -1e-4, ... ; 0 where sigma <= 0
    want = (-1e-4, 0.0, 0.0, -2.5e-5, 0.0, -2.0)
    for got_c, want_c in zip(R, want):
        assert got_c == pytest.approx(want_c, rel=1e-15, abs=0.0)   # a multiply and a divide
    # b = 0: no artificial stress at all
    assert all(c == 0.0 for c in ph.artificial_stress(*sigma, rho, 0.0, 0.0))
    # compressive state (all sigma < 0): R = 0
    assert all(c == 0.0 for c in ph.artificial_stress(-1.0, -2.0, -3.0, -4.0, -5.0, -6.0, rho, b, b))
    # artificial_stress_components = "normal" (b_shear = 0): the shear components are left alone
    Rn = ph.artificial_stress(*sigma, rho, b, 0.0)
    assert Rn[:3] == R[:3] and Rn[3:] == (0.0, 0.0, 0.0)


# --------------------------------------------------------------------------------------------
# Precision: float32 in, float32 out (numerics.precision = "float32")
# --------------------------------------------------------------------------------------------

PURE = ["kernel_w", "kernel_dwdr", "kernel_gradient", "eos_pressure", "total_stress",
        "artificial_stress", "ptt_stress_rate", "continuity_pair", "density_diffusion_pair",
        "velocity_gradient_pair", "artificial_viscosity_pair", "artificial_stress_factor",
        "momentum_pair", "pair_stress", "shepard_weight", "corrected_gradient",
        # the other models of fluid.model and the eigen-decomposition of log-conformation
        "ptt_exponential_stress_rate", "giesekus_stress_rate", "fene_p_stress_rate",
        "fene_cr_stress_rate", "symmetric_eigen"]


@pytest.mark.parametrize("name", PURE)
def test_float32_arguments_give_float32_results(name):
    """numba types a bare float literal as float64, which would promote a float32 expression to
    float64; with like() every physics function typed with float32 arguments returns float32
    (and float64 ones float64). The GPU's PTX is checked the same way in test_cuda_sim.py."""
    import inspect

    import numba as nb
    from numba import types

    fn = getattr(ph, name)
    n_args = len(inspect.signature(fn.py_func if hasattr(fn, "py_func") else fn).parameters)
    for ft in (types.float32, types.float64):
        wrapper = nb.njit(fn)
        wrapper.compile((ft,) * n_args)
        ret = wrapper.nopython_signatures[-1].return_type
        got = set(ret.types) if isinstance(ret, types.BaseTuple) else {ret}
        assert got == {ft}, f"{name}({ft}, ...) returns {ret}"


def test_like_follows_the_argument_type():
    assert type(ph.like(np.float32(1.0), 0.25)) is np.float32
    assert type(ph.like(1.0, 0.25)) is float and type(ph.like(np.float64(1.0), 0.25)) is float


def test_density_diffusion_leaves_the_hydrostatic_state_alone():
    """Fourtakas et al. (2019): with the hydrostatic difference taken out, the delta-SPH term of
    any pair in the hydrostatic density field rho0 (1 - g (z - z0) / c^2) is zero (round-off),
    where Molteni & Colagrossi's form is not (it is what drove the layer's wall layer 13% low)."""
    from vesph.physics import density_diffusion_pair, hydrostatic_density_step

    rho0, c, g = 1000.0, 5.0, np.array([0.0, 0.0, -9.81])
    rng = np.random.default_rng(3)
    for _ in range(20):
        xi, xj = rng.uniform(0.0, 0.02, 3), rng.uniform(0.0, 0.02, 3)
        rho_i, rho_j = (rho0 * (1.0 + g[2] * (x[2] - 0.02) / c ** 2) for x in (xi, xj))
        d = xi - xj
        r = float(np.linalg.norm(d))
        dh = hydrostatic_density_step(rho0, c, g, d[0], d[1], d[2])
        plain = density_diffusion_pair(0.1, 1.5e-3, c, rho_i, rho_j, 0.0, 1e-9, r, -1e6)
        fixed = density_diffusion_pair(0.1, 1.5e-3, c, rho_i, rho_j, dh, 1e-9, r, -1e6)
        assert abs(fixed) <= 1e-12 * max(abs(plain), 1e-300) or abs(fixed) < 1e-15
        assert abs(plain) > 0.0 or abs(d[2]) < 1e-12


def test_principal_stress_of_a_particle_at_rest_is_finite_in_float32():
    # a particle at rest has sigma / rho^2 of order 1e-30 (numbers of a float32 drop at
    # dx = 5e-4, step 3): the closed form's squares underflow in float32, which gave wrong
    # eigenvalues (three times the mean) and NaN in the stress pass, which blew the drop up;
    # sym3_eigenvalues scales such a matrix first. Compiled as the CPU passes are.
    import numba

    from vesph import physics
    from vesph.backends import cpu

    s = np.array([-7.0392302e-31, 5.0835583e-29, 0.0, 1.1386384e-30, 7.1755523e-31, -7.3670040e-30])
    flags = {k: v for k, v in cpu.PASS_OPTIONS.items() if k not in ("parallel", "cache")}

    @numba.njit(**flags)
    def eig_and_r(a, b, c, d, e, f, rho, bb):
        return (physics.sym3_eigenvalues(a, b, c, d, e, f),
                physics.principal_artificial_stress(a, b, c, d, e, f, rho, bb))

    f32 = [np.float32(v) for v in s]
    lam, r = eig_and_r(*f32, np.float32(1000.0), np.float32(0.5))
    assert all(np.isfinite(lam)) and all(np.isfinite(r))
    m = np.array([[s[0], s[3], s[4]], [s[3], s[1], s[5]], [s[4], s[5], s[2]]])
    want = np.linalg.eigvalsh(m)
    assert np.allclose(lam, want, rtol=1e-5, atol=1e-6 * np.abs(want).max())
    # in float64 the same (unscaled numbers of order 1 are left as they were)
    lam64, _ = eig_and_r(*s, 1000.0, 0.5)
    assert np.allclose(lam64, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
