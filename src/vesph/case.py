"""Case files: the validated TOML description of one drop-impact run.

A case has the sections [fluid], [drop], [wall], [numerics] and [run] plus a
top-level ``name``. All quantities are SI; each Field's description gives the
unit. Any problem with a case (missing file, bad TOML, unknown key, wrong type,
value out of range, inconsistent values) raises :class:`CaseError` with a
one-line message naming the origin, the key, the bad value and what is allowed.
"""

from __future__ import annotations

import difflib
import math
import os
import tomllib
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal, NoReturn, get_args

import numpy as np
import tomli_w
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PlainValidator,
    Strict,
    ValidationError,
    model_validator,
)
from pydantic_core import PydanticCustomError

__all__ = [
    "Case",
    "CaseError",
    "Domain",
    "Drop",
    "Fluid",
    "Geometry",
    "Numerics",
    "Run",
    "Wall",
    "case_from_dict",
    "case_to_dict",
    "case_to_toml",
    "load_case",
    "preset_names",
    "preset_text",
]


class CaseError(ValueError):
    """A bad case; ``str(e)`` is a one-line, user-facing message."""


# --- values in messages ------------------------------------------------------

_MAX_SHOWN = 60  # characters of a bad value shown in a message
_RTOL = 1e-9  # relative tolerance of the geometric checks


def _fmt(value: Any) -> str:
    """A short, one-line rendering of a (bad) value."""
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, (list, tuple)):
        text = "[" + ", ".join(_fmt(v) for v in value) + "]"
    else:
        text = repr(value)
    return text if len(text) <= _MAX_SHOWN else text[: _MAX_SHOWN - 3] + "..."


def _shown(text: str) -> str:
    """``text`` itself if printable, else its repr (messages stay on one line)."""
    return text if text.isprintable() else repr(text)


def _fail(section: str, key: str, value: Any, text: str) -> NoReturn:
    """Raise a cross-field check failure for ``[section] key`` (inside a validator)."""
    raise PydanticCustomError(
        "case",
        "[{section}] {key} = {value}: {text}",
        {"section": section, "key": key, "value": _fmt(value), "text": text},
    )


def _number_or(word: str) -> PlainValidator:
    """Validator accepting a finite number > 0 (returned as float) or the string ``word``."""

    def check(value: Any) -> float | str:
        if isinstance(value, str) and value == word:
            return value
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            try:
                number = float(value)
            except OverflowError:
                number = math.inf
            if math.isfinite(number) and number > 0:
                return number
        raise PydanticCustomError(
            "number_or_word", "must be a number > 0 or '{word}'", {"word": word}
        )

    return PlainValidator(check)


# --- the case model ----------------------------------------------------------

Vec3 = Annotated[tuple[float, float, float], Strict(False)]  # a TOML list of 3 numbers


class _Model(BaseModel):
    model_config = ConfigDict(
        extra="forbid", strict=True, allow_inf_nan=False, validate_assignment=True
    )


# the parameter each polymer model reads besides eta_p and lambda1 (docs/numerics.md,
# "Constitutive models"); a key given for a model that does not read it is refused
_MODEL_KEYS = {
    "newtonian": (), "oldroyd-b": (), "ptt": ("epsilon", "xi"),
    "ptt-exponential": ("epsilon", "xi"), "giesekus": ("alpha",), "fene-p": ("L2",),
    "fene-cr": ("L2",),
}
_KEY_MODELS = {"epsilon": "'ptt' and 'ptt-exponential'", "xi": "'ptt' and 'ptt-exponential'",
               "alpha": "'giesekus'", "L2": "'fene-p' and 'fene-cr'"}


class Fluid(_Model):
    """Fluid properties."""

    model: Literal["newtonian", "oldroyd-b", "ptt", "ptt-exponential", "giesekus", "fene-p",
                   "fene-cr"] = Field(
        "oldroyd-b", description="constitutive model (docs/numerics.md, 'Constitutive models')"
    )
    rho0: float = Field(1000.0, gt=0, description="rest density, kg/m^3")
    eta_s: float = Field(0.4, gt=0, description="solvent viscosity, Pa s")
    eta_p: float = Field(
        3.6, ge=0, description="polymer (zero-shear) viscosity, Pa s; > 0 for every polymer model"
    )
    lambda1: float = Field(0.02, gt=0, description="relaxation time, s")
    epsilon: float = Field(
        0.0, ge=0, description="PTT extensibility (ptt, ptt-exponential), dimensionless; 0 otherwise"
    )
    xi: float = Field(
        0.0, description="PTT Gordon-Schowalter slip (ptt, ptt-exponential), 0 <= xi <= 1; 0 = upper-convected"
    )
    alpha: float = Field(
        0.0, description="Giesekus mobility (giesekus), 0 <= alpha <= 1; 0 otherwise"
    )
    L2: float = Field(
        0.0, description="FENE extensibility L^2 (fene-p, fene-cr), > 3; 0 otherwise"
    )
    surface_tension: float = Field(
        0.0, ge=0, description="surface tension sigma against the surrounding gas, N/m (water 0.072); 0 = off (the paper)"
    )

    @property
    def eta_total(self) -> float:
        """Total (zero-shear) viscosity eta_s + eta_p, Pa s."""
        return self.eta_s + self.eta_p

    @model_validator(mode="after")
    def _check_model(self) -> Fluid:
        uses = _MODEL_KEYS[self.model]
        for key, models in _KEY_MODELS.items():
            value = getattr(self, key)
            # a Newtonian fluid ignores every polymer key (as it ignored epsilon before), so that
            # one case file can switch fluid.model to "newtonian" for a comparison
            if value != 0 and key not in uses and self.model != "newtonian":
                if key == "epsilon" and self.model == "oldroyd-b":
                    hint = "model 'oldroyd-b' requires epsilon = 0; use model = 'ptt' for epsilon > 0"
                else:
                    hint = (f"model '{self.model}' does not use {key} (it is a parameter of "
                            f"{models}): remove it or set fluid.model")
                _fail("fluid", key, value, hint)
        if "xi" in uses and not 0 <= self.xi <= 1:
            _fail("fluid", "xi", self.xi, "must be 0 <= xi <= 1 (PTT Gordon-Schowalter slip; "
                  "0 = upper-convected, 1 = corotational)")
        if "alpha" in uses and not 0 <= self.alpha <= 1:
            _fail("fluid", "alpha", self.alpha, "must be 0 <= alpha <= 1 (Giesekus mobility)")
        if "L2" in uses and not self.L2 > 3:
            _fail("fluid", "L2", self.L2, f"must be > 3 for model '{self.model}' (FENE extensibility L^2: the bound of "
                  "tr c, which is 3 at rest; typical 10 to 1000, e.g. L2 = 100)")
        if self.model != "newtonian" and self.eta_p == 0:
            _fail(
                "fluid",
                "eta_p",
                self.eta_p,
                f"must be > 0 for model '{self.model}' (polymer viscosity, Pa s)",
            )
        return self


class Drop(_Model):
    """The drop at t = 0."""

    diameter: float = Field(0.02, gt=0, description="drop diameter, m")
    center: Vec3 = Field((0.0, 0.0, 0.04), description="drop centre [x, y, z], m")
    velocity: Vec3 = Field((0.0, 0.0, -1.0), description="drop velocity [vx, vy, vz], m/s")


class Wall(_Model):
    """The wall: the square |x|, |y| <= half_width on the plane z = 0."""

    half_width: float = Field(0.03, gt=0, description="half width of the square wall, m")
    layers: int = Field(3, ge=1, description="wall particle layers below z = 0")
    boundary: Literal["improved", "fang2006"] = Field(
        "improved", description="wall boundary treatment"
    )
    contact_angle: float = Field(
        90.0, gt=0, le=180, description="static contact angle of the fluid on the wall, degrees (with fluid.surface_tension > 0)"
    )
    contact_angle_model: Literal["static", "kistler"] = Field(
        "kistler", description="'kistler': the dynamic angle of Kistler (1993), Hoffman's function of Ca = eta0 U / sigma at the contact line's speed U (contact_angle at rest; docs/validation.md case 8: closer to Laan et al. 2014's impacts); 'static': contact_angle at any speed"
    )
    contact_angle_method: Literal["normal", "colour"] = Field(
        "normal", description="how contact_angle acts (with fluid.surface_tension > 0): 'normal', Brackbill's condition, the unit normal of the fluid particles next to the wall turned to the angle; 'colour', the wall's colour 1 + cos(contact_angle) in the surface normal (contact_angle >= 90, static), so that the wetted wall carries Young's surface energy -sigma cos(contact_angle) per area and no normal is turned; at 180 the wetted wall is a free surface, the advancing angle of an impact (docs/numerics.md, 'Contact angle')"
    )


class Geometry(_Model):
    """What is set up at t = 0: the drop (the default) or a periodic layer between walls.

    "channel": fluid between two improved walls, the wall-on planes z = 0 and z = depth (each with
    wall.layers wall-out planes outside it, linked to it), periodic in x and y ([domain]); driven by
    the body force numerics.gravity. "layer": fluid of depth ``depth`` on the improved wall z = 0,
    free surface on top, periodic in x and y. Both start at rest with rho = rho0 (or, for the layer
    with initial_pressure = "hydrostatic", rho of the pressure rho0 |g| (H + dx / 2 - z), the
    weight of the particles above: each carries a cube dx high); the lattice is
    x = origin + dx (i + 1/2), z = dx, 2 dx, ... (the wall-on plane at z = 0, as for the drop).
    """

    kind: Literal["drop", "channel", "layer"] = Field(
        "drop", description="'drop' ([drop] over [wall]), 'channel' or 'layer' (periodic in x, y)"
    )
    depth: float = Field(
        1.0e-3, gt=0, description="channel: wall-on to wall-on gap; layer: fluid depth H, m"
    )
    initial_pressure: Literal["zero", "hydrostatic"] = Field(
        "zero", description="layer: 'zero' (rho = rho0) or 'hydrostatic' (p = rho0 |g| (H + dx/2 - z))"
    )


Bool3 = Annotated[tuple[bool, bool, bool], Strict(False)]  # a TOML list of 3 booleans


class Domain(_Model):
    """Periodic boundaries: the box [origin, origin + length) along each periodic axis."""

    periodic: Bool3 = Field((False, False, False), description="periodic [x, y, z]")
    origin: Vec3 = Field((0.0, 0.0, 0.0), description="low corner of the periodic box, m")
    length: Vec3 = Field(
        (0.0, 0.0, 0.0), description="box length along each periodic axis (a multiple of dx), m"
    )

    @property
    def period(self) -> tuple[float, float, float]:
        """Box length of each periodic axis, 0 for the others, m (what the solver passes)."""
        return tuple(L if p else 0.0 for p, L in zip(self.periodic, self.length))


# The remedies of docs/numerics.md (the paper's method taken literally lets the fluid into the
# wall at dx = 1e-3): each a named [numerics] key. ``scheme`` sets the ones a case
# leaves out: "paper" is the literal method of Xu, Peng & Deng (2015), "vesph" the measured best
# (docs/numerics.md). A key given explicitly always wins, and case.toml records the resolved values.
SCHEME_DEFAULTS: dict[str, dict[str, Any]] = {
    "paper": {"density": "continuity", "wall_viscous": "zero", "gradient_correction": False, "density_diffusion": 0.0,
              "wall_pressure": "shepard", "wall_tension": True, "negative_pressure": "keep", "artificial_viscosity": 0.0,
              "density_filter_every": 0, "wall_velocity": "zero", "wall_polymer_stress": "shepard",
              "packing": "lattice", "artificial_stress_frame": "components", "shifting": 0.0,
              "density_diffusion_hydrostatic": False, "wall_hydrostatic": False, "wall_no_slip_gradient": False},
    "vesph": {"density": "continuity", "wall_viscous": "wall-gradient", "gradient_correction": True,
              "density_diffusion": 0.1, "wall_pressure": "shepard-compression",
              "wall_tension": True, "negative_pressure": "keep", "artificial_viscosity": 0.2,
              "density_filter_every": 0, "wall_velocity": "mirror", "wall_polymer_stress": "constitutive",
              "packing": "shells", "artificial_stress_frame": "principal", "shifting": 2.0,
              "density_diffusion_hydrostatic": True, "wall_hydrostatic": True, "wall_no_slip_gradient": True},
}
# the consistent wall (wall_velocity = "mirror" with wall_polymer_stress = "constitutive") is an
# option of the improved wall with its velocity gradient; for the fang2006 wall, or a case that
# sets wall_viscous = "zero", a scheme's defaults leave the paper's wall-out velocity and Shepard
# wall stress instead (a key given explicitly still wins, and is checked)
CONSISTENT_WALL_OFF = {"wall_velocity": "zero", "wall_polymer_stress": "shepard"}
# the improved wall pulls (wall_tension = true: a gauge pressure, the air holds a film on the wall;
# docs/numerics.md); the fang2006 wall, under scheme "vesph", only pushes: pulling, it let 29
# fluid particles through by T = 2.6 (the Oldroyd-B drop at dx = 1e-3; none without)
FANG_WALL_PUSHES = {"wall_tension": False}
# the isotropy remedies (docs/isotropy.md) are the drop's: the channel and the layer start on
# their own lattice (no sphere to pack) and have no impact speed to scale the shift, and forced on
# (measured, docs/isotropy.md) shifting made the layer and the channel worse and the principal
# axes the channel (10.8% against 3.8%), so a scheme's defaults leave them the lattice, eq. 14 in
# components and no shifting; and the artificial stress on the normal components only
# (artificial_stress_components = "normal", the channel's set-up) is a component-by-component
# form, so a scheme leaves it in components (docs/numerics.md)
ISOTROPY_OFF_WITHOUT_DROP = {"packing": "lattice", "artificial_stress_frame": "components",
                             "shifting": 0.0}
PRINCIPAL_OFF_FOR_NORMAL = {"artificial_stress_frame": "components"}
# a flow with no free surface (geometry.kind = "channel": walls on both sides, periodic in x and
# y) under scheme = "vesph": the solvent as the Laplacian pair term of Morris, Fox & Zhu (1997),
# which damps the 2 dx velocity mode that the divergence of 2 eta_s d does not see and is
# consistent where the kernel is complete (it is not at a free surface, where the drop keeps the
# stress form); no artificial viscosity (there is no impact to stabilise, and alpha = 0.2 was most
# of the channel's 3.8% error); the artificial stress on the normal components (on all of them it
# acts on the shear stress of a shear flow itself); and h = 1.6 dx, where the cubic lattice's
# moment sum_j V_j x_ji (x) grad_i W_ij is I to 0.07% (1.0101 I at the paper's 1.5 dx: every
# divergence of the momentum equation and the Laplacian 1% too strong on the lattice that a
# parallel flow keeps). Measured, docs/validation.md case 3.
CONFINED_FLOW = {"solvent_viscosity": "laplacian", "artificial_viscosity": 0.0,
                 "artificial_stress_components": "normal", "h_factor": 1.6}
# a fully resolved case (a run folder's case.toml, a checkpoint's case) written before the
# isotropy remedies existed lists every [numerics] key of then and none of theirs: it ran the
# lattice, components and no shifting, and `vesph resume` must go on so
# (nor the wall-audit terms, which came with them: none of them either)
ISOTROPY_BEFORE = {"packing": "lattice", "artificial_stress_frame": "components", "shifting": 0.0,
                   "density_diffusion_hydrostatic": False, "wall_hydrostatic": False,
                   "wall_no_slip_gradient": False}
# what a resolved case (a run folder's case.toml) without one of these [numerics] keys ran: the
# Shepard wall pressure on the dry wall ("fluid"), each step's own curvature (no memory), the
# contact row's own velocity for Kistler's contact-line speed ("particle")
NUMERICS_BEFORE_KEY = {"wall_dry_pressure": "fluid", "curvature_memory": 0.0,
                       "contact_line_speed": "particle"}
RESOLVED_NUMERICS_BEFORE_ISOTROPY = frozenset((
    "dx", "h_factor", "sound_speed", "dt", "artificial_stress_b", "artificial_stress_components",
    "artificial_stress_n", "gravity", "scheme", "wall_viscous", "wall_velocity",
    "wall_polymer_stress", "wall_pressure", "gradient_correction", "wall_tension",
    "negative_pressure", "density", "artificial_viscosity", "density_filter_every",
    "density_diffusion", "threads", "half_pairs", "device", "precision"))


def _check_supported(device: str, option: str, section: str, key: str, value: Any) -> None:
    """Fail unless the backend of ``device`` declares ``option`` in its SUPPORTS."""
    from .backends import SUPPORTS

    if not SUPPORTS[device].get(option, False):
        _fail(section, key, value, f"is not supported by device = '{device}' (supported on: "
              + ", ".join(d for d, s in SUPPORTS.items() if s.get(option)) + ")")


class Numerics(_Model):
    """Discretisation and solver options."""

    @model_validator(mode="before")
    @classmethod
    def _scheme_defaults(cls, data: Any) -> Any:
        """Fill the remedy keys a case leaves out from its ``scheme`` (default "vesph")."""
        if isinstance(data, dict):
            scheme = data.get("scheme", "vesph")
            if isinstance(scheme, str) and scheme in SCHEME_DEFAULTS:
                data = {**SCHEME_DEFAULTS[scheme], **data}
        return data

    dx: float = Field(2.5e-4, gt=0, description="particle spacing, m")
    h_factor: float = Field(
        1.5, gt=0, description="smoothing length h = h_factor * dx, dimensionless"
    )
    sound_speed: float = Field(12.5, gt=0, description="artificial sound speed, m/s")
    dt: Annotated[float | Literal["auto"], _number_or("auto")] = Field(
        1.0e-5, description="time step, s"
    )
    artificial_stress_b: float = Field(
        0.5, ge=0, le=1, description="artificial stress coefficient b, dimensionless"
    )
    artificial_stress_components: Literal["all", "normal"] = Field(
        "all", description="components of sigma the artificial stress (eq. 14) acts on: 'all' (paper) or 'normal' (xx, yy, zz only; leaves the shear stress of a shear flow alone)"
    )
    artificial_stress_n: Annotated[float | Literal["paper"], _number_or("paper")] = Field(
        "paper", description="artificial stress exponent n; 'paper': W(0,h)/W(dx,h)"
    )
    gravity: Vec3 = Field((0.0, 0.0, -9.81), description="gravity [gx, gy, gz], m/s^2")
    scheme: Literal["paper", "vesph"] = Field(
        "vesph", description="'paper': the literal method; 'vesph': with documented fixes"
    )
    wall_viscous: Literal["zero", "wall-gradient"] = Field(
        "wall-gradient", description="solvent stress at wall particles: 'zero' or 2 eta_s d"
    )
    wall_velocity: Literal["zero", "mirror"] = Field(
        "mirror", description="velocity of the wall-out particles: 'zero' (paper) or 'mirror', the no-slip image -v of the fluid at the point mirrored through the linked wall-on particle (the wall-on velocity gradient then sums over the wall too)"
    )
    wall_polymer_stress: Literal["shepard", "constitutive"] = Field(
        "constitutive", description="polymer stress of the wall-on particles: 'shepard' (paper, eq. 16) or 'constitutive', integrated in time with eq. 12 from the wall-on velocity gradient"
    )
    wall_pressure: Literal["shepard", "shepard-compression"] = Field(
        "shepard-compression", description="wall-on pressure: 'shepard' (eq. 16) or at least the EOS pressure of the wall particle's summation density"
    )
    wall_dry_pressure: Literal["gas", "fluid"] = Field(
        "gas", description="with fluid.surface_tension > 0 on the improved wall, the pressure of the wall beside the contact line: 'gas', the Shepard pressure times the wall particle's wetted share (the dry wall carries the gas's pressure, 0), with the surface normal and the particle shift counting each wall particle by (1 + share) / 2 so that the Young-Laplace balance holds; 'fluid', the Shepard pressure of its fluid neighbours wherever they are (docs/numerics.md, 'Contact angle')"
    )
    curvature_memory: float = Field(
        20.0, ge=0, description="with fluid.surface_tension > 0: the curvature is taken out to the surface as kappa / (1 + d kbar / 2), kbar the layer's curvature followed over this many local capillary times sqrt(rho0 / (sigma |kappa|^3)), so a held shape is corrected as a sphere and a faster change keeps its denominator (the n = 2 mode 1.4% slow at R / dx = 8, 9.3% with 0); 0 = each step's own curvature (docs/numerics.md, 'Surface tension')"
    )
    contact_rows: Literal["distance", "height"] = Field(
        "distance", description="with fluid.surface_tension > 0 on the improved wall, the fluid particles that take wall.contact_angle: 'distance', those with a wall particle within 1.6 dx, at the wall's angle; 'height', those less than 1.65 dx above the wall-on layer (along its normals, wherever they lie over the wall's lattice), each at the angle a spherical cap of its curvature shows at its height above the wall's surface, cos(theta) + z kappa / 2 (docs/numerics.md, 'Contact angle'; opt-in while it is validated)"
    )
    contact_line_speed: Literal["neighbours", "particle"] = Field(
        "particle", description="with wall.contact_angle_model = 'kistler', the contact line's speed U of Kistler's angle at a contact row: 'particle', the row's own velocity along the wall; 'neighbours', the kernel average of its fluid neighbours' velocity (the rows above it too), since the no-slip wall holds the lowest layer back while the fluid above rolls the contact line forward (docs/validation.md, case 8)"
    )
    gradient_correction: bool = Field(
        True, description="kernel gradient correction of the velocity gradient (eq. 11), not in the paper"
    )
    wall_tension: bool = Field(
        True, description="true (paper, and the default): fluid-wall pairs carry negative (gauge) pressure, so a wall holds a film as the air over it does; false: a wall pushes, never pulls (a wall in vacuum: a film on it lifts off)"
    )
    negative_pressure: Literal["keep", "clip"] = Field(
        "keep", description="'keep' (paper): p = c^2 (rho - rho0); 'clip': max(p, 0), no tension in the fluid"
    )
    density: Literal["continuity", "summation"] = Field(
        "continuity", description="'continuity' (paper, eq. 9) or 'summation': rho = sum m W over fluid and wall, scaled so a lattice has rho0"
    )
    pressure_density: Literal["kicked", "advanced"] = Field(
        "kicked", description="the density of the pressure in the forces (eq. 8, 15): 'kicked' (the density the kicks carry, half a step behind the drifted positions: density and velocity then advance each other by a forward Euler step, whose sound waves grow at omega^2 dt / 2 where nothing damps them) or 'advanced' (rho + dt drho/dt, the density the next kick reaches: a symplectic Euler step, neutral for sound waves; density = 'continuity' only; docs/numerics.md, 'Time integration')"
    )
    artificial_viscosity: float = Field(
        0.2, ge=0, le=1, description="Monaghan artificial viscosity alpha, 0 = off (paper)"
    )
    density_filter_every: int = Field(
        0, ge=0, description="Shepard density filter every N steps, 0 = off"
    )
    density_diffusion: float = Field(
        0.1, ge=0, le=1, description="delta-SPH density diffusion coefficient delta, 0 = off"
    )
    packing: Literal["lattice", "shells"] = Field(
        "shells", description="initial packing of the drop: 'lattice' (paper, the cubic lattice clipped to the sphere) or 'shells' (isotropic: concentric shells of radius (k + 1/2) dx, Fibonacci-spiral points, counts by shell volume, mass rho0 V_sphere / N)"
    )
    artificial_stress_frame: Literal["components", "principal"] = Field(
        "principal", description="eq. 14 component by component in the x, y, z frame (paper) or on the principal stresses (Gray, Monaghan & Swift 2001: frame invariant, no sideways force on a symmetric drop)"
    )
    shifting: float = Field(
        2.0, ge=0, description="particle shifting coefficient A, 0 = off: dr = -A h U dt sum_j V_j (1 + 0.2 (W_ij / W(dx))^4) grad W_ij each step (Sun et al. 2017), U = shifting_speed, the normal part removed near the free surface"
    )
    shifting_speed: Annotated[float | Literal["drop"], _number_or("drop")] = Field(
        "drop", description="the speed U of the shift, m/s: 'drop' = |drop.velocity| (a drop case only; 0 for a drop at rest, which vesph run warns of: give such a drop a speed, e.g. the capillary speed sqrt(sigma / (rho0 R)))"
    )
    shifting_correct: bool = Field(
        True, description="after a shift, correct rho and tau by the Taylor term dr . grad phi"
    )
    density_diffusion_hydrostatic: bool = Field(
        True, description="take the hydrostatic density difference -rho0 g.x_ij / c^2 out of the delta-SPH term (Fourtakas et al. 2019), so that its one-sided sums at the wall and the free surface leave the hydrostatic state alone"
    )
    wall_no_slip_gradient: bool = Field(
        True, description="the wall-on velocity gradient (of the solvent stress 2 eta_s d, and of the polymer rate of wall_polymer_stress = 'constitutive', which always uses it) is its no-slip part t n^T: no d(v.n)/dn, no derivative along the wall"
    )
    solvent_viscosity: Literal["stress", "laplacian"] = Field(
        "stress", description="the solvent's (and a Newtonian fluid's) viscous force: 'stress' (2 eta_s d inside sigma, eq. 3 and 15, the paper's) or 'laplacian' (the pair form of Morris, Fox & Zhu 1997, which damps the 2 dx velocity modes that the divergence of the stress does not see)"
    )
    wall_velocity_continuity: Literal["mirror", "wall"] = Field(
        "mirror", description="the velocity a wall neighbour has in continuity (eq. 9) and the artificial viscosity: 'mirror' (the same as in the velocity gradient: the wall-out particles' no-slip image with wall_velocity = 'mirror') or 'wall' (the wall's own, 0: Adami, Hu & Adams 2012)"
    )
    wall_hydrostatic: bool = Field(
        True, description="the wall-on pressure's hydrostatic term of Adami, Hu & Adams (2012): each fluid neighbour's p_j + rho_j g . (x_wall - x_j) in the Shepard average (eq. 16)"
    )
    stress_formulation: Literal["direct", "log-conformation"] = Field(
        "direct", description="what the kicks integrate for a polymer: 'direct' (tau, paper) or 'log-conformation' (psi = log c, Fattal & Kupferman 2004: c stays positive definite at high Weissenberg numbers)"
    )
    conformation_check: Literal["warn", "stop", "off"] = Field(
        "warn", description="'warn': the first time the conformation tensor c is no longer positive definite (history.csv min_conformation_eigenvalue <= 0) a warning names it and the run goes on, and a later blow-up's message names it with log-conformation as the remedy; 'stop': such a run stops there with that message; 'off': no warning (the default drop at dx = 1e-3 dips to -0.008 near the impact and runs on; the Oldroyd-B drop at Wi = 4, 16, direct, goes on to T = 2.5 with eigenvalues down to -0.1 and widths within 0.2% of log-conformation's) (measured: the Oldroyd-B drop at Wi = 4, 16, dx = 1e-3, direct, goes on to T = 2.5 with eigenvalues down to -0.1 and widths within 0.2% of log-conformation's)"
    )
    threads: int = Field(0, ge=0, description="numba threads, 0 = all cores")
    half_pairs: Literal["auto", "none", "momentum", "all"] = Field(
        "auto", description="pair passes that evaluate each fluid-fluid pair once (Newton's third law): 'none', 'momentum', 'all' (momentum, gradient and the shift), 'auto' = the device's fastest ('momentum' on cpu: the vectorised full-list gradient and shift passes are faster than their half-pair forms; 'none' on cuda); changes results at round-off only"
    )
    device: Literal["cpu", "cuda"] = Field(
        "cpu", description="'cpu' (numba, all cores) or 'cuda' (one NVIDIA GPU, needs numba-cuda: pip install vesph[gpu])"
    )
    precision: Literal["auto", "float32", "float64"] = Field(
        "auto", description="float type of the particle arrays and of the arithmetic: 'auto' = float32 on cuda, float64 on cpu"
    )

    @property
    def h(self) -> float:
        """Smoothing length h = h_factor * dx, m."""
        return self.h_factor * self.dx

    @property
    def dtype(self) -> type:
        """numpy float type of the state (np.float32 or np.float64): ``precision``, with 'auto'
        resolved by ``device`` (float32 on cuda, float64 on cpu)."""
        if self.precision == "auto":
            return np.float32 if self.device == "cuda" else np.float64
        return np.float32 if self.precision == "float32" else np.float64


class Run(_Model):
    """Run length and output intervals."""

    t_end: float = Field(0.2, gt=0, description="end time, s")
    output_every: float = Field(1.0e-3, gt=0, description="history row interval, s")
    snapshot_every: float = Field(5.0e-3, gt=0, description="ParaView snapshot interval, s")
    checkpoint_every: float = Field(
        1.0e-2, gt=0, description="checkpoint.h5 interval in simulated time, s"
    )
    checkpoint_wall_s: float = Field(
        600.0, gt=0, description="longest wall-clock time between checkpoints, s"
    )

    @model_validator(mode="after")
    def _check_intervals(self) -> Run:
        if self.output_every > self.t_end:
            _fail(
                "run",
                "output_every",
                self.output_every,
                f"must be <= run.t_end = {self.t_end:g} s",
            )
        return self


class Case(_Model):
    """One drop-impact case."""

    name: str = Field(
        "case",
        min_length=1,
        max_length=64,
        pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]*$",
        description="case name for run folders: up to 64 letters, digits, '.', '_', '-'",
    )
    geometry: Geometry = Field(default_factory=Geometry)
    domain: Domain = Field(default_factory=Domain)
    fluid: Fluid = Field(default_factory=Fluid)
    drop: Drop = Field(default_factory=Drop)
    wall: Wall = Field(default_factory=Wall)
    numerics: Numerics = Field(default_factory=Numerics)
    run: Run = Field(default_factory=Run)

    def _check_domain(self) -> None:
        """Periodic axes: as the geometry needs, a whole number of dx, at least twice the search
        radius 2h + skin (one image at most in range); the CPU engine only."""
        dom, n, kind = self.domain, self.numerics, self.geometry.kind
        wanted = (True, True, False) if kind != "drop" else (False, False, False)
        if dom.periodic != wanted:
            _fail("domain", "periodic", dom.periodic,
                  f"geometry.kind = '{kind}' needs periodic = {_fmt(list(wanted))}")
        if any(dom.periodic):
            _check_supported(n.device, "periodic", "domain", "periodic", dom.periodic)
        shortest = 2.0 * 2.0 * n.h * (1.0 + SEARCH_SKIN)
        for a, name in enumerate("xyz"):
            if not dom.periodic[a]:
                continue
            length = dom.length[a]
            cells = length / n.dx
            if abs(cells - round(cells)) > 1e-6 * max(cells, 1.0) or round(cells) < 1:
                _fail("domain", "length", dom.length,
                      f"length along {name} = {length:g} m must be a whole number of "
                      f"numerics.dx = {n.dx:g} m (it is {cells:.6g} dx)")
            if length < shortest * (1 - _RTOL):
                _fail("domain", "length", dom.length,
                      f"length along {name} = {length:g} m must be >= 2 (2h + skin) = "
                      f"{shortest:g} m (h = numerics.h_factor {n.h_factor:g} x dx = {n.h:g} m), "
                      f"so that one periodic image at most is within the neighbour search "
                      f"radius: lengthen the box to {math.ceil(shortest / n.dx * (1 - _RTOL)):d} dx "
                      f"or more")
        if kind != "drop" and self.wall.boundary != "improved":
            _fail("wall", "boundary", self.wall.boundary,
                  f"geometry.kind = '{kind}' (periodic) runs with wall.boundary = 'improved' only: "
                  "the fang2006 mirror points are not periodic")
        if self.geometry.initial_pressure != "zero" and kind != "layer":
            _fail("geometry", "initial_pressure", self.geometry.initial_pressure,
                  "'hydrostatic' is for geometry.kind = 'layer' only")
        if kind != "drop":
            depth = self.geometry.depth
            if depth < 2.0 * n.dx * (1 - _RTOL):
                _fail("geometry", "depth", depth,
                      f"must be >= 2 numerics.dx = {2.0 * n.dx:g} m (at least one fluid layer)")
            layers = depth / n.dx
            if abs(layers - round(layers)) > 1e-6 * layers:
                _fail("geometry", "depth", depth,
                      f"must be a whole number of numerics.dx = {n.dx:g} m (it is {layers:.6g} dx)")

    @model_validator(mode="before")
    @classmethod
    def _consistent_wall_where_it_applies(cls, data: Any) -> Any:
        """The scheme's consistent-wall defaults only where the wall can take them (see
        CONSISTENT_WALL_OFF; FANG_WALL_PUSHES), its isotropy remedies only where they apply
        (ISOTROPY_OFF_WITHOUT_DROP, PRINCIPAL_OFF_FOR_NORMAL; a resolved case of before them:
        ISOTROPY_BEFORE), the confined flow's solvent, artificial viscosity and artificial
        stress in a channel (CONFINED_FLOW; a resolved case without solvent_viscosity ran the
        stress form); a resolved case without wall.contact_angle_model ran the static angle, one
        without numerics.wall_dry_pressure the Shepard wall pressure ("fluid"), one without
        numerics.curvature_memory each step's own curvature (0), one without
        numerics.contact_line_speed the row's own velocity (NUMERICS_BEFORE_KEY); keys the case gives
        are left as they are."""
        if not isinstance(data, dict):
            return data
        wall = data.get("wall") if isinstance(data.get("wall"), dict) else {}
        num = data.get("numerics") if isinstance(data.get("numerics"), dict) else {}
        off = {}
        resolved = RESOLVED_NUMERICS_BEFORE_ISOTROPY.issubset(num)   # a run folder's case.toml
        if resolved and not any(
                k in num for k in (*ISOTROPY_BEFORE, "shifting_speed", "shifting_correct")):
            off.update(ISOTROPY_BEFORE)          # a resolved case of before (see above)
        if wall.get("boundary") == "fang2006" or num.get("wall_viscous") == "zero":
            off.update(CONSISTENT_WALL_OFF)
        if wall.get("boundary") == "fang2006" and num.get("scheme", "vesph") == "vesph":
            off.update(FANG_WALL_PUSHES)
        geometry = data.get("geometry") if isinstance(data.get("geometry"), dict) else {}
        if geometry.get("kind", "drop") != "drop":
            off.update(ISOTROPY_OFF_WITHOUT_DROP)
        if geometry.get("kind") == "channel" and num.get("scheme", "vesph") == "vesph":
            if resolved:        # a run folder's case.toml: it ran the solvent in stress form
                off["solvent_viscosity"] = "stress"     # (h_factor, in every resolved case, stays)
            else:
                off.update(CONFINED_FLOW)
                if num.get("artificial_stress_frame") == "principal":   # asked for: all components
                    del off["artificial_stress_components"]
        if num.get("artificial_stress_components") == "normal":
            off.update(PRINCIPAL_OFF_FOR_NORMAL)
        if resolved:            # a run folder's case.toml from before these keys ran so
            off.update(NUMERICS_BEFORE_KEY)
        filled = {k: v for k, v in off.items() if k not in num}
        if filled:
            data = {**data, "numerics": {**num, **filled}}
        if resolved and "contact_angle_model" not in wall:
            # a run folder's case.toml from before wall.contact_angle_model: it ran the static angle
            data = {**data, "wall": {**wall, "contact_angle_model": "static"}}
        return data

    @model_validator(mode="after")
    def _check_consistency(self) -> Case:
        self._check_domain()
        n = self.numerics
        if n.wall_polymer_stress == "constitutive" and (self.wall.boundary != "improved"
                                                        or n.wall_viscous != "wall-gradient"):
            _fail("numerics", "wall_polymer_stress", "constitutive",
                  "needs the wall-on velocity gradient: wall.boundary = 'improved' and "
                  "numerics.wall_viscous = 'wall-gradient'; or set it to 'shepard'")
        if n.wall_velocity == "mirror" and self.wall.boundary != "improved":
            _fail("numerics", "wall_velocity", "mirror",
                  "is an option of wall.boundary = 'improved' (the fang2006 wall sets the "
                  "velocity of every wall particle itself); set it to 'zero'")
        if (n.wall_polymer_stress == "constitutive") != (n.wall_velocity == "mirror"):
            key, value = (("wall_polymer_stress", "constitutive") if n.wall_velocity != "mirror"
                          else ("wall_velocity", "mirror"))
            _fail("numerics", key, value,
                  "the consistent wall is wall_velocity = 'mirror' with wall_polymer_stress = "
                  "'constitutive', together or not at all (the constitutive wall stress with v = 0 "
                  "on the wall-out particles sees 0.44 of the wall shear); set both")
        if n.artificial_stress_frame == "principal" and n.artificial_stress_components == "normal":
            _fail("numerics", "artificial_stress_frame", "principal",
                  "acts on every principal stress; artificial_stress_components = 'normal' is a "
                  "component-by-component form: set artificial_stress_frame = 'components'")
        if n.pressure_density == "advanced" and n.density != "continuity":
            _fail("numerics", "pressure_density", "advanced",
                  "advances the continuity density by its rate; numerics.density = 'summation' "
                  "has none: set pressure_density = 'kicked'")
        if n.negative_pressure == "clip" and self.fluid.surface_tension > 0:
            _fail("numerics", "negative_pressure", "clip",
                  "cannot hold a concave surface: the surface force balances p = sigma kappa, "
                  "which is negative there (a neck, a rim's root; with it a free sheet throws "
                  "particles off its rim, docs/validation.md case 8): set negative_pressure = "
                  "'keep', or fluid.surface_tension = 0")
        w = self.wall
        for key, wrong in (("contact_angle", w.contact_angle < 90.0),
                           ("contact_angle_model", w.contact_angle_model != "static")):
            if w.contact_angle_method == "colour" and wrong:
                _fail("wall", key, getattr(w, key),
                      "does not go with wall.contact_angle_method = 'colour', a static angle of 90 "
                      "degrees or more (the wall's colour 1 + cos theta lies in 0..1): set "
                      "contact_angle >= 90 and contact_angle_model = 'static', or "
                      "contact_angle_method = 'normal'")
        if n.packing == "shells" and self.geometry.kind != "drop":
            _fail("numerics", "packing", "shells",
                  f"packs the drop; geometry.kind = '{self.geometry.kind}' starts on its lattice: "
                  "set packing = 'lattice'")
        if n.shifting > 0 and n.shifting_speed == "drop" and self.geometry.kind != "drop":
            _fail("numerics", "shifting_speed", "drop",
                  f"geometry.kind = '{self.geometry.kind}' has no drop speed: give the speed U of "
                  "the shift in m/s, or set numerics.shifting = 0")
        # what the device's backend declares it runs (vesph.backends.SUPPORTS)
        for key, on in (("wall_polymer_stress", "constitutive"), ("wall_velocity", "mirror")):
            if getattr(n, key) == on:
                _check_supported(n.device, f"{key}={on}", "numerics", key, on)
        if self.wall.boundary == "fang2006":
            _check_supported(n.device, "fang2006", "wall", "boundary", "fang2006")
        if n.shifting > 0:
            _check_supported(n.device, "shifting", "numerics", "shifting", n.shifting)
        if n.artificial_stress_frame == "principal":
            _check_supported(n.device, "artificial_stress_frame=principal", "numerics",
                             "artificial_stress_frame", "principal")
        if n.half_pairs in ("momentum", "all"):
            _check_supported(n.device, "half_pairs", "numerics", "half_pairs", n.half_pairs)
        if n.stress_formulation == "log-conformation" and self.fluid.xi != 0:
            _fail("numerics", "stress_formulation", n.stress_formulation,
                  f"is not available with the PTT slip fluid.xi = {self.fluid.xi:g} (its "
                  "Gordon-Schowalter term is not co-axial with c); use 'direct' or xi = 0")
        if self.fluid.model in ("ptt-exponential", "giesekus", "fene-p", "fene-cr"):
            _check_supported(n.device, f"model={self.fluid.model}", "fluid", "model",
                             self.fluid.model)
        if self.geometry.kind != "drop":
            self._check_dt()
            return self
        drop, dx, half = self.drop, self.numerics.dx, self.wall.half_width
        radius = drop.diameter / 2
        bottom = drop.center[2] - radius
        if bottom < dx * (1 - _RTOL):
            _fail(
                "drop",
                "center",
                drop.center,
                f"the drop intersects the wall: its bottom center[2] - diameter/2 = "
                f"{bottom:g} m must be >= numerics.dx = {dx:g} m",
            )
        for i in (0, 1):
            reach = abs(drop.center[i]) + radius
            if reach > half * (1 + _RTOL):
                _fail(
                    "drop",
                    "center",
                    drop.center,
                    f"the drop overhangs the wall: |center[{i}]| + diameter/2 = "
                    f"{reach:g} m must be <= wall.half_width = {half:g} m",
                )
        self._check_dt()
        return self

    def _check_dt(self) -> None:
        dt, t_end = self.numerics.dt, self.run.t_end
        if dt != "auto" and dt >= t_end:
            _fail("numerics", "dt", dt, f"a fixed dt must be < run.t_end = {t_end:g} s")
        if dt != "auto":
            from .stability import stability_bounds

            worst = min(stability_bounds(self), key=lambda b: b.dt_max)
            if not worst.dt_max > 0.0:      # a dx so small that h^2 or h / c rounds to 0
                _fail("numerics", "dx", self.numerics.dx,
                      f"gives a {worst.name} stability bound of {worst.dt_max:.3g} s "
                      f"({worst.formula}): no time step is stable; use a dx of the order of "
                      f"the drop's diameter / 10-100")
            if dt > ABSURD_DT_FACTOR * worst.dt_max:
                _fail(
                    "numerics",
                    "dt",
                    dt,
                    f"{dt / worst.dt_max:.3g}x the {worst.name} stability bound "
                    f"{worst.dt_max:.3g} s ({worst.formula}); over {ABSURD_DT_FACTOR:g}x the "
                    f"smallest bound a run blows up within a few steps: use dt <= "
                    f"{worst.dt_max:.3g} s or dt = 'auto'",
                )


# The Verlet skin of the neighbour list as a fraction of the support 2h (vesph.simulation uses it).
SEARCH_SKIN = 0.10

# A fixed dt over this multiple of the smallest stability bound is refused (an error, not the
# warning of runner.warn_stability). Between 1x and 10x a run is allowed with a warning (it can
# last a while: a short run, or one to study a blow-up, may be wanted); at 10x the acoustic CFL
# number c dt / h is 4 and no run is useful (measured on the dx = 2 mm drop: 2x lasts 36 steps,
# 10x 6 steps; docs/robustness.md).
ABSURD_DT_FACTOR = 10.0


_SECTIONS: dict[str, type[_Model]] = {
    name: field.annotation for name, field in Case.model_fields.items() if name != "name"
}


# --- validation errors -> one line -------------------------------------------

_LIMITS = {
    "greater_than": (">", "gt"),
    "greater_than_equal": (">=", "ge"),
    "less_than": ("<", "lt"),
    "less_than_equal": ("<=", "le"),
}
_TYPE_TEXT = {
    "float_type": "must be a number",
    "finite_number": "must be a finite number",
    "int_type": "must be an integer",
    "string_type": "must be a string",
    "string_pattern_mismatch": "invalid name",
    "string_too_short": "invalid name",
    "string_too_long": "invalid name",
}
_VECTOR_ERRORS = {"tuple_type", "too_short", "too_long"}


def _did_you_mean(key: Any, section: str | None) -> str:
    """A hint for an unknown key: a close name in ``section``, or the section that has it."""
    candidates = list(_SECTIONS[section].model_fields) if section else list(Case.model_fields)
    close = difflib.get_close_matches(str(key), candidates, n=1)
    if close:
        return f"; did you mean {close[0]!r}?"
    for other, model in _SECTIONS.items():
        if other != section and key in model.model_fields:
            return f"; did you mean [{other}] {key}?"
    return ""


def _unknown_key(key: Any, section: str | None) -> str:
    """Message for a key that is not in ``section`` (None: the top level)."""
    if section is None:
        allowed = ", ".join(Case.model_fields)
        return f"unknown key {key!r}; allowed: {allowed}{_did_you_mean(key, None)}"
    allowed = ", ".join(_SECTIONS[section].model_fields)
    return f"[{section}] unknown key {key!r}; allowed: {allowed}{_did_you_mean(key, section)}"


def _field_text(err: dict[str, Any], annotation: Any, description: str | None) -> str:
    """What is wrong with one field's value, with the field's description."""
    kind, ctx, loc = err["type"], err.get("ctx") or {}, err["loc"]
    element = len(loc) > (1 if loc[0] == "name" else 2)
    if element or kind in _VECTOR_ERRORS:
        what = "booleans" if get_args(annotation) == (bool, bool, bool) else "finite numbers"
        text = f"must be a list of 3 {what}"
    elif kind == "literal_error":
        text = "must be one of " + ", ".join(repr(a) for a in get_args(annotation))
    elif kind in _LIMITS:
        op, name = _LIMITS[kind]
        text = f"must be {op} {ctx[name]:g}"
    elif kind == "number_or_word":
        text = err["msg"]
    else:
        text = _TYPE_TEXT.get(kind, err["msg"])
    return f"{text} ({description})" if description else text


def _describe(
    err: dict[str, Any], data: dict[str, Any], origin: str, set_origins: dict[tuple, str]
) -> str:
    """One-line message for one pydantic error on the raw case dict ``data``."""
    loc, kind = err["loc"], err["type"]
    if kind == "case":
        where = (err["ctx"]["section"], err["ctx"]["key"])
        return f"{set_origins.get(where, origin)}: {err['msg']}"
    head = loc[0] if loc else None
    if head == "name":
        field = Case.model_fields["name"]
        text = _field_text(err, field.annotation, field.description)
        return f"{set_origins.get(('name',), origin)}: name = {_fmt(data.get('name'))}: {text}"
    if head not in _SECTIONS:
        return f"{origin}: {_unknown_key(head, None)}"
    if len(loc) == 1:
        return f"{origin}: {head} = {_fmt(err['input'])}: must be a table [{head}]"
    key = loc[1]
    field = _SECTIONS[head].model_fields.get(key) if isinstance(key, str) else None
    if kind in ("extra_forbidden", "invalid_key") or field is None:
        return f"{origin}: {_unknown_key(key, head)}"
    table = data.get(head)
    raw = table.get(key, err["input"]) if isinstance(table, dict) else err["input"]
    text = _field_text(err, field.annotation, field.description)
    return f"{set_origins.get((head, key), origin)}: [{head}] {key} = {_fmt(raw)}: {text}"


def _validate(data: Any, origin: str, set_origins: dict[tuple, str]) -> Case:
    if not isinstance(data, dict):
        raise CaseError(f"{origin}: a case must be a table of sections, got {_fmt(data)}")
    try:
        return Case.model_validate(data)
    except ValidationError as exc:
        errors = exc.errors(include_url=False)
        message = _describe(errors[0], data, origin, set_origins)
        if len(errors) > 1:
            message += f" (and {len(errors) - 1} more)"
        raise CaseError(message) from None


def case_from_dict(data: dict, origin: str = "<dict>") -> Case:
    """Validate a raw case dict (as read from TOML); ``origin`` names it in messages."""
    return _validate(data, origin, {})


# --- presets and files -------------------------------------------------------


def _presets_dir():
    return resources.files("vesph") / "presets"


def preset_names() -> list[str]:
    """Names of the bundled presets, sorted."""
    files = (p.name for p in _presets_dir().iterdir())
    return sorted(f[: -len(".toml")] for f in files if f.endswith(".toml"))


def _suggest(name: str, choices: list[str]) -> str:
    close = difflib.get_close_matches(name, choices, n=1)
    return f"; did you mean {close[0]!r}?" if close else ""


def preset_text(name: str) -> str:
    """The TOML text of the preset ``name``."""
    names = preset_names()
    if name not in names:
        listing = ", ".join(names)
        raise CaseError(f"unknown preset {name!r}; presets: {listing}{_suggest(name, names)}")
    return (_presets_dir() / f"{name}.toml").read_text(encoding="utf-8")


def _parse_toml(text: str, origin: str, error: type[CaseError] = CaseError) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{origin}: invalid TOML: {exc}") from None


def _exists(path: Path) -> tuple[bool, bool]:
    try:
        return path.exists(), path.is_dir()
    except (OSError, ValueError):
        return False, False


def read_toml_file(path: Path, origin: str, what: str,
                   error: type[CaseError] = CaseError) -> dict[str, Any]:
    """The raw TOML dict of the file ``path`` (a ``what``, e.g. "case file"); a missing file, a
    folder, an unreadable or non-UTF-8 file or bad TOML raises ``error`` with one line naming ``origin``."""
    exists, is_dir = _exists(path)
    if not exists:
        raise error(f"{origin}: no such file")
    if is_dir:
        raise error(f"{origin}: is a directory, not a {what}")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise error(f"{origin}: not a UTF-8 text file") from None
    except OSError as exc:
        raise error(f"{origin}: cannot read: {exc.strerror or exc}") from None
    return _parse_toml(text, origin, error)


def _read_source(source: str | os.PathLike) -> tuple[dict[str, Any], str]:
    """The raw case dict and its origin, from a preset name or a file path."""
    names = preset_names()
    if isinstance(source, str) and source in names:
        return _parse_toml(preset_text(source), source), source
    origin = _shown(os.fspath(source))
    path = Path(source)
    bare = isinstance(source, str) and not path.suffix and len(path.parts) == 1
    if bare and not _exists(path)[0]:
        raise CaseError(
            f"unknown case {source!r}: not a preset ({', '.join(names)}) nor a file"
            + _suggest(source, names)
        )
    return read_toml_file(path, origin, "case file"), origin


# --- overrides ---------------------------------------------------------------


def _override_value(text: str) -> Any:
    """A TOML value; text that is not one TOML value is taken as a bare string."""
    try:
        parsed = tomllib.loads(f"v = {text}")
    except tomllib.TOMLDecodeError:
        return text
    return parsed["v"] if parsed.keys() == {"v"} else text


def _apply_overrides(data: dict[str, Any], overrides: Sequence[str]) -> dict[tuple, str]:
    """Apply ``section.key=value`` strings to ``data``; return each key path's origin."""
    origins: dict[tuple, str] = {}
    for item in overrides:
        origin = f"--set {_shown(item)}"
        target, sep, text = item.partition("=")
        path = tuple(part.strip() for part in target.strip().split("."))
        if not sep or len(path) > 2 or not all(path):
            raise CaseError(f"{origin}: expected section.key=value, e.g. numerics.dx=5e-4")
        if len(path) == 1:
            if path[0] in _SECTIONS:
                raise CaseError(f"{origin}: [{path[0]}] is a section; set {path[0]}.KEY=VALUE")
            if path[0] != "name":
                raise CaseError(f"{origin}: {_unknown_key(path[0], None)}")
            data["name"] = _override_value(text.strip())
        else:
            section, key = path
            if section not in _SECTIONS:
                raise CaseError(
                    f"{origin}: unknown section {section!r}; allowed: {', '.join(_SECTIONS)}"
                    + _suggest(section, list(_SECTIONS))
                )
            if key not in _SECTIONS[section].model_fields:
                raise CaseError(f"{origin}: {_unknown_key(key, section)}")
            table = data.setdefault(section, {})
            if not isinstance(table, dict):
                raise CaseError(f"{origin}: {section} in the case is {_fmt(table)}, not a table")
            table[key] = _override_value(text.strip())
        origins[path] = origin
    return origins


def _sets_nothing(data: dict[str, Any]) -> bool:
    """A case file with no key in any section (nothing at all, only a name, or empty sections)."""
    return all(key == "name" or (isinstance(value, dict) and not value)
               for key, value in data.items())


def load_case(source: str | os.PathLike, overrides: Sequence[str] = ()) -> Case:
    """Load a case from a preset name or a TOML file, applying ``section.key=value`` overrides.

    A case file that sets nothing (see :func:`_sets_nothing`) is refused, with or without
    overrides: with every default it would be the paper's full-resolution drop (500,085
    particles, hours of CPU), which an empty file is never meant to ask for."""
    data, origin = _read_source(source)
    empty = not (isinstance(source, str) and source in preset_names()) and _sets_nothing(data)
    case = _validate(data, origin, _apply_overrides(data, overrides))
    if empty:     # after validation, so that a bad name still gets its own message
        raise CaseError(
            f"{origin}: the case file sets no key of any section, and every default is the "
            "paper's full-resolution drop (hours of CPU); start from a preset: `vesph show "
            "drop-ptt > my-case.toml` and edit it (`vesph presets` lists them)")
    return case


# --- writing -----------------------------------------------------------------


def case_to_dict(case: Case) -> dict:
    """The case as plain TOML-ready data (lists, floats, ints, strings)."""
    return case.model_dump(mode="json")


def _toml_value(value: Any) -> str:
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return tomli_w.dumps({"v": value})[len("v = ") :].rstrip("\n")


def case_to_toml(case: Case) -> str:
    """The fully resolved case as TOML, one commented line per key; load_case reads it back."""
    data = case_to_dict(case)
    lines = [
        "# vesph case, fully resolved (all defaults filled in); SI units",
        f"name = {_toml_value(data['name'])}",
    ]
    for section, model in _SECTIONS.items():
        lines += ["", f"[{section}]"]
        for key, field in model.model_fields.items():
            assignment = f"{key} = {_toml_value(data[section][key])}"
            lines.append(f"{assignment:<32} # {field.description}")
    return "\n".join(lines) + "\n"
