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
