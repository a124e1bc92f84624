"""Tests of vesph.case: presets, round trips, overrides, error messages, fuzzing."""

import copy
import tomllib

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vesph.case import (
    Case,
    CaseError,
    Drop,
    Fluid,
    Numerics,
    Run,
    Wall,
    case_from_dict,
    case_to_dict,
    case_to_toml,
    load_case,
    preset_names,
    preset_text,
)

PRESETS = ["drop-fene-p", "drop-giesekus", "drop-newtonian", "drop-oldroyd-b", "drop-ptt",
           "drop-ptt-capillary"]
SECTIONS = {"fluid": Fluid, "drop": Drop, "wall": Wall, "numerics": Numerics, "run": Run}


def error_of(source="drop-oldroyd-b", overrides=()) -> str:
    with pytest.raises(CaseError) as info:
        load_case(source, overrides)
    message = str(info.value)
    assert "\n" not in message
    return message


def write(tmp_path, text: str, name: str = "case.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


# --- presets and round trips -------------------------------------------------


def test_preset_names():
    assert preset_names() == PRESETS


@pytest.mark.parametrize("name", PRESETS)
def test_preset_round_trips(name, tmp_path):
    case = load_case(name)
    assert case.name == name
    text = case_to_toml(case)
    assert load_case(write(tmp_path, text)) == case
    assert case_from_dict(tomllib.loads(text)) == case
    assert case_from_dict(case_to_dict(case)) == case


PAPER_PRESETS = [p for p in PRESETS if p != "drop-ptt-capillary"]   # the paper's drop


@pytest.mark.parametrize("name", PAPER_PRESETS)
def test_preset_paper_values(name):
    case = load_case(name)
    assert case.fluid.rho0 == 1000.0
    assert (case.fluid.eta_s, case.fluid.eta_p, case.fluid.lambda1) == (0.4, 3.6, 0.02)
    assert case.fluid.eta_total == pytest.approx(4.0)
    assert case.drop.diameter == 0.02
    assert case.drop.center == (0.0, 0.0, 0.04)
    assert case.drop.velocity == (0.0, 0.0, -1.0)
    assert (case.wall.half_width, case.wall.layers, case.wall.boundary) == (0.03, 3, "improved")
    n = case.numerics
    assert (n.dx, n.h_factor, n.sound_speed, n.dt) == (2.5e-4, 1.5, 12.5, 1e-5)
    assert n.h == pytest.approx(3.75e-4)
    assert (n.artificial_stress_b, n.artificial_stress_n) == (0.5, "paper")
    assert n.gravity == (0.0, 0.0, -9.81)
    assert (case.run.t_end, case.run.output_every, case.run.snapshot_every) == (0.2, 1e-3, 5e-3)


def test_capillary_preset_numbers():
    """drop-ptt-capillary: the numbers its header states."""
    from vesph.info import dimensionless_numbers

    case = load_case("drop-ptt-capillary")
    num = dimensionless_numbers(case)
    assert (round(num["Re"]), round(num["We"]), num["Wi"]) == (40, 33, pytest.approx(2.5))
    assert num["Oh"] == pytest.approx(0.144, abs=5e-4)
    assert case.drop.center[2] - case.drop.diameter / 2 == pytest.approx(2 * case.numerics.dx)


def test_preset_models():
    assert load_case("drop-newtonian").fluid.model == "newtonian"
    oldroyd = load_case("drop-oldroyd-b").fluid
    assert (oldroyd.model, oldroyd.epsilon) == ("oldroyd-b", 0.0)
    ptt = load_case("drop-ptt").fluid
    assert (ptt.model, ptt.epsilon) == ("ptt", 0.25)


@pytest.mark.parametrize("name", PRESETS)
def test_preset_text_is_commented_toml(name):
    text = preset_text(name)
    assert "Xu, Peng & Deng" in text and "10.3879/j.issn.1000-0887.2015.06.006" in text
    assignments = [line for line in text.splitlines() if "=" in line and not line.startswith("#")]
    assert all("#" in line for line in assignments)
    assert tomllib.loads(text)["name"] == name


def test_unknown_preset_text():
    with pytest.raises(CaseError, match="drop-fene-p, drop-giesekus, drop-newtonian, drop-oldroyd-b, drop-ptt, drop-ptt-capillary"):
        preset_text("drop")


def test_defaults_fill_a_minimal_file(tmp_path):
    case = load_case(write(tmp_path, '[fluid]\nmodel = "ptt"\nepsilon = 0.1\n'))
    assert case.name == "case"
    assert case.fluid.epsilon == 0.1
    assert case.numerics == Numerics()
    assert load_case(write(tmp_path, case_to_toml(case), "back.toml")) == case


def test_to_toml_fills_every_key():
    data = tomllib.loads(case_to_toml(Case()))
    for section, model in SECTIONS.items():
        assert set(data[section]) == set(model.model_fields)


# --- overrides -----------------------------------------------------------------


def test_override_numbers_lists_and_strings():
    case = load_case(
        "drop-ptt",
        [
            "numerics.dx=1e-3",
            "wall.layers = 4",
            "drop.center=[0,0,0.03]",
            'numerics.dt="auto"',
            "wall.boundary=fang2006",
            "numerics.artificial_stress_n=paper",
            "name=my-run",
        ],
    )
    assert case.numerics.dx == 1e-3
    assert case.wall.layers == 4
    assert case.drop.center == (0.0, 0.0, 0.03)
    assert case.numerics.dt == "auto"
    assert case.wall.boundary == "fang2006"
    assert case.name == "my-run"


def test_override_bare_word_auto():
    assert load_case("drop-ptt", ["numerics.dt=auto"]).numerics.dt == "auto"
    numerics = load_case("drop-ptt", ["numerics.artificial_stress_n=4"]).numerics
    assert numerics.artificial_stress_n == 4.0


def test_override_later_wins():
    assert load_case("drop-ptt", ["fluid.eta_s=1", "fluid.eta_s=2"]).fluid.eta_s == 2.0


def test_override_adds_a_missing_section(tmp_path):
    case = load_case(write(tmp_path, 'name = "x"\n[fluid]\nmodel = "ptt"\n'), ["run.t_end=0.1"])
    assert case.run.t_end == 0.1 and case.fluid.model == "ptt"


def test_override_unknown_key_suggests():
    message = error_of(overrides=["fluid.eta_solvent=1"])
    assert message.startswith("--set fluid.eta_solvent=1: ")
    assert "[fluid] unknown key 'eta_solvent'" in message
    assert "allowed: model, rho0, eta_s, eta_p, lambda1, epsilon" in message
    assert "did you mean 'eta_s'?" in message


def test_override_unknown_section_suggests():
    message = error_of(overrides=["numerix.dx=1e-3"])
    assert "unknown section 'numerix'" in message and "did you mean 'numerics'?" in message


def test_override_key_in_wrong_section_points_to_it():
    assert "did you mean [numerics] dx?" in error_of(overrides=["fluid.dx=1e-3"])


@pytest.mark.parametrize("item", ["numerics.dx", "numerics.dx.x=1", ".dx=1", "fluid=1"])
def test_override_malformed(item):
    assert error_of(overrides=[item]).startswith(f"--set {item}: ")


def test_override_bad_value_names_the_override():
    message = error_of(overrides=["numerics.dx=-1e-3"])
    assert message.startswith("--set numerics.dx=-1e-3: [numerics] dx = -0.001: must be > 0")


# --- error messages -------------------------------------------------------------


def test_range_error(tmp_path):
    path = write(tmp_path, "[fluid]\neta_s = -1.0\n")
    assert error_of(path) == f"{path}: [fluid] eta_s = -1.0: must be > 0 (solvent viscosity, Pa s)"


def test_unknown_key_in_file(tmp_path):
    path = write(tmp_path, "[fluid]\neta_solvent = 1.0\n")
    message = error_of(path)
    assert message.startswith(f"{path}: [fluid] unknown key 'eta_solvent'; allowed: model, rho0")
    assert message.endswith("did you mean 'eta_s'?")


def test_unknown_top_level_key(tmp_path):
    message = error_of(write(tmp_path, "[flud]\neta_s = 1.0\n"))
    assert "unknown key 'flud'" in message and "did you mean 'fluid'?" in message


def test_literal_error(tmp_path):
    path = write(tmp_path, '[fluid]\nmodel = "maxwell"\n')
    message = error_of(path)
    assert message.startswith(
        f"{path}: [fluid] model = 'maxwell': must be one of 'newtonian', 'oldroyd-b', 'ptt'"
    )


@pytest.mark.parametrize(
    ("line", "expected"),
    [
        ('[numerics]\ndx = "small"', "[numerics] dx = 'small': must be a number"),
        ("[numerics]\ndx = true", "[numerics] dx = true: must be a number"),
        ("[numerics]\ndx = inf", "[numerics] dx = inf: must be a finite number"),
        ("[wall]\nlayers = 2.5", "[wall] layers = 2.5: must be an integer"),
        ("[wall]\nlayers = 0", "[wall] layers = 0: must be >= 1"),
        ("[wall]\nboundary = 3", "[wall] boundary = 3: must be one of 'improved', 'fang2006'"),
        ("[numerics]\nartificial_stress_b = 1.5", "artificial_stress_b = 1.5: must be <= 1"),
        ("[numerics]\ndt = 0", "[numerics] dt = 0: must be a number > 0 or 'auto'"),
        ('[numerics]\nartificial_stress_n = "x"', "must be a number > 0 or 'paper'"),
        ("[drop]\ncenter = [0, 0]", "[drop] center = [0, 0]: must be a list of 3 finite numbers"),
        ('[drop]\ncenter = [0, "a", 1]', "center = [0, 'a', 1]: must be a list of 3"),
        ("[drop]\nvelocity = 1.0", "[drop] velocity = 1.0: must be a list of 3"),
        ("[numerics]\nscheme = 'fast'", "scheme = 'fast': must be one of 'paper', 'vesph'"),
        ("name = 'a/b'", "name = 'a/b': invalid name"),
        ("fluid = 3", "fluid = 3: must be a table [fluid]"),
    ],
)
def test_type_and_value_errors(tmp_path, line, expected):
    path = write(tmp_path, line + "\n")
    message = error_of(path)
    assert message.startswith(f"{path}: ")
    assert expected in message


def test_several_errors_report_the_first(tmp_path):
    path = write(tmp_path, "[fluid]\neta_s = -1.0\nrho0 = 0\n[wall]\nlayers = 0\n")
    message = error_of(path)
    assert "[fluid] rho0 = 0: must be > 0" in message
    assert message.endswith("(and 2 more)")


def test_malformed_toml_reports_position(tmp_path):
    message = error_of(write(tmp_path, "[fluid]\neta_s = \n"))
    assert "invalid TOML" in message and "line 2" in message and "column" in message


def test_missing_file(tmp_path):
    assert error_of(tmp_path / "nope.toml") == f"{tmp_path / 'nope.toml'}: no such file"


def test_directory(tmp_path):
    assert "is a directory" in error_of(tmp_path)


def test_not_utf8(tmp_path):
    path = tmp_path / "bin.toml"
    path.write_bytes(b"name = '\xff'\n")
    assert "not a UTF-8 text file" in error_of(path)


def test_unknown_case_name():
    message = error_of("drop-ptx")
    assert message == (
        "unknown case 'drop-ptx': not a preset (drop-fene-p, drop-giesekus, drop-newtonian, "
        "drop-oldroyd-b, drop-ptt, drop-ptt-capillary) nor a file; did you mean 'drop-ptt'?"
    )


def test_case_from_dict_rejects_non_dict():
    with pytest.raises(CaseError, match="^here: a case must be a table"):
        case_from_dict([1, 2], origin="here")


# --- cross-field checks -----------------------------------------------------------


def test_oldroyd_b_requires_zero_epsilon():
    message = error_of("drop-oldroyd-b", ["fluid.epsilon=0.1"])
    assert "[fluid] epsilon = 0.1" in message and "use model = 'ptt'" in message


def test_viscoelastic_requires_polymer_viscosity():
    assert "[fluid] eta_p = 0.0: must be > 0 for model 'ptt'" in error_of(
        "drop-ptt", ["fluid.eta_p=0"]
    )
    assert load_case("drop-newtonian", ["fluid.eta_p=0"]).fluid.eta_total == 0.4


def test_newtonian_ignores_epsilon():
    assert load_case("drop-newtonian", ["fluid.epsilon=0.3"]).fluid.epsilon == 0.3


def test_drop_intersecting_the_wall():
    message = error_of("drop-ptt", ["drop.center=[0,0,0.01]"])
    assert "[drop] center = [0.0, 0.0, 0.01]" in message
    assert "the drop intersects the wall" in message


def test_drop_one_dx_above_the_wall_is_allowed():
    case = load_case("drop-ptt", ["drop.center=[0,0,0.01025]"])
    assert case.drop.center[2] - case.drop.diameter / 2 == pytest.approx(case.numerics.dx)


@pytest.mark.parametrize("center", ["[0.025,0,0.04]", "[0,-0.021,0.04]"])
def test_drop_overhanging_the_wall(center):
    message = error_of("drop-ptt", [f"drop.center={center}"])
    assert "the drop overhangs the wall" in message and "wall.half_width = 0.03" in message


def test_drop_touching_the_wall_edge_is_allowed():
    assert load_case("drop-ptt", ["drop.center=[0.02,-0.02,0.04]"]).drop.center[0] == 0.02


def test_output_every_at_most_t_end():
    assert "[run] output_every = 0.5: must be <= run.t_end = 0.2 s" in error_of(
        overrides=["run.output_every=0.5"]
    )


@pytest.mark.parametrize("dt", ["0.2", "1.0"])
def test_fixed_dt_below_t_end(dt):
    assert "a fixed dt must be < run.t_end" in error_of(overrides=[f"numerics.dt={dt}"])


def test_cross_check_names_the_override():
    message = error_of(overrides=["drop.center=[0,0,0]"])
    assert message.startswith("--set drop.center=[0,0,0]: [drop] center")


# --- fuzzing ---------------------------------------------------------------------

_BASE = tomllib.loads(preset_text("drop-ptt"))
_scalars = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=1e-6, max_value=1.0),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.booleans(),
    st.text(max_size=12),
    st.sampled_from(["auto", "paper", "ptt", "oldroyd-b", "newtonian", "improved", "vesph"]),
)
_values = st.one_of(
    _scalars,
    st.lists(_scalars, max_size=4),
    st.lists(st.floats(min_value=-0.1, max_value=0.1), min_size=3, max_size=3),
    st.dictionaries(st.text(max_size=5), _scalars, max_size=2),
)


_plausible = st.one_of(
    st.floats(min_value=1e-4, max_value=0.1),
    st.integers(min_value=0, max_value=5),
    st.sampled_from(["auto", "paper", "ptt", "newtonian", "fang2006", "zero", "x-1"]),
    st.lists(st.floats(min_value=-0.01, max_value=0.05), min_size=3, max_size=3),
)


def _key(draw, real):
    """Mostly one of the real keys, sometimes a made-up one."""
    return draw(st.sampled_from(real)) if draw(st.integers(0, 5)) else draw(st.text(max_size=8))


@st.composite
def case_dicts(draw):
    """A preset (or nothing) with real and made-up keys set to random values."""
    data = copy.deepcopy(_BASE) if draw(st.integers(0, 3)) else {}
    for _ in range(draw(st.integers(0, 3))):
        value = draw(_plausible if draw(st.booleans()) else _values)
        top = _key(draw, ["name", *SECTIONS])
        if top in SECTIONS and draw(st.integers(0, 9)):
            table = data.setdefault(top, {})
            if isinstance(table, dict):
                table[_key(draw, list(SECTIONS[top].model_fields))] = value
        else:
            data[top] = value
    return data


def test_a_dx_whose_stability_bound_underflows_is_one_line():
    """hypothesis found it: at dx = 1.4e-302 m the bounds round to 0 s (a ZeroDivisionError in the
    dt check before); now the one-line error names numerics.dx."""
    with pytest.raises(CaseError, match=r"\[numerics\] dx = ") as exc:
        case_from_dict({"numerics": {"dx": 1.3896427359692058e-302}}, origin="fuzz")
    assert "\n" not in str(exc.value) and "no time step is stable" in str(exc.value)


@settings(max_examples=300, deadline=None)
@given(case_dicts())
def test_fuzz_case_from_dict(data):
    try:
        case = case_from_dict(data, origin="fuzz")
    except CaseError as exc:
        message = str(exc)
        assert message.startswith("fuzz: ") and "\n" not in message
    else:
        assert isinstance(case, Case)
        assert case_from_dict(tomllib.loads(case_to_toml(case))) == case


@settings(max_examples=100, deadline=None)
@given(
    st.sampled_from([f"{s}.{k}" for s, m in SECTIONS.items() for k in m.model_fields]),
    st.text(alphabet=st.characters(blacklist_categories=["Cs"]), max_size=15),
)
def test_fuzz_overrides(key, value):
    try:
        case = load_case("drop-ptt", [f"{key}={value}"])
    except CaseError as exc:
        assert "\n" not in str(exc)
    else:
        assert isinstance(case, Case)


@pytest.mark.parametrize("text", ["", "# nothing yet\n", 'name = "mine"\n',
                                  'name = "mine"\n[fluid]\n[numerics]\n'])
def test_empty_case_file_is_refused(tmp_path, text):
    """A case file that sets no key would be the paper's full drop (500,085 particles, hours):
    one line that points at `vesph show PRESET` and `vesph presets`, even with --set values."""
    path = tmp_path / "empty.toml"
    path.write_text(text)
    for overrides in ([], ["numerics.dx=1e-3"]):
        with pytest.raises(CaseError) as err:
            load_case(path, overrides)
        msg = str(err.value)
        assert "\n" not in msg and msg.startswith(f"{path}: the case file sets no key")
        assert "`vesph show drop-ptt > my-case.toml`" in msg and "`vesph presets`" in msg


def test_one_key_is_not_empty_and_presets_and_shown_files_load(tmp_path):
    path = tmp_path / "one.toml"
    path.write_text("[numerics]\ndx = 2e-3\n")
    assert load_case(path).numerics.dx == 2e-3
    for name in preset_names():
        assert load_case(name).name == name
        shown = tmp_path / f"{name}.toml"
        shown.write_text(preset_text(name))                    # what `vesph show` prints
        assert load_case(shown) == load_case(name)
        resolved = tmp_path / f"{name}-resolved.toml"
        resolved.write_text(case_to_toml(load_case(name)))     # a run folder's case.toml
        assert load_case(resolved) == load_case(name)
