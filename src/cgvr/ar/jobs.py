"""The AR file job for ``cgvr batch``: ``ar-track`` — the plane tracked in every video (see
cgvr.core.filejobs). The reference image is a parameter, so a manifest can give each video its
own (a column ``reference``)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from cgvr.core.command import to_jsonable
from cgvr.core.errors import InputError
from cgvr.core.filejobs import FileJob, Param
from cgvr.core.io import write_text_atomic
from cgvr.core.progress import ProgressFn

VIDEO_SUFFIXES = (".mp4", ".mov", ".mkv", ".avi", ".webm", ".m4v")

PARAMS = (
    Param("reference", str, "", "image of the planar target (per item: a manifest column)",
          per_item=True, path=True),
    Param("region", str, "", "the plane in the reference: x,y,w,h (default: the whole image)",
          per_item=True),
    Param("object", str, "cube", "cube, axes, or an .obj/.glb/.ply file", path=True),
    Param("object_size", float, 0.5, "object footprint, in plane widths", minimum=0.01),
    Param("up", str, "y", "the mesh file's up axis", choices=("y", "z")),
    Param("fov", float, 60.0, "horizontal field of view, degrees", minimum=1.0, maximum=179.0),
    Param("calibration", str, "", "camera JSON from `cgvr ar calibrate` (wins over fov)",
          path=True),
    Param("plane_width", float, 1.0, "real width of the region (pose units)", minimum=1e-9),
    Param("max_frames", int, 0, "stop after N frames (0: all; camera: 300)", minimum=0),
    Param("redetect_every", int, 30, "frames between SIFT checks while the plane is tracked by "
          "alignment (0: SIFT only when the track is lost)"),
    Param("sift_every_frame", bool, False, "the paper's loop only: full SIFT each frame"),
    Param("filter", bool, True, "smooth the drawn pose with a One-Euro filter (off: the raw "
          "pose)"),
    Param("video", bool, True, "also write the annotated video"),
)  # fmt: skip

#: The colours of the planes' outlines, in order (BGR).
COLORS = ((0, 255, 0), (255, 160, 0), (0, 160, 255), (255, 0, 255))


def _outputs(params: dict[str, Any]) -> tuple[str, ...]:
    return (".poses.csv", ".ar.json", *([".ar.mp4"] if params["video"] else []))


def parse_region(text: str) -> tuple[float, float, float, float] | None:
    if not text.strip():
        return None
    try:
        parts = [float(x) for x in text.split(",")]
    except ValueError:
        parts = []
    if len(parts) != 4 or not all(math.isfinite(v) for v in parts):
        raise InputError(f"region: expected x,y,w,h (four numbers), got {text!r}")
    return (parts[0], parts[1], parts[2], parts[3])


def tracker_config(params: dict[str, Any]) -> Any:
    """The tracker's settings from the job's parameters (paper 09 §3: SIFT, then alignment)."""
    from cgvr.ar.tracker import TrackerConfig

    if params["redetect_every"] < 0:
        raise InputError("--redetect-every is a number of frames, 0 or more")
    paper = params["sift_every_frame"]
    return TrackerConfig(use_flow=not paper, use_roi=not paper, refine=not paper,
                         redetect_every=params["redetect_every"], filter_pose=params["filter"],
                         plane_width=params["plane_width"])  # fmt: skip


def track_capture(
    cap: Any,
    info: Any,
    planes: list[tuple[str, tuple[float, float, float, float] | None, str]],
    params: dict[str, Any],
    *,
    output: Path | None,
    limit: int | None,
    progress: ProgressFn | None = None,
) -> tuple[list[list[Any]], Any]:
    """Track each plane ``(reference image, region, object)`` through the frames of ``cap``,
    drawing the objects into ``output`` (an .mp4 written atomically; None: no video). Returns
    (each plane's per-frame results, the intrinsics). Releases ``cap``; the work of both
    `cgvr ar track` and the ``ar-track`` job."""
    from cgvr.ar.pipeline import PlaneTarget
    from cgvr.ar.render import make_object
    from cgvr.ar.tracker import Tracker
    from cgvr.ar.video import read_image

    cfg = tracker_config(params)
    try:
        intr = camera_intrinsics(
            info.width, info.height, calibration=params["calibration"], fov=params["fov"]
        )
        targets = []
        for k, (img, region, obj) in enumerate(planes):
            tracker = Tracker(read_image(img), region, intr, cfg, fps=info.fps, name=Path(img).name)
            shape = make_object(obj, size=params["object_size"], up=params["up"])
            targets.append(PlaneTarget(tracker, shape, color=COLORS[k % len(COLORS)]))
        results = track_video(cap, info, targets, output=output, limit=limit, progress=progress)
    finally:
        cap.release()
    return results, intr


def camera_intrinsics(
    width: int, height: int, *, calibration: str | Path | None, fov: float
) -> Any:
    """The camera of a ``width`` x ``height`` video: a saved calibration (`cgvr ar calibrate`)
    scaled to that size when one is given, else a pinhole with horizontal field of view
    ``fov`` degrees."""
    from cgvr.ar.pose import Intrinsics

    if calibration:
        return Intrinsics.load(calibration).scaled_to(width, height)
    return Intrinsics.from_fov(width, height, fov)


def track_video(
    cap: Any,
    info: Any,
    targets: list[Any],
    *,
    output: Path | None,
    limit: int | None,
    progress: ProgressFn | None = None,
) -> list[list[Any]]:
    """Run the tracking ``targets`` (:class:`~cgvr.ar.pipeline.PlaneTarget`) over the frames of
    ``cap`` (at most ``limit``), drawing into ``output`` (an .mp4 written atomically: any failure
    leaves none; None: no video). Returns each target's per-frame results; ``cap`` stays open
    (the caller releases it)."""
    from cgvr.ar.pipeline import track_frames
    from cgvr.ar.video import VideoWriter, frames_of

    total = min(info.frames, limit) if info.frames and limit else (info.frames or limit)
    writer = None if output is None else VideoWriter(output, info.fps, (info.width, info.height))
    try:
        results = track_frames(frames_of(cap, limit), targets, fps=info.fps, total=total,
                               sink=writer, progress=progress)  # fmt: skip
    except BaseException:
        if writer:
            writer.abort()
        raise
    if writer:
        writer.close()
    return results


def run_ar_track(
    video: Path, params: dict[str, Any], out_stem: Path, progress: ProgressFn | None = None
) -> list[Path]:
    """Track the reference's plane through one video (what `cgvr ar track REF VIDEO -o OUT
    --poses P` writes): the poses CSV, a summary JSON and the annotated video."""
    from cgvr.ar.pipeline import summary, write_poses
    from cgvr.ar.video import open_video

    if not params["reference"]:
        raise InputError(
            f"{video.name}: no reference image; give one (--params reference=cover.png, or a "
            "'reference' column in the manifest)"
        )
    region = parse_region(params["region"])
    tracker_config(params)  # (bad settings before the video is opened)
    cap, info = open_video(video)
    mp4 = Path(f"{out_stem}.ar.mp4")
    results, intr = track_capture(cap, info, [(params["reference"], region, params["object"])],
                                  params, output=mp4 if params["video"] else None,
                                  limit=params["max_frames"] or None,
                                  progress=progress)  # fmt: skip
    if not results[0]:
        raise InputError(f"{video.name}: the video has no frames that decode")
    poses = Path(f"{out_stem}.poses.csv")
    write_poses(poses, results[0])
    doc = {"video": video.name, "reference": Path(params["reference"]).name,
           "intrinsics": intr.to_dict(), **summary(results[0])}  # fmt: skip
    meta = Path(f"{out_stem}.ar.json")
    write_text_atomic(meta, json.dumps(to_jsonable(doc), indent=2) + "\n")
    return [poses, meta, *([mp4] if params["video"] else [])]


JOBS = [
    FileJob(
        "ar-track",
        "a planar target tracked through videos: poses CSV, summary, annotated video",
        run_ar_track,
        VIDEO_SUFFIXES,
        _outputs,
        PARAMS,
        system="ar",
    )
]
