"""The scheme as data: the ordered passes of one rate evaluation, and the time step's stages.

Both backends run this list, each pass name being a method of the backend
(:mod:`vesph.backends.cpu_backend`, :mod:`vesph.backends.cuda`) that loops over the rows of
:mod:`vesph.rows`. Between two passes every row of the first is done (a sync point).

One rate evaluation (the passes a case gets, in this order):

================== =========================================================================
neighbours          the neighbour list (rebuilt when a particle has moved half the skin)
summation_density   numerics.density = "summation": rho = sum m W (scaled to rho0 on a lattice)
pressure            p = EOS(rho) of the fluid (eq. 8)
fang_wall           wall.boundary = "fang2006": every wall particle from its mirror point
mirror_velocity     numerics.wall_velocity = "mirror": wall-out v, the no-slip image
gradient            fluid: L (eq. 11), d rho/dt (eq. 9); wall-on: p, tau (eq. 16), L
advanced_pressure   numerics.pressure_density = "advanced": fluid p = EOS(rho + dt d rho/dt)
wall_on             after advanced_pressure, improved wall: the wall-on rows, which the gradient
                    pass then leaves out, so that the wall's p is that of the advanced fluid
                    pressure (the fang2006 wall: fang_wall again)
copy_wall_out       improved wall: wall-out p, tau, L from the linked wall-on particle
surface_normal      fluid.surface_tension > 0: the surface normal n = -sum V grad W, its unit
curvature           fluid.surface_tension > 0: kappa = div of the unit normal, out at the surface
stress              s = sigma / rho^2 (eq. 3), R (eq. 14) of every particle
momentum            fluid: dv/dt (eq. 15), d tau/dt (eq. 12)
surface_force       fluid.surface_tension > 0: dv/dt += -2 sigma kappa n / rho
wall_stress_rate    numerics.wall_polymer_stress = "constitutive": d tau/dt of the wall-on particles
================== =========================================================================

The step (kick-drift-kick leapfrog, one rate evaluation per step, rho and tau kicked with v):
``STEP`` below, with numerics.shifting > 0 the shift after the drift (:func:`step_stages`: the
neighbour list, then every fluid particle's shift dr and its Taylor corrections from the drifted
state, a sync point, then x, rho, tau moved); then, every numerics.density_filter_every steps,
the Shepard density filter.
"""

STEP = (("kick", 0.5), ("drift", 1.0), ("rates", None), ("kick", 0.5))
"""The stages of one step: (stage, fraction of dt); "rates" runs :func:`rate_passes`."""


def step_stages(case) -> tuple:
    """The stages of one step of ``case``: STEP, with ("shift", None) after the drift when
    numerics.shifting > 0 (the rates then see the shifted particles)."""
    if case.numerics.shifting <= 0:
        return STEP
    return STEP[:2] + (("shift", None),) + STEP[2:]


def rate_passes(case) -> tuple[str, ...]:
    """The passes of one rate evaluation for ``case``, in order."""
    n = case.numerics
    fang = case.wall.boundary == "fang2006"
    wall_tau = case.fluid.model != "newtonian" and n.wall_polymer_stress == "constitutive"
    passes = ["neighbours"]
    if n.density == "summation":
        passes.append("summation_density")
    passes.append("pressure")
    if fang:
        passes.append("fang_wall")
    if n.wall_velocity == "mirror":
        passes.append("mirror_velocity")     # before the fluid's L, which sums over the wall-out v
    passes.append("gradient")
    if n.pressure_density == "advanced":
        passes += ["advanced_pressure", "fang_wall" if fang else "wall_on"]
    if not fang:
        passes.append("copy_wall_out")
    capillary = case.fluid.surface_tension > 0.0
    if capillary:
        passes += ["surface_normal", "curvature"]
    passes += ["stress", "momentum"]
    if capillary:
        passes.append("surface_force")
    if wall_tau:
        passes.append("wall_stress_rate")
    return tuple(passes)


def filter_due(case, step_count: int) -> bool:
    """True when the Shepard density filter runs after step ``step_count``."""
    n = case.numerics
    every = n.density_filter_every
    return every > 0 and step_count % every == 0 and n.density == "continuity"
