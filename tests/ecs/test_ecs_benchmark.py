"""benchmarks/ecs.py runs at a tiny size and gives well-formed rows (not timed here)."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "ecs.py"


def test_benchmark_runs_small(capsys) -> None:
    spec = importlib.util.spec_from_file_location("ecs_benchmark", BENCH)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up
    spec.loader.exec_module(mod)
    rows = mod.run(n=300, repeat=1, edits=50)
    assert len(rows) == 22
    assert sum(r["figure"].startswith("esper surface") for r in rows) == 4
    for r in rows:
        assert set(r) == {"figure", "unit", "ours", "anchor", "anchor_value", "ratio"}
        assert r["ours"] > 0 and r["anchor_value"] > 0
    assert mod.main(["--n", "200", "--repeat", "1", "--json"]) == 0
    assert len(json.loads(capsys.readouterr().out)) == 22
    assert mod.main(["--n", "200", "--repeat", "1", "--rounds", "2"]) == 0
    out = capsys.readouterr().out
    assert "esper surface: add + remove" in out and "1-min load" in out
    merged = mod.median_rows([rows, rows])
    assert [r["ours"] for r in merged] == [r["ours"] for r in rows]
