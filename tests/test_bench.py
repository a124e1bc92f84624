"""`vesph bench` at a tiny size: the table, the JSON/CSV rows and the phase bookkeeping."""

import csv
import json

import pytest
from typer.testing import CliRunner

from vesph.cli import app
from vesph.geometry import count_particles

DX = 2.5e-3      # about 270 fluid particles: a second or two


@pytest.fixture(autouse=True)
def _own_cache(tmp_path, monkeypatch):
    """Bench rows go to a cache of the test's own, not the user's (vesph.bench.record_rate)."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))


def test_bench_cli_table_and_json(tmp_path):
    out = tmp_path / "bench.json"
    res = CliRunner().invoke(app, ["bench", "drop-newtonian", "--dx", str(DX), "--steps", "3",
                                   "--repeat", "2", "--warmup", "2", "--set", "numerics.threads=1",
                                   "--out", str(out)])
    assert res.exit_code == 0, res.output
    head = res.output.splitlines()[0].split()
    for col in ("case", "fluid", "fp-steps/s", "CPU-s", "ms/step", "neighbour", "momentum", "peak"):
        assert col in head
    (row,) = json.loads(out.read_text())
    from vesph.bench import bench_case

    n = count_particles(bench_case("drop-newtonian", DX))
    assert (row["n_fluid"], row["n_total"]) == (n["fluid"], n["total"])
    assert row["case"] == "drop-newtonian" and row["steps"] == 3 and row["repeat"] == 2
    assert len(row["block_rates"]) == 2 and row["threads"] == 1
    assert row["fluid_particle_steps_per_s"] > 0 and row["fluid_particle_steps_per_cpu_s"] > 0
    # the rate is fluid particles times steps over the median block's time
    assert abs(row["fluid_particle_steps_per_s"] - n["fluid"] / (row["step_ms"] / 1e3)) \
        < 1e-6 * row["fluid_particle_steps_per_s"]
    # the phases are parts of the step: all positive but "other", which is the rest
    ph = row["phase_ms"]
    assert ph["gradient"] > 0 and ph["momentum"] > 0 and ph["stress"] > 0 and ph["kick"] > 0
    # at least x, v, tau, L, s, R (3+3+6+9+6+6 doubles) for every particle
    assert row["state_bytes_per_particle"] >= 33 * 8
    # and bounded: the state, rates and layout (~300 B), 4 B per listed pair, the half list and
    # the pair cache of the half-pair passes; about 1000-1400 B per particle from dx = 1e-3 to
    # 5e-4, less here (docs/performance.md)
    assert row["state_bytes_per_particle"] < 1600
    assert row["peak_rss_mib"] > 0 and row["neighbours_per_fluid"] > 10


def test_bench_csv(tmp_path):
    out = tmp_path / "bench.csv"
    res = CliRunner().invoke(app, ["bench", "--dx", str(DX), "--steps", "2", "--repeat", "1",
                                   "--warmup", "1", "--set", "numerics.threads=1", "--out", str(out)])
    assert res.exit_code == 0, res.output
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == 1 and rows[0]["case"] == "drop-ptt"
    assert float(rows[0]["momentum ms"]) > 0


def test_bench_bad_case_is_one_line():
    res = CliRunner().invoke(app, ["bench", "no-such-case", "--dx", str(DX), "--steps", "1"])
    assert res.exit_code == 2
    assert "vesph: error:" in res.output and "Traceback" not in res.output


def test_bench_rate_is_kept_for_info(tmp_path, monkeypatch):
    """`vesph bench` keeps its row in the cache, and `vesph info` estimates the cost from it."""
    from vesph.bench import measured_rates
    from vesph.case import load_case
    from vesph.info import NOMINAL_RATE, estimate_rate

    case = load_case("drop-newtonian", ["numerics.threads=1"])
    assert estimate_rate(case)[0] == NOMINAL_RATE           # the empty cache of the fixture
    res = CliRunner().invoke(app, ["bench", "drop-newtonian", "--dx", str(DX), "--steps", "2",
                                   "--repeat", "1", "--warmup", "1", "--set", "numerics.threads=1"])
    assert res.exit_code == 0, res.output
    (row,) = measured_rates()
    assert row["dx"] == DX and row["threads"] == 1 and row["case"] == "drop-newtonian"
    rate, source = estimate_rate(case)
    assert rate == row["fluid_particle_steps_per_s"] and "measured" in source
    out = CliRunner().invoke(app, ["info", "drop-newtonian", "--set", "numerics.threads=1"]).output
    assert f"at {rate:.3g} per second" in out and f"--dx {DX:g}" in out
    # a second row of the same key replaces the first; another thread count is kept beside it
    CliRunner().invoke(app, ["bench", "drop-newtonian", "--dx", str(DX), "--steps", "2",
                             "--repeat", "1", "--warmup", "1", "--set", "numerics.threads=1"])
    assert len(measured_rates()) == 1
    # a run on 2 threads with only a 1-thread row: that rate, scaled by the thread counts
    two = load_case("drop-newtonian", ["numerics.threads=2"])
    rate2, source2 = estimate_rate(two)
    assert rate2 == 2 * measured_rates()[0]["fluid_particle_steps_per_s"] and "scaled" in source2
    # another machine's rows are not this machine's rate
    import json
    from vesph.bench import RATE_FILE, rate_cache_dir
    path = rate_cache_dir() / RATE_FILE
    rows = json.loads(path.read_text())
    rows[0]["host"] = "elsewhere"
    path.write_text(json.dumps(rows))
    assert estimate_rate(case)[0] == NOMINAL_RATE


def test_warmup_runs_on_to_the_first_rebuild(monkeypatch):
    """The timed steps start after the neighbour list's first rebuild, which compiles its builder
    for a second signature (12 s on a cold cache): in the timed steps it made the phase table's
    neighbour column 30 times too large (a bench of drop-newtonian at dx = 1e-3, 24 December)."""
    from vesph import bench, simulation

    seen = []
    step = simulation.Simulation.step

    def recording_step(self):
        if self.profile and not seen:
            seen.append((self.step_count, self.n_neighbour_builds))
        step(self)

    monkeypatch.setattr(simulation.Simulation, "step", recording_step)
    bench.run_bench("drop-newtonian", DX, steps=2, repeat=1, warmup=1,
                    overrides=["numerics.threads=1"])
    ((first_timed_step, builds),) = seen
    assert builds >= 2 and first_timed_step > 1
