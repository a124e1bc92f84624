"""vesph.isotropy: the anisotropy, the paired fraction and the continuum width of history.csv."""

import math

import numpy as np

import vesph
from vesph.case import load_case
from vesph.isotropy import (N_WINDOWS, anisotropy, history_measures, square_anisotropy,
                            window_radii)
from vesph.output import HISTORY_COLUMNS, OLD_HISTORY_COLUMNS, RunFolder, read_history

CENTER = (0.003, -0.002, 0.04)


def _ring(r, n=3600, z=0.0):
    phi = np.linspace(0.0, 2 * np.pi, n, endpoint=False) + 1e-3
    return np.column_stack([CENTER[0] + r * np.cos(phi), CENTER[1] + r * np.sin(phi),
                            np.full(n, z)])


def test_round_ring_has_no_anisotropy():
    x = np.vstack([_ring(0.01), _ring(0.004, z=0.001)])     # the inner ring plays no part
    radii = window_radii(x, CENTER)
    assert radii.shape == (N_WINDOWS,)
    assert np.allclose(radii, 0.01, rtol=1e-12)
    assert anisotropy(x, CENTER) < 1e-12
    m = history_measures(x, 1e-3, CENTER, drop=True)
    assert math.isclose(m["width_continuum"], 2 * 0.01 + 1e-3, rel_tol=1e-12)


def test_square_has_the_known_anisotropy():
    """The outline of a square (side 0.02 m, sides along x and y): 0.3566, as computed in closed
    form by square_anisotropy; in float32 too."""
    assert math.isclose(square_anisotropy(), 0.35657, abs_tol=1e-5)
    s = np.linspace(-0.01, 0.01, 20001)
    edge = np.concatenate([s, s, np.full_like(s, 0.01), np.full_like(s, -0.01)])
    other = np.concatenate([np.full_like(s, 0.01), np.full_like(s, -0.01), s, s])
    x = np.column_stack([CENTER[0] + edge, CENTER[1] + other, np.zeros_like(edge)])
    assert math.isclose(anisotropy(x, CENTER), square_anisotropy(), abs_tol=1e-5)
    assert math.isclose(anisotropy(x.astype(np.float32), CENTER), square_anisotropy(), abs_tol=1e-4)


def test_empty_window_is_nan():
    x = _ring(0.01)[:100]                 # a short arc: most windows hold nothing
    assert math.isnan(anisotropy(x, CENTER))
    assert math.isnan(history_measures(x, 1e-3, CENTER, drop=True)["width_continuum"])


def test_paired_fraction_of_a_lattice_with_duplicates():
    dx = 1e-3
    g = np.arange(10) * dx
    lattice = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    assert history_measures(lattice, dx, CENTER, drop=True)["paired_fraction"] == 0.0
    k = 37
    rng = np.random.default_rng(1)
    twins = lattice[rng.choice(len(lattice), k, replace=False)] + [0.3 * dx, 0.1 * dx, 0.0]
    x = np.vstack([lattice, twins])
    got = history_measures(x, dx, CENTER, drop=True)["paired_fraction"]
    assert got == 2 * k / len(x)                          # each twin and its original
    m = history_measures(x, dx, CENTER, drop=False)       # channel, layer: no drop axis
    assert m["paired_fraction"] == got and math.isnan(m["anisotropy"])
    assert math.isnan(m["width_continuum"])


def test_columns_in_a_short_runs_history(tmp_path):
    case = load_case("drop-oldroyd-b", ["numerics.dx=2e-3", "drop.center=[0,0,0.0125]",
                                        "numerics.threads=1", "run.t_end=5e-4",
                                        "run.output_every=1e-4"])
    vesph.run(case, tmp_path / "run", progress=False)
    header = (tmp_path / "run" / "history.csv").read_text().splitlines()[0].split(",")
    assert header == list(HISTORY_COLUMNS)
    assert header[:13] == list(OLD_HISTORY_COLUMNS) and header[12] == "wall_s"
    h = read_history(tmp_path / "run")
    assert len(h["step"]) == 6
    assert np.all(np.isfinite(h["anisotropy"])) and np.all(h["anisotropy"] >= 0)
    assert np.all((h["paired_fraction"] >= 0) & (h["paired_fraction"] <= 1))
    assert h["paired_fraction"][0] == 0.0                 # the initial lattice
    # the continuum width: at most the widest extent plus dx, at least the x extent's
    assert np.all(h["width_continuum"] <= h["width_r"] + 2e-3 + 1e-12)
    assert np.all(h["width_continuum"] >= h["width_x"] - 2e-3)


def test_resume_upgrades_an_old_history_header(tmp_path):
    """A run folder from before the issue-13 columns: resume adds them (NaN in the old rows)."""
    old = ",".join(OLD_HISTORY_COLUMNS) + "\n" + ",".join(["0"] * 13) + "\n"
    (tmp_path / "history.csv").write_text(old)
    with RunFolder(tmp_path, resume=True) as rf:
        rf.append_history({c: 1 for c in HISTORY_COLUMNS})
    h = read_history(tmp_path)
    assert list(h) == list(HISTORY_COLUMNS)
    assert h["step"].tolist() == [0, 1]
    assert math.isnan(h["anisotropy"][0]) and h["anisotropy"][1] == 1.0
