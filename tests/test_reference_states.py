"""Regression: 150 steps of six small cases against the states stored in
tests/data/reference_states.npz (written by ``python tests/reference_states.py write``).

The cases (tests/reference_states.py): the Oldroyd-B drop (the default scheme, with the consistent
wall), PTT with the fang2006 wall, PTT in float32, Newtonian with the paper's scheme, Oldroyd-B with
the paper's wall (all dx = 2 mm, touching the wall), and the periodic Oldroyd-B channel with the
consistent wall.

Tolerance: on the machine that wrote them the states are reproduced bit for bit (the neighbour
order, and so every sum, is fixed; the refactor of the passes into vesph.rows kept all six bit for
bit; the states were rewritten twice since, when the default scheme took the consistent wall and
when it took the drop's isotropy remedies: shells, principal axes, shifting; and when the
shell-packed drop's rows were put in cell order, a permutation: the old states, permuted, agree
with the new to 1.2e-14 of each field in float64 and 4e-6 in float32; and when the improved
wall took wall_tension = true, 24 December: the four cases on it moved by up to 3.4% of their
largest v, the fang2006 wall and the paper's scheme kept theirs to 6e-15). Another
compiler (numba/LLVM version) may contract or reorder floating-point operations differently, so
the test allows 1e-11 of each field's largest magnitude in float64 (round-off of 150 steps of
sums of ~100 terms amplified by the pressure's c^2: measured growth of a 1e-16 perturbation over
150 steps ~1e-13) and 1e-4 in float32 (the same in float32 ulps); p is judged on the larger of its
own largest magnitude and c^2 max rho, since eq. 8 passes rho's round-off on to it (the channel's
p is 1.2e-5 Pa beside rho ~ 1000 kg/m^3: on its own scale 1e-11 asks rho to 2e-16 of itself, its
round-off). A wrong term or option changes
the fields by 1e-3 or more.
"""

import numpy as np
import pytest

import reference_states as R

REF = np.load(R.FILE)


@pytest.mark.parametrize("name", R.names())
def test_state_after_150_steps_matches_the_stored_state(name):
    state = R.state_after(name)
    rtol = 1e-4 if "float32" in name else 1e-11
    for field in R.FIELDS:
        ref = REF[f"{name}/{field}"]
        got = state[field]
        assert got.shape == ref.shape and got.dtype == ref.dtype, field
        scale = max(float(np.abs(ref).max()), 1e-300)
        if field == "p":
            # p = c^2 (rho - rho0) (eq. 8) carries rho's round-off times c^2: where the flow
            # pressure is small (the channel's 1.2e-5 Pa against rho ~ 1000 kg/m^3), judge it on
            # the pressure of rho's scale, not on its own
            c = R.case_of(name).numerics.sound_speed
            scale = max(scale, c * c * float(np.abs(REF[f"{name}/rho"]).max()))
        err = float(np.abs(got.astype(np.float64) - ref).max()) / scale
        assert err <= rtol, f"{name} {field}: {err:.3g} of max |ref| (bitwise: {np.array_equal(got, ref)})"
