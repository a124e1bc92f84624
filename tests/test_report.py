"""The report's generated parts replace only the text between their markers."""

import pytest

from vesph.validation.report import replace_generated


def test_generated_part_replaces_only_its_markers():
    text = ("# Validation\nhand-written\n<!-- BEGIN generated: case 5 -->\nold table\n"
            "<!-- END generated: case 5 -->\nhand-written discussion\n")
    new = replace_generated(text, "case 5", "| new | table |\n")
    assert new == ("# Validation\nhand-written\n<!-- BEGIN generated: case 5 -->\n| new | table |\n"
                   "<!-- END generated: case 5 -->\nhand-written discussion\n")
    assert replace_generated(new, "case 5", "| new | table |") == new      # idempotent


def test_missing_markers_name_the_file_and_the_markers():
    with pytest.raises(ValueError) as err:
        replace_generated("# Validation\n", "cases 1-2", "body", "docs/validation.md")
    assert "docs/validation.md" in str(err.value) and "BEGIN generated: cases 1-2" in str(err.value)


def test_fitted_minimum_time_finds_a_parabolas_vertex_from_sparse_samples():
    """The vertex of w = 1.45 + 0.2 (T - 3.37)^2 from samples as sparse as the digitised reference's
    (its spacing around the trough), to round-off; not fitted where too few samples fall in."""
    import numpy as np

    from vesph.validation.drop import fitted_minimum_time, reference_width

    T = np.array([2.714, 2.8328, 2.9563, 3.1256, 3.2951, 3.5795, 3.8274])
    w = 1.45 + 0.2 * (T - 3.37) ** 2
    assert fitted_minimum_time(T, w, (2.7, 3.9)) == pytest.approx(3.37, abs=1e-9)
    assert fitted_minimum_time(T, w, (3.0, 3.4)) is None
    Tr, wr = reference_width()
    t = fitted_minimum_time(Tr, wr, (3.2951 - 0.6, 3.2951 + 0.6))
    assert 3.295 < t < 3.58   # between the reference's lowest point and its next


def test_self_convergence_reads_the_stored_oldroyd_b_study(tmp_path):
    """The resolution study of docs/validation/data/drop-convergence (the default Oldroyd-B drop at
    dx = 1e-3 ... 4e-4): coarsest first, the largest width difference to the next finer run
    shrinking (0.060, 0.023, 0.0077 D), the 4e-4 maximum as in docs/validation.md's table (1.726 at
    T = 2.10: stored histories, so to its 3 digits), and the report section renders a row per run."""
    from pathlib import Path

    import numpy as np

    from vesph.validation.drop import self_convergence
    from vesph.validation.report import _self_convergence_section

    runs = sorted((Path(__file__).parents[1] / "docs/validation/data/drop-convergence").iterdir())
    rows = self_convergence(runs)
    assert [r["dx"] for r in rows] == [1e-3, 7e-4, 5e-4, 4e-4]
    steps = [r["step"] for r in rows[:-1]]
    assert steps[0] > steps[1] > steps[2] and rows[-1]["step"] is None
    assert np.isclose(steps[2], 0.0077, atol=5e-5)
    assert rows[-1]["max"][0] == 2.10 and round(rows[-1]["max"][1], 3) == 1.726
    assert all(max(r["anisotropy"]) < 0.02 and max(r["paired"]) == 0 and r["below"] == 0 for r in rows)
    lines = _self_convergence_section(tmp_path, rows)
    assert (tmp_path / "drop_convergence_oldroyd-b.png").is_file()
    assert sum(line.startswith("| 0.0") for line in lines) == 4
