"""Artwork records and catalogues carry a format version (SECURITY.md, saved files): without
one a file is version 1, a newer one is refused naming its writer, the current one round-trips,
and the shipped catalogue still reads."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cgvr.chromakey.catalogue import (
    ARTWORK_VERSION,
    CATALOGUE,
    RECORD_FORMAT,
    catalogue,
    load_artwork,
    save_artwork,
)
from cgvr.chromakey.media import write_image
from cgvr.core.errors import FileFormatError


def _user_art(tmp_path: Path) -> Path:
    """A user's record as written before versions (no format, no version)."""
    write_image(tmp_path / "wall.png", np.full((200, 300, 3), 180, np.uint8))
    rec = {
        "id": "my-wall",
        "title": "My wall",
        "image": "wall.png",
        "canvas_cm": [375, 250],
        "reference": {"name": "door", "size_cm": 200, "p0": [50, 20], "p1": [50, 180]},
        "anchor": {"kind": "floor", "point": [150, 190]},
    }
    path = tmp_path / "my-wall.json"
    path.write_text(json.dumps(rec))
    return path


def test_shipped_catalogue_is_version_1_and_reads() -> None:
    doc = json.loads(CATALOGUE.read_text())
    assert doc["format"] == "cgvr-chromakey-artworks/1"
    assert {"henry-viii", "great-wave"} <= set(catalogue())


def test_saved_record_carries_its_version_and_round_trips(tmp_path: Path) -> None:
    old = load_artwork(_user_art(tmp_path))  # a record without any version: version 1
    rec = json.loads((tmp_path / "my-wall.json").read_text())
    assert "version" not in rec and "format" not in rec
    rec["id"] = "my-wall-2"
    path = save_artwork(rec, tmp_path)
    saved = json.loads(path.read_text())
    assert saved["format"] == RECORD_FORMAT and saved["version"] == ARTWORK_VERSION
    assert saved["written_by"].startswith("cgvr ")
    again = load_artwork(path)
    assert again.reference == old.reference and again.anchor == old.anchor
    assert again.canvas_cm == old.canvas_cm and again.title == old.title


def _write(tmp_path: Path, doc: dict) -> Path:
    p = tmp_path / "art.json"
    p.write_text(json.dumps(doc))
    return p


def test_newer_record_refused_naming_its_writer(tmp_path: Path, capsys) -> None:
    rec = json.loads(_user_art(tmp_path).read_text())
    p = _write(tmp_path, {"format": RECORD_FORMAT, "version": 2, "written_by": "cgvr 3.0", **rec})
    with pytest.raises(FileFormatError, match=r"version 2 was written by a newer cgvr \(cgvr 3.0"):
        load_artwork(p)
    from cgvr.cli import main

    code = main(["chromakey", "composite", str(p), "--artwork", str(p), "--height", "170",
                 "-o", str(tmp_path / "out.png")])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and "upgrade cgvr" in err and "Traceback" not in err
    assert not (tmp_path / "out.png").exists()


def test_newer_catalogue_refused(tmp_path: Path) -> None:
    rec = json.loads(_user_art(tmp_path).read_text())
    p = _write(tmp_path, {"format": "cgvr-chromakey-artworks/3", "artworks": [rec]})
    with pytest.raises(FileFormatError, match="version 3 was written by a newer cgvr"):
        load_artwork(p)
    p = _write(tmp_path, {"format": "cgvr-chromakey-artworks/1", "artworks": [rec]})
    assert load_artwork(p).id == rec["id"]


@pytest.mark.parametrize(
    "extra,message",
    [
        ({"format": "cgvr-gestures"}, "not a chroma-key artwork"),
        ({"format": "cgvr-chromakey-artworks/x"}, "has no version"),
        ({"format": RECORD_FORMAT, "version": 0}, "does not exist"),
        ({"format": RECORD_FORMAT, "version": "1"}, "must be an integer"),
    ],
)
def test_bad_versions_refused(tmp_path: Path, extra: dict, message: str) -> None:
    rec = json.loads(_user_art(tmp_path).read_text())
    with pytest.raises(FileFormatError, match=message):
        load_artwork(_write(tmp_path, rec | extra))
