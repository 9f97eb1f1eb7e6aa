"""Whole-video tracking: frames in, tracked planes with their objects drawn, poses CSV out.

Several reference planes can be tracked at once, each with its own object (beyond the paper).
"""

from __future__ import annotations

import io
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from cgvr.ar.pose import Intrinsics
from cgvr.ar.render import ArObject, draw_outline, render_object
from cgvr.ar.tracker import Tracker, TrackResult
from cgvr.core.io import write_text_atomic
from cgvr.core.progress import ProgressFn, report

POSE_COLUMNS = [
    "frame",
    "time",
    "tracked",
    "h00",
    "h01",
    "h02",
    "h10",
    "h11",
    "h12",
    "h20",
    "h21",
    "h22",
    "rx",
    "ry",
    "rz",
    "tx",
    "ty",
    "tz",
    "inliers",
]


@dataclass
class PlaneTarget:
    """One plane (or, with a :class:`cgvr.ar.model.ModelTracker`, one 3-D object) to track and
    the object to put on it. ``overlay(frame, result, intrinsics)`` draws instead of the
    outline (the model tracker's wireframe)."""

    tracker: Tracker | Any
    obj: ArObject | None
    results: list[TrackResult] = field(default_factory=list)
    color: tuple[int, int, int] = (0, 255, 0)
    overlay: Callable[[np.ndarray, TrackResult, Intrinsics], np.ndarray] | None = None


def annotate(
    frame: np.ndarray,
    targets: list[PlaneTarget],
    results: list[TrackResult],
    intrinsics: Intrinsics,
) -> np.ndarray:
    """The frame with each tracked plane's outline and object; untracked planes not drawn."""
    out = frame
    for target, r in zip(targets, results, strict=True):
        if not r.tracked or r.outline is None:
            continue
        out = out.copy() if out is frame else out
        if target.overlay is not None:
            out = target.overlay(out, r, intrinsics)
        else:
            out = draw_outline(out, r.outline, target.color)
        if target.obj is not None and r.pose is not None:
            out = render_object(out, target.obj, r.pose, intrinsics)
    return out


def hud(frame: np.ndarray, text: str) -> np.ndarray:
    """A status line in the corner (frame, fps, inliers)."""
    cv2.putText(frame, text, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(
        frame, text, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA
    )
    return frame


def track_frames(
    frames: Iterable[np.ndarray],
    targets: list[PlaneTarget],
    *,
    fps: float,
    total: int | None = None,
    sink: object | None = None,
    progress: ProgressFn | None = None,
) -> list[list[TrackResult]]:
    """Track every target in every frame; draw into ``sink.write(frame)`` if given."""
    for i, frame in enumerate(frames):
        results = []
        for t in targets:
            r = t.tracker.update(frame, i / fps)
            t.results.append(r)
            results.append(r)
        if sink is not None:
            intr = targets[0].tracker.intrinsics
            assert intr is not None
            out = annotate(frame, targets, results, intr)
            inl = " ".join(str(r.inliers) if r.tracked else "-" for r in results)
            sink.write(hud(out if out is not frame else frame.copy(), f"frame {i}  inliers {inl}"))  # type: ignore[attr-defined]
        if total:
            report(progress, (i + 1) / total, f"frame {i + 1}/{total}")
        elif progress is not None and i % 10 == 0:
            report(progress, 0.0, f"frame {i + 1}")
    return [t.results for t in targets]


def poses_csv(results: list[TrackResult]) -> str:
    """The poses CSV (header :data:`POSE_COLUMNS`); untracked rows have empty numbers."""
    buf = io.StringIO()
    buf.write(",".join(POSE_COLUMNS) + "\n")
    for r in results:
        row = [str(r.frame), f"{r.time:.6f}", "1" if r.tracked else "0"]
        if r.tracked and r.H is not None:
            row += [f"{v:.9g}" for v in r.H.ravel()]
        else:
            row += [""] * 9
        pose = r.pose
        if r.tracked and pose is not None:
            row += [f"{v:.9g}" for v in pose.rvec] + [f"{v:.9g}" for v in pose.tvec]
        else:
            row += [""] * 6
        row.append(str(r.inliers))
        buf.write(",".join(row) + "\n")
    return buf.getvalue()


def write_poses(path: str | Path, results: list[TrackResult]) -> None:
    write_text_atomic(path, poses_csv(results))


def summary(results: list[TrackResult]) -> dict:
    """Counts for the CLI/studio: frames, tracked share, mean inliers, methods used."""
    tracked = [r for r in results if r.tracked]
    methods: dict[str, int] = {}
    for r in results:
        methods[r.method] = methods.get(r.method, 0) + 1
    return {
        "frames": len(results),
        "tracked": len(tracked),
        "tracked_fraction": len(tracked) / len(results) if results else 0.0,
        "mean_inliers": float(np.mean([r.inliers for r in tracked])) if tracked else 0.0,
        "methods": methods,
    }


__all__ = [
    "POSE_COLUMNS",
    "PlaneTarget",
    "annotate",
    "hud",
    "poses_csv",
    "summary",
    "track_frames",
    "write_poses",
]
