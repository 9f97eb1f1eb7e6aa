"""The benchmark runs at a tiny size and its rows are measured, in the documented format."""

from __future__ import annotations

from cgvr_testing import BENCH_KEYS, load_script


def test_benchmark_rows_at_tiny_size() -> None:
    mod = load_script("benchmarks/talkinghead.py")
    text = "Hello there. How are you today?"
    rtf, first = mod.rtf(text)
    sync = mod.sync(text)
    for row in (rtf, first, sync):
        assert set(row) == BENCH_KEYS
        assert row["ours"] > 0 and row["anchor_value"] > 0
    assert (
        rtf["ratio"] == round(rtf["ours"] / rtf["anchor_value"], 3)
        or abs(rtf["ratio"] - rtf["ours"] / rtf["anchor_value"]) < 0.01
    )
    assert sync["ours"] < 1000 / 60  # visemes start with the sound, within a 60 fps frame
