"""Validation case 4: a hydrostatic layer on the improved wall.

A fluid layer of depth H (H / dx lattice layers z = dx, 2 dx, ..., H above the wall-on plane
z = 0, the layout of ``[geometry] kind = "layer"``), periodic in x and y, starts at rest with
rho = rho0 under gravity -g z. It compresses, rings acoustically (period about 4 H / c) and
settles by viscosity. The settled pressure is the weight of the fluid above: each particle carries
the mass rho0 dx^3 of a cube dx high, so the free surface is at H_s = H + dx / 2 (and the wall at
z = dx / 2 below the first layer, where the wall-on layer's own cubes begin), and

    p(z) = rho0 g (H_s - z).

Measured: the layer means of p against this, the largest speed (spurious currents) and the number of
fluid particles that ever went below z = 0 (through the wall). :func:`report` writes the plot and the
table of case 4 in docs/validation.md.
"""

from __future__ import annotations

import numpy as np

H = 0.02              # m, fluid depth (lattice layers dx .. H)
RHO = 1000.0          # kg/m^3
GRAVITY = 9.81        # m/s^2
ETA = 1.0             # Pa s: settles the acoustic ringing in ~ 1 / (nu (pi / 2H)^2) = 0.16 s
SOUND_SPEED = 5.0     # m/s: 11 x sqrt(g H), compression g H / c^2 = 0.8%
PERIOD_CELLS = 8      # box length in x and y, in dx (>= 6.6 dx at h = 1.5 dx)
TOLERANCE = 0.02      # of rho0 g H: the stated bound on every layer's mean pressure error


def layer_case(n_cells: int, t_end: float, numerics: dict | None = None, fluid: dict | None = None,
               initial_pressure: str = "hydrostatic"):
    """The layer case (a :class:`vesph.case.Case`) at dx = H / n_cells, Newtonian, gravity -z."""
    from ..case import case_from_dict

    dx = H / n_cells
    num = {"dx": dx, "sound_speed": SOUND_SPEED, "dt": "auto", "gravity": [0.0, 0.0, -GRAVITY],
           "threads": 1, **(numerics or {})}
    data = {"name": f"layer-{n_cells}",
            "geometry": {"kind": "layer", "depth": H, "initial_pressure": initial_pressure},
            "domain": {"periodic": [True, True, False], "origin": [0.0, 0.0, 0.0],
                       "length": [PERIOD_CELLS * dx, PERIOD_CELLS * dx, 0.0]},
            "fluid": {"model": "newtonian", "rho0": RHO, "eta_s": ETA, "eta_p": 0.0,
                      **(fluid or {})},
            "numerics": num,
            "run": {"t_end": t_end, "output_every": t_end / 10, "snapshot_every": t_end}}
    case = case_from_dict(data, origin="hydrostatic.layer_case")
    if case.numerics.dt == "auto":
        from .poiseuille import small_dt

        case.numerics.dt = small_dt(case)          # dt <= 0.1 h / c, as for the channel
    return case


def run_layer(case, samples: int = 50) -> dict:
    """Run ``case`` with :class:`vesph.simulation.Simulation`; returns the history of the largest
    speed, the lowest fluid z over the run, and the final layer-mean pressure against depth."""
    import time

    from ..simulation import Simulation

    sim = Simulation(case)
    nf, dx = sim.n_fluid, case.numerics.dx
    steps = int(round(case.run.t_end / sim.dt))
    every = max(1, steps // samples)
    ts, vmax, zmin = [], [], np.inf
    start = time.perf_counter()
    while sim.step_count < steps:
        sim.step()
        zmin = min(zmin, float(sim.x[:nf, 2].min()))
        if sim.step_count % every == 0:
            ts.append(sim.t)
            vmax.append(float(np.sqrt((sim.v[:nf] ** 2).sum(axis=1)).max()))
    n = int(round(case.geometry.depth / dx))
    k = np.clip(np.rint(sim.x[:nf, 2] / dx).astype(np.int64) - 1, 0, n - 1)
    count = np.maximum(np.bincount(k, minlength=n), 1)
    z = np.bincount(k, weights=sim.x[:nf, 2], minlength=n) / count
    p = np.bincount(k, weights=sim.p[:nf], minlength=n) / count
    return {"t": np.array(ts), "max_speed": np.array(vmax), "z": z, "p": p,
            "p_particles": sim.p[:nf].copy(), "z_particles": sim.x[:nf, 2].copy(),
            "n_below_wall": int((sim.x[:nf, 2] < 0.0).sum()), "min_z": zmin, "dt": sim.dt,
            "steps": sim.step_count, "n_fluid": nf, "wall_s": time.perf_counter() - start}


def hydrostatic_pressure(z, depth, dx, rho0=RHO, g=GRAVITY):
    """rho0 g (H_s - z) with the free surface H_s = depth + dx / 2 (module docstring), Pa."""
    return rho0 * g * (depth + 0.5 * dx - np.asarray(z))


def errors(result: dict, case) -> dict:
    """Layer-mean pressure errors relative to rho0 g H, final and late-time speeds."""
    dx = case.numerics.dx
    ref = hydrostatic_pressure(result["z"], case.geometry.depth, dx)
    scale = RHO * GRAVITY * case.geometry.depth
    err = (result["p"] - ref) / scale
    late = result["t"] >= 0.8 * result["t"][-1]
    return {"p_max_error": float(np.abs(err).max()), "p_rms_error": float(np.sqrt(np.mean(err ** 2))),
            "p_max_error_below_top": float(np.abs(err[:-1]).max()),
            "worst_layer": int(np.argmax(np.abs(err))) + 1,
            "final_max_speed": float(result["max_speed"][-1]),
            "late_max_speed": float(result["max_speed"][late].max()),
            "speed_scale": float(np.sqrt(GRAVITY * case.geometry.depth)),
            "n_below_wall": result["n_below_wall"], "min_z": result["min_z"]}


# --- the production runs, plot and table -------------------------------------------------------

COMMAND = "python -m vesph.validation.hydrostatic"
# [numerics] of the layer runs: the default scheme's (docs/validation.md, case 4). Its delta-SPH
# term leaves the hydrostatic density difference out (numerics.density_diffusion_hydrostatic,
# Fourtakas et al. 2019): the plain form's one-sided sums at the wall and the free surface drove
# rho away from the hydrostatic gradient (d rho/dt = -244 and +246 kg/m^3/s in the first and last
# layers at t = 0, H/dx = 10) and the wall layer 13% low.
LAYER_NUMERICS: dict = {}
T_END = 0.3           # s: about 19 acoustic periods 4 H / c


def run_config(n_cells: int, numerics: dict | None = None, cache=None, t_end: float = T_END) -> dict:
    """One layer run with LAYER_NUMERICS (updated by ``numerics``), cached as npz in ``cache``."""
    from pathlib import Path

    num = {**LAYER_NUMERICS, **(numerics or {})}
    label = f"layer-n{n_cells}-cfl0.1-" + "-".join(f"{k}{v}" for k, v in sorted(num.items()))
    path = Path(cache) / f"{label}.npz" if cache else None
    if path is not None and path.is_file():
        with np.load(path) as f:
            return {k: (f[k] if f[k].ndim else f[k].item()) for k in f.files}
    result = run_layer(layer_case(n_cells, t_end, num))
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(path, **result)
    return result


def main(argv=None) -> None:
    import argparse
    import itertools
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ap = argparse.ArgumentParser(description="Validation case 4: hydrostatic layer")
    ap.add_argument("--out", default="docs", help="folder of validation/*.png (default docs)")
    ap.add_argument("--cache", default=None, help="folder for the runs' npz (reused if present)")
    ap.add_argument("--resolutions", nargs="+", type=int, default=[10, 20], help="H / dx")
    ap.add_argument("--density-diffusion", type=float, nargs="+", default=[0.1],
                    help="numerics.density_diffusion of the runs (0.1: the default scheme's)")
    a = ap.parse_args(argv)
    out = Path(a.out) / "validation"
    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    rows = ["| H/dx | delta | fluid particles | dt (s) | steps | max layer p error / (rho0 g H) | rms | "
            "max speed, last 20% (m/s) | final max speed / sqrt(g H) | particles below z = 0 | wall s |",
            "|---|---|---|---|---|---|---|---|---|---|---|"]
    for delta, n in itertools.product(a.density_diffusion, a.resolutions):
        num = {"density_diffusion": delta}
        r = run_config(n, num, cache=a.cache)
        case = layer_case(n, T_END, {**LAYER_NUMERICS, **num})
        e = errors(r, case)
        dx = case.numerics.dx
        tag = f"H/dx = {n}, delta = {delta:g}"
        line, = ax[0].plot(r["p"], r["z"] / H, "o", ms=4, label=f"vesph layer means, {tag}")
        ax[1].semilogy(r["t"], r["max_speed"], "-", color=line.get_color(), label=tag)
        rows.append(f"| {n} | {delta:g} | {int(r['n_fluid'])} | {float(r['dt']):.3g} | {int(r['steps'])} | "
                    f"{e['p_max_error']:.4f} | {e['p_rms_error']:.4f} | {e['late_max_speed']:.3g} | "
                    f"{e['final_max_speed'] / e['speed_scale']:.3g} | {e['n_below_wall']} | "
                    f"{float(r['wall_s']):.0f} |")
    zz = np.linspace(0.0, H + 0.5 * dx, 50)
    ax[0].plot(hydrostatic_pressure(zz, H, dx), zz / H, "k-",
               label="rho0 g (H_s - z), finest dx")
    ax[0].set(xlabel="p (Pa)", ylabel="z / H", title=f"Hydrostatic layer at t = {T_END:g} s")
    ax[0].legend(fontsize=7)
    ax[1].set(xlabel="t (s)", ylabel="max |v| (m/s)", title="Largest fluid speed")
    ax[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "hydrostatic.png", dpi=110)
    plt.close(fig)
    print("\n".join(rows))


if __name__ == "__main__":
    main()
