"""CUDA backend: one GPU thread per particle, calling the same physics of :mod:`vesph.physics`.

The passes mirror :mod:`vesph.cpu` one for one (same options, same physics calls, same order of
the sync points, see :meth:`vesph.simulation.Simulation.compute_rates`); only three things are
this module's own:

* the loops: ``cuda.grid(1)`` kernels instead of ``prange``;
* the neighbour search: a cell list (cells of side 2h over the fixed domain of the blow-up check,
  a counting sort with atomics and a prefix sum) rebuilt on the device at every rate evaluation,
  each pass looping over the 27 cells around a particle, with no Verlet list and no host transfer;
* the memory: every array lives on the device between outputs; :meth:`CudaBackend.download`
  copies back only the arrays asked for (diagnostics need x, v, rho of the fluid).

The physics functions are ``numba.extending.register_jitable`` functions; numba-cuda (>= 0.20)
types and compiles them as CUDA device functions when a kernel calls them, so there is one source.
Within a cell the order of the particles depends on the atomics, so sums over neighbours differ
from the CPU's by round-off only.

Precision (numerics.precision, float32 by default here): the device arrays and every float scalar
argument are of the Simulation's ``dtype``, and the constants and accumulators of the kernels
(and of the physics functions) are ``like(h, ...)``, so that a float32 run has no float64
arithmetic on the GPU (`python tests/cuda_ptx_check.py float32` counts the .f64 instructions).

Run without a GPU under numba's simulator: ``NUMBA_ENABLE_CUDASIM=1`` (set before numba.cuda is
first imported); see tests/test_cuda_sim.py.
"""

import math
import os

import numpy as np

from .case import CaseError
from .cpu import CORRECTION_DET_MIN
from .physics import (artificial_stress, artificial_stress_factor, artificial_viscosity_pair,
                      continuity_pair, corrected_gradient, density_diffusion_pair, eos_pressure,
                      kernel_dwdr, kernel_gradient, kernel_w, like, mirror_gradient,
                      momentum_pair, no_slip_velocity, pair_stress, ptt_stress_rate, separation,
                      separation_to, shepard_weight, total_stress, velocity_gradient_pair,
                      wall_shepard_pressure)

try:
    from numba import cuda
except ImportError:            # numba-cuda not installed: check_device says so
    cuda = None

FLUID = 0                       # geometry.FLUID (kind codes are int8 on the device)
THREADS = 128                   # threads per block of the particle kernels
SCAN_BLOCK = 256                # threads per block of the prefix sum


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


def _blocks(n, threads=THREADS):
    return max(1, (n + threads - 1) // threads)


if cuda is not None:
    # ----------------------------------------------------------------------------------------
    # Neighbour search: cell list of side 2h over a fixed box, rebuilt every rate evaluation
    # ----------------------------------------------------------------------------------------

    @cuda.jit
    def _bin_particles(n, x, lo0, lo1, lo2, inv_cell, d0, d1, d2, cell_of, cell_count):
        """cell_of[i] = cell of particle i (clamped into the box); cell_count[c] += 1 (atomics)."""
        i = cuda.grid(1)
        if i < n:
            cx = min(max(int(math.floor((x[i, 0] - lo0) * inv_cell)), 0), d0 - 1)
            cy = min(max(int(math.floor((x[i, 1] - lo1) * inv_cell)), 0), d1 - 1)
            cz = min(max(int(math.floor((x[i, 2] - lo2) * inv_cell)), 0), d2 - 1)
            c = (cx * d1 + cy) * d2 + cz
            cell_of[i] = c
            cuda.atomic.add(cell_count, c, 1)

    @cuda.jit
    def _block_scan(a, n, out, block_sums):
        """Inclusive prefix sum of a[0:n] within blocks of SCAN_BLOCK (Hillis-Steele); block totals."""
        tmp = cuda.shared.array(SCAN_BLOCK, dtype=np.int32)
        tid = cuda.threadIdx.x
        i = cuda.blockIdx.x * SCAN_BLOCK + tid
        tmp[tid] = a[i] if i < n else 0
        cuda.syncthreads()
        off = 1
        while off < SCAN_BLOCK:
            t = 0
            if tid >= off:
                t = tmp[tid - off]
            cuda.syncthreads()
            tmp[tid] += t
            cuda.syncthreads()
            off *= 2
        if i < n:
            out[i] = tmp[tid]
        if tid == SCAN_BLOCK - 1:
            block_sums[cuda.blockIdx.x] = tmp[tid]

    @cuda.jit
    def _add_block_offsets(out, n, scanned_sums):
        i = cuda.grid(1)
        if i < n:
            b = i // SCAN_BLOCK
            if b > 0:
                out[i] += scanned_sums[b - 1]

    @cuda.jit
    def _zero(a, n):
        i = cuda.grid(1)
        if i < n:
            a[i] = 0

    @cuda.jit
    def _scatter(n, cell_of, cell_start, cursor, order):
        """order[cell_start[c] + k] = the k-th particle (in atomic order) of cell c."""
        i = cuda.grid(1)
        if i < n:
            c = cell_of[i]
            order[cell_start[c] + cuda.atomic.add(cursor, c, 1)] = i

    # ----------------------------------------------------------------------------------------
    # The passes of vesph.cpu
    # ----------------------------------------------------------------------------------------

    @cuda.jit
    def fluid_pressure(n_fluid, rho, rho0, c, clip_negative, p):
        """cpu.fluid_pressure."""
        i = cuda.grid(1)
        if i < n_fluid:
            p[i] = eos_pressure(rho[i], rho0, c)
            z = like(rho0, 0.0)
            if clip_negative and p[i] < z:
                p[i] = z

    @cuda.jit
    def gradient_pass(n_fluid, n_rows, cell_start, order, cell_of, d0, d1, d2, kind, x, period,
                      v, rho, p, tau, mass, h, c, delta, wall_gradient, wall_compression, rho0,
                      rho_wall_static, correct, L, drho):
        """cpu.gradient_pass: L and d rho/dt of fluid rows; Shepard p, tau (and L) of wall-on rows."""
        i = cuda.grid(1)
        if i >= n_rows:
            return
        z = like(h, 0.0)
        h2 = like(h, 2.0) * h
        l0 = l1 = l2 = l3 = l4 = l5 = l6 = l7 = l8 = z
        m0 = m1 = m2 = m3 = m4 = m5 = m6 = m7 = m8 = z
        d = z
        wsum = z
        ps = z
        rho_sum = rho_wall_static[i]
        t0 = t1 = t2 = t3 = t4 = t5 = z
        fluid_row = i < n_fluid
        ci = cell_of[i]
        cz = ci % d2
        cy = (ci // d2) % d1
        cx = ci // (d1 * d2)
        for ax in range(max(cx - 1, 0), min(cx + 2, d0)):
            for ay in range(max(cy - 1, 0), min(cy + 2, d1)):
                for az in range(max(cz - 1, 0), min(cz + 2, d2)):
                    cc = (ax * d1 + ay) * d2 + az
                    for k in range(cell_start[cc], cell_start[cc + 1]):
                        j = order[k]
                        if j == i:
                            continue
                        if not fluid_row and kind[j] != FLUID:
                            continue    # wall-on rows: fluid neighbours only
                        dx, dy, dz, r = separation(x, i, j, period)
                        if r >= h2:
                            continue
                        if fluid_row:
                            gx, gy, gz = kernel_gradient(dx, dy, dz, r, h)
                            vx = v[i, 0] - v[j, 0]
                            vy = v[i, 1] - v[j, 1]
                            vz = v[i, 2] - v[j, 2]
                            d += continuity_pair(mass, vx, vy, vz, gx, gy, gz)
                            if delta > z and j < n_fluid:
                                d += density_diffusion_pair(delta, h, c, rho[i], rho[j],
                                                            mass / rho[j], r, kernel_dwdr(r, h))
                            t = velocity_gradient_pair(mass / rho[j], -vx, -vy, -vz, gx, gy, gz)
                            l0 += t[0]; l1 += t[1]; l2 += t[2]
                            l3 += t[3]; l4 += t[4]; l5 += t[5]
                            l6 += t[6]; l7 += t[7]; l8 += t[8]
                            if correct:
                                t = velocity_gradient_pair(mass / rho[j], -dx, -dy, -dz, gx, gy, gz)
                                m0 += t[0]; m1 += t[1]; m2 += t[2]
                                m3 += t[3]; m4 += t[4]; m5 += t[5]
                                m6 += t[6]; m7 += t[7]; m8 += t[8]
                        else:
                            wk = kernel_w(r, h)
                            w = shepard_weight(mass, rho[j], wk)
                            rho_sum += mass * wk
                            wsum += w
                            ps += w * p[j]
                            t0 += w * tau[j, 0]; t1 += w * tau[j, 1]; t2 += w * tau[j, 2]
                            t3 += w * tau[j, 3]; t4 += w * tau[j, 4]; t5 += w * tau[j, 5]
                            if wall_gradient:
                                gx, gy, gz = kernel_gradient(dx, dy, dz, r, h)
                                t = velocity_gradient_pair(mass / rho[j], v[j, 0], v[j, 1],
                                                           v[j, 2], gx, gy, gz)
                                l0 += t[0]; l1 += t[1]; l2 += t[2]
                                l3 += t[3]; l4 += t[4]; l5 += t[5]
                                l6 += t[6]; l7 += t[7]; l8 += t[8]
                                if correct:
                                    t = velocity_gradient_pair(mass / rho[j], -dx, -dy, -dz,
                                                               gx, gy, gz)
                                    m0 += t[0]; m1 += t[1]; m2 += t[2]
                                    m3 += t[3]; m4 += t[4]; m5 += t[5]
                                    m6 += t[6]; m7 += t[7]; m8 += t[8]
        if fluid_row:
            drho[i] = d
        else:
            if wsum > z:
                inv = like(h, 1.0) / wsum
                p[i] = wall_shepard_pressure(ps, inv, rho_sum, rho0, c, wall_compression)
                tau[i, 0] = t0 * inv; tau[i, 1] = t1 * inv; tau[i, 2] = t2 * inv
                tau[i, 3] = t3 * inv; tau[i, 4] = t4 * inv; tau[i, 5] = t5 * inv
            else:
                p[i] = z
                for a in range(6):
                    tau[i, a] = z
        if correct:
            l0, l1, l2, l3, l4, l5, l6, l7, l8 = corrected_gradient(
                l0, l1, l2, l3, l4, l5, l6, l7, l8, m0, m1, m2, m3, m4, m5, m6, m7, m8,
                like(h, CORRECTION_DET_MIN))
        L[i, 0] = l0; L[i, 1] = l1; L[i, 2] = l2
        L[i, 3] = l3; L[i, 4] = l4; L[i, 5] = l5
        L[i, 6] = l6; L[i, 7] = l7; L[i, 8] = l8

    @cuda.jit
    def fang_wall_pass(n_wall, first_wall, points, lo0, lo1, lo2, inv_cell, cell_start, order,
                       cell_of, d0, d1, d2, kind, x, period, v, rho, p, tau, mass, h, c, rho0,
                       rho_mirror_static, compression, wall_gradient, correct, L):
        """cpu.fang_wall_pass: wall particle first_wall + k takes the Shepard p, tau and the
        no-slip velocity (and optionally the image of L) at its mirror point points[k]."""
        k = cuda.grid(1)
        if k >= n_wall:
            return
        i = first_wall + k
        z = like(h, 0.0)
        h2 = like(h, 2.0) * h
        px = points[k, 0]
        py = points[k, 1]
        pz = points[k, 2]
        # the point's cell, clamped as _bin_particles clamps particles
        cx = min(max(int(math.floor((px - lo0) * inv_cell)), 0), d0 - 1)
        cy = min(max(int(math.floor((py - lo1) * inv_cell)), 0), d1 - 1)
        cz = min(max(int(math.floor((pz - lo2) * inv_cell)), 0), d2 - 1)
        wsum = z
        ps = z
        rho_sum = rho_mirror_static[k]
        t0 = t1 = t2 = t3 = t4 = t5 = z
        u0 = u1 = u2 = z
        for ax in range(max(cx - 1, 0), min(cx + 2, d0)):
            for ay in range(max(cy - 1, 0), min(cy + 2, d1)):
                for az in range(max(cz - 1, 0), min(cz + 2, d2)):
                    cc = (ax * d1 + ay) * d2 + az
                    for q in range(cell_start[cc], cell_start[cc + 1]):
                        j = order[q]
                        if kind[j] != FLUID:
                            continue
                        r = separation_to(points, k, x, j, period)[3]
                        if r >= h2:
                            continue
                        wk = kernel_w(r, h)
                        w = shepard_weight(mass, rho[j], wk)
                        rho_sum += mass * wk
                        wsum += w
                        ps += w * p[j]
                        t0 += w * tau[j, 0]; t1 += w * tau[j, 1]; t2 += w * tau[j, 2]
                        t3 += w * tau[j, 3]; t4 += w * tau[j, 4]; t5 += w * tau[j, 5]
                        u0 += w * v[j, 0]; u1 += w * v[j, 1]; u2 += w * v[j, 2]
        l0 = l1 = l2 = l3 = l4 = l5 = l6 = l7 = l8 = z
        if wsum > z:
            inv = like(h, 1.0) / wsum
            p[i] = wall_shepard_pressure(ps, inv, rho_sum, rho0, c, compression)
            tau[i, 0] = t0 * inv; tau[i, 1] = t1 * inv; tau[i, 2] = t2 * inv
            tau[i, 3] = t3 * inv; tau[i, 4] = t4 * inv; tau[i, 5] = t5 * inv
            u0 *= inv; u1 *= inv; u2 *= inv
            vw = no_slip_velocity(u0, u1, u2)
            v[i, 0] = vw[0]; v[i, 1] = vw[1]; v[i, 2] = vw[2]
            if wall_gradient:
                m0 = m1 = m2 = m3 = m4 = m5 = m6 = m7 = m8 = z
                for ax in range(max(cx - 1, 0), min(cx + 2, d0)):
                    for ay in range(max(cy - 1, 0), min(cy + 2, d1)):
                        for az in range(max(cz - 1, 0), min(cz + 2, d2)):
                            cc = (ax * d1 + ay) * d2 + az
                            for q in range(cell_start[cc], cell_start[cc + 1]):
                                j = order[q]
                                if kind[j] != FLUID:
                                    continue
                                dx, dy, dz, r = separation_to(points, k, x, j, period)
                                if r >= h2 or r == z:
                                    continue
                                gx, gy, gz = kernel_gradient(dx, dy, dz, r, h)
                                vol = mass / rho[j]
                                t = velocity_gradient_pair(vol, v[j, 0] - u0, v[j, 1] - u1,
                                                           v[j, 2] - u2, gx, gy, gz)
                                l0 += t[0]; l1 += t[1]; l2 += t[2]
                                l3 += t[3]; l4 += t[4]; l5 += t[5]
                                l6 += t[6]; l7 += t[7]; l8 += t[8]
                                if correct:
                                    t = velocity_gradient_pair(vol, -dx, -dy, -dz, gx, gy, gz)
                                    m0 += t[0]; m1 += t[1]; m2 += t[2]
                                    m3 += t[3]; m4 += t[4]; m5 += t[5]
                                    m6 += t[6]; m7 += t[7]; m8 += t[8]
                if correct:
                    l0, l1, l2, l3, l4, l5, l6, l7, l8 = corrected_gradient(
                        l0, l1, l2, l3, l4, l5, l6, l7, l8, m0, m1, m2, m3, m4, m5, m6, m7, m8,
                        like(h, CORRECTION_DET_MIN))
                l0, l1, l2, l3, l4, l5, l6, l7, l8 = mirror_gradient(l0, l1, l2, l3, l4, l5, l6,
                                                                     l7, l8)
        else:
            p[i] = z
            for a in range(6):
                tau[i, a] = z
            for a in range(3):
                v[i, a] = z
        L[i, 0] = l0; L[i, 1] = l1; L[i, 2] = l2
        L[i, 3] = l3; L[i, 4] = l4; L[i, 5] = l5
        L[i, 6] = l6; L[i, 7] = l7; L[i, 8] = l8

    @cuda.jit
    def copy_wall_out(n_out, first_out, link, p, tau, L):
        """cpu.copy_wall_out."""
        k = cuda.grid(1)
        if k < n_out:
            i = first_out + k
            j = link[k]
            p[i] = p[j]
            for a in range(6):
                tau[i, a] = tau[j, a]
            for a in range(9):
                L[i, a] = L[j, a]

    @cuda.jit
    def stress_pass(n, p, tau, L, rho, eta_s, b, b_shear, s, R, has_tension):
        """cpu.stress_pass."""
        i = cuda.grid(1)
        if i < n:
            sg = total_stress(p[i], tau[i, 0], tau[i, 1], tau[i, 2], tau[i, 3], tau[i, 4],
                              tau[i, 5], eta_s, L[i, 0], L[i, 1], L[i, 2], L[i, 3], L[i, 4],
                              L[i, 5], L[i, 6], L[i, 7], L[i, 8])
            ra = artificial_stress(sg[0], sg[1], sg[2], sg[3], sg[4], sg[5], rho[i], b, b_shear)
            z = like(eta_s, 0.0)
            inv_rho2 = like(eta_s, 1.0) / (rho[i] * rho[i])
            s[i, 0] = sg[0] * inv_rho2; s[i, 1] = sg[1] * inv_rho2; s[i, 2] = sg[2] * inv_rho2
            s[i, 3] = sg[3] * inv_rho2; s[i, 4] = sg[4] * inv_rho2; s[i, 5] = sg[5] * inv_rho2
            R[i, 0] = ra[0]; R[i, 1] = ra[1]; R[i, 2] = ra[2]
            R[i, 3] = ra[3]; R[i, 4] = ra[4]; R[i, 5] = ra[5]
            has_tension[i] = (ra[0] != z or ra[1] != z or ra[2] != z or ra[3] != z
                              or ra[4] != z or ra[5] != z)

    @cuda.jit
    def momentum_pass(n_fluid, cell_start, order, cell_of, d0, d1, d2, x, period, v, rho, p, tau,
                      L, s, R, has_tension, mass, h, w_dx, n_exp, use_art, wall_tension, alpha, c,
                      g0, g1, g2, polymer, eta_p, lambda1, epsilon, dv, dtau):
        """cpu.momentum_pass: dv/dt (eq. 15) and d tau/dt (eq. 12) of fluid rows."""
        i = cuda.grid(1)
        if i >= n_fluid:
            return
        z = like(h, 0.0)
        h2 = like(h, 2.0) * h
        ax_ = g0
        ay_ = g1
        az_ = g2
        ci = cell_of[i]
        cz = ci % d2
        cy = (ci // d2) % d1
        cx = ci // (d1 * d2)
        for qx in range(max(cx - 1, 0), min(cx + 2, d0)):
            for qy in range(max(cy - 1, 0), min(cy + 2, d1)):
                for qz in range(max(cz - 1, 0), min(cz + 2, d2)):
                    cc = (qx * d1 + qy) * d2 + qz
                    for k in range(cell_start[cc], cell_start[cc + 1]):
                        j = order[k]
                        if j == i:
                            continue
                        dx, dy, dz, r = separation(x, i, j, period)
                        if r >= h2:
                            continue
                        gx, gy, gz = kernel_gradient(dx, dy, dz, r, h)
                        fn = z
                        if use_art and (has_tension[i] or has_tension[j]):
                            fn = artificial_stress_factor(kernel_w(r, h), w_dx, n_exp)
                        dp = z
                        if not wall_tension and j >= n_fluid:
                            dp = (min(p[i], z) / (rho[i] * rho[i])
                                  + min(p[j], z) / (rho[j] * rho[j]))
                        if alpha > z:
                            dp -= artificial_viscosity_pair(alpha, h, c, rho[i], rho[j],
                                                            v[i, 0] - v[j, 0], v[i, 1] - v[j, 1],
                                                            v[i, 2] - v[j, 2], dx, dy, dz)
                        a = momentum_pair(mass,
                                          pair_stress(s[i, 0], s[j, 0], R[i, 0], R[j, 0], fn) + dp,
                                          pair_stress(s[i, 1], s[j, 1], R[i, 1], R[j, 1], fn) + dp,
                                          pair_stress(s[i, 2], s[j, 2], R[i, 2], R[j, 2], fn) + dp,
                                          pair_stress(s[i, 3], s[j, 3], R[i, 3], R[j, 3], fn),
                                          pair_stress(s[i, 4], s[j, 4], R[i, 4], R[j, 4], fn),
                                          pair_stress(s[i, 5], s[j, 5], R[i, 5], R[j, 5], fn),
                                          gx, gy, gz)
                        ax_ += a[0]
                        ay_ += a[1]
                        az_ += a[2]
        dv[i, 0] = ax_
        dv[i, 1] = ay_
        dv[i, 2] = az_
        if polymer:
            t = ptt_stress_rate(tau[i, 0], tau[i, 1], tau[i, 2], tau[i, 3], tau[i, 4], tau[i, 5],
                                L[i, 0], L[i, 1], L[i, 2], L[i, 3], L[i, 4], L[i, 5], L[i, 6],
                                L[i, 7], L[i, 8], eta_p, lambda1, epsilon)
            dtau[i, 0] = t[0]; dtau[i, 1] = t[1]; dtau[i, 2] = t[2]
            dtau[i, 3] = t[3]; dtau[i, 4] = t[4]; dtau[i, 5] = t[5]

    @cuda.jit
    def kernel_sums(n_fluid, cell_start, order, cell_of, d0, d1, d2, x, period, rho, mass, h,
                    mass_sum, volume_sum):
        """cpu.kernel_sums: sum_j m W_ij and sum_j (m / rho_j) W_ij over i and all its neighbours."""
        i = cuda.grid(1)
        if i >= n_fluid:
            return
        w0 = kernel_w(like(h, 0.0), h)
        num = mass * w0
        den = shepard_weight(mass, rho[i], w0)
        ci = cell_of[i]
        cz = ci % d2
        cy = (ci // d2) % d1
        cx = ci // (d1 * d2)
        for qx in range(max(cx - 1, 0), min(cx + 2, d0)):
            for qy in range(max(cy - 1, 0), min(cy + 2, d1)):
                for qz in range(max(cz - 1, 0), min(cz + 2, d2)):
                    cc = (qx * d1 + qy) * d2 + qz
                    for k in range(cell_start[cc], cell_start[cc + 1]):
                        j = order[k]
                        if j == i:
                            continue
                        w = kernel_w(separation(x, i, j, period)[3], h)
                        num += mass * w
                        den += shepard_weight(mass, rho[j], w)
        mass_sum[i] = num
        volume_sum[i] = den

    @cuda.jit
    def set_density(n_fluid, rho, num, den, scale, use_den):
        """rho = scale * num (summation density) or num / den (Shepard filter) for the fluid."""
        i = cuda.grid(1)
        if i < n_fluid:
            if use_den:
                rho[i] = num[i] / den[i]
            else:
                rho[i] = num[i] * scale

    @cuda.jit
    def kick(n_fluid, half_dt, v, dv, rho, drho, kick_rho, tau, dtau, polymer):
        """cpu.kick."""
        i = cuda.grid(1)
        if i < n_fluid:
            for a in range(3):
                v[i, a] += half_dt * dv[i, a]
            if kick_rho:
                rho[i] += half_dt * drho[i]
            if polymer:
                for a in range(6):
                    tau[i, a] += half_dt * dtau[i, a]

    @cuda.jit
    def drift(n_fluid, dt, x, v):
        """cpu.drift."""
        i = cuda.grid(1)
        if i < n_fluid:
            for a in range(3):
                x[i, a] += dt * v[i, a]


# --------------------------------------------------------------------------------------------
# The backend object used by vesph.simulation.Simulation
# --------------------------------------------------------------------------------------------

STATE = ("x", "v", "rho", "p", "tau", "L", "s", "R", "has_tension", "dv", "drho", "dtau")


class CudaBackend:
    """Device copies of a :class:`vesph.simulation.Simulation`'s arrays and its passes on the GPU.

    Built from a Simulation whose host arrays hold the initial state (and rho_wall_static, computed
    on the host); after that the device arrays are the state, and ``download`` refreshes the host
    arrays named. ``timings`` (s per phase) is filled when ``profile`` is true (it synchronises
    after each phase, for the benchmark only).
    """

    def __init__(self, sim, profile=False):
        check_device()
        self.sim = sim
        self.profile = profile
        self.timings = {}
        n = sim.case.numerics
        self.d = {name: cuda.to_device(getattr(sim, name)) for name in STATE}
        self.kind = cuda.to_device(sim.kind)
        self.link = cuda.to_device(sim.layout.link)
        self.rho_wall_static = cuda.to_device(sim.rho_wall_static)
        self.period = cuda.to_device(sim.period)      # all 0: periodic cases run on the CPU only
        if sim.fang:
            self.mirror = cuda.to_device(sim.mirror)
            self.rho_mirror_static = cuda.to_device(sim.rho_mirror_static)
        self.mass_sum = cuda.device_array(max(sim.n_fluid, 1), dtype=sim.dtype)
        self.volume_sum = cuda.device_array(max(sim.n_fluid, 1), dtype=sim.dtype)
        # the cell grid: side 2h over the box of the blow-up check (particles outside are clamped
        # into the edge cells, which keeps every pair within 2h in adjacent cells)
        c = sim.case
        cell = 2.0 * sim.h
        lim = c.wall.half_width + 4.0 * sim.h + cell
        bottom = -(c.wall.layers + 1) * n.dx - cell
        top = c.drop.center[2] + 2.0 * c.drop.diameter + cell
        self.lo = (sim.typed(-lim), sim.typed(-lim), sim.typed(bottom))
        self.inv_cell = sim.typed(1.0 / cell)
        self.dims = (int((2 * lim) / cell) + 1, int((2 * lim) / cell) + 1,
                     int((top - bottom) / cell) + 1)
        self.n_cells = self.dims[0] * self.dims[1] * self.dims[2]
        N = sim.x.shape[0]
        self.N = N
        self.cell_of = cuda.device_array(N, dtype=np.int32)
        self.cell_count = cuda.device_array(self.n_cells, dtype=np.int32)
        self.cursor = cuda.device_array(self.n_cells, dtype=np.int32)
        # cell_start[0] = 0 once; the prefix sum writes cell_start[1:]
        self.cell_start = cuda.to_device(np.zeros(self.n_cells + 1, dtype=np.int32))
        self.order = cuda.device_array(N, dtype=np.int32)
        # scratch of the prefix sum, one level per SCAN_BLOCK-fold reduction
        self._scan_levels = []
        m = self.n_cells
        while True:
            nb_ = _blocks(m, SCAN_BLOCK)
            self._scan_levels.append((m, cuda.device_array(nb_, dtype=np.int32),
                                      cuda.device_array(nb_, dtype=np.int32)))
            if nb_ == 1:
                break
            m = nb_

    # ------------------------------------------------------------------------------------
    def _time(self, name, t0):
        if self.profile:
            import time
            cuda.synchronize()
            t1 = time.perf_counter()
            self.timings[name] = self.timings.get(name, 0.0) + t1 - t0
            return t1
        return t0

    def _scan(self, a, n, out, level=0):
        """Inclusive prefix sum of the int32 device array a[0:n] into out[0:n], on the device."""
        m, sums, sums_scanned = self._scan_levels[level]
        nb_ = _blocks(n, SCAN_BLOCK)
        _block_scan[nb_, SCAN_BLOCK](a, n, out, sums)
        if nb_ > 1:
            self._scan(sums, nb_, sums_scanned, level + 1)
            _add_block_offsets[_blocks(n), THREADS](out, n, sums_scanned)

    def build_cells(self):
        """Cell list of all particles on the device: cell_start (n_cells + 1), order (N)."""
        N = self.N
        nc = self.n_cells
        _zero[_blocks(nc), THREADS](self.cell_count, nc)
        _zero[_blocks(nc), THREADS](self.cursor, nc)
        _bin_particles[_blocks(N), THREADS](N, self.d["x"], self.lo[0], self.lo[1], self.lo[2],
                                            self.inv_cell, self.dims[0], self.dims[1],
                                            self.dims[2], self.cell_of, self.cell_count)
        self._scan(self.cell_count, self.n_cells, self.cell_start[1:])
        _scatter[_blocks(N), THREADS](N, self.cell_of, self.cell_start, self.cursor, self.order)
        self.sim.n_neighbour_builds += 1

    def _cells(self):
        return (self.cell_start, self.order, self.cell_of, self.dims[0], self.dims[1],
                self.dims[2])

    def _kernel_sums(self):
        sim = self.sim
        nf = sim.n_fluid
        kernel_sums[_blocks(nf), THREADS](nf, *self._cells(), self.d["x"], self.period, self.d["rho"],
                                          sim.typed(sim.mass), sim.typed(sim.h), self.mass_sum,
                                          self.volume_sum)

    def compute_rates(self):
        """The passes of Simulation.compute_rates, on the device."""
        import time
        sim = self.sim
        c = sim.case
        n = c.numerics
        d = self.d
        nf, nr, N = sim.n_fluid, sim.n_rows, self.N
        t = sim.typed
        t0 = time.perf_counter()
        self.build_cells()
        t0 = self._time("neighbours", t0)
        if n.density == "summation":
            self._kernel_sums()
            set_density[_blocks(nf), THREADS](nf, d["rho"], self.mass_sum, self.volume_sum,
                                              t(sim.summation_scale), False)
        fluid_pressure[_blocks(nf), THREADS](nf, d["rho"], t(c.fluid.rho0), t(n.sound_speed),
                                             n.negative_pressure == "clip", d["p"])
        if sim.fang:
            nw = N - nf
            fang_wall_pass[_blocks(nw), THREADS](
                nw, nf, self.mirror, self.lo[0], self.lo[1], self.lo[2], self.inv_cell,
                *self._cells(), self.kind, d["x"], self.period, d["v"], d["rho"], d["p"], d["tau"], t(sim.mass),
                t(sim.h), t(n.sound_speed), t(c.fluid.rho0), self.rho_mirror_static,
                n.wall_pressure == "shepard-compression", n.wall_viscous == "wall-gradient",
                n.gradient_correction, d["L"])
            nr = sim._list_rows          # no wall-on rows: the fang2006 wall is done
        gradient_pass[_blocks(nr), THREADS](
            nf, nr, *self._cells(), self.kind, d["x"], self.period, d["v"], d["rho"], d["p"], d["tau"],
            t(sim.mass), t(sim.h), t(n.sound_speed), t(n.density_diffusion),
            n.wall_viscous == "wall-gradient", n.wall_pressure == "shepard-compression",
            t(c.fluid.rho0), self.rho_wall_static, n.gradient_correction, d["L"], d["drho"])
        t0 = self._time("gradient", t0)
        n_out = 0 if sim.fang else self.link.shape[0]
        if n_out:
            copy_wall_out[_blocks(n_out), THREADS](n_out, nr, self.link, d["p"], d["tau"], d["L"])
        stress_pass[_blocks(N), THREADS](N, d["p"], d["tau"], d["L"], d["rho"],
                                         t(sim.eta_solvent), t(n.artificial_stress_b),
                                         t(sim.b_shear), d["s"],
                                         d["R"], d["has_tension"])
        t0 = self._time("stress", t0)
        g = sim.gravity
        momentum_pass[_blocks(nf), THREADS](
            nf, *self._cells(), d["x"], self.period, d["v"], d["rho"], d["p"], d["tau"], d["L"], d["s"],
            d["R"], d["has_tension"], t(sim.mass), t(sim.h), t(sim.w_dx), t(sim.n_exp),
            n.artificial_stress_b > 0.0, n.wall_tension, t(n.artificial_viscosity),
            t(n.sound_speed), t(g[0]), t(g[1]), t(g[2]), sim.polymer, t(c.fluid.eta_p),
            t(c.fluid.lambda1), t(c.fluid.epsilon), d["dv"], d["dtau"])
        self._time("momentum", t0)

    def step(self):
        """Kick-drift-kick of Simulation.step, on the device (step_count and t stay the caller's)."""
        import time
        sim = self.sim
        d = self.d
        nf = sim.n_fluid
        dt = sim.typed(sim.dt)
        half_dt = sim.typed(0.5 * sim.dt)
        continuity = sim.case.numerics.density == "continuity"
        bl = _blocks(nf)
        t0 = time.perf_counter()
        kick[bl, THREADS](nf, half_dt, d["v"], d["dv"], d["rho"], d["drho"], continuity,
                          d["tau"], d["dtau"], sim.polymer)
        drift[bl, THREADS](nf, dt, d["x"], d["v"])
        self._time("kick_drift", t0)
        self.compute_rates()
        t0 = time.perf_counter()
        kick[bl, THREADS](nf, half_dt, d["v"], d["dv"], d["rho"], d["drho"], continuity,
                          d["tau"], d["dtau"], sim.polymer)
        self._time("kick_drift", t0)

    def density_filter(self):
        """Shepard filter of the fluid density (numerics.density_filter_every)."""
        nf = self.sim.n_fluid
        self._kernel_sums()     # x has not moved since compute_rates built the cells
        set_density[_blocks(nf), THREADS](nf, self.d["rho"], self.mass_sum, self.volume_sum,
                                          self.sim.typed(1.0), True)

    def upload(self, names=STATE):
        """Copy the named host arrays of the Simulation onto the device (after editing them by hand)."""
        for name in names:
            self.d[name].copy_to_device(getattr(self.sim, name))

    def download(self, names=STATE):
        """Copy the named device arrays into the Simulation's host arrays (in place)."""
        for name in names:
            self.d[name].copy_to_host(getattr(self.sim, name))
