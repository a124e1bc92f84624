"""LLVM's "loop not vectorized" remarks kept off the terminal while numba compiles.

With the vector width forced (``vesph.FORCED_VECTOR_WIDTH``, an AVX2 CPU without AVX-512) LLVM
treats every loop as one whose vectorisation was asked for, and prints a remark to the process's
standard error (file descriptor 2, from C++: Python cannot catch it) for each loop it keeps
scalar: about 420 lines on the first run of a case ("remark: <unknown>:0:0: loop not vectorized:
..."), none of them a fault. llvmlite has no diagnostic handler to turn them off, so while numba
compiles (its "numba:compile" event) descriptor 2 goes to a temporary file, and what numba or
LLVM wrote there comes back to standard error without those lines once the outermost compilation
ends. A cached function is loaded, not compiled, so a warm run is untouched.
"""

import os
import sys
import tempfile

from numba.core import event

DROPPED = "loop not vectorized"
"""The text of the remarks that are dropped; every other line is passed on."""


class QuietRemarks(event.Listener):
    """A numba event listener: descriptor 2 into a temporary file from the start of the
    outermost compilation to its end (nested compilations share it), then passed on less the
    lines that hold :data:`DROPPED`. ``dropped``: how many lines were dropped so far."""

    def __init__(self):
        self.depth = 0
        self.dropped = 0
        self._saved = None
        self._file = None

    def on_start(self, ev):
        self.depth += 1
        if self.depth > 1:
            return
        sys.stderr.flush()
        self._file = tempfile.TemporaryFile()
        self._saved = os.dup(2)
        os.dup2(self._file.fileno(), 2)

    def on_end(self, ev):
        self.depth -= 1
        if self.depth > 0:
            return
        sys.stderr.flush()
        os.dup2(self._saved, 2)
        os.close(self._saved)
        self._file.seek(0)
        lines = self._file.read().decode(errors="replace").splitlines(keepends=True)
        self._file.close()
        kept = [line for line in lines if DROPPED not in line]
        self.dropped += len(lines) - len(kept)
        if kept:
            sys.stderr.write("".join(kept))
            sys.stderr.flush()


LISTENER = QuietRemarks()


def install() -> None:
    """Listen to numba's compilations (``vesph`` calls it once, at import, where the width is
    forced)."""
    event.register("numba:compile", LISTENER)
