"""Validation case 3: start-up of plane Poiseuille flow, Newtonian and Oldroyd-B.

Fluid at rest between the walls z = 0 and z = H is driven from t = 0 by a uniform body force
g (m/s^2) along x. With u = u(z, t) the flow is exactly parallel; for Oldroyd-B tau_zz stays 0 and
the shear stress tau = tau_xz obeys the linear law tau + lambda1 d tau/dt = eta_p du/dz, so

    rho du/dt = rho g + eta_s u_zz + tau_z  and, eliminating tau,
    rho lambda1 u_tt + rho u_t = rho g + eta0 u_zz + eta_s lambda1 u_zzt,   eta0 = eta_s + eta_p,

with u = 0 at both walls, u = tau = 0 at t = 0 (so u_t = g at t = 0). The solution is the series of
Waters & King (1970), N. D. Waters and M. J. King, "Unsteady flow of an elasto-viscous liquid",
Rheologica Acta 9, 345-355 (the start-up solution SPH papers quote, e.g. Fang, Owens, Tacher &
Parriaux 2006, J. Non-Newtonian Fluid Mech. 139, 68-84). Written here from the equation above:
u = u_s - sum over odd n of a_n(t) sin(alpha_n z), alpha_n = n pi / H, with the steady profile
u_s = g z (H - z) / (2 nu0), nu0 = eta0 / rho, and each mode a_n solving

    lambda1 a'' + (1 + lambda1 nu_s alpha_n^2) a' + nu0 alpha_n^2 a = 0,
    a_n(0) = 4 g H^2 / (nu0 n^3 pi^3)   (the sine coefficient of u_s),
    a_n'(0) = -4 g / (n pi)             (of u_t(0) = g),

a damped oscillation where the roots of lambda1 s^2 + (1 + lambda1 nu_s alpha^2) s + nu0 alpha^2
are complex. At lambda1 = 0 (Newtonian, viscosity eta0) a_n = a_n(0) exp(-nu0 alpha_n^2 t).

The SPH runs go through vesph's own Simulation (:func:`run_channel`) with the case file of
:func:`channel_case`; :func:`report` writes the plots and the tables of case 3 in
docs/validation.md.
"""

from __future__ import annotations

import numpy as np


def steady_velocity(z, H, g, nu0):
    """Steady profile u_s(z) = g z (H - z) / (2 nu0), m/s."""
    z = np.asarray(z, dtype=np.float64)
    return g * z * (H - z) / (2.0 * nu0)


def startup_velocity(z, t, H, g, rho, eta_s, eta_p=0.0, lambda1=0.0, n_modes=2001):
    """Start-up velocity u(z, t) of plane Poiseuille flow (Waters & King 1970), m/s.

    z (m) and t (s) broadcast against each other; walls at z = 0 and H (m); g body force per unit
    mass (m/s^2); eta_s, eta_p (Pa s), lambda1 (s): Oldroyd-B, lambda1 = 0 or eta_p = 0 gives the
    Newtonian series with viscosity eta_s + eta_p. ``n_modes`` odd modes 1, 3, ... (the series of
    the initial profile converges as n^-3).
    """
    z = np.asarray(z, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    nu0 = (eta_s + eta_p) / rho
    nu_s = eta_s / rho
    u = steady_velocity(z, H, g, nu0) + 0.0 * t
    n = 2.0 * np.arange(n_modes) + 1.0
    alpha = n * np.pi / H
    a0 = 4.0 * g * H * H / (nu0 * n ** 3 * np.pi ** 3)
    zz = z[..., None]
    tt = t[..., None]
    if lambda1 == 0.0 or eta_p == 0.0:
        a = a0 * np.exp(-nu0 * alpha ** 2 * tt)
    else:
        b = 1.0 / lambda1 + nu_s * alpha ** 2          # s^2 + b s + c = 0
        c = nu0 * alpha ** 2 / lambda1
        root = np.sqrt((b * b - 4.0 * c).astype(np.complex128))
        s1, s2 = 0.5 * (-b + root), 0.5 * (-b - root)
        da0 = -4.0 * g / (n * np.pi)
        A = (da0 - s2 * a0) / (s1 - s2)                # a = A e^{s1 t} + (a0 - A) e^{s2 t}
        a = np.real(A * np.exp(s1 * tt) + (a0 - A) * np.exp(s2 * tt))
    return u - np.sum(a * np.sin(alpha * zz), axis=-1)


# --- the SPH runs ------------------------------------------------------------------------------

# Channel of H = 1 mm, water-like density and zero-shear viscosity (the scale of the SPH start-up
# tests of Fang et al. 2006 and later papers); Re = rho U0 H / eta0 = 1 with U0 = g H^2 / (8 nu0)
# the steady centreline speed, Wi = lambda1 U0 / H = 0.5 (elasticity E = Wi / Re = 0.5) and
# beta = eta_s / eta0 = 0.1: the centreline overshoots to 2.2 U0 at t = 0.4 s and oscillates.
H = 1.0e-3            # m, wall-on to wall-on
RHO = 1000.0          # kg/m^3
ETA0 = 1.0e-3         # Pa s
BETA = 0.1
RE, WI = 1.0, 0.5
U0 = RE * ETA0 / (RHO * H)                  # m/s, 1e-3
G = 8.0 * ETA0 * U0 / (RHO * H * H)         # m/s^2, body force per unit mass: 8e-3
LAMBDA1 = WI * H / U0                       # s, 0.5
SOUND_SPEED = 0.025   # m/s: 11x the overshoot 2.2 U0 (density errors ~ (u / c)^2 < 1%)
PERIOD_CELLS = 8      # box length in x and y, in dx: >= 2 (2h + skin) = 6.7 dx at h = 1.6 dx
ACOUSTIC_CFL = 0.1    # dt <= 0.1 h / c: at dt = "auto" (the bound 0.4 h / c) the layer and the
                      # Oldroyd-B channel go unstable (docs/validation.md, case 3)


def parameters(model: str) -> dict:
    """eta_s, eta_p (Pa s), lambda1 (s) of the model ('newtonian': eta_s = eta0, eta_p = 0)."""
    if model == "newtonian":
        return {"eta_s": ETA0, "eta_p": 0.0, "lambda1": 0.0}
    return {"eta_s": BETA * ETA0, "eta_p": (1.0 - BETA) * ETA0, "lambda1": LAMBDA1}


def channel_case(model: str, n_cells: int, t_end: float, numerics: dict | None = None):
    """The channel case (a :class:`vesph.case.Case`, built from a TOML-like dict) at dx = H / n_cells;
    ``numerics`` overrides [numerics] keys (e.g. artificial_viscosity)."""
    from ..case import case_from_dict

    dx = H / n_cells
    par = parameters(model)
    fluid = {"model": model, "rho0": RHO}
    if model == "newtonian":          # vesph's Newtonian viscosity is eta_s + eta_p
        fluid.update(eta_s=ETA0, eta_p=0.0)
    else:
        fluid.update(eta_s=par["eta_s"], eta_p=par["eta_p"], lambda1=par["lambda1"])
    num = {"dx": dx, "sound_speed": SOUND_SPEED, "dt": "auto", "gravity": [G, 0.0, 0.0],
           "threads": 1, **(numerics or {})}
    data = {"name": f"channel-{model}-{n_cells}",
            "geometry": {"kind": "channel", "depth": H},
            "domain": {"periodic": [True, True, False], "origin": [0.0, 0.0, 0.0],
                       "length": [PERIOD_CELLS * dx, PERIOD_CELLS * dx, 0.0]},
            "fluid": fluid, "numerics": num,
            "run": {"t_end": t_end, "output_every": t_end / 10, "snapshot_every": t_end}}
    case = case_from_dict(data, origin="poiseuille.channel_case")
    if case.numerics.dt == "auto":
        case.numerics.dt = small_dt(case)
    return case


def small_dt(case) -> float:
    """The smallest stability bound, and at most ACOUSTIC_CFL h / c (s)."""
    from ..stability import choose_dt

    case = case.model_copy(deep=True)
    case.numerics.dt = "auto"
    return min(choose_dt(case), ACOUSTIC_CFL * case.numerics.h / case.numerics.sound_speed)


def layer_profile(sim) -> tuple[np.ndarray, np.ndarray]:
    """(z_k (n,) m, mean u_x of the fluid particles of lattice layer k (n,) m/s): the fluid layers
    z = dx, 2 dx, ... of the channel (a particle is counted in the layer nearest its z)."""
    nf, dx = sim.n_fluid, sim.case.numerics.dx
    n = int(round(sim.case.geometry.depth / dx)) - 1
    k = np.clip(np.rint(sim.x[:nf, 2] / dx).astype(np.int64) - 1, 0, n - 1)
    count = np.bincount(k, minlength=n)
    u = np.bincount(k, weights=sim.v[:nf, 0], minlength=n) / np.maximum(count, 1)
    return dx * (np.arange(n) + 1.0), u


def run_channel(case, samples: int = 100) -> dict:
    """Run ``case`` with :class:`vesph.simulation.Simulation` (the engine of ``vesph run``) and
    sample the layer profile ``samples`` times; returns t (m,), z (n,), u (m, n) and run facts."""
    import time

    from ..simulation import Simulation

    sim = Simulation(case)
    steps = int(round(case.run.t_end / sim.dt))
    every = max(1, steps // samples)
    z, u = layer_profile(sim)
    ts, us, vmax_z = [0.0], [u], 0.0
    start = time.perf_counter()
    while sim.step_count < steps:
        sim.step()
        if sim.step_count % every == 0:
            z, u = layer_profile(sim)
            ts.append(sim.t)
            us.append(u)
            vmax_z = max(vmax_z, float(np.abs(sim.v[: sim.n_fluid, 2]).max()))
    diag = sim.diagnostics()
    return {"t": np.array(ts), "z": z, "u": np.array(us), "dt": sim.dt, "steps": sim.step_count,
            "n_fluid": sim.n_fluid, "wall_s": time.perf_counter() - start,
            "max_density_error": diag["max_density_error"], "max_abs_w": vmax_z,
            "n_below_wall": diag["n_below_wall"]}


def errors(result: dict, model: str) -> dict:
    """Centreline L2 error over time and profile errors against the series, relative to U0."""
    par = parameters(model)
    t, z, u = result["t"], result["z"], result["u"]
    ref = startup_velocity(z[None, :], t[:, None], H, G, RHO, par["eta_s"], par["eta_p"],
                           par["lambda1"])
    mid = len(z) // 2
    d = u[:, mid] - ref[:, mid]
    # the centre layer with its two neighbours weighted 1/4, 1/2, 1/4 (the same filter on the
    # series): blind to the odd-even mode in z (docs/validation.md, case 3), which alone makes
    # the centre layer of an odd H/dx run fast and of an even one slow
    def smooth(a):
        return 0.25 * a[:, mid - 1] + 0.5 * a[:, mid] + 0.25 * a[:, mid + 1]

    df = smooth(u) - smooth(ref)
    return {"centre_l2": float(np.sqrt(np.mean(d ** 2)) / U0),
            "centre_l2_filtered": float(np.sqrt(np.mean(df ** 2)) / U0),
            "odd_even": float(np.abs(u[-1, mid] - 0.5 * (u[-1, mid - 1] + u[-1, mid + 1])) / U0),
            "centre_max": float(np.abs(d).max() / U0),
            "profile_l2": float(np.sqrt(np.mean((u - ref) ** 2)) / U0),
            "final_centre": float(u[-1, mid] / U0), "ref_final_centre": float(ref[-1, mid] / U0),
            "peak": float(u[:, mid].max() / U0), "peak_t": float(t[np.argmax(u[:, mid])]),
            "ref_peak": float(ref[:, mid].max() / U0), "ref_peak_t": float(t[np.argmax(ref[:, mid])])}


# --- the production runs, plots and tables -----------------------------------------------------

COMMAND = "python -m vesph.validation.poiseuille"
# [numerics] of the older set-ups: the simplified artificial stress is component-wise, so in a
# parallel shear flow it acts on the shear stress itself: b = 0 (measured, docs/validation.md, case 3).
CHANNEL_NUMERICS = {"artificial_stress_b": 0.0}
# the set-ups of the runs ([numerics] keys on top of the case's defaults):
# "default": nothing: the default scheme, which in a channel (no free surface) takes the Laplacian
# solvent, no artificial viscosity, the artificial stress on the normal components and
# h = 1.6 dx (vesph.case.CONFINED_FLOW);
# "consistent": the improved wall with the two options that make it consistent in shear
# (docs/walls.md, tests/test_wall_mirror.py), the solvent in stress form and the artificial
# stress on the normal components only (b = 0.5): without it the runs go unstable near the walls
# after about 1.2 s, and eq. 14 on all components acts on the shear stress itself
# (docs/validation.md, case 3), at h = 1.5 dx; the set-up before the default took the Laplacian
# solvent and h = 1.6 dx;
# "paper-wall": the paper's wall (v = 0 on every wall particle, Shepard tau on the wall-on layer)
# with b = 0 and the stress form, the set-up of the first runs.
SETUPS = {"default": {},
          "consistent": {"wall_velocity": "mirror", "wall_polymer_stress": "constitutive",
                         "artificial_stress_b": 0.5, "artificial_stress_components": "normal",
                         "solvent_viscosity": "stress", "h_factor": 1.5},
          "paper-wall": {**CHANNEL_NUMERICS, "wall_velocity": "zero", "wall_polymer_stress": "shepard",
                         "solvent_viscosity": "stress", "h_factor": 1.5}}
T_END = {"newtonian": 0.6, "oldroyd-b": 2.0}     # s: Newtonian steady within 0.3% by 0.6 s;
                                                  # Oldroyd-B: the overshoot and the first minimum


def _label(model, n_cells, alpha, extra):
    av = "scheme" if alpha is None else f"{alpha:g}"
    return f"{model}-n{n_cells}-av{av}-cfl{ACOUSTIC_CFL:g}" + "".join(f"-{k}{v}" for k, v in sorted(extra.items()))


def run_config(model: str, n_cells: int, alpha: float | None, cache=None, extra: dict | None = None) -> dict:
    """One channel run with artificial viscosity ``alpha`` (None: the scheme's) and the [numerics]
    keys ``extra`` (a set-up of SETUPS; cached as npz in the folder ``cache`` when given)."""
    from pathlib import Path

    extra = dict(extra or {})
    label = _label(model, n_cells, alpha, extra)
    path = Path(cache) / f"{label}.npz" if cache else None
    if path is not None and path.is_file():
        with np.load(path) as f:
            return {k: (f[k] if f[k].ndim else f[k].item()) for k in f.files}
    numerics = {**({} if alpha is None else {"artificial_viscosity": alpha}), **extra}
    result = run_channel(channel_case(model, n_cells, T_END[model], numerics), samples=150)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(path, **result)
    return result


def _plots(results: dict, out, suffix: str = "") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, model in zip(axes, ("newtonian", "oldroyd-b")):
        runs = {k: r for k, r in results.items() if k[0] == model}
        if not runs:
            continue
        t = np.linspace(0.0, T_END[model], 400)
        ax.plot(t, startup_velocity(H / 2, t, H, G, RHO, **parameters(model)) / U0, "k-",
                lw=2, label="series (Waters & King 1970)")
        for (_, n, alpha), r in sorted(runs.items()):
            mid = len(r["z"]) // 2
            ax.plot(r["t"], r["u"][:, mid] / U0, "-" if alpha > 0 else "--",
                    label=f"vesph H/dx = {n}, alpha = {alpha:g}")
        ax.set(xlabel="t (s)", ylabel="u(H/2, t) / U0", title=f"{model}: centreline start-up")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / f"poiseuille_centre{suffix}.png", dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, model in zip(axes, ("newtonian", "oldroyd-b")):
        runs = {k: r for k, r in results.items() if k[0] == model}
        if not runs:
            continue
        key = max(runs, key=lambda k: (k[1], k[2]))       # the finest resolution
        r = runs[key]
        zz = np.linspace(0.0, H, 200)
        for frac in (0.05, 0.15, 0.3, 0.6, 1.0):
            k = int(np.argmin(np.abs(r["t"] - frac * T_END[model])))
            line, = ax.plot(zz / H, startup_velocity(zz, r["t"][k], H, G, RHO,
                                                     **parameters(model)) / U0, "-")
            ax.plot(r["z"] / H, r["u"][k] / U0, "o", ms=3, color=line.get_color(),
                    label=f"t = {r['t'][k]:.2f} s")
        ax.set(xlabel="z / H", ylabel="u / U0",
               title=f"{model}, H/dx = {key[1]}: profiles (lines: series, o: vesph)")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / f"poiseuille_profiles{suffix}.png", dpi=110)
    plt.close(fig)


def table(results: dict) -> str:
    """The markdown table of the errors of every run."""
    rows = ["| model | H/dx | alpha | fluid particles | dt (s) | steps | centreline L2 / U0 | "
            "centreline max / U0 | centreline L2, 1-2-1 filtered / U0 | odd-even at t_end / U0 | profile L2 / U0 | peak / U0 at t (series) | u(H/2, t_end) / U0 (series) | "
            "max abs(rho/rho0 - 1) | max abs(w) / U0 | wall s |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for (model, n, alpha), r in sorted(results.items()):
        e = errors(r, model)
        rows.append(f"| {model} | {n} | {alpha:g} | {int(r['n_fluid'])} | {float(r['dt']):.3g} | "
                    f"{int(r['steps'])} | {e['centre_l2']:.4f} | {e['centre_max']:.4f} | "
                    f"{e['centre_l2_filtered']:.4f} | {e['odd_even']:.4f} | "
                    f"{e['profile_l2']:.4f} | {e['peak']:.3f} at {e['peak_t']:.3f} s ({e['ref_peak']:.3f} at "
                    f"{e['ref_peak_t']:.3f} s) | {e['final_centre']:.4f} ({e['ref_final_centre']:.4f}) | "
                    f"{float(r['max_density_error']):.3g} | {float(r['max_abs_w']) / U0:.3g} | "
                    f"{float(r['wall_s']):.0f} |")
    return "\n".join(rows)


def main(argv=None) -> None:
    import argparse
    from pathlib import Path

    ap = argparse.ArgumentParser(description="Validation case 3: start-up plane Poiseuille flow")
    ap.add_argument("--out", default="docs", help="folder of validation/*.png (default docs)")
    ap.add_argument("--cache", default=None, help="folder for the runs' npz (reused if present)")
    ap.add_argument("--models", nargs="+", default=["newtonian", "oldroyd-b"])
    ap.add_argument("--resolutions", nargs="+", type=int, default=[10, 20, 40], help="H / dx")
    ap.add_argument("--alphas", nargs="+", default=["scheme"],
                    help="artificial viscosity values ('scheme': the case's default, 0 in a channel)")
    ap.add_argument("--setup", choices=sorted(SETUPS), default="default",
                    help="'default': the default scheme (in a channel the Laplacian solvent, no "
                    "artificial viscosity, the artificial stress on the normal components); "
                    "'consistent': the consistent wall with the stress-form solvent and the "
                    "artificial stress on the normal components (plots poiseuille_*_consistent.png); "
                    "'paper-wall': the paper's wall, b = 0 (plots poiseuille_*_paper-wall.png)")
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                    help="further [numerics] keys of the runs, e.g. density=summation")
    ap.add_argument("--cached-only", action="store_true",
                    help="plot and tabulate only the runs already in --cache (run nothing)")
    a = ap.parse_args(argv)
    extra = dict(SETUPS[a.setup])
    for item in a.set:
        key, _, value = item.partition("=")
        extra[key] = float(value) if value[:1].isdigit() else value
    results = {}
    alphas = [None if v == "scheme" else float(v) for v in a.alphas]
    for model in a.models:
        for alpha in alphas:
            for n in a.resolutions:
                cached = Path(a.cache or ".") / f"{_label(model, n, alpha, extra)}.npz"
                if a.cached_only and not cached.is_file():
                    continue
                used = channel_case(model, n, T_END[model], {**({} if alpha is None else
                                    {"artificial_viscosity": alpha}), **extra}).numerics
                results[(model, n, used.artificial_viscosity)] = run_config(model, n, alpha,
                                                                            a.cache, extra)
                print(f"done {model} H/dx = {n} alpha = {alpha} {extra}", flush=True)
    out = Path(a.out) / "validation"
    out.mkdir(parents=True, exist_ok=True)
    _plots(results, out, "" if a.setup == "default" else f"_{a.setup}")
    print(table(results))


if __name__ == "__main__":
    main()
