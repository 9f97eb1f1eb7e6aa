"""The benchmark script runs (at its smallest size) and prints rows in the agreed shape."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from cgvr_testing import load_script

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "speech.py"


def test_benchmark_quick_json_rows() -> None:
    out = subprocess.run(
        [sys.executable, str(BENCH), "--quick", "--json"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    rows = json.loads(out.stdout)
    assert rows and set(rows[0]) == {"figure", "unit", "ours", "anchor", "anchor_value", "ratio"}
    assert rows[0]["unit"] == "ms" and rows[0]["ours"] <= 25.0


def test_benchmark_module_imports() -> None:
    mod = load_script("benchmarks/speech.py")
    assert callable(mod.rows) and callable(mod.plain_pocketsphinx)
