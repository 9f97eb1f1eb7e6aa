"""Viseme profiles carry a format version (SECURITY.md, saved files): a file without one is
version 1, a newer one is refused naming what wrote it, the current one round-trips."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cgvr.core.errors import FileFormatError
from cgvr.face import default_profile_dict, load_profile
from cgvr.face.profile import PROFILE_VERSION, profile_from_dict

REGRESSION = Path(__file__).resolve().parents[2] / "fuzz" / "regressions" / "viseme-profile"


def test_written_profile_carries_its_version_and_round_trips(tmp_path: Path, capsys) -> None:
    from cgvr.cli import main

    out = tmp_path / "p.json"
    assert main(["face", "profile", "-o", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["format"] == "cgvr-viseme-profile" and doc["version"] == PROFILE_VERSION
    assert doc["written_by"].startswith("cgvr ")
    a, b = load_profile(out), profile_from_dict(default_profile_dict())
    for name in ("neutral", "low", "high", "alpha", "theta"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
    assert a.raw == doc


def test_missing_version_is_version_1(tmp_path: Path) -> None:
    doc = default_profile_dict()
    del doc["version"], doc["format"], doc["written_by"]
    p = tmp_path / "old.json"
    p.write_text(json.dumps(doc))
    prof = load_profile(p)
    assert prof.raw["version"] == 1 and prof.raw["format"] == "cgvr-viseme-profile"
    assert np.array_equal(prof.neutral, profile_from_dict(default_profile_dict()).neutral)


def test_newer_version_refused_naming_its_writer(tmp_path: Path, capsys) -> None:
    from cgvr.cli import main

    doc = default_profile_dict() | {"version": PROFILE_VERSION + 1, "written_by": "cgvr 9.0.0"}
    p = tmp_path / "new.json"
    p.write_text(json.dumps(doc))
    with pytest.raises(FileFormatError, match=r"version 2 was written by a newer cgvr \(cgvr 9"):
        load_profile(p)
    code = main(["face", "profile", "--profile", str(p), "-o", str(tmp_path / "o.json")])
    err = capsys.readouterr().err
    assert code == 2 and "upgrade cgvr" in err and "Traceback" not in err
    assert not (tmp_path / "o.json").exists()


@pytest.mark.parametrize(
    "bad,message",
    [
        ({"version": 0}, "does not exist"),
        ({"version": "1"}, "must be an integer"),
        ({"version": True}, "must be an integer"),
        ({"format": "cgvr-gestures"}, "not a viseme profile"),
    ],
)
def test_bad_versions_refused(bad: dict, message: str) -> None:
    with pytest.raises(FileFormatError, match=message):
        profile_from_dict(default_profile_dict() | bad)


def test_kept_fuzz_input_still_refused_cleanly() -> None:
    for p in REGRESSION.glob("*.json"):
        with pytest.raises(FileFormatError):
            load_profile(p)
