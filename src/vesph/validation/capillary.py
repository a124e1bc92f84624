"""Validation case 8: surface tension (fluid.surface_tension, wall.contact_angle).

    python -m vesph.validation.capillary [--cases laplace oscillation sessile]
        [--resolutions 8 12 20] [--angles 60 90 120] [--results runs/capillary.json]
        [--plot docs/validation/capillary.png] [--markdown docs/validation.md]

With ``--results FILE`` the results are kept in FILE (JSON): a later call adds its runs to
those there (a run of the same case, R / dx and angle replaces the old one), and the table and the
plot show them all, so that cases of different cost can run at different resolutions
(``--cases --results FILE --markdown ...`` alone runs nothing and reports what FILE holds).

A drop of radius R = 1 mm (rho0 = 1000 kg/m^3, sigma = 0.07 N/m, Newtonian), no gravity,
c = 5 m/s (the Laplace case 12.5 m/s: its spurious current is the weak compressibility's,
v ~ dp / (rho0 c), halved from c = 5 to 10, under 1e-3 of sigma / eta at 12.5), dt = 0.2 dx / c (a third of the acoustic bound
0.4 h / c: at 0.83 of it the static drop at R / dx = 20 rang up), R / dx particles per radius:

* ``laplace``: at rest, far above a small wall, eta = 0.05 Pa s, 4 ms. The mean pressure inside
  r < R / 2 over the last ms against 2 sigma / R (Young-Laplace), and the spurious current (the
  rms speed over the last ms) against the capillary velocity sigma / eta.
* ``oscillation``: the same drop, eta = 0.005 Pa s (Oh = 0.019), started with the n = 2 mode's
  potential flow v = A (-x, -y, 2z), A = 20 1/s (a spheroid's axes 2% off R; at A = 50 1/s, 5.5%, the
  frequency at R / dx = 8 was 6% lower, the nonlinear shift); 20 ms. The second moment
  Q = <z^2> - (<x^2> + <y^2>) / 2 of the particles (those within 1.5 R of the median: a particle
  that leaves the drop is counted, not measured) is fitted with C + B exp(-t / tau)
  cos(omega t + phi) (scipy.optimize.curve_fit) over the first 15 ms (1.7 periods): omega
  against Lamb's (1932) omega^2 = 8 sigma / (rho0 R^3), tau against Lamb's viscous 1 / tau = 5 nu / R^2.
* ``sessile``: the drop set on the wall (centre R + dx above the wall-on plane), eta = 0.05 Pa s,
  particle shifting at the capillary speed sqrt(sigma / (rho0 R)), 70 ms; the contact angle of
  the spherical cap of the drop's height H (:func:`cap_height`, above the wall's surface
  z = dx / 2) and volume V, tan(theta / 2) = H / a with V = pi H (3 a^2 + H^2) / 6, and the
  angle of the cap of volume V whose centroid lies as high as the particles' mean z
  (:func:`centroid_angle`), each the mean over the last 10 ms, against wall.contact_angle.
* ``--laan RUN_DIR ...``: the run folders of studies/laan-impacts.toml or
  studies/laan-impacts-kistler.toml (Newtonian impacts with surface tension): the maximum of the
  continuum width (vesph.widths) against the universal fit of Laan et al. (2014):
  beta_max Re^(-1/5) = P^(1/2) / (1.24 + P^(1/2)), P = We Re^(-2/5), and against Roisman (2009)'s
  0.87 Re^(1/5) - 0.40 Re^(2/5) We^(-1/2).

Each of the first three is a run of :class:`vesph.Simulation` through the Python API (the oscillation needs its
initial velocity field, which no case key gives); the cases are those of :func:`case_of`.
With ``--markdown`` the table replaces the part between ``<!-- BEGIN generated: case 8 -->`` (or
``--marker``'s name) and its END marker in that file.
"""

import argparse
import json
import math
import re
import time
from pathlib import Path

import numpy as np

from ..case import load_case
from ..simulation import BlowUpError, Simulation

R = 1e-3            # drop radius, m
RHO = 1000.0        # kg/m^3
SIGMA = 0.07        # N/m
# m/s: the Laplace pressure 140 Pa is 0.6% of rho0 c^2 at c = 5 m/s; the Laplace case at 12.5 m/s
# (its spurious current, the weak compressibility's, scales as 1 / c: 1.18e-3 of sigma / eta at
# R / dx = 20 and c = 10, 0.996e-3 at 12.5; docs/validation.md, case 8)
C = {"laplace": 12.5, "oscillation": 5.0, "sessile": 5.0}
# dt = DT_FACTOR dx / c: a third of the acoustic bound 0.4 h / c (h = 1.5 dx; docs/numerics.md:
# at the bound itself the drop rings up and blows up, at 0.83 of it it rang up at R / dx = 20)
DT_FACTOR = 0.2
ETA = {"laplace": 0.05, "oscillation": 0.005, "sessile": 0.05}
T_END = {"laplace": 4e-3, "oscillation": 20e-3, "sessile": 70e-3}
SESSILE_MEAN = 10e-3   # s: the sessile angle is the mean over the last 10 ms (it rocks by +-1-2 deg)
# m/s: the shifting speed of the sessile drop, its capillary speed sqrt(sigma / (rho0 R)); the
# default ("drop") is |drop.velocity|, 0 for a drop at rest, and without shifting the contact
# line's particles crowd into the wall's corner, pair and are thrown off (60 degrees: blown up
# by 47 ms at R / dx = 8)
SESSILE_SHIFTING_SPEED = math.sqrt(SIGMA / (RHO * R))
STRAIN = 20.0       # 1/s: the oscillation's initial v = A (-x, -y, 2z)


def case_of(kind, n_per_radius, angle=90.0, threads=0, extra=()):
    """The case of one run: ``kind`` one of ETA's keys, R / dx = n_per_radius; ``extra``: more
    ``key=value`` overrides, applied last."""
    dx = R / n_per_radius
    on_wall = kind == "sessile"
    z = R + dx if on_wall else R + 10 * dx
    half = 2.5 * R if on_wall else R + 2 * dx
    return load_case("drop-newtonian", [
        f"numerics.dx={dx}", f"fluid.eta_s={ETA[kind]}", "fluid.eta_p=0.0", f"fluid.rho0={RHO}",
        f"fluid.surface_tension={SIGMA}", f"wall.contact_angle={angle}",
        f"drop.diameter={2 * R}", f"drop.center=[0.0, 0.0, {z}]", "drop.velocity=[0.0, 0.0, 0.0]",
        f"wall.half_width={half}", "numerics.gravity=[0.0, 0.0, 0.0]",
        f"numerics.sound_speed={C[kind]}", f"numerics.dt={DT_FACTOR * dx / C[kind]}",
        f"run.t_end={T_END[kind]}",
        *([f"numerics.shifting_speed={SESSILE_SHIFTING_SPEED}"] if on_wall else []),
        f"numerics.threads={threads}", *extra])


def _run(sim, t_end, sample, every=10, keep_blow_up=False):
    """Step sim to t_end; sample(sim) every ``every`` steps: (t array, list of samples). With
    keep_blow_up, a :class:`vesph.simulation.BlowUpError` ends the run instead of raising, and
    sim.blew_up holds its message."""
    ts, out = [], []
    n = int(round(t_end / sim.dt))
    for k in range(n + 1):
        if k % every == 0:
            ts.append(sim.t)
            out.append(sample(sim))
        if k < n:
            try:
                sim.step()
            except BlowUpError as e:
                if not keep_blow_up:
                    raise
                sim.blew_up = str(e)
                break
    return np.array(ts), out


def laplace(n_per_radius, threads=0, extra=()):
    """The static drop: dict of the pressure ratio and the spurious current; ``extra``: more
    ``key=value`` overrides (:func:`case_of`)."""
    sim = Simulation(case_of("laplace", n_per_radius, threads=threads, extra=extra))
    nf = sim.n_fluid

    def sample(s):
        x = s.x[:nf]
        r = np.linalg.norm(x - x.mean(axis=0), axis=1)
        return (float(s.p[:nf][r < 0.5 * R].mean()),
                float(np.sqrt((s.v[:nf] ** 2).sum(axis=1).mean())))

    t, out = _run(sim, T_END["laplace"], sample, every=max(1, int(round(2e-5 / sim.dt))))
    last = t >= t[-1] - 1e-3
    p = np.array([o[0] for o in out])[last].mean()
    v = np.array([o[1] for o in out])[last].mean()
    return {"case": "laplace", "R/dx": n_per_radius, "particles": nf,
            "p_over_laplace": p / (2 * SIGMA / R), "spurious": v / (SIGMA / ETA["laplace"]),
            "t": t, "series": np.array([o[0] for o in out]) / (2 * SIGMA / R)}


def oscillation(n_per_radius, threads=0, extra=()):
    """The n = 2 oscillation: dict of omega and tau against Lamb's; ``extra`` as :func:`laplace`'s."""
    sim = Simulation(case_of("oscillation", n_per_radius, threads=threads, extra=extra))
    nf = sim.n_fluid
    x0 = sim.x[:nf] - np.array(sim.case.drop.center)
    sim.v[:nf] = STRAIN * x0 * np.array([-1.0, -1.0, 2.0])
    sim.compute_rates()

    def sample(s):
        x = s.x[:nf] - np.median(s.x[:nf], axis=0)
        r = np.linalg.norm(x, axis=1)
        x = x[r < 1.5 * R]                   # not the particles that left the drop
        x = x - x.mean(axis=0)
        q = (x[:, 2] ** 2).mean() - 0.5 * ((x[:, 0] ** 2).mean() + (x[:, 1] ** 2).mean())
        return float(q), int(nf - x.shape[0])

    t, out = _run(sim, T_END["oscillation"], sample, every=max(1, int(round(5e-5 / sim.dt))))
    q = np.array([o[0] for o in out]) / R ** 2
    ejected = max(o[1] for o in out)
    fit = fit_oscillation(t, q)
    return {"case": "oscillation", "R/dx": n_per_radius, "particles": nf, "ejected": ejected,
            **fit,
            "t": t, "series": q}


def spheroid_area(a, c):
    """The area (m^2) of the spheroid of semi-axes a, a, c (m)."""
    if abs(c - a) <= 1e-12 * a:
        return 4 * math.pi * a * a
    if c > a:
        e = math.sqrt(1 - a * a / (c * c))
        return 2 * math.pi * a * a * (1 + c / (a * e) * math.asin(e))
    e = math.sqrt(1 - c * c / (a * a))
    return 2 * math.pi * a * a * (1 + (1 - e * e) / e * math.atanh(e))


def _mode_map(s):
    """The volume-preserving map of the n = 2 mode, x -> (x (1 - s), y (1 - s), z (1 + 2 s)) / k
    (k^3 = (1 - s)^2 (1 + 2 s)): the three factors."""
    k = ((1 - s) ** 2 * (1 + 2 * s)) ** (1 / 3)
    return np.array([1 - s, 1 - s, 1 + 2 * s]) / k


def mode_stiffness(n_per_radius, s=0.02, threads=0, extra=()):
    """The n = 2 mode's restoring force of the discrete drop at rest, against the continuum's.

    The oscillation's drop (:func:`case_of`) is deformed by :func:`_mode_map` at amplitude s (the
    sphere into a spheroid of the same volume), at rest with the Laplace density of 2 sigma / R
    everywhere; its rates give G = sum_i m dv_i . dx_i/ds, the generalised force of the mode
    (viscosity and the artificial viscosity are 0 at rest, and a uniform pressure does no work on
    a map that keeps the volume). The continuum's is -sigma dA/ds of the spheroid. Their ratio is
    the mode's stiffness relative to the continuum's, whose square root the frequency follows
    (Lamb's omega^2 is that stiffness over the mode's inertia); ``extra``: key=value overrides of
    the case. The deformation is sudden: the followed curvature (numerics.curvature_memory) is
    the sphere's, as in an oscillation. Returns a dict with ``ratio``."""
    from ..physics import eos_density

    sim = Simulation(case_of("oscillation", n_per_radius, threads=threads, extra=extra))
    nf = sim.n_fluid
    c0 = np.array(sim.case.drop.center)
    x0 = sim.x[:nf] - c0
    sim.x[:nf] = x0 * _mode_map(s) + c0
    sim.v[:nf] = 0.0
    sim.rho[:nf] = eos_density(2 * SIGMA / R, sim.case.fluid.rho0, sim.case.numerics.sound_speed)
    sim.compute_rates()         # its neighbours pass rebuilds the list where the map moved far
    d = 1e-6
    dxds = x0 * (_mode_map(s + d) - _mode_map(s - d)) / (2 * d)
    g = float(sim.mass * (sim.dv[:nf] * dxds).sum())
    (ap, _, cp), (am, _, cm) = R * _mode_map(s + d), R * _mode_map(s - d)
    g_continuum = -SIGMA * (spheroid_area(ap, cp) - spheroid_area(am, cm)) / (2 * d)
    return {"case": "stiffness", "R/dx": n_per_radius, "s": s, "G": g, "G_continuum": g_continuum,
            "ratio": g / g_continuum}


FIT_END = 15e-3     # s: the fit's window (at R / dx = 12 the drop deformed growingly after 16 ms)


def fit_oscillation(t, q):
    """omega (1/s) and tau (s) of C + B exp(-t / tau) cos(omega t + phi) fitted to Q / R^2 over
    t <= FIT_END, with Lamb's values beside them."""
    from scipy.optimize import curve_fit

    t, q = np.asarray(t), np.asarray(q)
    omega = math.sqrt(8 * SIGMA / (RHO * R ** 3))
    tau = R ** 2 / (5 * ETA["oscillation"] / RHO)

    def model(t, c, b, w, tt, phi):
        return c + b * np.exp(-t / tt) * np.cos(w * t + phi)

    k = t <= FIT_END
    p0 = (float(q[k].mean()), float(q[k].max() - q[k].mean()), omega, tau, -math.pi / 2)
    lo = (-np.inf, -np.inf, 0.3 * omega, 0.05 * tau, -4 * math.pi)
    hi = (np.inf, np.inf, 3.0 * omega, 100 * tau, 4 * math.pi)
    popt, _ = curve_fit(model, t[k], q[k], p0=p0, bounds=(lo, hi), maxfev=20000)
    return {"omega": abs(float(popt[2])), "omega_lamb": omega, "tau": float(popt[3]),
            "tau_lamb": tau}


def cap_angle(height, volume):
    """The contact angle (degrees) of a spherical cap of height H (m) and volume V (m^3)."""
    a2 = (6 * volume / (math.pi * height) - height * height) / 3
    if a2 <= 0:
        return 180.0
    return math.degrees(2 * math.atan(height / math.sqrt(a2)))


def neighbour_counts(x, dx):
    """How many of the particles x (n, 3) m lie within 1.5 dx of each, itself included (n,): the
    test of :func:`cap_height` and :func:`centroid_angle` for a particle thrown off."""
    from scipy.spatial import cKDTree

    return cKDTree(x).query_ball_point(x, 1.5 * dx, return_length=True)


def cap_height(x, dx, counts=None):
    """The height (m) of a drop on the wall of particle positions x (n, 3) m: its top, the highest
    particle with at least 4 others within 1.5 dx (a particle thrown off is not the top), plus the
    half spacing of the outer layer, above the wall's surface z = dx / 2 (midway between the
    wall-on plane z = 0 and the lowest fluid layer z = dx, the plane a 90 degree drop mirrors in).
    That is the top particle's z itself. ``counts``: :func:`neighbour_counts` of x, if at hand."""
    if counts is None:
        counts = neighbour_counts(x, dx)
    held = counts > 4
    return float(x[held, 2].max()) if held.any() else float(x[:, 2].max())


def cap_centroid_height(angle, volume):
    """The height (m) of the centroid of a spherical cap of contact angle ``angle`` (degrees) and
    volume V (m^3) above its base: z_c - (Rs - H), with the sphere's radius Rs, the cap's height
    H = Rs (1 - cos theta) and the centroid z_c = 3 (2 Rs - H)^2 / (4 (3 Rs - H)) above the
    sphere's centre (a hemisphere: 3 Rs / 8)."""
    c = math.cos(math.radians(angle))
    rs = (3 * volume / (math.pi * (2 - 3 * c + c ** 3))) ** (1 / 3)
    h = rs * (1 - c)
    return 3 * (2 * rs - h) ** 2 / (4 * (3 * rs - h)) - (rs - h)


def centroid_angle(x, dx, volume, counts=None):
    """The contact angle (degrees) of the spherical cap of volume V (m^3) whose centroid lies as
    high above the wall's surface z = dx / 2 as the mean z of the particles x (n, 3) m that have
    at least 2 others within 1.5 dx (a particle thrown off, alone or in a pair, is left
    out). A mean over all particles, so it does not see where the lattice's top layer falls: on
    lattice caps of 60 / 90 / 120 degrees at R / dx = 8 it reads them within 0.75 degrees, where
    :func:`cap_height`'s top particle reads 55.3 / 89.1 / 123.5 (tests/test_surface_tension.py).
    A drop that is not a cap reads differently by the two (docs/validation.md, case 8).
    ``counts``: :func:`neighbour_counts` of x, if at hand."""
    from scipy.optimize import brentq

    if counts is None:
        counts = neighbour_counts(x, dx)
    zbar = float(x[counts > 2, 2].mean()) - 0.5 * dx
    lo, hi = 0.5, 179.5
    if zbar >= cap_centroid_height(hi, volume):     # a sphere touching the wall or above it
        return 180.0
    if zbar <= cap_centroid_height(lo, volume):
        return 0.0
    return brentq(lambda a: cap_centroid_height(a, volume) - zbar, lo, hi)


def sessile(n_per_radius, angle, threads=0, extra=()):
    """The drop on the wall: dict of the measured contact angle (by the top and by the centroid);
    ``extra`` as :func:`laplace`'s."""
    sim = Simulation(case_of("sessile", n_per_radius, angle, threads=threads, extra=extra))
    nf = sim.n_fluid
    dx = sim.case.numerics.dx
    volume = 4.0 / 3.0 * math.pi * R ** 3

    def sample(s):
        x = s.x[:nf]
        counts = neighbour_counts(x, dx)
        return (cap_angle(cap_height(x, dx, counts), volume),
                centroid_angle(x, dx, volume, counts))

    sim.blew_up = None
    t, th = _run(sim, T_END["sessile"], sample, every=max(1, int(round(5e-5 / sim.dt))),
                 keep_blow_up=True)
    th = np.array(th)
    last = t >= t[-1] - SESSILE_MEAN
    out = {"case": "sessile", "R/dx": n_per_radius, "particles": nf, "angle": angle,
           "measured": float(th[last, 0].mean()), "measured_centroid": float(th[last, 1].mean()),
           "t": t, "series": th[:, 0], "series_centroid": th[:, 1]}
    if sim.blew_up:
        out["blew_up"] = float(t[-1])     # s: the last sample's t; the mean is of the 10 ms before
    return out


def laan_beta(we, re):
    """Laan et al. (2014)'s maximum spread D_max / D at Weber and Reynolds numbers we, re:
    Re^(1/5) P^(1/2) / (1.24 + P^(1/2)), P = We Re^(-2/5); Re^(1/5) at We = inf (no surface
    tension), where the fit's viscous limit is."""
    p = we * re ** -0.4
    return re ** 0.2 / (1.0 + 1.24 / math.sqrt(p)) if p > 0 else 0.0


def roisman_beta(we, re):
    """Roisman (2009)'s maximum spread D_max / D, 0.87 Re^(1/5) - 0.40 Re^(2/5) We^(-1/2): a second
    fit beside Laan et al.'s (for the same drops within about 10%, wider apart at low We)."""
    return 0.87 * re ** 0.2 - 0.40 * re ** 0.4 / math.sqrt(we)


def laan(run_dirs):
    """Rows (dicts) of the impacts: We, Re, the measured and Laan's maximum spread."""
    from ..info import dimensionless_numbers
    from ..output import read_history
    from ..widths import continuum_width_D

    out = []
    for d in run_dirs:
        d = Path(d)
        case = load_case(d / "case.toml")
        num = dimensionless_numbers(case)
        h = read_history(d)
        w = continuum_width_D(h, case)
        k = int(np.argmax(w))
        beta = laan_beta(num["We"], num["Re"])
        out.append({"case": "laan", "run": d.name, "We": num["We"], "Re": num["Re"],
                    "beta": float(w[k]), "T": float(h["T"][k]), "beta_laan": beta,
                    "beta_roisman": roisman_beta(num["We"], num["Re"]),
                    "contact_line": case.wall.contact_angle_model
                    + (" (colour)" if case.wall.contact_angle_method == "colour" else ""),
                    "T_end": float(h["T"][-1])})
    return out


def laan_table(rows):
    lines = ["| run | contact line | We | Re | beta_max (T) | Laan et al. (2014) | error | Roisman (2009) | error |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        note = " (still rising at the run's end)" if r["T"] >= r["T_end"] - 1e-9 else ""
        lines.append(f"| {r['run']} | {r['contact_line']} | {r['We']:.0f} | {r['Re']:.0f} "
                     f"| {r['beta']:.3f} ({r['T']:.2f}){note} "
                     f"| {r['beta_laan']:.3f} | {100 * (r['beta'] / r['beta_laan'] - 1):+.1f}% "
                     f"| {r['beta_roisman']:.3f} | {100 * (r['beta'] / r['beta_roisman'] - 1):+.1f}% |")
    return "\n".join(lines)


def _label(name, r):
    """The table's case cell: the set-up's name and the extra case keys of its run."""
    return name + (f" ({', '.join(r['keys'])})" if r.get("keys") else "")


def table(results):
    """Markdown rows of the results."""
    lines = ["| case | R/dx | particles | measured | reference | error |", "|---|---|---|---|---|---|"]
    for r in results:
        if r["case"] == "laplace":
            lines.append(f"| {_label('Laplace pressure', r)} | {r['R/dx']} | {r['particles']} | "
                         f"p = {r['p_over_laplace']:.4f} x 2 sigma / R; spurious rms speed "
                         f"{r['spurious']:.2e} sigma / eta | 2 sigma / R; < 1e-3 | "
                         f"{100 * (r['p_over_laplace'] - 1):+.1f}% |")
        elif r["case"] == "oscillation":
            lines.append(f"| {_label('n = 2 oscillation', r)} | {r['R/dx']} | {r['particles']} | omega "
                         f"{r['omega']:.1f} 1/s, tau {1e3 * r['tau']:.2f} ms | Lamb: "
                         f"{r['omega_lamb']:.1f} 1/s, {1e3 * r['tau_lamb']:.2f} ms | omega "
                         f"{100 * (r['omega'] / r['omega_lamb'] - 1):+.1f}%, tau "
                         f"{100 * (r['tau'] / r['tau_lamb'] - 1):+.0f}%"
                         + (f"; {r['ejected']} particles left the drop" if r.get("ejected") else "")
                         + " |")
        else:
            note = (f" (blew up at {1e3 * r['blew_up']:.1f} ms: the mean of the 10 ms before)"
                    if r.get("blew_up") else "")
            cen = r.get("measured_centroid")      # results stored before it have none
            lines.append(f"| {_label('sessile drop', r)} | {r['R/dx']} | {r['particles']} | "
                         f"{r['measured']:.1f} deg by the top"
                         + (f", {cen:.1f} by the centroid" if cen is not None else "")
                         + f"{note} | {r['angle']:.0f} deg | {r['measured'] - r['angle']:+.1f}"
                         + (f" / {cen - r['angle']:+.1f}" if cen is not None else "") + " deg |")
    return "\n".join(lines)


def plot(results, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    kinds = [k for k in ("laplace", "oscillation", "sessile") if any(r["case"] == k for r in results)]
    fig, axes = plt.subplots(1, len(kinds), figsize=(5 * len(kinds), 3.8), squeeze=False)
    for ax, kind in zip(axes[0], kinds):
        for r in (r for r in results if r["case"] == kind):
            label = f"R/dx = {r['R/dx']}" + (f", {r['angle']:.0f} deg" if kind == "sessile" else "")
            if r.get("keys"):       # the run's extra case keys, their values only (the table names them)
                label += f" ({', '.join(k.split('=', 1)[-1] for k in r['keys'])})"
            line, = ax.plot(1e3 * r["t"], r["series"], label=label)
            if kind == "sessile":
                ax.axhline(r["angle"], color="0.6", lw=0.8, ls="--")
                if r.get("series_centroid") is not None:
                    ax.plot(1e3 * np.asarray(r["t"]), r["series_centroid"], color=line.get_color(),
                            lw=0.8, ls=":")
        ax.set_xlabel("t (ms)")
        ax.set_ylabel({"laplace": "p inside / (2 sigma / R)",
                       "oscillation": "(<z^2> - (<x^2> + <y^2>) / 2) / R^2",
                       "sessile": "cap angle (deg); dotted: centroid"}[kind])
        if kind == "laplace":
            ax.axhline(1.0, color="0.6", lw=0.8, ls="--")
        ax.legend(fontsize=8)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)


def _key(r):
    return (r["case"], r["R/dx"], r.get("angle"), tuple(r.get("keys", ())))


def merge_results(path, new):
    """The results kept in the JSON file ``path`` with ``new`` added (same key: replaced); saved."""
    path = Path(path)
    old = json.loads(path.read_text()) if path.exists() else []
    keys = {_key(r) for r in new}
    out = [r for r in old if _key(r) not in keys]
    out += [{k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in r.items()} for r in new]
    order = {"laplace": 0, "oscillation": 1, "sessile": 2}
    out.sort(key=lambda r: (order[r["case"]], r["R/dx"], tuple(r.get("keys", ())),
                            r.get("angle") or 0))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out))
    return [{k: (np.array(v) if isinstance(v, list) and k != "keys" else v) for k, v in r.items()}
            for r in out]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="*", default=["laplace", "oscillation", "sessile"],
                    help="the set-ups to run; none (--cases alone) with --results: only report")
    ap.add_argument("--resolutions", nargs="+", type=int, default=[8, 12, 20])
    ap.add_argument("--angles", nargs="+", type=float, default=[60.0, 90.0, 120.0])
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE",
                    help="case keys for every run (e.g. numerics.contact_rows=height), kept with "
                         "its results and shown in the table")
    ap.add_argument("--laan", nargs="+", metavar="RUN_DIR",
                    help="report the impacts of studies/laan-impacts.toml instead")
    ap.add_argument("--results", help="a JSON file that keeps the results of every call")
    ap.add_argument("--plot")
    ap.add_argument("--markdown")
    ap.add_argument("--marker", default="case 8",
                    help="the generated part of --markdown to replace: <!-- BEGIN generated: MARKER -->")
    a = ap.parse_args(argv)
    if a.laan:
        print(laan_table(laan(a.laan)))
        return
    results = []
    for kind in a.cases:
        for n in a.resolutions:
            t0 = time.perf_counter()
            if kind == "laplace":
                res = [laplace(n, a.threads, a.set)]
            elif kind == "oscillation":
                res = [oscillation(n, a.threads, a.set)]
            else:
                res = [sessile(n, th, a.threads, a.set) for th in a.angles]
            for r in res:
                if a.set:
                    r["keys"] = list(a.set)
            results += res
            print(table(res).splitlines()[-len(res):][0] if len(res) == 1 else
                  "\n".join(table(res).splitlines()[2:]), f"  ({time.perf_counter() - t0:.0f} s)",
                  flush=True)
    if a.results:
        results = merge_results(a.results, results)
    for r in results:              # the fit of a stored series again (FIT_END may have changed)
        if r["case"] == "oscillation":
            r.update(fit_oscillation(r["t"], r["series"]))
    text = table(results)
    print(text)
    if a.plot:
        plot(results, a.plot)
    if a.markdown:
        path = Path(a.markdown)
        doc = path.read_text()
        m = re.escape(a.marker)
        pat = re.compile(rf"(<!-- BEGIN generated: {m} -->\n).*?(<!-- END generated: {m} -->)", re.S)
        if not pat.search(doc):
            raise SystemExit(f"{path}: no <!-- BEGIN generated: {a.marker} --> ... END marker; "
                             f"add the pair where the table goes")
        path.write_text(pat.sub(lambda m: m.group(1) + text + "\n" + m.group(2), doc))


if __name__ == "__main__":
    main()
