"""The benchmark runs (tiny size) and its rows are measured, in the documented shape."""

from __future__ import annotations

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
KEYS = {"figure", "unit", "ours", "anchor", "anchor_value", "ratio"}


def _module():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location(
        "bench_gesture", ROOT / "benchmarks" / "gesture.py"
    )
    assert spec and spec.loader
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_benchmark_rows_at_tiny_size() -> None:
    mod = _module()
    rows = [*mod.graph_build(minutes=0.4), mod.synthesis(seconds=6.0), mod.naive_distance(64)]
    pops = mod.no_pops(seconds=8.0)
    assert 0 < pops["ours"] <= 1.0  # the strict criterion, through the benchmark's own measure
    rows.append(pops)
    for r in rows:
        assert set(r) == KEYS and r["ours"] > 0
        assert r["ratio"] == round(r["anchor_value"] / max(r["ours"], 1e-9), 3)
    acc = mod.annotation_accuracy()
    assert acc[0]["ours"] <= 2 and acc[1]["ours"] >= 90
