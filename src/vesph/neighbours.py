"""O(N) neighbour search: a cell list (counting sort) and a compressed neighbour list.

With cells of the search radius, the neighbours of a particle lie in its own and the 26 adjacent
cells (the GPU's scan, :func:`_scan_row`); the CPU's list uses cells of a third of it and scans
the 7 x 7 x 7 cells around (:func:`_scan_row_sorted`: fewer candidates, read in cell order). Along a periodic axis (``period[a] > 0``, m; 0 = not periodic) the cells tile the
box ``[origin_a, origin_a + period_a)`` exactly, the adjacent cells wrap around, and distances are
those of the nearest image (:func:`vesph.physics.separation`, the one place of the pair vector);
the box must be at least twice the search radius long, so that one image at most is in range. The neighbour list holds, for each *row* particle (fluid and wall-on particles,
indices ``0 .. n_rows-1``), the indices of all particles within 2h, in a fixed order (cell by cell,
then by index), so that every sum over neighbours is deterministic whatever the thread count.
Rows of wall-on particles list fluid neighbours only: nothing else enters their sums.
:func:`half_pair_list` derives from it the half list of the fluid rows (each fluid-fluid pair
once) for the half-pair passes of :mod:`vesph.cpu`.
"""

import math

import numba as nb
import numpy as np
from numba.extending import register_jitable

from .geometry import FLUID
from .physics import minimum_image, separation, separation_to


@nb.njit(cache=True)
def cell_grid(x, cand, cell_size, origin_box, period):
    """The cells of :func:`build_cells`: origin (3,) m, number of cells dims (3,) int64 and their
    side (3,) m along each axis. A non-periodic axis: cells of side ``cell_size`` from the lower
    corner of the bounding box of the particles ``cand``; a periodic axis (period[a] > 0, m): the
    box [origin_box[a], origin_box[a] + period[a]) in floor(period / cell_size) cells (at least 1)."""
    origin = np.empty(3)
    dims = np.empty(3, np.int64)
    side = np.empty(3)
    for a in range(3):
        if period[a] > 0.0:
            origin[a] = origin_box[a]
            dims[a] = max(1, int(period[a] / cell_size))
            side[a] = period[a] / dims[a]
            continue
        lo = x[cand[0], a]
        hi = lo
        for i in cand:
            lo = min(lo, x[i, a])
            hi = max(hi, x[i, a])
        origin[a] = lo
        side[a] = cell_size
        # hi - origin[a] in float64, as in the cell index of build_cells: with float32 x, hi - lo
        # rounded in float32 could give one cell too few, and the last particle an index past the end
        dims[a] = int((hi - origin[a]) / cell_size) + 1
    return origin, dims, side


@nb.njit(cache=True)
def build_cells(x, cand, cell_size, origin_box, period):
    """Counting sort of the particles ``cand`` (indices, increasing) into cells of side ``cell_size`` (m)
    over their bounding box; along a periodic axis (period[a] > 0, m) over the box
    [origin_box[a], origin_box[a] + period[a]) in floor(period / cell_size) cells (at least 1).

    Returns (dims (3,) int64, cell_start (ncells + 1,) int64, order (len(cand),) int64, cell_of (N,) int64):
    the particles of cell c are ``order[cell_start[c]:cell_start[c+1]]`` in increasing index;
    cell_of is -1 for particles not in ``cand``.
    """
    origin, dims, side = cell_grid(x, cand, cell_size, origin_box, period)
    ncells = dims[0] * dims[1] * dims[2]
    cell_of = np.full(x.shape[0], -1, np.int64)
    counts = np.zeros(ncells + 1, np.int64)
    for i in cand:
        cx = min(int((x[i, 0] - origin[0]) / side[0]), dims[0] - 1)
        cy = min(int((x[i, 1] - origin[1]) / side[1]), dims[1] - 1)
        cz = min(int((x[i, 2] - origin[2]) / side[2]), dims[2] - 1)
        c = (cx * dims[1] + cy) * dims[2] + cz
        cell_of[i] = c
        counts[c + 1] += 1
    for c in range(ncells):
        counts[c + 1] += counts[c]
    cell_start = counts.copy()
    fill = counts[:ncells].copy()
    order = np.empty(cand.shape[0], np.int64)
    for i in cand:
        c = cell_of[i]
        order[fill[c]] = i
        fill[c] += 1
    return dims, cell_start, order, cell_of


@register_jitable
def _adjacent(c, dims, periodic):
    """(first, count) of the cells c-1..c+1 along one axis: clipped to 0..dims-1, or along a
    periodic axis wrapped (first may be -1, taken modulo dims) and all dims cells once if dims < 3."""
    if not periodic:
        first = max(c - 1, 0)
        return first, min(c + 2, dims) - first
    if dims < 3:
        return 0, dims
    return c - 1, 3


@register_jitable
def _scan_row(i, x, period, kind, fluid_only, radius2, dims, cell_start, order, cell_of, out, offset,
              limit):
    """Count the neighbours of particle i and write the first ``limit`` of them to
    out[offset:offset + limit] (limit 0: count only); returns the count."""
    c = cell_of[i]
    if c < 0:
        return 0
    cz = c % dims[2]
    cy = (c // dims[2]) % dims[1]
    cx = c // (dims[1] * dims[2])
    x0, nx = _adjacent(cx, dims[0], period[0] > 0.0)
    y0, ny = _adjacent(cy, dims[1], period[1] > 0.0)
    z0, nz = _adjacent(cz, dims[2], period[2] > 0.0)
    count = 0
    for oa in range(nx):
        ax = (x0 + oa) % dims[0]
        for ob in range(ny):
            ay = (y0 + ob) % dims[1]
            for oc in range(nz):
                az = (z0 + oc) % dims[2]
                cc = (ax * dims[1] + ay) * dims[2] + az
                for k in range(cell_start[cc], cell_start[cc + 1]):
                    j = order[k]
                    if j == i or (fluid_only and kind[j] != FLUID):
                        continue
                    dx, dy, dz, _ = separation(x, i, j, period)
                    if dx * dx + dy * dy + dz * dz < radius2:
                        if count < limit:
                            out[offset + count] = j
                        count += 1
    return count


@register_jitable
def _adjacent_reach(c, dims, periodic, reach):
    """:func:`_adjacent` for the cells c-reach..c+reach (cells of side radius / reach or more)."""
    if not periodic:
        first = max(c - reach, 0)
        return first, min(c + reach + 1, dims) - first
    if dims < 2 * reach + 1:
        return 0, dims
    return c - reach, 2 * reach + 1


@register_jitable
def _scan_run(i, xi, yi, zi, period, fluid_only, radius2, lo, hi, order, xs, ks, out, offset,
              limit, count):
    """The candidates lo..hi-1 of the cell order (positions xs, kinds ks: x[order], kind[order])
    for row i at (xi, yi, zi): :func:`_scan_row`'s test and writes; returns the new count."""
    for k in range(lo, hi):
        if fluid_only and ks[k] != FLUID:
            continue
        dx = minimum_image(xi - xs[k, 0], period[0])
        dy = minimum_image(yi - xs[k, 1], period[1])
        dz = minimum_image(zi - xs[k, 2], period[2])
        if dx * dx + dy * dy + dz * dz < radius2:
            j = order[k]
            if j == i:
                continue
            if count < limit:
                out[offset + count] = j
            count += 1
    return count


@register_jitable
def _scan_row_sorted(i, x, period, fluid_only, radius2, dims, cell_start, order, cell_of, xs, ks,
                     out, offset, limit, reach):
    """:func:`_scan_row` over the cells within ``reach`` cells (cells of side radius / reach or
    more; reach 1: the same neighbours in the same order as _scan_row, element for element),
    reading the candidates from their positions in cell order, xs = x[order] (contiguous, not
    gathered), and along a non-periodic z axis the cells of a column as one run (consecutive
    cells are consecutive in the order): the CPU's scan; the GPU's is _scan_row."""
    c = cell_of[i]
    if c < 0:
        return 0
    cz = c % dims[2]
    cy = (c // dims[2]) % dims[1]
    cx = c // (dims[1] * dims[2])
    x0, nx = _adjacent_reach(cx, dims[0], period[0] > 0.0, reach)
    y0, ny = _adjacent_reach(cy, dims[1], period[1] > 0.0, reach)
    z_periodic = period[2] > 0.0
    z0, nz = _adjacent_reach(cz, dims[2], z_periodic, reach)
    xi = x[i, 0]
    yi = x[i, 1]
    zi = x[i, 2]
    count = 0
    for oa in range(nx):
        ax = (x0 + oa) % dims[0]
        for ob in range(ny):
            ay = (y0 + ob) % dims[1]
            base = (ax * dims[1] + ay) * dims[2]
            if not z_periodic:
                count = _scan_run(i, xi, yi, zi, period, fluid_only, radius2,
                                  cell_start[base + z0], cell_start[base + z0 + nz], order, xs, ks,
                                  out, offset, limit, count)
                continue
            for oc in range(nz):
                cc = base + (z0 + oc) % dims[2]
                count = _scan_run(i, xi, yi, zi, period, fluid_only, radius2, cell_start[cc],
                                  cell_start[cc + 1], order, xs, ks, out, offset, limit, count)
    return count


@nb.njit(parallel=True, cache=True)
def _cell_ordered(x, kind, order):
    """x[order] (n, 3) and kind[order] (n,): the candidates' positions and kinds in cell order."""
    n = order.shape[0]
    xs = np.empty((n, 3), x.dtype)
    ks = np.empty(n, kind.dtype)
    for k in nb.prange(n):
        j = order[k]
        xs[k, 0] = x[j, 0]
        xs[k, 1] = x[j, 1]
        xs[k, 2] = x[j, 2]
        ks[k] = kind[j]
    return xs, ks


@nb.njit(cache=True)
def active_particles(x, kind, n_fluid, margin):
    """Indices of the fluid and of the wall particles within ``margin`` (m) of the fluid's bounding box.

    Only these can be (or have) neighbours of fluid particles; the rest of the wall is idle.
    """
    lo = np.empty(3)
    hi = np.empty(3)
    for a in range(3):
        lo[a] = x[0, a]
        hi[a] = x[0, a]
        for i in range(n_fluid):
            lo[a] = min(lo[a], x[i, a])
            hi[a] = max(hi[a], x[i, a])
        lo[a] -= margin
        hi[a] += margin
    keep = np.zeros(x.shape[0], np.bool_)
    count = 0
    for i in range(x.shape[0]):
        if (i < n_fluid or (lo[0] <= x[i, 0] <= hi[0] and lo[1] <= x[i, 1] <= hi[1]
                            and lo[2] <= x[i, 2] <= hi[2])):
            keep[i] = True
            count += 1
    out = np.empty(count, np.int64)
    k = 0
    for i in range(x.shape[0]):
        if keep[i]:
            out[k] = i
            k += 1
    return out


# row chunks of the one-scan build (each of the fluid rows and of the wall rows): fixed, so that
# the work split does not depend on the thread count (the list itself never does)
LIST_CHUNKS = 32


@nb.njit(parallel=True, cache=True)
def build_neighbour_list(x, kind, n_fluid, n_rows, radius, cell_size, origin, period, hint=None):
    """Compressed neighbour list of rows 0..n_rows-1 within ``radius`` (m); origin, period (3,) m:
    the periodic box (period 0 on a non-periodic axis, see the module docstring).

    Returns (start (n_rows + 1,) int64, nbr (n_pairs,) int32): the neighbours of row i are
    ``nbr[start[i]:start[i+1]]``. Rows whose kind is not FLUID list FLUID neighbours only; rows of
    idle wall particles (farther than ``radius`` from the fluid's bounding box) are empty.

    cell_size (m): the side of the cells, radius or radius / k for a whole k (the rows then scan
    k cells each way: cells of radius / 2 hold (2.5 / 3)^3 = 58% of the candidates of cells of
    radius). The list is in the order cell by cell, then by index.

    hint (n_rows,) int64, optional: the expected count of each row (e.g. the previous build's).
    Without it the cells are scanned twice (count, then write); with it once, into scratch regions
    of LIST_CHUNKS row chunks sized from the hint, then copied (a chunk whose region was too small
    is scanned again). The list is the same either way, element for element.
    """
    cand = active_particles(x, kind, n_fluid, radius)
    dims, cell_start, order, cell_of = build_cells(x, cand, cell_size, origin, period)
    xs, ks = _cell_ordered(x, kind, order)
    reach = max(1, int(math.ceil(radius / cell_size * (1.0 - 1e-12))))   # cells a radius spans
    radius2 = radius * radius
    empty = np.empty(0, np.int32)
    counts = np.empty(n_rows, np.int64)
    start = np.empty(n_rows + 1, np.int64)
    start[0] = 0
    if hint is None:
        # fluid rows and wall rows in separate loops, so that each is split evenly between threads
        for i in nb.prange(n_fluid):
            counts[i] = _scan_row_sorted(i, x, period, False, radius2, dims, cell_start, order,
                                         cell_of, xs, ks, empty, 0, 0, reach)
        for i in nb.prange(n_fluid, n_rows):
            counts[i] = _scan_row_sorted(i, x, period, True, radius2, dims, cell_start, order,
                                         cell_of, xs, ks, empty, 0, 0, reach)
        for i in range(n_rows):
            start[i + 1] = start[i] + counts[i]
        nbr = np.empty(start[n_rows], np.int32)
        for i in nb.prange(n_fluid):
            _scan_row_sorted(i, x, period, False, radius2, dims, cell_start, order, cell_of, xs, ks,
                             nbr, start[i], counts[i], reach)
        for i in nb.prange(n_fluid, n_rows):
            _scan_row_sorted(i, x, period, True, radius2, dims, cell_start, order, cell_of, xs, ks,
                             nbr, start[i], counts[i], reach)
        return start, nbr
    # one scan: chunks 0 .. LIST_CHUNKS-1 of the fluid rows, then as many of the wall rows
    nc = 2 * LIST_CHUNKS
    lo = np.empty(nc, np.int64)
    hi = np.empty(nc, np.int64)
    for ch in range(LIST_CHUNKS):
        lo[ch] = (n_fluid * ch) // LIST_CHUNKS
        hi[ch] = (n_fluid * (ch + 1)) // LIST_CHUNKS
        lo[LIST_CHUNKS + ch] = n_fluid + ((n_rows - n_fluid) * ch) // LIST_CHUNKS
        hi[LIST_CHUNKS + ch] = n_fluid + ((n_rows - n_fluid) * (ch + 1)) // LIST_CHUNKS
    cap = np.empty(nc, np.int64)
    off = np.empty(nc + 1, np.int64)
    off[0] = 0
    for ch in range(nc):
        expected = 0
        for i in range(lo[ch], hi[ch]):
            expected += hint[i]
        cap[ch] = expected + expected // 8 + 256            # room for the list to grow by 12%
        off[ch + 1] = off[ch] + cap[ch]
    scratch = np.empty(off[nc], np.int32)
    used = np.empty(nc, np.int64)
    # the fluid chunks and the wall chunks in separate loops, so that each is split evenly
    for ch in nb.prange(LIST_CHUNKS):
        used[ch] = _scan_chunk(lo[ch], hi[ch], False, x, period, xs, ks, radius2, dims, cell_start,
                               order, cell_of, scratch, off[ch], cap[ch], counts, reach)
    for ch in nb.prange(LIST_CHUNKS, nc):
        used[ch] = _scan_chunk(lo[ch], hi[ch], True, x, period, xs, ks, radius2, dims, cell_start,
                               order, cell_of, scratch, off[ch], cap[ch], counts, reach)
    for i in range(n_rows):
        start[i + 1] = start[i] + counts[i]
    nbr = np.empty(start[n_rows], np.int32)
    for ch in nb.prange(LIST_CHUNKS):
        _place_chunk(lo[ch], hi[ch], False, x, period, xs, ks, radius2, dims, cell_start, order,
                     cell_of, scratch, off[ch], cap[ch], used[ch], counts, start, nbr, reach)
    for ch in nb.prange(LIST_CHUNKS, nc):
        _place_chunk(lo[ch], hi[ch], True, x, period, xs, ks, radius2, dims, cell_start, order,
                     cell_of, scratch, off[ch], cap[ch], used[ch], counts, start, nbr, reach)
    return start, nbr


@nb.njit(cache=True)
def _scan_chunk(lo, hi, fluid_only, x, period, xs, ks, radius2, dims, cell_start, order, cell_of,
                scratch, off, cap, counts, reach):
    """Rows lo..hi-1 of the one-scan build: counts[i], and their neighbours written one after the
    other to scratch[off:off + cap] as far as they fit; returns how many there are."""
    pos = 0
    for i in range(lo, hi):
        m = _scan_row_sorted(i, x, period, fluid_only, radius2, dims, cell_start, order, cell_of,
                             xs, ks, scratch, off + pos, max(cap - pos, 0), reach)
        counts[i] = m
        pos += m
    return pos


@nb.njit(cache=True)
def _place_chunk(lo, hi, fluid_only, x, period, xs, ks, radius2, dims, cell_start, order, cell_of,
                 scratch, off, cap, used, counts, start, nbr, reach):
    """Copy the rows lo..hi-1 of :func:`_scan_chunk` to their place in nbr (consecutive rows, so
    one block), or scan them again, writing, where they did not fit."""
    if used <= cap:
        base = start[lo]
        for q in range(used):
            nbr[base + q] = scratch[off + q]
    else:
        for i in range(lo, hi):
            _scan_row_sorted(i, x, period, fluid_only, radius2, dims, cell_start, order, cell_of,
                             xs, ks, nbr, start[i], counts[i], reach)


@nb.njit(cache=True)
def build_pair_list(x, kind, rows, cand, radius, origin, period):
    """Neighbour list of the particles ``rows`` among the particles ``cand`` (both index arrays,
    increasing) within ``radius`` (m), for set-up work such as the wall's static sums; origin,
    period: the periodic box as in :func:`build_neighbour_list`.

    Returns (start (len(rows) + 1,), nbr) as :func:`build_neighbour_list`.
    """
    dims, cell_start, order, cell_of = build_cells(x, cand, radius, origin, period)
    radius2 = radius * radius
    empty = np.empty(0, np.int32)
    start = np.zeros(rows.shape[0] + 1, np.int64)
    for k in range(rows.shape[0]):
        start[k + 1] = start[k] + _scan_row(rows[k], x, period, kind, False, radius2, dims, cell_start,
                                            order, cell_of, empty, 0, 0)
    nbr = np.empty(start[rows.shape[0]], np.int32)
    for k in range(rows.shape[0]):
        _scan_row(rows[k], x, period, kind, False, radius2, dims, cell_start, order, cell_of, nbr, start[k],
                  start[k + 1] - start[k])
    return start, nbr


@register_jitable
def _point_cell(p, origin, side, dims, period):
    """The cell index of coordinate p along one axis (wrapped along a periodic one)."""
    c = int(math.floor((p - origin) / side))
    if period > 0.0:
        c %= dims
    return c


@register_jitable
def _scan_point(k, points, x, period, radius2, origin, side, dims, cell_start, order, j_end, out,
                offset):
    """Count (out of size 0) or write the particles j < j_end within sqrt(radius2) of points[k];
    returns the count. Also the CUDA backend's (no allocation: one body for both)."""
    x0, nx = _adjacent(_point_cell(points[k, 0], origin[0], side[0], dims[0], period[0]), dims[0],
                       period[0] > 0.0)
    y0, ny = _adjacent(_point_cell(points[k, 1], origin[1], side[1], dims[1], period[1]), dims[1],
                       period[1] > 0.0)
    z0, nz = _adjacent(_point_cell(points[k, 2], origin[2], side[2], dims[2], period[2]), dims[2],
                       period[2] > 0.0)
    count = 0
    write = out.shape[0] > 0
    for oa in range(nx):
        ax = (x0 + oa) % dims[0]
        for ob in range(ny):
            ay = (y0 + ob) % dims[1]
            for oc in range(nz):
                az = (z0 + oc) % dims[2]
                cc = (ax * dims[1] + ay) * dims[2] + az
                for q in range(cell_start[cc], cell_start[cc + 1]):
                    j = order[q]
                    if j >= j_end:
                        continue
                    dx, dy, dz, _ = separation_to(points, k, x, j, period)
                    if dx * dx + dy * dy + dz * dz < radius2:
                        if write:
                            out[offset + count] = j
                        count += 1
    return count


@nb.njit(parallel=True, cache=True)
def build_point_list(points, x, cand, radius, origin, period):
    """Neighbour list of points that are not particles (e.g. the mirror points of the fang2006
    wall) among the particles ``cand`` (indices, increasing) within ``radius`` (m); origin,
    period (3,) m: the periodic box as in :func:`build_neighbour_list`.

    points: (P, 3) m. Returns (start (P + 1,) int64, nbr int32) as :func:`build_neighbour_list`,
    in the same fixed order (cell by cell, then by index); a point outside the particles' cells
    has an empty row.
    """
    n_points = points.shape[0]
    start = np.zeros(n_points + 1, np.int64)
    if cand.shape[0] == 0:
        return start, np.empty(0, np.int32)
    dims, cell_start, order, cell_of = build_cells(x, cand, radius, origin, period)
    grid_origin, _, side = cell_grid(x, cand, radius, origin, period)   # build_cells' cells
    radius2 = radius * radius
    empty = np.empty(0, np.int32)
    counts = np.empty(n_points, np.int64)
    for k in nb.prange(n_points):
        counts[k] = _scan_point(k, points, x, period, radius2, grid_origin, side, dims, cell_start,
                                order, x.shape[0], empty, 0)
    for k in range(n_points):
        start[k + 1] = start[k] + counts[k]
    nbr = np.empty(start[n_points], np.int32)
    for k in nb.prange(n_points):
        _scan_point(k, points, x, period, radius2, grid_origin, side, dims, cell_start, order,
                    x.shape[0], nbr, start[k])
    return start, nbr


@nb.njit(parallel=True, cache=True)
def half_pair_list(n_fluid, start, nbr, n_chunks):
    """The half list of the fluid rows of a :func:`build_neighbour_list` list, for
    :func:`vesph.backends.cpu.momentum_pass_half`: row i keeps the neighbours j > i (every wall neighbour
    and the fluid ones after i, in the full list's order), so that each fluid-fluid pair is listed once.

    The rows are split into ``n_chunks`` consecutive chunks of about equal numbers of listed
    pairs; chunk ch (rows bounds[ch] .. bounds[ch + 1] - 1) writes the rows bounds[ch] ..
    band_end[ch] - 1 (its own and the fluid neighbours after them), rows band_off[ch] ..
    band_off[ch + 1] - 1 of the scratch array.

    Returns (hstart (n_fluid + 1,) int64, hnbr int32, bounds (n_chunks + 1,) int64,
    band_off (n_chunks + 1,) int64, band_end (n_chunks,) int64).
    """
    counts = np.empty(n_fluid, np.int64)
    for i in nb.prange(n_fluid):
        m = 0
        for k in range(start[i], start[i + 1]):
            if nbr[k] > i:
                m += 1
        counts[i] = m
    hstart = np.empty(n_fluid + 1, np.int64)
    hstart[0] = 0
    for i in range(n_fluid):
        hstart[i + 1] = hstart[i] + counts[i]
    hnbr = np.empty(hstart[n_fluid], np.int32)
    for i in nb.prange(n_fluid):
        # without a branch on j > i (half the pairs, at random: it was mispredicted often): each
        # neighbour is written to the next free place of the row, which only a kept one keeps
        q = hstart[i]
        end = hstart[i + 1]
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            if q < end:
                hnbr[q] = j
            q += np.int64(j > i)
    # chunk ch starts at the first row with at least ch / n_chunks of the pairs before it
    bounds = np.empty(n_chunks + 1, np.int64)
    total = hstart[n_fluid]
    row = 0
    for ch in range(n_chunks):
        target = (total * ch) // n_chunks
        while row < n_fluid and hstart[row] < target:
            row += 1
        bounds[ch] = row
    bounds[n_chunks] = n_fluid
    band_end = np.empty(n_chunks, np.int64)
    for ch in nb.prange(n_chunks):
        end = bounds[ch + 1]
        for i in range(bounds[ch], bounds[ch + 1]):
            for k in range(hstart[i], hstart[i + 1]):
                j = hnbr[k]
                if j < n_fluid and j + 1 > end:
                    end = j + 1
        band_end[ch] = end
    band_off = np.empty(n_chunks + 1, np.int64)
    band_off[0] = 0
    for ch in range(n_chunks):
        band_off[ch + 1] = band_off[ch] + band_end[ch] - bounds[ch]
    return hstart, hnbr, bounds, band_off, band_end
