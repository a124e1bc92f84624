"""Property tests (hypothesis) of the pair functions of vesph.physics: symmetries and what the
pair sums conserve.

Equation numbers are those of Xu, Peng & Deng (2015); docs/numerics.md writes them out.

What holds, and is tested here:

* The kernel gradient is antisymmetric, grad_j W_ji = -grad_i W_ij, and parallel to x_ij.
* The pair "stress" of eq. 15, A_ij = sigma_i/rho_i^2 + sigma_j/rho_j^2 + f_ij^n (R_i + R_j)
  (pair_stress), is symmetric in i, j, and so is the artificial viscosity Pi_ij. The force that j
  exerts on i is F_ij = m_i m_j A_ij . grad_i W_ij (m_i times momentum_pair), so F_ji = -F_ij:
  **linear momentum is conserved** by any set of pairs, whatever the stresses, isotropic or not.
* **Angular momentum** is conserved when A_ij is isotropic (A_ij = a_ij I: pressure only,
  sigma = -p I, for which eq. 14's R is isotropic too; and the artificial viscosity, -Pi_ij I):
  then F_ij is parallel to x_ij and x_ij x F_ij = 0. It is **not** conserved in general for an
  anisotropic stress (solvent or polymer shear stress): A_ij . grad W_ij is then not parallel to
  x_ij, each pair has a torque x_ij x F_ij, and their sum does not vanish. This is a property of
  the symmetric SPH form of eq. 15 (Monaghan 2012, Annu. Rev. Fluid Mech.), not a bug; the tests
  pin both facts.
* Continuity (eq. 9): the j-term is symmetric, drho_i/m_j = drho_j/m_i; velocity gradient
  (eq. 11): the j-term of L_i over V_j equals that of L_j over V_i, and its trace is the
  continuity term: rho_j tr(L-term) = -(continuity term). The density diffusion term is
  antisymmetric in volume: V_i D_ij = -V_j D_ji (the diffusion moves density, creates none).
* The minimum image is antisymmetric away from half a period (the periodic channel and layer).

All calls are plain Python (register_jitable functions run uncompiled); every example is small,
the whole file runs in a few seconds. Settings: no deadline, derandomized (the same examples in CI).
"""

import math

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from vesph import physics as ph

SETTINGS = settings(max_examples=60, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])

H = 1.0                      # smoothing length: unit, the properties are scale-free
W_DX = ph.kernel_w(H / 1.5, H)     # W(dx, h) at h = 1.5 dx
N_EXP = ph.kernel_w(0.0, H) / W_DX  # the paper's exponent n = W(0, h) / W(dx, h)

coord = st.floats(-1.9, 1.9, allow_nan=False, allow_infinity=False)
vec = st.tuples(coord, coord, coord)
speed = st.floats(-5.0, 5.0, allow_nan=False, allow_infinity=False)
velocity = st.tuples(speed, speed, speed)
stress_c = st.floats(-1e4, 1e4, allow_nan=False, allow_infinity=False)
stress6 = st.tuples(*[stress_c] * 6)
density = st.floats(800.0, 1200.0)
mass = st.floats(0.5, 2.0)


def _sep(a, b):
    d = (a[0] - b[0], a[1] - b[1], a[2] - b[2])
    return d, math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])


def _inside(r):
    return 1e-6 * H < r < 2.0 * H


def _neg(t):
    return tuple(-c for c in t)


def _sym(s):
    xx, yy, zz, xy, xz, yz = s
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


# --------------------------------------------------------------------------------------------
# Pair symmetries
# --------------------------------------------------------------------------------------------


@SETTINGS
@given(vec)
def test_kernel_gradient_is_antisymmetric_and_radial(d):
    r = math.sqrt(sum(c * c for c in d))
    assume(_inside(r))
    g = ph.kernel_gradient(*d, r, H)
    assert ph.kernel_gradient(*_neg(d), r, H) == _neg(g)          # exactly
    # parallel to x_ij and pointing from i towards j (dW/dr <= 0): g = (dW/dr / r) x_ij
    assert np.allclose(np.cross(g, d), 0.0, atol=1e-12 * np.linalg.norm(g) * r + 1e-300)
    assert np.dot(g, d) <= 0.0


@SETTINGS
@given(stress6, stress6, st.floats(0.0, 1.0), stress6, stress6)
def test_pair_stress_is_symmetric(si, sj, fn, ri, rj):
    for a in range(6):
        assert ph.pair_stress(si[a], sj[a], ri[a], rj[a], fn) == \
            ph.pair_stress(sj[a], si[a], rj[a], ri[a], fn)


@SETTINGS
@given(vec, vec, stress6, stress6, density, density, mass, mass)
def test_momentum_pair_forces_are_opposite(xi, xj, sig_i, sig_j, rho_i, rho_j, m_i, m_j):
    """F_ij = m_i momentum_pair(m_j, A_ij, grad_i W_ij) = -F_ji, A with eq. 14's artificial stress."""
    d, r = _sep(xi, xj)
    assume(_inside(r))
    g_ij = ph.kernel_gradient(*d, r, H)
    g_ji = ph.kernel_gradient(*_neg(d), r, H)
    fn = ph.artificial_stress_factor(ph.kernel_w(r, H), W_DX, N_EXP)
    s_i = [c / rho_i**2 for c in sig_i]
    s_j = [c / rho_j**2 for c in sig_j]
    R_i = ph.artificial_stress(*sig_i, rho_i, 0.5, 0.5)
    R_j = ph.artificial_stress(*sig_j, rho_j, 0.5, 0.5)
    A_ij = [ph.pair_stress(s_i[a], s_j[a], R_i[a], R_j[a], fn) for a in range(6)]
    A_ji = [ph.pair_stress(s_j[a], s_i[a], R_j[a], R_i[a], fn) for a in range(6)]
    assert A_ij == A_ji
    F_ij = np.multiply(m_i, ph.momentum_pair(m_j, *A_ij, *g_ij))
    F_ji = np.multiply(m_j, ph.momentum_pair(m_i, *A_ji, *g_ji))
    scale = m_i * m_j * np.abs(_sym(A_ij)).sum() * np.linalg.norm(g_ij) + 1e-300
    np.testing.assert_allclose(F_ij + F_ji, 0.0, atol=1e-14 * scale)
    # equal masses (every particle of vesph has m = rho0 dx^3): exactly opposite
    assert ph.momentum_pair(m_j, *A_ij, *g_ij) == _neg(ph.momentum_pair(m_j, *A_ji, *g_ji))


@SETTINGS
@given(vec, vec, velocity, velocity, density, density)
def test_artificial_viscosity_is_symmetric(xi, xj, vi, vj, rho_i, rho_j):
    d, r = _sep(xi, xj)
    assume(_inside(r))
    v_ij = tuple(a - b for a, b in zip(vi, vj))
    pi_ij = ph.artificial_viscosity_pair(0.2, H, 12.5, rho_i, rho_j, *v_ij, *d)
    pi_ji = ph.artificial_viscosity_pair(0.2, H, 12.5, rho_j, rho_i, *_neg(v_ij), *_neg(d))
    assert pi_ij == pi_ji and pi_ij >= 0.0


@SETTINGS
@given(vec, vec, velocity, velocity, density, density, mass, mass)
def test_continuity_and_velocity_gradient_pairs(xi, xj, vi, vj, rho_i, rho_j, m_i, m_j):
    d, r = _sep(xi, xj)
    assume(_inside(r))
    g_ij = ph.kernel_gradient(*d, r, H)
    g_ji = ph.kernel_gradient(*_neg(d), r, H)
    v_ij = tuple(a - b for a, b in zip(vi, vj))
    v_ji = _neg(v_ij)
    # eq. 9: drho_i from j over m_j == drho_j from i over m_i
    c_i = ph.continuity_pair(m_j, *v_ij, *g_ij)
    c_j = ph.continuity_pair(m_i, *v_ji, *g_ji)
    assert c_i / m_j == c_j / m_i or math.isclose(c_i / m_j, c_j / m_i, rel_tol=1e-14)
    # eq. 11: the j-term of L_i over V_j == the i-term of L_j over V_i, the outer product
    # (v_j - v_i) (x) grad_i W_ij
    V_i, V_j = m_i / rho_i, m_j / rho_j
    L_i = np.array(ph.velocity_gradient_pair(V_j, *v_ji, *g_ij))
    L_j = np.array(ph.velocity_gradient_pair(V_i, *v_ij, *g_ji))
    np.testing.assert_allclose(L_i / V_j, L_j / V_i, rtol=1e-13, atol=1e-13 * np.abs(L_i / V_j).max())
    np.testing.assert_allclose(L_i.reshape(3, 3), V_j * np.outer(v_ji, g_ij), rtol=1e-13,
                               atol=1e-300)
    # the trace of the eq. 11 term is minus the eq. 9 term over rho_j: -rho div v = drho/dt
    trace = L_i[0] + L_i[4] + L_i[8]
    assert math.isclose(rho_j * trace, -c_i, rel_tol=1e-12, abs_tol=1e-12 * (abs(c_i) + 1e-300))


@SETTINGS
@given(vec, vec, density, density, mass, mass)
def test_density_diffusion_is_antisymmetric_in_volume(xi, xj, rho_i, rho_j, m_i, m_j):
    d, r = _sep(xi, xj)
    assume(_inside(r))
    dwdr = ph.kernel_dwdr(r, H)
    V_i, V_j = m_i / rho_i, m_j / rho_j
    D_ij = ph.density_diffusion_pair(0.1, H, 12.5, rho_i, rho_j, 0.0, V_j, r, dwdr)
    D_ji = ph.density_diffusion_pair(0.1, H, 12.5, rho_j, rho_i, 0.0, V_i, r, dwdr)
    assert math.isclose(V_i * D_ij, -V_j * D_ji, rel_tol=1e-13, abs_tol=1e-300)
    # it drives density from the denser particle to the lighter one
    assert (D_ij >= 0.0) == (rho_j >= rho_i) or D_ij == 0.0
    # with the hydrostatic difference out (Fourtakas et al. 2019): still antisymmetric, the
    # difference of j to i being minus that of i to j
    g = np.array([0.0, 0.0, -9.81])
    dh = ph.hydrostatic_density_step(1000.0, 12.5, g, d[0], d[1], d[2])
    D_ij = ph.density_diffusion_pair(0.1, H, 12.5, rho_i, rho_j, dh, V_j, r, dwdr)
    D_ji = ph.density_diffusion_pair(0.1, H, 12.5, rho_j, rho_i, -dh, V_i, r, dwdr)
    assert math.isclose(V_i * D_ij, -V_j * D_ji, rel_tol=1e-12, abs_tol=1e-300)


@SETTINGS
@given(st.floats(-0.999, 0.999), st.floats(1e-3, 10.0))
def test_minimum_image_is_antisymmetric_away_from_half_a_period(t, period):
    """Within 1e-9 of half a period both images are as near and rounding picks one; the pair
    support 2h is far below half the period (the domain needs length >= 2 (2h + skin))."""
    d = t * period * 0.5
    assume(abs(abs(t) - 1.0) > 1e-9)
    for shift in (-3, -1, 0, 2):
        a = ph.minimum_image(d + shift * period, period)
        b = ph.minimum_image(-(d + shift * period), period)
        assert math.isclose(a, d, rel_tol=1e-9, abs_tol=1e-9 * period)
        assert a == -b


# --------------------------------------------------------------------------------------------
# Conservation over random particle sets
# --------------------------------------------------------------------------------------------


particles = st.integers(3, 10).flatmap(lambda n: st.tuples(
    st.lists(vec, min_size=n, max_size=n),
    st.lists(stress6, min_size=n, max_size=n),
    st.lists(density, min_size=n, max_size=n),
    st.lists(mass, min_size=n, max_size=n),
    st.lists(velocity, min_size=n, max_size=n)))


def _forces(x, sigma, rho, m, v, alpha=0.0, b=0.5):
    """F_i = m_i dv_i/dt from every pair within 2h (eq. 15 with eq. 13-14 and, if alpha > 0, the
    artificial viscosity), as the CPU momentum pass assembles it; (N, 3), and the per-pair terms."""
    n = len(x)
    s = [[c / rho[i] ** 2 for c in sigma[i]] for i in range(n)]
    R = [ph.artificial_stress(*sigma[i], rho[i], b, b) for i in range(n)]
    F = np.zeros((n, 3))
    pairs = 0
    for i in range(n):
        for j in range(n):
            if i == j:
                continue
            d, r = _sep(x[i], x[j])
            if not _inside(r):
                continue
            pairs += 1
            g = ph.kernel_gradient(*d, r, H)
            fn = ph.artificial_stress_factor(ph.kernel_w(r, H), W_DX, N_EXP)
            A = [ph.pair_stress(s[i][a], s[j][a], R[i][a], R[j][a], fn) for a in range(6)]
            if alpha > 0.0:
                v_ij = tuple(p - q for p, q in zip(v[i], v[j]))
                pi = ph.artificial_viscosity_pair(alpha, H, 12.5, rho[i], rho[j], *v_ij, *d)
                A = [A[a] - (pi if a < 3 else 0.0) for a in range(6)]
            F[i] += m[i] * np.array(ph.momentum_pair(m[j], *A, *g))
    return F, pairs


def _scale(F):
    return np.abs(F).sum() + 1e-300


@SETTINGS
@given(particles)
def test_linear_momentum_is_conserved_for_any_stress(ps):
    """sum_i m_i dv_i = 0 (gravity aside) for full anisotropic stresses, with the artificial
    stress and the artificial viscosity."""
    x, sigma, rho, m, v = ps
    F, pairs = _forces(x, sigma, rho, m, v, alpha=0.2)
    assume(pairs > 0)
    np.testing.assert_allclose(F.sum(axis=0), 0.0, atol=1e-13 * _scale(F))


@SETTINGS
@given(particles)
def test_angular_momentum_is_conserved_for_isotropic_stress(ps):
    """sigma_i = -p_i I (pressure only; eq. 14's R is then isotropic too) and the artificial
    viscosity: sum_i x_i x m_i dv_i = 0."""
    x, sigma, rho, m, v = ps
    iso = [(-s[0], -s[0], -s[0], 0.0, 0.0, 0.0) for s in sigma]      # p_i = s[0], either sign
    F, pairs = _forces(x, iso, rho, m, v, alpha=0.2)
    assume(pairs > 0)
    torque = np.cross(np.array(x), F).sum(axis=0)
    arm = max(np.linalg.norm(xi) for xi in x) + 1.0
    np.testing.assert_allclose(torque, 0.0, atol=1e-13 * arm * _scale(F))


@SETTINGS
@given(particles)
def test_torque_of_anisotropic_stress_is_the_pair_torques(ps):
    """With an anisotropic stress the total torque is sum over pairs i < j of x_ij x F_ij
    (F_ji = -F_ij), which is not zero in general (next test): eq. 15 does not conserve angular
    momentum then."""
    x, sigma, rho, m, v = ps
    F, pairs = _forces(x, sigma, rho, m, v)
    assume(pairs > 0)
    total = np.cross(np.array(x), F).sum(axis=0)
    n = len(x)
    pair_torque = np.zeros(3)
    for i in range(n):
        for j in range(i + 1, n):
            d, r = _sep(x[i], x[j])
            if _inside(r):
                Fij, _ = _forces([x[i], x[j]], [sigma[i], sigma[j]], [rho[i], rho[j]],
                                 [m[i], m[j]], [v[i], v[j]])
                pair_torque += np.cross(d, Fij[0])
    arm = max(np.linalg.norm(xi) for xi in x) + 1.0
    np.testing.assert_allclose(total, pair_torque, atol=1e-12 * arm * _scale(F))


def test_anisotropic_stress_does_not_conserve_angular_momentum():
    """Two particles on the x axis with a pure shear stress sigma_xy: A . grad W points along y,
    perpendicular to x_ij, and the pair's torque about z is m^2 sigma_xy / rho^2 * 2 |dW/dr| r != 0."""
    x = [(0.0, 0.0, 0.0), (0.8, 0.0, 0.0)]
    shear = (0.0, 0.0, 0.0, 1000.0, 0.0, 0.0)
    F, _ = _forces(x, [shear, shear], [1000.0, 1000.0], [1.0, 1.0], [(0, 0, 0)] * 2, b=0.0)
    np.testing.assert_allclose(F.sum(axis=0), 0.0, atol=1e-15)           # linear: conserved
    torque = np.cross(np.array(x), F).sum(axis=0)
    expected = 2 * 1000.0 / 1000.0**2 * abs(ph.kernel_dwdr(0.8, H)) * 0.8
    assert torque[:2].tolist() == [0.0, 0.0]
    assert math.isclose(abs(torque[2]), expected, rel_tol=1e-12)
