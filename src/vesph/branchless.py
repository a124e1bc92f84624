"""``select(c, a, b)``: ``a if c else b`` as one LLVM ``select`` instruction on the CPU.

numba lowers a conditional expression to two branches joined by a phi; LLVM turns small ones
back into selects, but not reliably once several are inlined into one neighbour loop, and a
loop with a branch left in its body is not vectorised ("control flow cannot be substituted for a
select"). The pair bodies of :mod:`vesph.rows` use ``select`` where a value depends on a
condition, so that the CPU's pair loops vectorise across neighbours (docs/performance.md). Both
a and b are evaluated. On the GPU it is the conditional expression (a select there too).
"""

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
