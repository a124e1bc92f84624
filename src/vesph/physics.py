"""Every equation of vesph, written once.

Per-pair and per-particle physics of Xu, Peng & Deng (2015) (eq. N = the paper's numbering, see
docs/numerics.md). Each function is a pure scalar function decorated with ``register_jitable``: it runs as
plain Python (``NUMBA_DISABLE_JIT=1``), inlines into the numba CPU loops of :mod:`vesph.backends.cpu`, and
compiles unchanged as a CUDA device function; the row bodies of :mod:`vesph.rows` are built from
them. No function here allocates or loops over particles.

Conventions: ``i`` is the particle being updated, ``j`` its neighbour; ``x_ij = x_i - x_j``;
``grad_i W_ij = x_ij / r * dW/dr`` (components ``gx, gy, gz``, 1/m^4). Symmetric tensors are passed
as six scalars in the order xx, yy, zz, xy, xz, yz; the velocity gradient ``L_ab = dv_a/dx_b`` as
nine scalars row by row (L_xx, L_xy, L_xz, L_yx, ..., L_zz). SI units throughout.

Precision: every constant is written ``like(x, value)``, the value in the float type of an
argument ``x``, so that a function called with float32 arguments computes in float32 (numba types
a bare literal such as ``1.5`` as float64 and would promote the whole expression to float64, as
``.f64`` instructions on the GPU), and one called with float64 arguments computes bit for bit as
with bare literals (see numerics.precision).
"""

import math

import numpy as np
from numba import types
from numba.extending import overload, register_jitable

from .branchless import floor_of, select
from .fastpow import pow_pos


def like(x, value):
    """``value`` as a float of ``x``'s precision: float32 if x is a float32, else float64."""
    return np.float32(value) if isinstance(x, np.float32) else float(value)


@overload(like)
def _like_typed(x, value):
    # resolved at compile time from numba's type of x; a cast of a constant, so free at run time
    if isinstance(x, types.Float) and x.bitwidth == 32:
        return lambda x, value: np.float32(value)
    return lambda x, value: np.float64(value)

def float_eps(x):
    """The machine epsilon of ``x``'s float type: 2^-23 for a float32, 2^-52 else."""
    return np.float32(np.finfo(np.float32).eps) if isinstance(x, np.float32) else float(np.finfo(np.float64).eps)


@overload(float_eps)
def _float_eps_typed(x):
    if isinstance(x, types.Float) and x.bitwidth == 32:
        return lambda x: np.float32(1.1920929e-07)
    return lambda x: np.float64(2.220446049250313e-16)

# --------------------------------------------------------------------------------------------
# Kernel: 3D cubic spline (Monaghan & Lattanzio 1985), support radius 2h.
#   W(q) = 1/(pi h^3) * { 1 - 1.5 q^2 + 0.75 q^3   (0 <= q < 1)
#                         0.25 (2 - q)^3           (1 <= q < 2)
#                         0                        (q >= 2) },   q = r / h
# --------------------------------------------------------------------------------------------


@register_jitable
def kernel_w(r, h):
    """Cubic spline W(r, h) in 1/m^3."""
    q = r / h
    one = like(q, 1.0)
    two = like(q, 2.0)
    sigma = one / (like(q, math.pi) * h * h * h)
    t = two - q
    near = sigma * (one - like(q, 1.5) * q * q + like(q, 0.75) * q * q * q)
    far = sigma * like(q, 0.25) * t * t * t
    # selects, not branches: the pair loops vectorise (vesph.branchless)
    return select(q < one, near, select(q < two, far, like(q, 0.0)))


@register_jitable
def kernel_dwdr(r, h):
    """Radial derivative dW/dr of the cubic spline in 1/m^4 (<= 0)."""
    q = r / h
    one = like(q, 1.0)
    two = like(q, 2.0)
    sigma = one / (like(q, math.pi) * h * h * h * h)
    t = two - q
    near = sigma * (like(q, -3.0) * q + like(q, 2.25) * q * q)
    far = -sigma * like(q, 0.75) * t * t
    return select(q < one, near, select(q < two, far, like(q, 0.0)))


@register_jitable
def pair_distance(r, h):
    """r (m), or 2h where r = 0 (two particles on one point): there the kernel, its gradient and
    so every pair term are 0, without a branch in the pair loop (grad W = dW/dr x_ij / r is 0 / 0
    at r = 0). The loops that do not skip the Verlet skin's pairs take it (rows.shifting_row)."""
    return select(r == like(r, 0.0), like(r, 2.0) * h, r)


@register_jitable
def kernel_gradient(dx, dy, dz, r, h):
    """grad_i W_ij for x_ij = (dx, dy, dz) at distance r > 0, in 1/m^4."""
    f = kernel_dwdr(r, h) / r
    return f * dx, f * dy, f * dz


# --------------------------------------------------------------------------------------------
# Per-particle algebra
# --------------------------------------------------------------------------------------------


@register_jitable
def eos_pressure(rho, rho0, c):
    """Linear equation of state (eq. 8): p = c^2 (rho - rho0), Pa."""
    return c * c * (rho - rho0)


@register_jitable
def eos_density(p, rho0, c):
    """The inverse of eq. 8: the density of pressure p, rho = rho0 + p / c^2, kg/m^3."""
    return rho0 + p / (c * c)


@register_jitable
def total_stress(p, txx, tyy, tzz, txy, txz, tyz, eta_s,
                 lxx, lxy, lxz, lyx, lyy, lyz, lzx, lzy, lzz):
    """Total stress (eq. 3): sigma = -p I + 2 eta_s d + tau, d = (L + L^T)/2. Six components, Pa."""
    two = like(p, 2.0)
    return (-p + two * eta_s * lxx + txx,
            -p + two * eta_s * lyy + tyy,
            -p + two * eta_s * lzz + tzz,
            eta_s * (lxy + lyx) + txy,
            eta_s * (lxz + lzx) + txz,
            eta_s * (lyz + lzy) + tyz)


@register_jitable
def _tensile_part(s, b, inv_rho2):
    # eq. 14, one component: R = -b sigma / rho^2 where sigma > 0, else 0
    if s > like(s, 0.0):
        return -b * s * inv_rho2
    return like(s, 0.0)


@register_jitable
def artificial_stress(sxx, syy, szz, sxy, sxz, syz, rho, b, b_shear):
    """Simplified artificial stress tensor R (eq. 14), component by component, in m^2/s^2 * kg/m^3 / (kg/m^3)^2.

    b for the normal components xx, yy, zz; b_shear for xy, xz, yz: b_shear = b is eq. 14
    (numerics.artificial_stress_components = "all"), b_shear = 0 leaves the shear stress alone
    ("normal").
    """
    inv_rho2 = like(rho, 1.0) / (rho * rho)
    return (_tensile_part(sxx, b, inv_rho2), _tensile_part(syy, b, inv_rho2),
            _tensile_part(szz, b, inv_rho2), _tensile_part(sxy, b_shear, inv_rho2),
            _tensile_part(sxz, b_shear, inv_rho2), _tensile_part(syz, b_shear, inv_rho2))


# --------------------------------------------------------------------------------------------
# Constitutive models: d tau/dt of the polymer stress tau (Pa/s) for a velocity gradient L, one
# pure function per model (docs/numerics.md, "Constitutive models"), chosen by fluid.model.
# tau is the state vesph integrates for every model; the FENE models' conformation tensor c is
# computed from tau where it is needed. Upper-convected derivative:
#   tau_nabla = d tau/dt - L tau - tau L^T   (d/dt the material derivative of a moving particle)
# --------------------------------------------------------------------------------------------


@register_jitable
def convected_part(txx, tyy, tzz, txy, txz, tyz, lxx, lxy, lxz, lyx, lyy, lyz, lzx, lzy, lzz):
    """L A + A L^T of a symmetric A (six components, xx, yy, zz, xy, xz, yz) and a 3x3 L (nine,
    row by row): the upper-convected part of d A/dt. With L = D (symmetric), D A + A D, the
    Gordon-Schowalter slip term."""
    # (L A)_ab = L_ac A_cb ; the result is (L A) + (L A)^T
    a_xx = lxx * txx + lxy * txy + lxz * txz
    a_yy = lyx * txy + lyy * tyy + lyz * tyz
    a_zz = lzx * txz + lzy * tyz + lzz * tzz
    a_xy = lxx * txy + lxy * tyy + lxz * tyz   # (L A)_xy
    a_yx = lyx * txx + lyy * txy + lyz * txz   # (L A)_yx
    a_xz = lxx * txz + lxy * tyz + lxz * tzz
    a_zx = lzx * txx + lzy * txy + lzz * txz
    a_yz = lyx * txz + lyy * tyz + lyz * tzz
    a_zy = lzx * txy + lzy * tyy + lzz * tyz
    two = like(txx, 2.0)
    return (two * a_xx, two * a_yy, two * a_zz, a_xy + a_yx, a_xz + a_zx, a_yz + a_zy)


@register_jitable
def _slip_part(txx, tyy, tzz, txy, txz, tyz, lxx, lxy, lxz, lyx, lyy, lyz, lzx, lzy, lzz):
    """D tau + tau D, D = (L + L^T) / 2: the Gordon-Schowalter term (six components)."""
    half = like(txx, 0.5)
    dxy = half * (lxy + lyx)
    dxz = half * (lxz + lzx)
    dyz = half * (lyz + lzy)
    return convected_part(txx, tyy, tzz, txy, txz, tyz, lxx, dxy, dxz, dxy, lyy, dyz, dxz, dyz, lzz)


@register_jitable
def _ptt_rate(txx, tyy, tzz, txy, txz, tyz, lxx, lxy, lxz, lyx, lyy, lyz, lzx, lzy, lzz,
              eta_p, lambda1, f, xi):
    """The PTT family for a given f: L tau + tau L^T - xi (D tau + tau D) - f/lambda1 tau
    + (eta_p/lambda1)(L + L^T), Pa/s."""
    k = f / lambda1
    g = eta_p / lambda1
    a = convected_part(txx, tyy, tzz, txy, txz, tyz, lxx, lxy, lxz, lyx, lyy, lyz, lzx, lzy, lzz)
    two = like(txx, 2.0)
    r = (a[0] - k * txx + two * g * lxx,
         a[1] - k * tyy + two * g * lyy,
         a[2] - k * tzz + two * g * lzz,
         a[3] - k * txy + g * (lxy + lyx),
         a[4] - k * txz + g * (lxz + lzx),
         a[5] - k * tyz + g * (lyz + lzy))
    if xi != like(xi, 0.0):
        s = _slip_part(txx, tyy, tzz, txy, txz, tyz, lxx, lxy, lxz, lyx, lyy, lyz, lzx, lzy, lzz)
        r = (r[0] - xi * s[0], r[1] - xi * s[1], r[2] - xi * s[2], r[3] - xi * s[3],
             r[4] - xi * s[4], r[5] - xi * s[5])
    return r


@register_jitable
def ptt_stress_rate(txx, tyy, tzz, txy, txz, tyz,
                    lxx, lxy, lxz, lyx, lyy, lyz, lzx, lzy, lzz,
                    eta_p, lambda1, epsilon, xi):
    """Linear PTT stress rate (eqs. 7, 12), Pa/s; epsilon = 0 is Oldroyd-B, xi = 0 the
    upper-convected form of the paper (fluid.model = "oldroyd-b", "ptt").

    f tau + lambda1 tau_box = 2 eta_p D, tau_box = tau_nabla + xi (D tau + tau D):
    d tau/dt = L tau + tau L^T - xi (D tau + tau D) - f/lambda1 tau + (eta_p/lambda1)(L + L^T),
    f = 1 + (lambda1 epsilon / eta_p) tr tau (Phan-Thien & Tanner 1977; rheoTool guide).
    """
    f = like(txx, 1.0) + (lambda1 * epsilon / eta_p) * (txx + tyy + tzz)
    return _ptt_rate(txx, tyy, tzz, txy, txz, tyz, lxx, lxy, lxz, lyx, lyy, lyz, lzx, lzy, lzz,
                     eta_p, lambda1, f, xi)


@register_jitable
def ptt_exponential_stress_rate(txx, tyy, tzz, txy, txz, tyz,
                                lxx, lxy, lxz, lyx, lyy, lyz, lzx, lzy, lzz,
                                eta_p, lambda1, epsilon, xi):
    """Exponential PTT stress rate, Pa/s (fluid.model = "ptt-exponential"; Phan-Thien 1978).

    As :func:`ptt_stress_rate` with f = exp((lambda1 epsilon / eta_p) tr tau).
    """
    f = math.exp((lambda1 * epsilon / eta_p) * (txx + tyy + tzz))
    return _ptt_rate(txx, tyy, tzz, txy, txz, tyz, lxx, lxy, lxz, lyx, lyy, lyz, lzx, lzy, lzz,
                     eta_p, lambda1, f, xi)


@register_jitable
def giesekus_stress_rate(txx, tyy, tzz, txy, txz, tyz,
                         lxx, lxy, lxz, lyx, lyy, lyz, lzx, lzy, lzz,
                         eta_p, lambda1, alpha):
    """Giesekus stress rate, Pa/s (fluid.model = "giesekus"; Giesekus 1982, Bird et al. 1987).

    tau + lambda1 tau_nabla + (alpha lambda1 / eta_p) tau . tau = 2 eta_p D:
    d tau/dt = L tau + tau L^T - tau/lambda1 - (alpha/eta_p) tau . tau + (eta_p/lambda1)(L + L^T).
    """
    a = convected_part(txx, tyy, tzz, txy, txz, tyz, lxx, lxy, lxz, lyx, lyy, lyz, lzx, lzy, lzz)
    k = like(txx, 1.0) / lambda1
    g = eta_p / lambda1
    m = alpha / eta_p
    two = like(txx, 2.0)
    # (tau . tau)_ab = tau_ac tau_cb
    q_xx = txx * txx + txy * txy + txz * txz
    q_yy = txy * txy + tyy * tyy + tyz * tyz
    q_zz = txz * txz + tyz * tyz + tzz * tzz
    q_xy = txx * txy + txy * tyy + txz * tyz
    q_xz = txx * txz + txy * tyz + txz * tzz
    q_yz = txy * txz + tyy * tyz + tyz * tzz
    return (a[0] - k * txx - m * q_xx + two * g * lxx,
            a[1] - k * tyy - m * q_yy + two * g * lyy,
            a[2] - k * tzz - m * q_zz + two * g * lzz,
            a[3] - k * txy - m * q_xy + g * (lxy + lyx),
            a[4] - k * txz - m * q_xz + g * (lxz + lzx),
            a[5] - k * tyz - m * q_yz + g * (lyz + lzy))


@register_jitable
def fene_p_conformation(txx, tyy, tzz, txy, txz, tyz, eta_p, lambda1, l2):
    """FENE-P conformation c (six components, dimensionless) and f of a polymer stress tau, Pa.

    tau = (eta_p/lambda1)(f c - a I), f = L^2/(L^2 - tr c), a = L^2/(L^2 - 3) (l2 = L^2), so
    f c = a I + (lambda1/eta_p) tau; with S = tr(f c) = 3 a + (lambda1/eta_p) tr tau,
    f tr c = S gives f = (L^2 + S)/L^2. Returns (c_xx, ..., c_yz, f).
    """
    one = like(txx, 1.0)
    a = l2 / (l2 - like(txx, 3.0))
    b = lambda1 / eta_p
    s = like(txx, 3.0) * a + b * (txx + tyy + tzz)
    f = (l2 + s) / l2
    inv = one / f
    return ((a + b * txx) * inv, (a + b * tyy) * inv, (a + b * tzz) * inv,
            b * txy * inv, b * txz * inv, b * tyz * inv, f)


@register_jitable
def fene_p_stress_rate(txx, tyy, tzz, txy, txz, tyz,
                       lxx, lxy, lxz, lyx, lyy, lyz, lzx, lzy, lzz,
                       eta_p, lambda1, l2):
    """FENE-P stress rate, Pa/s (fluid.model = "fene-p"; Bird, Dotson & Johnson 1980, in the
    normalised form of the rheoTool guide), l2 = L^2 > 3.

    lambda1 c_nabla = -(f c - a I), tau = (eta_p/lambda1)(f c - a I), f = L^2/(L^2 - tr c),
    a = L^2/(L^2 - 3): c_nabla = -tau/eta_p, and
    d tau/dt = (eta_p/lambda1)(f dc/dt + c df/dt), df/dt = (f^2/L^2) tr(dc/dt).
    c (from tau, :func:`fene_p_conformation`) is I at rest; eta_p is the zero-shear viscosity.
    """
    c = fene_p_conformation(txx, tyy, tzz, txy, txz, tyz, eta_p, lambda1, l2)
    f = c[6]
    u = convected_part(c[0], c[1], c[2], c[3], c[4], c[5],
                       lxx, lxy, lxz, lyx, lyy, lyz, lzx, lzy, lzz)
    k = like(txx, 1.0) / eta_p
    dc = (u[0] - k * txx, u[1] - k * tyy, u[2] - k * tzz, u[3] - k * txy, u[4] - k * txz,
          u[5] - k * tyz)
    df = f * f / l2 * (dc[0] + dc[1] + dc[2])
    g = eta_p / lambda1
    return (g * (f * dc[0] + c[0] * df), g * (f * dc[1] + c[1] * df), g * (f * dc[2] + c[2] * df),
            g * (f * dc[3] + c[3] * df), g * (f * dc[4] + c[4] * df), g * (f * dc[5] + c[5] * df))


@register_jitable
def fene_cr_conformation(txx, tyy, tzz, txy, txz, tyz, eta_p, lambda1, l2):
    """FENE-CR conformation c (six components) and f of a polymer stress tau, Pa.

    tau = (eta_p/lambda1) f (c - I), f = L^2/(L^2 - tr c): with T = (lambda1/eta_p) tr tau,
    f = (L^2 + T)/(L^2 - 3) and c = I + (lambda1/(eta_p f)) tau. Returns (c_xx, ..., c_yz, f).
    """
    one = like(txx, 1.0)
    b = lambda1 / eta_p
    f = (l2 + b * (txx + tyy + tzz)) / (l2 - like(txx, 3.0))
    bf = b / f
    return (one + bf * txx, one + bf * tyy, one + bf * tzz, bf * txy, bf * txz, bf * tyz, f)


@register_jitable
def fene_cr_stress_rate(txx, tyy, tzz, txy, txz, tyz,
                        lxx, lxy, lxz, lyx, lyy, lyz, lzx, lzy, lzz,
                        eta_p, lambda1, l2):
    """FENE-CR stress rate, Pa/s (fluid.model = "fene-cr"; Chilcott & Rallison 1988, the form
    of the rheoTool guide), l2 = L^2 > 3.

    lambda1 c_nabla = -f (c - I), tau = (eta_p/lambda1) f (c - I), f = L^2/(L^2 - tr c):
    d tau/dt = (eta_p/lambda1) f dc/dt + tau (df/dt)/f, df/dt = (f^2/L^2) tr(dc/dt).
    """
    c = fene_cr_conformation(txx, tyy, tzz, txy, txz, tyz, eta_p, lambda1, l2)
    f = c[6]
    one = like(txx, 1.0)
    u = convected_part(c[0], c[1], c[2], c[3], c[4], c[5],
                       lxx, lxy, lxz, lyx, lyy, lyz, lzx, lzy, lzz)
    k = f / lambda1
    dc = (u[0] - k * (c[0] - one), u[1] - k * (c[1] - one), u[2] - k * (c[2] - one),
          u[3] - k * c[3], u[4] - k * c[4], u[5] - k * c[5])
    h = f / l2 * (dc[0] + dc[1] + dc[2])          # (df/dt) / f
    g = eta_p / lambda1 * f
    return (g * dc[0] + h * txx, g * dc[1] + h * tyy, g * dc[2] + h * tzz,
            g * dc[3] + h * txy, g * dc[4] + h * txz, g * dc[5] + h * tyz)


# --------------------------------------------------------------------------------------------
# Log-conformation (numerics.stress_formulation = "log-conformation"; Fattal & Kupferman 2004):
# the state integrated is psi = log c, c = R diag(w) R^T; tau follows from c = exp(psi)
# --------------------------------------------------------------------------------------------


@register_jitable
def _jacobi_rotation(app, aqq, apq):
    """(c, s, t) of the Jacobi rotation in the (p, q) plane that zeros a_pq (Numerical Recipes,
    section 11.1): theta = (a_qq - a_pp)/(2 a_pq), t = sgn(theta)/(|theta| + sqrt(theta^2 + 1))."""
    one = like(app, 1.0)
    theta = (aqq - app) / (like(app, 2.0) * apq)
    t = one / (abs(theta) + math.sqrt(theta * theta + one))
    if theta < like(app, 0.0):
        t = -t
    c = one / math.sqrt(t * t + one)
    return c, t * c, t


@register_jitable
def symmetric_eigen(a00, a11, a22, a01, a02, a12):
    """Eigenvalues and eigenvectors of the symmetric 3x3 A (six components), by cyclic Jacobi
    sweeps: (w0, w1, w2, v00, v01, v02, v10, v11, v12, v20, v21, v22) with A = V diag(w) V^T,
    column k of V (v0k, v1k, v2k) the unit eigenvector of w_k. Scalars only (a GPU thread's
    registers); converges quadratically, to round-off in 4-6 sweeps (at most 12)."""
    one = like(a00, 1.0)
    zero = like(a00, 0.0)
    v00, v01, v02 = one, zero, zero
    v10, v11, v12 = zero, one, zero
    v20, v21, v22 = zero, zero, one
    eps = float_eps(a00)
    for _ in range(12):
        off = abs(a01) + abs(a02) + abs(a12)
        if off <= eps * eps * (abs(a00) + abs(a11) + abs(a22)) or off == zero:
            break
        if a01 != zero:                       # plane (0, 1); the third row/column is 2
            c, s, t = _jacobi_rotation(a00, a11, a01)
            a00 -= t * a01
            a11 += t * a01
            g = a02
            a02 = c * g - s * a12
            a12 = s * g + c * a12
            a01 = zero
            v00, v01 = c * v00 - s * v01, s * v00 + c * v01
            v10, v11 = c * v10 - s * v11, s * v10 + c * v11
            v20, v21 = c * v20 - s * v21, s * v20 + c * v21
        if a02 != zero:                       # plane (0, 2); the third is 1
            c, s, t = _jacobi_rotation(a00, a22, a02)
            a00 -= t * a02
            a22 += t * a02
            g = a01
            a01 = c * g - s * a12
            a12 = s * g + c * a12
            a02 = zero
            v00, v02 = c * v00 - s * v02, s * v00 + c * v02
            v10, v12 = c * v10 - s * v12, s * v10 + c * v12
            v20, v22 = c * v20 - s * v22, s * v20 + c * v22
        if a12 != zero:                       # plane (1, 2); the third is 0
            c, s, t = _jacobi_rotation(a11, a22, a12)
            a11 -= t * a12
            a22 += t * a12
            g = a01
            a01 = c * g - s * a02
            a02 = s * g + c * a02
            a12 = zero
            v01, v02 = c * v01 - s * v02, s * v01 + c * v02
            v11, v12 = c * v11 - s * v12, s * v11 + c * v12
            v21, v22 = c * v21 - s * v22, s * v21 + c * v22
    return a00, a11, a22, v00, v01, v02, v10, v11, v12, v20, v21, v22


@register_jitable
def spectral_compose(e, g0, g1, g2):
    """V diag(g) V^T (six components) for the eigenvectors of e = symmetric_eigen(...)."""
    v00, v01, v02, v10, v11, v12, v20, v21, v22 = e[3], e[4], e[5], e[6], e[7], e[8], e[9], e[10], e[11]
    return (g0 * v00 * v00 + g1 * v01 * v01 + g2 * v02 * v02,
            g0 * v10 * v10 + g1 * v11 * v11 + g2 * v12 * v12,
            g0 * v20 * v20 + g1 * v21 * v21 + g2 * v22 * v22,
            g0 * v00 * v10 + g1 * v01 * v11 + g2 * v02 * v12,
            g0 * v00 * v20 + g1 * v01 * v21 + g2 * v02 * v22,
            g0 * v10 * v20 + g1 * v11 * v21 + g2 * v12 * v22)


@register_jitable
def _log_divided_difference(wi, wj):
    """(log w_j - log w_i)/(w_j - w_i) for w > 0, by its series where w_i, w_j are close:
    with d = (w_j - w_i)/(w_j + w_i), 2/(w_i + w_j) (1 + d^2/3 + d^4/5 + d^6/7) for |d| < 1e-2."""
    one = like(wi, 1.0)
    ssum = wi + wj
    d = (wj - wi) / ssum
    if abs(d) < like(wi, 1e-2):
        d2 = d * d
        return like(wi, 2.0) / ssum * (one + d2 * (one / like(wi, 3.0)
                                                  + d2 * (one / like(wi, 5.0) + d2 / like(wi, 7.0))))
    return (math.log(wj) - math.log(wi)) / (wj - wi)


@register_jitable
def log_conformation_rate(e, s0, s1, s2, lxx, lxy, lxz, lyx, lyy, lyz, lzx, lzy, lzz):
    """d psi/dt (1/s, six components) of psi = log c (Fattal & Kupferman 2004, eqs. 3.5-3.7 and
    Proposition 4.1) for the eigen-decomposition e = symmetric_eigen(c) and the source of the
    model in the eigenbasis, s_k = g(w_k)/w_k for a model c_nabla = g(c) (g co-axial with c).

    With m = V^T L V: d psi/dt = V P V^T, P_kk = 2 m_kk + s_k and, for k != l,
    P_kl = (w_l m_kl + w_k m_lk) (log w_l - log w_k)/(w_l - w_k) (the rotation Omega psi -
    psi Omega and the extension 2B of the decomposition L = Omega + B + N c^-1).
    """
    w0, w1, w2 = e[0], e[1], e[2]
    v00, v01, v02, v10, v11, v12, v20, v21, v22 = e[3], e[4], e[5], e[6], e[7], e[8], e[9], e[10], e[11]
    # L V, then m = V^T (L V)
    a00 = lxx * v00 + lxy * v10 + lxz * v20
    a01 = lxx * v01 + lxy * v11 + lxz * v21
    a02 = lxx * v02 + lxy * v12 + lxz * v22
    a10 = lyx * v00 + lyy * v10 + lyz * v20
    a11 = lyx * v01 + lyy * v11 + lyz * v21
    a12 = lyx * v02 + lyy * v12 + lyz * v22
    a20 = lzx * v00 + lzy * v10 + lzz * v20
    a21 = lzx * v01 + lzy * v11 + lzz * v21
    a22 = lzx * v02 + lzy * v12 + lzz * v22
    m00 = v00 * a00 + v10 * a10 + v20 * a20
    m01 = v00 * a01 + v10 * a11 + v20 * a21
    m02 = v00 * a02 + v10 * a12 + v20 * a22
    m10 = v01 * a00 + v11 * a10 + v21 * a20
    m11 = v01 * a01 + v11 * a11 + v21 * a21
    m12 = v01 * a02 + v11 * a12 + v21 * a22
    m20 = v02 * a00 + v12 * a10 + v22 * a20
    m21 = v02 * a01 + v12 * a11 + v22 * a21
    m22 = v02 * a02 + v12 * a12 + v22 * a22
    two = like(w0, 2.0)
    p00 = two * m00 + s0
    p11 = two * m11 + s1
    p22 = two * m22 + s2
    p01 = (w1 * m01 + w0 * m10) * _log_divided_difference(w0, w1)
    p02 = (w2 * m02 + w0 * m20) * _log_divided_difference(w0, w2)
    p12 = (w2 * m12 + w1 * m21) * _log_divided_difference(w1, w2)
    # V P V^T
    b00 = p00 * v00 + p01 * v01 + p02 * v02          # (V P) row 0
    b01 = p01 * v00 + p11 * v01 + p12 * v02
    b02 = p02 * v00 + p12 * v01 + p22 * v02
    b10 = p00 * v10 + p01 * v11 + p02 * v12
    b11 = p01 * v10 + p11 * v11 + p12 * v12
    b12 = p02 * v10 + p12 * v11 + p22 * v12
    b20 = p00 * v20 + p01 * v21 + p02 * v22
    b21 = p01 * v20 + p11 * v21 + p12 * v22
    b22 = p02 * v20 + p12 * v21 + p22 * v22
    return (b00 * v00 + b01 * v01 + b02 * v02,
            b10 * v10 + b11 * v11 + b12 * v12,
            b20 * v20 + b21 * v21 + b22 * v22,
            b00 * v10 + b01 * v11 + b02 * v12,
            b00 * v20 + b01 * v21 + b02 * v22,
            b10 * v20 + b11 * v21 + b12 * v22)


@register_jitable
def ptt_log_source(w, trc, lambda1, epsilon, exponential):
    """g(w)/w of the PTT forms in the conformation c = I + (lambda1/eta_p) tau (xi = 0):
    c_nabla = -(f/lambda1)(c - I), f = 1 + epsilon (tr c - 3) or exp(epsilon (tr c - 3)), 1/s."""
    one = like(w, 1.0)
    z = epsilon * (trc - like(w, 3.0))
    f = math.exp(z) if exponential else one + z
    return f / lambda1 * (one / w - one)


@register_jitable
def giesekus_log_source(w, lambda1, alpha):
    """g(w)/w of Giesekus in c = I + (lambda1/eta_p) tau: c_nabla = -((c - I) + alpha (c - I)^2)/lambda1, 1/s."""
    u = w - like(w, 1.0)
    return -(u + alpha * u * u) / (lambda1 * w)


@register_jitable
def fene_p_log_source(w, trc, lambda1, l2):
    """g(w)/w of FENE-P: c_nabla = -(f c - a I)/lambda1, f = L^2/(L^2 - tr c), a = L^2/(L^2 - 3), 1/s."""
    a = l2 / (l2 - like(w, 3.0))
    f = l2 / (l2 - trc)
    return (a / w - f) / lambda1


@register_jitable
def fene_cr_log_source(w, trc, lambda1, l2):
    """g(w)/w of FENE-CR: c_nabla = -f (c - I)/lambda1, f = L^2/(L^2 - tr c), 1/s."""
    one = like(w, 1.0)
    return l2 / (l2 - trc) / lambda1 * (one / w - one)


# --------------------------------------------------------------------------------------------
# Per-pair terms
# --------------------------------------------------------------------------------------------


@register_jitable
def continuity_pair(m_j, vx_ij, vy_ij, vz_ij, gx, gy, gz):
    """Continuity (eq. 9), the j-term of d rho_i/dt = sum_j m_j v_ij . grad_i W_ij, kg/m^3/s."""
    return m_j * (vx_ij * gx + vy_ij * gy + vz_ij * gz)


@register_jitable
def density_diffusion_pair(delta, h, c, rho_i, rho_j, drho_h, vol_j, r, dwdr):
    """delta-SPH density diffusion (Molteni & Colagrossi 2009), the j-term, kg/m^3/s.

    D_i = 2 delta h c sum_j ((rho_j - rho_i) - drho_h) (x_ji . grad_i W_ij) / r^2 V_j, with
    x_ji . grad_i W = -r dW/dr; drho_h = rho^H_j - rho^H_i, the hydrostatic part of the density
    difference (:func:`hydrostatic_density_step`, Fourtakas et al. 2019), or 0 (Molteni &
    Colagrossi's form). Not in the paper: a named option of vesph (numerics.density_diffusion).
    """
    return like(r, 2.0) * delta * h * c * ((rho_j - rho_i) - drho_h) * (-dwdr / r) * vol_j


@register_jitable
def hydrostatic_density_step(rho0, c, g, dx, dy, dz):
    """rho^H_j - rho^H_i = -rho0 g . x_ij / c^2, kg/m^3: the density difference of the hydrostatic
    state (dp/dx = rho0 g, eq. 8) between j and i, x_ij = x_i - x_j = (dx, dy, dz) m, g (3,) m/s^2.
    Taken out of the delta-SPH term (numerics.density_diffusion_hydrostatic), the term no longer
    drives the hydrostatic state away where its sum is one-sided (at a wall, at the free surface):
    the "dynamic density diffusion" of Fourtakas, Dominguez, Vacondio & Rogers (2019)."""
    return -rho0 * (g[0] * dx + g[1] * dy + g[2] * dz) / (c * c)


@register_jitable
def velocity_gradient_pair(vol_j, vx_ji, vy_ji, vz_ji, gx, gy, gz):
    """Velocity gradient (eq. 11), the j-term of L_i^ab = sum_j V_j (v_j - v_i)^a grad_i^b W_ij, 1/s.

    vol_j = m_j / rho_j (m^3). Returns nine components row by row.
    """
    return (vol_j * vx_ji * gx, vol_j * vx_ji * gy, vol_j * vx_ji * gz,
            vol_j * vy_ji * gx, vol_j * vy_ji * gy, vol_j * vy_ji * gz,
            vol_j * vz_ji * gx, vol_j * vz_ji * gy, vol_j * vz_ji * gz)


@register_jitable
def artificial_viscosity_pair(alpha, h, c, rho_i, rho_j, vx_ij, vy_ij, vz_ij, dx, dy, dz):
    """Monaghan (1992) artificial viscosity Pi_ij, m^5/(kg s^2): it enters dv_i/dt as -m_j Pi_ij grad_i W_ij.

    Pi_ij = -alpha c h (v_ij . x_ij) / (rho_ij (r^2 + 0.01 h^2)) for approaching pairs (v_ij . x_ij < 0),
    else 0; rho_ij = (rho_i + rho_j) / 2. Not in the paper: numerics.artificial_viscosity = alpha.
    """
    # min(v_ij . x_ij, 0), not a branch on its sign: the loops that call it vectorise
    vr = min(vx_ij * dx + vy_ij * dy + vz_ij * dz, like(dx, 0.0))
    r2 = dx * dx + dy * dy + dz * dz
    return -alpha * c * h * vr / (like(vr, 0.5) * (rho_i + rho_j) * (r2 + like(vr, 0.01) * h * h))


@register_jitable
def laplacian_viscosity_pair(m_j, eta_s, h, rho_i, rho_j, dx, dy, dz, gx, gy, gz):
    """The factor F of the solvent's viscous force of the pair in Morris, Fox & Zhu (1997)'s form,
    dv_i/dt += F v_ij, 1/s (F <= 0: it pulls v_i towards v_j):

        F = m_j (eta_i + eta_j) / (rho_i rho_j) (x_ij . grad_i W_ij) / (r^2 + 0.01 h^2),

    eta_i = eta_j = eta_s (Pa s). A second derivative of v from one kernel gradient: it damps
    the shortest (2 dx) modes, which the divergence of eta_s (L + L^T) with L from the same
    gradient does not see (numerics.solvent_viscosity = "laplacian", docs/numerics.md)."""
    xg = dx * gx + dy * gy + dz * gz
    r2 = dx * dx + dy * dy + dz * dz
    return m_j * (eta_s + eta_s) / (rho_i * rho_j) * xg / (r2 + like(h, 0.01) * h * h)


@register_jitable
def artificial_stress_factor(w_ij, w_dx, n):
    """f_ij^n of eq. 13: (W_ij / W(dx, h))^n, dimensionless, for W_ij > 0 (r < 2h); through
    :func:`vesph.fastpow.pow_pos` (no libm call on the CPU, so that the pair loops vectorise)."""
    return pow_pos(w_ij / w_dx, n)


@register_jitable
def momentum_pair(m_j,
                  axx, ayy, azz, axy, axz, ayz,
                  gx, gy, gz):
    """Momentum (eq. 15), the j-term m_j A . grad_i W_ij, m/s^2.

    A = sigma_i/rho_i^2 + sigma_j/rho_j^2 + f_ij^n (R_i + R_j), assembled by the caller with
    :func:`pair_stress`; (A . g)^a = A^ab g^b.
    """
    return (m_j * (axx * gx + axy * gy + axz * gz),
            m_j * (axy * gx + ayy * gy + ayz * gz),
            m_j * (axz * gx + ayz * gy + azz * gz))


@register_jitable
def pair_stress(si, sj, ri, rj, fn):
    """A = s_i + s_j + fn (R_i + R_j) for one component (s = sigma / rho^2), m^2/s^2 / (kg/m^3)."""
    return si + sj + fn * (ri + rj)


@register_jitable
def shepard_weight(m_j, rho_j, w_ij):
    """Weight of neighbour j in a Shepard average (eq. 16): (m_j / rho_j) W_ij, dimensionless."""
    return m_j / rho_j * w_ij


@register_jitable
def wetted_share(fluid_sum, wall_sum):
    """The wetted share of a wall particle, 0..1: fluid_sum = sum_j V_j W_ij over its fluid
    neighbours against the part of a full support that is not wall, 1 - wall_sum (wall_sum = the
    same sum over the wall; both scaled so that a full lattice sums to 1). 1 under a fluid at rest,
    less beside the contact line, where the rest of its support is gas; 1 where the wall fills the
    support."""
    free = like(fluid_sum, 1.0) - wall_sum
    if not free > like(fluid_sum, 0.0):
        return like(fluid_sum, 1.0)
    return min(fluid_sum / free, like(fluid_sum, 1.0))


@register_jitable
def wall_shepard_pressure(ps, inv, rho_sum, rho0, c, compression):
    """Pressure of a wall particle, Pa: the Shepard average (eq. 16) ps * inv (ps = sum_j w_j p_j,
    or with numerics.wall_hydrostatic sum_j w_j (p_j + rho_j g . x_wj), inv = 1 / sum_j w_j) and,
    with ``compression`` (numerics.wall_pressure = "shepard-compression"), at least the EOS
    pressure of its summation density rho_sum (kg/m^3, scaled so that a full lattice has rho0)."""
    pw = ps * inv
    if compression:
        pw = max(pw, eos_pressure(rho_sum, rho0, c))
    return pw


@register_jitable
def corrected_gradient(lxx, lxy, lxz, lyx, lyy, lyz, lzx, lzy, lzz,
                       mxx, mxy, mxz, myx, myy, myz, mzx, mzy, mzz, det_min):
    """Kernel gradient correction (Bonet & Lok 1999; Randles & Libersky 1996) of eq. 11, 1/s.

    L = L_raw M^-1 with M_ab = sum_j V_j (x_j - x_i)^a grad_i^b W_ij (the raw operator applied to
    x itself, built with :func:`velocity_gradient_pair`), so that L is exact for linear velocity
    fields also where the kernel is truncated (free surface, wall). Not in the paper: the option
    numerics.gradient_correction. Where det M < det_min (a particle with too few neighbours) the
    raw L is returned unchanged.
    """
    det = (mxx * (myy * mzz - myz * mzy) - mxy * (myx * mzz - myz * mzx)
           + mxz * (myx * mzy - myy * mzx))
    if not det > det_min:
        return lxx, lxy, lxz, lyx, lyy, lyz, lzx, lzy, lzz
    inv = like(det, 1.0) / det
    ixx = (myy * mzz - myz * mzy) * inv
    ixy = (mxz * mzy - mxy * mzz) * inv
    ixz = (mxy * myz - mxz * myy) * inv
    iyx = (myz * mzx - myx * mzz) * inv
    iyy = (mxx * mzz - mxz * mzx) * inv
    iyz = (mxz * myx - mxx * myz) * inv
    izx = (myx * mzy - myy * mzx) * inv
    izy = (mxy * mzx - mxx * mzy) * inv
    izz = (mxx * myy - mxy * myx) * inv
    return (lxx * ixx + lxy * iyx + lxz * izx, lxx * ixy + lxy * iyy + lxz * izy,
            lxx * ixz + lxy * iyz + lxz * izz,
            lyx * ixx + lyy * iyx + lyz * izx, lyx * ixy + lyy * iyy + lyz * izy,
            lyx * ixz + lyy * iyz + lyz * izz,
            lzx * ixx + lzy * iyx + lzz * izx, lzx * ixy + lzy * iyy + lzz * izy,
            lzx * ixz + lzy * iyz + lzz * izz)


@register_jitable
def no_slip_gradient(lxx, lxy, lxz, lyx, lyy, lyz, lzx, lzy, lzz, nx, ny, nz):
    """The velocity gradient (1/s, row by row) at a no-slip, impermeable wall of unit normal n:
    L_w = t n^T with t = (I - n n^T) L n, the tangential velocity's derivative along n. On such a
    wall v = 0, so every derivative along the wall vanishes, and so does d(v.n)/dn (the fluid
    cannot enter); what an SPH sum gives beyond that is noise of the wall's discretisation."""
    gx = lxx * nx + lxy * ny + lxz * nz            # (L n)
    gy = lyx * nx + lyy * ny + lyz * nz
    gz = lzx * nx + lzy * ny + lzz * nz
    gn = gx * nx + gy * ny + gz * nz
    tx = gx - gn * nx
    ty = gy - gn * ny
    tz = gz - gn * nz
    return (tx * nx, tx * ny, tx * nz, ty * nx, ty * ny, ty * nz, tz * nx, tz * ny, tz * nz)


@register_jitable
def add9(a, b):
    """Component-wise sum of two 9-tuples: accumulates a velocity gradient over neighbours."""
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3], a[4] + b[4], a[5] + b[5],
            a[6] + b[6], a[7] + b[7], a[8] + b[8])


@register_jitable
def minimum_image(d, period):
    """The difference d (m) along one axis of period ``period`` (m) shifted by whole periods to
    |d| <= period / 2 (the nearest periodic image); ``period`` 0 = not periodic, d unchanged."""
    if period > like(period, 0.0):
        return d - period * like(d, floor_of(d / period + like(d, 0.5)))
    return d


@register_jitable
def separation(x, i, j, period):
    """x_ij = x_i - x_j (m, three components) and its length r, for rows i and j of x (N, 3).

    period (3,) m: the box length of each periodic axis, 0 for the others; along a periodic axis
    x_ij is the nearest image's (:func:`minimum_image`).
    """
    dx = minimum_image(x[i, 0] - x[j, 0], period[0])
    dy = minimum_image(x[i, 1] - x[j, 1], period[1])
    dz = minimum_image(x[i, 2] - x[j, 2], period[2])
    return dx, dy, dz, math.sqrt(dx * dx + dy * dy + dz * dz)


# --------------------------------------------------------------------------------------------
# Surface tension (fluid.surface_tension, wall.contact_angle; docs/numerics.md, "Surface tension"):
# a continuum surface force (Brackbill, Kothe & Zemach 1992) in the free-surface form that
# balances vesph's own pressure sum at the surface, with Brackbill's contact-angle condition
# --------------------------------------------------------------------------------------------


@register_jitable
def unit_vector(nx, ny, nz):
    """n / |n| for |n| > 0."""
    inv = like(nx, 1.0) / math.sqrt(nx * nx + ny * ny + nz * nz)
    return nx * inv, ny * inv, nz * inv


@register_jitable
def wall_frame(nx, ny, nz, wx, wy, wz):
    """(ex, ey, ez, tx, ty, tz, |t|) for a vector n at a particle next to the wall: e = w / |w|,
    the wall's unit normal into the fluid (w of any length), and t = n - (n . e) e, the part of n
    along the wall; all 0 where |w| = 0."""
    z = like(nx, 0.0)
    w = math.sqrt(wx * wx + wy * wy + wz * wz)
    if not w > z:
        return z, z, z, z, z, z, z
    ex = wx / w
    ey = wy / w
    ez = wz / w
    nw = nx * ex + ny * ey + nz * ez
    tx = nx - nw * ex
    ty = ny - nw * ey
    tz = nz - nw * ez
    return ex, ey, ez, tx, ty, tz, math.sqrt(tx * tx + ty * ty + tz * tz)


@register_jitable
def contact_angle_normal(nx, ny, nz, wx, wy, wz, cos_theta, sin_theta):
    """The unit outward normal of the free surface (n / |n|, |n| > 0) at a particle next to the
    wall, turned to the static contact angle theta (Brackbill et al. 1992): t sin theta +
    n_w cos theta, with n_w = w / |w| the wall's normal into the fluid and t the unit part of
    n / |n| along the wall (:func:`wall_frame`). Where n has no part along the wall (|t| < 1e-3)
    or there is no wall (w = 0) it stays n / |n|."""
    ux, uy, uz = unit_vector(nx, ny, nz)
    ex, ey, ez, tx, ty, tz, t = wall_frame(ux, uy, uz, wx, wy, wz)
    if not t > like(t, 1e-3):
        return ux, uy, uz
    s = sin_theta / t
    return tx * s + ex * cos_theta, ty * s + ey * cos_theta, tz * s + ez * cos_theta


@register_jitable
def contact_cos_at_height(cos_theta, z, kappa):
    """The cosine of the contact angle that a particle a height z (m) above the wall's surface
    takes, so that the normal it is turned to is the surface's at that height: on a spherical cap
    of contact angle theta and mean curvature kappa = 2 / R_s (1/m) the outward normal's
    elevation from the wall's plane has sine cos(theta) + z / R_s, which is cos(theta) +
    z kappa / 2 (clipped to [-1, 1]). At z = 0 it is cos(theta), Brackbill's wall condition."""
    one = like(cos_theta, 1.0)
    return min(max(cos_theta + z * kappa * like(cos_theta, 0.5), -one), one)


@register_jitable
def hoffman(x):
    """Hoffman's function, rad: the dynamic contact angle of x >= 0 in Kistler's (1993) fit of
    Hoffman's (1975) data, arccos(1 - 2 tanh(5.16 (x / (1 + 1.31 x^0.99))^0.706)); 0 at x = 0,
    increasing to pi."""
    z = like(x, 0.0)
    x = max(x, z)
    y = x / (like(x, 1.0) + like(x, 1.31) * x ** like(x, 0.99))
    return math.acos(like(x, 1.0) - like(x, 2.0) * math.tanh(like(x, 5.16) * y ** like(x, 0.706)))


@register_jitable
def contact_line_speed(nx, ny, nz, wx, wy, wz, vx, vy, vz):
    """The speed (m/s) of fluid velocity v along t, the unit part of the surface normal n along the
    wall (w: the wall's normal into the fluid, any length; :func:`wall_frame`): > 0 where the
    contact line advances (the fluid moves towards the gas), < 0 where it recedes; 0 where n has
    no part along the wall."""
    ex, ey, ez, tx, ty, tz, t = wall_frame(nx, ny, nz, wx, wy, wz)
    if not t > like(t, 1e-3) * math.sqrt(nx * nx + ny * ny + nz * nz):
        return like(nx, 0.0)
    return (vx * tx + vy * ty + vz * tz) / t


@register_jitable
def dynamic_contact_angle(ca, x_advancing, x_receding):
    """Kistler's (1993) dynamic contact angle, rad, at the capillary number ca = eta U / sigma of
    the contact line (U > 0 advancing): hoffman(ca + x_advancing) where it advances and
    pi - hoffman(-ca + x_receding) where it recedes, with x_advancing = hoffman^-1(theta_e) and
    x_receding = hoffman^-1(pi - theta_e) (params.hoffman_inverse); theta_e at ca = 0."""
    z = like(ca, 0.0)
    advancing = hoffman(max(ca, z) + x_advancing)
    receding = like(ca, math.pi) - hoffman(max(-ca, z) + x_receding)
    return select(ca >= z, advancing, receding)


@register_jitable
def surface_curvature(kappa, depth, kbar):
    """The curvature at the surface, 1/m, of a curvature kappa (1/m) estimated depth (m) inside
    it: kappa / (1 + depth kbar / 2), with kbar = kappa the mean curvature 2 / r of a sphere
    followed outward from r to r + depth (concave, kappa < 0, likewise); the denominator is kept
    >= 1/2. kbar: kappa followed over a few capillary times (:func:`followed_curvature`), so that
    a shape held that long is taken out as a sphere and a faster change keeps its denominator,
    the slope d/dkappa that gives the n = 2 mode its stiffness (docs/numerics.md)."""
    d = like(kappa, 1.0) + like(kappa, 0.5) * depth * kbar
    return kappa / max(d, like(kappa, 0.5))


@register_jitable
def followed_curvature(kbar, kappa, rate):
    """kbar (1/m) moved towards this step's curvature kappa (1/m) by the fraction
    a = min(1, rate k^1.5), k the larger of |kbar| and |kappa|: a = dt / (c sqrt(rho0 / (sigma
    k^3))), one step of a relaxation over c local capillary times, c = numerics.curvature_memory
    (rate = dt sqrt(sigma / rho0) / c, m^1.5; 1e30 at c = 0 gives kappa itself). kbar = 0, a
    particle that had no surface normal the step before, takes kappa."""
    k = max(abs(kbar), abs(kappa))
    a = rate * k * math.sqrt(k)
    if kbar == like(kappa, 0.0) or a >= like(kappa, 1.0):
        return kappa
    return kbar + a * (kappa - kbar)


@register_jitable
def contact_curvature(div_turned, div_raw, depth):
    """The curvature at the surface (1/m) of a contact-line particle: :func:`surface_curvature` of
    div_raw, the divergence of the unturned unit normals (1/m), plus the turn's part
    div_turned - div_raw untouched (no memory: div_raw is its own kbar). The turn to the
    contact angle changes div u by about
    (cos theta_surface - cos theta) / dx, several times a drop's 2 / R; taken out to the surface as
    a whole, kappa / (1 + depth kappa / 2) damped a turn that raises it (theta > 90 degrees) more
    than one that lowers it, so the pull against wetting was 0.72 of Young's and the pull towards
    it 0.97 (a lattice hemisphere, R / dx = 8; 1.00 and 1.07 with this split, docs/numerics.md)."""
    return surface_curvature(div_raw, depth, div_raw) + (div_turned - div_raw)


@register_jitable
def surface_tension_acceleration(sigma, kappa, rho, nx, ny, nz):
    """The surface force on particle i, m/s^2: -2 sigma kappa_i n_i / rho_i.

    n_i = -sum_j V_j grad_i W_ij (1/m, outward, fluid and wall neighbours) is the part of the
    kernel's support that lies outside the fluid; the symmetric pressure sum of eq. 15 pushes a
    particle of uniform pressure P outward by 2 P n_i / rho_i, so this force holds it where
    P = sigma kappa, the Young-Laplace jump, at every depth of the surface layer. kappa: the mean
    curvature at the surface (1/m; 2/R on a sphere, :func:`surface_curvature`), sigma N/m,
    rho kg/m^3."""
    f = -(sigma + sigma) * kappa / rho
    return f * nx, f * ny, f * nz


# --------------------------------------------------------------------------------------------
# The comparison wall of Fang et al. (2006) (wall.boundary = "fang2006", docs/walls.md)
# --------------------------------------------------------------------------------------------


@register_jitable
def mirror_point(x, y, z, dx):
    """The point inside the fluid whose values a wall particle at (x, y, z) takes, m.

    Its reflection (x, y, -z) in the wall plane z = 0; for a particle of the wall-on layer, on
    the plane itself (|z| < dx/2), the point one dx inside, (x, y, dx).
    """
    if abs(z) < like(dx, 0.5) * dx:
        return x, y, dx
    return x, y, -z


@register_jitable
def no_slip_velocity(vx, vy, vz):
    """Velocity of a wall particle whose mirror point moves with v (m/s): -v, so that the
    velocity interpolated halfway between them, on the wall, is zero (no slip)."""
    return -vx, -vy, -vz


@register_jitable
def mirror_gradient(lxx, lxy, lxz, lyx, lyy, lyz, lzx, lzy, lzz):
    """Velocity gradient (1/s, row by row) at a wall particle whose velocity field is the no-slip
    image v_w(x, y, z) = -v(x, y, -z) of the fluid's: d/dx and d/dy change sign, d/dz does not."""
    return -lxx, -lxy, lxz, -lyx, -lyy, lyz, -lzx, -lzy, lzz


@register_jitable
def separation_to(points, k, x, j, period):
    """x_kj = points_k - x_j (m, three components) and its length r, for a point that is not a
    particle; period (3,) m as in :func:`separation` (the nearest image along a periodic axis)."""
    dx = minimum_image(points[k, 0] - x[j, 0], period[0])
    dy = minimum_image(points[k, 1] - x[j, 1], period[1])
    dz = minimum_image(points[k, 2] - x[j, 2], period[2])
    return dx, dy, dz, math.sqrt(dx * dx + dy * dy + dz * dz)



# --------------------------------------------------------------------------------------------
# Artificial stress in the principal axes of sigma (numerics.artificial_stress_frame =
# "principal"): eq. 14 applied to the principal stresses (Gray, Monaghan & Swift 2001)
# --------------------------------------------------------------------------------------------


@register_jitable
def sym3_eigenvalues(a, b, c, d, e, f):
    """Eigenvalues l0 <= l1 <= l2 of the symmetric [[a, d, e], [d, b, f], [e, f, c]]
    (trigonometric closed form, Smith 1961). A matrix whose largest component lies outside
    [1e-12, 1e12] is scaled by it first: its squares would underflow (or overflow) in float32,
    where a particle at rest has sigma / rho^2 of 1e-30 and 0 / 0 in the closed form gave NaN."""
    m = max(max(max(abs(a), abs(b)), max(abs(c), abs(d))), max(abs(e), abs(f)))
    if m == like(a, 0.0):
        return m, m, m
    if m < like(a, 1e-12) or m > like(a, 1e12):
        inv = like(a, 1.0) / m
        l0, l1, l2 = _sym3_eigenvalues(a * inv, b * inv, c * inv, d * inv, e * inv, f * inv)
        return l0 * m, l1 * m, l2 * m
    return _sym3_eigenvalues(a, b, c, d, e, f)


@register_jitable
def _sym3_eigenvalues(a, b, c, d, e, f):
    """:func:`sym3_eigenvalues` of a matrix whose components are of order 1e-12 .. 1e12."""
    p1 = d * d + e * e + f * f
    q = (a + b + c) / like(a, 3.0)
    p2 = (a - q) * (a - q) + (b - q) * (b - q) + (c - q) * (c - q) + like(a, 2.0) * p1
    if p2 <= like(a, 0.0):
        return q, q, q
    p = math.sqrt(p2 / like(a, 6.0))
    ba = (a - q) / p
    bb = (b - q) / p
    bc = (c - q) / p
    bd = d / p
    be = e / p
    bf = f / p
    r = (ba * (bb * bc - bf * bf) - bd * (bd * bc - bf * be) + be * (bd * bf - bb * be)) / like(a, 2.0)
    r = min(max(r, like(a, -1.0)), like(a, 1.0))
    phi = math.acos(r) / like(a, 3.0)
    l2 = q + like(a, 2.0) * p * math.cos(phi)
    l0 = q + like(a, 2.0) * p * math.cos(phi + like(a, 2.0 * math.pi / 3.0))
    return l0, like(a, 3.0) * q - l0 - l2, l2


@register_jitable
def sym3_eigenvector(a, b, c, d, e, f, lam):
    """Unit eigenvector of the symmetric matrix (as in :func:`sym3_eigenvalues`) for a simple
    eigenvalue lam: the largest cross product of two rows of A - lam I."""
    r0x = a - lam
    r0y = d
    r0z = e
    r1x = d
    r1y = b - lam
    r1z = f
    r2x = e
    r2y = f
    r2z = c - lam
    ax = r0y * r1z - r0z * r1y
    ay = r0z * r1x - r0x * r1z
    az = r0x * r1y - r0y * r1x
    bx = r0y * r2z - r0z * r2y
    by = r0z * r2x - r0x * r2z
    bz = r0x * r2y - r0y * r2x
    cx = r1y * r2z - r1z * r2y
    cy = r1z * r2x - r1x * r2z
    cz = r1x * r2y - r1y * r2x
    na = ax * ax + ay * ay + az * az
    nb = bx * bx + by * by + bz * bz
    nc = cx * cx + cy * cy + cz * cz
    if nb > na and nb >= nc:
        ax = bx
        ay = by
        az = bz
        na = nb
    elif nc > na:
        ax = cx
        ay = cy
        az = cz
        na = nc
    z = like(a, 0.0)
    if na <= z:
        return z, z, z
    s = like(a, 1.0) / math.sqrt(na)
    return ax * s, ay * s, az * s


@register_jitable
def principal_artificial_stress(sxx, syy, szz, sxy, sxz, syz, rho, b):
    """Eq. 14 in the principal axes of sigma: R = -b sigma_+ / rho^2, sigma_+ = sum over the
    positive principal stresses l_k of l_k v_k v_k^T (Gray, Monaghan & Swift 2001), six components
    (xx, yy, zz, xy, xz, yz). Frame invariant: eq. 14 component by component acts on sigma_xy only
    where it is positive, which a reflection of the axes does not preserve (a mirror-symmetric
    drop got a net sideways force); this form commutes with rotations and reflections.

    sigma_+ without a full eigen-decomposition: 0 if no l_k > 0 (first by Gershgorin's discs);
    sigma if all are; l2 v2 v2^T if only l2 > 0; sigma - l0 v0 v0^T if only l0 <= 0 (the vector
    of a simple eigenvalue, from cross products, so a double eigenvalue needs no vectors).
    """
    z = like(rho, 0.0)
    k = -b / (rho * rho)
    if (sxx + abs(sxy) + abs(sxz) <= z and syy + abs(sxy) + abs(syz) <= z
            and szz + abs(sxz) + abs(syz) <= z):
        return z, z, z, z, z, z
    l0, l1, l2 = sym3_eigenvalues(sxx, syy, szz, sxy, sxz, syz)
    if l2 <= z:
        return z, z, z, z, z, z
    if l0 > z:
        return k * sxx, k * syy, k * szz, k * sxy, k * sxz, k * syz
    if l1 <= z:       # one positive principal stress
        vx, vy, vz = sym3_eigenvector(sxx, syy, szz, sxy, sxz, syz, l2)
        c = k * l2
        return c * vx * vx, c * vy * vy, c * vz * vz, c * vx * vy, c * vx * vz, c * vy * vz
    vx, vy, vz = sym3_eigenvector(sxx, syy, szz, sxy, sxz, syz, l0)   # two positive
    return (k * (sxx - l0 * vx * vx), k * (syy - l0 * vy * vy), k * (szz - l0 * vz * vz),
            k * (sxy - l0 * vx * vy), k * (sxz - l0 * vx * vz), k * (syz - l0 * vy * vz))


# --------------------------------------------------------------------------------------------
# Particle shifting (numerics.shifting): Sun et al. (2017), with the free-surface treatment of
# Lind et al. (2012) / Sun et al. (2017): the normal part removed near the surface
# --------------------------------------------------------------------------------------------

SHIFT_R = 0.2           # R of the anti-clumping term R (W_ij / W(dx))^4 (Sun et al. 2017)
SHIFT_SURFACE = 0.75    # lambda below this: near the free surface, the normal part of dr removed
SHIFT_FREE = 0.4        # lambda below this: a free (splash) particle, not shifted
SHIFT_MAX = 0.1         # |dr| at most this times dx per step


@register_jitable
def shifting_weight(w_ij, w_dx):
    """1 + R (W_ij / W(dx))^4 of Sun et al. (2017), dimensionless (R = SHIFT_R)."""
    f = w_ij / w_dx
    f = f * f
    return like(w_ij, 1.0) + like(w_ij, SHIFT_R) * f * f


@register_jitable
def surface_shift(ux, uy, uz, lam, cx, cy, cz, dx):
    """The shift (m) of a particle from its bulk shift u = -D sum_j V_j (1 + R f^4) grad_i W_ij:
    0 where lam (the smallest eigenvalue of the symmetric part of sum_j V_j x_ji (x) grad_i W_ij;
    1 in a full support) < SHIFT_FREE (a free particle); where lam < SHIFT_SURFACE, u less its
    part along the surface normal n = -grad C / |grad C| (grad C = (cx, cy, cz) = sum_j V_j
    grad_i W_ij); |u| at most SHIFT_MAX dx."""
    z = like(dx, 0.0)
    if lam < like(dx, SHIFT_FREE):
        return z, z, z
    if lam < like(dx, SHIFT_SURFACE):
        cn = math.sqrt(cx * cx + cy * cy + cz * cz)
        if cn > z:
            nx = -cx / cn
            ny = -cy / cn
            nz = -cz / cn
            un = ux * nx + uy * ny + uz * nz
            ux -= un * nx
            uy -= un * ny
            uz -= un * nz
    u = math.sqrt(ux * ux + uy * uy + uz * uz)
    umax = like(dx, SHIFT_MAX) * dx
    if u > umax:
        s = umax / u
        ux *= s
        uy *= s
        uz *= s
    return ux, uy, uz
