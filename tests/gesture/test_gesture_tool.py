"""tools/build_gesture_db.py writes the generated library reproducibly, and it loads back."""

from __future__ import annotations

from pathlib import Path

from cgvr.gesture import load_database
from cgvr_testing import load_script


def test_build_gesture_db_is_reproducible(tmp_path: Path) -> None:
    tool = load_script("tools/build_gesture_db.py")
    a, b = tmp_path / "a", tmp_path / "b"
    assert tool.main([str(a), "--duration", "6", "--seed", "3"]) == 0
    assert tool.main([str(b), "--duration", "6", "--seed", "3"]) == 0
    for name in (
        "neutral.bvh",
        "neutral.gestures.json",
        "aggressive.bvh",
        "aggressive.gestures.json",
    ):
        assert (a / name).read_bytes() == (b / name).read_bytes()
    db = load_database(a / "neutral.bvh")
    assert db.meta["annotation"].endswith("neutral.gestures.json") and db.phrases
