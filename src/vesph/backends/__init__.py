"""The backends: loop drivers over the rows of :mod:`vesph.rows`, and where the arrays live.

``cpu`` (numba prange on the host arrays) and ``cuda`` (one GPU thread per row, the state on
the device). ``SUPPORTS`` says which options each runs; the case validation asks it
(vesph.case._check_supported), so that no list of options per device is kept anywhere else.
"""

from . import cpu

# the CUDA backend's declaration stands here, not in backends/cuda.py, so that validating a case
# does not import numba.cuda; backends/cuda.py takes it from here
CUDA_SUPPORTS = {"periodic": True, "fang2006": True, "wall_velocity=mirror": True,
                 "wall_polymer_stress=constitutive": True, "half_pairs": False,
                 "shifting": True, "artificial_stress_frame=principal": True,
                 # the models after the paper's two (fluid.model): the same rows.polymer_stress_rate
                 **{f"model={m}": True for m in ("ptt-exponential", "giesekus", "fene-p",
                                                 "fene-cr")}}
SUPPORTS = {"cpu": cpu.SUPPORTS, "cuda": CUDA_SUPPORTS}


def make_backend(sim):
    """The backend object of ``sim.case.numerics.device`` for the Simulation ``sim``."""
    if sim.case.numerics.device == "cuda":
        from .cuda import CudaBackend

        return CudaBackend(sim)
    return cpu.CpuBackend(sim)
