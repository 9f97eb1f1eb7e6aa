"""The benchmark runs (tiny size) and its rows are measured, in the documented shape."""

from __future__ import annotations

from cgvr_testing import BENCH_KEYS, load_script


def test_benchmark_rows_at_tiny_size() -> None:
    mod = load_script("benchmarks/gesture.py")
    rows = [*mod.graph_build(minutes=0.4), mod.synthesis(seconds=6.0), mod.naive_distance(64)]
    pops = mod.no_pops(seconds=8.0)
    assert 0 < pops["ours"] <= 1.0  # the strict criterion, through the benchmark's own measure
    rows.append(pops)
    for r in rows:
        assert set(r) == BENCH_KEYS and r["ours"] > 0
        assert r["ratio"] == round(r["anchor_value"] / max(r["ours"], 1e-9), 3)
    acc = mod.annotation_accuracy()
    assert acc[0]["ours"] <= 2 and acc[1]["ours"] >= 90
