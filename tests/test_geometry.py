"""Tests of vesph.geometry: the particle counts of the paper (its section 3.1) and the layout."""

import numpy as np
import pytest

from vesph.case import load_case
from vesph.geometry import FLUID, WALL_ON, WALL_OUT, build_layout, count_particles


def _case(dx: str, *more):
    # the paper's lattice (the vesph scheme packs the drop in shells: tests/test_isotropy_remedies.py)
    return load_case("drop-oldroyd-b", [f"numerics.dx={dx}", "numerics.packing=lattice", *more])


def test_counts_dx_2_5e4_exact():
    # the paper's main resolution: every number exactly (no lattice point lies on the sphere)
    c = count_particles(_case("2.5e-4"))
    assert c == {"fluid": 267761, "wall-on": 58081, "wall-out": 174243, "total": 500085}


@pytest.mark.parametrize("dx, total, wall_on, wall_out", [
    ("4e-4", 156459, 22801, 68403),
    ("2e-4", 885697, 90601, 271803),
])
def test_counts_other_resolutions(dx, total, wall_on, wall_out):
    c = count_particles(_case(dx))
    # the wall is a plain square lattice (151^2 resp. 301^2, times 3 layers): exact
    assert c["wall-on"] == wall_on
    assert c["wall-out"] == wall_out
    # at these spacings lattice points fall exactly on the sphere and rounding decides about a
    # dozen of them (docs/numerics.md, "The case"): +-20
    assert abs(c["total"] - total) <= 20
    assert c["total"] == c["fluid"] + c["wall-on"] + c["wall-out"]


def test_counts_follow_the_case():
    # counts respond to the case (not hard-wired): a narrower wall and 2 layers at dx = 1e-3
    c = count_particles(_case("1e-3", "wall.half_width=0.02", "wall.layers=2"))
    assert c["wall-on"] == 41 * 41
    assert c["wall-out"] == 2 * 41 * 41


@pytest.fixture(scope="module")
def layout_case():
    return _case("1e-3")


@pytest.fixture(scope="module")
def layout(layout_case):
    return build_layout(layout_case)


def test_layout_counts_match_count_particles(layout, layout_case):
    c = count_particles(layout_case)
    assert (layout.n_fluid, layout.n_wall_on, layout.n_wall_out) == (
        c["fluid"], c["wall-on"], c["wall-out"])
    assert layout.n_total == c["total"] == layout.x.shape[0] == layout.kind.shape[0]
    assert layout.x.shape == (c["total"], 3)
    assert layout.link.shape == (layout.n_wall_out,)
    # stored fluid first, then wall-on, then wall-out
    k = layout.kind
    assert (k[: layout.n_fluid] == FLUID).all()
    assert (k[layout.wall_on_slice] == WALL_ON).all()
    assert (k[layout.wall_out_slice] == WALL_OUT).all()


def test_layout_fluid_is_the_clipped_lattice(layout, layout_case):
    dx = layout_case.numerics.dx
    centre = np.array(layout_case.drop.center)
    R = layout_case.drop.diameter / 2
    xf = layout.x[: layout.n_fluid]
    d = np.linalg.norm(xf - centre, axis=1)
    # inside the sphere; points on it count as inside (relative rounding 1e-12 of R)
    assert d.max() <= R * (1 + 1e-12)
    # on the lattice centre + dx (i, j, k): offsets are integers up to rounding (1e-9 of dx)
    ijk = (xf - centre) / dx
    np.testing.assert_allclose(ijk, np.round(ijk), rtol=0, atol=1e-9)
    # no duplicates, and every lattice point inside the sphere is there (count by brute force)
    assert np.unique(np.round(ijk).astype(int), axis=0).shape[0] == layout.n_fluid
    n = int(R / dx)
    g = np.arange(-n, n + 1)
    I, J, K = np.meshgrid(g, g, g, indexing="ij")
    inside = (I * I + J * J + K * K) * dx * dx <= R * R * (1 + 1e-12)
    assert int(inside.sum()) == layout.n_fluid
    # the drop is above the wall
    assert xf[:, 2].min() > 0.0


def test_layout_wall(layout, layout_case):
    dx = layout_case.numerics.dx
    half = layout_case.wall.half_width
    layers = layout_case.wall.layers
    x_on = layout.x[layout.wall_on_slice]
    x_out = layout.x[layout.wall_out_slice]
    # wall-on: the square lattice on z = 0 covering |x|, |y| <= half_width
    assert (x_on[:, 2] == 0.0).all()
    assert np.abs(x_on[:, :2]).max() <= half * (1 + 1e-12)
    assert np.abs(x_on[:, :2]).max() >= half - dx * (1 + 1e-9)   # covers the wall to its edge
    assert np.unique(np.round(x_on[:, :2] / dx).astype(int), axis=0).shape[0] == layout.n_wall_on
    # each wall-out particle links to a wall-on particle and sits directly below it
    assert layout.n_wall_out == layers * layout.n_wall_on
    lo, hi = layout.wall_on_slice.start, layout.wall_on_slice.stop
    assert ((layout.link >= lo) & (layout.link < hi)).all()
    below = layout.x[layout.link]
    assert (x_out[:, :2] == below[:, :2]).all()        # same x, y exactly: a copy, no arithmetic
    depth = (below[:, 2] - x_out[:, 2]) / dx           # k = 1 .. layers
    # z = -k dx up to rounding of k * dx (1e-9 of dx)
    np.testing.assert_allclose(depth, np.round(depth), rtol=0, atol=1e-9)
    k = np.round(depth).astype(int)
    assert k.min() == 1 and k.max() == layers
    # every wall-on particle has exactly one wall-out particle per layer
    pairs = np.unique(np.stack([layout.link, k], axis=1), axis=0)
    assert pairs.shape[0] == layout.n_wall_out
    assert (np.bincount(layout.link - lo, minlength=layout.n_wall_on) == layers).all()
