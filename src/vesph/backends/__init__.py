"""The backends: loop drivers over the rows of :mod:`vesph.rows`, and where the arrays live.

``cpu`` (numba prange on the host arrays) and ``cuda`` (one GPU thread per row, the state on
the device). Each declares in ``SUPPORTS`` which options it runs; :func:`unsupported` is what
the case validation asks, so that no list of options per device is kept anywhere else.
"""

from . import cpu

CPU_SUPPORTS = cpu.SUPPORTS
# the CUDA backend's declaration lives in a module that imports numba.cuda lazily
CUDA_SUPPORTS = {"periodic": True, "fang2006": True, "wall_velocity=mirror": True,
                 "wall_polymer_stress=constitutive": True, "half_pairs": False}
SUPPORTS = {"cpu": CPU_SUPPORTS, "cuda": CUDA_SUPPORTS}


def make_backend(sim):
    """The backend object of ``sim.case.numerics.device`` for the Simulation ``sim``."""
    if sim.case.numerics.device == "cuda":
        from .cuda import CudaBackend

        return CudaBackend(sim)
    return cpu.CpuBackend(sim)
