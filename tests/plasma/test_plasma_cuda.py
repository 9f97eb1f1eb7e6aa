"""The CUDA backend through Numba's CUDA simulator (no GPU here): same forces, same steps."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

SCRIPT = r"""
import json, numpy as np
from cgvr.plasma import PlasmaParams, init_plasma, brute_force_forces, step
from cgvr.plasma.cuda import compute_forces_cuda, step_cuda
p = PlasmaParams(cutoff=0.2)
s = init_plasma(120, p, 4)
f, u, c = compute_forces_cuda(s.positions, s.charges, p)
fb, ub = brute_force_forces(s.positions, s.charges, p)
a, b = s.copy(), s.copy()
for _ in range(2):
    step(a, p)
    step_cuda(b, p)
print(json.dumps({"force_err": float(np.abs(f - fb).max() / np.abs(fb).max()),
                  "u": u, "ub": ub, "neigh": c,
                  "pos_err": float(np.abs(a.positions - b.positions).max()),
                  "vel_err": float(np.abs(a.velocities - b.velocities).max())}))
"""


PTX_SCRIPT = r"""
import json, types
from numba import cuda, float64, int64
if not cuda.is_available():  # no GPU: compile for sm_80 (device functions ask the current device)
    import numba.cuda.dispatcher as d
    d.get_current_device = lambda: types.SimpleNamespace(compute_capability=(8, 0))
import cgvr.plasma.cuda as m
A2, A1, I1 = float64[:, ::1], float64[::1], int64[::1]
sigs = {
    "_hash_kernel": (A2, A1, float64, I1, I1),
    "_cell_table_kernel": (I1, I1, I1),
    "_force_kernel": (A2, A1, I1, I1, A1, float64, I1, A1, A2),
    "_drift_kernel": (A2, A2, A2, float64, float64, float64, float64),
    "_kick_kernel": (A2, A2, float64, float64),
}
out = {}
for name, sig in sigs.items():
    ptx, _ = cuda.compile_ptx(getattr(m, name).py_func, sig, cc=(8, 0))
    out[name] = {"entry": ".entry" in ptx, "calls": ptx.count("call."), "sqrt": ptx.count("sqrt")}
print(json.dumps(out))
"""


def _sim_env() -> dict[str, str]:
    return {**os.environ, "NUMBA_ENABLE_CUDASIM": "1"}


def _have_nvvm() -> bool:
    try:
        from numba.cuda.cudadrv.nvvm import NVVM

        NVVM()
    except Exception:
        return False
    return True


def test_cuda_kernels_match_cpu_and_brute_force() -> None:
    r = subprocess.run(
        [sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=240, env=_sim_env()
    )
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["force_err"] <= 1e-9
    assert abs(out["u"] - out["ub"]) <= 1e-9 * abs(out["ub"])
    assert out["neigh"] > 0
    assert out["pos_err"] <= 1e-12 and out["vel_err"] <= 1e-12


def test_cli_device_cuda_runs_on_the_simulator() -> None:
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "cgvr",
            "plasma",
            "run",
            "--n",
            "60",
            "--steps",
            "2",
            "--device",
            "cuda",
            "--cutoff",
            "0.3",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=240,
        env=_sim_env(),
    )
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["device"] == "cuda"


@pytest.mark.skipif(not _have_nvvm(), reason="the CUDA toolkit's NVVM (libnvvm) is not installed")
def test_kernels_compile_to_ptx_for_a_real_gpu() -> None:
    # the simulator runs the kernels as Python; this compiles them as a GPU would (sm_80 PTX),
    # the shared blocks of cgvr.plasma.kernels inlined as device code (no calls left)
    r = subprocess.run(
        [sys.executable, "-c", PTX_SCRIPT], capture_output=True, text=True, timeout=240
    )
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert len(out) == 5 and all(k["entry"] and k["calls"] == 0 for k in out.values())
    assert out["_force_kernel"]["sqrt"] > 0 and out["_drift_kernel"]["sqrt"] > 0
