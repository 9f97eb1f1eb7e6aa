"""Benchmark of cgvr.ar (paper 09): accuracy against ground truth, speed against per-frame SIFT.

Rows (ratio > 1 means we are better):
* graf1 → graf3 corner error vs the issue's 2 px goal (Oxford ground truth ``H1to3p.xml``);
* corner error at 60° (graf1 warped by a known homography) vs the 3 px goal;
* finding the plane at 70°: ASIFT fallback vs plain SIFT (inliers, same run);
* synthetic sequences (exact truth): corner error and success against occlusion, our tracker
  (LK flow + §3's restricted SIFT) vs per-frame full SIFT + FLANN + RANSAC in the same run;
* box.mp4 (OpenCV's real-time pose sample, its own ORB model and mesh): the 3-D model tracker
  (pose from every face, edges refined) vs the top-face homography ("before"), same run:
  silhouette-to-edge distance (mean, p95, max over frames), model keypoint reprojection vs the
  sample's own PnP pose;
* speed at 320×240 and 640×480, tracker vs per-frame SIFT in the same run (goal ≥ 60 fps);
  OpenCV on its default thread count (2 on the 2-core machine the figures are for).

    uv run python benchmarks/ar.py            # table
    uv run python benchmarks/ar.py --json     # one JSON list of rows
    uv run python benchmarks/ar.py --quick    # tiny sizes (what the test runs)
    uv run python benchmarks/ar.py --no-box   # without the box.mp4 rows (~4 min of CPU)
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from cgvr.ar.features import build_reference, corner_error, detect_in_frame, find_plane, to_gray
from cgvr.ar.synth import poster, synthetic_sequence, tilted_view
from cgvr.ar.tracker import Tracker, TrackerConfig

SHARED = Path(
    os.environ.get("CGVR_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data")
)
GRAF_WALL = (0, 0, 800, 560)


def row(
    figure: str, unit: str, ours: float, anchor: str, anchor_value: float, lower_is_better: bool
) -> dict:
    if lower_is_better:
        ratio = anchor_value / ours if ours > 0 else float("inf")
    else:
        ratio = ours / anchor_value if anchor_value > 0 else float("inf")
    return {
        "figure": figure,
        "unit": unit,
        "ours": round(float(ours), 3),
        "anchor": anchor,
        "anchor_value": round(float(anchor_value), 3),
        "ratio": round(float(ratio), 3),
    }


def graf_rows() -> list[dict]:
    d = SHARED / "vision" / "opencv_samples"
    if not (d / "H1to3p.xml").is_file():
        print("(../shared/data/vision absent: graf rows skipped)", file=sys.stderr)
        return []
    g1, g3 = cv2.imread(str(d / "graf1.png")), cv2.imread(str(d / "graf3.png"))
    fs = cv2.FileStorage(str(d / "H1to3p.xml"), cv2.FILE_STORAGE_READ)
    H13 = fs.getNode("H13").mat()
    ref = build_reference(g1, GRAF_WALL)
    size = (g1.shape[1], g1.shape[0])
    out = []
    det = find_plane(ref, g3)
    out.append(
        row(
            "graf1→graf3 mean corner error (40°)",
            "px",
            corner_error(det.H, H13, size),
            "issue goal",
            2.0,
            True,
        )
    )
    view, H60 = tilted_view(g1, 60.0, 20.0)
    det = find_plane(ref, view)
    out.append(
        row(
            "graf1 at 60° mean corner error",
            "px",
            corner_error(det.H, H60, size),
            "issue goal",
            3.0,
            True,
        )
    )
    view, _ = tilted_view(g1, 70.0, 20.0)
    plain = detect_in_frame(ref, to_gray(view))
    det = find_plane(ref, view)
    out.append(
        row(
            "graf1 at 70°: inliers, ASIFT fallback vs plain SIFT",
            "inliers",
            det.inliers if det.H is not None else 0,
            "plain SIFT, same run (0 found = 0.5)",
            max(plain.inliers if plain.H is not None else 0, 0.5),
            False,
        )
    )
    return out


def box_rows(max_frames: int | None = None) -> list[dict]:
    """box.mp4 (the OpenCV real-time-pose sample) before/after: the top face's homography (the
    plane tracker, "before") vs the 3-D model tracker (all faces + edges, "after"), same run.
    Silhouette = per-frame median distance of the reprojected box outline to image edges (grey
    Canny as first measured, and edges in any colour channel); keypoints = the sample's own
    accepted ORB matches reprojected with our pose vs with the sample's PnP pose."""
    d = SHARED / "vision" / "opencv_samples"
    if not (d / "box.mp4").is_file():
        print("(../shared/data/vision absent: box rows skipped)", file=sys.stderr)
        return []
    from cgvr.ar.boxcheck import box_consistency

    plane = box_consistency(d, max_frames=max_frames, method="plane")
    model = box_consistency(d, max_frames=max_frames, method="model")
    n = f"{model.frames} frames"
    out = [
        row(f"box.mp4 ({n}): frames tracked, 3-D model", "%",
            100.0 * model.tracked / model.frames, "all frames", 100.0, False),
        row("box.mp4: keypoints reprojected, 3-D model pose (median/frame)", "px",
            model.keypoint_reprojection_px, "the sample's own PnP+RANSAC pose, same matches",
            model.pnp_reprojection_px, True),
        row("box.mp4: keypoints reprojected, 3-D model vs top-face plane", "px",
            model.keypoint_reprojection_px, "before: top-face homography pose, same run",
            plane.keypoint_reprojection_px, True),
    ]  # fmt: skip
    grey = (
        (plane.mean_reprojection_px, model.mean_reprojection_px, "mean"),
        (plane.silhouette_p95_px, model.silhouette_p95_px, "p95"),
        (plane.silhouette_max_px, model.silhouette_max_px, "max"),
    )
    for before, after, what in grey:
        out.append(row(f"box.mp4: silhouette to grey edges, {what} over frames", "px", after,
                       "before: top-face homography pose, same run", before, True))  # fmt: skip
    for before, after, what in zip(
        plane.color_stats, model.color_stats, ("mean", "p95", "max"), strict=True
    ):
        out.append(row(f"box.mp4: silhouette to colour edges, {what} over frames", "px", after,
                       "before: top-face homography pose, same run", before, True))  # fmt: skip
    fps_m = model.frames / model.tracking_s if model.tracking_s else 0.0
    fps_p = plane.frames / plane.tracking_s if plane.tracking_s else 0.0
    out.append(row("box.mp4 640×480: speed of the 3-D model tracker", "fps", fps_m,
                   "the plane tracker, same run", fps_p, False))  # fmt: skip
    return out


def _run(ref_img: np.ndarray, frames: list, config: TrackerConfig) -> tuple[list, float]:
    tr = Tracker(ref_img, config=config)
    tr.update(frames[0].image)  # warm-up (and the first, full detection) outside the clock
    tr.reset()
    t0 = time.perf_counter()
    res = [tr.update(f.image) for f in frames]
    return res, time.perf_counter() - t0


BASELINE = TrackerConfig(
    use_flow=False, use_roi=False, refine=False, filter_pose=False, asift_every=0
)


def sequence_rows(n: int, sizes: list[tuple[int, int]]) -> list[dict]:
    ref = poster()
    out = []
    for size in sizes:
        frames = list(synthetic_sequence(ref, n, size, max_tilt=50.0, occlusion=0.2))
        ours, t_ours = _run(ref, frames, TrackerConfig())
        base, t_base = _run(ref, frames, BASELINE)
        label = f"{size[0]}×{size[1]}"
        out.append(
            row(
                f"speed at {label}",
                "fps",
                n / t_ours,
                "per-frame SIFT+FLANN+RANSAC, same run",
                n / t_base,
                False,
            )
        )
        e_o = np.mean(
            [
                corner_error(r.H, f.H, (480, 360))
                for r, f in zip(ours, frames, strict=True)
                if r.tracked
            ]
        )
        e_b = np.mean(
            [
                corner_error(r.H, f.H, (480, 360))
                for r, f in zip(base, frames, strict=True)
                if r.tracked
            ]
        )
        out.append(
            row(
                f"mean corner error at {label}, 20 % occluded, tilt ≤ 50°",
                "px",
                e_o,
                "per-frame SIFT, same run",
                e_b,
                True,
            )
        )
    return out


def occlusion_rows(n: int) -> list[dict]:
    ref = poster()
    out = []
    for occ in (0.0, 0.3, 0.6):
        frames = list(synthetic_sequence(ref, n, (640, 480), max_tilt=40.0, occlusion=occ, seed=4))
        rates = []
        for cfg in (TrackerConfig(), BASELINE):
            res, _ = _run(ref, frames, cfg)
            rates.append(
                100.0
                * np.mean(
                    [
                        r.tracked and corner_error(r.H, f.H, (480, 360)) < 4
                        for r, f in zip(res, frames, strict=True)
                    ]
                )
            )
        out.append(
            row(
                f"success (corner error < 4 px), {occ:.0%} occluded",
                "%",
                rates[0],
                "per-frame SIFT, same run",
                max(rates[1], 0.1),
                False,
            )
        )
    return out


def run(quick: bool = False, box_frames: int | None = None, box: bool = True) -> list[dict]:
    rows = graf_rows() if not quick else []
    if box:
        rows += box_rows(2 if quick else box_frames)
    if quick:
        rows += sequence_rows(4, [(320, 240)])
    else:
        rows += sequence_rows(90, [(320, 240), (640, 480)])
        rows += occlusion_rows(30)
    return rows


def table(rows: list[dict]) -> str:
    head = f"{'figure':58} {'unit':8} {'ours':>9} {'anchor':>9} {'ratio':>7}  anchor is"
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(
            f"{r['figure']:58} {r['unit']:8} {r['ours']:>9.3f} {r['anchor_value']:>9.3f} "
            f"{r['ratio']:>7.2f}  {r['anchor']}"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--json", action="store_true", help="print the rows as one JSON list")
    p.add_argument("--quick", action="store_true", help="tiny sizes (seconds)")
    p.add_argument(
        "--box-frames", type=int, default=0, help="box.mp4 rows on the first N frames (0: all 455)"
    )
    p.add_argument("--no-box", action="store_true", help="leave out the box.mp4 rows (~4 min CPU)")
    args = p.parse_args(argv)
    rows = run(args.quick, args.box_frames or None, not args.no_box)
    load = os.getloadavg()[0]
    print(f"(1-minute load average at the end: {load:.2f})", file=sys.stderr)
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
