"""vesph fit: a tiny fit end to end, resumption after a stop, failures, and the bad-input messages.

The fits run a tiny PTT drop (dx = 2.5e-3, 257 fluid particles, a narrow wall, the drop just
above it, 1,200 steps) in this process (workers = 1) so that numba compiles once.
"""

import json
import math
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from vesph import widths
from vesph.cli import app
from vesph.fit import FIT_CURVE_PNG, FIT_JSON, FIT_LOSS_PNG, FitError, load_fit, run_fit
from vesph.fit_data import read_curve
from vesph.fit_loss import LossError, curve_loss
from vesph.fit_optimiser import OptimiserMissing, told_loss

TINY_SET = ["numerics.dx=2.5e-3", "wall.half_width=0.0125", "drop.center=[0.0, 0.0, 0.0135]",
            "run.t_end=0.012", "run.output_every=5e-4", "run.snapshot_every=0.012",
            "run.checkpoint_every=0.012", "numerics.threads=1"]


def _curve(path: Path, n=25, header="T,width_D", rows=None):
    """A made-up spreading curve: width/D rising from 1 after T = 0.17 (the tiny drop's impact)."""
    if rows is None:
        T = np.linspace(0.0, 0.6, n)
        w = 1.0 + 0.9 * np.clip(T - 0.17, 0, None)
        rows = [f"{a:.6g},{b:.6g}" for a, b in zip(T, w)]
    path.write_text(header + "\n" + "\n".join(rows) + "\n", encoding="utf-8")
    return path


def _fit_file(tmp: Path, *, name="tiny", params=None, data=None, loss=None, budget=None,
              extra="", set_=None, curve="curve.csv") -> Path:
    if not (tmp / curve).exists():
        _curve(tmp / curve)
    set_ = TINY_SET if set_ is None else set_
    params = params if params is not None else (
        '[[parameter]]\nkey = "fluid.lambda1"\nmin = 0.005\nmax = 0.08\nscale = "log"\n')
    data = data if data is not None else (
        f'[data]\nfile = "{curve}"\ntime = "T"\ntime_unit = "T"\ndiameter = "width_D"\n'
        'diameter_unit = "D"\n')
    loss = loss if loss is not None else "[loss]\nwindow = [0.2, 0.6]\n"
    budget = budget if budget is not None else "[budget]\nevaluations = 4\nbatch = 2\ninitial = 2\n"
    text = (f'name = "{name}"\nbase = "drop-ptt"\nset = {json.dumps(set_)}\n{extra}\n{data}\n'
            f"{params}\n{loss}\n{budget}")
    path = tmp / "fit.toml"
    path.write_text(text, encoding="utf-8")
    return path


class Stop(Exception):
    pass


@pytest.fixture(scope="module")
def full_fit(tmp_path_factory):
    """The tiny fit run to its end without a stop: 4 evaluations in 2 batches."""
    tmp = tmp_path_factory.mktemp("fit_full")
    fit = load_fit(_fit_file(tmp))
    return fit, run_fit(fit, tmp / "out", progress=False)


def test_tiny_fit_writes_fit_json_and_plots(full_fit):
    fit, result = full_fit
    out = result.out_dir
    info = json.loads((out / FIT_JSON).read_text())
    assert info["complete"] and info["n_evaluations"] == 4 and info["n_failed"] == 0
    losses = [e["loss"] for e in info["evaluations"]]
    assert all(isinstance(v, float) and v > 0 for v in losses)
    assert info["best"]["loss"] == min(losses)
    assert info["loss"]["model_width"] == widths.DEFINITION
    lam = [e["parameters"]["fluid.lambda1"] for e in info["evaluations"]]
    assert all(0.005 <= v <= 0.08 for v in lam) and len(set(lam)) == 4
    unc = info["uncertainty"]
    lo, hi = unc["ranges"]["fluid.lambda1"]
    assert lo <= info["best"]["parameters"]["fluid.lambda1"] <= hi and unc["n"] >= 1
    for e in info["evaluations"]:          # each evaluation is an ordinary run folder
        folder = out / e["run"]
        assert json.loads((folder / "run.json").read_text())["status"] == "completed"
        assert f"lambda1 = {lam[e['index']]!r}" in (folder / "case.toml").read_text()
    assert (out / FIT_CURVE_PNG).stat().st_size > 1000 and (out / FIT_LOSS_PNG).stat().st_size > 1000
    assert (out / "summary.csv").is_file()     # the study runner's summary of the evaluations


@pytest.mark.slow
def test_stopped_fit_resumes_without_rerunning(full_fit, tmp_path):
    """Stopped after its first batch (as a kill between batches would), the fit run again skips
    the two completed evaluations and proposes the very points of an uninterrupted fit."""
    _, full = full_fit
    fit = load_fit(_fit_file(tmp_path))

    def stop(rows):
        raise Stop

    with pytest.raises(Stop):
        run_fit(fit, tmp_path / "out", progress=False, after_batch=stop)
    first = json.loads((tmp_path / "out" / FIT_JSON).read_text())
    assert not first["complete"] and first["n_evaluations"] == 2
    mtimes = {e["run"]: (tmp_path / "out" / e["run"] / "run.json").stat().st_mtime_ns
              for e in first["evaluations"]}
    again = run_fit(load_fit(tmp_path / "fit.toml"), tmp_path / "out", progress=False)
    assert again.skipped == list(mtimes) and len(again.ran) == 2
    for run, mtime in mtimes.items():
        assert (tmp_path / "out" / run / "run.json").stat().st_mtime_ns == mtime
    assert [e["parameters"] for e in again.evaluations] == [e["parameters"] for e in full.evaluations]
    assert [e["loss"] for e in again.evaluations] == [e["loss"] for e in full.evaluations]
    assert [e["action"] for e in again.evaluations] == ["skipped", "skipped", "ran", "ran"]


def test_killed_mid_run_evaluation_is_resumed(full_fit, tmp_path):
    """An evaluation left 'running' with a checkpoint (a kill -9 mid-run) is continued from it."""
    import shutil

    _, full = full_fit
    # the first batch of the same fit (the same seed and initial design: the same two points)
    two = "[budget]\nevaluations = 2\nbatch = 2\ninitial = 2\n"
    fit = load_fit(_fit_file(tmp_path, budget=two))
    out = tmp_path / "out"
    out.mkdir()
    for e in full.evaluations[:1]:          # the first completed, copied from the full fit
        shutil.copytree(full.out_dir / e["run"], out / e["run"])
    run = full.evaluations[1]["run"]      # the second as a kill leaves it: status running
    shutil.copytree(full.out_dir / run, out / run)
    meta = json.loads((out / run / "run.json").read_text())
    meta["status"] = "running"
    (out / run / "run.json").write_text(json.dumps(meta))
    res = run_fit(fit, out, progress=False)
    actions = [e["action"] for e in res.evaluations]
    assert actions[0] == "skipped" and actions[1] == "resumed"
    assert [e["loss"] for e in res.evaluations] == [e["loss"] for e in full.evaluations[:2]]


def test_blow_up_is_a_recorded_failure(tmp_path):
    """Every evaluation blows up (dt 6-9 times the acoustic bound): recorded, not raised; the CLI
    exits 3 with one line."""
    params = '[[parameter]]\nkey = "numerics.dt"\nmin = 7e-4\nmax = 1.1e-3\nscale = "linear"\n'
    path = _fit_file(tmp_path, params=params,
                     budget="[budget]\nevaluations = 2\nbatch = 2\ninitial = 2\n")
    result = run_fit(load_fit(path), tmp_path / "out", progress=False)
    assert result.best is None and len(result.failed) == 2
    info = json.loads((tmp_path / "out" / FIT_JSON).read_text())
    assert all(e["loss"] is None and e["status"] == "failed" and e["error"]
               for e in info["evaluations"])
    r = CliRunner().invoke(app, ["fit", str(path), "--out", str(tmp_path / "out"), "--quiet"])
    assert r.exit_code == 3 and "no evaluation completed" in r.stderr


def test_told_loss_penalises_failures():
    assert told_loss([None, 0.2, math.inf, 0.5, None]) == [1.0, 0.2, 0.4, 0.5, 1.0]


def test_loss_definition():
    T = np.linspace(0, 5, 51)
    w = 1 + 0.1 * T
    assert curve_loss(T, w, T, w, None, (1, 4)) == 0.0
    assert curve_loss(T, w + 0.03, T, w, None, (1, 4)) == pytest.approx(0.03)
    sig = np.full(T.size, 0.01)
    assert curve_loss(T, w + 0.03, T, w, sig, (1, 4)) == pytest.approx(3.0)
    with pytest.raises(LossError, match="ends at T = 3"):
        curve_loss(T[:31], w[:31], T, w, None, (1, 4))


def test_curve_units(tmp_path):
    p = tmp_path / "c.csv"
    p.write_text("# a comment\nt_s,d_m,err\n0.01,0.02,0.001\n0.02,0.03,0.001\n0.03,0.035,0.002\n")
    c = read_curve(p, "t_s", "s", "d_m", "m", D=0.02, V=1.0, uncertainty="err")
    assert np.allclose(c.T, [0.5, 1.0, 1.5]) and np.allclose(c.width_D, [1.0, 1.5, 1.75])
    assert np.allclose(c.sigma_D, [0.05, 0.05, 0.1])


# --- bad input: one line naming the file and the field ------------------------

def _msg(tmp_path, **kw) -> str:
    with pytest.raises(FitError) as info:
        load_fit(_fit_file(tmp_path, **kw))
    text = str(info.value)
    assert "\n" not in text
    return text


@pytest.mark.parametrize("kw, expected", [
    ({"extra": 'colour = "red"'}, "unknown key 'colour'"),
    ({"budget": "[budget]\nevalutions = 4\n"}, "[budget] unknown key 'evalutions'; allowed: "
                                                "evaluations"),
    ({"budget": "[budget]\nevaluations = 0\n"}, "[budget] evaluations = 0: must be >= 1"),
    ({"budget": "[budget]\nevaluations = 2\nbatch = 3\n"}, "[budget] batch = 3: must be <= "
                                                          "evaluations"),
    ({"budget": '[budget]\nevaluations = 2\nmethod = "cmaes"\n'}, "[budget] method = 'cmaes': "
                                                                  "must be one of 'gp' or 'tpe'"),
    ({"params": '[[parameter]]\nkey = "fluid.lambda1"\nmin = 0.08\nmax = 0.005\n'},
     "[[parameter]] #1 (fluid.lambda1) min = 0.08, max = 0.005: the bounds are reversed"),
    ({"params": '[[parameter]]\nkey = "fluid.lamda1"\nmin = 0.005\nmax = 0.08\n'},
     "[[parameter]] #1 key = 'fluid.lamda1': not a case key"),
    ({"params": '[[parameter]]\nkey = "fluid.epsilon"\nmin = -0.1\nmax = 0.5\n'
                'scale = "linear"\n'},
     "[[parameter]] #1 (fluid.epsilon) min = -0.1: the case refuses it: [fluid] epsilon = -0.1: "
     "must be >= 0"),
    ({"params": '[[parameter]]\nkey = "fluid.epsilon"\nmin = 0\nmax = 0.5\n'},
     "scale 'log' needs bounds > 0"),
    ({"params": '[[parameter]]\nkey = "fluid.lambda1"\nmin = 0.005\nmax = 0.08\nscale = "ln"\n'},
     "[[parameter]] #1 scale = 'ln': must be one of 'log' or 'linear'"),
    ({"params": '[[parameter]]\nkey = "fluid.lambda1"\nmax = 0.08\n'},
     "[[parameter]] #1 missing key 'min'"),
    ({"params": ""}, "missing table [parameter]"),
    ({"data": ""}, "missing table [data]"),
    ({"loss": "[loss]\nwindow = [0.2, 3.0]\n"}, "[loss] window = [0.2, 3.0]: ends after the "
                                                "case's run.t_end"),
    ({"loss": "[loss]\nwindow = [0.6, 0.2]\n"}, "[loss] window = [0.6, 0.2]: must be"),
    ({"loss": "[loss]\nwindow = [0.2, 0.205]\n"}, "of the curve's points (T 0 to 0.6); it needs at least 3"),
    ({"data": '[data]\nfile = "curve.csv"\ntime = "T"\ntime_unit = "ms"\ndiameter = "width_D"\n'
              'diameter_unit = "D"\n'}, "[data] time_unit = 'ms': must be one of 's' or 'T'"),
    ({"data": '[data]\nfile = "curve.csv"\ntime = "time"\ntime_unit = "T"\ndiameter = "width_D"\n'
              'diameter_unit = "D"\n'}, "no column 'time' (named by [data] time); the file's "
                                        "columns: 'T', 'width_D'"),
    ({"data": '[data]\nfile = "nope.csv"\ntime = "T"\ntime_unit = "T"\ndiameter = "width_D"\n'
              'diameter_unit = "D"\n'}, "nope.csv: no such file"),
])
def test_bad_fit_file(tmp_path, kw, expected):
    assert expected in _msg(tmp_path, **kw)


def test_bad_base_value(tmp_path):
    text = _msg(tmp_path, set_=["numerics.dx=-1"])
    assert "set item 'numerics.dx=-1'" in text and "must be > 0" in text


@pytest.mark.parametrize("content, expected", [
    ("T,width_D\n0,1\n0.1,1\n", "too short: 2 rows; a curve needs at least 3"),
    ("T,width_D\n0,1\n0.2,1\n0.1,1.1\n0.3,1.2\n", "column 'T' is not increasing: line 4 has 0.1 "
                                                  "after 0.2"),
    ("T,width_D\n0,1\n0.2,1\n0.2,1.1\n", "not increasing"),
    ("T,width_D\n0,1\n0.2,abc\n0.3,1.2\n", "line 3, column 'width_D' = 'abc': must be a number"),
    ("T,width_D\n0,1\n0.2,-1\n0.3,1.2\n", "a diameter must be > 0"),
    ("", "empty"),
    (b"\xff\xfe\x00garbage", "not a UTF-8 text file"),
])
def test_bad_curve(tmp_path, content, expected):
    p = tmp_path / "curve.csv"
    if isinstance(content, bytes):
        p.write_bytes(content)
    else:
        p.write_text(content)
    text = _msg(tmp_path)
    assert expected in text and "curve.csv" in text


def test_curve_is_a_directory(tmp_path):
    (tmp_path / "curve.csv").mkdir()
    assert "is a directory" in _msg(tmp_path)


def test_bad_fit_file_on_the_command_line(tmp_path):
    path = _fit_file(tmp_path, extra='colour = "red"')
    r = CliRunner().invoke(app, ["fit", str(path)])
    assert r.exit_code == 2
    assert r.stderr.startswith("vesph: error: ") and r.stderr.count("\n") == 1
    assert "unknown key 'colour'" in r.stderr


def test_missing_optimiser_library(tmp_path, monkeypatch):
    """Without bayesian-optimization the fit stops with one line naming the extra."""
    monkeypatch.setitem(sys.modules, "bayes_opt", None)     # import bayes_opt raises ImportError
    path = _fit_file(tmp_path, budget="[budget]\nevaluations = 4\nbatch = 2\ninitial = 2\n")
    fit = load_fit(path)
    from vesph.fit_optimiser import propose

    with pytest.raises(OptimiserMissing, match=r'pip install "vesph\[fit\]"'):
        propose("gp", fit.params, [[0.01], [0.02]], [0.1, 0.2], 2, 0, 1, 2)
    r = CliRunner().invoke(app, ["fit", str(path), "--out", str(tmp_path / "o"), "--quiet"])
    assert r.exit_code == 2 and 'pip install "vesph[fit]"' in r.stderr


@pytest.mark.parametrize("method", ["gp", "tpe"])
def test_proposals_are_reproducible_and_within_bounds(tmp_path, method):
    """The same evaluations on disk give the same next batch (what resuming relies on)."""
    from vesph.fit_optimiser import propose

    params = '[[parameter]]\nkey = "fluid.lambda1"\nmin = 0.005\nmax = 0.08\n' \
             '[[parameter]]\nkey = "fluid.epsilon"\nmin = 0.01\nmax = 1.0\nscale = "linear"\n'
    fit = load_fit(_fit_file(tmp_path, params=params))
    done = propose(method, fit.params, [], [], 4, 3, 0, 4)
    losses = [0.3, None, 0.1, 0.2]               # a failure among them
    a = propose(method, fit.params, done, losses, 2, 3, 2, 4)
    b = propose(method, fit.params, done, losses, 2, 3, 2, 4)
    assert a == b and a[0] != a[1]
    for x in done + a:
        assert 0.005 <= x[0] <= 0.08 and 0.01 <= x[1] <= 1.0


@pytest.mark.slow
def test_kill_9_after_first_batch_then_rerun_on_the_command_line(full_fit, tmp_path):
    """A real SIGKILL of the fit's process right after its first batch (no clean-up runs), then
    `vesph fit` again: the two completed runs are skipped, the fit ends as an unstopped one."""
    import os
    import subprocess

    _, full = full_fit
    path = _fit_file(tmp_path)
    out = tmp_path / "out"
    script = textwrap.dedent(f"""
        import os, signal
        from vesph.fit import load_fit, run_fit
        run_fit(load_fit({str(path)!r}), {str(out)!r}, progress=False,
                after_batch=lambda rows: os.kill(os.getpid(), signal.SIGKILL))
    """)
    proc = subprocess.run([sys.executable, "-c", script], env=dict(os.environ), timeout=600)
    assert proc.returncode == -9
    assert json.loads((out / FIT_JSON).read_text())["n_evaluations"] == 2
    r = CliRunner().invoke(app, ["fit", str(path), "--out", str(out), "--quiet"])
    assert r.exit_code == 0, r.output
    assert "2 ran, 2 skipped, 0 failed" in r.output
    info = json.loads((out / FIT_JSON).read_text())
    assert [e["action"] for e in info["evaluations"]] == ["skipped", "skipped", "ran", "ran"]
    assert [e["parameters"] for e in info["evaluations"]] == [e["parameters"] for e in full.evaluations]
