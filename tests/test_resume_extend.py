"""`vesph resume RUN --set run.t_end=...` (issue 13, item 6): a finished or interrupted run
extended to a later end ends bit for bit as the run straight to that end.

The coarse drop of test_checkpoint (dx = 2 mm, 515 fluid particles, one thread, dt = 1e-5 s), a
history row every 10 steps, a snapshot every 100 and a checkpoint every 20; the straight run
goes to step 300.
"""

import json
import os
import signal
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import vesph
from vesph.case import CaseError, load_case
from vesph.checkpoint import CHECKPOINT_FILE, read_checkpoint
from vesph.cli import app
from vesph.simulation import Simulation

TINY = ["numerics.dx=2e-3", "drop.center=[0,0,0.0125]", "numerics.threads=1",
        "run.output_every=1e-4", "run.snapshot_every=1e-3", "run.checkpoint_every=2e-4"]
T_END = 0.003          # 300 steps
STATE = ("x", "v", "rho", "tau")


def _case(t_end):
    return load_case("drop-oldroyd-b", TINY + [f"run.t_end={t_end!r}"])


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
    """The run straight to T_END."""
    result = vesph.run(_case(T_END), tmp_path_factory.mktemp("straight") / "run", progress=False)
    assert result.meta["status"] == "completed" and result.meta["n_steps"] == 300
    return result


def _rows(path):
    """history.csv's rows, every column but wall_s."""
    lines = (Path(path) / "history.csv").read_text().splitlines()
    k = lines[0].split(",").index("wall_s")
    return [ln.split(",")[:k] + ln.split(",")[k + 1:] for ln in lines]


def _pvd(path):
    import xml.etree.ElementTree as ET

    root = ET.parse(Path(path) / "snapshots.pvd").getroot()
    return [(ds.attrib["file"], ds.attrib["timestep"]) for ds in root.iter("DataSet")]


def _without_name(text):
    return [ln for ln in text.splitlines() if not ln.startswith("name = ")]


def _assert_same_as_straight(path, straight):
    path = Path(path)
    ck = read_checkpoint(path / CHECKPOINT_FILE)
    ref = read_checkpoint(straight.path / CHECKPOINT_FILE)
    assert ck.step == ref.step == 300
    for name in STATE:
        assert np.array_equal(ck.arrays[name], ref.arrays[name]), name
    sim = straight.simulation
    for name in STATE:
        assert np.array_equal(ck.arrays[name], getattr(sim, name)[: sim.n_fluid]), name
    assert _rows(path) == _rows(straight.path)
    assert _pvd(path) == _pvd(straight.path)
    assert sorted(p.name for p in (path / "snapshots").iterdir()) == \
        sorted(p.name for p in (straight.path / "snapshots").iterdir())
    # the same case (a study's case has its own name)
    want = _without_name((straight.path / "case.toml").read_text())
    assert _without_name((path / "case.toml").read_text()) == want
    assert _without_name(ck.case_toml) == want
    meta = json.loads((path / "run.json").read_text())
    assert meta["status"] == "completed" and meta["n_steps"] == 300
    assert _without_name(meta["case_toml"]) == want
    return meta


def test_completed_run_extended_twice_equals_straight_run(tmp_path, straight):
    """To step 155 (its last row and snapshot off the schedule: dropped), extended on the command
    line to 200 (on the schedule: kept, not written twice), then from Python to 300."""
    out = tmp_path / "run"
    first = vesph.run(_case(0.00155), out, progress=False)
    assert first.meta["n_steps"] == 155
    assert read_checkpoint(out / CHECKPOINT_FILE).step == 155
    assert 155 in vesph.read_history(out)["step"]
    assert (out / "snapshots" / "snap_000155.vtu").exists()
    r = CliRunner().invoke(app, ["resume", str(out), "--set", "run.t_end=0.002", "--quiet"])
    assert r.exit_code == 0, r.output
    assert "extended to t_end = 0.002 s" in r.output
    steps = vesph.read_history(out)["step"].tolist()
    assert 155 not in steps and steps.count(200) == 1 and steps[-1] == 200
    assert not (out / "snapshots" / "snap_000155.vtu").exists()
    res = vesph.resume(out, t_end=T_END, progress=False)
    assert res.meta["status"] == "completed"
    meta = _assert_same_as_straight(out, straight)
    assert [(e["from_step"], e.get("t_end_from"), e.get("t_end_to")) for e in meta["resumes"]] == \
        [(155, 0.00155, 0.002), (200, 0.002, T_END)]


def _interrupt_at(monkeypatch, step, how):
    """Make Simulation.step stop the run when it reaches ``step``: ``how`` "signal" sends SIGINT
    (vesph checkpoints that step and stops), "kill" raises KeyboardInterrupt (no checkpoint: the
    last one stays, as after kill -9)."""
    original = Simulation.step

    def step_then_stop(self):
        original(self)
        if self.step_count == step:
            if how == "signal":
                os.kill(os.getpid(), signal.SIGINT)
            else:
                raise KeyboardInterrupt

    monkeypatch.setattr(Simulation, "step", step_then_stop)


@pytest.mark.parametrize("how", ["signal", "kill"])
def test_interrupted_run_extended_equals_straight_run(tmp_path, straight, monkeypatch, how):
    """A run to step 200 stopped at step 137 (SIGINT: a checkpoint there; KeyboardInterrupt: the
    checkpoint of step 120 stays), then resumed with --set run.t_end = the straight run's end."""
    out = tmp_path / "run"
    _interrupt_at(monkeypatch, 137, how)
    with pytest.raises(KeyboardInterrupt):
        vesph.run(_case(0.002), out, progress=False)
    monkeypatch.undo()
    assert read_checkpoint(out / CHECKPOINT_FILE).step == (137 if how == "signal" else 120)
    assert json.loads((out / "run.json").read_text())["status"] == "interrupted"
    r = CliRunner().invoke(app, ["resume", str(out), "--set", f"run.t_end={T_END}", "--quiet"])
    assert r.exit_code == 0, r.output
    _assert_same_as_straight(out, straight)


def test_interrupted_run_shortened_equals_straight_run(tmp_path, monkeypatch):
    """An interrupted run may also end earlier than it was meant to, after its checkpoint."""
    out, ref = tmp_path / "run", tmp_path / "ref"
    _interrupt_at(monkeypatch, 137, "signal")
    with pytest.raises(KeyboardInterrupt):
        vesph.run(_case(T_END), out, progress=False)
    monkeypatch.undo()
    vesph.resume(out, overrides=["run.t_end=0.00155"], progress=False)
    vesph.run(_case(0.00155), ref, progress=False)
    a, b = read_checkpoint(out / CHECKPOINT_FILE), read_checkpoint(ref / CHECKPOINT_FILE)
    assert a.step == b.step == 155
    for name in STATE:
        assert np.array_equal(a.arrays[name], b.arrays[name]), name
    assert _rows(out) == _rows(ref) and _pvd(out) == _pvd(ref)


def _files(path):
    return {p: p.read_bytes() for p in Path(path).rglob("*") if p.is_file()}


@pytest.mark.parametrize("args, says", [
    (["--set", "numerics.dx=1e-3"], "vesph resume cannot change numerics.dx: it would change the "
                                    "part of the run already computed"),
    (["--set", "run.output_every=2e-4"], "cannot change run.output_every"),
    (["--set", "run.t_end=0.001"], "the run is already at step 200"),
    (["--set", "run.t_end=0.002", "--set", "fluid.eta_p=1.0"], "cannot change fluid.eta_p"),
    (["--set", "run.t_end=-1"], "t_end"),
    (["--set", "run.tend=0.1"], "unknown key"),
])
def test_refusals_are_one_line_and_change_nothing(tmp_path, straight, args, says):
    out = tmp_path / "run"
    vesph.run(_case(0.002), out, progress=False)
    before = _files(out)
    r = CliRunner().invoke(app, ["resume", str(out), *args, "--quiet"])
    assert r.exit_code == 2, r.output
    assert says in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "Traceback" not in r.output
    assert _files(out) == before


def test_python_api_refusals(tmp_path):
    out = tmp_path / "run"
    vesph.run(_case(0.002), out, progress=False)
    with pytest.raises(CaseError, match="give run.t_end > 0.002 s"):
        vesph.resume(out, t_end=0.0015, progress=False)
    # the same end: nothing to do, the folder stays complete
    res = vesph.resume(out, t_end=0.002, progress=False)
    assert res.meta["status"] == "completed" and res.simulation.step_count == 200


def test_hand_edited_t_end_is_refused_with_the_hint(tmp_path):
    out = tmp_path / "run"
    vesph.run(_case(0.002), out, progress=False)
    text = (out / "case.toml").read_text().replace("t_end = 0.002", "t_end = 0.003")
    (out / "case.toml").write_text(text)
    r = CliRunner().invoke(app, ["resume", str(out), "--quiet"])
    assert r.exit_code == 2 and "differ in [run] t_end" in r.stderr, r.stderr
    assert "--set run.t_end=" in r.stderr
    # with --set the edit is taken over (this is also how a kill between the rewritten
    # checkpoint and case.toml of an extension is recovered)
    r = CliRunner().invoke(app, ["resume", str(out), "--set", "run.t_end=0.003", "--quiet"])
    assert r.exit_code == 0, r.output
    assert read_checkpoint(out / CHECKPOINT_FILE).step == 300


def test_study_extends_a_completed_case_with_a_shorter_t_end(tmp_path, straight):
    """A study run to step 200, then the same study to T_END: the case is extended from its
    checkpoint (action "extended"), not rerun, and ends as the straight run."""
    from vesph.study import load_study, run_study

    def study(t_end):
        path = tmp_path / f"study-{t_end}.toml"
        items = ", ".join(f'"{o}"' for o in TINY + [f"run.t_end={t_end}"])
        path.write_text(f'name = "ext"\nbase = "drop-oldroyd-b"\nset = [{items}]\n'
                        '[[case]]\nname = "one"\nset = []\n')
        return load_study(path)

    out = tmp_path / "runs"
    first = run_study(study(0.002), out, progress=False)
    assert first.rows[0]["action"] == "ran"
    again = run_study(study(T_END), out, progress=False)
    assert again.rows[0]["action"] == "extended" and again.rows[0]["status"] == "completed"
    _assert_same_as_straight(out / again.rows[0]["case"], straight)
    assert run_study(study(T_END), out, progress=False).rows[0]["action"] == "skipped"
