"""Is numerics.device = "cuda" usable here? One-line answers naming the fix.

Checked before any run folder is written (``vesph run``, ``vesph resume``): numba-cuda installed,
an NVIDIA driver with a GPU behind it (or numba's simulator, NUMBA_ENABLE_CUDASIM=1), and the
CUDA compiler libraries NVVM and NVRTC. The CUDA backend itself is :mod:`vesph.backends.cuda`.
"""

import os

from .case import CaseError

try:
    from numba import cuda
except ImportError:            # numba-cuda not installed: check_device says so
    cuda = None


class DeviceError(CaseError):
    """numerics.device = "cuda" cannot run here; ``str(e)`` is a one-line, user-facing message.

    A :class:`vesph.case.CaseError`, so that every caller that reports a bad case (``vesph run``,
    ``vesph resume``) reports this one the same way: one line, exit code 2, no traceback."""


GPU_INSTALL = 'pip install "vesph[gpu]" (in a source checkout: pip install -e ".[gpu]")'
CPU_FALLBACK = 'or run on the CPU with --device cpu (numerics.device = "cpu")'


def check_device() -> None:
    """Raise :class:`DeviceError` (one line, naming the fix) unless a CUDA GPU (or the simulator) is usable.

    Checked in the order a user fixes them: numba-cuda installed; the NVIDIA driver (libcuda)
    found and a GPU behind it; the CUDA compiler libraries numba-cuda needs (NVVM, NVRTC), which
    the [gpu] extra installs as wheels.
    """
    if cuda is None:
        raise DeviceError('numerics.device = "cuda" needs numba-cuda, which is not installed: '
                          f"{GPU_INSTALL}, {CPU_FALLBACK}")
    if simulator():
        return
    problem = _driver_problem()
    if problem is not None:
        raise DeviceError(f'numerics.device = "cuda": no CUDA GPU here, {problem}; '
                          f"{CPU_FALLBACK}, or set NUMBA_ENABLE_CUDASIM=1 for numba's (very "
                          "slow) CUDA simulator")
    problem = _toolkit_problem()
    if problem is not None:
        raise DeviceError(f'numerics.device = "cuda": {problem}: {GPU_INSTALL} installs them, '
                          f"{CPU_FALLBACK}")


def _one_line(text) -> str:
    return " ".join(str(text).split())


def _driver_problem() -> str | None:
    """None if the CUDA driver initialises with at least one GPU, else what is wrong (one line)."""
    try:
        from numba.cuda.cudadrv.driver import driver

        if driver.is_available and len(cuda.gpus) > 0:
            return None
        err = _one_line(getattr(driver, "initialization_error", "") or "")
    except Exception as exc:  # noqa: BLE001 - any driver problem means: no usable GPU
        err = _one_line(exc)
    if "cannot be found" in err or "libcuda" in err:
        return "the NVIDIA driver (libcuda) was not found: install it (nvidia-smi lists the GPU)"
    return f"the CUDA driver reports: {err or 'no device'}"


def _toolkit_problem() -> str | None:
    """None if numba-cuda finds NVVM and NVRTC, else which is missing (one line)."""
    missing = []
    try:
        from numba.cuda.cudadrv import nvvm

        if not nvvm.is_available():
            missing.append("NVVM")
    except Exception:  # noqa: BLE001
        missing.append("NVVM")
    try:
        from numba.cuda.cudadrv import nvrtc

        nvrtc._get_nvrtc_version()
    except AttributeError:
        pass          # another numba-cuda layout: let the first compile report it
    except Exception:  # noqa: BLE001
        missing.append("NVRTC")
    if not missing:
        return None
    return f"the CUDA compiler libraries {' and '.join(missing)} were not found"


def simulator() -> bool:
    """True when numba's CUDA simulator is on (NUMBA_ENABLE_CUDASIM=1)."""
    return os.environ.get("NUMBA_ENABLE_CUDASIM", "0") not in ("", "0")


