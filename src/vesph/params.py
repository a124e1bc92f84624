"""Named, typed parameters of the passes, resolved once from a case.

The passes of :mod:`vesph.rows` take a handful of these tuples instead of thirty positional
arguments. They are ``typing.NamedTuple`` classes, which numba types as named tuples on both
backends (the CPU's njit and the CUDA kernels), so a row reads ``mat.rho0`` or ``st.rho[i]``.
Float fields hold values of the run's float type (numerics.precision), so that a float32 run
computes in float32 throughout; flags are Python bools.

Groups:

* :class:`State`  the particle arrays (N rows: fluid, then wall-on, then wall-out).
* :class:`Rates`  the time derivatives of the fluid (and of the wall-on polymer stress).
* :class:`Material` the fluid (eqs. 3, 7, 8).
* :class:`Kernel` the smoothing kernel and the particle mass.
* :class:`Options` the numerical options of :mod:`vesph.case` ``[numerics]`` as numbers and flags.
* :class:`Shift`  the particle shifting of numerics.shifting.
* :class:`Geometry` the periodic box and the body force.
* :class:`Walls`  the improved wall's fixed arrays (links, normals, static sums).
* :class:`Neighbours` a compressed neighbour list: row i's neighbours are nbr[start[i]:start[i+1]].
"""

import math
from typing import NamedTuple

import numpy as np


class State(NamedTuple):
    """x (N, 3) m, v (N, 3) m/s, rho (N,) kg/m^3, p (N,) Pa, tau (N, 6) Pa (xx, yy, zz, xy, xz, yz),
    L (N, 9) 1/s (dv_a/dx_b row by row), s (N, 6) sigma/rho^2, R (N, 6) eq. 14, has_tension (N,) bool."""
    x: np.ndarray
    v: np.ndarray
    rho: np.ndarray
    p: np.ndarray
    tau: np.ndarray
    L: np.ndarray
    s: np.ndarray
    R: np.ndarray
    has_tension: np.ndarray


class Rates(NamedTuple):
    """dv (nf, 3) m/s^2, drho (n_rows,) kg/m^3/s, dtau (nf, 6) Pa/s, dtau_wall (n_wall_on or 0, 6) Pa/s."""
    dv: np.ndarray
    drho: np.ndarray
    dtau: np.ndarray
    dtau_wall: np.ndarray


class Material(NamedTuple):
    """rho0 kg/m^3, c m/s (eq. 8), eta_s Pa s (the solvent viscosity of eq. 3: eta_s + eta_p for a
    Newtonian fluid), eta_p Pa s, lambda1 s, epsilon (eq. 7; PTT, both forms), model (which
    stress-rate function of :mod:`vesph.physics`: one of the MODEL_* codes, from fluid.model),
    alpha (Giesekus mobility), l2 (FENE extensibility L^2), xi (PTT Gordon-Schowalter slip)."""
    rho0: float
    c: float
    eta_s: float
    eta_p: float
    lambda1: float
    epsilon: float
    model: int = 0
    alpha: float = 0.0
    l2: float = 0.0
    xi: float = 0.0


# fluid.model -> Material.model: the stress-rate function a row calls (vesph.rows.polymer_stress_rate);
# "oldroyd-b" is the linear PTT function with epsilon = 0
MODEL_PTT = 0
MODEL_PTT_EXPONENTIAL = 1
MODEL_GIESEKUS = 2
MODEL_FENE_P = 3
MODEL_FENE_CR = 4
MODEL_CODES = {"newtonian": MODEL_PTT, "oldroyd-b": MODEL_PTT, "ptt": MODEL_PTT,
               "ptt-exponential": MODEL_PTT_EXPONENTIAL, "giesekus": MODEL_GIESEKUS,
               "fene-p": MODEL_FENE_P, "fene-cr": MODEL_FENE_CR}


def material_of(fluid, sound_speed, eta_solvent, dtype) -> Material:
    """The :class:`Material` of a case's [fluid] section, floats in ``dtype``."""
    t = dtype
    return Material(rho0=t(fluid.rho0), c=t(sound_speed), eta_s=t(eta_solvent),
                    eta_p=t(fluid.eta_p), lambda1=t(fluid.lambda1), epsilon=t(fluid.epsilon),
                    model=MODEL_CODES[fluid.model], alpha=t(fluid.alpha), l2=t(fluid.L2),
                    xi=t(fluid.xi))


class Kernel(NamedTuple):
    """h m, mass kg (every particle), w_dx = W(dx, h) 1/m^3, n_exp of eq. 13 and sum_scale: the
    factor rho0 / sum_j m W_ij of a full lattice that scales a summation density to rho0 there."""
    h: float
    mass: float
    w_dx: float
    n_exp: float
    sum_scale: float


class Options(NamedTuple):
    """The [numerics] switches as the passes need them.

    delta: density diffusion; alpha: artificial viscosity; b, b_shear: eq. 14 on the normal and
    shear components; det_min: the gradient correction's threshold; use_art: b > 0;
    wall_tension: fluid-wall pairs see negative pressures; correct: gradient correction;
    wall_gradient: wall-on L (wall_viscous = "wall-gradient"); wall_compression: wall_pressure =
    "shepard-compression"; shepard_tau: the wall-on tau is the Shepard average (else state of
    its own, wall_polymer_stress = "constitutive"); wall_hydrostatic, diffusion_hydrostatic: the
    hydrostatic terms of the wall pressure and of the density diffusion (numerics.wall_hydrostatic,
    numerics.density_diffusion_hydrostatic); wall_no_slip: the wall-on L is its no-slip part
    (numerics.wall_no_slip_gradient); polymer: a polymer stress (not Newtonian);
    clip_negative: negative_pressure = "clip"; kick_rho: continuity density; principal: eq. 14
    in the principal axes of sigma (artificial_stress_frame = "principal"); wall_own_velocity: wall
    neighbours enter continuity and the artificial viscosity with v = 0
    (numerics.wall_velocity_continuity = "wall"); solvent_laplacian: the solvent's viscous force
    in Morris et al. (1997)'s pair form, not in sigma (numerics.solvent_viscosity = "laplacian");
    log_conformation: stress_formulation = "log-conformation" (the kicks integrate log c);
    pressure_dt: s, dt with numerics.pressure_density = "advanced" (the forces' pressure is that of
    rho + pressure_dt drho/dt, rows.advanced_pressure_row), else 0; wall_wetted: the wall-on
    pressure is the Shepard one times the wall's wetted share, written to Walls.wet
    (:func:`wall_wetted`).
    """
    delta: float
    alpha: float
    b: float
    b_shear: float
    det_min: float
    use_art: bool
    wall_tension: bool
    correct: bool
    wall_gradient: bool
    wall_compression: bool
    shepard_tau: bool
    wall_hydrostatic: bool
    diffusion_hydrostatic: bool
    wall_no_slip: bool
    polymer: bool
    clip_negative: bool
    kick_rho: bool
    principal: bool
    wall_own_velocity: bool = False
    solvent_laplacian: bool = False
    log_conformation: bool = False
    pressure_dt: float = 0.0
    wall_wetted: bool = False


class Surface(NamedTuple):
    """fluid.surface_tension (rows.surface_normal_row, curvature_row, surface_force_row).

    normal (nf, 3) 1/m: n_i = -sum_j V_j grad_i W_ij over fluid and wall neighbours (outward);
    unit (nf, 3): its unit vector, turned to the contact angle next to the wall, 0 where
    |n| < n_min; kappa (nf,) 1/m: the curvature at the surface (rows.curvature_row); kbar (nf,)
    1/m: the layer's curvature followed over numerics.curvature_memory capillary times
    (physics.followed_curvature; state, kept in checkpoints; 0 without a normal); contact
    (nf,) bool: the row is next to the wall (a wall particle within wall_reach), so its unit
    normal took the contact angle and its curvature corrects down to det_min_contact; sigma N/m; cos_theta, sin_theta of
    wall.contact_angle; n_min 1/m = NORMAL_MIN / h; depth m = CURVATURE_DEPTH h; memory_rate
    m^1.5 = dt sqrt(sigma / rho0) / numerics.curvature_memory (1e30, no memory, at 0); wall_reach m =
    CONTACT_REACH dx: a fluid particle with a wall particle closer than this takes the contact angle;
    det_min_contact: the curvature's correction threshold at a contact row (CONTACT_DET_MIN);
    dynamic: wall.contact_angle_model = "kistler" (the angle of physics.dynamic_contact_angle at
    ca = ca_per_speed U, ca_per_speed = eta0 / sigma s/m, with x_advancing, x_receding of
    hoffman_inverse) instead of the static cos_theta, sin_theta; wetted: the normal counts each wall
    particle by (1 + share) / 2, its wetted share Walls.wet (:func:`wall_wetted`); by_height:
    numerics.contact_rows = "height" (:func:`contact_by_height`): a contact row is a fluid particle
    less than contact_height m (CONTACT_HEIGHT dx) above the wall-on layer, measured along the
    wall-on particles' normals Walls.normal, turned to physics.contact_cos_at_height at its height
    above the wall's surface, wall_surface m (dx / 2) above the wall-on layer;
    speed_by_neighbours: numerics.contact_line_speed = "neighbours" with the dynamic angle, U
    from the kernel average of the row's fluid neighbours' velocity, itself included;
    wall_colour: the weight of each wall particle in the normal, 1 + cos theta with
    wall.contact_angle_method = "colour", else 1; turned: the contact rows take the angle (the
    method "normal"; with "colour" no row does)."""
    normal: np.ndarray
    unit: np.ndarray
    kappa: np.ndarray
    kbar: np.ndarray
    contact: np.ndarray
    sigma: float
    cos_theta: float
    sin_theta: float
    n_min: float
    depth: float
    memory_rate: float
    wall_reach: float
    det_min_contact: float
    dynamic: bool
    ca_per_speed: float
    x_advancing: float
    x_receding: float
    wetted: bool = False
    by_height: bool = False
    contact_height: float = 0.0
    wall_surface: float = 0.0
    speed_by_neighbours: bool = False
    wall_colour: float = 1.0
    turned: bool = True


def hoffman_inverse(theta):
    """x >= 0 with physics.hoffman(x) = theta (rad; 0 < theta < pi), by bisection (scipy brentq);
    theta within 1e-9 of 0 or pi gives 0 or 1e12."""
    from scipy.optimize import brentq

    from .physics import hoffman
    if theta <= 1e-9:
        return 0.0
    if theta >= math.pi - 1e-9:
        return 1e12
    return brentq(lambda x: hoffman(x) - theta, 0.0, 1e12, xtol=1e-14, rtol=1e-14)


# a particle has a surface normal where |n| h > NORMAL_MIN: a flat surface of the cubic spline
# has |n| h = 0.7 at its outer particles (the kernel's integral over the plane through them),
# the interior 0 up to round-off and particle disorder
NORMAL_MIN = 0.1
# the curvature of rows.curvature_row is that of the surface layer's interior side: on a packed
# sphere of radius R it is 2 / (R - 0.82 h) (0.817, 0.812, 0.819, 0.831 at R / dx = 8, 12, 16, 20;
# h = 1.5 dx), and physics.surface_curvature takes it out to the surface
CURVATURE_DEPTH = 0.82
# the fluid particles next to the wall: the first lattice layer (dx above the wall-on plane) and a
# shell-packed drop's lowest particles (1.5 dx above it), not the second layer (2 dx)
CONTACT_REACH = 1.6
# the curvature's corrected gradient at a contact-line particle (one within CONTACT_REACH of the
# wall) applies A^-1 down to det A = CONTACT_DET_MIN instead of Options.det_min (0.05): the
# normal-bearing neighbours of the lowest layer lie on one side in two directions, det A = 0.002-
# 0.06 on lattice caps at R / dx = 8, and the raw sum there gives half the curvature, which left
# the equilibrium cap an outward pull of +0.04 sigma pi R at 90 degrees (docs/numerics.md)
CONTACT_DET_MIN = 1e-3
# numerics.contact_rows = "height": a fluid particle this many dx above the wall-on layer or less
# takes the contact angle, wherever it lies over the wall's lattice. A running 120 degree drop's
# overhanging layer lies 1.55-1.59 dx up (within 1.6 dx of a wall particle over one, 1.70 dx over
# a hollow, so half of it took the angle and half slid off over the dry wall: docs/validation.md,
# case 8); the lattice's second layer lies at 2 dx
CONTACT_HEIGHT = 1.65


def surface_of(case, n_fluid, h, dtype, dt) -> Surface:
    """The :class:`Surface` of a case at time step dt (s): arrays of n_fluid rows, or 0 without
    surface tension; the passes that use it are those of vesph.scheme.rate_passes with
    fluid.surface_tension > 0."""
    on = case.fluid.surface_tension > 0.0
    n = n_fluid if on else 0
    theta = math.radians(case.wall.contact_angle)
    dynamic = on and case.wall.contact_angle_model == "kistler"
    sigma = case.fluid.surface_tension
    memory = case.numerics.curvature_memory
    rate = dt * math.sqrt(sigma / case.fluid.rho0) / memory if on and memory > 0 else 1e30
    return Surface(np.zeros((n, 3), dtype), np.zeros((n, 3), dtype), np.zeros(n, dtype),
                   np.zeros(n, dtype), np.zeros(n, np.bool_), dtype(sigma),
                   dtype(math.cos(theta)), dtype(math.sin(theta)), dtype(NORMAL_MIN / h),
                   dtype(CURVATURE_DEPTH * h), dtype(rate),
                   dtype(CONTACT_REACH * case.numerics.dx), dtype(CONTACT_DET_MIN), dynamic,
                   dtype(case.fluid.eta_total / sigma if on else 0.0),
                   dtype(hoffman_inverse(theta) if dynamic else 0.0),
                   dtype(hoffman_inverse(math.pi - theta) if dynamic else 0.0),
                   wall_wetted(case), contact_by_height(case),
                   dtype(CONTACT_HEIGHT * case.numerics.dx), dtype(0.5 * case.numerics.dx),
                   dynamic and case.numerics.contact_line_speed == "neighbours",
                   dtype(wall_colour(case)), case.wall.contact_angle_method == "normal")


def wall_colour(case) -> float:
    """The weight of a wall particle in the surface normal (rows.surface_normal_row): 1 + cos theta
    with wall.contact_angle_method = "colour" (0 at 180 degrees: the wetted wall counts as gas), 1
    otherwise (the wall fills the kernel like fluid, and the contact rows take the angle)."""
    if case.wall.contact_angle_method != "colour":
        return 1.0
    return 1.0 + math.cos(math.radians(case.wall.contact_angle))


def contact_by_height(case) -> bool:
    """numerics.contact_rows = "height" in effect: surface tension on the improved wall, whose
    wall-on particles have normals (Walls.normal); elsewhere the rows by distance."""
    return (case.fluid.surface_tension > 0.0 and case.numerics.contact_rows == "height"
            and case.wall.boundary == "improved")


class Shift(NamedTuple):
    """numerics.shifting: D = A h U dt m^2 (U = |drop.velocity|), dx m (the step's cap SHIFT_MAX dx),
    correct: rho and tau corrected by dr . grad phi (numerics.shifting_correct)."""
    D: float
    dx: float
    correct: bool


class Geometry(NamedTuple):
    """period (3,) m (0 = not periodic), origin (3,) m of the periodic box, gravity (3,) m/s^2."""
    period: np.ndarray
    origin: np.ndarray
    gravity: np.ndarray


class Walls(NamedTuple):
    """The improved wall's fixed arrays.

    link (n_wall_out,): the wall-on particle of each wall-out particle; normal (n_wall_on, 3):
    unit normals into the fluid; rho_static (N,) kg/m^3: the wall's own part of the summation
    density of each wall-on particle; start, nbr: the wall particles each wall-on row adds to its
    L (numerics.wall_velocity = "mirror", else empty rows); out_mirror (n_wall_out, 3) m: the
    mirror point of each wall-out particle through its wall-on particle; fang_mirror (n_wall, 3) m
    and fang_rho_static (n_wall,) kg/m^3: the fang2006 wall's mirror points and their static density;
    wet (n_wall_on,): each wall-on particle's wetted share 0..1 of the step (physics.wetted_share;
    written by rows.wall_on_row where :func:`wall_wetted`, else empty).
    """
    link: np.ndarray
    normal: np.ndarray
    rho_static: np.ndarray
    start: np.ndarray
    nbr: np.ndarray
    out_mirror: np.ndarray
    fang_mirror: np.ndarray
    fang_rho_static: np.ndarray
    wet: np.ndarray


def wall_wetted(case) -> bool:
    """numerics.wall_dry_pressure = "gas" in effect: surface tension on the improved wall (the
    wall-on pressure times its wetted share, rows.wall_on_row, and the surface normal counting each
    wall particle by (1 + share) / 2, rows.surface_normal_row; docs/numerics.md, "Contact angle")."""
    return (case.fluid.surface_tension > 0.0 and case.numerics.wall_dry_pressure == "gas"
            and case.wall.boundary == "improved")


class Neighbours(NamedTuple):
    """A compressed list: the neighbours of row i are nbr[start[i]:start[i + 1]]."""
    start: np.ndarray
    nbr: np.ndarray


CORRECTION_DET_MIN = 0.05   # below this det M a particle has too few neighbours for the correction


def options_of(case, dt: float = 0.0) -> dict:
    """The :class:`Options` of a case at time step dt (s) as a dict of Python values (the float
    type is applied by the caller)."""
    n = case.numerics
    polymer = case.fluid.model != "newtonian"
    return dict(
        delta=n.density_diffusion, alpha=n.artificial_viscosity, b=n.artificial_stress_b,
        b_shear=n.artificial_stress_b if n.artificial_stress_components == "all" else 0.0,
        det_min=CORRECTION_DET_MIN, use_art=n.artificial_stress_b > 0.0,
        wall_tension=bool(n.wall_tension), correct=bool(n.gradient_correction),
        wall_gradient=n.wall_viscous == "wall-gradient",
        wall_compression=n.wall_pressure == "shepard-compression",
        shepard_tau=not (polymer and n.wall_polymer_stress == "constitutive"),
        wall_hydrostatic=bool(n.wall_hydrostatic),
        diffusion_hydrostatic=bool(n.density_diffusion_hydrostatic),
        wall_no_slip=bool(n.wall_no_slip_gradient) and n.wall_viscous == "wall-gradient",
        polymer=polymer, clip_negative=n.negative_pressure == "clip",
        kick_rho=n.density == "continuity",
        principal=n.artificial_stress_frame == "principal",
        wall_own_velocity=n.wall_velocity_continuity == "wall",
        solvent_laplacian=n.solvent_viscosity == "laplacian",
        log_conformation=polymer and n.stress_formulation == "log-conformation",
        pressure_dt=dt if n.pressure_density == "advanced" else 0.0,
        wall_wetted=wall_wetted(case))


def shift_of(case, dt) -> dict:
    """The :class:`Shift` of a case at time step dt (s) as a dict of Python values."""
    n = case.numerics
    speed = n.shifting_speed
    if speed == "drop":
        speed = sum(v * v for v in case.drop.velocity) ** 0.5
    return dict(D=n.shifting * n.h * speed * dt, dx=n.dx, correct=bool(n.shifting_correct))


def typed_tuple(cls, dtype, **values):
    """A ``cls`` whose float fields are ``dtype`` scalars and bool fields Python bools."""
    out = {}
    for name in cls._fields:
        if name not in values and name in cls._field_defaults:
            v = cls._field_defaults[name]
        else:
            v = values[name]
        if cls.__annotations__[name] in (int, "int"):
            out[name] = int(v)
        else:
            out[name] = v if isinstance(v, (bool, np.bool_, np.ndarray)) else dtype(v)
    return cls(**out)


def tuples_of(values: dict):
    """(st, rt, mat, ker, opt, geo, wl, nl) from a dict of loose arrays and values, for passes
    called outside a Simulation (tests, the operator validation). The arrays are used in place
    (a pass writes into the dict's arrays); what a dict leaves out gets a neutral value: no wall,
    no periodic box, zero gravity, the [numerics] defaults of the vesph scheme for the options."""
    x = values["x"]
    n = x.shape[0]
    ft = x.dtype.type
    def z(*shape):
        return np.zeros(shape, ft)

    get = values.get
    st = State(x, get("v", z(n, 3)), get("rho", z(n)), get("p", z(n)), get("tau", z(n, 6)),
               get("L", z(n, 9)), get("s", z(n, 6)), get("R", z(n, 6)),
               get("has_tension", np.zeros(n, np.bool_)))
    nf = values.get("n_fluid", n)
    rt = Rates(get("dv", z(nf, 3)), get("drho", z(n)), get("dtau", z(nf, 6)),
               get("dtau_wall", z(0, 6)))
    mat = typed_tuple(Material, ft, rho0=get("rho0", 1000.0), c=get("c", 12.5),
                      eta_s=get("eta_s", 0.4), eta_p=get("eta_p", 3.6),
                      lambda1=get("lambda1", 0.02), epsilon=get("epsilon", 0.0),
                      model=MODEL_CODES[get("model", "oldroyd-b")], alpha=get("alpha", 0.0),
                      l2=get("l2", 0.0), xi=get("xi", 0.0))
    ker = typed_tuple(Kernel, ft, h=values["h"], mass=values["mass"], w_dx=get("w_dx", 1.0),
                      n_exp=get("n_exp", 1.0), sum_scale=get("sum_scale", 1.0))
    defaults = dict(delta=0.0, alpha=0.0, b=0.0, b_shear=None, det_min=CORRECTION_DET_MIN,
                    use_art=None, wall_tension=True, correct=True, wall_gradient=False,
                    wall_compression=False, shepard_tau=True, wall_hydrostatic=False,
                    diffusion_hydrostatic=False, wall_no_slip=False, polymer=True, clip_negative=False,
                    kick_rho=True, principal=False, wall_own_velocity=False, solvent_laplacian=False,
                    log_conformation=False)
    o = {k: get(k, d) for k, d in defaults.items()}
    o["b_shear"] = o["b"] if o["b_shear"] is None else o["b_shear"]
    o["use_art"] = o["b"] > 0.0 if o["use_art"] is None else o["use_art"]
    opt = typed_tuple(Options, ft, **o)
    geo = Geometry(get("period", np.zeros(3, ft)), get("origin", np.zeros(3, ft)),
                   np.asarray(get("gravity", np.zeros(3)), ft))
    n_on = get("n_rows", n) - nf
    wl = Walls(get("link", np.zeros(0, np.int64)), get("normal", z(n_on, 3)),
               get("rho_wall_static", z(n)), get("wstart", np.zeros(n_on + 1, np.int64)),
               get("wnbr", np.empty(0, np.int32)), get("out_mirror", z(0, 3)),
               get("fang_mirror", z(0, 3)), get("fang_rho_static", z(0)), get("wet", z(0)))
    nl = Neighbours(values["start"], values["nbr"])
    return st, rt, mat, ker, opt, geo, wl, nl
