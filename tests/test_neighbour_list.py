"""build_neighbour_list with a hint (one scan of the cells) gives the list of the two-scan build,
element for element, whatever the hint: the passes' sums, hence the results, do not change."""

import numpy as np
import pytest

from vesph.bench import bench_case
from vesph.geometry import FLUID
from vesph.neighbours import build_neighbour_list
from vesph.simulation import Simulation


def _drop():
    sim = Simulation(bench_case("drop-ptt", 2e-3, ["numerics.threads=1"]))
    rng = np.random.default_rng(3)
    nf = sim.n_fluid
    sim.x[:nf] += rng.uniform(-0.3, 0.3, (nf, 3)) * sim.case.numerics.dx
    r = 2.0 * sim.h + sim.skin
    return (sim.x, sim.kind, nf, sim.n_rows, r, r, sim.box_origin, sim.period)


def _periodic():
    rng = np.random.default_rng(4)
    dx = 1e-3
    g = (np.arange(9) + 0.5) * dx
    X, Y, Z = np.meshgrid(g, g, g, indexing="ij")
    x = np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1) + rng.uniform(-0.2, 0.2, (729, 3)) * dx
    n = x.shape[0]
    r = 3.3 * dx
    return (x, np.full(n, FLUID, np.int8), n, n, r, r, np.zeros(3), np.array([9 * dx, 9 * dx, 0.0]))


@pytest.mark.parametrize("layout", [_drop, _periodic])
@pytest.mark.parametrize("hint", ["exact", "zero", "half", "double"])
def test_one_scan_list_is_the_two_scan_list(layout, hint):
    args = layout()
    start, nbr = build_neighbour_list(*args)
    counts = np.diff(start)
    assert (counts[: args[2]] > 20).all() or layout is _periodic
    h = {"exact": counts, "zero": 0 * counts, "half": counts // 2, "double": 2 * counts}[hint]
    start1, nbr1 = build_neighbour_list(*args, h.astype(np.int64))
    assert np.array_equal(start1, start) and np.array_equal(nbr1, nbr)
