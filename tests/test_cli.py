"""Tests of the `vesph` command line (vesph.cli.app): presets, show, info, run's error paths."""

import tomllib

import pytest
from typer.testing import CliRunner

from vesph.cli import app

PRESETS = ["drop-fene-p", "drop-giesekus", "drop-newtonian", "drop-oldroyd-b", "drop-ptt",
           "drop-ptt-capillary"]
# a run that, if it ever started by mistake, would be over in a fraction of a second
TINY = ["--set", "numerics.dx=2e-3", "--set", "drop.center=[0,0,0.0125]",
        "--set", "run.t_end=0.0001", "--set", "run.output_every=0.0001"]


@pytest.fixture
def cli():
    runner = CliRunner()

    def invoke(*args):
        result = runner.invoke(app, list(args))
        # no error path may crash: an uncaught exception would print a traceback in a terminal
        # (CliRunner catches it into result.exception instead); and no traceback text either
        assert result.exception is None or isinstance(result.exception, SystemExit), \
            repr(result.exception)
        assert "Traceback" not in result.output
        assert "Traceback" not in (result.stderr or "")
        return result

    return invoke


def _error_line(result) -> str:
    """The error message on stderr: exactly one line starting 'vesph: error:'."""
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("vesph: error: ")
    return lines[0]


def test_presets_lists_them(cli):
    r = cli("presets")
    assert r.exit_code == 0
    names = [ln.split()[0] for ln in r.stdout.splitlines() if ln.strip()]
    assert names == PRESETS
    # and each line says its model
    lines = {ln.split()[0]: ln for ln in r.stdout.splitlines() if ln.strip()}
    assert "ptt" in lines["drop-ptt"] and "epsilon 0.25" in lines["drop-ptt"]
    assert "giesekus" in lines["drop-giesekus"] and "alpha 0.1" in lines["drop-giesekus"]
    assert "fene-p" in lines["drop-fene-p"] and "L2 100" in lines["drop-fene-p"]


def test_show_prints_loadable_toml(cli):
    r = cli("show", "drop-ptt")
    assert r.exit_code == 0
    data = tomllib.loads(r.stdout)
    assert data["fluid"]["model"] == "ptt"
    assert data["fluid"]["epsilon"] == 0.25
    assert data["name"] == "drop-ptt"


def test_show_unknown_preset(cli):
    r = cli("show", "drop-pt")
    assert r.exit_code == 2
    line = _error_line(r)
    assert "drop-pt" in line and "did you mean 'drop-ptt'" in line


def test_info_prints_the_paper_counts(cli):
    # the paper's counts are those of its cubic lattice (the vesph scheme packs the drop in
    # shells: round(V_sphere / dx^3) = 268,083 fluid particles)
    r = cli("info", "drop-oldroyd-b", "--set", "numerics.packing=lattice")
    assert r.exit_code == 0
    for number in ("267761", "58081", "174243", "500085"):
        assert number in r.stdout
    assert "fluid 267761" in r.stdout and "total 500085" in r.stdout
    r = cli("info", "drop-oldroyd-b")
    assert r.exit_code == 0
    assert "fluid 268083" in r.stdout and "total 500407" in r.stdout


def test_info_prints_the_wetting_only_with_surface_tension(cli):
    # a user checking a wetting case sees sigma and how the contact angle acts, beside We and Oh
    r = cli("info", "drop-newtonian", "--set", "fluid.surface_tension=0.07", "--set",
            "wall.contact_angle=150", "--set", "wall.contact_angle_model=static", "--set",
            "wall.contact_angle_method=colour")
    assert r.exit_code == 0
    assert "sigma 0.07 N/m   contact angle 150 deg (static, colour)" in r.stdout
    lines = r.stdout.splitlines()
    assert lines[3].startswith("  numbers") and lines[4].startswith("  surface")
    r = cli("info", "drop-newtonian")
    assert r.exit_code == 0 and "contact angle" not in r.stdout


def test_info_typo_key(cli):
    r = cli("info", "drop-oldroyd-b", "--set", "numerics.dxx=1e-3")
    assert r.exit_code == 2
    line = _error_line(r)
    assert "dxx" in line
    assert "did you mean" in line and "'dx'" in line
    assert r.stdout == ""


def test_bad_model_names_the_allowed_values(cli):
    for command in ("info", "run"):
        r = cli(command, "drop-oldroyd-b", "--set", "fluid.model=maxwell", *TINY)
        assert r.exit_code == 2, command
        line = _error_line(r)
        assert "maxwell" in line
        for allowed in ("'newtonian'", "'oldroyd-b'", "'ptt'"):
            assert allowed in line


def test_run_into_non_empty_folder_needs_force(cli, tmp_path):
    out = tmp_path / "existing"
    out.mkdir()
    keep = out / "notes.txt"
    keep.write_text("mine")
    r = cli("run", "drop-oldroyd-b", *TINY, "--out", str(out), "--quiet")
    assert r.exit_code != 0
    line = _error_line(r)
    assert str(out) in line and "--force" in line
    # nothing was written or removed
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]
    assert keep.read_text() == "mine"


def test_unknown_case_source(cli, tmp_path):
    r = cli("info", str(tmp_path / "missing.toml"))
    assert r.exit_code == 2
    assert "no such file" in _error_line(r)


def test_help_keeps_square_brackets():
    """typer renders --help with rich markup, where "[sweep]" is a style tag and vanishes: every
    bracketed word in a command's help text ("[sweep]", "[[case]]", "vesph[study]") must show."""
    import re

    import typer.main

    runner = CliRunner()
    r = runner.invoke(app, ["study", "--help"], env={"COLUMNS": "250"})
    assert r.exit_code == 0, r.output
    for token in ("[sweep]", "[[case]]", "'vesph[study]'"):
        assert token in r.stdout, token
    for name, command in typer.main.get_command(app).commands.items():
        texts = [command.help or ""] + [getattr(p, "help", None) or "" for p in command.params]
        tokens = {t for text in texts for t in re.findall(r"\[+[\w.-]+\]+", text.replace("\\[", "["))}
        if not tokens:
            continue
        shown = runner.invoke(app, [name, "--help"], env={"COLUMNS": "250"}).stdout
        assert all(t in shown for t in tokens), (name, sorted(t for t in tokens if t not in shown))


def test_run_of_an_empty_case_file_is_one_line(cli, tmp_path):
    """`vesph run empty.toml` would start the paper's 500,085-particle drop: refused at once."""
    path = tmp_path / "empty.toml"
    path.write_text('name = "empty"\n')
    r = cli("run", str(path), "--out", str(tmp_path / "run"))
    assert r.exit_code == 2
    line = _error_line(r)
    assert "sets no key" in line and "vesph show" in line and "vesph presets" in line
    assert not (tmp_path / "run").exists()
