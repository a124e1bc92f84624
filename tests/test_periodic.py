"""Periodic boundaries: the nearest image in the pair vector, wrapped cells, the periodic layouts."""

import numpy as np
import pytest

from vesph.backends import cpu
from vesph.case import CaseError, case_from_dict
from vesph.geometry import FLUID, WALL_ON, WALL_OUT, build_layout, count_particles
from vesph.neighbours import build_neighbour_list
from vesph.physics import kernel_w, minimum_image, separation
from vesph.simulation import lattice_density

DX = 1.0e-3
H = 1.5 * DX
RADIUS = 2.2 * H       # the search radius 2h + skin: 3.3 dx, no lattice distance on it


def _lattice(n, shift=0.5):
    """A cubic lattice of n^3 points x = dx (i + shift) in the box [0, n dx)^3."""
    g = DX * (np.arange(n) + shift)
    X, Y, Z = np.meshgrid(g, g, g, indexing="ij")
    return np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)


def _lists(x, period):
    n = x.shape[0]
    kind = np.full(n, FLUID, np.int8)
    return build_neighbour_list(x, kind, n, n, RADIUS, RADIUS, np.zeros(3), np.asarray(period))


def test_minimum_image():
    assert minimum_image(0.9, 1.0) == pytest.approx(-0.1)
    assert minimum_image(-0.7, 1.0) == pytest.approx(0.3)
    assert minimum_image(0.2, 1.0) == 0.2
    assert minimum_image(0.9, 0.0) == 0.9              # not periodic: unchanged
    x = np.array([[0.05, 0.0, 0.0], [0.95, 0.0, 0.0]])
    dx, dy, dz, r = separation(x, 0, 1, np.array([1.0, 0.0, 0.0]))
    assert dx == pytest.approx(0.1) and r == pytest.approx(0.1)
    assert separation(x, 0, 1, np.zeros(3))[0] == pytest.approx(-0.9)


def test_particle_at_a_face_sees_its_images():
    n = 8
    L = n * DX
    x = _lattice(n)
    i = int(np.argmin(np.abs(x - [0.5 * DX, 3.5 * DX, 3.5 * DX]).sum(axis=1)))   # at the x = 0 face
    start, nbr = _lists(x, (L, 0.0, 0.0))
    mine = set(nbr[start[i]:start[i + 1]].tolist())
    across = {j for j in mine if x[j, 0] > 0.5 * L}
    # the lattice points across the face (x offsets -1, -2, -3 dx) within 3.3 dx
    assert len(across) == sum(1 for j in range(x.shape[0]) if x[j, 0] > 0.5 * L
                              and np.linalg.norm(x[j] - x[i] - [L, 0, 0]) < RADIUS)
    assert len(across) > 10
    start0, nbr0 = _lists(x, (0.0, 0.0, 0.0))
    assert not any(x[j, 0] > 0.5 * L for j in nbr0[start0[i]:start0[i + 1]])


@pytest.mark.parametrize("n", [7, 9])
def test_uniform_periodic_lattice_is_the_same_everywhere(n):
    """A lattice periodic in x, y, z: every particle has the full neighbour count and kernel sum."""
    L = n * DX
    x = _lattice(n)
    period = np.array([L, L, L])
    start, nbr = _lists(x, period)
    counts = np.diff(start)
    offsets = np.arange(-3, 4)
    full = sum(1 for a in offsets for b in offsets for c in offsets
               if 0 < (a * a + b * b + c * c) * DX * DX < RADIUS * RADIUS)
    assert counts.min() == counts.max() == full
    nf = x.shape[0]
    rho = np.full(nf, 1000.0)
    mass_sum, vol_sum = np.zeros(nf), np.zeros(nf)
    from vesph.params import Kernel, Neighbours

    cpu.kernel_sums_pass(nf, Neighbours(start, nbr), x, period, rho,
                         Kernel(H, 1000.0 * DX ** 3, 1.0, 1.0, 1.0), mass_sum, vol_sum)
    assert np.ptp(mass_sum) < 1e-12 * mass_sum.mean()
    assert mass_sum.mean() == pytest.approx(lattice_density(1000.0, DX, H), rel=1e-12)
    # the lists are symmetric: j lists i whenever i lists j
    pairs = {(i, int(j)) for i in range(nf) for j in nbr[start[i]:start[i + 1]]}
    assert all((j, i) in pairs for i, j in pairs)


def test_wrap_and_displacement():
    period = np.array([2.0, 0.0, 0.0])
    origin = np.array([-1.0, 0.0, 0.0])
    x = np.array([[1.25, 5.0, 0.0], [-1.5, -5.0, 0.0], [0.5, 0.0, 0.0]])
    from vesph.params import Geometry, State

    cpu.drift_pass(3, 0.0, State(x, np.zeros((3, 3)), np.zeros(3), np.zeros(3), np.zeros((3, 6)),
                                 np.zeros((3, 9)), np.zeros((3, 6)), np.zeros((3, 6)),
                                 np.zeros(3, np.bool_)),
                   Geometry(period, origin, np.zeros(3)), True)      # dt = 0: the wrap alone
    assert x[:, 0] == pytest.approx([-0.75, 0.5, 0.5])
    assert x[:, 1].tolist() == [5.0, -5.0, 0.0]                # y is not periodic
    ref = np.array([[0.99 + 0.0 * 0, 5.0, 0.0], [0.5, -5.0, 0.0], [0.5, 0.0, 0.0]])
    ref[0, 0] = -0.74 + 2.0     # the particle left at x = 1.26 and came back at -0.74
    x[0, 0] = -0.74
    assert cpu.max_displacement(3, x, ref, period) == pytest.approx(0.0, abs=1e-12)


def _channel(kind="channel", **domain):
    data = {"geometry": {"kind": kind, "depth": 10 * DX},
            "domain": {"periodic": [True, True, False], "length": [8 * DX, 8 * DX, 0.0], **domain},
            "fluid": {"model": "newtonian"},
            "numerics": {"dx": DX, "gravity": [1.0, 0.0, 0.0]}, "run": {"t_end": 0.01}}
    return case_from_dict(data)


def test_channel_layout():
    case = _channel()
    lay = build_layout(case)
    assert lay.n_fluid == 64 * 9 and lay.n_wall_on == 2 * 64 and lay.n_wall_out == 2 * 3 * 64
    assert count_particles(case)["total"] == lay.n_total
    xf = lay.x[:lay.n_fluid]
    assert xf[:, 2].min() == pytest.approx(DX) and xf[:, 2].max() == pytest.approx(9 * DX)
    on = lay.x[lay.wall_on_slice]
    assert sorted(set(np.round(on[:, 2] / DX).astype(int))) == [0, 10]
    out = lay.x[lay.wall_out_slice]
    linked = lay.x[lay.link]
    assert np.array_equal(out[:, :2], linked[:, :2])            # directly outside its wall-on
    d = out[:, 2] - linked[:, 2]
    bottom = linked[:, 2] < 5 * DX
    assert np.all(d[bottom] < 0) and np.all(d[~bottom] > 0)    # the top wall mirrored
    assert sorted(set(np.round(np.abs(d) / DX).astype(int))) == [1, 2, 3]
    assert np.all(lay.kind[lay.link] == WALL_ON) and np.all(lay.kind[lay.wall_out_slice] == WALL_OUT)
    layer = build_layout(_channel("layer"))
    assert layer.n_fluid == 64 * 10 and layer.n_wall_on == 64 and layer.n_wall_out == 3 * 64


@pytest.mark.parametrize("change, words", [
    ({"domain": {"length": [8.5 * DX, 8 * DX, 0.0]}}, "whole number"),
    ({"domain": {"length": [6 * DX, 8 * DX, 0.0]}}, "one periodic image"),
    ({"domain": {"periodic": [True, False, False]}}, "needs periodic = [true, true, false]"),
    ({"domain": {"periodic": [True, 1, False]}}, "list of 3 booleans"),
    ({"geometry": {"depth": 10.5 * DX}}, "whole number"),
])
def test_bad_periodic_cases(change, words):
    data = {"geometry": {"kind": "channel", "depth": 10 * DX},
            "domain": {"periodic": [True, True, False], "length": [8 * DX, 8 * DX, 0.0]},
            "fluid": {"model": "newtonian"}, "numerics": {"dx": DX}, "run": {"t_end": 0.01}}
    for section, values in change.items():
        data[section].update(values)
    with pytest.raises(CaseError, match=words.replace("[", r"\[").replace("]", r"\]")):
        case_from_dict(data)


def test_drop_refuses_periodic():
    with pytest.raises(CaseError, match="geometry.kind = 'drop' needs periodic"):
        case_from_dict({"domain": {"periodic": [True, True, False], "length": [0.1, 0.1, 0.0]}})


def test_fang_wall_is_refused_for_periodic_geometries():
    from vesph.case import CaseError

    data = {"geometry": {"kind": "channel", "depth": 10 * DX}, "wall": {"boundary": "fang2006"},
            "domain": {"periodic": [True, True, False], "length": [8 * DX, 8 * DX, 0.0]},
            "fluid": {"model": "newtonian"},
            "numerics": {"dx": DX, "gravity": [1.0, 0.0, 0.0]}, "run": {"t_end": 0.01}}
    with pytest.raises(CaseError) as err:
        case_from_dict(data)
    assert "[wall] boundary = 'fang2006'" in str(err.value) and "\n" not in str(err.value)
