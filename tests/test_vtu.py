"""Tests of vesph.vtu: the snapshots a run writes (pyevtk) read back with meshio."""

import numpy as np
import pytest

import vesph
from vesph.case import load_case
from vesph.output import OutputError
from vesph.vtu import nearest_snapshot, read_pvd, read_vtu

# the coarse drop of test_checkpoint (dx = 2 mm, 515 fluid particles) just above the wall, 30 steps
TINY = ["numerics.dx=2e-3", "drop.center=[0,0,0.0125]", "numerics.threads=1", "run.t_end=3e-4",
        "run.output_every=1e-4", "run.snapshot_every=1e-4"]


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    case = load_case("drop-ptt", TINY)
    return vesph.run(case, tmp_path_factory.mktemp("vtu") / "run", progress=False)


def test_snapshot_of_a_run_reads_back_exactly(tiny_run):
    """The last snapshot of a run holds the final state bit for bit: positions, velocity, density,
    pressure, the six tau components and the particle kind, for every particle (fluid and wall)."""
    snaps = read_pvd(tiny_run.path)
    assert [round(t / 1e-4) for t, _ in snaps] == [0, 1, 2, 3]
    t, path = nearest_snapshot(snaps, 1.0)          # past the end: the last one
    assert path.name == "snap_000030.vtu" and t == pytest.approx(3e-4)
    got = read_vtu(path)
    want = tiny_run.simulation.snapshot_fields()
    n = len(want["x"])
    assert set(got) == {"x", "velocity", "density", "pressure", "kind",
                        *(f"tau_{c}" for c in ("xx", "yy", "zz", "xy", "xz", "yz"))}
    assert got["x"].shape == (n, 3) and got["velocity"].shape == (n, 3)
    np.testing.assert_array_equal(got["x"], want["x"])
    np.testing.assert_array_equal(got["velocity"], want["velocity"])
    np.testing.assert_array_equal(got["density"], want["density"])
    np.testing.assert_array_equal(got["pressure"], want["pressure"])
    for k, c in enumerate(("xx", "yy", "zz", "xy", "xz", "yz")):
        np.testing.assert_array_equal(got[f"tau_{c}"], want["tau"][:, k])
    assert got["kind"].dtype == np.int32
    np.testing.assert_array_equal(got["kind"], want["kind"])
    sim = tiny_run.simulation
    assert (got["kind"] == 0).sum() == sim.n_fluid
    assert got["tau_xx"][: sim.n_fluid].any()       # the PTT drop has a stress by now


def test_damaged_or_missing_snapshot_is_one_line(tiny_run, tmp_path):
    """A cut, empty or foreign file is an OutputError of one line; meshio's own reader entry point
    (meshio.read) would print and sys.exit(1) instead."""
    raw = (tiny_run.path / "snapshots" / "snap_000000.vtu").read_bytes()
    for name, data in [("cut", raw[: len(raw) // 2]), ("empty", b""), ("text", b"not xml")]:
        path = tmp_path / f"{name}.vtu"
        path.write_bytes(data)
        with pytest.raises(OutputError, match="not a vesph snapshot file") as err:
            read_vtu(path)
        assert "\n" not in str(err.value)
    with pytest.raises(OutputError, match="cannot read: no such file"):
        read_vtu(tmp_path / "missing.vtu")
    with pytest.raises(OutputError, match="cannot read: is a directory"):
        read_vtu(tmp_path)
