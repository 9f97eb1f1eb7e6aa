"""benchmarks/plasma.py runs at a tiny size and prints the documented JSON rows."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "plasma.py"


def test_benchmark_rows(capsys) -> None:
    spec = importlib.util.spec_from_file_location("plasma_bench", BENCH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert (
        mod.main(
            [
                "--sizes",
                "4096",
                "--steps",
                "1",
                "--frames",
                "1",
                "--render-n",
                "500",
                "--size",
                "64x48",
                "--no-lammps",
                "--json",
            ]
        )
        == 0
    )
    rows = json.loads(capsys.readouterr().out)
    assert {tuple(sorted(r)) for r in rows} == {
        ("anchor", "anchor_value", "figure", "ours", "ratio", "unit")
    }
    assert rows[0]["anchor_value"] == 0.00348
    assert len(rows) == 3 + 5
    assert all(r["ratio"] > 0 for r in rows)
