"""The benchmark runs at a tiny size and prints well-formed rows."""

from __future__ import annotations

import json

from cgvr_testing import BENCH_KEYS, load_script


def test_benchmark_quick_json(capsys):
    mod = load_script("benchmarks/ar.py")
    assert mod.main(["--quick", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert rows and all(set(r) == BENCH_KEYS for r in rows)
    speed = [r for r in rows if r["figure"].startswith("speed")]
    assert speed and all(r["ours"] > 0 and r["anchor_value"] > 0 for r in speed)
