"""The CUDA backend (vesph.backends.cuda) against the CPU backend, under numba's CUDA simulator.

No GPU is needed: tests/cuda_sim_compare.py runs in a subprocess with NUMBA_ENABLE_CUDASIM=1 (it
must be set before numba.cuda is imported). The simulator is slow (pure Python threads), so the
cases are tiny (113 fluid in shells + 147 wall, 65 + 75 particles; the paper scheme's lattice 81 +
75; a channel of 147 fluid particles) and short (one rate evaluation, 3 steps): every option, the
fang2006 wall, the consistent wall (mirror wall-out velocity, constitutive wall-on stress), a
periodic channel and the drop's isotropy remedies (shell packing, eq. 14 in principal axes,
shifting).

Tolerance, float64 (both backends in numerics.precision = "float64"): every array agrees with the
CPU's to RTOL[float64] = 1e-10 of the array's largest magnitude. The two backends run the same
row bodies (vesph.rows) but list neighbours in another order (the GPU's cell grid spans a fixed
box, the CPU's the particles' bounding box), so they differ by round-off: a sum of ~100 terms, with cancellation of terms up to
~1e3 times the result, gives a few 1e-13 at most (measured: <= 2e-13, the largest in p and dv
after 3 steps, where p = c^2 (rho - rho0) loses the digits rho has in common with rho0);
1e-10 leaves room for that and still catches any wrong term or option.

Tolerance, float32 (both backends in float32): the same sums in float32 differ by the same
number of ulps, i.e. by the float64 differences times eps32 / eps64 = 2^29 = 5.4e8: a few 1e-7
(a few eps32 = 1.2e-7) for the rates, and up to ~2e-13 * 5.4e8 = 1e-4 for p and dv after 3 steps
(measured: <= 4e-7 and 7e-5). RTOL[float32] = 1e-3 is ten times that: it still catches a wrong
term or option (differences of order 1e-2 to 1), and tests/cuda_ptx_check.py float32 checks that
the GPU code really is float32 (no .f64 instruction).
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from vesph.cli import app

pytest.importorskip("numba.cuda")

HERE = Path(__file__).parent
RTOL = {"float64": 1e-10, "float32": 1e-3}
# the default suite: the default scheme of a drop (drop-ptt's: the shell packing, the shift stage,
# eq. 14 in principal axes, the consistent wall) with surface tension, the dynamic contact angle
# and the advanced pressure, in float64, about 20 s of the simulator on the project's machine
RUNS = ("ptt-capillary@float64",)
# the rest (pytest -m slow, about four minutes more): the paper scheme with the filter, in both
# precisions, the fang2006 wall, periodic walls, log-conformation, the other models in the direct
# formulation with the consistent wall, the paper scheme's summation density, more float32
SLOW_RUNS = ("oldroyd-b-remedies@float64", "ptt-vesph-filter@float64", "ptt-vesph-filter@float32",
             "oldroyd-b-fang-vesph@float64", "channel-consistent@float64", "fene-p-log@float64",
             "fene-p-consistent@float64", "giesekus-consistent@float64",
             "newtonian-paper-summation@float64", "oldroyd-b-fang-vesph@float32",
             "ptt-consistent@float64", "oldroyd-b-remedies@float32", "ptt-capillary-height@float64",
             "ptt-capillary-neighbours@float64", "ptt-capillary-colour@float64")


def _simulate(runs):
    env = {**os.environ, "NUMBA_ENABLE_CUDASIM": "1"}
    proc = subprocess.run([sys.executable, str(HERE / "cuda_sim_compare.py"), *runs], env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def sim_results():
    return _simulate(RUNS)


@pytest.mark.parametrize("run", RUNS)
def test_cuda_rates_and_three_steps_match_cpu(sim_results, run):
    _check(sim_results[run], run)


@pytest.mark.slow
def test_cuda_matches_cpu_for_the_slow_runs():
    res = _simulate(SLOW_RUNS)
    for run in SLOW_RUNS:
        _check(res[run], run)


def _check(res, run):
    rtol = RTOL[run.split("@")[1]]
    assert res["n_fluid"] >= 60
    bad = {k: v for k, v in res.items() if not k.startswith("n_") and not v <= rtol}
    assert not bad, f"CUDA (simulator) vs CPU beyond rtol {rtol}: {bad}"


def _no_sim_env():
    env = dict(os.environ)
    env.pop("NUMBA_ENABLE_CUDASIM", None)
    return env


@pytest.mark.skipif(shutil.which("nvidia-smi") is not None, reason="a GPU may be present")
def test_device_cuda_without_gpu_is_a_clear_error(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "vesph.cli", "run", "drop-oldroyd-b",
                           "--set", "numerics.dx=4e-3", "--set", "run.t_end=1e-4",
                           "--set", "run.output_every=1e-4", "--device", "cuda", "--out", str(out),
                           "--quiet"], env=_no_sim_env(), capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("vesph: error:")
    assert "no CUDA GPU" in lines[0] and "--device cpu" in lines[0]
    assert "NVIDIA driver" in lines[0]      # this machine has no libcuda
    assert "Traceback" not in proc.stderr
    assert not out.exists()


@pytest.mark.skipif(shutil.which("nvidia-smi") is not None, reason="a GPU may be present")
def test_run_api_device_cuda_without_gpu_writes_no_folder(tmp_path):
    code = ("import sys, vesph\n"
            "from vesph.device import DeviceError\n"
            "c = vesph.load_case('drop-oldroyd-b', ['numerics.dx=4e-3', 'numerics.device=cuda'])\n"
            "try:\n"
            "    vesph.run(c, sys.argv[1], progress=False)\n"
            "except DeviceError as e:\n"
            "    print('DeviceError', e)\n")
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-c", code, str(out)], env=_no_sim_env(),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("DeviceError")
    assert not out.exists()


def test_device_key_is_validated():
    from vesph.case import CaseError, SCHEME_DEFAULTS, load_case

    assert load_case("drop-ptt").numerics.device == "cpu"
    assert all("device" not in d for d in SCHEME_DEFAULTS.values())
    with pytest.raises(CaseError, match="device"):
        load_case("drop-ptt", ["numerics.device=gpu"])


@pytest.mark.parametrize("precision", ["float64", pytest.param("float32", marks=pytest.mark.slow)])
def test_cuda_kernels_compile_to_ptx(precision):
    """The real CUDA path (not the simulator): every kernel, with the physics functions as device
    functions, compiles to PTX for sm_90; in float32 without a single float64 instruction (a bare
    literal such as 2.0 would promote its expression to float64). Skipped where the CUDA toolkit
    libraries (NVVM, NVRTC) are not installed; `pip install -e ".[test,gpu]"` brings them."""
    proc = subprocess.run([sys.executable, str(HERE / "cuda_ptx_check.py"), precision],
                          env=_no_sim_env(), capture_output=True, text=True, timeout=300)
    if proc.returncode == 3:
        pytest.skip(proc.stdout.strip())
    assert proc.returncode == 0, proc.stderr[-3000:]
    lines = [ln for ln in proc.stdout.splitlines() if "chars of PTX" in ln]
    assert proc.stdout.strip().endswith(f"{len(lines)} kernels") and len(lines) >= 20
    if precision == "float32":
        leaks = [ln for ln in lines if not ln.endswith("f64 instructions: 0")]
        assert not leaks, leaks


# --------------------------------------------------------------------------------------------
# numerics.precision and the ways --device cuda can fail (one line, the fix named, no folder)
# --------------------------------------------------------------------------------------------

def test_precision_key_is_validated_and_resolved():
    from vesph.case import CaseError, load_case

    dtypes = {(dev, prec): load_case("drop-ptt", [f"numerics.device={dev}",
                                                  f"numerics.precision={prec}"]).numerics.dtype
              for dev in ("cpu", "cuda") for prec in ("auto", "float32", "float64")}
    assert dtypes == {("cpu", "auto"): np.float64, ("cuda", "auto"): np.float32,
                      ("cpu", "float32"): np.float32, ("cuda", "float32"): np.float32,
                      ("cpu", "float64"): np.float64, ("cuda", "float64"): np.float64}
    with pytest.raises(CaseError) as err:
        load_case("drop-ptt", ["numerics.precision=double"])
    msg = str(err.value)
    assert "\n" not in msg and "[numerics] precision = 'double'" in msg and "'float32'" in msg


def test_bad_precision_on_the_command_line_is_one_line(tmp_path):
    out = tmp_path / "run"
    r = CliRunner().invoke(app, ["run", "drop-ptt", "--set", "numerics.precision=half",
                                 "--out", str(out), "--quiet"])
    assert r.exit_code == 2
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "precision = 'half'" in lines[0], r.stderr
    assert not out.exists()


def _fake_driver(monkeypatch, available, error=""):
    import numba.cuda.cudadrv.driver as drv

    class Driver:
        is_available = available
        initialization_error = error

    monkeypatch.setattr(drv, "driver", Driver())


def _run_cuda(tmp_path, monkeypatch):
    """`vesph run drop-ptt --device cuda` in this process (no simulator); (stderr lines, folder)."""
    monkeypatch.delenv("NUMBA_ENABLE_CUDASIM", raising=False)
    out = tmp_path / "run"
    r = CliRunner().invoke(app, ["run", "drop-ptt", "--set", "numerics.dx=4e-3", "--device",
                                 "cuda", "--out", str(out), "--quiet"])
    assert r.exit_code == 2, r.output
    assert r.exception is None or isinstance(r.exception, SystemExit), repr(r.exception)
    return [ln for ln in r.stderr.splitlines() if ln.strip()], out


def test_no_numba_cuda_names_the_gpu_extra(tmp_path, monkeypatch):
    import vesph.device as vc

    monkeypatch.setattr(vc, "cuda", None)          # as if numba-cuda were not installed
    lines, out = _run_cuda(tmp_path, monkeypatch)
    assert len(lines) == 1 and "numba-cuda" in lines[0], lines
    assert 'pip install "vesph[gpu]"' in lines[0] and "--device cpu" in lines[0]
    assert not out.exists()


@pytest.mark.parametrize("error, expected", [
    ("CUDA driver library cannot be found.", "the NVIDIA driver (libcuda) was not found"),
    ("Error at driver init: CUDA_ERROR_NO_DEVICE (100)", "CUDA_ERROR_NO_DEVICE"),
])
def test_no_driver_or_no_gpu_is_one_line(tmp_path, monkeypatch, error, expected):
    _fake_driver(monkeypatch, False, error)
    lines, out = _run_cuda(tmp_path, monkeypatch)
    assert len(lines) == 1 and "no CUDA GPU here" in lines[0] and expected in lines[0], lines
    assert "--device cpu" in lines[0]
    assert not out.exists()


def test_missing_cuda_compiler_libraries_name_the_gpu_extra(tmp_path, monkeypatch):
    import numba.cuda.cudadrv.nvvm as nvvm

    import vesph.device as vc

    monkeypatch.setattr(vc, "_driver_problem", lambda: None)    # as if a GPU were there
    monkeypatch.setattr(nvvm, "is_available", lambda: False)
    lines, out = _run_cuda(tmp_path, monkeypatch)
    assert len(lines) == 1 and "NVVM" in lines[0] and 'pip install "vesph[gpu]"' in lines[0], lines
    assert not out.exists()


@pytest.mark.slow
def test_gpu_bench_runs_end_to_end_under_the_simulator():
    """benchmarks/gpu_bench.py --tiny --simulator: both parts of the GPU benchmark run (about a
    minute: the simulator is slow), so the script is known to work when a GPU arrives."""
    proc = subprocess.run([sys.executable, str(HERE.parent / "benchmarks" / "gpu_bench.py"),
                           "--tiny", "--simulator", "--no-install"], env=_no_sim_env(),
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = proc.stdout
    assert "fluid-particle-steps/s" in out and "projected time of the paper's 17,500 steps" in out
    assert "[compare]   width_x" in out and "non-finite 0" in out


@pytest.mark.slow
def test_vesph_run_cuda_consistent_wall_matches_cpu(tmp_path):
    """`vesph run drop-ptt --device cuda` with the consistent wall (mirror wall-out velocity,
    constitutive wall-on stress, float64), a tiny drop touching the wall, against the same run on
    the CPU: width, height and kinetic energy of every history row to 1e-9 relative (measured:
    equal to the digits history.csv holds, or round-off: the neighbour order differs)."""
    import csv

    args = ["run", "drop-ptt", "--set", "numerics.dx=2.5e-3", "--set", "drop.diameter=0.015",
            "--set", "drop.center=[0,0,0.01]", "--set", "wall.half_width=0.0075",
            "--set", "wall.layers=2", "--set", "numerics.wall_velocity=mirror",
            "--set", "numerics.wall_polymer_stress=constitutive",
            "--set", "numerics.precision=float64", "--set", "run.t_end=8e-5",
            "--set", "run.output_every=2e-5", "--set", "run.snapshot_every=8e-5", "--quiet"]
    rows = {}
    for device in ("cpu", "cuda"):
        out = tmp_path / device
        env = {**os.environ, "NUMBA_ENABLE_CUDASIM": "1"} if device == "cuda" else _no_sim_env()
        proc = subprocess.run([sys.executable, "-m", "vesph.cli", *args, "--device", device,
                               "--out", str(out)], env=env, capture_output=True, text=True,
                              timeout=600)
        assert proc.returncode == 0, proc.stderr[-3000:]
        with open(out / "history.csv") as fh:
            rows[device] = list(csv.DictReader(fh))
    assert len(rows["cpu"]) == len(rows["cuda"]) == 5
    for a, b in zip(rows["cpu"], rows["cuda"]):
        for key in ("width_x", "height", "kinetic_energy"):
            x, y = float(a[key]), float(b[key])
            assert abs(x - y) <= 1e-9 * abs(x), (key, a["step"], x, y)
