"""GPU benchmark of the CUDA backend (vesph.cuda). For the GPU machine, not CI.

One command, from the repository root on a machine with an NVIDIA GPU and its driver:

    pip install -e ".[gpu]" && python benchmarks/gpu_bench.py

(``pip install -e ".[gpu]"`` installs numba-cuda; if the CUDA toolkit's NVVM is not on the machine,
``pip install "numba-cuda[cu12]"`` brings it. The script tries that install itself when numba.cuda
cannot be imported and the machine can reach the package index.)

1. Throughput: drop-oldroyd-b at dx = 2.5e-4 (the paper's 500,085 particles), a few warm-up steps
   (the first includes the JIT compilation), then ``--steps`` (200) timed steps; prints
   fluid-particle-steps per second, the time per phase (a further 20 steps with a synchronise after
   each phase) and the projected time of the paper's 17,500 steps.
2. Agreement: a short run at dx = 4e-4, the drop starting one dx above the wall at 1 m/s (so that
   it hits the wall at once), on the GPU and on the CPU; prints the max relative difference of the
   width and the height over the history (expected: round-off growing slowly, << 1e-3).

Options: --steps N, --skip-cpu (part 2 off), --dx-bench, --dx-compare, --compare-steps.
"""

import argparse
import subprocess
import sys
import time


def _ensure_numba_cuda():
    try:
        from numba import cuda  # noqa: F401
    except ImportError:
        print("numba-cuda missing: pip install -e .[gpu]", flush=True)
        subprocess.run([sys.executable, "-m", "pip", "install", "-e", ".[gpu]"], check=True)


def throughput(dx, steps, warmup=3, profile_steps=20):
    import numpy as np  # noqa: F401
    from numba import cuda

    import vesph
    from vesph.simulation import Simulation

    case = vesph.load_case("drop-oldroyd-b", [f"numerics.dx={dx}", "numerics.device=cuda"])
    t0 = time.perf_counter()
    sim = Simulation(case)
    cuda.synchronize()
    setup = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(warmup):
        sim.step()
    cuda.synchronize()
    warm = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.step()
    cuda.synchronize()
    loop = time.perf_counter() - t0
    rate = sim.n_fluid * steps / loop
    print(f"[bench] drop-oldroyd-b dx = {dx:g} m: {sim.n_fluid} fluid / {sim.x.shape[0]} particles, "
          f"cell grid {sim._gpu.dims}, device {getattr(cuda.get_current_device(), 'name', 'simulator')}")
    print(f"[bench] set-up {setup:.1f} s, {warmup} warm-up steps {warm:.1f} s (JIT included)")
    print(f"[bench] {steps} steps in {loop:.3f} s: {loop / steps * 1e3:.2f} ms/step, "
          f"{rate:.4g} fluid-particle-steps/s")
    print(f"[bench] projected time of the paper's 17,500 steps: "
          f"{17500 * loop / steps / 60:.1f} min")
    sim._gpu.profile = True
    sim._gpu.timings = {}
    for _ in range(min(profile_steps, steps)):
        sim.step()
    total = sum(sim._gpu.timings.values())
    profile_steps = min(profile_steps, steps)
    print(f"[bench] phases over {profile_steps} synchronised steps ({total / profile_steps * 1e3:.2f} ms/step):")
    for name, t in sorted(sim._gpu.timings.items(), key=lambda kv: -kv[1]):
        print(f"[bench]   {name:<12} {t / profile_steps * 1e3:8.3f} ms/step  {100 * t / total:5.1f} %")
    d = sim.diagnostics()
    print(f"[bench] after {sim.step_count} steps: height {d['height']:.6g} m, max density error "
          f"{d['max_density_error']:.3g}, non-finite {d['n_nonfinite']}")


def compare(dx, steps, every=25):
    import numpy as np

    import vesph
    from vesph.simulation import Simulation

    base = [f"numerics.dx={dx}", "drop.center=[0, 0, %r]" % (0.01 + dx)]
    hist = {}
    for device in ("cuda", "cpu"):
        sim = Simulation(vesph.load_case("drop-oldroyd-b", base + [f"numerics.device={device}"]))
        rows = []
        every = min(every, steps)
        t0 = time.perf_counter()
        for k in range(1, steps + 1):
            sim.step()
            if k % every == 0:
                d = sim.diagnostics()
                rows.append((d["width_x"], d["height"]))
        hist[device] = np.array(rows)
        print(f"[compare] {device}: {steps} steps at dx = {dx:g} ({sim.n_fluid} fluid) in "
              f"{time.perf_counter() - t0:.1f} s; final width_x {rows[-1][0]:.6g} m, height "
              f"{rows[-1][1]:.6g} m")
    rel = np.abs(hist["cuda"] - hist["cpu"]) / np.abs(hist["cpu"])
    print(f"[compare] max relative difference GPU vs CPU over {len(rel)} history rows: "
          f"width_x {rel[:, 0].max():.3g}, height {rel[:, 1].max():.3g}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--dx-bench", type=float, default=2.5e-4)
    ap.add_argument("--dx-compare", type=float, default=4e-4)
    ap.add_argument("--compare-steps", type=int, default=300)
    ap.add_argument("--skip-cpu", action="store_true")
    args = ap.parse_args()
    _ensure_numba_cuda()
    from vesph.cuda import check_device

    check_device()
    throughput(args.dx_bench, args.steps)
    if not args.skip_cpu:
        compare(args.dx_compare, args.compare_steps)


if __name__ == "__main__":
    main()
