"""Helper of tests/test_cuda_sim.py: compile every kernel of vesph.backends.cuda to PTX for sm_90
(H100) without a GPU, i.e. the real CUDA path (typing and lowering of the row bodies and physics
functions as device functions), not the simulator. Needs NVVM and NVRTC
(pip install "numba-cuda[cu12]"); exits 3 without them.

The kernel signatures are not written here: the check runs the CUDA backend's own call sites on
host arrays (the launches are recorded, not run) for cases that take every pass (the vesph and
paper schemes, summation density, the density filter, the fang2006 wall, the consistent wall, a
periodic channel, the advanced pressure), types the recorded arguments with ``numba.typeof`` and compiles each kernel
with them. Every kernel of the module must be reached.

``python tests/cuda_ptx_check.py [float64|float32]`` (default float64) prints, per kernel, the
number of float64 instructions of the PTX (lines with a ``.f64`` operand type); with float32 it
must be 0 (numerics.precision = "float32" computes in float32 throughout).

numba-cuda asks the current device for its compute capability when it compiles a device function
that a kernel calls; with no GPU a fake device answers (9, 0). Run in a process of its own.
"""
import sys

import numba.cuda.dispatcher as dispm


class _Dev:
    compute_capability = (9, 0)


dispm.get_current_device = lambda: _Dev()

import numba  # noqa: E402
import numpy as np  # noqa: E402
from numba import cuda  # noqa: E402

import vesph  # noqa: E402
import vesph.backends.cuda as vc  # noqa: E402
from vesph.case import case_from_dict  # noqa: E402

precision = sys.argv[1] if len(sys.argv) > 1 else "float64"


class HostArray(np.ndarray):
    """A host array standing in for a device array: the methods the backend calls on one."""

    def copy_to_host(self):
        return np.array(self)

    def copy_to_device(self, a):
        self[...] = a


def _host(a):
    return np.array(a).view(HostArray)


def _plain(a):
    """The recorded argument with every stand-in array a plain ndarray (tuples kept, named or not)."""
    if isinstance(a, np.ndarray):
        return np.asarray(a)
    if isinstance(a, tuple):
        items = [_plain(b) for b in a]
        return type(a)(*items) if hasattr(a, "_fields") else tuple(items)
    return a


recorded = {}


class Recorder:
    def __init__(self, name):
        self.name = name

    def __getitem__(self, launch):
        def call(*args):
            recorded.setdefault(self.name, tuple(_plain(a) for a in args))
        return call


kernels = [name for name in dir(vc) if isinstance(getattr(vc, name), cuda.dispatcher.CUDADispatcher)]
compiled = {name: getattr(vc, name) for name in kernels}
for name in kernels:
    setattr(vc, name, Recorder(name))
vc.check_device = lambda: None
vc.cuda = type("FakeCuda", (), {
    "to_device": staticmethod(_host),
    "device_array": staticmethod(lambda shape, dtype=np.float64: _host(np.zeros(shape, dtype))),
    "synchronize": staticmethod(lambda: None)})

tiny = ["numerics.dx=2.5e-3", "drop.diameter=0.0125", "drop.center=[0,0,0.00875]",
        "wall.half_width=0.00625", "wall.layers=2", f"numerics.precision={precision}",
        "numerics.device=cuda"]
cases = [
    vesph.load_case("drop-ptt", tiny + ["numerics.density_filter_every=1"]),
    vesph.load_case("drop-oldroyd-b", tiny + ["numerics.stress_formulation=log-conformation"]),
    vesph.load_case("drop-newtonian", tiny + ["numerics.scheme=paper", "numerics.density=summation",
                                              "numerics.negative_pressure=clip"]),
    vesph.load_case("drop-oldroyd-b", tiny + ["wall.boundary=fang2006"]),
    vesph.load_case("drop-ptt", tiny + ["fluid.surface_tension=50.0", "wall.contact_angle=60.0",
                                        "numerics.pressure_density=advanced"]),
    vesph.load_case("drop-ptt", tiny + ["numerics.wall_velocity=mirror",
                                        "numerics.wall_polymer_stress=constitutive"]),
    case_from_dict({"geometry": {"kind": "channel", "depth": 6e-4},
                    "domain": {"periodic": [True, True, False], "length": [8e-4, 8e-4, 0.0]},
                    "numerics": {"dx": 1e-4, "device": "cuda", "precision": precision,
                                 "wall_velocity": "mirror", "wall_polymer_stress": "constitutive",
                                 "dt": 1e-6},
                    "run": {"t_end": 1e-5, "output_every": 1e-5, "snapshot_every": 1e-5,
                            "checkpoint_every": 1e-5}}),
]
for case in cases:
    sim = vesph.Simulation(case)
    sim.step()
    sim.backend.neighbours(force=False)      # the displacement check of a later step
vc.cuda = cuda                               # the kernels' own global, for compiling
missing = sorted(set(kernels) - set(recorded))
if missing:
    print(f"kernels not reached by the check's cases: {missing}")
    sys.exit(1)

try:
    from numba.cuda.cudadrv.nvvm import NVVM
    NVVM()
except Exception as err:  # noqa: BLE001
    print(f"no NVVM: {err}")
    sys.exit(3)
for name in kernels:
    sig = tuple(numba.typeof(a) for a in recorded[name])
    try:
        ptx, _ = cuda.compile_ptx(compiled[name].py_func, sig, cc=(9, 0))
    except Exception as err:  # noqa: BLE001
        # an incomplete CUDA toolkit (NVVM found, NVRTC or libdevice missing) is not a vesph error
        if type(err).__name__ in ("DynamicLibNotFoundError", "NvrtcSupportError") or "libnvrtc" in str(err):
            print(f"incomplete CUDA toolkit: {type(err).__name__}: {str(err).splitlines()[0]}")
            sys.exit(3)
        raise
    n_f64 = sum(1 for line in ptx.splitlines() if ".f64" in line and not line.lstrip().startswith("//"))
    print(f"{name}: {len(ptx)} chars of PTX, local/stack frames: {ptx.count('.local')}, "
          f"f64 instructions: {n_f64}")
print(f"{len(kernels)} kernels")
