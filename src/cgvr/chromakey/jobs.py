"""The chroma-key file job for ``cgvr batch``: ``chromakey`` — every visitor video (or photo) of
the day into the painting (see cgvr.core.filejobs). A manifest gives each visitor's height.

This is the one definition `cgvr chromakey composite` is built from: the keyer's and the
camera's options are the job's parameters, and :func:`composite_file` is the work both the
command and the batch call."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

from cgvr.core.command import to_jsonable
from cgvr.core.errors import InputError
from cgvr.core.filejobs import FileJob, Param
from cgvr.core.io import write_text_atomic
from cgvr.core.progress import ProgressFn

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
VIDEO_SUFFIXES = (".mp4", ".mov", ".mkv", ".webm", ".avi")

#: The keyer's settings (cgvr.chromakey.keyer.KeySettings): measured from the frame unless given.
KEY_PARAMS = (
    Param("method", str, "distance", "soft matte by YCbCr distance to the sheet (OBS-like, with "
          "un-mixing), or Keylight-style colour difference", choices=("distance", "difference")),
    Param("key_color", str, None, "the sheet's colour as hex RRGGBB (default: measured from the "
          "frame border)"),
    Param("similarity", float, None, "0–1: distance below which a pixel is sheet (default: from "
          "the noise)"),
    Param("smoothness", float, None, "0–1: width of the soft edge above the similarity"),
    Param("spill", float, 1.0, "despill strength 0–1"),
    Param("despill", str, "average", "limit the key channel to the average or max of the other "
          "two", choices=("average", "max", "off")),
    Param("erode", int, 0, "shrink the matte by N px (<0 grows)"),
    Param("feather", float, 0.0, "blur the matte edge (sigma, px)"),
    Param("garbage", str, None, "garbage-matte polygon X,Y;X,Y;... in frame pixels: outside it "
          "is always sheet"),
    Param("temporal", float, None, "0–1 temporal smoothing of the matte for video (default 0.5 "
          "for video, 0 for a photo)"),
    Param("sharpen", bool, True, "sharpen the matte's hard edges that the chroma (4:2:0) "
          "blurred"),
    Param("guided", bool, True, "luma-guided refinement of the edge band (4:2:0 video, JPEG "
          "ringing)"),
    Param("plate_every", int, 4, "video: re-measure the sheet's clean plate every N frames "
          "(1 = every frame)"),
)  # fmt: skip

#: A calibrated camera measures the visitor's height when none is given (all three or none).
CAMERA_PARAMS = (
    Param("camera_height", float, None, "camera's optical centre above the floor, cm"),
    Param("camera_pitch", float, None, "camera tilt below the horizontal, degrees"),
    Param("camera_vfov", float, None, "camera's vertical field of view, degrees"),
)

PARAMS = (
    Param("artwork", str, "henry-viii", "catalogue id (`cgvr chromakey artworks`) or a JSON file",
          path=True),
    Param("height", float, None, "the visitor's height in cm, 50–250 (wins over a measured "
          "height; per item: a manifest column)", per_item=True),
    Param("anchor_x", float, None, "photos: move the visitor along the floor line (artwork "
          "pixel column)", per_item=True),
    Param("max_frames", int, None, "videos: stop after this many frames", minimum=1),
    *CAMERA_PARAMS,
    *KEY_PARAMS,
)  # fmt: skip


def hex_color(text: str) -> tuple[float, float, float]:
    """``30B040`` / ``#30b040`` → (48, 176, 64); an InputError otherwise."""
    m = re.fullmatch(r"#?([0-9a-fA-F]{6})", text.strip())
    if not m:
        raise InputError(f"--key-color {text!r} is not a hex colour like 30B040")
    v = m.group(1)
    return (int(v[0:2], 16), int(v[2:4], 16), int(v[4:6], 16))


def polygon(text: str) -> tuple[tuple[float, float], ...]:
    """``X,Y;X,Y;X,Y`` → the garbage-matte polygon; an InputError otherwise."""
    try:
        pts = tuple(
            (float(a), float(b))
            for a, b in (pair.split(",") for pair in text.replace(" ", "").split(";") if pair)
        )
    except ValueError:
        raise InputError(f"--garbage {text!r}: give points as X,Y;X,Y;X,Y") from None
    if len(pts) < 3 or not all(math.isfinite(c) for p in pts for c in p):
        raise InputError("--garbage needs at least three finite X,Y points")
    return pts


def key_settings(params: dict[str, Any], *, video: bool = False) -> Any:
    """The keyer's :class:`~cgvr.chromakey.keyer.KeySettings` from the job's parameters
    (missing ones at their defaults), checked."""
    from cgvr.chromakey.keyer import KeySettings

    p = {q.name: q.default for q in KEY_PARAMS} | {
        k: v for k, v in params.items() if k in {q.name for q in KEY_PARAMS}
    }
    temporal = p["temporal"] if p["temporal"] is not None else (0.5 if video else 0.0)
    return KeySettings(
        method=p["method"],
        key_color=hex_color(p["key_color"]) if p["key_color"] else None,
        similarity=p["similarity"],
        smoothness=p["smoothness"],
        spill=p["spill"],
        despill=p["despill"],
        erode=p["erode"],
        feather=p["feather"],
        garbage=polygon(p["garbage"]) if p["garbage"] else None,
        temporal=temporal,
        sharpen=p["sharpen"],
        guided=p["guided"],
        plate_every=p["plate_every"],
    ).checked()


def calibration(params: dict[str, Any]) -> Any:
    """The camera calibration of the parameters, or None when none of the three is given."""
    from cgvr.chromakey.realsize import CameraCalibration

    vals = tuple(params.get(p.name) for p in CAMERA_PARAMS)
    if all(v is None for v in vals):
        return None
    if any(v is None for v in vals):
        raise InputError(
            "to measure the height give all of --camera-height, --camera-pitch and --camera-vfov"
        )
    return CameraCalibration(*vals).checked()  # type: ignore[arg-type]


def is_video(path: Path) -> bool:
    return path.suffix.lower() in VIDEO_SUFFIXES


def composite_file(
    src: Path, out: Path, params: dict[str, Any], progress: ProgressFn | None = None
) -> tuple[Any, dict[str, Any], Any]:
    """Key ``src`` (a photo or video) and composite the visitor into the artwork at real size
    (paper 10: scale = visitor height / reference height × reference pixels), written to ``out``
    atomically. Returns (the artwork, a summary, for a photo its placement and warnings; the
    photo's :class:`~cgvr.chromakey.pipeline.KioskFrame`, None for a video)."""
    from cgvr.chromakey.catalogue import load_artwork
    from cgvr.chromakey.keyer import Keyer
    from cgvr.chromakey.media import read_image, write_image
    from cgvr.chromakey.pipeline import composite_into_artwork, composite_video
    from cgvr.chromakey.realsize import check_height

    art = load_artwork(params["artwork"])
    height = params.get("height")
    if height is not None:
        check_height(height)
    cal = calibration(params)
    if height is None and cal is None:
        raise InputError(
            f"{src.name}: give the visitor's height (--height 174, or a 'height' column in the "
            "manifest) or a camera calibration (--camera-height, --camera-pitch, --camera-vfov) "
            "to measure it"
        )
    video = is_video(src)
    if video != is_video(out):
        raise InputError("a video input needs an .mp4 output, and an image input a .png/.jpg")
    settings = key_settings(params, video=video)
    if video:
        info = composite_video(src, out, art, height_cm=height, settings=settings,
                               calibration=cal, progress=progress,
                               max_frames=params.get("max_frames"))  # fmt: skip
        return art, {**info}, None
    result = composite_into_artwork(read_image(src), art, height_cm=height,
                                    keyer=Keyer(settings), calibration=cal,
                                    anchor_x=params.get("anchor_x"))  # fmt: skip
    write_image(out, result.image)
    return art, {**result.info(), "warnings": list(result.warnings)}, result


def _outputs(params: dict[str, Any]) -> tuple[str, ...]:
    return (".composite.png (.mp4 for a video)", ".composite.json")


def run_chromakey(
    src: Path, params: dict[str, Any], out_stem: Path, progress: ProgressFn | None = None
) -> list[Path]:
    """One green-screen photo or video into the artwork at real size (what `cgvr chromakey
    composite IN --artwork A --height H -o OUT` writes), plus ``STEM.composite.json``."""
    suffix = ".mp4" if is_video(src) else ".png"
    out = Path(f"{out_stem}.composite{suffix}")
    art, info, _ = composite_file(src, out, params, progress)
    doc = {"input": src.name, "artwork": art.id, "output": out.name, **info}
    meta = Path(f"{out_stem}.composite.json")
    write_text_atomic(meta, json.dumps(to_jsonable(doc), indent=2) + "\n")
    return [out, meta]


JOBS = [
    FileJob(
        "chromakey",
        "green-screen photos or videos composited into a painting at real size",
        run_chromakey,
        IMAGE_SUFFIXES + VIDEO_SUFFIXES,
        _outputs,
        PARAMS,
        system="chromakey",
    )
]
