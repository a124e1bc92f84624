"""build_neighbour_list with a hint (one scan of the cells) gives the list of the two-scan build,
element for element, whatever the hint: the passes' sums, hence the results, do not change;
and so does the GPU's row scan."""

import numba as nb
import numpy as np
import pytest

from vesph.bench import bench_case
from vesph.geometry import FLUID
from vesph.neighbours import _scan_row, active_particles, build_cells, build_neighbour_list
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


@nb.njit
def _reference_list(x, kind, n_fluid, n_rows, radius, origin, period):
    """The list of rows 0..n_rows-1 from _scan_row (the GPU's scan, gathering x[order[k]] cell by
    cell), with the CPU build's cells."""
    cand = active_particles(x, kind, n_fluid, radius)
    dims, cell_start, order, cell_of = build_cells(x, cand, radius, origin, period)
    r2 = radius * radius
    empty = np.empty(0, np.int32)
    start = np.zeros(n_rows + 1, np.int64)
    for i in range(n_rows):
        start[i + 1] = start[i] + _scan_row(i, x, period, kind, i >= n_fluid, r2, dims, cell_start,
                                            order, cell_of, empty, 0, 0)
    nbr = np.empty(start[n_rows], np.int32)
    for i in range(n_rows):
        _scan_row(i, x, period, kind, i >= n_fluid, r2, dims, cell_start, order, cell_of, nbr,
                  start[i], start[i + 1] - start[i])
    return start, nbr


def _periodic_z():
    x, kind, n, _, r, _, origin, _ = _periodic()
    return (x, kind, n, n, r, r, origin, np.array([0.0, 9e-3, 9e-3]))


@pytest.mark.parametrize("layout", [_drop, _periodic, _periodic_z])
@pytest.mark.parametrize("divisions", [1, 2, 3])
def test_cell_ordered_scan_is_the_row_scan(layout, divisions):
    # the CPU's scan (positions in cell order, a column's cells as one run, cells of radius /
    # divisions) lists the neighbours of _scan_row, which the GPU runs on cells of the radius:
    # element for element with those cells, the same set in another order with finer ones;
    # wall rows list fluid only
    x, kind, nf, nr, r, _, origin, period = layout()
    start, nbr = build_neighbour_list(x, kind, nf, nr, r, r / divisions, origin, period)
    s0, n0 = _reference_list(x, kind, nf, nr, r, origin, period)
    assert np.array_equal(start, s0)
    if divisions == 1:
        assert np.array_equal(nbr, n0)
    for i in range(nr):
        assert np.array_equal(np.sort(nbr[start[i]:start[i + 1]]), np.sort(n0[s0[i]:s0[i + 1]]))
    h = np.diff(start)
    one = build_neighbour_list(x, kind, nf, nr, r, r / divisions, origin, period, h // 2)
    assert np.array_equal(one[0], start) and np.array_equal(one[1], nbr)
    assert (kind[nbr[start[nf]:]] == FLUID).all() and start[nr] > start[nf] or nr == nf
