"""Helper of tests/test_cuda_sim.py, run in a subprocess with NUMBA_ENABLE_CUDASIM=1 (the variable
must be set before numba.cuda is first imported, hence a process of its own).

For each tiny case and precision: one rate evaluation on a randomly perturbed state, then 3
steps, on the CPU backend and on the CUDA backend (numba's simulator), both in that precision
(numerics.precision), and the largest difference of each array relative to its largest
magnitude. Prints one JSON object {"case@precision": {array: rel_diff}}.

``python tests/cuda_sim_compare.py [case@precision ...]`` (default: every entry of RUNS).
"""

import json
import os
import sys

import numpy as np

assert os.environ.get("NUMBA_ENABLE_CUDASIM") == "1", "run with NUMBA_ENABLE_CUDASIM=1"

import vesph  # noqa: E402
from vesph.simulation import Simulation  # noqa: E402

# 113 fluid (shells; 123 on the lattice) + 147 wall particles, the drop one dx above the wall-on
# layer (fluid-wall pairs at once)
TINY = ["numerics.dx=2.5e-3", "drop.diameter=0.015", "drop.center=[0,0,0.01]",
        "wall.half_width=0.0075", "wall.layers=2"]
# 65 fluid (shells; 81 on the lattice) + 75 wall particles
TINIER = ["numerics.dx=2.5e-3", "drop.diameter=0.0125", "drop.center=[0,0,0.00875]",
          "wall.half_width=0.00625", "wall.layers=2"]
CASES = {
    # every vesph remedy (wall gradient, correction, diffusion, compression, no wall tension, AV)
    # and the density filter (at step 2)
    "ptt-vesph-filter": ("drop-ptt", TINY + ["numerics.density_filter_every=2"]),
    # the literal paper plus the other options: wall tension, summation density, clipped p, a
    # numeric artificial stress exponent; Newtonian (no polymer stress)
    "newtonian-paper-summation": ("drop-newtonian", TINIER + [
        "numerics.scheme=paper", "numerics.density=summation", "numerics.negative_pressure=clip",
        "numerics.artificial_stress_n=4.0"]),
    # the fang2006 wall with every vesph remedy (wall gradient, correction, compression), and the
    # advanced pressure (numerics.pressure_density; the fang_wall pass again after it)
    "oldroyd-b-fang-vesph": ("drop-oldroyd-b", TINIER + ["wall.boundary=fang2006",
                                                         "numerics.pressure_density=advanced"]),
    # the consistent wall: mirror wall-out velocity and the constitutive wall-on stress
    "ptt-consistent": ("drop-ptt", TINY + ["numerics.wall_velocity=mirror",
                                           "numerics.wall_polymer_stress=constitutive"]),
    # the models after the paper's two (fluid.model), with the consistent wall (its wall-on rows
    # call the model's stress rate too)
    "fene-p-consistent": ("drop-fene-p", TINIER + ["numerics.wall_velocity=mirror",
                                                   "numerics.wall_polymer_stress=constitutive"]),
    "giesekus-consistent": ("drop-giesekus", TINIER + ["numerics.wall_velocity=mirror",
                                                       "numerics.wall_polymer_stress=constitutive"]),
    # log-conformation (numerics.stress_formulation): the kicks integrate log c, both backends
    "fene-p-log": ("drop-fene-p", TINIER + ["numerics.stress_formulation=log-conformation"]),
    # the periodic channel of validation case 3 (H/dx = 4, 8 x 8 dx periodic), driven by a body force,
    # with the scheme's confined-flow numerics (the Laplacian solvent, h = 1.6 dx)
    "channel-consistent": (None, []),
    # the isotropy remedies, the vesph scheme's defaults for a drop, given explicitly: the shell
    # packing, eq. 14 in principal axes, particle shifting with the rho and tau corrections
    "oldroyd-b-remedies": ("drop-oldroyd-b", TINY + [
        "numerics.packing=shells", "numerics.artificial_stress_frame=principal",
        "numerics.shifting=2.0", "numerics.shifting_correct=true"]),
    # surface tension (fluid.surface_tension; its three passes) with a contact angle: sigma so
    # large that the surface force is of the order of the other terms of dv, so that the
    # comparison sees it; the drop lowered to the wall (perturb: the contact-angle normals); with the
    # advanced pressure (numerics.pressure_density: its pass, then the wall-on rows) and Kistler's
    # dynamic contact angle (wall.contact_angle_model: the angle of each contact-line particle's speed)
    "ptt-capillary": ("drop-ptt", TINY + ["fluid.surface_tension=50.0", "wall.contact_angle=60.0",
                                          "numerics.pressure_density=advanced",
                                          "wall.contact_angle_model=kistler"]),
}
# the same with the contact rows by height (numerics.contact_rows: the wall-on normals in the
# surface normal pass, each row's angle at its height)
CASES["ptt-capillary-height"] = ("drop-ptt", CASES["ptt-capillary"][1] + ["numerics.contact_rows=height"])
# the same with the contact line's speed from the fluid neighbours' kernel-averaged velocity
# (numerics.contact_line_speed: a kernel sum in the surface normal pass)
CASES["ptt-capillary-neighbours"] = ("drop-ptt", CASES["ptt-capillary"][1]
                                     + ["numerics.contact_line_speed=neighbours"])
# the same with the contact angle through the wall's colour (wall.contact_angle_method = "colour":
# the wall's weight 1 + cos theta in the surface normal pass, no row turned), static 150 degrees
CASES["ptt-capillary-colour"] = ("drop-ptt", TINY + [
    "fluid.surface_tension=50.0", "wall.contact_angle=150.0", "numerics.pressure_density=advanced",
    "wall.contact_angle_model=static", "wall.contact_angle_method=colour"])
# (case, precision) pairs: every option in float64; the full vesph scheme and the fang2006 wall
# also in float32
RUNS = ("ptt-vesph-filter@float64", "newtonian-paper-summation@float64", "ptt-vesph-filter@float32",
        "oldroyd-b-fang-vesph@float64", "oldroyd-b-fang-vesph@float32", "ptt-consistent@float64",
        "channel-consistent@float64", "oldroyd-b-remedies@float64", "oldroyd-b-remedies@float32",
        "fene-p-consistent@float64", "giesekus-consistent@float64", "fene-p-log@float64",
        "ptt-capillary@float64", "ptt-capillary-height@float64", "ptt-capillary-neighbours@float64",
        "ptt-capillary-colour@float64")
RATES = ("dv", "drho", "dtau", "L", "p", "tau", "s", "R", "v")
STATE = ("x", "v", "rho", "tau", "p", "dv", "drho", "dtau")


def perturb(sim):
    """Same random state on both backends: velocities, densities, stresses and positions."""
    rng = np.random.default_rng(7)
    nf = sim.n_fluid
    sim.v[:nf] += 0.3 * rng.standard_normal((nf, 3))
    sim.rho[:nf] *= 1.0 + 0.01 * rng.standard_normal(nf)
    if sim.polymer:
        # log-conformation needs a positive-definite c = I + (lambda1/eta_p) tau: a smaller tau
        log = sim.case.numerics.stress_formulation == "log-conformation"
        sim.tau[:nf] = (10.0 if log else 50.0) * rng.standard_normal((nf, 6))
    sim.x[:nf] += 0.04 * sim.case.numerics.dx * rng.standard_normal((nf, 3))
    if sim.case.fluid.surface_tension > 0.0:
        # the shell-packed drop's lowest particles 1.3 dx above the wall-on layer, within
        # params.CONTACT_REACH (1.6 dx): they take the contact angle (the case keys keep a drop's
        # bottom at least dx above the wall, where its lowest shell lies 1.5 dx above it)
        sim.x[:nf, 2] -= 0.2 * sim.case.numerics.dx


def rel(a, b):
    scale = float(np.abs(a).max())
    return float(np.abs(a - b).max()) / scale if scale > 0 else float(np.abs(b).max())


def _case(preset, extra, device):
    if preset is None:          # the channel
        from vesph.case import case_from_dict

        dx = 2.5e-4
        return case_from_dict({
            "geometry": {"kind": "channel", "depth": 4 * dx},
            "domain": {"periodic": [True, True, False], "length": [8 * dx, 8 * dx, 0.0]},
            "fluid": {"model": "oldroyd-b"}, "wall": {"layers": 2},
            "numerics": {"dx": dx, "gravity": [10.0, 0.0, 0.0], "dt": 1e-6,
                         "wall_velocity": "mirror", "wall_polymer_stress": "constitutive",
                         "device": device,
                         **{e.split("=")[0].split(".")[1]: e.split("=")[1] for e in extra}},
            "run": {"t_end": 1e-5, "output_every": 1e-5, "snapshot_every": 1e-5,
                    "checkpoint_every": 1e-5}})
    return vesph.load_case(preset, extra + [f"numerics.device={device}"])


def compare(preset, extra, precision, n_steps=3):
    extra = extra + [f"numerics.precision={precision}"]
    cpu = Simulation(_case(preset, extra, "cpu"))
    gpu = Simulation(_case(preset, extra, "cuda"))
    assert cpu.x.dtype == gpu.backend.st.x.dtype == gpu.x.dtype == np.dtype(precision)
    gpu.sync_host()     # the state the device's first rate evaluation left (kbar), then perturbed
    for sim in (cpu, gpu):
        perturb(sim)
    cpu.update_neighbours(force=True)
    cpu.compute_rates()
    gpu.backend.upload()
    gpu.update_neighbours(force=True)
    gpu.compute_rates()
    gpu.sync_host()
    out = {f"rates.{k}": rel(getattr(cpu, k), getattr(gpu, k)) for k in RATES}
    for _ in range(n_steps):
        cpu.step()
        gpu.step()
    dc, dg = cpu.diagnostics(), gpu.diagnostics()
    gpu.sync_host()
    out.update({f"step3.{k}": rel(getattr(cpu, k), getattr(gpu, k)) for k in STATE})
    out.update({f"diag.{k}": abs(dc[k] - dg[k]) / max(abs(dc[k]), 1e-300)
                for k in ("width_x", "height", "kinetic_energy", "max_density_error")})
    out["n_fluid"] = cpu.n_fluid
    out["n_total"] = int(cpu.x.shape[0])
    return out


if __name__ == "__main__":
    runs = sys.argv[1:] or list(RUNS)
    out = {}
    for run in runs:
        case, precision = run.split("@")
        out[run] = compare(*CASES[case], precision)
    print(json.dumps(out))
