"""LLVM's "loop not vectorized" remarks stay off standard error (vesph.llvm_remarks), and
nothing else that a compilation writes there is lost.

Each check compiles a small function in a fresh process with an empty numba cache: a loop with
an early exit (LLVM keeps it scalar, so with the width forced it prints a remark) under
``parallel=True`` with nothing to parallelise (numba warns, on standard error, while it compiles).
"""

import os
import subprocess
import sys

import pytest

import vesph

SCRIPT = """
import numba, numpy as np
import vesph
from numba.core import event
from vesph.llvm_remarks import LISTENER
if {unhooked}:
    event.unregister("numba:compile", LISTENER)

@numba.njit(parallel=True)
def head_sum(a):
    s = 0.0
    for i in range(a.shape[0]):
        if a[i] > 3.0:
            break
        s += a[i]
    return s

assert head_sum(np.arange(10.0)) == 6.0
print(LISTENER.dropped)
"""

pytestmark = pytest.mark.skipif(not vesph.FORCED_VECTOR_WIDTH,
                                reason="LLVM prints these remarks only with the width forced")


def _compile(tmp_path, unhooked):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    env.pop("VESPH_VECTOR_BITS", None)
    script = tmp_path / "compile.py"        # a file: numba's warning quotes its source line
    script.parent.mkdir(parents=True)
    script.write_text(SCRIPT.format(unhooked=unhooked))
    return subprocess.run([sys.executable, str(script)], env=env,
                          capture_output=True, text=True, timeout=300, check=True)


def test_the_remarks_are_dropped_and_numbas_warning_is_kept(tmp_path):
    quiet = _compile(tmp_path / "quiet", unhooked=False)
    assert "loop not vectorized" not in quiet.stderr
    assert "parallel=True" in quiet.stderr            # numba's warning, written while compiling
    assert int(quiet.stdout.split()[-1]) >= 1


def test_without_the_listener_llvm_prints_the_remark(tmp_path):
    # the same compilation with the listener taken off: the remark is LLVM's, on descriptor 2
    loud = _compile(tmp_path / "loud", unhooked=True)
    assert "loop not vectorized" in loud.stderr
    assert int(loud.stdout.split()[-1]) == 0
