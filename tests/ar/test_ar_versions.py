"""AR calibration JSON carries a format version (SECURITY.md, saved files): a file without one
(what `cgvr ar calibrate` wrote before) is version 1, a newer one is refused naming its
writer, the current one round-trips."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cgvr.ar.pose import CALIBRATION_FORMAT, CALIBRATION_VERSION, Intrinsics
from cgvr.core.errors import FileFormatError

CAM = Intrinsics(700.0, 710.0, 330.0, 235.0, 640, 480, (0.1, -0.2, 0.0, 0.0, 0.01), 0.2)


def test_saved_calibration_carries_its_version_and_round_trips(tmp_path: Path) -> None:
    CAM.save(tmp_path / "cam.json")
    doc = json.loads((tmp_path / "cam.json").read_text())
    assert doc["format"] == CALIBRATION_FORMAT and doc["version"] == CALIBRATION_VERSION
    assert doc["written_by"].startswith("cgvr ")
    assert Intrinsics.load(tmp_path / "cam.json") == CAM


def test_unversioned_file_is_version_1(tmp_path: Path) -> None:
    (tmp_path / "old.json").write_text(json.dumps(CAM.to_dict()))  # the layout written before
    assert "version" not in CAM.to_dict()
    assert Intrinsics.load(tmp_path / "old.json") == CAM


def test_newer_version_refused_naming_its_writer(tmp_path: Path, capsys) -> None:
    doc = {"format": CALIBRATION_FORMAT, "version": 4, "written_by": "cgvr 5.2", **CAM.to_dict()}
    p = tmp_path / "new.json"
    p.write_text(json.dumps(doc))
    with pytest.raises(FileFormatError, match=r"version 4 was written by a newer cgvr \(cgvr 5.2"):
        Intrinsics.load(p)


@pytest.mark.parametrize(
    "extra,message",
    [
        ({"format": "cgvr-viseme-profile"}, "not a cgvr calibration"),
        ({"version": 0}, "does not exist"),
        ({"version": 1.5}, "must be an integer"),
    ],
)
def test_bad_versions_refused(tmp_path: Path, extra: dict, message: str) -> None:
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(CAM.to_dict() | extra))
    with pytest.raises(FileFormatError, match=message):
        Intrinsics.load(p)
