"""Artwork records: image, real canvas size, reference object, anchor (paper §IV).

The catalogue shipped with the package (``data/artworks.json``) holds the paper's two
examples. A user adds their own artwork as a JSON record beside its image (the studio's guided
form writes one: click the reference object's two ends, type its real size, click where the
visitor stands); :func:`load_artwork` reads either a catalogue id or such a file.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from cgvr.core.errors import FileFormatError, InputError
from cgvr.core.io import (
    existing_file,
    read_text_limited,
    version_problem,
    write_text_atomic,
    writer_tag,
)

DATA = Path(__file__).parent / "data"
CATALOGUE = DATA / "artworks.json"
FORMAT = "cgvr-chromakey-artworks/1"
#: One artwork record saved on its own (the studio's guided form, :func:`save_artwork`).
RECORD_FORMAT = "cgvr-chromakey-artwork"
#: The newest catalogue / record format version this cgvr reads and writes.
ARTWORK_VERSION = 1
_FORMATS = ("cgvr-chromakey-artworks", RECORD_FORMAT)
ID_RE = re.compile(r"^[a-z0-9][a-z0-9-]{0,47}$")
MAX_IMAGE_PIXELS = 40_000_000


@dataclass(frozen=True)
class Reference:
    """An object of known real size in the artwork: its two ends in image pixels."""

    name: str
    size_cm: float
    p0: tuple[float, float]
    p1: tuple[float, float]

    @property
    def pixels(self) -> float:
        return math.dist(self.p0, self.p1)


@dataclass(frozen=True)
class Artwork:
    """One artwork record. ``anchor``: where the visitor's soles go (image pixels);
    ``anchor_kind``: ``"floor"`` (a floor line through the point) or ``"point"``."""

    id: str
    title: str
    image_path: Path
    reference: Reference
    anchor: tuple[float, float]
    anchor_kind: str = "floor"
    artist: str = ""
    year: str = ""
    canvas_cm: tuple[float, float] | None = None
    note: str = ""
    source: str = ""
    licence: str = ""

    @property
    def cm_per_px(self) -> float:
        """Scale of the picture at the reference object (cm per image pixel)."""
        return self.reference.size_cm / self.reference.pixels

    def image(self) -> np.ndarray:
        """The artwork's pixels, RGB uint8 (cached)."""
        return _load_image(str(self.image_path)).copy()

    def image_size(self) -> tuple[int, int]:
        """(width, height) of the image in pixels."""
        h, w = _load_image(str(self.image_path)).shape[:2]
        return w, h

    def to_dict(self) -> dict[str, Any]:
        w, h = self.image_size()
        return {
            "id": self.id,
            "title": self.title,
            "artist": self.artist,
            "year": self.year,
            "image": self.image_path.name,
            "width": w,
            "height": h,
            "canvas_cm": list(self.canvas_cm) if self.canvas_cm else None,
            "reference": {
                "name": self.reference.name,
                "size_cm": self.reference.size_cm,
                "p0": list(self.reference.p0),
                "p1": list(self.reference.p1),
                "pixels": self.reference.pixels,
            },
            "anchor": {"kind": self.anchor_kind, "point": list(self.anchor)},
            "cm_per_px": self.cm_per_px,
            "note": self.note,
            "source": self.source,
            "licence": self.licence,
        }


@lru_cache(maxsize=16)
def _load_image(path: str) -> np.ndarray:
    from cgvr.chromakey.media import read_image

    return read_image(path)


def _point(value: Any, what: str, where: str) -> tuple[float, float]:
    if (
        not isinstance(value, list | tuple)
        or len(value) != 2
        or not all(isinstance(v, int | float) and math.isfinite(v) for v in value)
    ):
        raise FileFormatError(f"{what} must be a point [x, y] in image pixels", path=where)
    return float(value[0]), float(value[1])


def artwork_from_dict(rec: dict[str, Any], base: Path, where: str = "artwork") -> Artwork:
    """Validate one record (``base``: the folder its image path is relative to)."""
    if not isinstance(rec, dict):
        raise FileFormatError("an artwork record must be a JSON object", path=where)
    aid = rec.get("id")
    if not isinstance(aid, str) or not ID_RE.match(aid):
        raise FileFormatError(
            f"artwork id {aid!r} must be lower-case letters, digits and hyphens", path=where
        )
    ref = rec.get("reference")
    if not isinstance(ref, dict):
        raise InputError(
            f"artwork {aid!r} has no reference object: the real-size scaling needs one object "
            "of known size in the picture (its two ends in pixels and its size in cm); add "
            '"reference": {"name": ..., "size_cm": ..., "p0": [x, y], "p1": [x, y]}'
        )
    size = ref.get("size_cm")
    if not isinstance(size, int | float) or not 0.5 <= size <= 100_000:
        raise FileFormatError(
            f"artwork {aid!r}: the reference size must be a number of cm (0.5–100000)", path=where
        )
    reference = Reference(
        str(ref.get("name", "reference")),
        float(size),
        _point(ref.get("p0"), "reference.p0", where),
        _point(ref.get("p1"), "reference.p1", where),
    )
    if reference.pixels < 4:
        raise InputError(
            f"artwork {aid!r}: the reference object's two ends are {reference.pixels:.1f} px "
            "apart; click its two ends further apart (at least 4 px)"
        )
    anchor = rec.get("anchor")
    if not isinstance(anchor, dict):
        raise FileFormatError(
            f"artwork {aid!r} has no anchor (where the visitor stands)", path=where
        )
    kind = anchor.get("kind", "floor")
    if kind not in ("floor", "point"):
        raise FileFormatError(f"anchor kind {kind!r} must be 'floor' or 'point'", path=where)
    image = rec.get("image")
    if not isinstance(image, str) or not image or "/" in image or "\\" in image:
        raise FileFormatError("image must be the file name of the artwork's image", path=where)
    canvas = rec.get("canvas_cm")
    canvas_t = None
    if canvas is not None:
        canvas_t = _point(canvas, "canvas_cm", where)
    art = Artwork(
        id=aid,
        title=str(rec.get("title") or aid),
        image_path=base / image,
        reference=reference,
        anchor=_point(anchor.get("point"), "anchor.point", where),
        anchor_kind=kind,
        artist=str(rec.get("artist", "")),
        year=str(rec.get("year", "")),
        canvas_cm=canvas_t,
        note=str(rec.get("note", "")),
        source=str(rec.get("source", "")),
        licence=str(rec.get("licence", "")),
    )
    existing_file(art.image_path)
    w, h = art.image_size()
    for name, (x, y) in (
        ("reference.p0", reference.p0),
        ("reference.p1", reference.p1),
        ("anchor", art.anchor),
    ):
        if not (-0.5 <= x <= w + 0.5 and -0.5 <= y <= h + 0.5):
            raise InputError(f"artwork {aid!r}: {name} ({x:g}, {y:g}) is outside the {w}×{h} image")
    return art


def check_artwork_version(doc: dict[str, Any], path: Path | str = "artwork") -> int:
    """The format version of a catalogue or record (SECURITY.md, saved files).

    Catalogues say ``"format": "cgvr-chromakey-artworks/1"`` (the version after the slash),
    records ``"format": "cgvr-chromakey-artwork", "version": 1``; a file without either (the
    records written before versions were) is version 1. Newer is refused naming its writer.
    """
    fmt = doc.get("format")
    version: object = doc.get("version", 1)
    if fmt is not None:
        name, slash, tail = str(fmt).partition("/")
        if name not in _FORMATS:
            raise FileFormatError(
                f"'format' is {str(fmt)[:80]!r}: not a chroma-key artwork record or catalogue",
                path=path,
            )
        if slash:
            if not tail.isdigit() or len(tail) > 9:
                raise FileFormatError(f"'format' {str(fmt)[:80]!r} has no version", path=path)
            version = int(tail)
    problem = version_problem(
        version, current=ARTWORK_VERSION, what="artwork", written_by=doc.get("written_by")
    )
    if problem:
        raise FileFormatError(problem, path=path)
    return version


def _read_records(path: Path) -> list[dict[str, Any]]:
    text = read_text_limited(path, 4 * 1024 * 1024, what="JSON")
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FileFormatError(f"not valid JSON: {exc.msg}", path=path, line=exc.lineno) from None
    if isinstance(doc, dict):
        check_artwork_version(doc, path)
    if isinstance(doc, dict) and "artworks" in doc:
        recs = doc["artworks"]
    elif isinstance(doc, dict):
        recs = [doc]
    else:
        recs = doc
    if not isinstance(recs, list) or not recs:
        raise FileFormatError('expected an artwork record or {"artworks": [...]}', path=path)
    return recs


@lru_cache(maxsize=1)
def catalogue() -> dict[str, Artwork]:
    """The artworks shipped with the package, by id."""
    out = {}
    for rec in _read_records(CATALOGUE):
        art = artwork_from_dict(rec, DATA, str(CATALOGUE))
        out[art.id] = art
    return out


def list_artworks() -> list[Artwork]:
    """Shipped artworks in catalogue order."""
    return list(catalogue().values())


def load_artwork(name_or_path: str | Path) -> Artwork:
    """A catalogue id (``henry-viii``) or a user's artwork JSON file."""
    key = str(name_or_path)
    cat = catalogue()
    if key in cat:
        return cat[key]
    p = Path(key)
    if p.suffix.lower() == ".json" or p.exists():
        p = existing_file(p)
        recs = _read_records(p)
        return artwork_from_dict(recs[0], p.parent, str(p))
    raise InputError(
        f"no artwork {key!r}: choose one of {', '.join(cat)} (`cgvr chromakey artworks`) or "
        "give an artwork JSON file"
    )


def save_artwork(art_dict: dict[str, Any], folder: Path) -> Path:
    """Write a user's artwork record as ``<id>.json`` in ``folder`` (beside its image)."""
    art = artwork_from_dict(art_dict, folder, "new artwork")
    path = folder / f"{art.id}.json"
    rec = {k: v for k, v in art.to_dict().items() if k not in {"width", "height", "cm_per_px"}}
    rec["reference"].pop("pixels", None)
    rec = {"format": RECORD_FORMAT, "version": ARTWORK_VERSION, "written_by": writer_tag(), **rec}
    write_text_atomic(path, json.dumps(rec, indent=2) + "\n")
    return path


__all__ = [
    "ARTWORK_VERSION",
    "CATALOGUE",
    "RECORD_FORMAT",
    "Artwork",
    "Reference",
    "artwork_from_dict",
    "catalogue",
    "check_artwork_version",
    "list_artworks",
    "load_artwork",
    "save_artwork",
]
