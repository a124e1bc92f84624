"""Tests of vesph.study (study files, running, skipping, summary) and vesph.plot / `vesph plot`."""

import csv
import json
import os
import shutil
import sys
import tomllib

import pytest
from typer.testing import CliRunner

from vesph.cli import app
from vesph.study import StudyError, load_study, run_study

TINY_SET = ["numerics.dx=2e-3", "drop.center=[0,0,0.0125]", "run.t_end=0.002",
            "run.output_every=2e-4", "run.snapshot_every=1e-3", "numerics.threads=1"]
NO_THREADS = TINY_SET[:-1]      # numerics.threads left at 0: run_study chooses
NAMES = ["tiny-fluid.lambda1_0.02", "tiny-fluid.lambda1_0.04"]


def _set(items):
    return "[" + ", ".join(json.dumps(s) for s in items) + "]"


def write_study(folder, body=None, name="tiny", base="drop-oldroyd-b", set_=TINY_SET):
    path = folder / f"{name}.toml"
    body = body if body is not None else '[sweep]\n"fluid.lambda1" = [0.02, 0.04]\n'
    path.write_text(f'name = "{name}"\nbase = "{base}"\nset = {_set(set_)}\n{body}')
    return path


def _cpus():
    return len(os.sched_getaffinity(0))


@pytest.fixture(scope="module")
def ran(tmp_path_factory):
    """The tiny two-case study, run once with workers=1 (shared by the tests below)."""
    root = tmp_path_factory.mktemp("study")
    study = load_study(write_study(root))
    result = run_study(study, root / "out", workers=1, progress=False)
    return study, result, root / "out"


def test_load_resolves_the_cartesian_product(tmp_path):
    body = '[sweep]\n"fluid.lambda1" = [0.02, 0.04]\n"numerics.sound_speed" = [12.5, 15.0]\n'
    s = load_study(write_study(tmp_path, body))
    assert s.name == "tiny" and s.swept == ["fluid.lambda1", "numerics.sound_speed"]
    assert [c.name for c in s.cases] == [
        "tiny-fluid.lambda1_0.02-numerics.sound_speed_12.5",
        "tiny-fluid.lambda1_0.02-numerics.sound_speed_15",
        "tiny-fluid.lambda1_0.04-numerics.sound_speed_12.5",
        "tiny-fluid.lambda1_0.04-numerics.sound_speed_15"]
    assert s.parameters[3] == {"fluid.lambda1": 0.04, "numerics.sound_speed": 15.0}
    assert all(c.numerics.dx == 2e-3 and c.run.t_end == 0.002 for c in s.cases)
    assert s.cases[1].numerics.sound_speed == 15.0 and s.cases[1].fluid.lambda1 == 0.02


def test_load_case_tables_and_base_file(tmp_path):
    (tmp_path / "cases").mkdir()
    base = tmp_path / "cases" / "mine.toml"
    base.write_text('name = "mine"\n[fluid]\nmodel = "ptt"\nepsilon = 0.25\n')
    body = ('[[case]]\nname = "soft"\nset = ["fluid.epsilon=0.5"]\n'
            '[[case]]\nname = "stiff"\nset = ["fluid.epsilon=0.1", "fluid.lambda1=0.04"]\n')
    s = load_study(write_study(tmp_path, body, base="cases/mine.toml"))
    assert [c.name for c in s.cases] == ["tiny-soft", "tiny-stiff"]
    assert s.swept == ["fluid.epsilon", "fluid.lambda1"]
    assert s.parameters == [{"fluid.epsilon": 0.5, "fluid.lambda1": 0.02},
                            {"fluid.epsilon": 0.1, "fluid.lambda1": 0.04}]
    assert s.cases[0].fluid.model == "ptt"


BAD = [
    ("unknown top-level key", 'swep = 1\n[sweep]\n"fluid.lambda1" = [0.02]\n',
     "unknown key 'swep'; allowed: name, base, set, sweep, case; did you mean 'sweep'?"),
    ("empty sweep", "[sweep]\n", "[sweep] is empty"),
    ("empty value list", '[sweep]\n"fluid.lambda1" = []\n',
     "[sweep] fluid.lambda1 = []: must be a non-empty list of values"),
    ("sweep key not a case key", '[sweep]\n"fluid.lambda" = [0.02]\n',
     "[sweep] 'fluid.lambda': not a case key; allowed: section.key"),
    ("sweep value out of range", '[sweep]\n"fluid.lambda1" = [0.02, -1.0]\n',
     "[sweep] fluid.lambda1 = -1.0: [fluid] lambda1 = -1.0: must be > 0"),
    ("sweep and cases", '[sweep]\n"fluid.lambda1" = [0.02]\n[[case]]\nname = "a"\n',
     "either a [sweep] table or [[case]] tables, not both"),
    ("neither", "", "a study needs either a [sweep] table or [[case]] tables"),
    ("duplicate value", '[sweep]\n"fluid.lambda1" = [0.02, 0.02]\n', "is given twice"),
    ("case table unknown key", '[[case]]\nname = "a"\nsett = []\n',
     "[[case]] #1: unknown key 'sett'; allowed: name, set"),
]


@pytest.mark.parametrize("what,body,expected", BAD, ids=[b[0] for b in BAD])
def test_bad_study_files_give_one_line(tmp_path, what, body, expected):
    path = write_study(tmp_path, body)
    with pytest.raises(StudyError) as info:
        load_study(path)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(f"{path}: ")
    assert expected in msg


def test_bad_base_and_set(tmp_path):
    with pytest.raises(StudyError, match=r"base = 'drop-oldroyd': not a preset .* nor a case "
                                         r"file .*did you mean 'drop-oldroyd-b'\?"):
        load_study(write_study(tmp_path, base="drop-oldroyd"))
    with pytest.raises(StudyError, match=r"set item 'numerics.dxx=1e-3': \[numerics\] unknown "
                                         r"key 'dxx'.*did you mean 'dx'\?"):
        load_study(write_study(tmp_path, set_=["numerics.dxx=1e-3"]))
    with pytest.raises(StudyError, match="set = 'numerics.dx=1e-3': must be a list of"):
        path = tmp_path / "s.toml"
        path.write_text('name = "s"\nbase = "drop-ptt"\nset = "numerics.dx=1e-3"\n'
                        '[sweep]\n"fluid.epsilon" = [0.1]\n')
        load_study(path)
    with pytest.raises(StudyError, match="no such file"):
        load_study(tmp_path / "missing.toml")
    with pytest.raises(StudyError, match="name = 'a b': must be a name"):
        load_study(_named(tmp_path, "a b"))


def _named(folder, name):
    path = folder / "named.toml"
    path.write_text(f'name = "{name}"\nbase = "drop-ptt"\n[sweep]\n"fluid.epsilon" = [0.1]\n')
    return path


def test_run_writes_folders_and_summary(ran):
    study, result, out = ran
    assert result.ran == NAMES and result.skipped == [] and result.failed == []
    for name in NAMES:
        meta = json.loads((out / name / "run.json").read_text())
        assert meta["status"] == "completed"
        case = tomllib.loads((out / name / "case.toml").read_text())
        assert case["numerics"]["threads"] == 1          # given in the study: kept
    with open(out / "summary.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["case"] for r in rows] == NAMES
    assert [float(r["fluid.lambda1"]) for r in rows] == [0.02, 0.04]
    for r in rows:
        assert r["status"] == "completed" and r["action"] == "ran"
        # the drop has barely touched down: its continuum width (vesph.widths: the outer extent
        # averaged over the azimuth, + dx) is about D on the shell packing
        assert 0.97 <= float(r["max_width_D"]) < 1.1
        assert 0.0 <= float(r["T_max"]) <= 0.1 + 1e-9          # T = t V / D, t_end = 0.002 s
        assert r["min_width_D"] == "" and r["S"] == ""         # no contraction yet: empty
        assert 0.9 < float(r["final_height_D"]) < 1.15
        assert float(r["clump_fraction"]) == 0.0                # just touched down: no clumps
        assert float(r["loop_s"]) > 0 and float(r["fluid_particle_steps_per_s"]) > 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["swept"] == ["fluid.lambda1"]
    assert summary["rows"][0]["S"] is None and summary["rows"][1]["case"] == NAMES[1]


def test_rerun_skips_completed_cases(ran):
    study, _, out = ran
    before = {n: (out / n / "run.json").stat().st_mtime_ns for n in NAMES}
    result = run_study(study, out, workers=1, progress=False)
    assert result.ran == [] and result.skipped == NAMES
    assert {n: (out / n / "run.json").stat().st_mtime_ns for n in NAMES} == before
    with open(out / "summary.csv", newline="") as fh:
        assert [r["action"] for r in csv.DictReader(fh)] == ["skipped", "skipped"]


def test_rerun_redoes_only_an_unfinished_case(ran):
    study, _, out = ran
    keep = (out / NAMES[0] / "run.json").stat().st_mtime_ns
    (out / NAMES[1] / "run.json").unlink()        # as if killed before it finished
    result = run_study(study, out, workers=1, progress=False)
    assert result.ran == [NAMES[1]] and result.skipped == [NAMES[0]]
    assert (out / NAMES[0] / "run.json").stat().st_mtime_ns == keep
    assert json.loads((out / NAMES[1] / "run.json").read_text())["status"] == "completed"


def test_changed_case_is_rerun_but_not_for_threads(tmp_path, ran):
    out = tmp_path / "copy"
    shutil.copytree(ran[2], out)                  # the shared folder stays as it was
    # another thread count is the same case (results do not depend on it): skipped
    s = load_study(write_study(tmp_path, set_=[*NO_THREADS, "numerics.threads=2"]))
    assert run_study(s, out, workers=1, progress=False).skipped == NAMES
    # another dx is another case: rerun (with force) into the same folders
    s = load_study(write_study(tmp_path, body='[sweep]\n"fluid.lambda1" = [0.04]\n',
                               set_=[*TINY_SET, "numerics.sound_speed=13"]))
    (out / NAMES[1]).mkdir(exist_ok=True)
    result = run_study(s, out, workers=1, progress=False)
    assert result.ran == [NAMES[1]]
    assert "sound_speed = 13.0" in (out / NAMES[1] / "case.toml").read_text()


def test_failed_case_is_recorded_not_fatal(tmp_path):
    study = load_study(write_study(tmp_path))
    out = tmp_path / "out"
    out.mkdir()
    (out / NAMES[0]).write_text("a file where the run folder should be")
    result = run_study(study, out, workers=1, progress=False)
    assert result.ran == NAMES and result.failed == [NAMES[0]]
    with open(out / "summary.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert rows[0]["status"] == "not run" and "not a folder" in rows[0]["error"]
    assert rows[1]["status"] == "completed"


def test_workers_2_runs_in_processes(tmp_path):
    study = load_study(write_study(tmp_path, set_=NO_THREADS))
    result = run_study(study, tmp_path / "out", workers=2, progress=False)
    assert sorted(result.ran) == NAMES and result.failed == []
    for name in NAMES:
        case = tomllib.loads((tmp_path / "out" / name / "case.toml").read_text())
        assert case["numerics"]["threads"] == max(1, _cpus() // 2)


def test_dask_local_cluster(tmp_path):
    distributed = pytest.importorskip("distributed")
    study = load_study(write_study(tmp_path))
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        result = run_study(study, tmp_path / "out", dask_address=cluster.scheduler_address,
                           progress=False)
    assert sorted(result.ran) == NAMES and result.failed == []


def test_dask_missing_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)     # import distributed -> ImportError
    study = load_study(write_study(tmp_path))
    with pytest.raises(StudyError, match=r"needs dask.distributed: pip install 'vesph\[study\]'"):
        run_study(study, tmp_path / "out", dask_address="tcp://127.0.0.1:1", progress=False)


def test_cli_study_and_plot(ran, tmp_path):
    study, _, out = ran
    runner = CliRunner()
    r = runner.invoke(app, ["study", str(study.path), "--out", str(out), "--quiet"])
    assert r.exit_code == 0, r.output
    assert "0 ran, 2 skipped" in r.stdout
    r = runner.invoke(app, ["study", str(study.path), "--out", str(out)])     # not quiet
    assert r.exit_code == 0, r.output
    said = (r.stdout + r.stderr).splitlines()
    assert sum("0 ran, 2 skipped, 0 not completed" in line for line in said) == 1, said
    r = runner.invoke(app, ["plot", str(out), "--top-view-T", "0.05,0.1"])
    assert r.exit_code == 0, r.output
    printed = [line for line in r.stdout.splitlines() if line.strip()]
    expected = ["width_height.png", "isotropy.png", "S_vs_fluid.lambda1.png",
                *(f"top_view_{n}.png" for n in NAMES)]
    assert [os.path.basename(p) for p in printed] == expected
    for p in printed:
        assert os.path.getsize(p) > 1000 and open(p, "rb").read(4) == b"\x89PNG"
    # a run folder: its own history plot and top view, with a reference curve
    ref = tmp_path / "ref.txt"
    ref.write_text("# T width/D\n0 1.0\n0.1 1.05\n")
    r = runner.invoke(app, ["plot", str(out / NAMES[0]), "--reference", str(ref)])
    assert r.exit_code == 0, r.output
    assert [os.path.basename(p) for p in r.stdout.split()] == ["width_height.png", "isotropy.png",
                                                               "top_view.png"]
    assert (out / NAMES[0] / "top_view.png").stat().st_size > 1000


def test_cli_errors_are_one_line(tmp_path):
    runner = CliRunner()
    r = runner.invoke(app, ["study", str(write_study(tmp_path, "[sweep]\n"))])
    assert r.exit_code == 2
    assert r.stderr.strip().startswith("vesph: error: ") and "[sweep] is empty" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    r = runner.invoke(app, ["plot", str(tmp_path / "nothing")])
    assert r.exit_code == 2 and "not a run or study folder" in r.stderr
    r = runner.invoke(app, ["plot", str(tmp_path), "--top-view-T", "x"])
    assert r.exit_code == 2 and "--top-view-T" in r.stderr


def test_shipped_fig6_study_loads():
    from pathlib import Path

    s = load_study(Path(__file__).parent.parent / "studies" / "fig6-epsilon.toml")
    assert s.swept == ["fluid.epsilon"]
    assert [c.fluid.epsilon for c in s.cases] == [0.01, 0.1, 0.25, 0.5, 0.75, 1.0]
    assert all(c.fluid.model == "ptt" and c.numerics.dx == 1e-3 and c.run.t_end == 0.2
               for c in s.cases)
    assert s.cases[2].name == "fig6-epsilon-fluid.epsilon_0.25"


def test_vtu_reader_round_trip(tmp_path):
    import numpy as np

    from vesph.output import RunFolder
    from vesph.vtu import nearest_snapshot, read_pvd, read_vtu

    rng = np.random.default_rng(1)
    fields = {"x": rng.random((7, 3)), "velocity": rng.random((7, 3)), "density": rng.random(7),
              "tau": rng.random((7, 6)), "kind": np.arange(7, dtype=np.int32) % 3}
    with RunFolder(tmp_path) as rf:
        rf.write_snapshot(0, 0.0, fields)
        rf.write_snapshot(10, 1e-3, fields)
    snaps = read_pvd(tmp_path)
    assert [t for t, _ in snaps] == [0.0, 1e-3]
    assert nearest_snapshot(snaps, 8e-4)[1].name == "snap_000010.vtu"
    got = read_vtu(snaps[1][1])
    np.testing.assert_array_equal(got["x"], fields["x"])
    np.testing.assert_array_equal(got["velocity"], fields["velocity"])
    np.testing.assert_array_equal(got["density"], fields["density"])
    np.testing.assert_array_equal(got["tau_xz"], fields["tau"][:, 4])
    np.testing.assert_array_equal(got["kind"], fields["kind"])


@pytest.mark.slow
def test_killed_study_resumes_the_interrupted_case(tmp_path):
    """`vesph study` killed (SIGKILL) mid-case, then run again: the completed case is skipped, the
    interrupted one continues from its checkpoint (action "resumed") and ends bit for bit like an
    uninterrupted run of the same case (history rows, wall_s column aside)."""
    import signal
    import subprocess

    import h5py

    run_set = ["numerics.dx=2e-3", "drop.center=[0,0,0.0125]", "numerics.threads=1",
               "run.t_end=0.003", "run.output_every=1e-4", "run.snapshot_every=1e-3",
               "run.checkpoint_every=2e-4"]           # 300 steps, a checkpoint every 20
    path = write_study(tmp_path, body='[sweep]\n"fluid.lambda1" = [0.02]\n', set_=run_set)
    out = tmp_path / "out"
    name = "tiny-fluid.lambda1_0.02"
    ckpt = out / name / "checkpoint.h5"

    def step():
        try:
            with h5py.File(ckpt, "r") as f:
                return int(f.attrs["step"])
        except (OSError, KeyError):
            return -1

    # the test hook of vesph._testhooks: the study's process SIGKILLs itself after step 150
    proc = subprocess.run([sys.executable, "-m", "vesph.cli", "study", str(path), "--out",
                           str(out), "--quiet"], capture_output=True, timeout=120,
                          env={**os.environ, "VESPH_TEST_KILL_AT_STEP": "150"})
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    assert step() == 140
    result = run_study(load_study(path), out, workers=1, progress=False)
    assert result.ran == [name] and result.failed == []
    row = result.rows[0]
    assert row["action"] == "resumed" and row["status"] == "completed"
    meta = json.loads((out / name / "run.json").read_text())
    assert meta["status"] == "completed" and len(meta["resumes"]) == 1

    ref = run_study(load_study(path), tmp_path / "ref", workers=1, progress=False)
    assert ref.rows[0]["action"] == "ran"

    def rows(folder):      # every column but wall_s
        lines = (folder / name / "history.csv").read_text().splitlines()
        k = lines[0].split(",").index("wall_s")
        return [ln.split(",")[:k] + ln.split(",")[k + 1:] for ln in lines]
    assert rows(out) == rows(tmp_path / "ref")


def _fake_run(folder, snapshot_T):
    """A run folder of the drop-oldroyd-b case (D = 0.02 m, V = 1 m/s: t = 0.02 T) with a short
    history and a snapshot at each T of ``snapshot_T``, the fluid a small cube at height T mm."""
    import numpy as np

    from vesph.case import case_to_toml, load_case
    from vesph.output import HISTORY_COLUMNS, RunFolder

    x = np.stack(np.meshgrid(*[np.arange(3) * 1e-3] * 3), -1).reshape(-1, 3)
    with RunFolder(folder) as rf:
        rf.write_case(case_to_toml(load_case("drop-oldroyd-b")))
        for k, T in enumerate(snapshot_T):
            row = dict.fromkeys(HISTORY_COLUMNS, 0.0)
            row.update(step=k, t=0.02 * T, T=T, width_x=0.02, height=0.02)
            rf.append_history(row)
            rf.write_snapshot(k, 0.02 * T, {"x": x + [0, 0, T * 1e-3],
                                            "kind": np.zeros(len(x), np.int32)})


def test_top_view_past_the_run_end_draws_the_last_snapshot_once(tmp_path, monkeypatch):
    """A run that ends at T = 4, top views asked at 2.5, 3, 5, 10: three panels (T = 2.5, 3 and
    one T = 4 panel for 5 and 10, not one per asked T), and a note on stderr naming 5 and 10."""
    import matplotlib.axes

    _fake_run(tmp_path, [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0])
    titles = []
    real = matplotlib.axes.Axes.set_title
    monkeypatch.setattr(matplotlib.axes.Axes, "set_title",
                        lambda ax, text, *a, **k: (titles.append(text), real(ax, text, *a, **k))[1])
    r = CliRunner().invoke(app, ["plot", str(tmp_path), "--top-view-T", "2.5,3,5,10"])
    assert r.exit_code == 0, r.output
    assert [os.path.basename(p) for p in r.stdout.split()] == ["width_height.png", "isotropy.png",
                                                              "top_view.png"]
    panels = [t for t in titles if t.startswith("T = ")]
    assert [t.split(", clumped")[0] for t in panels] == ["T = 2.5", "T = 3", "T = 4 (asked 5, 10)"]
    notes = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(notes) == 1 and notes[0].startswith("vesph: note: ")
    assert "T = 5, 10: past the run's last snapshot, T = 4" in notes[0]
    # asked within the run: one panel each, no note
    titles.clear()
    r = CliRunner().invoke(app, ["plot", str(tmp_path), "--top-view-T", "1,4"])
    assert r.exit_code == 0 and r.stderr.strip() == ""
    assert [t.split(", clumped")[0] for t in titles if t.startswith("T = ")] == ["T = 1", "T = 4"]
