"""``select(c, a, b)``: ``a if c else b`` as one LLVM ``select`` instruction on the CPU.

numba lowers a conditional expression to two branches joined by a phi; LLVM turns small ones
back into selects, but not reliably once several are inlined into one neighbour loop, and a
loop with a branch left in its body is not vectorised ("control flow cannot be substituted for a
select"). The pair bodies of :mod:`vesph.rows` use ``select`` where a value depends on a
condition, so that the CPU's pair loops vectorise across neighbours (docs/performance.md). Both
a and b are evaluated. On the GPU it is the conditional expression (a select there too).
"""

import math

import numpy as np
from numba import types
from numba.extending import intrinsic, overload


def select(c, a, b):
    """a if c else b (a, b of one numeric type; both evaluated)."""
    return a if c else b


@intrinsic
def _select(typingctx, c, a, b):
    if not isinstance(c, types.Boolean) or a != b:
        return None
    def codegen(context, builder, signature, args):
        return builder.select(args[0], args[1], args[2])
    return a(c, a, b), codegen


@overload(select, target="cpu")
def _select_cpu(c, a, b):
    if isinstance(c, types.Boolean) and a == b:
        return lambda c, a, b: _select(c, a, b)
    return lambda c, a, b: a if c else b          # mixed types: numba's unification


@overload(select, target="cuda")
def _select_cuda(c, a, b):
    return lambda c, a, b: a if c else b


def floor_of(x):
    """floor(x): a float of x's type on the CPU (llvm.floor, one instruction for a vector of
    lanes; math.floor gives an int, whose conversions there and back LLVM does a lane at a time),
    math.floor's int on the GPU. Wrap it in ``like(x, ...)`` for x's type on every target."""
    return math.floor(x)


@overload(floor_of, target="cpu")
def _floor_of_cpu(x):
    return lambda x: np.floor(x)


@overload(floor_of, target="cuda")
def _floor_of_cuda(x):
    return lambda x: math.floor(x)
