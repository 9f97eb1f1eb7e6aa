"""``cgvr ar ...``: track a plane in a video and draw an object on it, one-image homography,
camera calibration, and the embedded sample."""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from cgvr.ar.jobs import JOBS, parse_region, track_capture, tracker_config
from cgvr.core.command import add_command, add_group, emit, log
from cgvr.core.errors import InputError
from cgvr.core.filejobs import add_file_command, given
from cgvr.core.progress import progress_bar

TRACK = JOBS[0]


def _region(text: str) -> tuple[float, float, float, float]:
    try:
        parts = [float(x) for x in text.split(",")]
    except ValueError:
        parts = []
    if len(parts) != 4:
        raise argparse.ArgumentTypeError(f"expected x,y,w,h (four numbers), got {text!r}")
    return (parts[0], parts[1], parts[2], parts[3])


def _region_text(text: str) -> str:
    """``--region`` checked as the command line is parsed (the job's parameter is the text)."""
    _region(text)
    return text


def _pattern(text: str) -> tuple[int, int]:
    try:
        a, b = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected COLSxROWS inner corners like 9x6, got {text!r}"
        ) from None
    if a < 2 or b < 2:
        raise argparse.ArgumentTypeError("a checkerboard has at least 2×2 inner corners")
    return (a, b)


def emit_tracking(
    args: argparse.Namespace, out: dict[str, Any], lines: Callable[[], list[str]]
) -> int:
    """Print a tracking command's result (``track``, ``track-model``): ``out`` as the JSON
    document, or ``lines()`` and a "wrote …" line for each output it was given (``-o``,
    ``--poses``). Returns the exit code, 0."""
    emit(
        args,
        out,
        lambda: "\n".join([*lines(), *(f"wrote {p}" for p in (args.output, args.poses) if p)]),
    )
    return 0


def _track(args: argparse.Namespace, params: dict[str, Any]) -> int:
    from cgvr.ar.pipeline import summary, write_poses
    from cgvr.ar.video import open_camera, open_video

    if (args.input is None) == (args.camera is None):
        raise InputError("give either a VIDEO file or --camera INDEX (not both)")
    if args.camera is None and args.output is None:
        raise InputError("give -o OUT.mp4 for the annotated video (and/or --poses poses.csv)")
    if given(args, "fov") and given(args, "calibration"):
        raise InputError("give --fov or --calibration, not both (the calibration has the fov)")
    planes = [(params["reference"], parse_region(params["region"]), params["object"])]
    for extra in args.plane or []:
        img, _, obj = extra.partition(":")
        planes.append((img, None, obj or "axes"))
    tracker_config(params)  # (bad settings before the camera opens)
    cap, info = open_camera(args.camera) if args.camera is not None else open_video(args.input)
    limit = params["max_frames"] or (None if args.camera is None else 300)
    t0 = time.perf_counter()
    with progress_bar("Tracking") as bar:
        results, intr = track_capture(
            cap, info, planes, params, output=args.output, limit=limit, progress=bar
        )
    elapsed = time.perf_counter() - t0
    if not results[0]:
        raise InputError("the video has no frames that decode")
    if args.poses:
        write_poses(args.poses, results[0])
        for k, res in enumerate(results[1:], start=2):
            p = Path(args.poses)
            write_poses(p.with_name(f"{p.stem}-{k}{p.suffix}"), res)
    shown = [args.reference, *(img for img, _, _ in planes[1:])]
    out = {
        "output": args.output,
        "poses": args.poses,
        "fps": len(results[0]) / elapsed if elapsed > 0 else None,
        "intrinsics": intr.to_dict(),
        "planes": [{"reference": s, **summary(r)} for s, r in zip(shown, results, strict=True)],
    }

    def human() -> list[str]:
        lines = [f"{len(results[0])} frames at {out['fps']:.1f} fps (tracking + drawing)"]
        for p in out["planes"]:
            lines.append(
                f"  {p['reference']}: tracked in {p['tracked']}/{p['frames']} frames, "
                f"{p['mean_inliers']:.0f} inliers on average, {p['methods']}"
            )
        return lines

    return emit_tracking(args, out, human)


def _homography(args: argparse.Namespace) -> int:
    from cgvr.ar.features import build_reference, find_plane
    from cgvr.ar.video import read_image

    ref = build_reference(read_image(args.reference), args.region)
    img = read_image(args.image)
    det = find_plane(ref, img, affine_fallback=not args.no_affine)
    out = {
        "found": det.H is not None,
        "H": None if det.H is None else det.H.tolist(),
        "inliers": det.inliers,
        "matches": det.matches,
        "method": det.method,
        "reference_features": len(ref.features),
    }

    def human() -> str:
        if det.H is None:
            return f"plane not found ({det.inliers} inliers of {det.matches} matches)"
        rows = "\n".join("  " + "  ".join(f"{v: .6g}" for v in row) for row in det.H)
        return (
            f"H (reference px → image px), {det.inliers} inliers of {det.matches} matches, "
            f"{det.method}:\n{rows}"
        )

    emit(args, out, human)
    return 0 if det.H is not None else 1


def _calibrate(args: argparse.Namespace) -> int:
    from cgvr.ar.pose import calibrate_from_frames
    from cgvr.ar.video import frames_of, open_video

    cap, info = open_video(args.video)
    try:
        step = max(1, args.every)
        frames = (f for i, f in enumerate(frames_of(cap, args.max_frames or None)) if i % step == 0)
        total = (info.frames // step) if info.frames else None
        with progress_bar("Calibrating") as bar:
            cal = calibrate_from_frames(
                frames, args.pattern, args.square, progress=bar, total=total
            )
    finally:
        cap.release()
    cal.intrinsics.save(args.output)
    out = {
        "output": args.output,
        "views_used": cal.views_used,
        "frames_seen": cal.frames_seen,
        **cal.intrinsics.to_dict(),
    }
    i = cal.intrinsics
    emit(
        args,
        out,
        f"fx {i.fx:.1f} fy {i.fy:.1f} cx {i.cx:.1f} cy {i.cy:.1f} px, RMS {i.rms:.3f} px "
        f"from {cal.views_used} views; wrote {args.output}",
    )
    return 0


def _sample(args: argparse.Namespace) -> int:
    from cgvr.ar.synth import write_sample

    folder = Path(args.folder)
    if folder.exists() and not folder.is_dir():
        raise InputError(f"{folder} is a file; give a folder to write the sample into")
    log(f"rendering {args.frames} frames of the sample poster…")
    out = write_sample(folder, frames=args.frames)
    emit(
        args,
        out,
        f"wrote {out['reference']}, {out['video']} and {out['truth']}\n"
        f"try: cgvr ar track {out['reference']} {out['video']} -o {folder / 'tracked.mp4'} "
        f"--poses {folder / 'poses.csv'}",
    )
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    g = add_group(
        subparsers,
        "ar",
        help="markerless AR: track a textured plane with SIFT, draw a 3-D object on it",
        description="Markerless augmented reality (paper 09): SIFT features of a plane you choose\n"
        "in "
        "a reference image are found in each video frame; the homography gives the camera pose\n"
        "and a virtual object (cube, axes, OBJ/glTF/PLY) is drawn on the plane.\n\n"
        "examples:\n"
        "  cgvr ar sample demo/                                  # reference + generated video\n"
        "  cgvr ar track demo/reference.png demo/video.mp4 -o demo/out.mp4 --poses demo/poses.csv\n"
        "  cgvr ar homography graf1.png graf3.png --json\n"
        "  cgvr ar calibrate board.mp4 -o cam.json",
    )
    p = add_file_command(
        g,
        TRACK,
        _track,
        name="track",
        help="track the plane in a video (or a camera) and draw an object on it",
        description="Track the plane of REFERENCE in every frame and write the video with the\n"
        "plane's "
        "outline and the object drawn, and the per-frame homography and pose as CSV\n"
        "(columns frame,time,tracked,h00..h22,rx,ry,rz,tx,ty,tz,inliers; H maps reference px to\n"
        "frame px, r is a Rodrigues rotation, t in plane widths unless --plane-width).\n\n"
        "The options are the `ar-track` file job's parameters (`cgvr batch ar-track` takes the\n"
        "same, the reference as --params reference=IMAGE or a manifest column).\n\n"
        "examples:\n"
        "  cgvr ar track cover.png clip.mp4 -o out.mp4\n"
        "  cgvr ar track poster.jpg clip.mp4 --region 40,30,500,380 --object model.glb \\\n"
        "      -o out.mp4 --poses p.csv\n"
        "  cgvr ar track cover.png --camera 0 -o live.mp4 --max-frames 300\n"
        "  cgvr ar track a.png clip.mp4 --plane b.png:cube -o two.mp4   # two planes",
        leading=("reference",),
        input_metavar="video",
        input_help="video file to track in",
        input_optional=True,
        omit=("video",),  # the command writes the video when -o names one
    )
    for action in p._actions:  # a malformed --region is a usage error, as argparse reports it
        if action.dest == "region":
            action.type = _region_text
    p.add_argument("--camera", type=int, help="camera index instead of a video file")
    p.add_argument(
        "--plane",
        action="append",
        metavar="IMAGE[:OBJECT]",
        help="another plane to track (repeatable)",
    )
    p.add_argument("-o", "--output", help="annotated video to write (.mp4, H.264)")
    p.add_argument("--poses", help="poses CSV to write")

    p = add_command(
        g,
        "homography",
        _homography,
        help="the homography of the reference plane in one image",
        description="Find the reference plane in IMAGE: the 3×3 homography\n"
        "(reference px → image px) "
        "and its inlier count. Exit 1 when the plane is not found.\n\n"
        "example:\n  cgvr ar homography graf1.png graf3.png --region 0,0,800,560 --json",
    )
    p.add_argument("reference")
    p.add_argument("image")
    p.add_argument("--region", type=_region, help="x,y,w,h of the plane in the reference")
    p.add_argument("--no-affine", action="store_true", help="no ASIFT fallback for steep views")

    p = add_command(
        g,
        "calibrate",
        _calibrate,
        help="camera intrinsics from a checkerboard video",
        description="Calibrate the camera (Zhang's method) from a video of a printed checkerboard\n"
        "filmed from several angles; writes the JSON `cgvr ar track --calibration` reads.\n\n"
        "example:\n  cgvr ar calibrate board.mp4 -o cam.json --pattern 9x6",
    )
    p.add_argument("video")
    p.add_argument("-o", "--output", required=True, help="calibration JSON to write")
    p.add_argument("--pattern", type=_pattern, default=(9, 6), help="inner corners COLSxROWS")
    p.add_argument("--square", type=float, default=1.0, help="square size (any unit)")
    p.add_argument("--every", type=int, default=5, help="use every Nth frame")
    p.add_argument("--max-frames", type=int, default=0, help="read at most N frames (0: all)")

    p = add_command(
        g,
        "sample",
        _sample,
        help="write the embedded sample: a poster and a generated video of it",
        description="Write reference.png, video.mp4 (the poster under a moving camera, partly\n"
        "occluded) and truth.csv (the exact homography of every frame) into FOLDER.\n\n"
        "example:\n  cgvr ar sample demo/",
    )
    p.add_argument("folder")
    p.add_argument("--frames", type=int, default=120, help="frames of video")
    from cgvr.ar.model_cli import register_model_commands

    register_model_commands(g)  # track-model: a 3-D object with its registered model
    _ = np


__all__ = ["register"]
