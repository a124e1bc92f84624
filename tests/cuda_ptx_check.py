"""Helper of tests/test_cuda_sim.py: compile every vesph.cuda kernel to PTX for sm_90 (H100)
without a GPU, i.e. the real CUDA path (typing and lowering of the physics functions as device
functions), not the simulator. Needs NVVM and NVRTC (pip install "numba-cuda[cu12]"); exits 3
without them.

``python tests/cuda_ptx_check.py [float64|float32]`` (default float64) compiles with arrays and
float scalars of that type and prints, per kernel, the number of float64 instructions of the PTX
(lines with a ``.f64`` operand type); with float32 it must be 0 (numerics.precision = "float32"
computes in float32 throughout).

numba-cuda asks the current device for its compute capability when it compiles a device function
that a kernel calls; with no GPU a fake device answers (9, 0). Run in a process of its own.
"""
import sys

import numba.cuda.dispatcher as dispm
class _Dev:
    compute_capability = (9, 0)
dispm.get_current_device = lambda: _Dev()
import numpy as np
from numba import cuda, types as t
import vesph.cuda as vc
precision = sys.argv[1] if len(sys.argv) > 1 else "float64"
f8 = {"float64": t.float64, "float32": t.float32}[precision]   # the float type of the run
i4, i8, b1 = t.int32, t.int64, t.boolean
A1 = f8[::1]; A2 = f8[:, ::1]; I1 = t.int32[::1]; K1 = t.int8[::1]; L1 = t.int64[::1]; B1 = t.boolean[::1]
sigs = {
 "_bin_particles": (i8, A2, f8, f8, f8, f8, i8, i8, i8, I1, I1),
 "_block_scan": (I1, i8, I1, I1),
 "_add_block_offsets": (I1, i8, I1),
 "_zero": (I1, i8),
 "_scatter": (i8, I1, I1, I1, I1),
 "fluid_pressure": (i8, A1, f8, f8, b1, A1),
 "gradient_pass": (i8, i8, I1, I1, I1, i8, i8, i8, K1, A2, A1, A2, A1, A1, A2, f8, f8, f8, f8, b1, b1, f8, A1, b1, A2, A1),
 "copy_wall_out": (i8, i8, L1, A1, A2, A2),
 "fang_wall_pass": (i8, i8, A2, f8, f8, f8, f8, I1, I1, I1, i8, i8, i8, K1, A2, A1, A2, A1, A1, A2, f8, f8, f8, f8, A1, b1, b1, b1, A2),
 "stress_pass": (i8, A1, A2, A2, A1, f8, f8, f8, A2, A2, B1),
 "momentum_pass": (i8, I1, I1, I1, i8, i8, i8, A2, A1, A2, A1, A1, A2, A2, A2, A2, B1, f8, f8, f8, f8, b1, b1, f8, f8, f8, f8, f8, b1, f8, f8, f8, A2, A2),
 "kernel_sums": (i8, I1, I1, I1, i8, i8, i8, A2, A1, A1, f8, f8, A1, A1),
 "set_density": (i8, A1, A1, A1, f8, b1),
 "kick": (i8, f8, A2, A2, A1, A1, b1, A2, A2, b1),
 "drift": (i8, f8, A2, A2),
}
try:
    from numba.cuda.cudadrv.nvvm import NVVM
    NVVM()
except Exception as err:  # noqa: BLE001
    print(f"no NVVM: {err}")
    sys.exit(3)
for name, sig in sigs.items():
    k = getattr(vc, name)
    try:
        ptx, _ = cuda.compile_ptx(k.py_func, sig, cc=(9, 0))
    except Exception as err:  # noqa: BLE001
        # an incomplete CUDA toolkit (NVVM found, NVRTC or libdevice missing) is not a vesph error
        if type(err).__name__ in ("DynamicLibNotFoundError", "NvrtcSupportError") or "libnvrtc" in str(err):
            print(f"incomplete CUDA toolkit: {type(err).__name__}: {str(err).splitlines()[0]}")
            sys.exit(3)
        raise
    n_f64 = sum(1 for line in ptx.splitlines() if ".f64" in line and not line.lstrip().startswith("//"))
    print(f"{name}: {len(ptx)} chars of PTX, local/stack frames: {ptx.count('.local')}, "
          f"f64 instructions: {n_f64}")
