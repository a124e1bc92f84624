"""Tests of the clumping measure (vesph.clumping) on lattices with known answers."""

import numpy as np

from vesph.clumping import clump_fraction, clumped

DX = 1e-3


def _lattice(n=10):
    g = np.arange(n, dtype=np.float64)
    I, J, K = np.meshgrid(g, g, g, indexing="ij")
    return np.stack([I.ravel(), J.ravel(), K.ravel()], axis=1) * DX


def test_lattice_has_no_clumps():
    x = _lattice()
    assert clump_fraction(x, DX) == 0.0
    # a jitter of up to 0.1 dx per axis keeps nearest neighbours at least 0.8 dx apart
    rng = np.random.default_rng(1)
    assert clump_fraction(x + rng.uniform(-0.1, 0.1, x.shape) * DX, DX) == 0.0


def test_moved_particles_are_counted_exactly():
    x = _lattice()
    n = x.shape[0]
    # three particles moved next to a neighbour: 0.4 dx, 0.3 dx (diagonal) and 0.49 dx away
    x[11] = x[12] + [0.4 * DX, 0.0, 0.0]
    x[500] = x[501] + [0.0, 0.3 * DX / np.sqrt(2), 0.3 * DX / np.sqrt(2)]
    x[777] = x[778] - [0.0, 0.0, 0.49 * DX]
    # and one moved towards its own vacated site, 0.51 dx from its neighbour: not clumped
    x[300] = x[301] - [0.0, 0.0, 0.51 * DX]
    flags = clumped(x, DX)
    assert sorted(np.flatnonzero(flags).tolist()) == [11, 12, 500, 501, 777, 778]
    assert clump_fraction(x, DX) == 6 / n
    # two moved onto the same third particle: a clump of three
    x[900] = x[901] + [0.2 * DX, 0.0, 0.0]
    x[902] = x[901] - [0.2 * DX, 0.0, 0.0]
    assert clump_fraction(x, DX) == 9 / n
