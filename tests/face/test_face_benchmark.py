"""The benchmark runs (tiny size) and its timing rows are measured, not made up."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cgvr_testing import load_script


def _module():  # type: ignore[no-untyped-def]
    return load_script("benchmarks/face.py")


def test_benchmark_rows_at_tiny_size(shared_data: Path) -> None:
    mod = _module()
    mod.DATA = shared_data
    errs = mod.onset_errors(fps=30)
    assert len(errs) > 100 and np.median(errs) <= 1000 / 30 + 1e-6
    row = mod.face_stage(seconds=3)
    assert set(row) == {"figure", "unit", "ours", "anchor", "anchor_value", "ratio"}
    assert row["ours"] > 0
    assert row["ratio"] == round(row["anchor_value"] / row["ours"], 3)


def test_preview_rows_at_tiny_size(shared_data: Path) -> None:
    mod = _module()
    mod.DATA = shared_data
    rows = mod.preview_rows(seconds=1.0, fps=10.0)
    assert [r["unit"] for r in rows] == ["fps", "fps"]
    assert all(r["ours"] > 0 and r["anchor_value"] > 0 for r in rows)
