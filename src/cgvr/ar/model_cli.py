"""``cgvr ar track-model``: a textured 3-D object tracked with its registered model (all faces,
edge refinement), the mesh's wireframe drawn on the video, the poses as CSV."""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

from cgvr.core.command import add_command
from cgvr.core.errors import InputError
from cgvr.core.progress import progress_bar


def _four(text: str) -> tuple[float, float, float, float]:
    try:
        v = [float(x) for x in text.split(",")]
    except ValueError:
        v = []
    if len(v) != 4 or not all(math.isfinite(x) for x in v) or v[0] <= 0 or v[1] <= 0:
        raise argparse.ArgumentTypeError(
            f"expected fx,fy,cx,cy in px (positive focal lengths), got {text!r}"
        )
    return (v[0], v[1], v[2], v[3])


def _track_model(args: argparse.Namespace) -> int:
    import numpy as np

    from cgvr.ar.cli import emit_tracking
    from cgvr.ar.jobs import camera_intrinsics, track_video
    from cgvr.ar.model import ModelTracker, ModelTrackerConfig, draw_model, load_model
    from cgvr.ar.pipeline import PlaneTarget, summary, write_poses
    from cgvr.ar.pose import Intrinsics
    from cgvr.ar.render import make_object
    from cgvr.ar.video import open_video

    if args.output is None and args.poses is None:
        raise InputError("give -o OUT.mp4 for the annotated video and/or --poses poses.csv")
    if args.max_frames < 0:
        raise InputError("--max-frames is a number of frames, 0 or more")
    if not 50 <= args.features <= 100000:
        raise InputError("--features is the keypoints per frame, 50 to 100000")
    if args.object_size < 0 or not math.isfinite(args.object_size):
        raise InputError("--object-size is a positive size in model units (0: half the model)")
    model = load_model(args.model, args.mesh)
    cap, info = open_video(args.video)
    try:
        if args.intrinsics:
            fx, fy, cx, cy = args.intrinsics
            intr = Intrinsics(fx, fy, cx, cy, info.width, info.height)
        else:
            intr = camera_intrinsics(
                info.width, info.height, calibration=args.calibration, fov=args.fov
            )
        cfg = ModelTrackerConfig(edges=not args.no_edges, features=args.features)
        tracker = ModelTracker(model, intr, cfg, fps=info.fps, name=Path(args.model).name)
        extent = float(np.ptp(model.corners(), axis=0).max())
        obj = None
        if args.object != "none":
            obj = make_object(args.object, size=args.object_size or 0.5 * extent, up=args.up)

        def overlay(frame, r, k):
            if tracker.edges is not None and r.pose is not None:
                return draw_model(frame, model.vertices, tracker.edges, r.pose, k)
            import cv2

            cv2.polylines(frame, [np.round(r.outline).astype(np.int32)], True, (0, 255, 0), 2)
            return frame

        target = PlaneTarget(tracker, obj, overlay=overlay)
        t0 = time.perf_counter()
        with progress_bar("Tracking") as bar:
            (results,) = track_video(
                cap, info, [target], output=args.output, limit=args.max_frames or None,
                progress=bar,
            )  # fmt: skip
        elapsed = time.perf_counter() - t0
    finally:
        cap.release()
    if not results:
        raise InputError("the video has no frames that decode")
    if args.poses:
        write_poses(args.poses, results)
    out = {
        "output": args.output,
        "poses": args.poses,
        "model": str(args.model),
        "model_points": len(model.points),
        "descriptor": model.kind,
        "mesh_edges": 0 if tracker.edges is None else len(tracker.edges.edges),
        "fps": len(results) / elapsed if elapsed > 0 else None,
        "intrinsics": intr.to_dict(),
        **summary(results),
    }

    return emit_tracking(args, out, lambda: [
        f"{out['frames']} frames at {out['fps']:.1f} fps (tracking + drawing); the object "
        f"tracked in {out['tracked']}, {out['mean_inliers']:.0f} inliers on average"
    ])  # fmt: skip


def register_model_commands(group: argparse._SubParsersAction) -> None:
    """Add ``track-model`` to the ``cgvr ar`` group."""
    p = add_command(
        group,
        "track-model",
        _track_model,
        help="track a textured 3-D object with its registered model (pose from all its faces)",
        description="Track a solid object (a box, a book) whose 3-D model is known: the model's\n"
        "feature descriptors with their 3-D points (OpenCV FileStorage YAML with points_3d and\n"
        "descriptors, ORB or SIFT, as the OpenCV real-time pose sample's cookies_ORB.yml) and\n"
        "optionally its mesh (.ply/.obj, same units) for the edge refinement and the drawn\n"
        "wireframe. Per frame: guided ORB/SIFT matching around the predicted pose, PnP + RANSAC\n"
        "and LM over the inliers of every face, then keypoints and mesh edges refined together.\n"
        "The poses CSV has the plane tracker's columns; h00..h22 are empty (a solid has no one\n"
        "homography) and r, t map model units to the camera.\n\n"
        "example (the OpenCV sample's box, its own camera: f = 55 mm on a 22.3 × 14.9 mm sensor):\n"
        "  cgvr ar track-model cookies_ORB.yml box.mp4 --mesh box.ply \\\n"
        "      --intrinsics 1578.5,1771.8,320,240 -o box-tracked.mp4 --poses box-poses.csv",
    )
    p.add_argument("model", help="model YAML/XML: points_3d + descriptors (OpenCV FileStorage)")
    p.add_argument("video", help="video file to track in")
    p.add_argument("--mesh", help="the object's mesh (.ply/.obj, model units)")
    cam = p.add_mutually_exclusive_group()
    cam.add_argument("--intrinsics", type=_four, help="camera matrix as fx,fy,cx,cy (px)")
    cam.add_argument("--calibration", help="camera JSON from `cgvr ar calibrate`")
    cam.add_argument("--fov", type=float, default=60.0, help="horizontal field of view, degrees")
    p.add_argument(
        "--object", default="none", help="also draw: none, axes, cube or an .obj/.glb/.ply file"
    )
    p.add_argument(
        "--object-size", type=float, default=0.0, help="its size in model units (0: half the model)"
    )
    p.add_argument("--up", choices=["y", "z"], default="z", help="the object file's up axis")
    p.add_argument("--features", type=int, default=2000, help="keypoints per frame")
    p.add_argument("--no-edges", action="store_true", help="no edge refinement (keypoints only)")
    p.add_argument("-o", "--output", help="annotated video to write (.mp4, H.264)")
    p.add_argument("--poses", help="poses CSV to write")
    p.add_argument("--max-frames", type=int, default=0, help="stop after N frames (0: all)")


__all__ = ["register_model_commands"]
