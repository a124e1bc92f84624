"""Checkpoint, resume, interruption (SIGINT/SIGTERM/SIGKILL) and bad checkpoints (issue 7).

All runs are the coarse drop of test_engine (dx = 2 mm, 524 fluid particles in shells, one
thread) for 300 steps of 1e-5 s, checkpointed every 20 steps: a few seconds each once numba's
cache is warm.
"""

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

import vesph
from vesph.case import case_to_toml, load_case
from vesph.checkpoint import (CHECKPOINT_FILE, DATASETS, FORMAT_VERSION, CheckpointError,
                              check_against, read_checkpoint, write_checkpoint)
from vesph.cli import app
from vesph.output import RunFolder, _tmp_name

TINY = ["numerics.dx=2e-3", "drop.center=[0,0,0.0125]", "numerics.threads=1"]
RUN = TINY + ["run.t_end=0.003", "run.output_every=1e-4", "run.snapshot_every=1e-3",
              "run.checkpoint_every=2e-4"]                  # 300 steps, a checkpoint every 20
N_STEPS = 300
SET = [a for o in RUN for a in ("--set", o)]
ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}
STATE = ("x", "v", "rho", "tau")


def _cli_run_cmd(out):
    return [sys.executable, "-m", "vesph.cli", "run", "drop-oldroyd-b", *SET, "--out", str(out),
            "--quiet"]


def _cli_resume_cmd(out):
    return [sys.executable, "-m", "vesph.cli", "resume", str(out), "--quiet"]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted run: its folder and final Simulation."""
    case = load_case("drop-oldroyd-b", RUN)
    result = vesph.run(case, tmp_path_factory.mktemp("ref") / "run", progress=False)
    assert result.meta["status"] == "completed"
    return result


def _history_without_wall_s(path):
    lines = (Path(path) / "history.csv").read_text().splitlines()
    k = lines[0].split(",").index("wall_s")
    return [ln.split(",")[:k] + ln.split(",")[k + 1:] for ln in lines]


def _pvd_files(path):
    root = ET.parse(Path(path) / "snapshots.pvd").getroot()
    return [(ds.attrib["file"], ds.attrib["timestep"]) for ds in root.iter("DataSet")]


def _assert_same_run(path, reference):
    """Folder ``path`` ended exactly like the uninterrupted reference run."""
    ck = read_checkpoint(Path(path) / CHECKPOINT_FILE)
    assert ck.step == N_STEPS
    sim = reference.simulation
    for name in STATE:
        assert np.array_equal(ck.arrays[name], getattr(sim, name)[: sim.n_fluid]), name
    assert _history_without_wall_s(path) == _history_without_wall_s(reference.path)
    assert _pvd_files(path) == _pvd_files(reference.path)
    on_disk = sorted(p.name for p in (Path(path) / "snapshots").iterdir())
    assert on_disk == sorted(p.name for p in (reference.path / "snapshots").iterdir())
    meta = json.loads((Path(path) / "run.json").read_text())
    assert meta["status"] == "completed"


def _checkpoint_step(path):
    """The step of the run's current checkpoint, or -1 (a finished checkpoint file never changes)."""
    try:
        with h5py.File(Path(path) / CHECKPOINT_FILE, "r") as f:
            return int(f.attrs["step"])
    except (OSError, KeyError):
        return -1


def _wait_for(pred, timeout=60.0, proc=None):
    t0 = time.monotonic()
    while not pred():
        if proc is not None and proc.poll() is not None:
            return False
        assert time.monotonic() - t0 < timeout, "timed out"
        time.sleep(0.02)
    return True


# --------------------------------------------------------------------------------------------
# 1. bitwise continuation
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("precision, extra", [("float64", []),
                                              pytest.param("float32", [], marks=pytest.mark.slow),
                                              ("float64", ["fluid.surface_tension=5.0"])])
def test_checkpoint_restore_is_bitwise(tmp_path, precision, extra):
    """N steps, checkpoint to HDF5, restore in a new Simulation, N more == 2N steps straight;
    a float32 run's checkpoint holds float32 arrays (as in memory) and says so. With surface
    tension too (its normals and curvature are scratch of each rate evaluation, not state; the
    wall's wetted shares are, since the next step's shift reads them: dataset 'wet'; and the
    followed curvature, which the next curvature pass reads: dataset 'kbar')."""
    case = load_case("drop-oldroyd-b", RUN + [f"numerics.precision={precision}", *extra])
    n = 100
    a = vesph.Simulation(case)
    for _ in range(n):
        a.step()
    write_checkpoint(tmp_path / CHECKPOINT_FILE, a.checkpoint_state(), case_to_toml(case))
    ck = read_checkpoint(tmp_path / CHECKPOINT_FILE)
    assert ck.step == n and ck.case_toml == case_to_toml(case)
    assert ck.precision == precision
    assert all(ck.arrays[d].dtype == np.dtype(precision) for d in DATASETS)
    b = vesph.Simulation(case)
    b.restore_state(ck.state())
    assert b.step_count == n and b.t == a.t and b.n_neighbour_builds == a.n_neighbour_builds
    for _ in range(n):
        a.step()
        b.step()
    for name in STATE:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert b.n_neighbour_builds == a.n_neighbour_builds
    assert ("kbar" in ck.arrays) == bool(extra)
    assert np.array_equal(a.sf.kbar, b.sf.kbar)


def _killed_at(cmd, step, out):
    """Run ``cmd`` (a run or resume of the folder ``out``) with the test hook VESPH_TEST_KILL_AT_STEP=step (vesph._testhooks): it SIGKILLs
    itself right after computing that step, before the step's outputs. Returns the last
    checkpoint's step."""
    proc = subprocess.run(cmd, env={**ENV, "VESPH_TEST_KILL_AT_STEP": str(step)},
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == -signal.SIGKILL, (step, proc.returncode, proc.stderr)
    return _checkpoint_step(out)


def test_killed_run_resumed_equals_uninterrupted(tmp_path, reference):
    """Run folder: `vesph run` killed (SIGKILL) mid-run + `vesph resume` == the run to completion."""
    out = tmp_path / "run"
    assert _killed_at(_cli_run_cmd(out), 150, out) == 140
    r = CliRunner().invoke(app, ["resume", str(out), "--quiet"])
    assert r.exit_code == 0, r.output
    _assert_same_run(out, reference)


# --------------------------------------------------------------------------------------------
# 2. SIGKILL at chosen steps
# --------------------------------------------------------------------------------------------

# (kill after step, the checkpoint left): history rows every 10 steps, snapshots every 100,
# checkpoints every 20. 45: between outputs. 100: row, snapshot and checkpoint all due, none
# written yet. 101: just after all of step 100's outputs. 230: row and checkpoint due. 299: one
# step before the end.
KILLS = [(45, 40), (100, 80), (101, 100), (230, 220), (299, 280)]


@pytest.mark.slow
def test_sigkill_at_chosen_steps_then_resume(tmp_path, reference):
    """`vesph run` SIGKILLed after step 45, then each `vesph resume` SIGKILLed at the next step
    of KILLS, then a resume to the end: every kill leaves a valid folder, and the end is bit for
    bit the uninterrupted run (same history except wall_s, same snapshots)."""
    out = tmp_path / "run"
    cmd = _cli_run_cmd(out)
    for step, left in KILLS:
        assert _killed_at(cmd, step, out) == left, step
        # what a kill leaves is always valid
        read_checkpoint(out / CHECKPOINT_FILE)
        vesph.read_history(out)
        _pvd_files(out)
        cmd = _cli_resume_cmd(out)
    done = subprocess.run(_cli_resume_cmd(out), env=ENV, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    _assert_same_run(out, reference)


# --------------------------------------------------------------------------------------------
# 3. SIGINT / SIGTERM
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("sig, code", [pytest.param(signal.SIGINT, 130, marks=pytest.mark.slow),
                                       (signal.SIGTERM, 143)])
def test_signal_checkpoints_and_exits(tmp_path, reference, sig, code):
    out = tmp_path / "run"
    proc = subprocess.Popen(_cli_run_cmd(out), env=ENV, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert _wait_for(lambda: _checkpoint_step(out) >= 40, proc=proc), "finished too early"
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    m = re.fullmatch(r"vesph: interrupted at step (\d+) \(t = (\S+) s\); "
                     r"resume with: vesph resume (.+)", lines[0])
    assert m, lines[0]
    step = int(m.group(1))
    assert Path(m.group(3)) == out
    assert 40 <= step < N_STEPS
    ck = read_checkpoint(out / CHECKPOINT_FILE)
    assert ck.step == step                        # the checkpoint is of the step it stopped at
    assert float(m.group(2)) == pytest.approx(step * 1e-5)
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "interrupted"
    assert meta["interrupted"]["signal"] == sig.name and meta["interrupted"]["step"] == step
    if sig == signal.SIGINT:                      # and it resumes to the same end
        r = CliRunner().invoke(app, ["resume", str(out), "--quiet"])
        assert r.exit_code == 0, r.output
        _assert_same_run(out, reference)


def test_run_restores_signal_handlers(tmp_path):
    def mine(signum, frame):
        pass

    old = signal.signal(signal.SIGTERM, mine)
    try:
        before = signal.getsignal(signal.SIGINT)
        case = load_case("drop-oldroyd-b", TINY + ["run.t_end=0.0002", "run.output_every=1e-4"])
        vesph.run(case, tmp_path / "run", progress=False)
        assert signal.getsignal(signal.SIGINT) is before
        assert signal.getsignal(signal.SIGTERM) is mine
    finally:
        signal.signal(signal.SIGTERM, old)


# --------------------------------------------------------------------------------------------
# blow-up keeps the last good checkpoint; provenance
# --------------------------------------------------------------------------------------------

def test_blow_up_keeps_last_good_checkpoint(tmp_path):
    # 5x the acoustic bound (9.6e-5 s): blows up within ~10 steps (docs/robustness.md);
    # a checkpoint every step, so the last good one is the step before the failure is seen
    case = load_case("drop-oldroyd-b", TINY + ["numerics.dt=4.8e-4", "run.t_end=0.02",
                                               "run.output_every=4.8e-4",
                                               "run.checkpoint_every=4.8e-4"])
    with pytest.warns(vesph.StabilityWarning), pytest.raises(vesph.BlowUpError) as exc:
        vesph.run(case, tmp_path / "run", progress=False)
    failed_at = int(re.search(r"at step (\d+)", str(exc.value)).group(1))
    ck = read_checkpoint(tmp_path / "run" / CHECKPOINT_FILE)
    assert 0 < ck.step < failed_at
    assert ck.step == failed_at - 1
    for name in DATASETS:
        assert np.isfinite(ck.arrays[name]).all(), name
    assert (tmp_path / "run" / "snapshots" / f"snap_{failed_at:06d}.vtu").exists()
    meta = json.loads((tmp_path / "run" / "run.json").read_text())
    assert meta["status"] == "failed" and meta["last_checkpoint"]["step"] == ck.step


def test_run_json_provenance(reference):
    meta = json.loads((reference.path / "run.json").read_text())
    assert meta["vesph_version"] == vesph.__version__
    assert "git_commit" in meta           # a sha (maybe "+dirty") in a checkout, else null
    assert meta["versions"]["numpy"] == np.__version__
    import numba

    assert meta["versions"]["numba"] == numba.__version__
    assert meta["machine"]["cpu_count"] >= 1 and meta["command"]
    assert load_case("drop-oldroyd-b", RUN) == vesph.case.case_from_dict(
        __import__("tomllib").loads(meta["case_toml"]))


# --------------------------------------------------------------------------------------------
# resume's truncation and bad checkpoints
# --------------------------------------------------------------------------------------------

def test_truncate_after_drops_later_rows_and_snapshots(tmp_path):
    from vesph.output import HISTORY_COLUMNS

    with RunFolder(tmp_path) as rf:
        for step in (0, 10, 20, 30):
            rf.append_history({c: step for c in HISTORY_COLUMNS})
            rf.write_snapshot(step, step * 1e-5, {"x": np.zeros((2, 3))})
    (tmp_path / "snapshots" / "snap_000040.vtu").write_text("unlisted, killed before the pvd")
    with RunFolder(tmp_path, resume=True) as rf:
        rf.truncate_after(20)
    assert vesph.read_history(tmp_path)["step"].tolist() == [0, 10, 20]
    assert [f for f, _ in _pvd_files(tmp_path)] == [f"snapshots/snap_{s:06d}.vtu" for s in (0, 10, 20)]
    assert sorted(p.name for p in (tmp_path / "snapshots").iterdir()) == [
        f"snap_{s:06d}.vtu" for s in (0, 10, 20)]


def _edit_checkpoint(path, edit):
    with h5py.File(path, "r+") as f:
        edit(f)


def _set_format(f):
    f.attrs["vesph_checkpoint_format"] = FORMAT_VERSION + 1


def _drop_dtau(f):
    del f["dtau"]


def _short_x(f):
    x = f["x"][()]
    del f["x"]
    f["x"] = x[:-1]


def _all_short(f):      # self-consistent shapes of another case (one fluid particle fewer)
    for name in ("x", "v", "rho", "tau", "dv", "dtau", "x_ref"):
        a = f[name][()]
        del f[name]
        f[name] = a[:-1]
    d = f["drho"][()]
    del f["drho"]
    f["drho"] = d[:-1]


def _as_float32_run(f):   # a float32 run's checkpoint, for this float64 case
    for name in (*DATASETS, "tau_wall", "dtau_wall"):
        if name not in f:
            continue
        a = f[name][()]
        del f[name]
        f[name] = a.astype(np.float32)
    f.attrs["precision"] = "float32"


def _bad_precision(f):
    f.attrs["precision"] = "float16"


BAD = {
    "garbage": (lambda p: p.write_bytes(os.urandom(4096)), "not an HDF5 file"),
    "truncated": (lambda p: p.write_bytes(p.read_bytes()[: p.stat().st_size // 2]), "truncated"),
    "foreign": (lambda p: h5py.File(p, "w").close(), "not a vesph checkpoint"),
    "format": (lambda p: _edit_checkpoint(p, _set_format), f"reads format {FORMAT_VERSION} only"),
    "missing": (lambda p: _edit_checkpoint(p, _drop_dtau), "missing datasets dtau"),
    "shape": (lambda p: _edit_checkpoint(p, _short_x), "dataset 'x' has shape (523, 3), expected (524, 3)"),
    "other-case": (lambda p: _edit_checkpoint(p, _all_short), "not this run's checkpoint"),
    "absent": (lambda p: p.unlink(), "no such file"),
    "other-precision": (lambda p: _edit_checkpoint(p, _as_float32_run),
                        "written by a float32 run but its case runs in float64"),
    "precision": (lambda p: _edit_checkpoint(p, _bad_precision),
                  "precision attribute 'float16' is not one of float64, float32"),
}


@pytest.fixture(scope="module")
def checkpoint_100(tmp_path_factory):
    """A good checkpoint of the reference run at step 100."""
    case = load_case("drop-oldroyd-b", RUN)
    sim = vesph.Simulation(case)
    for _ in range(100):
        sim.step()
    path = tmp_path_factory.mktemp("ck") / CHECKPOINT_FILE
    write_checkpoint(path, sim.checkpoint_state(), case_to_toml(case))
    return path


@pytest.mark.parametrize("kind", list(BAD))
def test_bad_checkpoint_is_one_line_and_changes_nothing(tmp_path, reference, checkpoint_100, kind):
    out = tmp_path / "run"
    shutil.copytree(reference.path, out)
    # as if stopped at step 100: a resume would drop the later rows, a failed one must not
    shutil.copy(checkpoint_100, out / CHECKPOINT_FILE)
    damage, expected = BAD[kind]
    damage(out / CHECKPOINT_FILE)
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    r = CliRunner().invoke(app, ["resume", str(out), "--quiet"])
    assert r.exit_code == 2, r.output
    assert r.exception is None or isinstance(r.exception, SystemExit), repr(r.exception)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("vesph: error: checkpoint '"), r.stderr
    assert expected in lines[0], lines[0]
    assert "Traceback" not in r.output
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before


def test_resume_refuses_other_case_and_non_run_folder(tmp_path, reference):
    out = tmp_path / "run"
    shutil.copytree(reference.path, out)
    text = (out / "case.toml").read_text().replace("t_end = 0.003", "t_end = 0.004")
    (out / "case.toml").write_text(text)
    r = CliRunner().invoke(app, ["resume", str(out)])
    assert r.exit_code == 2 and "differ in [run] t_end" in r.stderr, r.stderr
    r = CliRunner().invoke(app, ["resume", str(tmp_path / "nowhere")])
    assert r.exit_code == 2 and "not a run folder (no such folder)" in r.stderr, r.stderr


def test_a_checkpoint_without_the_followed_curvature_is_refused(tmp_path):
    """A run with surface tension and numerics.curvature_memory > 0 resumes only with the
    checkpoint's kbar (the next curvature pass reads it); one with memory 0 (a run folder of
    before the key) does without; a run without surface tension refuses a checkpoint that has it."""
    case = load_case("drop-oldroyd-b", RUN + ["fluid.surface_tension=5.0"])
    sim = vesph.Simulation(case)
    sim.step()
    state = sim.checkpoint_state()
    assert state["kbar"].shape == (sim.n_fluid,) and np.any(state["kbar"] != 0)
    path = tmp_path / CHECKPOINT_FILE
    write_checkpoint(path, {k: v for k, v in state.items() if k != "kbar"}, case_to_toml(case))
    with pytest.raises(CheckpointError, match="lacks dataset 'kbar'.*curvature_memory = 20.0"):
        check_against(read_checkpoint(path), sim)
    old = load_case("drop-oldroyd-b", RUN + ["fluid.surface_tension=5.0",
                                             "numerics.curvature_memory=0"])
    check_against(read_checkpoint(path), vesph.Simulation(old))
    write_checkpoint(path, {k: v for k, v in state.items() if k != "wet"}, case_to_toml(case))
    with pytest.raises(CheckpointError, match="has dataset 'kbar'"):
        check_against(read_checkpoint(path), vesph.Simulation(load_case("drop-oldroyd-b", RUN)))


def test_read_checkpoint_errors_are_checkpoint_errors(tmp_path):
    p = tmp_path / "c.h5"
    p.write_text("hello")
    with pytest.raises(CheckpointError, match="not an HDF5 file"):
        read_checkpoint(p)


def test_absurd_dt_is_an_error():
    with pytest.raises(vesph.CaseError) as exc:
        load_case("drop-oldroyd-b", TINY + ["numerics.dt=1e-3"])
    msg = str(exc.value)
    assert msg.startswith("--set numerics.dt=1e-3: [numerics] dt = 0.001: ")
    assert "10.4x the acoustic stability bound 9.6e-05 s" in msg
    # 5x is only a warning (the run is allowed, see the blow-up test)
    load_case("drop-oldroyd-b", TINY + ["numerics.dt=4.8e-4"])


def test_disk_full_is_one_line_and_keeps_last_checkpoint(tmp_path):
    """A full disk during a checkpoint write: one line, exit 2, no crash (needs root for tmpfs)."""
    full = tmp_path / "full"
    full.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=700k", "tmpfs",
                                            str(full)], capture_output=True).returncode != 0:
        pytest.skip("needs root to mount a small tmpfs")
    try:
        # 700 kB: case.toml, history and the first snapshot (547 kB) fit, the checkpoint does not
        p = subprocess.run(_cli_run_cmd(full / "run"), env=ENV, capture_output=True, text=True,
                           timeout=120)
        assert p.returncode == 2, p.stderr
        lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
        assert lines == [f"vesph: error: cannot write '{full / 'run' / CHECKPOINT_FILE}': disk full; "
                         "free some space or choose another --out"], p.stderr
        assert not _tmp_name(full / "run" / CHECKPOINT_FILE).exists()
    finally:
        subprocess.run(["umount", str(full)])


def test_float32_run_resumes_as_float32(tmp_path):
    """A float32 run folder: its checkpoint is float32, and `vesph resume` from a step-100
    checkpoint continues in float32 to the same final state and history as the straight run."""
    extra = ["numerics.precision=float32"]
    case = load_case("drop-oldroyd-b", RUN + extra)
    ref = vesph.run(case, tmp_path / "ref", progress=False)
    ck = read_checkpoint(ref.path / CHECKPOINT_FILE)
    assert ck.precision == "float32" and ck.step == N_STEPS
    sim = vesph.Simulation(case)
    for _ in range(100):
        sim.step()
    out = tmp_path / "run"
    shutil.copytree(ref.path, out)
    write_checkpoint(out / CHECKPOINT_FILE, sim.checkpoint_state(), case_to_toml(case))
    r = CliRunner().invoke(app, ["resume", str(out), "--quiet"])
    assert r.exit_code == 0, r.output
    _assert_same_run(out, ref)
    assert read_checkpoint(out / CHECKPOINT_FILE).arrays["x"].dtype == np.float32


def test_particle_far_outside_stops_at_the_list_rebuild_with_the_blow_up_message():
    # measured: a drop that blew up sent a particle so far that the cell grid of the next list
    # build did not fit in memory ("internal error MemoryError"); the rebuild now checks first
    case = load_case("drop-oldroyd-b", RUN)
    sim = vesph.Simulation(case)
    sim.x[0, 2] = -1.0e9
    with pytest.raises(vesph.BlowUpError, match="left the domain") as err:
        sim.update_neighbours(force=True)
    assert "particle 0" in str(err.value) and "Likely cause" in str(err.value)
