"""vesph.validation.weissenberg (validation case 7's report) on synthetic run folders: the table's
maximum and the minimum after it come from the continuum width, a failed run is reported where it
stopped, and the widths of a direct / log pair are compared over the time both ran."""

import numpy as np

from vesph.case import case_to_toml, load_case
from vesph.output import HISTORY_COLUMNS, RunFolder
from vesph.validation import weissenberg as W


def _run(folder, formulation, widths_D, status="completed", error=None):
    case = load_case("drop-oldroyd-b", ["numerics.dx=1e-3", "run.t_end=0.1",
                                        f"numerics.stress_formulation={formulation}"])
    D = case.drop.diameter
    T = np.linspace(0.0, 5.0, len(widths_D))
    with RunFolder(folder) as rf:
        rf.write_case(case_to_toml(case))
        for k, (t, w) in enumerate(zip(T, widths_D)):
            row = dict.fromkeys(HISTORY_COLUMNS, 0.0)
            row.update(step=k, t=t * D, T=t, width_x=w * D - 2e-3, width_continuum=w * D,
                       min_conformation_eigenvalue=1.0 - 0.1 * k)
            rf.append_history(row)
        rf.write_run_json({"status": status, "error": error})
    return folder


def test_table_takes_the_continuum_width_and_the_minimum_after_the_maximum(tmp_path):
    w = [1.0, 1.0, 1.0, 1.4, 1.7, 1.6, 1.45, 1.5, 1.55, 1.6, 1.62]   # T = 0, 0.5, ... 5
    a = W.summary(_run(tmp_path / "direct", "direct", w))
    b = W.summary(_run(tmp_path / "log", "log-conformation", [x * 1.001 for x in w]))
    assert np.isclose(a["max_width"], 1.7) and a["T_max"] == 2.0    # not width_x / D (2 mm less)
    assert np.isclose(a["min_width"], 1.45) and a["T_min"] == 3.0   # the contraction, not T = 0
    lines = W.table([a, b])
    row = next(l for l in lines if "| direct |" in l)
    assert "survives to T = 5.00" in row and "1.7000 (2.00)" in row and "1.4500 (3.00)" in row
    pair = next(l for l in lines if l.startswith("- oldroyd-b, Wi = 1"))
    assert "0.100%" in pair                                 # the 0.1% offset of the log run


def test_a_run_that_stopped_is_reported_where_it_stopped(tmp_path):
    err = ("numerical blow-up at step 3350, t = 0.0335 s (T = 1.675): the conformation tensor of "
           "the polymer stress is no longer positive definite (smallest eigenvalue over the fluid "
           "-0.00299; ...)")
    r = W.summary(_run(tmp_path / "d", "direct", [1.0, 1.0, 1.0, 1.3], "failed", err))
    row = next(l for l in W.table([r]) if "| direct |" in l)
    assert "**fails** at T = 1.675" in row and "-0.00299" in row
    assert "| - |" in row                                   # no minimum after a maximum it never passed
