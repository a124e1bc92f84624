"""CUDA backend: one GPU thread per row of :mod:`vesph.rows`, the state on the device.

Nothing here computes physics: each kernel takes its thread's row and calls the one row body of
:mod:`vesph.rows` that the CPU backend calls too (numba-cuda compiles the ``register_jitable``
bodies as device functions). What is this module's own:

* the loops: ``cuda.grid(1)`` kernels instead of ``prange``;
* the neighbour lists, built on the device with the CPU's own row scans
  (:func:`vesph.neighbours._scan_row`, ``_scan_point``): a cell list (counting sort with atomics,
  then each cell sorted by index, so that a list is the same whatever the atomics' order) over
  a fixed box, a count pass, a prefix sum and a fill pass; rebuilt, as on the CPU, once a fluid
  particle has moved half the skin (a device reduction of the displacement);
* the memory: every array lives on the device; :meth:`CudaBackend.download` copies back only
  the arrays asked for (diagnostics need x, v, rho of the fluid).

Its cell grid differs from the CPU's (a fixed box instead of the particles' bounding box), so
neighbours are listed in another order and sums differ from the CPU's by round-off only.
Half-pair passes are the CPU's alone: on the GPU a pair's two terms would race.

Run without a GPU under numba's simulator: ``NUMBA_ENABLE_CUDASIM=1`` (set before numba.cuda is
first imported); see tests/test_cuda_sim.py.
"""

import math

import numpy as np

from .. import rows
from ..device import check_device, cuda
from ..geometry import domain_bounds
from ..neighbours import _scan_point, _scan_row
from ..params import Neighbours, Rates, State, Walls
from . import CUDA_SUPPORTS

THREADS = 128                   # threads per block of the particle kernels
SCAN_BLOCK = 256                # threads per block of the prefix sum
LIST_ROOM = 1.2                 # a neighbour list's device array holds this times its pairs

SUPPORTS = CUDA_SUPPORTS        # declared in vesph.backends (no numba.cuda import to validate a case)


def _blocks(n, threads=THREADS):
    return max(1, (n + threads - 1) // threads)


if cuda is not None:
    # ----------------------------------------------------------------------------------------
    # Cell list and neighbour lists
    # ----------------------------------------------------------------------------------------

    @cuda.jit
    def _bin(n, x, lo, side, dims, cell_of, cell_count):
        """cell_of[i] = the cell of particle i (clamped into the grid); cell_count[c] += 1."""
        i = cuda.grid(1)
        if i < n:
            c = 0
            for a in range(3):
                q = int(math.floor((x[i, a] - lo[a]) / side[a]))
                q = min(max(q, 0), dims[a] - 1)
                c = c * dims[a] + q
            cell_of[i] = c
            cuda.atomic.add(cell_count, c, 1)

    @cuda.jit
    def _block_scan(a, n, out, block_sums):
        """Inclusive prefix sum of a[0:n] within blocks of SCAN_BLOCK (Hillis-Steele); block totals."""
        tmp = cuda.shared.array(SCAN_BLOCK, dtype=np.int32)
        tid = cuda.threadIdx.x
        i = cuda.blockIdx.x * SCAN_BLOCK + tid
        tmp[tid] = a[i] if i < n else 0
        cuda.syncthreads()
        off = 1
        while off < SCAN_BLOCK:
            t = 0
            if tid >= off:
                t = tmp[tid - off]
            cuda.syncthreads()
            tmp[tid] += t
            cuda.syncthreads()
            off *= 2
        if i < n:
            out[i] = tmp[tid]
        if tid == SCAN_BLOCK - 1:
            block_sums[cuda.blockIdx.x] = tmp[tid]

    @cuda.jit
    def _add_block_offsets(out, n, scanned_sums):
        i = cuda.grid(1)
        if i < n:
            b = i // SCAN_BLOCK
            if b > 0:
                out[i] += scanned_sums[b - 1]

    @cuda.jit
    def _zero(a, n):
        i = cuda.grid(1)
        if i < n:
            a[i] = 0

    @cuda.jit
    def _scatter(n, cell_of, cell_start, cursor, order):
        """order[cell_start[c] + k] = the k-th particle (in atomic order) of cell c."""
        i = cuda.grid(1)
        if i < n:
            c = cell_of[i]
            order[cell_start[c] + cuda.atomic.add(cursor, c, 1)] = i

    @cuda.jit
    def _sort_cells(n_cells, cell_start, order):
        """Each cell's particles in increasing index (insertion sort; a few dozen per cell)."""
        c = cuda.grid(1)
        if c < n_cells:
            for k in range(cell_start[c] + 1, cell_start[c + 1]):
                v = order[k]
                q = k - 1
                while q >= cell_start[c] and order[q] > v:
                    order[q + 1] = order[q]
                    q -= 1
                order[q + 1] = v

    @cuda.jit
    def _scan_rows(n_fluid, n_rows, x, period, kind, radius2, dims, cells, nl, write):
        """Count (write False: into nl.start[i + 1]) or write the neighbours of every row."""
        i = cuda.grid(1)
        if i < n_rows:
            cell_start, order, cell_of = cells
            if write:
                _scan_row(i, x, period, kind, i >= n_fluid, radius2, dims, cell_start, order,
                          cell_of, nl.nbr, nl.start[i], nl.start[i + 1] - nl.start[i])
            else:
                nl.start[i + 1] = _scan_row(i, x, period, kind, i >= n_fluid, radius2, dims,
                                            cell_start, order, cell_of, nl.nbr, 0, 0)

    @cuda.jit
    def _scan_points(n_points, points, x, period, radius2, grid, cells, j_end, pl, write):
        """Count (into pl.start[k + 1]) or write the particles j < j_end near each point."""
        k = cuda.grid(1)
        if k < n_points:
            lo, side, dims = grid
            cell_start, order, _ = cells
            if write:
                _scan_point(k, points, x, period, radius2, lo, side, dims, cell_start, order,
                            j_end, pl.nbr, pl.start[k])
            else:
                pl.start[k + 1] = _scan_point(k, points, x, period, radius2, lo, side, dims,
                                              cell_start, order, j_end, pl.nbr[:0], 0)

    @cuda.jit
    def _max_displacement2(n, x, x_ref, period, out):
        i = cuda.grid(1)
        if i < n:
            cuda.atomic.max(out, 0, rows.displacement2_row(i, x, x_ref, period))

    @cuda.jit
    def _copy_rows(n, src, dst):
        i = cuda.grid(1)
        if i < n:
            for a in range(src.shape[1]):
                dst[i, a] = src[i, a]

    # ----------------------------------------------------------------------------------------
    # The passes of vesph.scheme: each calls its row body of vesph.rows
    # ----------------------------------------------------------------------------------------

    @cuda.jit
    def _pressure(n_fluid, st, mat, opt):
        i = cuda.grid(1)
        if i < n_fluid:
            rows.pressure_row(i, st, mat, opt)

    @cuda.jit
    def _kernel_sums(n_fluid, nl, x, period, rho, ker, mass_sum, volume_sum):
        i = cuda.grid(1)
        if i < n_fluid:
            num, den = rows.kernel_sums_row(i, nl, x, period, rho, ker)
            mass_sum[i] = num
            volume_sum[i] = den

    @cuda.jit
    def _set_density(n_fluid, rho, num, den, scale, use_den):
        """rho = scale * num (summation density) or num / den (Shepard filter) for the fluid."""
        i = cuda.grid(1)
        if i < n_fluid:
            if use_den:
                rho[i] = num[i] / den[i]
            else:
                rho[i] = num[i] * scale

    @cuda.jit
    def _fang_wall(n_wall, first_wall, pl, st, geo, wl, ker, mat, opt):
        k = cuda.grid(1)
        if k < n_wall:
            rows.fang_row(k, first_wall, pl, st, geo, wl, ker, mat, opt)

    @cuda.jit
    def _mirror_velocity(n_out, first_out, pl, st, geo, wl, ker):
        k = cuda.grid(1)
        if k < n_out:
            rows.mirror_velocity_row(k, first_out, pl, wl.out_mirror, st, geo, ker)

    @cuda.jit
    def _gradient(n_fluid, n_rows, nl, st, rt, geo, wl, ker, mat, opt):
        i = cuda.grid(1)
        if i < n_fluid:
            rows.fluid_gradient_row(i, n_fluid, nl, st, rt, geo, ker, mat, opt)
        elif i < n_rows:
            rows.wall_on_row(i, n_fluid, nl, st, geo, wl, ker, mat, opt)

    @cuda.jit
    def _advanced_pressure(n_fluid, st, rt, mat, opt):
        i = cuda.grid(1)
        if i < n_fluid:
            rows.advanced_pressure_row(i, st, rt, mat, opt)

    @cuda.jit
    def _wall_on(n_fluid, n_rows, nl, st, geo, wl, ker, mat, opt):
        i = n_fluid + cuda.grid(1)
        if i < n_rows:
            rows.wall_on_row(i, n_fluid, nl, st, geo, wl, ker, mat, opt)

    @cuda.jit
    def _copy_wall_out(n_out, first_out, link, st):
        k = cuda.grid(1)
        if k < n_out:
            rows.copy_wall_out_row(k, first_out, link, st)

    @cuda.jit
    def _stress(n, st, mat, opt):
        i = cuda.grid(1)
        if i < n:
            rows.stress_row(i, st, mat, opt)

    @cuda.jit
    def _momentum(n_fluid, nl, st, rt, geo, ker, mat, opt):
        i = cuda.grid(1)
        if i < n_fluid:
            rows.momentum_row(i, n_fluid, nl, st, rt, geo, ker, mat, opt)

    @cuda.jit
    def _surface_normal(n_fluid, nl, st, geo, ker, wl, sf):
        i = cuda.grid(1)
        if i < n_fluid:
            rows.surface_normal_row(i, n_fluid, nl, st, geo, ker, wl, sf)

    @cuda.jit
    def _curvature(n_fluid, nl, st, geo, ker, opt, sf):
        i = cuda.grid(1)
        if i < n_fluid:
            rows.curvature_row(i, n_fluid, nl, st, geo, ker, opt, sf)

    @cuda.jit
    def _surface_force(n_fluid, st, rt, sf):
        i = cuda.grid(1)
        if i < n_fluid:
            rows.surface_force_row(i, st, rt, sf)

    @cuda.jit
    def _wall_stress_rate(n_wall_on, n_fluid, st, rt, wl, mat, opt):
        k = cuda.grid(1)
        if k < n_wall_on:
            rows.wall_stress_rate_row(k, n_fluid, st, rt, wl, mat, opt)

    @cuda.jit
    def _kick(n_fluid, n_wall_tau, half_dt, st, rt, mat, opt):
        i = cuda.grid(1)
        if i < n_fluid:
            rows.kick_row(i, half_dt, st, rt, mat, opt)
        if i < n_wall_tau:
            rows.wall_kick_row(i, n_fluid, half_dt, st, rt, mat, opt)

    @cuda.jit
    def _shift_field(n_fluid, st, mat, field):
        i = cuda.grid(1)
        if i < n_fluid:
            rows.shift_field_row(i, st, mat, field)

    @cuda.jit
    def _shifting(n_fluid, nl, st, geo, ker, opt, wl, shift, field, dr, dphi):
        i = cuda.grid(1)
        if i < n_fluid:
            rows.shifting_row(i, n_fluid, nl, st, geo, ker, opt, wl, shift, field, dr, dphi)

    @cuda.jit
    def _apply_shift(n_fluid, st, geo, mat, opt, shift, field, dr, dphi, periodic):
        i = cuda.grid(1)
        if i < n_fluid:
            rows.apply_shift_row(i, st, mat, opt, shift, field, dr, dphi)
            if periodic:
                rows.wrap_row(i, st.x, geo)

    @cuda.jit
    def _drift(n_fluid, dt, st, geo, periodic):
        i = cuda.grid(1)
        if i < n_fluid:
            rows.drift_row(i, dt, st)
            if periodic:
                rows.wrap_row(i, st.x, geo)


# --------------------------------------------------------------------------------------------
# The backend object
# --------------------------------------------------------------------------------------------

def _device(a):
    """A device copy of host array a (an empty array becomes one row of zeros: kernels get counts)."""
    if a.size == 0:
        a = np.zeros((1,) + a.shape[1:], a.dtype)
    return cuda.to_device(np.ascontiguousarray(a))


class CudaBackend:
    """Runs the passes of :func:`vesph.scheme.rate_passes` on the GPU.

    Built from a Simulation whose host arrays hold the initial state; after that the device
    arrays (``st``, ``rt``, ``wl``, ``x_ref``) are the state, and :meth:`download` refreshes
    the host arrays named.
    """

    name = "cuda"

    def __init__(self, sim):
        check_device()
        self.sim = sim
        self.st = State(*(_device(a) for a in sim.st))
        self.rt = Rates(*(_device(a) for a in sim.rt))
        self.wl = Walls(*(_device(a) for a in sim.wl))
        self.geo = type(sim.geo)(*(_device(a) for a in sim.geo))
        self.kind = _device(sim.kind)
        self.x_ref = _device(sim.x_ref)
        nf = max(sim.n_fluid, 1)
        self.mass_sum = cuda.device_array(nf, dtype=sim.dtype)
        self.volume_sum = cuda.device_array(nf, dtype=sim.dtype)
        self._disp = cuda.device_array(1, dtype=sim.dtype)
        self.dr = _device(sim.dr)           # the shift's scratch (numerics.shifting)
        self.shift_field = _device(sim.shift_field)
        self.dphi = _device(sim.dphi)
        # fluid.surface_tension: the normals' and curvature's scratch on the device
        self.sf = type(sim.sf)(*(_device(a) if isinstance(a, np.ndarray) else a for a in sim.sf))
        self._grid(sim)
        self.nl = self.pl_fang = self.pl_out = None

    # -- the cell grid over the domain -------------------------------------------------------
    def _grid(self, sim):
        """Cells of side >= 2h + skin over the domain of the blow-up check (particles outside
        are clamped into the edge cells); along a periodic axis the box in whole cells."""
        radius = 2.0 * sim.h + sim.skin
        lo, hi = domain_bounds(sim.case)
        glo, side, dims = np.empty(3), np.empty(3), np.empty(3, np.int64)
        for a in range(3):
            if sim.period[a] > 0:
                glo[a] = sim.box_origin[a]
                dims[a] = max(1, int(float(sim.period[a]) / radius))
                side[a] = float(sim.period[a]) / dims[a]
            else:
                glo[a] = lo[a] - radius
                side[a] = radius
                dims[a] = int((hi[a] - lo[a] + 2.0 * radius) / radius) + 1
        self.radius = radius
        self.grid = (cuda.to_device(glo.astype(sim.dtype)), cuda.to_device(side.astype(sim.dtype)),
                     cuda.to_device(dims))
        self.dims = tuple(int(d) for d in dims)
        self.n_cells = int(np.prod(dims))
        N = sim.x.shape[0]
        self.cell_of = cuda.device_array(N, dtype=np.int32)
        self.cell_count = cuda.device_array(self.n_cells, dtype=np.int32)
        self.cursor = cuda.device_array(self.n_cells, dtype=np.int32)
        self.cell_start = cuda.to_device(np.zeros(self.n_cells + 1, dtype=np.int32))
        self.order = cuda.device_array(N, dtype=np.int32)
        self._scan_levels = []
        m = max(self.n_cells, N + 1)
        while True:
            nb_ = _blocks(m, SCAN_BLOCK)
            self._scan_levels.append((cuda.device_array(nb_, dtype=np.int32),
                                      cuda.device_array(nb_, dtype=np.int32)))
            if nb_ == 1:
                break
            m = nb_

    def _scan(self, a, n, out, level=0):
        """Inclusive prefix sum of the int32 device array a[0:n] into out[0:n], on the device."""
        sums, sums_scanned = self._scan_levels[level]
        nb_ = _blocks(n, SCAN_BLOCK)
        _block_scan[nb_, SCAN_BLOCK](a, n, out, sums)
        if nb_ > 1:
            self._scan(sums, nb_, sums_scanned, level + 1)
            _add_block_offsets[_blocks(n), THREADS](out, n, sums_scanned)

    def synchronize(self):
        """Wait for the kernels launched so far (for timings)."""
        cuda.synchronize()

    # -- memory ------------------------------------------------------------------------------
    def _pairs(self, names):
        sim = self.sim
        for name in names:
            if name == "x_ref":
                yield sim.x_ref, self.x_ref
            elif name == "wet":
                yield sim.wl.wet, self.wl.wet
            elif name == "kbar":
                yield sim.sf.kbar, self.sf.kbar
            elif name in State._fields:
                yield getattr(sim, name), getattr(self.st, name)
            else:
                yield getattr(sim, name), getattr(self.rt, name)

    ALL = State._fields + ("dv", "drho", "dtau", "dtau_wall", "x_ref", "wet", "kbar")

    def upload(self, names=None):
        """Copy the named host arrays of the Simulation onto the device (default: all of the state)."""
        for host, dev in self._pairs(names or self.ALL):
            if host.size:
                dev.copy_to_device(np.ascontiguousarray(host))

    def download(self, names=None):
        """Copy the named device arrays into the Simulation's host arrays, in place (default: all)."""
        for host, dev in self._pairs(names or self.ALL):
            if host.size:
                host[...] = dev.copy_to_host()

    # -- neighbours --------------------------------------------------------------------------
    def _cells(self, n):
        """Cell list of particles 0 .. n-1 on the device: (cell_start, order, cell_of)."""
        nc = self.n_cells
        _zero[_blocks(nc), THREADS](self.cell_count, nc)
        _zero[_blocks(nc), THREADS](self.cursor, nc)
        lo, side, dims = self.grid
        _bin[_blocks(n), THREADS](n, self.st.x, lo, side, dims, self.cell_of, self.cell_count)
        self._scan(self.cell_count, nc, self.cell_start[1:])
        _scatter[_blocks(n), THREADS](n, self.cell_of, self.cell_start, self.cursor, self.order)
        _sort_cells[_blocks(nc), THREADS](nc, self.cell_start, self.order)
        return self.cell_start, self.order, self.cell_of

    def _list(self, old, n_rows, count, fill):
        """A Neighbours list of n_rows rows: count(nl) writes the counts into start[1:], fill(nl)
        the neighbours; the device array of the old list is kept if it has room."""
        start = cuda.to_device(np.zeros(n_rows + 1, np.int32)) if old is None else old.start
        nbr = cuda.device_array(1, np.int32) if old is None else old.nbr
        nl = Neighbours(start, nbr)
        count(nl)
        self._scan(start[1:], n_rows, start[1:])
        total = int(start[n_rows:n_rows + 1].copy_to_host()[0])
        if nbr.shape[0] < max(total, 1):
            nl = Neighbours(start, cuda.device_array(int(total * LIST_ROOM) + 64, np.int32))
        fill(nl)
        return nl

    def neighbours(self, force=False):
        """Rebuild the lists once a fluid particle has moved half the skin (as the CPU does)."""
        s = self.sim
        nf = s.n_fluid
        if not force and self.nl is not None:
            self._disp.copy_to_device(np.zeros(1, s.dtype))
            _max_displacement2[_blocks(nf), THREADS](nf, self.st.x, self.x_ref, self.geo.period,
                                                     self._disp)
            if float(self._disp.copy_to_host()[0]) < (0.5 * s.skin) ** 2:
                return
        _copy_rows[_blocks(nf), THREADS](nf, self.st.x, self.x_ref)
        r2 = s.typed(self.radius * self.radius)
        x, period = self.st.x, self.geo.period
        N = s.x.shape[0]
        cells = self._cells(N)
        nr = s.list_rows
        dims = self.grid[2]

        def rows_pass(write):
            return lambda nl: _scan_rows[_blocks(nr), THREADS](nf, nr, x, period, self.kind, r2, dims,
                                                               cells, nl, write)
        self.nl = self._list(self.nl, nr, rows_pass(False), rows_pass(True))
        if s.fang or s.wall_mirror:
            def points_pass(points, n_points, write):
                return lambda pl: _scan_points[_blocks(n_points), THREADS](
                    n_points, points, x, period, r2, self.grid, cells, nf, pl, write)
            if s.fang:
                npt = s.wl.fang_mirror.shape[0]
                pts = self.wl.fang_mirror
                self.pl_fang = self._list(self.pl_fang, npt, points_pass(pts, npt, False),
                                          points_pass(pts, npt, True))
            if s.wall_mirror:
                npt = s.wl.out_mirror.shape[0]
                pts = self.wl.out_mirror
                self.pl_out = self._list(self.pl_out, npt, points_pass(pts, npt, False),
                                         points_pass(pts, npt, True))
        s.n_neighbour_builds += 1

    # -- the passes of vesph.scheme ----------------------------------------------------------
    def _kernel_sums(self):
        s = self.sim
        nf = s.n_fluid
        _kernel_sums[_blocks(nf), THREADS](nf, self.nl, self.st.x, self.geo.period, self.st.rho,
                                           s.ker, self.mass_sum, self.volume_sum)

    def summation_density(self):
        s = self.sim
        self._kernel_sums()
        _set_density[_blocks(s.n_fluid), THREADS](s.n_fluid, self.st.rho, self.mass_sum,
                                                  self.volume_sum, s.typed(s.summation_scale), False)

    def density_filter(self):
        """Shepard filter of the fluid density (numerics.density_filter_every)."""
        s = self.sim
        self._kernel_sums()
        _set_density[_blocks(s.n_fluid), THREADS](s.n_fluid, self.st.rho, self.mass_sum,
                                                  self.volume_sum, s.typed(1.0), True)

    def pressure(self):
        s = self.sim
        _pressure[_blocks(s.n_fluid), THREADS](s.n_fluid, self.st, s.mat, s.opt)

    def fang_wall(self):
        s = self.sim
        nw = s.wl.fang_mirror.shape[0]
        _fang_wall[_blocks(nw), THREADS](nw, s.n_fluid, self.pl_fang, self.st, self.geo, self.wl,
                                         s.ker, s.mat, s.opt)

    def mirror_velocity(self):
        s = self.sim
        n_out = s.wl.out_mirror.shape[0]
        _mirror_velocity[_blocks(n_out), THREADS](n_out, s.n_rows, self.pl_out, self.st, self.geo,
                                                  self.wl, s.ker)

    def gradient(self):
        s = self.sim
        nr = s.gradient_rows
        _gradient[_blocks(nr), THREADS](s.n_fluid, nr, self.nl, self.st, self.rt, self.geo,
                                        self.wl, s.ker, s.mat, s.opt)

    def advanced_pressure(self):
        s = self.sim
        _advanced_pressure[_blocks(s.n_fluid), THREADS](s.n_fluid, self.st, self.rt, s.mat, s.opt)

    def wall_on(self):
        s = self.sim
        n_wall = s.list_rows - s.n_fluid
        if n_wall > 0:
            _wall_on[_blocks(n_wall), THREADS](s.n_fluid, s.list_rows, self.nl, self.st, self.geo,
                                               self.wl, s.ker, s.mat, s.opt)

    def copy_wall_out(self):
        s = self.sim
        n_out = s.wl.link.shape[0]
        _copy_wall_out[_blocks(n_out), THREADS](n_out, s.n_rows, self.wl.link, self.st)

    def stress(self):
        s = self.sim
        N = s.x.shape[0]
        _stress[_blocks(N), THREADS](N, self.st, s.mat, s.opt)

    def momentum(self):
        s = self.sim
        _momentum[_blocks(s.n_fluid), THREADS](s.n_fluid, self.nl, self.st, self.rt, self.geo,
                                               s.ker, s.mat, s.opt)

    def surface_normal(self):
        s = self.sim
        _surface_normal[_blocks(s.n_fluid), THREADS](s.n_fluid, self.nl, self.st, self.geo,
                                                     s.ker, self.wl, self.sf)

    def curvature(self):
        s = self.sim
        _curvature[_blocks(s.n_fluid), THREADS](s.n_fluid, self.nl, self.st, self.geo, s.ker,
                                                s.opt, self.sf)

    def surface_force(self):
        s = self.sim
        _surface_force[_blocks(s.n_fluid), THREADS](s.n_fluid, self.st, self.rt, self.sf)

    def wall_stress_rate(self):
        s = self.sim
        n_on = s.dtau_wall.shape[0]
        _wall_stress_rate[_blocks(n_on), THREADS](n_on, s.n_fluid, self.st, self.rt, self.wl,
                                                  s.mat, s.opt)

    # -- the stages of the step --------------------------------------------------------------
    def kick(self, half_dt):
        s = self.sim
        n = max(s.n_fluid, s.dtau_wall.shape[0])
        _kick[_blocks(n), THREADS](s.n_fluid, s.dtau_wall.shape[0], s.typed(half_dt), self.st,
                                   self.rt, s.mat, s.opt)

    def shift(self):
        """numerics.shifting: every shift from the unshifted state, then x, rho, tau moved (two
        kernels: the sync point between them), on the list that Simulation.step has brought up
        to date after the drift."""
        s = self.sim
        nf = s.n_fluid
        field = self.st.tau
        if s.shift_field.shape[0]:          # log-conformation: the shift corrects psi = log c
            field = self.shift_field
            _shift_field[_blocks(nf), THREADS](nf, self.st, s.mat, field)
        _shifting[_blocks(nf), THREADS](nf, self.nl, self.st, self.geo, s.ker, s.opt, self.wl,
                                        s.shift, field, self.dr, self.dphi)
        _apply_shift[_blocks(nf), THREADS](nf, self.st, self.geo, s.mat, s.opt, s.shift, field,
                                           self.dr, self.dphi, s.periodic)

    def drift(self, dt):
        s = self.sim
        _drift[_blocks(s.n_fluid), THREADS](s.n_fluid, s.typed(dt), self.st, self.geo, s.periodic)
