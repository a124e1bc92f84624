"""Time-step bounds (docs/numerics.md, "Time integration") and the choice of dt."""

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Bound:
    name: str      # "acoustic", "viscous", "body force"
    dt_max: float  # s
    formula: str   # how it is computed, for messages


def stability_bounds(case) -> list[Bound]:
    """The explicit stability limits of a case (h = h_factor dx), in s.

    acoustic dt <= 0.4 h / c; viscous dt <= 0.125 h^2 rho0 / eta, with eta = eta_s when a polymer
    stress is integrated separately and eta_s + eta_p for Newtonian; body force dt <= 0.25 sqrt(h / |g|);
    with fluid.surface_tension sigma > 0, capillary dt <= 0.25 sqrt(rho0 h^3 / (2 pi sigma))
    (Brackbill, Kothe & Zemach 1992).
    """
    n = case.numerics
    h = n.h
    eta = case.fluid.eta_total if case.fluid.model == "newtonian" else case.fluid.eta_s
    bounds = [Bound("acoustic", 0.4 * h / n.sound_speed, "0.4 h / c"),
              Bound("viscous", 0.125 * h * h * case.fluid.rho0 / eta,
                    "0.125 h^2 rho0 / eta" + (" (eta = eta_s + eta_p)" if case.fluid.model == "newtonian" else " (eta = eta_s)"))]
    g = math.sqrt(sum(gi * gi for gi in n.gravity))
    if g > 0.0:
        bounds.append(Bound("body force", 0.25 * math.sqrt(h / g), "0.25 sqrt(h / |g|)"))
    sigma = case.fluid.surface_tension
    if sigma > 0.0:
        bounds.append(Bound("capillary", 0.25 * math.sqrt(case.fluid.rho0 * h ** 3 / (2.0 * math.pi * sigma)),
                            "0.25 sqrt(rho0 h^3 / (2 pi sigma))"))
    return bounds


# dt = "auto" with the kicked density (numerics.pressure_density = "kicked" and density =
# "continuity") takes this fraction of the acoustic bound, 0.1 h / c: its sound waves grow as a
# forward Euler step's (docs/numerics.md, "Time integration"), so the bound itself is not safe.
# Measured: the default drop blew up at the bound (dx = 1e-3, T = 0.84) and ran at 0.21-0.42 of it
# (dx = 1e-3, 5e-4); the static capillary drop rang up at 0.83 of it; the Oldroyd-B channel and
# the hydrostatic layer needed 0.1 h / c (validation case 3, poiseuille.ACOUSTIC_CFL).
KICKED_ACOUSTIC_FRACTION = 0.25


def kicked_density(case) -> bool:
    """Whether the forces take the kicked density (the continuity density, pressure_density =
    "kicked"), whose sound waves grow by the time step."""
    n = case.numerics
    return n.density == "continuity" and n.pressure_density == "kicked"


def choose_dt(case) -> float:
    """The case's dt (s): its number, or for dt = "auto" the smallest bound, the acoustic one
    taken at KICKED_ACOUSTIC_FRACTION with the kicked density (the bound itself with
    numerics.pressure_density = "advanced")."""
    if case.numerics.dt == "auto":
        fraction = KICKED_ACOUSTIC_FRACTION if kicked_density(case) else 1.0
        return min(b.dt_max * (fraction if b.name == "acoustic" else 1.0)
                   for b in stability_bounds(case))
    return float(case.numerics.dt)


def violated_bounds(case, dt: float) -> list[Bound]:
    """The bounds that dt exceeds."""
    return [b for b in stability_bounds(case) if dt > b.dt_max]


def likely_cause(case, dt: float) -> str:
    """A sentence naming the bound most likely behind a blow-up at this dt."""
    bounds = sorted(stability_bounds(case), key=lambda b: dt / b.dt_max, reverse=True)
    worst = bounds[0]
    ratio = dt / worst.dt_max
    if ratio > 1.0:
        return (f"dt = {dt:.3g} s exceeds the {worst.name} bound {worst.dt_max:.3g} s "
                f"({worst.formula}) by {ratio:.2f}x: lower numerics.dt or set numerics.dt = \"auto\"")
    advanced = ""
    if worst.name == "acoustic" and ratio > 0.5 and kicked_density(case):
        # the kicked density's forward Euler sound waves (docs/numerics.md, "Time integration")
        advanced = ("; near the acoustic bound numerics.pressure_density = 'advanced' keeps sound "
                    "waves from growing")
    return (f"dt = {dt:.3g} s is within every bound (closest: {worst.name}, {ratio:.0%} of "
            f"{worst.dt_max:.3g} s); try a smaller dt, a finer dx, or numerics.density_filter_every"
            + advanced)
