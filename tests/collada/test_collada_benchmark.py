"""The benchmark runs and prints its rows (at a tiny size; timings are not asserted)."""

from __future__ import annotations

import json
from pathlib import Path

from cgvr_testing import load_script

REPO = Path(__file__).resolve().parents[2]


def test_benchmark_rows(capsys) -> None:
    mod = load_script("benchmarks/collada.py")
    assert mod.main(["--quick", "--repeat", "1", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert rows and set(rows[0]) == {"figure", "unit", "ours", "anchor", "anchor_value", "ratio"}
    assert rows[0]["ours"] > 0 and rows[0]["anchor_value"] > 0
