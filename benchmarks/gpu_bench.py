"""GPU benchmark of the CUDA backend (vesph.backends.cuda). For the GPU machine, not CI.

One command, from the repository root of a checkout on a machine with an NVIDIA GPU and driver:

    python benchmarks/gpu_bench.py

It installs what it lacks (``pip install -e ".[gpu]"``: numba-cuda with the CUDA 12 compiler
libraries NVVM and NVRTC as wheels) when numba.cuda cannot be imported or its libraries are not
found, then:

1. Throughput: the paper's case (preset drop-oldroyd-b or drop-ptt, or drop-giesekus or
   drop-fene-p, ``--model``; ``--formulation`` log-conformation for that option) at ``--dx``
   (2.5e-4 m: 500,085 particles) in ``--precision`` (float32), ``--warmup`` steps (the first
   includes the JIT compilation), then ``--steps`` timed steps; prints fluid-particle-steps per
   second, the time per phase (``--profile-steps`` more steps, synchronised after each phase)
   and the projected time of the paper's 17,500 steps. The issue-6 target is >= 8e7
   fluid-particle-steps/s on one H100.
2. Agreement: a short run at ``--compare-dx`` (4e-4 m), the drop starting one dx above the wall
   at 1 m/s (it hits the wall at once), on the GPU in that precision and on the CPU in float64;
   prints the largest difference of each history column over ``--compare-steps`` steps, relative
   to the column's largest CPU value. Expected: float64 round-off growing slowly (<< 1e-3);
   float32 about what the CPU float32 run shows against float64 (README, "GPU").

``--tiny`` (with ``--simulator``: numba's CUDA simulator, no GPU needed) runs both parts on a
drop of 123 particles for a few steps: it checks that the script works, not the GPU's speed.

Options: --model, --formulation, --precision, --dx, --steps, --warmup, --profile-steps, --compare-dx,
--compare-steps, --skip-compare, --tiny, --simulator, --no-install.
"""

import argparse
import os
import subprocess
import sys
import time

COLUMNS = ("width_x", "width_y", "height", "kinetic_energy", "max_density_error", "n_below_wall")
# 123 fluid + 147 wall particles (tests/cuda_sim_compare.py): the drop one dx above the wall
TINY = ["drop.diameter=0.015", "drop.center=[0,0,0.01]", "wall.half_width=0.0075",
        "wall.layers=2"]
PAPER_STEPS = 17_500


def ensure_gpu_stack(install):
    """Check numba-cuda and the device; if numba-cuda or its CUDA libraries are missing, pip
    install the [gpu] extra and start this script again (once: the new process gets --no-install)."""
    from vesph.device import DeviceError, check_device

    try:
        check_device()
    except DeviceError as err:
        fixable = "numba-cuda" in str(err) or "compiler libraries" in str(err)
        if not install or not fixable:
            sys.exit(f"gpu_bench: {err}")
        print(f"[setup] {err}\n[setup] pip install -e .[gpu]", flush=True)
        subprocess.run([sys.executable, "-m", "pip", "install", "-q", "-e", ".[gpu]"], check=True)
        os.execv(sys.executable, [sys.executable, *sys.argv, "--no-install"])


def _case(model, overrides):
    import vesph

    return vesph.load_case(f"drop-{model}", overrides)


def _sync():
    from numba import cuda

    cuda.synchronize()


def throughput(model, dx, precision, steps, warmup, profile_steps, extra=()):
    from numba import cuda

    from vesph.simulation import Simulation

    case = _case(model, [f"numerics.dx={dx}", "numerics.device=cuda",
                         f"numerics.precision={precision}", *extra])
    t0 = time.perf_counter()
    sim = Simulation(case)
    _sync()
    setup = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(warmup):
        sim.step()
    _sync()
    warm = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.step()
    _sync()
    loop = time.perf_counter() - t0
    rate = sim.n_fluid * steps / loop
    try:
        dev = cuda.get_current_device().name
        dev = dev.decode() if isinstance(dev, bytes) else str(dev)
    except Exception:  # noqa: BLE001 - the simulator's device has no proper name
        dev = "simulator"
    print(f"[bench] drop-{model} dx = {dx:g} m, {precision}: {sim.n_fluid} fluid / "
          f"{sim.x.shape[0]} particles, cell grid {sim.backend.dims}, device {dev}")
    print(f"[bench] set-up {setup:.1f} s, {warmup} warm-up steps {warm:.1f} s (JIT included)")
    print(f"[bench] {steps} steps in {loop:.3f} s: {loop / steps * 1e3:.2f} ms/step, "
          f"{rate:.4g} fluid-particle-steps/s (target >= 8e7 on one H100)")
    print(f"[bench] projected time of the paper's {PAPER_STEPS:,} steps: "
          f"{PAPER_STEPS * loop / steps / 60:.1f} min")
    sim.profile, sim.timings = True, {}
    for _ in range(profile_steps):
        sim.step()
    sim.profile = False
    total = sum(sim.timings.values())
    print(f"[bench] phases over {profile_steps} synchronised steps "
          f"({total / profile_steps * 1e3:.2f} ms/step):")
    for name, t in sorted(sim.timings.items(), key=lambda kv: -kv[1]):
        print(f"[bench]   {name:<12} {t / profile_steps * 1e3:8.3f} ms/step  "
              f"{100 * t / total:5.1f} %")
    d = sim.diagnostics()
    print(f"[bench] after {sim.step_count} steps: height {d['height']:.6g} m, max density error "
          f"{d['max_density_error']:.3g}, non-finite {d['n_nonfinite']}")
    return rate


def history(model, overrides, steps, every):
    """Diagnostics rows (COLUMNS) every ``every`` steps of a Simulation of the case."""
    import numpy as np

    from vesph.simulation import Simulation

    sim = Simulation(_case(model, overrides))
    rows = []
    t0 = time.perf_counter()
    for k in range(1, steps + 1):
        sim.step()
        if k % every == 0 or k == steps:
            d = sim.diagnostics()
            rows.append([d[c] for c in COLUMNS])
    return np.array(rows, dtype=np.float64), sim.n_fluid, time.perf_counter() - t0


def compare(model, dx, precision, steps, extra=()):
    import numpy as np

    base = [f"numerics.dx={dx}", "drop.center=[0, 0, %r]" % (0.01 + dx), *extra]
    if extra:   # the tiny drop: one dx above the wall
        base = [f"numerics.dx={dx}", *extra]
    every = max(1, steps // 12)      # about 12 history rows
    gpu, nf, t_gpu = history(model, base + ["numerics.device=cuda",
                                            f"numerics.precision={precision}"], steps, every)
    cpu, _, t_cpu = history(model, base + ["numerics.device=cpu",
                                           "numerics.precision=float64"], steps, every)
    print(f"[compare] drop-{model} dx = {dx:g} m ({nf} fluid), {steps} steps: GPU {precision} "
          f"{t_gpu:.1f} s, CPU float64 {t_cpu:.1f} s; {len(cpu)} history rows")
    for k, name in enumerate(COLUMNS):
        scale = np.abs(cpu[:, k]).max()
        diff = np.abs(gpu[:, k] - cpu[:, k]).max()
        rel = diff / scale if scale > 0 else diff
        print(f"[compare]   {name:<18} max |GPU - CPU| = {diff:.3g} ({rel:.3g} of max |CPU|); "
              f"final GPU {gpu[-1, k]:.6g}, CPU {cpu[-1, k]:.6g}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", choices=("oldroyd-b", "ptt", "giesekus", "fene-p"),
                    default="oldroyd-b", help="the preset drop-MODEL")
    ap.add_argument("--formulation", choices=("direct", "log-conformation"), default="direct",
                    help="numerics.stress_formulation")
    ap.add_argument("--precision", choices=("float32", "float64"), default="float32")
    ap.add_argument("--dx", type=float, default=2.5e-4, help="particle spacing of part 1, m")
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--profile-steps", type=int, default=20)
    ap.add_argument("--compare-dx", type=float, default=4e-4)
    ap.add_argument("--compare-steps", type=int, default=300)
    ap.add_argument("--skip-compare", action="store_true")
    ap.add_argument("--tiny", action="store_true",
                    help="a 123-particle drop at dx = 2.5e-3, 2 + 2 + 2 steps, 4 compare steps")
    ap.add_argument("--simulator", action="store_true",
                    help="numba's CUDA simulator (NUMBA_ENABLE_CUDASIM=1): no GPU, very slow")
    ap.add_argument("--no-install", action="store_true", help="never pip install")
    args = ap.parse_args()
    if args.simulator:
        os.environ["NUMBA_ENABLE_CUDASIM"] = "1"    # before numba.cuda is first imported
    extra = (f"numerics.stress_formulation={args.formulation}",)
    if args.tiny:
        extra += tuple(TINY)
        args.dx = args.compare_dx = 2.5e-3
        args.steps, args.warmup, args.profile_steps = 2, 1, 2
        args.compare_steps = min(args.compare_steps, 4)
    args.profile_steps = max(1, min(args.profile_steps, args.steps))
    ensure_gpu_stack(install=not args.no_install)
    throughput(args.model, args.dx, args.precision, args.steps, args.warmup, args.profile_steps,
               extra)
    if not args.skip_compare:
        compare(args.model, args.compare_dx, args.precision, args.compare_steps, extra)


if __name__ == "__main__":
    main()
