"""`benchmarks/expression.py` works (tiny sizes, on the shipped set; the figures are the
benchmark's job, not the tests')."""

from __future__ import annotations

from pathlib import Path

from cgvr.expression import read_set, sample_dir
from cgvr_testing import load_script

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "expression.py"


def test_benchmark_rows() -> None:
    bench = load_script("benchmarks/expression.py")
    samples = read_set(sample_dir())
    tables: list[str] = []
    rows, base, test = bench.recognition_rows(samples, tables)
    rows += bench.adaptation_rows(base, test)
    rows += bench.speed_rows(samples, 0.1, modes=(True,))
    rows += bench.profile_rows(samples, 3)
    rows += bench.video_rows(samples, 8)
    keys = {"figure", "unit", "ours", "anchor", "anchor_value", "ratio"}
    assert all(set(r) == keys for r in rows)
    assert len([r for r in rows if r["figure"].startswith("rate ")]) == 14
    assert len(tables) == 2 and all("true \\ predicted" in t for t in tables)
    assert all(r["ours"] > 0 for r in rows if r["unit"] == "ms")
    assert all(r["ours"] > 0 for r in rows if r["unit"] == "fps")
    r = bench.row("x", "s", 2.0, "a", 4.0, False)
    assert r["ratio"] == 2.0
