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
