"""The simulation state and its time stepping.

Kick-drift-kick leapfrog, one rate evaluation per step, rho and tau kicked alongside v (the
stages are :data:`vesph.scheme.STEP`, the passes of a rate evaluation
:func:`vesph.scheme.rate_passes`, run by the backend of numerics.device):

1. half kick v, rho, tau by dt/2 with the rates of step n;
2. drift x by dt with the half-step velocity;
3. evaluate the rates at the new positions (with the half-step v, rho, tau);
4. half kick again.

Wall particles never move and keep rho = rho0; their p, tau (and L) are re-derived at every rate
evaluation from the fluid. The improved wall keeps v = 0 at wall particles (or, with
numerics.wall_velocity = "mirror", the wall-out particles move with the no-slip image of the
fluid); the fang2006 wall gives each the no-slip velocity of its mirror point.
"""

import math
import time
import warnings

import numba as nb
import numpy as np

from . import scheme
from .backends import make_backend
from .case import SEARCH_SKIN
from .diagnostics import fluid_diagnostics, min_conformation_eigenvalue
from .geometry import build_layout, domain_bounds, particle_mass
from .params import (Geometry, Kernel, Options, Rates, Shift, State, Walls, material_of,
                     options_of, shift_of, surface_of, typed_tuple, wall_wetted,
                     contact_by_height)
from .physics import eos_density, kernel_w
from .stability import choose_dt, likely_cause
from .wall_setup import fang_static, out_mirror_points, wall_on_normals, wall_on_static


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
    """A run in memory: the particle arrays, the named parameters and the backend that steps them.

    Arrays (N particles, fluid first, then wall-on, then wall-out): ``x`` (N, 3) m, ``v`` (N, 3) m/s,
    ``rho`` (N,) kg/m^3, ``p`` (N,) Pa, ``tau`` (N, 6) Pa (xx, yy, zz, xy, xz, yz), ``L`` (N, 9) 1/s.
    Rates of the fluid: ``dv`` (nf, 3), ``drho`` (n_rows,), ``dtau`` (nf, 6). Every float array
    is of ``dtype`` (numerics.precision), and so is every float the passes get. On the CPU the
    arrays are the state; on the GPU the device holds it and :meth:`sync_host` refreshes them.
    ``st``, ``rt``, ``mat``, ``ker``, ``opt``, ``geo``, ``wl``: the tuples of :mod:`vesph.params`.
    """

    def __init__(self, case):
        self.case = case
        n = case.numerics
        f = case.fluid
        if n.threads > 0:
            nb.set_num_threads(min(n.threads, nb.config.NUMBA_NUM_THREADS))
        self.layout = lay = build_layout(case)
        self.n_fluid = nf = lay.n_fluid
        self.n_rows = nr = lay.n_fluid + lay.n_wall_on          # particles that own a neighbour row
        N = lay.n_total
        self.dtype = ft = n.dtype
        self.x = lay.x.astype(ft)
        self.kind = lay.kind
        self.v = np.zeros((N, 3), ft)
        if case.geometry.kind == "drop":            # the channel and the layer start at rest
            self.v[:nf] = np.asarray(case.drop.velocity, dtype=np.float64)
        # the periodic box: length of each periodic axis (0 = not periodic) and its low corner, m;
        # in float64 for the layout's own lists (static wall densities), in dtype for the passes
        period64 = np.asarray(case.domain.period, dtype=np.float64)
        origin64 = np.asarray(case.domain.origin, dtype=np.float64)
        self.period = period64.astype(ft)
        self.box_origin = origin64.astype(ft)
        self.periodic = bool(self.period.any())
        self.rho = np.full(N, f.rho0, ft)
        if case.geometry.initial_pressure == "hydrostatic":     # the layer at rest under gravity
            g = math.sqrt(sum(gi * gi for gi in n.gravity))
            surface = case.geometry.depth + 0.5 * n.dx
            for i in range(nf):
                self.rho[i] = eos_density(f.rho0 * g * (surface - lay.x[i, 2]), f.rho0, n.sound_speed)
        if case.geometry.kind == "drop" and f.surface_tension > 0.0:
            # a drop holds its Young-Laplace pressure 2 sigma / R from the start (a drop at rest
            # stays at rest instead of ringing from p = 0)
            laplace = 4.0 * f.surface_tension / case.drop.diameter
            self.rho[:nf] = eos_density(laplace, f.rho0, n.sound_speed)
        self.p = np.zeros(N, ft)
        self.tau = np.zeros((N, 6), ft)
        self.L = np.zeros((N, 9), ft)
        self.s = np.zeros((N, 6), ft)
        self.R = np.zeros((N, 6), ft)
        self.has_tension = np.zeros(N, np.bool_)
        self.dv = np.zeros((nf, 3), ft)
        self.drho = np.zeros(nr, ft)
        self.dtau = np.zeros((nf, 6), ft)

        self.h = n.h
        self.mass = particle_mass(case, nf)
        self.dt = choose_dt(case)
        self.polymer = f.model != "newtonian"
        # Newtonian: eta = eta_s + eta_p is the solvent viscosity and there is no polymer stress
        self.eta_solvent = f.eta_total if not self.polymer else f.eta_s
        self.w_dx = kernel_w(n.dx, self.h)
        self.summation_scale = f.rho0 / lattice_density(f.rho0, n.dx, self.h)
        self.n_exp = (kernel_w(0.0, self.h) / self.w_dx if n.artificial_stress_n == "paper"
                      else float(n.artificial_stress_n))
        self.gravity = np.asarray(n.gravity, dtype=ft)
        self.step_count = 0
        # (T, eigenvalue) where the conformation tensor first lost positive definiteness, or None
        self._lost_definiteness = None
        self.t = 0.0
        self.skin = SKIN_FRACTION * 2.0 * self.h
        self.x_ref = self.x[:nf].copy()
        self.n_neighbour_builds = 0
        self.fang = case.wall.boundary == "fang2006"
        self.wall_mirror = n.wall_velocity == "mirror"
        # numerics.wall_polymer_stress = "constitutive": the wall-on particles' tau is state,
        # kicked with its eq. 12 rate like the fluid's; tau_wall is that part of tau, (n_wall_on, 6) Pa
        self.wall_tau = self.polymer and n.wall_polymer_stress == "constitutive"
        self.tau_wall = self.tau[nf:nr] if self.wall_tau else np.zeros((0, 6), ft)
        self.dtau_wall = np.zeros_like(self.tau_wall)
        # rows of the Verlet list: the fang2006 wall takes nothing from wall-on rows
        self.list_rows = nf if self.fang else nr
        half = n.half_pairs
        if half == "auto":      # the device's fastest (docs/performance.md)
            half = "momentum" if n.device == "cpu" else "none"
        self.half_momentum = half in ("momentum", "all")
        self.half_gradient = half == "all"

        # the wall's fixed arrays, from the float64 layout (the wall never moves)
        rho_static, wstart, wnbr = wall_on_static(lay.x, self.kind, nf, nr, self.mass, self.h,
                                                  origin64, period64)
        if not self.wall_mirror:     # the wall-on rows' L adds wall neighbours with "mirror" only
            wstart, wnbr = np.zeros(lay.n_wall_on + 1, np.int64), np.empty(0, np.int32)
        # the wall-on normals, for the constitutive wall stress and the no-slip wall-on L
        # (Options.wall_no_slip) and the contact rows by height (params.contact_by_height); else none
        if (self.wall_tau or (options_of(case)["wall_no_slip"] and not self.fang)
                or contact_by_height(case)):
            normal = wall_on_normals(lay.x, lay.link, nf, nr).astype(ft)
        else:
            normal = np.zeros((0, 3), ft)
        out_mirror = np.zeros((0, 3), ft)
        if self.wall_mirror:
            out_mirror = out_mirror_points(lay.x, lay.link, nr).astype(ft)
        fang_mirror, fang_rho = np.zeros((0, 3), ft), np.zeros(0, ft)
        if self.fang:
            m64, rho64 = fang_static(lay.x, nf, n.dx, self.mass, self.h, origin64, period64)
            fang_mirror, fang_rho = m64.astype(ft), rho64.astype(ft)

        t = self.typed
        self.st = State(self.x, self.v, self.rho, self.p, self.tau, self.L, self.s, self.R,
                        self.has_tension)
        self.rt = Rates(self.dv, self.drho, self.dtau, self.dtau_wall)
        self.mat = material_of(f, n.sound_speed, self.eta_solvent, self.dtype)
        # the host's float64 copy, for the history's conformation eigenvalue
        self.mat64 = material_of(f, n.sound_speed, self.eta_solvent, np.float64)
        self.ker = Kernel(t(self.h), t(self.mass), t(self.w_dx), t(self.n_exp),
                          t(self.summation_scale))
        self.opt = typed_tuple(Options, ft, **options_of(case, self.dt))
        # numerics.shifting: D = A h U dt (m^2); dr (nf, 3) and dphi (nf, 7) the shift's scratch
        self.shift = typed_tuple(Shift, ft, **shift_of(case, self.dt))
        self.dr = np.zeros((nf, 3), ft)
        self.dphi = np.zeros((nf, 7), ft)
        # with log-conformation the shift corrects psi = log c (rows.shift_field_row)
        log_shift = self.opt.log_conformation and self.shift.correct and n.shifting > 0
        # a row for every particle (the wall's stay 0): the shift's pair loop reads any row
        self.shift_field = np.zeros((N if log_shift else 0, 6), ft)
        self.geo = Geometry(self.period, self.box_origin, self.gravity)
        # fluid.surface_tension: the normals and curvature (rows.surface_normal_row, ...)
        self.sf = surface_of(case, nf, self.h, self.dtype, self.dt)
        # numerics.wall_dry_pressure = "gas": each wall-on particle's wetted share (rows.wall_on_row)
        wet = np.zeros(nr - nf if wall_wetted(case) else 0, ft)
        self.wl = Walls(lay.link, normal, rho_static.astype(ft), wstart, wnbr, out_mirror,
                        fang_mirror, fang_rho, wet)
        self.passes = scheme.rate_passes(case)
        # the rows the gradient pass computes: with numerics.pressure_density = "advanced" its
        # wall-on rows wait for the advanced fluid pressure (the wall_on pass), once
        self.gradient_rows = nf if "wall_on" in self.passes else self.list_rows
        self.stages = scheme.step_stages(case)
        self.timings = {}
        self.backend = make_backend(self)
        self.compute_rates()

    def typed(self, value):
        """A float scalar argument of the passes, in the state's float type ``dtype``."""
        return self.dtype(value)

    # ----------------------------------------------------------------------------------------
    # per pass (and "kick", "drift"): wall-clock s, filled while ``profile`` is true (the
    # backend synchronises after each pass then: for benchmarks only)
    profile = False

    def _run(self, name, *args):
        if not self.profile:
            return getattr(self.backend, name)(*args)
        t0 = time.perf_counter()
        out = getattr(self.backend, name)(*args)
        self.backend.synchronize()
        self.timings[name] = self.timings.get(name, 0.0) + time.perf_counter() - t0
        return out

    def compute_rates(self):
        """Evaluate every rate at the current state: the passes of :func:`vesph.scheme.rate_passes`."""
        for name in self.passes:
            self._run(name)

    def update_neighbours(self, force=False):
        """Rebuild the neighbour lists (radius 2h + skin) once a fluid particle has moved skin/2.

        The lists depend only on the positions at their last build (``x_ref``), so a run resumed
        with ``x_ref`` rebuilds exactly the same lists."""
        self._run("neighbours", force)

    def before_rebuild(self):
        """Called by a backend before it rebuilds the lists: a particle far outside would make the
        cell grid absurdly large (an allocation error, not a message); stop with the health check's."""
        if self.n_neighbour_builds:
            self._check_inside(f"at step {self.step_count}, t = {self.t:.6g} s",
                               likely_cause(self.case, self.dt))

    def step(self):
        """Advance one time step dt: the stages of :func:`vesph.scheme.step_stages`."""
        for stage, fraction in self.stages:
            if stage == "rates":
                self.compute_rates()
            elif stage == "shift":
                self.update_neighbours()        # the drifted particles' list, timed as such
                self._run("shift")
            else:
                self._run(stage, fraction * self.dt)
        self.step_count += 1
        self.t = self.step_count * self.dt
        if scheme.filter_due(self.case, self.step_count):
            self._run("density_filter")

    def sync_host(self, names=None):
        """Copy the state into the host arrays (a no-op on the CPU, where they are the state)."""
        self.backend.download(names)

    # ----------------------------------------------------------------------------------------
    def checkpoint_state(self) -> dict:
        """Copies of everything a bitwise continuation needs (see :mod:`vesph.checkpoint`)."""
        self.sync_host()
        nf = self.n_fluid
        return {"x": self.x[:nf].copy(), "v": self.v[:nf].copy(), "rho": self.rho[:nf].copy(),
                "tau": self.tau[:nf].copy(), "dv": self.dv.copy(), "drho": self.drho.copy(),
                "dtau": self.dtau.copy(), "x_ref": self.x_ref.copy(), "p": self.p.copy(),
                "step": self.step_count, "t": self.t, "n_neighbour_builds": self.n_neighbour_builds,
                **({"tau_wall": self.tau_wall.copy(), "dtau_wall": self.dtau_wall.copy()}
                   if self.wall_tau else {}),
                **({"wet": self.wl.wet.copy()} if self.wl.wet.shape[0] else {}),
                **({"kbar": self.sf.kbar.copy()} if self.sf.kbar.shape[0] else {})}

    def restore_state(self, state: dict) -> None:
        """Continue from ``checkpoint_state()``'s dict: the stored rates are kept, not recomputed.

        The neighbour list is rebuilt from the stored ``x_ref`` (the positions of its last build),
        so it is the list the interrupted run had; then step() continues bit for bit.
        """
        nf = self.n_fluid
        self.x[:nf] = state["x_ref"]
        self.x_ref[:] = state["x_ref"]
        self.backend.upload(("x",))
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
        if "wet" in state:      # the wall's wetted shares, which the next step's shift reads
            self.wl.wet[:] = state["wet"]
        if "kbar" in state:     # the followed curvature, which the next step's curvature reads
            self.sf.kbar[:] = state["kbar"]
        self.step_count = int(state["step"])
        self.t = float(state["t"])
        self.n_neighbour_builds = int(state["n_neighbour_builds"])
        self.backend.upload()                       # the state, where it lives on a device

    # ----------------------------------------------------------------------------------------
    def diagnostics(self) -> dict:
        """The history quantities (README, history.csv) at the current state (m, J, kg; wall_s excluded)."""
        # check_health reads x too; tau for the conformation's smallest eigenvalue
        self.sync_host(("x", "v", "rho", "tau") if self.polymer else ("x", "v", "rho"))
        c = self.case
        drop = c.geometry.kind == "drop"
        axis = c.drop.center[:2] if drop else self.box_origin[:2] + 0.5 * self.period[:2]
        (xmin, xmax, ymin, ymax, rmax, zmax, n_below, vmax, ke, derr, n_bad) = fluid_diagnostics(
            self.n_fluid, self.x, self.v, self.rho, c.fluid.rho0, self.mass, axis[0], axis[1])
        speed = math.sqrt(sum(vi * vi for vi in c.drop.velocity)) or 1.0
        # T = t V / D for the drop; the channel and the layer have no such scale: T = t / (1 s)
        T = self.t * speed / c.drop.diameter if drop else self.t
        return {"step": self.step_count, "t": self.t, "T": T,
                "width_x": xmax - xmin, "width_y": ymax - ymin, "width_r": 2.0 * rmax,
                "height": zmax, "n_below_wall": int(n_below), "max_speed": vmax,
                "kinetic_energy": ke, "mass": self.n_fluid * self.mass,
                "max_density_error": derr, "n_nonfinite": int(n_bad),
                "min_conformation_eigenvalue": self._min_conformation_eigenvalue()}

    def _min_conformation_eigenvalue(self) -> float:
        """The smallest eigenvalue of the conformation tensor over the fluid (NaN: Newtonian)."""
        if not self.polymer:
            return math.nan
        tau = self.tau[: self.n_fluid]
        return float(min_conformation_eigenvalue(self.n_fluid, tau.astype(np.float64, copy=False),
                                                 self.mat64))

    def snapshot_fields(self) -> dict:
        """Per-particle arrays for a snapshot: position, velocity, density, pressure, tau, kind."""
        self.sync_host(("x", "v", "rho", "p", "tau"))
        return {"x": self.x, "velocity": self.v, "density": self.rho, "pressure": self.p,
                "tau": self.tau, "kind": self.kind.astype(np.int32)}

    def check_health(self, diag: dict) -> None:
        """Raise :class:`BlowUpError` on a non-finite value, a density far from rho0 or an escaped particle."""
        c = self.case
        where = f"at step {self.step_count}, t = {self.t:.6g} s (T = {diag['T']:.4g})"
        cause = likely_cause(c, self.dt)
        w = diag.get("min_conformation_eigenvalue", math.nan)
        direct = c.numerics.stress_formulation != "log-conformation"
        if w <= 0.0 and self._lost_definiteness is None:
            self._lost_definiteness = (diag["T"], w)
            if c.numerics.conformation_check == "warn":
                from .runner import StabilityWarning

                warnings.warn(
                    f"{where}: the conformation tensor is no longer positive definite (smallest "
                    f"eigenvalue over the fluid {w:.3g}, history.csv min_conformation_eigenvalue); "
                    "the run goes on (numerics.conformation_check = 'warn'); if it blows up, set "
                    "numerics.stress_formulation = 'log-conformation'", StabilityWarning,
                    stacklevel=2)
        lost = self._lost_definiteness
        if lost is not None and direct:
            cause += (f"; the conformation tensor lost positive definiteness at T = {lost[0]:.4g} "
                      f"(smallest eigenvalue {lost[1]:.3g}): the high-Weissenberg-number failure "
                      "of direct stress integration: set numerics.stress_formulation = "
                      "'log-conformation'")
        if diag["n_nonfinite"] > 0:
            raise BlowUpError(f"numerical blow-up {where}: {diag['n_nonfinite']} fluid particles "
                              f"have a non-finite position, velocity or density. Likely cause: {cause}")
        if diag["max_density_error"] > MAX_DENSITY_ERROR:
            raise BlowUpError(f"numerical blow-up {where}: density error max |rho/rho0 - 1| = "
                              f"{diag['max_density_error']:.3g} exceeds {MAX_DENSITY_ERROR}. "
                              f"Likely cause: {cause}")
        self._check_inside(where, cause)
        if w <= 0.0 and c.numerics.conformation_check == "stop":
            log = c.numerics.stress_formulation == "log-conformation"
            raise BlowUpError(
                f"numerical blow-up {where}: the conformation tensor of the polymer stress is no "
                f"longer positive definite (smallest eigenvalue over the fluid {w:.3g}; "
                f"fluid.model = '{c.fluid.model}', Wi = lambda1 V / D = "
                f"{self._weissenberg():.3g}): the high-Weissenberg-number failure of direct "
                "stress integration. "
                + ("Likely cause: " + cause if log else
                   "Set numerics.stress_formulation = 'log-conformation' (it keeps c positive "
                   "definite), or lower the time step; numerics.conformation_check = 'off' lets "
                   "the run go on"))

    def _weissenberg(self) -> float:
        c = self.case
        speed = math.sqrt(sum(vi * vi for vi in c.drop.velocity))
        return c.fluid.lambda1 * speed / c.drop.diameter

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
MAX_DENSITY_ERROR = 0.5   # |rho/rho0 - 1| beyond which a weakly compressible run is taken as failed
