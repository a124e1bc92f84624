"""The simulation state and its time stepping (SPEC section 6).

Kick-drift-kick leapfrog, one rate evaluation per step, rho and tau kicked alongside v:

1. half kick v, rho, tau by dt/2 with the rates of step n;
2. drift x by dt with the half-step velocity;
3. evaluate the rates at the new positions (with the half-step v, rho, tau);
4. half kick again.

Wall particles never move and keep rho = rho0; their p, tau (and L) are re-derived at every rate
evaluation from the fluid. The improved wall (SPEC section 4) keeps v = 0 at wall particles; the
fang2006 wall (SPEC section 5) gives each the no-slip velocity of its mirror point.
"""

import math

import numba as nb
import numpy as np

from . import cpu
from .case import SEARCH_SKIN
from .geometry import FLUID, build_layout, domain_bounds
from .neighbours import build_neighbour_list, build_pair_list, build_point_list, half_pair_list
from .physics import eos_density, kernel_w
from .stability import choose_dt, likely_cause


def lattice_density(rho0, dx, h) -> float:
    """Summation density sum_j m W(|x_j|, h) of a perfect cubic lattice of spacing dx (kg/m^3).

    For the cubic spline at h = 1.5 dx it is 1.0018 rho0, not rho0: the summation density is scaled
    by rho0 over this, so that the undisturbed lattice has p = 0.
    """
    n = int(np.ceil(2.0 * h / dx))
    r = np.arange(-n, n + 1) * dx
    X, Y, Z = np.meshgrid(r, r, r, indexing="ij")
    dist = np.sqrt(X * X + Y * Y + Z * Z).ravel()
    return rho0 * dx ** 3 * sum(kernel_w(d, h) for d in dist)


class BlowUpError(RuntimeError):
    """The run became unstable; the message says where, what and the likely cause."""


class Simulation:
    """A drop-impact run in memory.

    Arrays (N particles, fluid first, then wall-on, then wall-out): ``x`` (N, 3) m, ``v`` (N, 3) m/s,
    ``rho`` (N,) kg/m^3, ``p`` (N,) Pa, ``tau`` (N, 6) Pa (xx, yy, zz, xy, xz, yz), ``L`` (N, 9) 1/s.
    Rates of the fluid: ``dv`` (nf, 3), ``drho`` (n_rows,), ``dtau`` (nf, 6). Every float array
    is of ``dtype`` (numerics.precision: np.float32 or np.float64), and so is every float scalar
    the passes get (``typed``), so that a float32 run computes in float32 throughout.
    """

    # the momentum pass evaluates each fluid-fluid pair once (cpu.momentum_pass_half), not from
    # both sides (cpu.momentum_pass): the same rates up to round-off, see docs/performance.md
    half_pairs = True
    # the same for the gradient pass (cpu.gradient_pass_half, needs half_pairs): off by default,
    # as it gains too little (docs/performance.md)
    half_pairs_gradient = False

    def __init__(self, case):
        self.case = case
        n = case.numerics
        f = case.fluid
        if n.threads > 0:
            nb.set_num_threads(min(n.threads, nb.config.NUMBA_NUM_THREADS))
        self.layout = build_layout(case)
        lay = self.layout
        self.n_fluid = lay.n_fluid
        self.n_rows = lay.n_fluid + lay.n_wall_on          # particles that own a neighbour row
        N = lay.n_total
        self.dtype = ft = n.dtype
        self.x = lay.x.astype(ft)
        self.kind = lay.kind
        self.v = np.zeros((N, 3), ft)
        if case.geometry.kind == "drop":            # the channel and the layer start at rest
            self.v[: self.n_fluid] = np.asarray(case.drop.velocity, dtype=np.float64)
        # the periodic box: length of each periodic axis (0 = not periodic) and its low corner, m;
        # in float64 for the layout's own lists (static wall densities), in dtype for the passes
        self._period64 = np.asarray(case.domain.period, dtype=np.float64)
        self._origin64 = np.asarray(case.domain.origin, dtype=np.float64)
        self.period = self._period64.astype(ft)
        self.box_origin = self._origin64.astype(ft)
        self.periodic = bool(self.period.any())
        self.rho = np.full(N, f.rho0, ft)
        if case.geometry.initial_pressure == "hydrostatic":     # the layer at rest under gravity
            g = math.sqrt(sum(gi * gi for gi in n.gravity))
            surface = case.geometry.depth + 0.5 * n.dx
            for i in range(self.n_fluid):
                self.rho[i] = eos_density(f.rho0 * g * (surface - lay.x[i, 2]), f.rho0, n.sound_speed)
        self.p = np.zeros(N, ft)
        self.tau = np.zeros((N, 6), ft)
        self.L = np.zeros((N, 9), ft)
        self.s = np.zeros((N, 6), ft)
        self.R = np.zeros((N, 6), ft)
        self.has_tension = np.zeros(N, np.bool_)
        self.dv = np.zeros((self.n_fluid, 3), ft)
        self.drho = np.zeros(self.n_rows, ft)
        self.dtau = np.zeros((self.n_fluid, 6), ft)
        self._mass_sum = np.zeros(self.n_fluid, ft)
        self._volume_sum = np.zeros(self.n_fluid, ft)

        self.h = n.h
        self.mass = f.rho0 * n.dx ** 3
        self.dt = choose_dt(case)
        self.polymer = f.model != "newtonian"
        # Newtonian: eta = eta_s + eta_p is the solvent viscosity and there is no polymer stress
        self.eta_solvent = f.eta_total if not self.polymer else f.eta_s
        self.w_dx = kernel_w(n.dx, self.h)
        self.summation_scale = f.rho0 / lattice_density(f.rho0, n.dx, self.h)
        self.n_exp = (kernel_w(0.0, self.h) / self.w_dx if n.artificial_stress_n == "paper"
                      else float(n.artificial_stress_n))
        self.gravity = np.asarray(n.gravity, dtype=ft)
        # b of the shear components of R (eq. 14): numerics.artificial_stress_components
        self.b_shear = n.artificial_stress_b if n.artificial_stress_components == "all" else 0.0
        self.step_count = 0
        self.t = 0.0
        self._start = None
        self._nbr = None
        self._half = None           # half_pair_list's arrays and the scratch of momentum_pass_half
        self._gbuf = None           # the scratch of gradient_pass_half
        self.skin = SKIN_FRACTION * 2.0 * self.h
        self.x_ref = self.x[: self.n_fluid].copy()
        self.n_neighbour_builds = 0
        self.rho_wall_static = self._wall_static_density()
        # numerics.wall_polymer_stress = "constitutive": the wall-on particles' tau is state,
        # kicked with its eq. 12 rate like the fluid's; tau_wall is that part of tau, (n_wall_on, 6) Pa
        self.wall_tau = self.polymer and n.wall_polymer_stress == "constitutive"
        self.tau_wall = self.tau[self.n_fluid:self.n_rows] if self.wall_tau else np.zeros((0, 6), ft)
        self.dtau_wall = np.zeros_like(self.tau_wall)
        # the wall-on particles' unit normals into the fluid, (n_wall_on, 3), from their first
        # linked wall-out particle: n = (x_on - x_out) / |x_on - x_out|
        self.wall_normal = np.zeros((self.tau_wall.shape[0], 3), ft)
        if self.wall_tau:
            k_on = lay.link - self.n_fluid                  # wall-on index of each wall-out particle
            on, first = np.unique(k_on, return_index=True)  # the first wall-out of each wall-on
            d = lay.x[lay.link[first]] - lay.x[self.n_rows + first]
            self.wall_normal[on] = (d / np.linalg.norm(d, axis=1)[:, None]).astype(ft)
        # numerics.wall_velocity = "mirror": each wall-out particle's mirror point through its
        # linked wall-on particle (n_wall_out, 3) m, and the fluid neighbours of those points
        self.wall_mirror = n.wall_velocity == "mirror"
        if self.wall_mirror:
            out = lay.x[self.n_rows:]
            self.out_mirror = (2.0 * lay.x[lay.link] - out).astype(ft)
            self._ostart = self._onbr = None
        # the wall neighbours that gradient_pass adds to the wall-on rows' L: the static wall-wall
        # list with numerics.wall_velocity = "mirror", else none
        self._wall_list = ((self._wstart, self._wnbr) if self.wall_mirror
                           else (np.zeros(lay.n_wall_on + 1, np.int64), np.empty(0, np.int32)))
        self.fang = case.wall.boundary == "fang2006"
        # rows of the Verlet list: the fang2006 wall takes nothing from wall-on rows
        self._list_rows = self.n_fluid if self.fang else self.n_rows
        if self.fang:
            mirror = np.empty((N - self.n_fluid, 3))        # (n_wall, 3) m, from the float64 layout
            cpu.mirror_points(self.layout.x, self.n_fluid, n.dx, mirror)
            self.mirror = mirror.astype(ft)
            self.rho_mirror_static = self._mirror_static_density(mirror)
            self._mstart = self._mnbr = None
        self._gpu = None
        if n.device == "cuda":   # from here on the state lives on the GPU (vesph.cuda)
            from .cuda import CudaBackend

            self._gpu = CudaBackend(self)
        self.compute_rates()

    def typed(self, value):
        """A float scalar argument of the passes, in the state's float type ``dtype``."""
        return self.dtype(value)

    def _kernel_sums(self):
        t = self.typed
        cpu.kernel_sums(self.n_fluid, self._start, self._nbr, self.x, self.period, self.rho,
                        t(self.mass), t(self.h), self._mass_sum, self._volume_sum)

    def _wall_static_density(self) -> np.ndarray:
        """(N,) the wall's own part of each wall-on particle's summation density, kg/m^3 (0 elsewhere).

        Computed in float64 from the layout (the wall never moves), stored in ``dtype``."""
        x = self.layout.x
        out = np.zeros(x.shape[0])
        rows = np.arange(self.n_fluid, self.n_rows, dtype=np.int64)
        cand = np.arange(self.n_fluid, x.shape[0], dtype=np.int64)
        # the static wall-wall list of the wall-on rows (also gradient_pass's wall list, see __init__)
        self._wstart, self._wnbr = np.zeros(rows.size + 1, np.int64), np.empty(0, np.int32)
        if rows.size:
            start, nbr = build_pair_list(x, self.kind, rows, cand, 2.0 * self.h, self._origin64,
                                         self._period64)
            cpu.static_self_density(rows, start, nbr, x, self._period64, self.mass, self.h, out)
            self._wstart, self._wnbr = start, nbr
        return out.astype(self.dtype)

    def _mirror_static_density(self, mirror) -> np.ndarray:
        """(n_wall,) the wall's part of the summation density at each mirror point, kg/m^3.

        Computed in float64 from the layout and ``mirror`` (n_wall, 3), stored in ``dtype``."""
        x = self.layout.x
        cand = np.arange(self.n_fluid, x.shape[0], dtype=np.int64)
        start, nbr = build_point_list(mirror, x, cand, 2.0 * self.h, self._origin64, self._period64)
        out = np.zeros(mirror.shape[0])
        cpu.point_density(mirror, start, nbr, x, self._period64, self.mass, self.h, out)
        return out.astype(self.dtype)

    # ----------------------------------------------------------------------------------------
    def compute_rates(self):
        """Evaluate every rate at the current state (the passes of :mod:`vesph.cpu`)."""
        if self._gpu is not None:
            return self._gpu.compute_rates()
        c = self.case
        n = c.numerics
        t = self.typed
        self.update_neighbours()
        if n.density == "summation":
            # rho_i = (rho0 / rho_lattice) sum_j m_j W_ij: a perfect lattice is exactly at rho0
            self._kernel_sums()
            self.rho[: self.n_fluid] = self._mass_sum * t(self.summation_scale)
        cpu.fluid_pressure(self.n_fluid, self.rho, t(c.fluid.rho0), t(n.sound_speed),
                           n.negative_pressure == "clip", self.p)
        if self.fang:
            cpu.fang_wall_pass(self.n_fluid, self._mstart, self._mnbr, self.mirror, self.x, self.period, self.v,
                               self.rho, self.p, self.tau, t(self.mass), t(self.h),
                               t(n.sound_speed), t(c.fluid.rho0), self.rho_mirror_static,
                               n.wall_pressure == "shepard-compression",
                               n.wall_viscous == "wall-gradient", n.gradient_correction, self.L)
        if self.wall_mirror:     # before the fluid's L, which sums over the wall-out velocities
            cpu.mirror_velocity_pass(self.n_rows, self._ostart, self._onbr, self.out_mirror, self.x,
                                     self.period, self.v, self.rho, t(self.mass), t(self.h))
        gargs = (self.x, self.period, self.v, self.rho, self.p, self.tau, t(self.mass), t(self.h),
                 t(n.sound_speed), t(n.density_diffusion), n.wall_viscous == "wall-gradient",
                 n.wall_pressure == "shepard-compression", t(c.fluid.rho0), self.rho_wall_static,
                 *self._wall_list, not self.wall_tau, n.gradient_correction, self.L, self.drho)
        if self.half_pairs and self.half_pairs_gradient:
            cpu.gradient_pass_half(self.n_fluid, self._list_rows, self._start, self._nbr,
                                   *self._half[:5], self._gradient_scratch(), *gargs)
        else:
            cpu.gradient_pass(self.n_fluid, self._list_rows, self._start, self._nbr, *gargs)
        if not self.fang:
            cpu.copy_wall_out(self.n_rows, self.layout.link, self.p, self.tau, self.L)
        cpu.stress_pass(self.x.shape[0], self.p, self.tau, self.L, self.rho, t(self.eta_solvent),
                        t(n.artificial_stress_b), t(self.b_shear), self.s, self.R, self.has_tension)
        args = (self.x, self.period, self.v, self.rho, self.p, self.tau, self.L, self.s, self.R,
                self.has_tension, t(self.mass), t(self.h), t(self.w_dx), t(self.n_exp),
                n.artificial_stress_b > 0.0, n.wall_tension, t(n.artificial_viscosity),
                t(n.sound_speed), self.gravity, self.polymer, t(c.fluid.eta_p), t(c.fluid.lambda1),
                t(c.fluid.epsilon), self.dv, self.dtau)
        if self.half_pairs:
            cpu.momentum_pass_half(self.n_fluid, *self._half, *args)
        else:
            cpu.momentum_pass(self.n_fluid, self._start, self._nbr, *args)
        if self.wall_tau:
            cpu.wall_stress_rate(self.n_fluid, self.tau, self.L, self.wall_normal, t(c.fluid.eta_p),
                                 t(c.fluid.lambda1), t(c.fluid.epsilon), self.dtau_wall)

    def _gradient_scratch(self):
        """The (n, cpu.GRADIENT_COLUMNS) scratch of cpu.gradient_pass_half for the current half list."""
        need = int(self._half[3][-1])
        if self._gbuf is None or self._gbuf.shape[0] < need:
            self._gbuf = np.empty((int(need * 1.25) + 64, cpu.GRADIENT_COLUMNS), self.dtype)
        return self._gbuf

    def update_neighbours(self, force=False):
        """Rebuild the Verlet neighbour list (radius 2h + skin) once a fluid particle has moved skin/2.

        The list depends only on the positions at its last build (``x_ref``), so a run resumed with
        ``x_ref`` rebuilds exactly the same list.
        """
        nf = self.n_fluid
        if (not force and self._nbr is not None
                and cpu.max_displacement(nf, self.x, self.x_ref, self.period) < 0.5 * self.skin):
            return
        if self._nbr is not None:
            # a particle far outside would make the cell grid of the list build absurdly large
            # (an allocation error, not a message): stop with the health check's message first
            self._check_inside(f"at step {self.step_count}, t = {self.t:.6g} s",
                               likely_cause(self.case, self.dt))
        self.x_ref[:] = self.x[:nf]
        radius = 2.0 * self.h + self.skin
        if self._start is None:
            self._start, self._nbr = build_neighbour_list(self.x, self.kind, nf, self._list_rows,
                                                          radius, radius, self.box_origin, self.period)
        else:       # one scan of the cells, into room sized from the last list's rows
            self._start, self._nbr = build_neighbour_list(self.x, self.kind, nf, self._list_rows,
                                                          radius, radius, self.box_origin, self.period,
                                                          np.diff(self._start))
        if self.half_pairs:    # each fluid-fluid pair once, for the momentum pass
            hstart, hnbr, bounds, band_off, band_end = half_pair_list(nf, self._start, self._nbr,
                                                                      MOMENTUM_CHUNKS)
            if self._half is None or self._half[-1].shape[0] < band_off[-1]:
                buf = np.empty((int(band_off[-1] * 1.25) + 64, 3), self.dtype)   # grows rarely
            else:
                buf = self._half[-1]
            self._half = (hstart, hnbr, bounds, band_off, band_end, buf)
        if self.fang:      # the mirror points' fluid neighbours, with the same radius and skin
            self._mstart, self._mnbr = build_point_list(self.mirror, self.x,
                                                        np.arange(nf, dtype=np.int64), radius,
                                                        self.box_origin, self.period)
        if self.wall_mirror:
            self._ostart, self._onbr = build_point_list(self.out_mirror, self.x,
                                                        np.arange(nf, dtype=np.int64), radius,
                                                        self.box_origin, self.period)
        self.n_neighbour_builds += 1

    def step(self):
        """Advance one time step dt (kick-drift-kick)."""
        if self._gpu is not None:
            return self._gpu_step()
        dt = self.typed(self.dt)
        half_dt = self.typed(0.5 * self.dt)
        nf = self.n_fluid
        continuity = self.case.numerics.density == "continuity"
        cpu.kick(nf, half_dt, self.v, self.dv, self.rho, self.drho, continuity, self.tau,
                 self.dtau, self.polymer)
        if self.wall_tau:
            self.tau_wall += half_dt * self.dtau_wall
        cpu.drift(nf, dt, self.x, self.v)
        if self.periodic:
            cpu.wrap_periodic(nf, self.x, self.box_origin, self.period)
        self.compute_rates()
        cpu.kick(nf, half_dt, self.v, self.dv, self.rho, self.drho, continuity, self.tau,
                 self.dtau, self.polymer)
        if self.wall_tau:
            self.tau_wall += half_dt * self.dtau_wall
        self.step_count += 1
        self.t = self.step_count * self.dt
        every = self.case.numerics.density_filter_every
        if every > 0 and self.step_count % every == 0 and self.case.numerics.density == "continuity":
            # Shepard filter: rho_i = sum_j m_j W_ij / sum_j (m_j / rho_j) W_ij
            self._kernel_sums()
            self.rho[:nf] = self._mass_sum / self._volume_sum

    # ----------------------------------------------------------------------------------------
    def checkpoint_state(self) -> dict:
        """Copies of everything a bitwise continuation needs (see :mod:`vesph.checkpoint`)."""
        if self._gpu is not None:
            self._gpu.download()                    # the state lives on the GPU
        nf = self.n_fluid
        return {"x": self.x[:nf].copy(), "v": self.v[:nf].copy(), "rho": self.rho[:nf].copy(),
                "tau": self.tau[:nf].copy(), "dv": self.dv.copy(), "drho": self.drho.copy(),
                "dtau": self.dtau.copy(), "x_ref": self.x_ref.copy(), "p": self.p.copy(),
                "step": self.step_count, "t": self.t, "n_neighbour_builds": self.n_neighbour_builds,
                **({"tau_wall": self.tau_wall.copy(), "dtau_wall": self.dtau_wall.copy()}
                   if self.wall_tau else {})}

    def restore_state(self, state: dict) -> None:
        """Continue from ``checkpoint_state()``'s dict: the stored rates are kept, not recomputed.

        The neighbour list is rebuilt from the stored ``x_ref`` (the positions of its last build),
        so it is the list the interrupted run had; then step() continues bit for bit.
        """
        nf = self.n_fluid
        self.x[:nf] = state["x_ref"]
        self.update_neighbours(force=True)          # the list of the interrupted run
        self.x[:nf] = state["x"]
        self.v[:nf] = state["v"]
        self.rho[:nf] = state["rho"]
        self.tau[:nf] = state["tau"]
        self.p[:] = state["p"]
        self.dv[:] = state["dv"]
        self.drho[:] = state["drho"]
        self.dtau[:] = state["dtau"]
        if self.wall_tau:
            self.tau_wall[:] = state["tau_wall"]
            self.dtau_wall[:] = state["dtau_wall"]
        self.step_count = int(state["step"])
        self.t = float(state["t"])
        self.n_neighbour_builds = int(state["n_neighbour_builds"])
        if self._gpu is not None:
            self._gpu.upload()                      # the state lives on the GPU

    def _gpu_step(self):
        """step() on the CUDA backend: the same kick-drift-kick and density filter, on the device."""
        self._gpu.step()
        self.step_count += 1
        self.t = self.step_count * self.dt
        every = self.case.numerics.density_filter_every
        if every > 0 and self.step_count % every == 0 and self.case.numerics.density == "continuity":
            self._gpu.density_filter()

    # ----------------------------------------------------------------------------------------
    def diagnostics(self) -> dict:
        """The history quantities of SPEC section 7 at the current state (m, J, kg; wall_s excluded)."""
        if self._gpu is not None:
            self._gpu.download(("x", "v", "rho"))   # check_health reads x too
        c = self.case
        drop = c.geometry.kind == "drop"
        axis = c.drop.center[:2] if drop else self.box_origin[:2] + 0.5 * self.period[:2]
        (xmin, xmax, ymin, ymax, rmax, zmax, n_below, vmax, ke, derr, n_bad) = cpu.diagnostics(
            self.n_fluid, self.x, self.v, self.rho, c.fluid.rho0, self.mass, axis[0], axis[1])
        speed = math.sqrt(sum(vi * vi for vi in c.drop.velocity)) or 1.0
        # T = t V / D for the drop; the channel and the layer have no such scale: T = t / (1 s)
        T = self.t * speed / c.drop.diameter if drop else self.t
        return {"step": self.step_count, "t": self.t, "T": T,
                "width_x": xmax - xmin, "width_y": ymax - ymin, "width_r": 2.0 * rmax,
                "height": zmax, "n_below_wall": int(n_below), "max_speed": vmax,
                "kinetic_energy": ke, "mass": self.n_fluid * self.mass,
                "max_density_error": derr, "n_nonfinite": int(n_bad)}

    def snapshot_fields(self) -> dict:
        """Per-particle arrays for a snapshot: position, velocity, density, pressure, tau, kind."""
        if self._gpu is not None:
            self._gpu.download(("x", "v", "rho", "p", "tau"))
        return {"x": self.x, "velocity": self.v, "density": self.rho, "pressure": self.p,
                "tau": self.tau, "kind": self.kind.astype(np.int32)}

    def check_health(self, diag: dict) -> None:
        """Raise :class:`BlowUpError` on a non-finite value, a density far from rho0 or an escaped particle."""
        c = self.case
        where = f"at step {self.step_count}, t = {self.t:.6g} s (T = {diag['T']:.4g})"
        cause = likely_cause(c, self.dt)
        if diag["n_nonfinite"] > 0:
            raise BlowUpError(f"numerical blow-up {where}: {diag['n_nonfinite']} fluid particles "
                              f"have a non-finite position, velocity or density. Likely cause: {cause}")
        if diag["max_density_error"] > MAX_DENSITY_ERROR:
            raise BlowUpError(f"numerical blow-up {where}: density error max |rho/rho0 - 1| = "
                              f"{diag['max_density_error']:.3g} exceeds {MAX_DENSITY_ERROR}. "
                              f"Likely cause: {cause}")
        self._check_inside(where, cause)

    def _check_inside(self, where, cause):
        """Raise BlowUpError if a fluid particle is outside the domain (or not finite)."""
        xf = self.x[: self.n_fluid]
        lo, hi = domain_bounds(self.case)
        out = ~((xf >= lo) & (xf <= hi)).all(axis=1)
        if out.any():
            k = int(np.argmax(out))
            box = ", ".join(f"{lo[a]:.4g} <= {'xyz'[a]} <= {hi[a]:.4g}" for a in range(3))
            raise BlowUpError(f"numerical blow-up {where}: {int(out.sum())} fluid particles left the "
                              f"domain (e.g. particle {k} at {xf[k].tolist()} m; the domain is "
                              f"{box} m). Likely cause: {cause}")


SKIN_FRACTION = SEARCH_SKIN   # Verlet skin as a fraction of the support 2h: pairs beyond 2h add nothing, so the skin
                        # changes results only at round-off (the order of the sums)
MOMENTUM_CHUNKS = 16      # row chunks of cpu.momentum_pass_half: fixed, so that results do not depend on the
                          # number of threads; more than the threads, for balance
MAX_DENSITY_ERROR = 0.5   # |rho/rho0 - 1| beyond which a weakly compressible run is taken as failed
