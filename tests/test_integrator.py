"""The time step's density-velocity coupling (numerics.pressure_density; docs/numerics.md, "Time
integration"): a drop breathing in sound waves, with nothing that damps them.

In the kick-drift-kick step rho is kicked with v, so both advance from the same old values: for
a sound wave of angular frequency omega that is a forward Euler step, whose energy grows by
1 + (omega dt)^2 a step. With pressure_density = "advanced" the forces take the pressure of
rho + dt drho/dt (the density that the next kick reaches): a symplectic Euler step, whose energy
stays bounded for omega dt < 2.

The drop: R = 1 mm at R / dx = 6 (905 particles), far above the wall, no gravity, Newtonian with
eta = 1e-6 Pa s, no artificial viscosity, no density diffusion, c = 1 m/s, dt = 0.3 dx / c (0.2
of the acoustic bound), started with the uniform expansion v = A x / R: its sound waves reflect
at the free surface (p = 0 there). The energy is the kinetic plus the compression energy
sum m p^2 / (2 rho^2 c^2) (that of the linear equation of state).
"""

import math

import numpy as np
import pytest

from vesph import load_case
from vesph.case import CaseError
from vesph.scheme import rate_passes
from vesph.simulation import Simulation

R = 1e-3
DX = R / 6
C = 1.0
STEPS = 100


def breathing_drop(pressure_density, *extra):
    return load_case("drop-newtonian", [
        f"numerics.dx={DX}", "fluid.eta_s=1e-6", "fluid.eta_p=0.0", f"drop.diameter={2 * R}",
        f"drop.center=[0.0, 0.0, {R + 10 * DX}]", "drop.velocity=[0.0, 0.0, 0.0]",
        f"wall.half_width={R + 2 * DX}", "numerics.gravity=[0.0, 0.0, 0.0]",
        f"numerics.sound_speed={C}", f"numerics.dt={0.3 * DX / C}",
        "numerics.artificial_viscosity=0.0", "numerics.density_diffusion=0.0", "numerics.threads=1",
        f"numerics.pressure_density={pressure_density}", "run.t_end=1.0", *extra])


def acoustic_energy(sim):
    """Kinetic plus compression energy of the fluid, J."""
    nf = sim.n_fluid
    m = sim.ker.mass
    v, rho, p = sim.v[:nf], sim.rho[:nf], sim.p[:nf]
    return float(0.5 * m * (v ** 2).sum() + (m * p ** 2 / (2 * rho ** 2 * C ** 2)).sum())


def energies(pressure_density):
    """The energy every 10 steps over STEPS steps, over the initial one."""
    sim = Simulation(breathing_drop(pressure_density))
    nf = sim.n_fluid
    sim.v[:nf] = 1e-3 * C * (sim.x[:nf] - np.array(sim.case.drop.center)) / R
    sim.compute_rates()
    e0 = acoustic_energy(sim)
    out = []
    for k in range(STEPS):
        sim.step()
        if k % 10 == 9:
            out.append(acoustic_energy(sim) / e0)
    return np.array(out)


def test_the_kicked_density_amplifies_sound_and_the_advanced_one_does_not():
    kicked = energies("kicked")
    advanced = energies("advanced")
    # measured: the kicked density's energy 12x after 100 steps (and growing: 1200x after 200),
    # the advanced one's within 0.98-1.18 of the start over 200 steps (its O(omega dt)
    # oscillation between the kinetic and the compression energy)
    assert kicked[-1] > 5.0 and kicked[-1] > 2.0 * kicked[4]
    assert 0.9 < advanced.min() and advanced.max() < 1.25


def test_the_advanced_pressure_passes_follow_the_gradient_pass():
    passes = rate_passes(breathing_drop("advanced"))
    k = passes.index("gradient")
    assert passes[k + 1:k + 3] == ("advanced_pressure", "wall_on")
    assert "advanced_pressure" not in rate_passes(breathing_drop("kicked"))


def test_the_advanced_pressure_needs_the_continuity_density():
    with pytest.raises(CaseError, match=r"pressure_density = 'advanced'.*summation"):
        breathing_drop("advanced", "numerics.density=summation")


def capillary_drop_speed(pressure_density, n_steps):
    """The rms speed (m/s) of tests/test_surface_tension.py's static drop at R / dx = 6 after
    n_steps at the acoustic bound dt = 0.4 h / c = 2e-5 s, and its centre pressure over
    2 sigma / R (None after a blow-up)."""
    from vesph.simulation import BlowUpError

    dx = R / 6
    case = load_case("drop-newtonian", [
        f"numerics.dx={dx}", "fluid.eta_s=0.05", "fluid.eta_p=0.0", "fluid.surface_tension=0.07",
        f"drop.diameter={2 * R}", f"drop.center=[0.0, 0.0, {R + 10 * dx}]",
        "drop.velocity=[0.0, 0.0, 0.0]", f"wall.half_width={R + 2 * dx}",
        "numerics.gravity=[0.0, 0.0, 0.0]", "numerics.sound_speed=5.0",
        f"numerics.dt={0.4 * 1.5 * dx / 5.0}", "numerics.threads=1",
        f"numerics.pressure_density={pressure_density}", "run.t_end=1.0"])
    sim = Simulation(case)
    nf = sim.n_fluid
    try:
        for _ in range(n_steps):
            sim.step()
    except BlowUpError:
        return math.inf, None
    x = sim.x[:nf] - sim.x[:nf].mean(axis=0)
    inner = np.linalg.norm(x, axis=1) < 0.5 * R
    return (float(np.sqrt((sim.v[:nf] ** 2).sum(axis=1).mean())),
            float(sim.p[:nf][inner].mean() / (2 * 0.07 / R)))


def test_the_advanced_pressure_holds_a_capillary_drop_at_the_acoustic_bound():
    kicked, _ = capillary_drop_speed("kicked", 200)
    advanced, p = capillary_drop_speed("advanced", 200)
    assert advanced < 5e-3 and 0.9 < p < 1.05
    assert kicked > 10 * advanced


def test_a_blow_up_near_the_acoustic_bound_names_the_advanced_pressure():
    from vesph.stability import likely_cause

    case = breathing_drop("kicked")
    bound = 0.4 * case.numerics.h / C
    assert "pressure_density = 'advanced'" in likely_cause(case, bound)
    assert "pressure_density" not in likely_cause(case, 0.2 * bound)
    assert "pressure_density" not in likely_cause(breathing_drop("advanced"), bound)


def test_auto_dt_keeps_the_kicked_density_below_the_acoustic_bound():
    """dt = "auto" takes a quarter of the acoustic bound 0.4 h / c with the kicked density (its
    sound waves grow: the default drop blew up at the bound) and the bound itself with the
    advanced one (tests above: neutral there)."""
    from vesph.stability import choose_dt

    kicked = load_case("drop-oldroyd-b", ["numerics.dt=auto", "numerics.dx=1e-3"])
    advanced = load_case("drop-oldroyd-b", ["numerics.dt=auto", "numerics.dx=1e-3",
                                            "numerics.pressure_density=advanced"])
    bound = 0.4 * kicked.numerics.h / kicked.numerics.sound_speed
    assert choose_dt(kicked) == pytest.approx(0.25 * bound, rel=1e-12)
    assert choose_dt(advanced) == pytest.approx(bound, rel=1e-12)
    # the other bounds are taken as they are: a viscous bound below the acoustic one wins
    viscous = load_case("drop-newtonian", ["numerics.dt=auto", "numerics.dx=2.5e-4",
                                           "numerics.pressure_density=advanced"])
    h = viscous.numerics.h
    assert choose_dt(viscous) == pytest.approx(0.125 * h * h * 1000.0 / viscous.fluid.eta_total, rel=1e-12)
