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
- the sheet's thickness inside r < 20 dx (the 0.5-99.5 percentile of z, plus dx);
- the impulses since t = 0, against that of the rim's pull, int 2 sigma 2 pi r_edge dt: of the
  surface force's radial part (sum m a_s . r_hat, from each step's sim.sf.kappa and
  sim.sf.normal) and the sheet's radial momentum (sum m v_r). The pressure and viscous pair
  forces cancel in sum m a but not in the radial sum of a disc: the rest is their hoop term
  int p / r dV, which a planar sheet does not have.
The impacts' lamellae are 4-6 dx thick at D / 24-32 (docs/validation.md, case 8).

    python docs/validation/sheet_retraction.py --layers 4 --section docs/validation/sheet-section.png

also draws the sheet's section through its axis (|y| < dx / 2) every 0.5 ms, coloured by pressure.

    python docs/validation/sheet_retraction.py --breathing [--layers 4]

instead starts the sheet without surface tension at a uniform 400 Pa (about its capillary
pressure 2 sigma / H at H = 4 dx) and prints the mean pressure inside r < 20 dx every 0.04 ms:
the sheet's thickness mode, which the free faces do not damp.

No case key makes a sheet, so the script replaces the drop's particles (vesph.geometry._drop)
with the disc: it is a diagnostic, not a case.
"""

import argparse
import math

import numpy as np

import vesph.geometry as geometry
from vesph.case import load_case
from vesph.physics import eos_density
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


def edge_radius(x, r):
    """The edge (m): the mean over WINDOWS azimuthal windows of the largest radius r (n,) of the
    points x (n, 3). The windows tile the whole circle, so every particle of the rim counts; not
    vesph.isotropy.window_radii, whose windows are 7.5 degrees wide (the lattice's imprint)."""
    w = ((np.arctan2(x[:, 1], x[:, 0]) + math.pi) / (2 * math.pi) * WINDOWS).astype(int) % WINDOWS
    return np.mean([r[w == k].max() for k in range(WINDOWS)])


def measure(sim, rd):
    """(edge radius m, sum m v_r kg m/s, thickness m) of the sheet."""
    nf = sim.n_fluid
    x, v = sim.x[:nf], sim.v[:nf]
    r = np.hypot(x[:, 0], x[:, 1])
    pr = sim.mass * ((x[:, 0] * v[:, 0] + x[:, 1] * v[:, 1]) / (r + 1e-30)).sum()
    z = x[r < 0.5 * rd, 2]
    return edge_radius(x, r), pr, np.percentile(z, 99.5) - np.percentile(z, 0.5)


def radial_surface_force(sim):
    """(edge radius m, sum_i m a_s,i . r_hat_i N): the surface force -2 sigma kappa n / rho of the
    last rate evaluation (physics.surface_tension_acceleration), summed along each particle's
    radius; once a step, so only the edge of :func:`measure` is taken."""
    nf = sim.n_fluid
    x = sim.x[:nf]
    r = np.hypot(x[:, 0], x[:, 1])
    n = sim.sf.normal[:nf]
    a = (-2 * sim.sf.sigma * sim.sf.kappa[:nf] / sim.rho[:nf]
         * (n[:, 0] * x[:, 0] + n[:, 1] * x[:, 1]) / (r + 1e-30))
    return edge_radius(x, r), sim.mass * a.sum()


def breathing(layers, dx, extra=()):
    """The sheet without surface tension, started at a uniform 400 Pa: print the mean pressure
    inside r < 20 dx and the sheet's height there every 0.04 ms, to 0.4 ms."""
    sim = sheet(layers, dx, ["fluid.surface_tension=0", *extra])
    nf = sim.n_fluid
    sim.rho[:nf] = eos_density(400.0, RHO, C)
    inner = np.hypot(sim.x[:nf, 0], sim.x[:nf, 1]) < 0.5 * RADIUS * dx
    every = max(1, int(round(4e-5 / sim.dt)))
    print(f"H = {layers} dx without surface tension, from 400 Pa (2H / c = {2 * layers * dx / C * 1e3:.2f} ms):")
    for k in range(10 * every + 1):
        if k % every == 0 and k:
            z = sim.x[:nf, 2][inner]
            print(f"  t {sim.t * 1e3:4.2f} ms: p {sim.p[:nf][inner].mean():7.1f} Pa, "
                  f"height {(z.max() - z.min()) / dx + 1:5.3f} dx", flush=True)
        sim.step()


def draw_section(sections, dx, path):
    """Save the sheet's section (x, z, p of the particles with |y| < dx / 2, x > 0), one panel a
    time, to the PNG ``path``."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(sections), 1, figsize=(7.5, 1.6 * len(sections)), sharex=True,
                             squeeze=False)
    for ax, (t, x, p) in zip(axes[:, 0], sections):
        keep = (np.abs(x[:, 1]) < 0.5 * dx) & (x[:, 0] > 0)
        z0 = np.median(x[:, 2])
        im = ax.scatter(x[keep, 0] / dx, (x[keep, 2] - z0) / dx, c=p[keep], s=7, cmap="coolwarm",
                        vmin=-600, vmax=600)
        ax.set_aspect("equal")
        ax.set_ylim(-7, 7)
        ax.set_ylabel("z / dx")
        ax.text(0.01, 0.8, f"t = {t * 1e3:.1f} ms", transform=ax.transAxes, fontsize=8)
    axes[-1, 0].set_xlabel("x / dx")
    fig.colorbar(im, ax=axes[:, 0], label="p (Pa)")
    fig.savefig(path, dpi=90)
    plt.close(fig)


def run(layers, dx, t_end, extra=(), section=None):
    """Print the sheet's retraction every 0.5 ms; return the mean edge speed / v_TC over the
    second half. section: a PNG path for :func:`draw_section`, or None."""
    sim = sheet(layers, dx, extra)
    sigma = sim.sf.sigma        # SIGMA unless --set fluid.surface_tension=... gives another
    h = layers * dx
    vtc = math.sqrt(2 * sigma / (RHO * h))
    rd = RADIUS * dx
    print(f"H = {layers} dx = {h:.3g} m, {sim.n_fluid} particles, v_TC = {vtc:.4f} m/s, "
          f"H / v_TC = {h / vtc * 1e3:.3f} ms", flush=True)
    every = max(1, int(round(1e-4 / sim.dt)))
    n = int(round(t_end / sim.dt))
    ts, rows, imp, sections = [], [], [], []
    pull = push = 0.0       # the impulses of the rim's pull and of the surface force (kg m/s)
    for k in range(n + 1):
        if k % every == 0:
            ts.append(sim.t)
            rows.append(measure(sim, rd))
            imp.append((pull, push))
            if len(ts) % 5 == 1 and len(ts) > 1:
                sections.append((sim.t, sim.x[:sim.n_fluid].copy(), sim.p[:sim.n_fluid].copy()))
        if k < n:
            edge_now, push_now = radial_surface_force(sim)
            pull -= 2 * sigma * 2 * math.pi * edge_now * sim.dt
            push += push_now * sim.dt
            sim.step()
    t = np.array(ts)
    edge, pr, thick = (np.array(c) for c in zip(*rows))
    pull, push = (np.array(c) for c in zip(*imp))
    speed = -np.gradient(edge, t)
    force = np.gradient(pr, t) / (-2 * sigma * 2 * math.pi * edge)
    for k in range(0, len(t), 5):
        share = (f", impulse: surface force {push[k] / pull[k]:5.3f}, momentum {pr[k] / pull[k]:5.3f}"
                 f" of the pull's" if k else "")
        print(f"  t {t[k] * 1e3:4.2f} ms: edge {edge[k] / dx:6.2f} dx, speed {speed[k] / vtc:6.3f} "
              f"v_TC, force {force[k]:6.3f} of 2 sigma L, sheet {(thick[k] + dx) / dx:5.2f} dx{share}")
    if section:
        draw_section(sections, dx, section)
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
    ap.add_argument("--section", help="a PNG of the sheet's section every 0.5 ms (one --layers)")
    ap.add_argument("--breathing", action="store_true",
                    help="the sheet's thickness mode without surface tension instead")
    a = ap.parse_args(argv)
    for m in a.layers:
        if a.breathing:
            breathing(m, a.dx, a.set)
        else:
            run(m, a.dx, a.t_end, a.set, a.section)


if __name__ == "__main__":
    main()
