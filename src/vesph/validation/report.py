"""Regenerate the generated parts of docs/validation.md and their plots.

    python -m vesph.validation.report [--out docs] [--drop-runs RUN_DIR ...] [--convergence-runs RUN_DIR ...]

Cases 1 (constitutive model) and 2 (SPH operators) run here in about a minute; with
``--drop-runs`` the plot and table of case 5 (the Oldroyd-B drop against Figueiredo et al. 2016)
are made from those run folders; with ``--convergence-runs`` (one case at several dx, e.g.
``studies/convergence-newtonian.toml``) the table and plot of a resolution study without a reference
curve (:func:`vesph.validation.drop.self_convergence`). Each generated part replaces the text between its markers
``<!-- BEGIN generated: NAME -->`` and ``<!-- END generated: NAME -->`` in validation.md; the rest
of the file (cases 3, 4, 6 and the discussion, with their own commands) is left as it is.
"""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from . import constitutive as cm  # noqa: E402
from . import drop as dp  # noqa: E402
from . import operators as op  # noqa: E402
from ..output import read_history  # noqa: E402
from ..widths import continuum_width  # noqa: E402

ETA_P, LAMBDA1 = 3.6, 0.02
COMMAND = "python -m vesph.validation.report"


def _shear_plot(path):
    rate, dt = 50.0, 1e-5
    t, tau = cm.integrate_homogeneous(cm.shear_gradient(rate), ETA_P, LAMBDA1, 0.0, dt, 10000, 200)
    txy, n1 = cm.oldroyd_b_shear_startup(t, rate, ETA_P, LAMBDA1)
    t2, tau2 = cm.integrate_homogeneous(cm.extension_gradient(10.0), ETA_P, LAMBDA1, 0.0, dt,
                                        10000, 200)
    ext = cm.oldroyd_b_extension_startup(t2, 10.0, ETA_P, LAMBDA1)
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    ax[0].plot(t / LAMBDA1, txy, "k-", label="tau_xy, closed form")
    ax[0].plot(t / LAMBDA1, tau[:, 3], "o", ms=3, label="tau_xy, vesph")
    ax[0].plot(t / LAMBDA1, n1, "k--", label="N1, closed form")
    ax[0].plot(t / LAMBDA1, tau[:, 0] - tau[:, 1], "s", ms=3, label="N1, vesph")
    ax[0].set(xlabel="t / lambda1", ylabel="Pa", title=f"Oldroyd-B start-up of shear, Wi = {rate * LAMBDA1:g}")
    ax[0].legend()
    ax[1].plot(t2 / LAMBDA1, ext, "k-", label="closed form")
    ax[1].plot(t2 / LAMBDA1, tau2[:, 0] - tau2[:, 1], "o", ms=3, label="vesph")
    ax[1].set(xlabel="t / lambda1", ylabel="tau_xx - tau_yy (Pa)",
              title="Oldroyd-B start-up of uniaxial extension, Wi = 0.2")
    ax[1].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _ptt_plots(path):
    wis = [0.2, 0.5, 1, 2, 5, 10]
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    rows = []
    for eps in (0.01, 0.25, 1.0):
        ours, refs = [], []
        for wi in wis:
            a, b = cm.ptt_steady_shear(wi, eps)
            ours.append(a[3] / (wi / LAMBDA1))
            refs.append(b[3] / (wi / LAMBDA1))
            rows.append((eps, wi, np.abs(a - b).max() / np.abs(b).max()))
        line, = ax[0].semilogx(wis, refs, "-", label=f"scipy, epsilon = {eps:g}")
        ax[0].semilogx(wis, ours, "o", color=line.get_color())
    ax[0].set(xlabel="Wi = lambda1 gamma_dot", ylabel="polymer shear viscosity (Pa s)",
              title="Linear PTT, steady simple shear (o: vesph)")
    ax[0].legend()
    wext = [0.1, 0.2, 0.3, 0.4, 0.45, 0.55, 0.7, 1.0]
    for eps in (0.0, 0.01, 0.25, 1.0):
        etas = [cm.extensional_viscosity(w, eps, t_end=0.3) for w in wext]
        ax[1].semilogy(wext, etas, "o-", label=f"epsilon = {eps:g}" + (" (Oldroyd-B)" if eps == 0 else ""))
    ax[1].axvline(0.5, color="k", lw=0.5)
    ax[1].set(xlabel="Wi_ext = lambda1 rate", ylabel="polymer extensional viscosity at t = 15 lambda1 (Pa s)",
              title="Uniaxial extension")
    ax[1].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return rows


WI_SHEAR = (0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0)
WI_EXT = (0.1, 0.2, 0.3, 0.45, 0.7, 1.0, 2.0, 5.0, 10.0)


def _models_section(img):
    """Every model of fluid.model (cm.FLUIDS) in steady shear, steady uniaxial extension and
    start-up; plots and markdown lines."""
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.5))
    fig2, ax2 = plt.subplots(1, 2, figsize=(11, 4.5))
    table = []
    for label, model, prm in cm.FLUIDS:
        shear = [cm.model_steady_shear(model, wi, **prm) for wi in WI_SHEAR]
        ref_kind = "closed form" if shear[0]["closed"] is not None else "fsolve"
        refs = [r["closed"] if r["closed"] is not None else r["solve"] for r in shear]
        err_shear = max(max(abs(a - b) / abs(b) for a, b in zip(r["vesph"], ref))
                        for r, ref in zip(shear, refs))
        line, = ax[0].semilogx(WI_SHEAR, [r[0] / cm.ETA_P for r in refs], "-", label=label)
        col = line.get_color()
        ax[0].semilogx(WI_SHEAR, [r["vesph"][0] / cm.ETA_P for r in shear], "o", ms=4, color=col)
        ax[1].loglog(WI_SHEAR, [r[1] / (2 * cm.ETA_P * cm.LAMBDA1) for r in refs], "-", color=col)
        ax[1].loglog(WI_SHEAR, [r["vesph"][1] / (2 * cm.ETA_P * cm.LAMBDA1) for r in shear], "o",
                     ms=4, color=col)
        wext = [w for w in WI_EXT if model != "oldroyd-b" or w < 0.5]
        ext = [cm.model_steady_extension(model, w, **prm) for w in wext]
        err_ext = max(abs(a - b) / abs(b) for a, b in ext)
        ax[2].loglog(wext, [b / (3 * cm.ETA_P) for _, b in ext], "-", color=col)
        ax[2].loglog(wext, [a / (3 * cm.ETA_P) for a, _ in ext], "o", ms=4, color=col)
        wi_ext = 0.3 if model == "oldroyd-b" else 1.0
        e = cm.model_startup_errors(model, wi_shear=2.0, wi_ext=wi_ext, **prm)
        t, tau, ref = e["shear curves"]
        ax2[0].plot(t / cm.LAMBDA1, ref[:, 3] / (cm.ETA_P * 2.0 / cm.LAMBDA1), "-", color=col,
                    label=label)
        ax2[0].plot(t[::8] / cm.LAMBDA1, tau[::8, 3] / (cm.ETA_P * 2.0 / cm.LAMBDA1), "o", ms=3,
                    color=col)
        t, tau, ref = e["extension curves"]
        rate = wi_ext / cm.LAMBDA1
        ax2[1].semilogy(t / cm.LAMBDA1, (ref[:, 0] - ref[:, 1]) / (3 * cm.ETA_P * rate), "-",
                        color=col, label=label)
        ax2[1].semilogy(t[::8] / cm.LAMBDA1, (tau[::8, 0] - tau[::8, 1]) / (3 * cm.ETA_P * rate),
                        "o", ms=3, color=col)
        logc = None
        if "xi" not in prm:       # log-conformation: every model but the PTT slip
            g = cm.model_startup_errors(model, wi_shear=2.0, wi_ext=wi_ext,
                                        formulation="log-conformation", **prm)
            vs_direct = max(np.abs(g[f"{f} curves"][1] - e[f"{f} curves"][1]).max()
                            / np.abs(e[f"{f} curves"][2]).max() for f in ("shear", "extension"))
            steady = cm.model_steady_shear(model, 2.0, formulation="log-conformation", **prm)
            logc = (max(v for k, v in g.items() if "curves" not in k), vs_direct,
                    max(abs(a - b) / abs(b) for a, b in zip(steady["vesph"], steady["solve"])))
        table.append((label, model, ref_kind, err_shear, err_ext, e["shear tau_xy"], e["shear N1"],
                      e["extension tau_xx - tau_yy"], wi_ext, logc))
    ax[0].set(xlabel="Wi = lambda1 gamma_dot", ylabel="eta_polymer / eta_p",
              title="Steady shear viscosity (o: vesph)")
    ax[0].legend(fontsize=7)
    ax[1].set(xlabel="Wi", ylabel="Psi1 / (2 eta_p lambda1)", title="First normal-stress coefficient")
    ax[2].set(xlabel="Wi_ext = lambda1 rate", ylabel="eta_E,polymer / (3 eta_p)",
              title="Steady uniaxial extension (Trouton ratio)")
    fig.tight_layout()
    fig.savefig(img / "constitutive_models.png", dpi=110)
    plt.close(fig)
    ax2[0].set(xlabel="t / lambda1", ylabel="tau_xy / (eta_p gamma_dot)",
               title="Start-up of shear, Wi = 2 (lines: solve_ivp, o: vesph)")
    ax2[0].legend(fontsize=7)
    ax2[1].set(xlabel="t / lambda1", ylabel="(tau_xx - tau_yy) / (3 eta_p rate)",
               title="Start-up of uniaxial extension, Wi_ext = 1 (Oldroyd-B 0.3)")
    fig2.tight_layout()
    fig2.savefig(img / "constitutive_models_startup.png", dpi=110)
    plt.close(fig2)
    lines = ["### Every model of `fluid.model`", "",
             "Each model's stress-rate function (`vesph.physics`, docs/numerics.md \"Constitutive models\"),",
             "called through `rows.stress_rate_row` and integrated by the KDK kicks as above (dt = 1e-5 s,",
             "eta_p = 3.6 Pa s, lambda1 = 0.02 s). References written in `vesph.validation.constitutive`",
             "independently of vesph.physics, in matrix form and, for FENE-P and FENE-CR, in the",
             "conformation tensor c (vesph integrates tau): closed-form steady shear for Oldroyd-B,",
             "Giesekus (Bird, Armstrong & Hassager 1987), FENE-P (a cubic in f) and FENE-CR (a quadratic);",
             "scipy's fsolve for the PTT forms in shear and for every model in extension (started from",
             "the solve_ivp state at 60 lambda1); scipy's solve_ivp (DOP853, rtol 1e-11) for the start-ups.",
             f"Steady values: vesph after 40 lambda1 (shear) and 400 lambda1 (extension: slow near Wi_ext = 1/2), at Wi = "
             f"{', '.join(f'{w:g}' for w in WI_SHEAR)} (shear) and Wi_ext = "
             f"{', '.join(f'{w:g}' for w in WI_EXT)} (extension; Oldroyd-B below 1/2). Start-up over 8",
             "lambda1, shear at Wi = 2, extension at Wi_ext = 1 (Oldroyd-B 0.3); errors are the largest",
             "difference relative to the largest magnitude of the reference.", "",
             "![models](validation/constitutive_models.png)", "",
             "![model start-up](validation/constitutive_models_startup.png)", "",
             "| fluid | shear reference | steady shear eta, Psi1 | steady extension eta_E | start-up tau_xy | start-up N1 | start-up tau_xx - tau_yy |",
             "|---|---|---|---|---|---|---|"]
    for label, model, kind, es, ee, exy, en1, eext, wi_ext, _ in table:
        lines.append(f"| {label} (`{model}`) | {kind} | {es:.1e} | {ee:.1e} | {exy:.1e} | {en1:.1e} | "
                     f"{eext:.1e} |")
    lines += ["", "With `numerics.stress_formulation = \"log-conformation\"` (the kicks integrate psi = log c,",
              "Fattal & Kupferman 2004; not with the PTT slip xi), the same start-ups and steady shear at Wi = 2:", "",
              "| fluid | start-up vs solve_ivp (largest of tau_xy, N1, tau_xx - tau_yy) | start-up, log-conformation vs direct | steady shear eta, Psi1 vs fsolve |",
              "|---|---|---|---|"]
    for label, model, *_, logc in table:
        if logc is not None:
            lines.append(f"| {label} (`{model}`) | {logc[0]:.1e} | {logc[1]:.1e} | {logc[2]:.1e} |")
    worst = max(max(r[5:8]) for r in table)
    worst_log = max(r[9][0] for r in table if r[9] is not None)
    lines += ["",
              "- Steady states agree to round-off (the KDK has no truncation error left at a steady state);",
              f"  the start-ups within {worst:.1e} (direct) and {worst_log:.1e} (log-conformation), the",
              "  first-order error of the KDK (below 1e-3 for every model in both formulations); the two",
              "  formulations differ by the same order, and log-conformation's steady states carry the",
              "  round-off of the eigen-decompositions (a few 1e-12).",
              "- Shear thinning: PTT, exponential PTT and Giesekus thin strongly, FENE-P mildly (at",
              "  L^2 = 100 from Wi ~ 2), FENE-CR not at all (its shear viscosity is eta_p at every rate).",
              "- Extension: every model but Oldroyd-B has a bounded steady extensional viscosity; at high",
              "  rates it approaches 2 eta_p / epsilon (linear PTT), 2 eta_p / alpha (Giesekus) and about",
              "  2 eta_p L^2 (FENE); the exponential PTT thins in extension too.", ""]
    return lines


def _operator_plot(path, rows, spacings):
    fig, ax = plt.subplots(figsize=(6, 4))
    for kind in ("linear", "quadratic"):
        for jitter in (0.0, 0.1):
            for correct in (False, True):
                e = [r[4] for r in rows if r[0] == kind and r[1] == correct and r[2] == jitter]
                if max(e) < 1e-12:
                    continue
                ax.loglog(spacings, e, "o-", label=f"{kind}, {'corrected' if correct else 'eq. 11'}, jitter {jitter:g} dx")
    ax.set(xlabel="dx (m)", ylabel="relative L2 error of grad v", title="SPH velocity gradient, interior")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _drop_section(img, run_dirs):
    """Case 5: width/D of Oldroyd-B drop runs against Figueiredo et al. (2016); markdown lines."""
    Tr, wr = dp.reference_width()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot(Tr, wr, "k-", lw=2, label="Figueiredo et al. (2016)")
    rows = []
    for d in run_dirs:
        r = dp.compare(d)
        h = read_history(d)
        ax.plot(h["T"], continuum_width(h, r["dx"])[0] / 0.02,
                label=f"vesph dx = {r['dx']:g} m, {r['wall']}")
        rows.append(r)
    ax.set(xlabel="T = t V / D", ylabel="width / D", title="Oldroyd-B drop: Re = 5, Wi = 1, beta = 0.1")
    ax.legend()
    fig.tight_layout()
    fig.savefig(img / "drop_width.png", dpi=110)
    plt.close(fig)
    ref = dp.extrema(Tr, wr)
    fit_window, ref_fit = dp.reference_minimum_fit()

    def tfit(t):
        return "-" if t is None else f"{t:.2f}"

    def fmt(ex):
        if ex is None:
            return "- | - | - | -"
        tmax, wmax, tmin, wmin = ex
        return (f"{wmax:.3f} | {tmax:.2f} | " + (f"{wmin:.3f} | {tmin:.2f}" if wmin is not None else "none | -"))

    lines = ["`vesph run drop-oldroyd-b --set numerics.dx=DX --set run.t_end=0.1 --set run.snapshot_every=0.01`",
             "(the consistent wall: add `--set numerics.wall_velocity=mirror --set numerics.wall_polymer_stress=constitutive`),",
             f"then `{COMMAND} --drop-runs RUN_DIR ...`. The width compared is the continuum width of",
             "vesph.widths (history.csv's `width_continuum`: the fluid's outer extent averaged over 24 azimuthal",
             "windows, plus half a spacing on each side; `width_x + dx` for runs older than that column);",
             "the particle-centre width_x is given too. History rows every 1e-3 s, i.e. every 0.05 in T.",
             "The trough is flat and the digitised reference has one point in it (its neighbours 0.17 and",
             "0.28 T away): 'T of min, fitted' is the vertex of a parabola fitted to each curve over the same",
             f"window, {fit_window[0]:.2f} <= T <= {fit_window[1]:.2f} "
             "(the reference's lowest point +- 0.6; vesph.validation.drop.fitted_minimum_time).", "",
             "![drop](validation/drop_width.png)", "",
             "| run | width measure | max width/D | T of max | min width/D | T of min | T of min, fitted | max error 1.5 <= T <= 5 | RMS error |",
             "|---|---|---|---|---|---|---|---|---|",
             f"| reference | continuum | {fmt(ref)} | {tfit(ref_fit)} | - | - |"]
    for r in rows:
        for label in ("continuum", "centre"):
            m = r[label]
            lines.append(f"| dx = {r['dx']:g} m, {r['wall']} (to T = {r['T_end']:.2f}) | {label} | "
                         f"{fmt(m['extrema'])} | {tfit(m['T_min_fit'])} | {m['max_abs_error']:.3f} | {m['rms_error']:.3f} |")
    return lines


def _self_convergence_section(img, rows):
    """A resolution study without a reference, ``rows`` of vesph.validation.drop.self_convergence:
    the plot ``drop_convergence_<model>.png`` and markdown lines."""
    model = rows[0]["model"]
    at = dp.SELF_CONVERGENCE_T
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    for r in rows:
        a1.plot(r["T"], r["w"], label=f"dx = {r['dx']:g} m")
        a2.plot(r["T"], r["H"], label=f"dx = {r['dx']:g} m")
    a1.set(xlabel="T = t V / D", ylabel="continuum width / D", title=f"{model} drop, default scheme")
    a2.set(xlabel="T = t V / D", ylabel="height / D")
    a1.legend()
    fig.tight_layout()
    name = f"drop_convergence_{model}.png"
    fig.savefig(img / name, dpi=110)
    plt.close(fig)

    def pct(v):
        return "-" if not np.isfinite(v) else f"{100 * v:.1f}%"

    lines = [f"![{model} drop at {len(rows)} resolutions](validation/{name})", "",
             "| dx | to T | " + " | ".join(f"width/D at T = {t:g}" for t in at) +
             f" | largest width/D (T) | height/D at T = {rows[0]['T_common']:.2f} | "
             "largest width difference to the next finer dx | anisotropy T = 2.5 / 4 | paired T = 2.5 / 4 | below the wall |",
             "|---|---|" + "---|" * len(at) + "---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['dx']:g} | {r['T_end']:.2f} | " +
                     " | ".join("-" if not np.isfinite(v) else f"{v:.3f}" for v in r["width"]) +
                     f" | {r['max'][1]:.3f} ({r['max'][0]:.2f}) | {r['height_end']:.3f} | " +
                     ("-" if r["step"] is None else f"{r['step']:.4f}") + " | " +
                     " / ".join(pct(v) for v in r["anisotropy"]) + " | " +
                     " / ".join(pct(v) for v in r["paired"]) + f" | {r['below']} |")
    return lines


def write_report(out: Path, drop_runs=(), convergence_runs=()):
    img = out / "validation"
    img.mkdir(parents=True, exist_ok=True)
    _shear_plot(img / "constitutive_startup.png")
    ptt_rows = _ptt_plots(img / "constitutive_ptt.png")
    e_xy, e_n1 = cm.shear_startup_error()
    e_ext = cm.extension_startup_error()
    orders = [(dt, cm.shear_startup_error(dt=dt)[0]) for dt in (4e-5, 2e-5, 1e-5)]
    spacings = (1e-3, 5e-4, 2.5e-4)
    op_rows = op.convergence_table(spacings)
    models_lines = _models_section(img)
    _operator_plot(img / "operators.png", op_rows, spacings)

    lines = ["## 1. Constitutive model in homogeneous flow", "",
             "`vesph.physics.ptt_stress_rate` driven by a constant velocity gradient, integrated with the",
             "solver's kick (`vesph.rows.kick_row`) in the order of `Simulation.step` (eta_p = 3.6 Pa s, lambda1 = 0.02 s,",
             "dt = 1e-5 s). References: closed-form Oldroyd-B start-up (Bird, Armstrong & Hassager 1987), and",
             "the steady linear PTT equations solved with scipy's `fsolve` in matrix form (vesph.validation.constitutive).", "",
             "![start-up](validation/constitutive_startup.png)", "",
             f"- Start-up of shear (Wi = 1): max error of tau_xy {e_xy:.2e}, of N1 {e_n1:.2e} (relative to the final value).",
             f"- Start-up of uniaxial extension (Wi_ext = 0.2): max error of tau_xx - tau_yy {e_ext:.2e}.",
             "- The stress integration is **first order** in dt: the KDK scheme (docs/numerics.md) kicks tau with the",
             "  rate stored at the previous, half-kicked state. Error against dt: " +
             ", ".join(f"{e:.2e} at {dt:g} s" for dt, e in orders) + ".",
             "  At the paper's dt (lambda1 / dt = 2000) this is far below the other errors of the method.", "",
             "![PTT](validation/constitutive_ptt.png)", "",
             f"- Steady PTT shear at Wi = 0.2 ... 10 and epsilon = 0.01, 0.25, 1: largest relative difference "
             f"from the scipy solution {max(r[2] for r in ptt_rows):.1e} (round-off).",
             "- Extension: the Oldroyd-B extensional viscosity grows without bound past Wi_ext = 1/2; PTT's stays bounded.", "",
             *models_lines,
             "## 2. SPH operators", "",
             "Velocity gradient (eq. 11, raw and with the kernel gradient correction of `numerics.gradient_correction`)",
             "and the divergence of eq. 9, on a 1 cm cube of particles, at the particles farther than 2h from its faces;",
             "relative L2 error normalised by the RMS of the exact gradient (vesph.validation.operators).", "",
             "![operators](validation/operators.png)", "",
             "| field | operator | jitter | " + " | ".join(f"err L, dx={d:g}" for d in spacings) + " | " +
             " | ".join(f"err div, dx={d:g}" for d in spacings) + " |",
             "|---|---|---|" + "---|" * (2 * len(spacings))]
    for kind in ("linear", "quadratic"):
        for jitter in (0.0, 0.1):
            for correct in (False, True):
                sel = [r for r in op_rows if r[0] == kind and r[1] == correct and r[2] == jitter]
                lines.append(f"| {kind} | {'corrected' if correct else 'eq. 11'} | {jitter:g} dx | " +
                             " | ".join(f"{r[4]:.2e}" for r in sel) + " | " +
                             " | ".join(f"{r[5]:.2e}" for r in sel) + " |")
    lines += ["",
              "- Eq. 11 misses by about 1% on a perfect lattice at h = 1.5 dx, at every dx: the cubic spline's",
              "  lattice sum sum_j V_j x_ji grad W is not exactly the identity. At fixed h/dx it does not converge;",
              "  on jittered particles its error is about 2.5%, also independent of dx.",
              "- The corrected gradient is exact (round-off) for linear fields on any particle set, exact for",
              "  quadratic fields on the symmetric lattice, and converges at about first order on jittered particles.",
              "- The divergence of eq. 9 (`-drho/rho`) is the trace of the raw eq. 11 when rho is uniform, and has",
              "  the same non-converging lattice error.", ""]
    parts = {"cases 1-2": lines}
    if drop_runs:
        parts["case 5"] = _drop_section(img, drop_runs)
    if convergence_runs:
        rows = dp.self_convergence(convergence_runs)
        parts[f"drop self-convergence: {rows[0]['model']}"] = _self_convergence_section(img, rows)
    path = out / "validation.md"
    text = path.read_text() if path.is_file() else ""
    for name, body in parts.items():
        text = replace_generated(text, name, "\n".join(body), path)
    path.write_text(text)


def replace_generated(text: str, name: str, body: str, path="validation.md") -> str:
    """``text`` with the lines between ``<!-- BEGIN generated: name -->`` and ``<!-- END
    generated: name -->`` replaced by ``body``; ValueError naming the file and the markers if
    either is missing."""
    begin, end = f"<!-- BEGIN generated: {name} -->", f"<!-- END generated: {name} -->"
    i, j = text.find(begin), text.find(end)
    if i < 0 or j < i:
        raise ValueError(f"{path}: no '{begin}' ... '{end}' markers; put them around the part of "
                         f"the report that {COMMAND} should regenerate")
    return text[:i + len(begin)] + "\n" + body.rstrip("\n") + "\n" + text[j:]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs", type=Path)
    ap.add_argument("--drop-runs", nargs="*", default=(), type=Path,
                    help="run folders of drop-oldroyd-b to compare with Figueiredo et al. (2016)")
    ap.add_argument("--convergence-runs", nargs="*", default=(), type=Path,
                    help="run folders of one drop case at several numerics.dx (a resolution study "
                         "without a reference, e.g. studies/convergence-newtonian.toml)")
    a = ap.parse_args()
    write_report(a.out, a.drop_runs, a.convergence_runs)


if __name__ == "__main__":
    main()
