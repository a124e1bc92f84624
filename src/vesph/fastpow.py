"""x^n for x > 0 in float64 with no call into libm, so that a loop of them vectorises (CPU only).

The CPU's libm ``pow`` is a call per element (numba has no vector math library here): the
artificial stress factor f_ij^n of eq. 13 was about 17 ns of a momentum pair's 38 ns
(docs/performance.md). :func:`pow_pos` computes exp(n log x) with a table-free log (x = 2^e m,
m in [sqrt(1/2), sqrt(2)), log m = 2 atanh((m - 1)/(m + 1)) to s^21) and exp (2^k e^r, |r| <= ln2 / 2,
Taylor to r^14), all selects and bit operations, which LLVM vectorises in a loop of a function compiled with
``error_model="numpy"`` (no division check: :func:`vesph.backends.cpu.stress_factor_row`). Relative error against ``x ** n``: below 1e-14 for
x in [e^-40, 2] and n = 1.8 (tests/test_half_pairs.py): round-off, like a reordered sum. A float32
x takes the plain ``x ** n``.
"""

import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic, overload, register_jitable

from .branchless import select


@intrinsic
def _bits(typingctx, x):
    """The int64 with the bits of the float64 x."""
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))
    return types.int64(types.float64), codegen


@intrinsic
def _from_bits(typingctx, b):
    """The float64 with the bits of the int64 b."""
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())
    return types.float64(types.int64), codegen


_LN2_HI = 6.93147180369123816490e-01     # ln 2 in two parts (fdlibm): k ln2_hi is exact
_LN2_LO = 1.90821492927058770002e-10
_SQRT2 = 1.4142135623730951
_INV_LN2 = 1.4426950408889634


@register_jitable
def _log64(x):
    """ln x for a normal float64 x > 0."""
    b = _bits(x)
    e = (b >> 52) - 1023
    m = _from_bits((b & 0x000FFFFFFFFFFFFF) | 0x3FF0000000000000)      # in [1, 2)
    big = m > _SQRT2
    m = select(big, m * 0.5, m)
    e = select(big, e + 1, e)
    s = (m - 1.0) / (m + 1.0)                                          # |s| < 0.172
    z = s * s
    p = 1.0 / 21.0
    p = p * z + 1.0 / 19.0
    p = p * z + 1.0 / 17.0
    p = p * z + 1.0 / 15.0
    p = p * z + 1.0 / 13.0
    p = p * z + 1.0 / 11.0
    p = p * z + 1.0 / 9.0
    p = p * z + 1.0 / 7.0
    p = p * z + 1.0 / 5.0
    p = p * z + 1.0 / 3.0
    fe = np.float64(e)
    return fe * _LN2_HI + (2.0 * s + (2.0 * s * z * p + fe * _LN2_LO))


@register_jitable
def _exp64(y):
    """e^y for -700 < y < 700."""
    k = np.floor(y * _INV_LN2 + 0.5)
    r = (y - k * _LN2_HI) - k * _LN2_LO
    p = 1.0 / 87178291200.0
    p = p * r + 1.0 / 6227020800.0
    p = p * r + 1.0 / 479001600.0
    p = p * r + 1.0 / 39916800.0
    p = p * r + 1.0 / 3628800.0
    p = p * r + 1.0 / 362880.0
    p = p * r + 1.0 / 40320.0
    p = p * r + 1.0 / 5040.0
    p = p * r + 1.0 / 720.0
    p = p * r + 1.0 / 120.0
    p = p * r + 1.0 / 24.0
    p = p * r + 1.0 / 6.0
    p = p * r + 0.5
    p = p * r + 1.0
    p = p * r + 1.0
    return p * _from_bits((np.int64(k) + 1023) << 52)


def pow_pos(x, n):
    """x^n for x > 0 (normal) and |n ln x| < 700; see the module docstring."""
    return x ** n


@overload(pow_pos, jit_options={"error_model": "numpy"})   # no division check: it vectorises
def _pow_pos_typed(x, n):
    if isinstance(x, types.Float) and x.bitwidth == 64:
        return lambda x, n: _exp64(n * _log64(x))
    return lambda x, n: x ** n


@overload(pow_pos, target="cuda")                     # the GPU's pow is an instruction sequence
def _pow_pos_cuda(x, n):
    return lambda x, n: x ** n
