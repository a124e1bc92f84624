"""The particle shift's sums taken in the gradient pass (at the rates' positions), timed against the
two passes as vesph runs them: one thread, CPU time (time.process_time), the minimum of REPEATS.

    NUMBA_NUM_THREADS=1 python benchmarks/shift_fusion.py DX SETTLE_STEPS REPEATS   # e.g. 5e-4 10 7

drop-ptt (vesph.bench.bench_case) advanced SETTLE_STEPS steps. The variants, each checked against
rows.shifting_row's dr and dphi on the same state:

- "fused": one loop over the pairs with both bodies (19 + 33 sums a pair);
- "grad+6": the gradient row plus the 6 sums of the shift that it lacks (the shifting gradient
  and grad C; the surface test's sum V x (x) grad W is the gradient correction's M), then
  "taylor": the 7 Taylor corrections dr_i . grad phi_i with dr known, a loop of its own.

Only the sums are timed: using them would take the shift at the rates' positions (a change of the
scheme's order, docs/performance.md). Never gates CI.
"""
import sys
import time

import numba as nb
import numpy as np
from numba.extending import register_jitable

from vesph import rows, simulation
from vesph.backends import cpu
from vesph.backends.cpu import PASS_OPTIONS
from vesph.bench import bench_case
from vesph.physics import (continuity_pair, density_diffusion_pair, hydrostatic_density_step,
                           kernel_dwdr, kernel_gradient, kernel_w, like, pair_distance,
                           select, separation, shifting_weight, surface_shift, sym3_eigenvalues)


@register_jitable
def fused_row(i, n_fluid, nl, st, rt, geo, ker, mat, opt, shift, field, dr, dphi):
    z = like(ker.h, 0.0)
    start, nbr = nl
    x, v, rho, period, gravity, mass = st.x, st.v, st.rho, geo.period, geo.gravity, ker.mass
    own_wall, diffuse, hydrostatic = opt.wall_own_velocity, opt.delta > z, opt.diffusion_hydrostatic
    lsum = msum = rows._zero9(z)
    d = rx = ry = rz = z
    sums = (z, z, z, z, z, z, z, z, z, z, z, z)
    gtau = (z, z, z, z, z, z, z, z, z, z, z, z, z, z, z, z, z, z)
    polymer = like(z, opt.polymer)
    for k in range(start[i], start[i + 1]):
        j = nbr[k]
        dx, dy, dz, r = separation(x, i, j, period)
        # fluid_gradient_row's pair, written out (a call, even inlined, kept the loop scalar)
        dc, lt, mt, gx, gy, gz, _, _, _ = rows.gradient_pair(i, j, dx, dy, dz, r, v, rho, ker, opt)
        wall = j >= n_fluid
        d += select(own_wall & wall, continuity_pair(mass, v[i, 0], v[i, 1], v[i, 2], gx, gy, gz), dc)
        dh = hydrostatic_density_step(mat.rho0, mat.c, gravity, dx, dy, dz)
        dd = density_diffusion_pair(opt.delta, ker.h, mat.c, rho[i], rho[j],
                                    select(hydrostatic, dh, z), mass / rho[j], r,
                                    kernel_dwdr(r, ker.h))
        d += select(diffuse & (not wall), dd, z)
        lsum = rows.add9(lsum, lt)
        msum = rows.add9(msum, mt)
        vol = mass / rho[j]
        wx, wy, wz = vol * gx, vol * gy, vol * gz
        fw = shifting_weight(kernel_w(r, ker.h), ker.w_dx)
        sums = rows.add12(sums, rows.shifting_sums_pair(dx, dy, dz, wx, wy, wz, fw))
        c = like(z, shift.correct & (j < n_fluid))
        q = (rho[j] - rho[i]) * c
        rx += q * wx
        ry += q * wy
        rz += q * wz
        c = c * polymer
        gtau = rows.add18(gtau, rows.field_gradient_pair(field, i, j, c * wx, c * wy, c * wz))
    rt.drho[i] = d
    rows.store_shift(i, shift, sums, rx, ry, rz, gtau, dr, dphi)
    rows._store_gradient(i, lsum, msum, opt.correct, opt.det_min, st.L)


@register_jitable
def grad6_row(i, n_fluid, nl, st, rt, geo, ker, mat, opt, shift, dr):
    z = like(ker.h, 0.0)
    start, nbr = nl
    x, v, rho, period, gravity, mass = st.x, st.v, st.rho, geo.period, geo.gravity, ker.mass
    own_wall, diffuse, hydrostatic = opt.wall_own_velocity, opt.delta > z, opt.diffusion_hydrostatic
    lsum = msum = rows._zero9(z)
    d = s0 = s1 = s2 = s3 = s4 = s5 = z
    for k in range(start[i], start[i + 1]):
        j = nbr[k]
        dx, dy, dz, r = separation(x, i, j, period)
        # fluid_gradient_row's pair, written out (a call, even inlined, kept the loop scalar)
        dc, lt, mt, gx, gy, gz, _, _, _ = rows.gradient_pair(i, j, dx, dy, dz, r, v, rho, ker, opt)
        wall = j >= n_fluid
        d += select(own_wall & wall, continuity_pair(mass, v[i, 0], v[i, 1], v[i, 2], gx, gy, gz), dc)
        dh = hydrostatic_density_step(mat.rho0, mat.c, gravity, dx, dy, dz)
        dd = density_diffusion_pair(opt.delta, ker.h, mat.c, rho[i], rho[j],
                                    select(hydrostatic, dh, z), mass / rho[j], r,
                                    kernel_dwdr(r, ker.h))
        d += select(diffuse & (not wall), dd, z)
        lsum = rows.add9(lsum, lt)
        msum = rows.add9(msum, mt)
        vol = mass / rho[j]
        fw = shifting_weight(kernel_w(r, ker.h), ker.w_dx)
        s0 += fw * vol * gx
        s1 += fw * vol * gy
        s2 += fw * vol * gz
        s3 += vol * gx
        s4 += vol * gy
        s5 += vol * gz
    rt.drho[i] = d
    half = like(z, 0.5)
    lam = sym3_eigenvalues(msum[0], msum[4], msum[8], half * (msum[1] + msum[3]),
                           half * (msum[2] + msum[6]), half * (msum[5] + msum[7]))[0]
    u = surface_shift(-shift.D * s0, -shift.D * s1, -shift.D * s2, lam, s3, s4, s5, shift.dx)
    for a in range(3):
        dr[i, a] = u[a]
    rows._store_gradient(i, lsum, msum, opt.correct, opt.det_min, st.L)


@register_jitable
def taylor_row(i, n_fluid, nl, st, geo, ker, shift, field, dr, dphi):
    z = like(ker.h, 0.0)
    start, nbr = nl
    x, rho, period, h, mass = st.x, st.rho, geo.period, ker.h, ker.mass
    a0 = a1 = a2 = a3 = a4 = a5 = a6 = z
    for k in range(start[i], start[i + 1]):
        j = nbr[k]
        dx, dy, dz, r = separation(x, i, j, period)
        gx, gy, gz = kernel_gradient(dx, dy, dz, pair_distance(r, h), h)
        c = like(z, shift.correct & (j < n_fluid))
        w = c * (mass / rho[j]) * (dr[i, 0] * gx + dr[i, 1] * gy + dr[i, 2] * gz)
        a0 += (rho[j] - rho[i]) * w
        a1 += (field[j, 0] - field[i, 0]) * w
        a2 += (field[j, 1] - field[i, 1]) * w
        a3 += (field[j, 2] - field[i, 2]) * w
        a4 += (field[j, 3] - field[i, 3]) * w
        a5 += (field[j, 4] - field[i, 4]) * w
        a6 += (field[j, 5] - field[i, 5]) * w
    dphi[i, 0] = a0
    dphi[i, 1] = a1
    dphi[i, 2] = a2
    dphi[i, 3] = a3
    dphi[i, 4] = a4
    dphi[i, 5] = a5
    dphi[i, 6] = a6


@nb.njit(**PASS_OPTIONS)
def shift_sums_pass(n_fluid, nl, st, geo, ker, opt, shift, field, dr, dphi):
    for i in nb.prange(n_fluid):
        rows.shifting_row(i, n_fluid, nl, st, geo, ker, opt, None, shift, field, dr, dphi)


@nb.njit(**PASS_OPTIONS)
def fused_pass(n_fluid, nl, st, rt, geo, ker, mat, opt, shift, field, dr, dphi):
    for i in nb.prange(n_fluid):
        fused_row(i, n_fluid, nl, st, rt, geo, ker, mat, opt, shift, field, dr, dphi)


@nb.njit(**PASS_OPTIONS)
def grad6_pass(n_fluid, nl, st, rt, geo, ker, mat, opt, shift, dr):
    for i in nb.prange(n_fluid):
        grad6_row(i, n_fluid, nl, st, rt, geo, ker, mat, opt, shift, dr)


@nb.njit(**PASS_OPTIONS)
def taylor_pass(n_fluid, nl, st, geo, ker, shift, field, dr, dphi):
    for i in nb.prange(n_fluid):
        taylor_row(i, n_fluid, nl, st, geo, ker, shift, field, dr, dphi)


def main():
    dx, settle, reps = float(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
    s = simulation.Simulation(bench_case("drop-ptt", dx))
    for _ in range(settle):
        s.step()
    nl, nf = s.backend.nl, s.n_fluid
    st = s.st._replace(L=np.zeros_like(s.L))        # the passes below write L and d rho/dt
    rt = s.rt._replace(drho=np.zeros_like(s.drho))
    ref = np.zeros_like(s.dr), np.zeros_like(s.dphi)
    out = np.zeros_like(s.dr), np.zeros_like(s.dphi)
    args = (s.geo, s.ker, s.mat, s.opt, s.shift)
    variants = {
        "gradient (fluid rows)": lambda: cpu.gradient_pass(nf, nf, nl, st, rt, s.geo, s.wl, s.ker,
                                                           s.mat, s.opt),
        "shift sums": lambda: shift_sums_pass(nf, nl, st, s.geo, s.ker, s.opt, s.shift, s.tau, *ref),
        "fused": lambda: fused_pass(nf, nl, st, rt, *args, s.tau, *out),
        "grad+6": lambda: grad6_pass(nf, nl, st, rt, *args, out[0]),
        "taylor": lambda: taylor_pass(nf, nl, st, s.geo, s.ker, s.shift, s.tau, ref[0], out[1]),
    }
    for name, f in variants.items():        # compile, and check each against the shift's sums
        f()
        if name in ("fused", "grad+6", "taylor"):
            k = 1 if name == "taylor" else 0
            err = np.abs(out[k] - ref[k]).max() / np.abs(ref[k]).max()
            print(f"{name}: {'dphi' if k else 'dr'} within {err:.1e} of the shift pass's")
    times = {name: [] for name in variants}
    for _ in range(reps):
        for name, f in variants.items():
            t0 = time.process_time()
            f()
            times[name].append(time.process_time() - t0)
    print(f"dx {dx}: {nf} fluid, {nb.get_num_threads()} thread(s), CPU ms (minimum of {reps})")
    for name, t in times.items():
        print(f"  {name:<22} {min(t) * 1e3:8.2f}")


if __name__ == "__main__":
    main()
