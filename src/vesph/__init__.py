"""vesph: viscoelastic free-surface SPH (the 3D PTT drop impact of Xu, Peng & Deng 2015).

Python API::

    import vesph
    case = vesph.load_case("drop-oldroyd-b", ["numerics.dx=1e-3", "run.t_end=0.08"])
    result = vesph.run(case, "runs/my-drop")          # writes the run folder
    history = vesph.read_history(result.path)          # dict of numpy arrays, one per column

or step by step: ``sim = vesph.Simulation(case); sim.step(); sim.diagnostics()``.
"""

import functools
import os
from importlib.metadata import PackageNotFoundError, version

# numba's OpenMP threads sleep when idle instead of spinning (GNU OpenMP's default spins for a
# while after every parallel loop): on a machine whose cores are shared with other work, spinning
# threads take the cores from the threads that have work, and a step took 2-3x longer
# (docs/performance.md). Set before numba starts OpenMP; an OMP_WAIT_POLICY of the user's wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")


def _compiled_source_digest() -> str:
    """16 hex digits of a hash of every source file of the package that compiles with numba: the
    identity of the machine code (the numba cache folder below, the rate cache of `vesph bench`)."""
    import hashlib
    import re
    from pathlib import Path

    compiled = re.compile(rb"@(?:nb\.|numba\.)?njit|register_jitable|cuda\.jit|@pair_body")
    here = Path(__file__).parent
    digest = hashlib.sha1()
    for path in sorted(here.rglob("*.py")):
        text = path.read_bytes()
        if compiled.search(text):
            digest.update(path.relative_to(here).as_posix().encode())
            digest.update(text)
    return digest.hexdigest()[:16]


COMPILED_SOURCE_DIGEST = _compiled_source_digest()


@functools.lru_cache(maxsize=None)
def _host_cpu_features() -> tuple:
    """LLVM's features of this CPU, e.g. ("+avx2", "-avx512f", ...), read once."""
    import llvmlite.binding as llvm

    return tuple(llvm.get_host_cpu_features().flatten().split(","))


def _llvm_vectors_asked() -> bool:
    """Whether the user keeps LLVM's own vectorisation: a NUMBA_CPU_FEATURES of theirs, or
    VESPH_VECTOR_BITS=256 or =llvm."""
    return bool(os.environ.get("NUMBA_CPU_FEATURES")) or \
        os.environ.get("VESPH_VECTOR_BITS") in ("256", "llvm")


def _forced_vector_width() -> int:
    """The vector width (doubles) LLVM is made to vectorise loops with on a CPU with AVX2 and
    without AVX-512, 0 elsewhere (LLVM's own choice; :func:`_wide_vectors` applies it).

    LLVM's cost model for such CPUs (measured on an AMD EPYC, znver3) prices the pair loops'
    gathers too dear and keeps the gradient and shift loops scalar; forced to 4 doubles they take
    1.3x less time and a step of drop-ptt at dx = 5e-4 1.22x less (docs/performance.md, "Another
    CPU"). Only the cost model is overruled: a loop that cannot be vectorised stays scalar, and
    results change at round-off only (the order of a vector sum)."""
    if _llvm_vectors_asked():
        return 0
    features = _host_cpu_features()
    return 4 if "+avx2" in features and "+avx512f" not in features else 0


FORCED_VECTOR_WIDTH = _forced_vector_width()


def _source_keyed_cache_dir() -> None:
    """numba's cache of a compiled pass is checked against its own file only, not against the files
    of the row bodies it inlines (rows.py, physics.py): an edit of those alone would keep running
    the old machine code. So the cache lives in a folder named after a hash of every source file
    of the package that compiles with numba (unless NUMBA_CACHE_DIR is set): any change there compiles
    afresh, a change elsewhere (the command line, the output) does not."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    from pathlib import Path

    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    import numba

    # LLVM's options are not in numba's cache key: code compiled with a forced width has its own
    forced = f"-vf{FORCED_VECTOR_WIDTH}" if FORCED_VECTOR_WIDTH else ""
    numba.config.CACHE_DIR = str(base / "vesph" / f"numba-{COMPILED_SOURCE_DIGEST}{forced}")


_source_keyed_cache_dir()


WIDE_VECTORS_FEATURE = "-prefer-256-bit"   # LLVM's tuning feature that _wide_vectors turns off


def _wide_vectors() -> None:
    """Let LLVM vectorise numba's loops with 512-bit registers on a CPU that has AVX-512.

    LLVM's tuning for recent Intel CPUs prefers 256-bit vectors (its "prefer-256-bit" feature), so
    a vectorised pair loop gathers and computes 4 doubles per instruction although the CPU holds 8.
    Without that preference the vectorised gradient and shift passes take 1.3x less time at
    dx = 5e-4 and a step of drop-ptt 1.15x less (docs/performance.md, "512-bit vectors"); results
    change at round-off only (the order of a vector sum). Set before numba's CPU target starts
    (its first compilation in the process); a NUMBA_CPU_FEATURES of the user's wins, and
    VESPH_VECTOR_BITS=256 or =llvm keeps LLVM's default. The machine code's features are in the numba
    cache's key, so code compiled either way is never mixed. On an AVX2 CPU without AVX-512 it
    forces the vector width instead (:func:`_forced_vector_width`)."""
    if _llvm_vectors_asked():
        return
    if FORCED_VECTOR_WIDTH:
        import llvmlite.binding as llvm

        llvm.set_option("", f"-force-vector-width={FORCED_VECTOR_WIDTH}")
        from .llvm_remarks import install

        install()       # its remark on every loop kept scalar stays off the terminal
        return
    features = _host_cpu_features()
    if "+avx512f" in features:
        import numba

        numba.config.CPU_FEATURES = ",".join(features) + "," + WIDE_VECTORS_FEATURE


_wide_vectors()

from .case import Case, CaseError, case_to_toml, load_case, preset_names
from .checkpoint import CheckpointError
from .output import OutputError, read_history
from .runner import RunInterrupted, RunResult, StabilityWarning, resume, run
from .simulation import BlowUpError, Simulation

try:
    __version__ = version("vesph")
except PackageNotFoundError:  # pragma: no cover - running from a source tree without install
    __version__ = "0+unknown"

__all__ = ["Case", "CaseError", "case_to_toml", "load_case", "preset_names", "OutputError",
           "read_history", "RunResult", "StabilityWarning", "run", "BlowUpError", "Simulation",
           "__version__", "resume", "RunInterrupted", "CheckpointError"]
