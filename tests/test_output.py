"""Tests for vesph.output: run folder layout, crash safety, formats."""

import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from vesph.output import (
    HISTORY_COLUMNS,
    OutputError,
    RunFolder,
    machine_info,
    read_history,
)


def make_row(step: int) -> dict:
    row = {c: 0.1 * step + 1.0 / 3.0 for c in HISTORY_COLUMNS}
    row["step"] = step
    row["n_below_wall"] = np.int64(step % 3)
    row["t"] = np.float64(1e-5 * step)
    return row


def make_fields(n: int = 5) -> dict:
    rng = np.random.default_rng(0)
    return {
        "x": rng.random((n, 3)),
        "v": rng.random((n, 3)),
        "rho": rng.random(n).astype(np.float32),
        "tau": rng.random((n, 6)),
        "kind": np.arange(n, dtype=np.int8),
        "free": np.arange(n) % 2 == 0,
    }


def pvd_entries(run_dir):
    root = ET.parse(run_dir / "snapshots.pvd").getroot()
    return [(float(d.get("timestep")), d.get("file")) for d in root.iter("DataSet")]


def test_refuses_non_empty_folder(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(OutputError, match="not empty.*--force") as info:
        RunFolder(tmp_path)
    assert str(tmp_path) in str(info.value)


def test_creates_missing_parents(tmp_path):
    with RunFolder(tmp_path / "a" / "b") as rf:
        assert rf.path.is_dir()
        assert (rf.path / "snapshots").is_dir()


def test_force_clears_known_files_keeps_unrelated(tmp_path):
    with RunFolder(tmp_path / "run") as rf:
        rf.write_case("a = 1\n")
        rf.append_history(make_row(0))
        rf.write_snapshot(0, 0.0, make_fields())
        rf.write_run_json({"n": 1})
    run = tmp_path / "run"
    (run / "notes.txt").write_text("mine")
    with RunFolder(run, force=True) as rf:
        names = sorted(p.name for p in rf.path.iterdir())
        assert names == ["notes.txt", "snapshots"]
        assert list((run / "snapshots").iterdir()) == []
    assert (run / "notes.txt").read_text() == "mine"


def test_history_round_trip(tmp_path):
    rows = [make_row(s) for s in range(4)]
    with RunFolder(tmp_path) as rf:
        for r in rows:
            rf.append_history(r)
    h = read_history(tmp_path)
    assert tuple(h) == HISTORY_COLUMNS
    assert h["step"].dtype == np.int64 and h["n_below_wall"].dtype == np.int64
    assert h["t"].dtype == np.float64
    for c in HISTORY_COLUMNS:
        np.testing.assert_array_equal(h[c], [r[c] for r in rows])  # exact round trip
    assert read_history(tmp_path / "history.csv").keys() == h.keys()


def test_history_rejects_wrong_keys(tmp_path):
    row = make_row(0)
    del row["mass"]
    with RunFolder(tmp_path) as rf, pytest.raises(ValueError, match="mass"):
        rf.append_history(row)


def test_resume_drops_torn_line_and_appends(tmp_path):
    with RunFolder(tmp_path) as rf:
        rf.append_history(make_row(0))
        rf.append_history(make_row(1))
    hist = tmp_path / "history.csv"
    with open(hist, "a") as fh:
        fh.write("2,0.00002,0.3")  # killed mid-row
    assert list(read_history(tmp_path)["step"]) == [0, 1]  # readers ignore it too
    with RunFolder(tmp_path, resume=True) as rf:
        rf.append_history(make_row(2))
    h = read_history(tmp_path)
    assert list(h["step"]) == [0, 1, 2]
    assert hist.read_text().count("step") == 1


def test_resume_with_torn_header_rewrites_header(tmp_path):
    (tmp_path / "history.csv").write_text("step,t,T,wid")
    with RunFolder(tmp_path, resume=True) as rf:
        rf.append_history(make_row(7))
    assert list(read_history(tmp_path)["step"]) == [7]


def test_snapshot_vtu(tmp_path):
    n = 5
    with RunFolder(tmp_path) as rf:
        path = rf.write_snapshot(12, 1e-3, make_fields(n))
    assert path == tmp_path / "snapshots" / "snap_000012.vtu"
    assert sorted(p.name for p in path.parent.iterdir()) == ["snap_000012.vtu"]  # no temp left
    raw = path.read_bytes()
    assert raw.startswith(b"<?xml")
    assert raw.rstrip().endswith(b"</VTKFile>")
    header = raw[: raw.index(b"<AppendedData")].decode() + "</VTKFile>"
    root = ET.fromstring(header)
    piece = root.find("UnstructuredGrid/Piece")
    assert piece.get("NumberOfPoints") == str(n)
    arrays = {a.get("Name"): a for a in piece.find("PointData").iter("DataArray")}
    expected = {"v", "rho", "kind", "free"} | {f"tau_{s}" for s in ("xx", "yy", "zz", "xy", "xz", "yz")}
    assert set(arrays) == expected
    assert arrays["v"].get("NumberOfComponents") == "3"
    assert arrays["kind"].get("type") == "Int8"
    assert arrays["free"].get("type") == "Int32"
    assert arrays["rho"].get("type") == "Float64"
    # decode the appended binary block of "rho" and "tau_xy" (UInt64 size header, then data)
    data = raw[raw.index(b"_", raw.index(b"<AppendedData")) + 1 :]
    fields = make_fields(n)
    for name, want in (("rho", fields["rho"]), ("tau_xy", fields["tau"][:, 3])):
        off = int(arrays[name].get("offset"))
        size = int(np.frombuffer(data[off : off + 8], dtype="<u8")[0])
        got = np.frombuffer(data[off + 8 : off + 8 + size], dtype="<f8")
        np.testing.assert_array_equal(got, want.astype(np.float64))


def test_snapshot_rejects_bad_shapes(tmp_path):
    with RunFolder(tmp_path) as rf:
        with pytest.raises(ValueError, match="'x'"):
            rf.write_snapshot(0, 0.0, {"v": np.zeros((3, 3))})
        with pytest.raises(ValueError, match="bad"):
            rf.write_snapshot(0, 0.0, {"x": np.zeros((3, 3)), "bad": np.zeros((3, 2))})


def test_pvd_lists_snapshots_with_times(tmp_path):
    times = [0.0, 2.5e-4, 5e-4]
    with RunFolder(tmp_path) as rf:
        for i, t in enumerate(times):
            rf.write_snapshot(100 * i, t, make_fields())
            text = (tmp_path / "snapshots.pvd").read_text()
            assert text.startswith('<?xml version="1.0"?>')
            assert pvd_entries(tmp_path) == [
                (tt, f"snapshots/snap_{100 * j:06d}.vtu") for j, tt in enumerate(times[: i + 1])
            ]
    root = ET.parse(tmp_path / "snapshots.pvd").getroot()
    assert root.get("type") == "Collection"
    for ds in root.iter("DataSet"):
        assert (tmp_path / ds.get("file")).is_file()


def test_resume_keeps_pvd_and_replaces_same_file(tmp_path):
    with RunFolder(tmp_path) as rf:
        rf.write_snapshot(0, 0.0, make_fields())
        rf.write_snapshot(10, 1e-4, make_fields())
    with RunFolder(tmp_path, resume=True) as rf:
        rf.write_snapshot(10, 1.5e-4, make_fields())
        rf.write_snapshot(20, 2e-4, make_fields())
    assert pvd_entries(tmp_path) == [
        (0.0, "snapshots/snap_000000.vtu"),
        (1.5e-4, "snapshots/snap_000010.vtu"),
        (2e-4, "snapshots/snap_000020.vtu"),
    ]


def test_run_json_atomic_with_numpy_values(tmp_path):
    meta = {
        "n_particles": np.int64(1234),
        "dt": np.float32(1e-5),
        "bounds": np.array([[0.0, 1.0], [2.0, 3.0]]),
        "ok": np.bool_(True),
        "bad": float("nan"),
        "out": tmp_path,
        "machine": machine_info(),
    }
    with RunFolder(tmp_path) as rf:
        rf.write_run_json(meta)
        rf.write_run_json({**meta, "n_particles": 99})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.json", "snapshots"]
    data = json.loads((tmp_path / "run.json").read_text())
    assert data["n_particles"] == 99
    assert data["bounds"] == [[0.0, 1.0], [2.0, 3.0]]
    assert data["ok"] is True and data["bad"] is None
    assert data["out"] == str(tmp_path)
    assert abs(data["dt"] - 1e-5) < 1e-10


def test_write_case(tmp_path):
    with RunFolder(tmp_path) as rf:
        rf.write_case('[drop]\nradius = 0.01\n')
    assert (tmp_path / "case.toml").read_text() == '[drop]\nradius = 0.01\n'


def test_unwritable_location_names_path(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    target = blocker / "run"
    with pytest.raises(OutputError, match="not a folder") as info:
        RunFolder(target)
    assert str(target) in str(info.value)
    with pytest.raises(OutputError, match="not a folder") as info:
        RunFolder(blocker)
    assert str(blocker) in str(info.value)


def test_disk_full_is_output_error(tmp_path, monkeypatch):
    import errno
    import os

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    with RunFolder(tmp_path) as rf:
        monkeypatch.setattr(os, "fsync", full)
        with pytest.raises(OutputError, match="disk full") as info:
            rf.write_run_json({"a": 1})
    assert "run.json" in str(info.value)
    assert not (tmp_path / ".run.json.tmp").exists()


def test_machine_info():
    info = machine_info()
    assert info["cpu_count"] >= 1
    assert info["versions"]["numpy"] == np.__version__
    json.dumps(info)
