"""The Taylor-Culick retraction of a free sheet: a diagnostic of the surface force on thin films.

    python docs/validation/sheet_retraction.py --layers 4 6 8 [--dx 1e-4] [--t-end 3e-3]
        [--set numerics.artificial_viscosity=0 ...]

A flat lattice disc of radius 40 dx and thickness H = layers x dx (rho0 = 1000 kg/m^3,
sigma = 0.07 N/m, eta = 0.01 Pa s, Oh = eta / sqrt(rho sigma H) = 0.06-0.04 at H = 4-8 dx of
1e-4 m; c = 5 m/s, dt = 0.2 dx / c, shifting at 0.5 m/s), far above a small wall and without
gravity, on one thread. Once its rim has formed, the edge of a free sheet retracts at
Culick's (1960) speed v_TC = sqrt(2 sigma / (rho H)), whatever its viscosity. The script prints,
every 0.5 ms:
- the edge's speed against v_TC (the edge is the mean over 24 azimuthal windows of the largest
  radius);
- the force on the sheet, d/dt sum m v_r, against the rim's pull 2 sigma 2 pi r_edge;
- the sheet's thickness inside r < 20 dx (the 0.5-99.5 percentile of z, plus dx).
The impacts' lamellae are 4-6 dx thick at D / 24-32 (docs/validation.md, case 8).

No case key makes a sheet, so the script replaces the drop's particles (vesph.geometry._drop)
with the disc: it is a diagnostic, not a case.
"""

import argparse
import math

import numpy as np

import vesph.geometry as geometry
from vesph.case import load_case
from vesph.simulation import Simulation

SIGMA = 0.07     # N/m
RHO = 1000.0     # kg/m^3
ETA = 0.01       # Pa s
C = 5.0          # m/s
RADIUS = 40      # the disc's radius in dx
WINDOWS = 24


def disc(layers, dx, z0):
    """Lattice points (n, 3), m, of a disc of radius RADIUS dx and `layers` layers about z0."""
    g = np.arange(-RADIUS, RADIUS + 1) * dx
    x, y, z = np.meshgrid(g, g, (np.arange(layers) - (layers - 1) / 2) * dx, indexing="ij")
    pts = np.stack([x.ravel(), y.ravel(), z.ravel() + z0], axis=1)
    return pts[np.hypot(pts[:, 0], pts[:, 1]) < RADIUS * dx]


def sheet(layers, dx, extra=()):
    """The :class:`vesph.Simulation` of the sheet (its drop keys only size the domain)."""
    rd = RADIUS * dx
    z0 = rd + 2e-3
    pts = disc(layers, dx, z0)
    geometry._drop = lambda case: pts
    case = load_case("drop-newtonian", [
        f"numerics.dx={dx}", f"fluid.eta_s={ETA}", "fluid.eta_p=0.0", f"fluid.rho0={RHO}",
        f"fluid.surface_tension={SIGMA}", f"drop.diameter={2 * rd}",
        f"drop.center=[0.0, 0.0, {z0}]", "drop.velocity=[0.0, 0.0, 0.0]",
        f"wall.half_width={rd + 5 * dx}", "numerics.gravity=[0.0, 0.0, 0.0]",
        f"numerics.sound_speed={C}", f"numerics.dt={0.2 * dx / C}", "numerics.packing=lattice",
        "numerics.shifting_speed=0.5", "numerics.threads=1", *extra])
    return Simulation(case)


def measure(sim, rd):
    """(edge radius m, sum m v_r kg m/s, thickness m) of the sheet."""
    nf = sim.n_fluid
    x, v = sim.x[:nf], sim.v[:nf]
    r = np.hypot(x[:, 0], x[:, 1])
    # 24 windows that tile the whole circle, so every particle of the rim counts; not
    # vesph.isotropy.window_radii, whose windows are 7.5 degrees wide (the lattice's imprint)
    w = ((np.arctan2(x[:, 1], x[:, 0]) + math.pi) / (2 * math.pi) * WINDOWS).astype(int) % WINDOWS
    edge = np.mean([r[w == k].max() for k in range(WINDOWS)])
    pr = sim.mass * ((x[:, 0] * v[:, 0] + x[:, 1] * v[:, 1]) / (r + 1e-30)).sum()
    z = x[r < 0.5 * rd, 2]
    return edge, pr, np.percentile(z, 99.5) - np.percentile(z, 0.5)


def run(layers, dx, t_end, extra=()):
    """Print the sheet's retraction every 0.5 ms; return the mean edge speed / v_TC over the
    second half."""
    sim = sheet(layers, dx, extra)
    h = layers * dx
    vtc = math.sqrt(2 * SIGMA / (RHO * h))
    rd = RADIUS * dx
    print(f"H = {layers} dx = {h:.3g} m, {sim.n_fluid} particles, v_TC = {vtc:.4f} m/s, "
          f"H / v_TC = {h / vtc * 1e3:.3f} ms", flush=True)
    every = max(1, int(round(1e-4 / sim.dt)))
    n = int(round(t_end / sim.dt))
    ts, rows = [], []
    for k in range(n + 1):
        if k % every == 0:
            ts.append(sim.t)
            rows.append(measure(sim, rd))
        if k < n:
            sim.step()
    t = np.array(ts)
    edge, pr, thick = (np.array(c) for c in zip(*rows))
    speed = -np.gradient(edge, t)
    force = np.gradient(pr, t) / (-2 * SIGMA * 2 * math.pi * edge)
    for k in range(0, len(t), 5):
        print(f"  t {t[k] * 1e3:4.2f} ms: edge {edge[k] / dx:6.2f} dx, speed {speed[k] / vtc:6.3f} "
              f"v_TC, force {force[k]:6.3f} of 2 sigma L, sheet {(thick[k] + dx) / dx:5.2f} dx")
    late = t >= t_end / 2
    mean = -np.polyfit(t[late], edge[late], 1)[0] / vtc
    print(f"  edge speed over {t_end / 2 * 1e3:.2f}-{t_end * 1e3:.2f} ms: {mean:.3f} v_TC", flush=True)
    return mean


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layers", type=int, nargs="+", default=[4, 6, 8])
    ap.add_argument("--dx", type=float, default=1e-4)
    ap.add_argument("--t-end", type=float, default=3e-3)
    ap.add_argument("--set", action="append", default=[], help="a case key=value, kept for every run")
    a = ap.parse_args(argv)
    for m in a.layers:
        run(m, a.dx, a.t_end, a.set)


if __name__ == "__main__":
    main()
