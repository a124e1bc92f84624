"""The CUDA backend (vesph.cuda) against the CPU backend, under numba's CUDA simulator.

No GPU is needed: tests/cuda_sim_compare.py runs in a subprocess with NUMBA_ENABLE_CUDASIM=1
(it must be set before numba.cuda is imported). The simulator is slow (pure Python threads), so
the cases are tiny (123 fluid + 147 wall, 81 + 75 particles) and short (one rate evaluation, 3 steps);
the third uses the fang2006 wall.

Tolerance: every array agrees with the CPU's to RTOL = 1e-10 of the array's largest magnitude.
The two backends run the same physics functions in float64 but add the neighbour terms in another
order (27 cells in atomic order vs the Verlet list), so they differ by round-off: a sum of ~100
terms, with cancellation of terms up to ~1e3 times the result, gives a few 1e-13 at most
(measured: <= 2e-13); 1e-10 leaves room for that and still catches any wrong term or option.
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("numba.cuda")

HERE = Path(__file__).parent
RTOL = 1e-10


@pytest.fixture(scope="module")
def sim_results():
    env = {**os.environ, "NUMBA_ENABLE_CUDASIM": "1"}
    proc = subprocess.run([sys.executable, str(HERE / "cuda_sim_compare.py")], env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("case", ["ptt-vesph-filter", "newtonian-paper-summation",
                                  "oldroyd-b-fang-vesph"])
def test_cuda_rates_and_three_steps_match_cpu(sim_results, case):
    res = sim_results[case]
    assert res["n_fluid"] >= 80
    bad = {k: v for k, v in res.items() if not k.startswith("n_") and not v <= RTOL}
    assert not bad, f"CUDA (simulator) vs CPU beyond rtol {RTOL}: {bad}"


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
    assert "Traceback" not in proc.stderr
    assert not out.exists()


@pytest.mark.skipif(shutil.which("nvidia-smi") is not None, reason="a GPU may be present")
def test_run_api_device_cuda_without_gpu_writes_no_folder(tmp_path):
    code = ("import sys, vesph\n"
            "from vesph.cuda import DeviceError\n"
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


def test_cuda_kernels_compile_to_ptx():
    """The real CUDA path (not the simulator): every kernel, with the physics functions as device
    functions, compiles to PTX for sm_90. Skipped where the CUDA toolkit libraries (NVVM, NVRTC)
    are not installed; `pip install -e ".[test,gpu]"` brings them (numba-cuda[cu12])."""
    proc = subprocess.run([sys.executable, str(HERE / "cuda_ptx_check.py")], env=_no_sim_env(),
                          capture_output=True, text=True, timeout=300)
    if proc.returncode == 3:
        pytest.skip(proc.stdout.strip())
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.count("chars of PTX") == 15
