"""numerics.wall_tension: a wall that pulls holds a film on it, as the air's pressure does.

vesph's pressure is a gauge pressure (0 at a free surface). A film on a wall in air is held there
by the atmosphere over it: the wall's net force on the film is its gauge pressure, negative where
the film pulls away, down to -p_atm (about -1e5 Pa, far below the pressures of these flows). A
wall that only pushes (wall_tension = false) is a wall in vacuum: the film leaves it at whatever
speed it has, and the pushes of its sound waves, whose pulls are dropped, add to that speed.
Measured on the Newtonian impacts of docs/validation.md, case 8: without tension the spread
lamella of a drop at Re = 100, We = infinity lifts off and flies at +0.091 m/s.
"""

import numpy as np
import pytest

from vesph.simulation import Simulation
from vesph.validation import hydrostatic


def _film_rise(wall_tension, t_end=0.05, vz=0.05):
    """A 4-layer film on the improved wall (the hydrostatic layer's set-up, periodic in x and y,
    no gravity, p = 0), started moving up at vz m/s: (its mean rise over t_end in dx, its mean
    vertical speed at the end, m/s)."""
    case = hydrostatic.layer_case(4, t_end, initial_pressure="zero",
                                  numerics={"gravity": [0.0, 0.0, 0.0], "wall_tension": wall_tension})
    sim = Simulation(case)
    nf = sim.n_fluid
    z0 = sim.x[:nf, 2].mean()
    sim.v[:nf, 2] = vz
    for _ in range(int(round(t_end / sim.dt))):
        sim.step()
    return (float(sim.x[:nf, 2].mean() - z0) / case.numerics.dx, float(sim.v[:nf, 2].mean()))


def test_the_default_wall_pulls():
    from vesph.case import load_case
    for preset in ("drop-ptt", "drop-newtonian", "drop-ptt-capillary"):
        assert load_case(preset).numerics.wall_tension is True
    assert load_case("drop-ptt", ["numerics.scheme=paper"]).numerics.wall_tension is True
    # the fang2006 wall only pushes under the vesph scheme (pulling, it let fluid through)
    assert load_case("drop-ptt", ["wall.boundary=fang2006"]).numerics.wall_tension is False
    assert load_case("drop-ptt", ["wall.boundary=fang2006",
                                  "numerics.wall_tension=true"]).numerics.wall_tension is True


def test_a_film_stays_on_a_wall_that_pulls():
    """Started up at 0.05 m/s, the film on a pulling wall (the default) rings about its place
    (measured: 0.008 dx up after 50 ms, its mean speed -0.026 m/s, a sound wave's)."""
    rise, speed = _film_rise(True)
    assert abs(rise) < 0.05 and abs(speed) < 0.05


@pytest.mark.slow
def test_a_film_leaves_a_wall_that_only_pushes():
    """The same film on a wall that only pushes leaves it, faster than it started (measured: 0.67
    dx up after 50 ms, +0.073 m/s). Slow: the pushing wall's passes are compiled for this test
    alone (about 40 s on the CI machine from a cold cache)."""
    rise, speed = _film_rise(False)
    assert rise > 0.5 and speed > 0.05
