"""The CPU's full-list pair loops vectorise (docs/performance.md, "The pair loops vectorised").

LLVM vectorises a neighbour loop only if its body is one straight sequence: a conditional
expression, a short-cut `and` / `or` or a branch on an option inside a pair body leaves a branch
there and the loop silently goes back to one pair at a time (2x slower, the same results). This
reads LLVM's IR of each pass, compiled as the backend compiles it (vesph.backends.cpu.PASS_OPTIONS,
one thread so that the loop is not moved into numba's gufunc), for vector arithmetic on floats.
A check of the code, not a timer.
"""

import re

import numba
import numpy as np
import pytest

from vesph import rows
from vesph.backends import cpu
from vesph.bench import bench_case
from vesph.simulation import Simulation

VECTOR = re.compile(r"<\d+ x double>")


def _avx512_host():
    from vesph import _host_cpu_features

    return "+avx512f" in _host_cpu_features()


# LLVM vectorises a loop of gathers only where its cost model for the host takes them: on an
# AVX-512 CPU (the machine of docs/performance.md) it does; for an AVX2 AMD EPYC (znver3) it keeps
# the gradient and shift loops scalar, and for skylake (AVX2) the shift loop (measured 23
# December), unless vesph forces the vector width (vesph.FORCED_VECTOR_WIDTH); the pair cache's
# loop vectorises on each
def _gathers_vectorise():
    """An AVX-512 CPU, or one whose vector width vesph forces."""
    import vesph

    return _avx512_host() or bool(vesph.FORCED_VECTOR_WIDTH)


gathers_vectorise = pytest.mark.skipif(
    not _gathers_vectorise(),
    reason="the gradient and shift loops vectorise on AVX-512 CPUs and where vesph forces the "
           "vector width; LLVM's cost model keeps their gathers scalar on this host")


@pytest.fixture(scope="module")
def sim():
    n = numba.get_num_threads()
    s = Simulation(bench_case("drop-ptt", 2e-3))
    s.step()
    yield s
    numba.set_num_threads(n)


def _ir_of(fn, *args):
    """LLVM IR of fn compiled like the backend's pass (one thread, no cache), after a call."""
    f = numba.njit(**{**cpu.PASS_OPTIONS, "cache": False, "parallel": False})(fn.py_func)
    f(*args)
    return "".join(f.inspect_llvm().values())


def _wide_vectors_asked():
    """True where vesph._wide_vectors lifted LLVM's preference for 256-bit vectors: an AVX-512 CPU
    and neither NUMBA_CPU_FEATURES nor VESPH_VECTOR_BITS=256 / =llvm in the environment."""
    from vesph import _llvm_vectors_asked

    return _avx512_host() and not _llvm_vectors_asked()


@gathers_vectorise
def test_gradient_loop_vectorises(sim):
    """The gradient loop vectorises, with 8 doubles per instruction on an AVX-512 CPU
    (vesph._wide_vectors; docs/performance.md, "512-bit vectors"; with LLVM's default tuning the
    IR holds only <4 x double>), which run.json's machine.numba_vectors then says."""
    from vesph.output import machine_info

    s, b = sim, sim.backend
    ir = _ir_of(cpu.gradient_pass, s.n_fluid, s.list_rows, b.nl, s.st, s.rt, s.geo, s.wl, s.ker,
                s.mat, s.opt)
    assert VECTOR.search(ir)
    if _wide_vectors_asked():
        assert "<8 x double>" in ir
        assert machine_info()["numba_vectors"] == "512-bit"


@gathers_vectorise
def test_shift_loop_vectorises(sim):
    s, b = sim, sim.backend
    field = s.tau if not s.shift_field.shape[0] else s.shift_field
    ir = _ir_of(cpu.shift_pass, s.n_fluid, b.nl, s.st, s.geo, s.ker, s.mat, s.opt, None, s.shift, field,
                s.dr, s.dphi, s.periodic)
    assert VECTOR.search(ir)


# a vector lane's load under a branch: LLVM's name for the block of such a load (scalarised,
# where the CPU's gathers are emulated, as on AVX2; AVX-512 has masked gathers instead)
PREDICATED_LOAD = re.compile(r"pred\.load\.if")


def _fluid_gradient_rows(n_fluid, nl, st, rt, geo, ker, mat, opt):
    """The gradient pass's fluid rows alone (its wall rows keep their branches: few have pairs)."""
    for i in range(n_fluid):
        rows.fluid_gradient_row(i, n_fluid, nl, st, rt, geo, ker, mat, opt)


@gathers_vectorise
def test_pair_loops_load_without_a_branch(sim):
    """The gradient's fluid rows and the shift load every listed neighbour's values unguarded: with
    an early exit for the Verlet skin's pairs, LLVM guarded each lane's loads by a branch, and the
    two passes took 1.9 and 1.8 times as long on an AVX2 CPU (docs/performance.md, "Today").
    That code's gradient pass (fluid and wall rows) held 592 such blocks and its shift pass 152
    (measured); a `continue` back in either loop brings them back."""
    s, b = sim, sim.backend
    field = s.tau if not s.shift_field.shape[0] else s.shift_field
    grad = _ir_of(numba.njit(_fluid_gradient_rows), s.n_fluid, b.nl, s.st, s.rt, s.geo, s.ker,
                  s.mat, s.opt)
    shift = _ir_of(cpu.shift_pass, s.n_fluid, b.nl, s.st, s.geo, s.ker, s.mat, s.opt, None,
                   s.shift, field, s.dr, s.dphi, s.periodic)
    assert VECTOR.search(grad) and VECTOR.search(shift)
    assert not PREDICATED_LOAD.search(grad)
    assert not PREDICATED_LOAD.search(shift)


def test_a_predicated_load_is_caught():
    """The check can fail: a gathering sum that skips some of its pairs has branch-guarded loads
    where the gathers are emulated (the early exit's loads), and none without the exit."""
    def skipping(a, b, idx):
        t = 0.0
        for k in range(idx.shape[0]):
            j = idx[k]
            if a[j] > 0.5:
                continue
            t += b[j] * 2.0
        return t

    a, idx = np.random.default_rng(1).random(101), np.arange(100)
    f = numba.njit(error_model="numpy", fastmath=cpu.VECTOR_MATH)(skipping)
    f(a, a, idx)
    ir = "".join(f.inspect_llvm().values())
    if not VECTOR.search(ir) or "llvm.masked.gather" in ir:
        pytest.skip("here the loop stays scalar or gathers with masks: no lane's load is guarded")
    assert PREDICATED_LOAD.search(ir)


def test_pair_cache_loop_vectorises(sim):
    s, b = sim, sim.backend
    assert s.half_momentum, "the CPU's default is the half-pair momentum pass"
    kgf, kfn = b._pair_cache()
    ir = _ir_of(cpu.pair_cache_pass, b.hl, s.x, s.period, s.ker, s.opt.use_art, kgf, kfn)
    assert VECTOR.search(ir)


def test_a_loop_that_cannot_vectorise_is_caught():
    """The check can fail: the same sum with an early exit per pair is not vectorised, and its
    IR has no vector arithmetic."""
    def straight(a, idx):
        t = 0.0
        for k in range(idx.shape[0]):
            t += a[idx[k]] * 2.0
        return t

    def early_exit(a, idx):
        t = 0.0
        for k in range(idx.shape[0]):
            v = a[idx[k]]
            if v > 0.999:
                break
            t += v * 2.0
        return t

    a, idx = np.random.default_rng(1).random(101), np.arange(100)
    ir = {}
    for fn in (straight, early_exit):
        f = numba.njit(error_model="numpy", fastmath=cpu.VECTOR_MATH)(fn)
        f(a, idx)
        ir[fn.__name__] = "".join(f.inspect_llvm().values())
    assert VECTOR.search(ir["straight"])
    assert not VECTOR.search(ir["early_exit"])

