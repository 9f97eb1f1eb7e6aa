"""Generated sample data with exact ground truth: a textured poster and camera paths over it.

No copied media is needed: :func:`poster` draws a deterministic, feature-rich plane (shapes,
gradients, text, noise) and :func:`synthetic_sequence` renders it under a smooth camera path
(rotation, scale, tilt up to 60°) with blur, noise, lighting change and occluders, returning
each frame's true homography (reference px → frame px).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator
from dataclasses import dataclass

import cv2
import numpy as np

from cgvr.ar.pose import Intrinsics


def poster(width: int = 480, height: int = 360, seed: int = 7) -> np.ndarray:
    """A BGR uint8 poster: a colourful, non-repetitive texture SIFT finds easily."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:height, 0:width].astype(np.float32)
    img = np.zeros((height, width, 3), np.float32)
    for c in range(3):
        fx, fy = rng.uniform(0.004, 0.02, 2).tolist()
        ph = rng.uniform(0, 6.3)
        img[:, :, c] = 110 + 60 * np.sin(fx * x * 6.28 + ph) * np.cos(fy * y * 6.28)
    img = img.astype(np.uint8)
    for _ in range(90):
        color = tuple(int(v) for v in rng.integers(0, 256, 3))
        kind = rng.integers(0, 4)
        cx, cy = int(rng.integers(0, width)), int(rng.integers(0, height))
        s = int(rng.integers(6, max(8, width // 10)))
        if kind == 0:
            cv2.circle(img, (cx, cy), s, color, -1 if rng.random() < 0.6 else 3, cv2.LINE_AA)
        elif kind == 1:
            cv2.rectangle(img, (cx, cy), (cx + s, cy + int(s * rng.uniform(0.4, 1.6))), color, -1)
        elif kind == 2:
            pts = rng.integers(-s, s, (int(rng.integers(3, 6)), 2)) + np.array([cx, cy])
            cv2.fillPoly(img, [pts.astype(np.int32)], color, cv2.LINE_AA)
        else:
            cv2.line(
                img,
                (cx, cy),
                (cx + int(rng.integers(-3 * s, 3 * s)), cy + int(rng.integers(-3 * s, 3 * s))),
                color,
                2,
                cv2.LINE_AA,
            )
    words = ["cgvr", "AR", "SIFT", "plane", "pose", "2026", "marker-less", "tracking"]
    for _ in range(14):
        cv2.putText(
            img,
            str(rng.choice(words)),
            (int(rng.integers(0, width - 60)), int(rng.integers(20, height))),
            cv2.FONT_HERSHEY_SIMPLEX,
            float(rng.uniform(0.5, 1.3)),
            tuple(int(v) for v in rng.integers(0, 256, 3)),
            2,
            cv2.LINE_AA,
        )
    noise = rng.standard_normal(img.shape, dtype=np.float32) * 6
    return np.clip(img + noise, 0, 255).astype(np.uint8)


def background(width: int, height: int, seed: int = 99) -> np.ndarray:
    """A cluttered table top the poster lies on (different texture: no false matches)."""
    rng = np.random.default_rng(seed)
    small = rng.integers(60, 200, (height // 16 + 2, width // 16 + 2, 3)).astype(np.uint8)
    img = cv2.resize(small, (width, height), interpolation=cv2.INTER_CUBIC)
    return cv2.GaussianBlur(img, (0, 0), 3)


def homography_for_pose(
    R: np.ndarray, t: np.ndarray, K: np.ndarray, ref_size: tuple[int, int], plane_width: float = 1.0
) -> np.ndarray:
    """H (reference px → frame px) of a plane seen by camera (R, t), plane frame as in pose.py."""
    w, h = ref_size
    s = plane_width / w
    M = np.array([[s, 0, -s * w / 2], [0, -s, s * h / 2], [0, 0, 1.0]])
    H = K @ np.column_stack([R[:, 0], R[:, 1], t]) @ M
    return H / H[2, 2]


def look_at_pose(
    tilt_deg: float, roll_deg: float, distance: float, pan: tuple[float, float] = (0, 0)
) -> tuple[np.ndarray, np.ndarray]:
    """Camera looking at the plane centre from ``distance``, viewpoint ``tilt`` and ``roll``."""
    # camera frame: x right, y down, z forward. Plane faces the camera (Z_plane → -z_cam) at tilt 0.
    base = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])
    Rt = cv2.Rodrigues(np.array([math.radians(tilt_deg), 0.0, 0.0]))[0]
    Rr = cv2.Rodrigues(np.array([0.0, 0.0, math.radians(roll_deg)]))[0]
    R = Rr @ Rt @ base
    t = np.array([pan[0], pan[1], distance])
    return R, t


@dataclass
class SyntheticFrame:
    image: np.ndarray  # BGR uint8
    H: np.ndarray  # truth, reference px → frame px
    visible_fraction: float  # share of the plane not covered by occluders
    tilt: float


def synthetic_sequence(
    reference: np.ndarray,
    n_frames: int = 60,
    size: tuple[int, int] = (640, 480),
    *,
    max_tilt: float = 60.0,
    occlusion: float = 0.0,
    blur: float = 0.8,
    noise: float = 3.0,
    lighting: float = 0.25,
    fov: float = 60.0,
    seed: int = 3,
) -> Iterator[SyntheticFrame]:
    """Frames of ``reference`` along a smooth path: roll ±40°, scale ×1.6, tilt up to ``max_tilt``.

    ``occlusion`` (0–0.6) covers that share of the plane with a moving grey occluder.
    """
    rng = np.random.default_rng(seed)
    fw, fh = size
    K = Intrinsics.from_fov(fw, fh, fov).K
    bg = background(fw, fh)
    rh, rw = reference.shape[:2]
    for i in range(n_frames):
        u = i / max(n_frames - 1, 1)
        tilt = max_tilt * math.sin(math.pi * u) ** 2 if n_frames > 1 else max_tilt
        roll = 40.0 * math.sin(2 * math.pi * u)
        dist = 1.3 + 0.5 * math.cos(2 * math.pi * u)
        pan = (0.08 * math.sin(4 * math.pi * u), 0.05 * math.cos(2 * math.pi * u))
        R, t = look_at_pose(tilt, roll, dist, pan)
        H = homography_for_pose(R, t, K, (rw, rh))
        plane = reference.copy()
        vis = 1.0
        if occlusion > 0:
            # a rectangle in plane coordinates covering `occlusion` of the area, sliding across
            ow = rw * math.sqrt(occlusion) * 1.2
            oh = rh * occlusion / (math.sqrt(occlusion) * 1.2)
            ox = (rw - ow) * (0.5 + 0.5 * math.sin(2 * math.pi * u))
            oy = (rh - oh) * 0.5
            x0, y0 = int(ox), int(oy)
            plane[y0 : int(oy + oh), x0 : int(ox + ow)] = (90, 80, 70)
            vis = 1.0 - ((int(oy + oh) - y0) * (int(ox + ow) - x0)) / (rw * rh)
        frame = bg.copy()
        warped = cv2.warpPerspective(plane, H, (fw, fh), flags=cv2.INTER_LINEAR)
        mask = cv2.warpPerspective(
            np.full((rh, rw), 255, np.uint8), H, (fw, fh), flags=cv2.INTER_NEAREST
        )
        frame[mask > 0] = warped[mask > 0]
        gain = 1.0 + lighting * math.sin(3 * math.pi * u)
        out = frame.astype(np.float32) * gain
        if blur > 0:
            out = cv2.GaussianBlur(out, (0, 0), blur)
        if noise > 0:
            out += rng.standard_normal(out.shape, dtype=np.float32) * noise
        yield SyntheticFrame(np.clip(out, 0, 255).astype(np.uint8), H, vis, tilt)


def tilted_view(
    image: np.ndarray, tilt_deg: float, roll_deg: float = 0.0, *, fov: float = 50.0
) -> tuple[np.ndarray, np.ndarray]:
    """``image`` seen at ``tilt_deg`` of viewpoint change, filling the frame; returns (view, H)."""
    h, w = image.shape[:2]
    K = Intrinsics.from_fov(w, h, fov).K
    R, t = look_at_pose(tilt_deg, roll_deg, 1.0)
    H = homography_for_pose(R, t, K, (w, h))
    # rescale so the plane fills ~80 % of the frame
    c = np.array([[0, 0, 1], [w, 0, 1], [w, h, 1], [0, h, 1]], float) @ H.T
    c = c[:, :2] / c[:, 2:3]
    lo, hi = c.min(axis=0), c.max(axis=0)
    s = 0.9 * min(w / (hi[0] - lo[0]), h / (hi[1] - lo[1]))
    A = np.array(
        [
            [s, 0, w / 2 - s * (lo[0] + hi[0]) / 2],
            [0, s, h / 2 - s * (lo[1] + hi[1]) / 2],
            [0, 0, 1],
        ]
    )
    H = A @ H
    H /= H[2, 2]
    return cv2.warpPerspective(image, H, (w, h), flags=cv2.INTER_LINEAR), H


__all__ = [
    "BOX_QUADS",
    "SyntheticFrame",
    "background",
    "box_triangles",
    "box_vertices",
    "homography_for_pose",
    "look_at_pose",
    "poster",
    "synthetic_sequence",
    "textured_box_view",
    "tilted_view",
]


def checkerboard(
    pattern: tuple[int, int] = (9, 6), square_px: int = 40, border: int = 40
) -> np.ndarray:
    """A printable checkerboard with ``pattern`` inner corners (grey, uint8)."""
    cols, rows = pattern[0] + 1, pattern[1] + 1
    img = np.full((rows * square_px + 2 * border, cols * square_px + 2 * border), 255, np.uint8)
    for r in range(rows):
        for c in range(cols):
            if (r + c) % 2 == 0:
                y, x = border + r * square_px, border + c * square_px
                img[y : y + square_px, x : x + square_px] = 0
    return img


def checkerboard_frames(
    intrinsics: Intrinsics, n_frames: int = 24, pattern: tuple[int, int] = (9, 6), seed: int = 5
) -> Iterator[np.ndarray]:
    """A checkerboard filmed by the camera ``intrinsics`` from varied angles (calibration tests)."""
    rng = np.random.default_rng(seed)
    board = checkerboard(pattern)
    bh, bw = board.shape
    K = intrinsics.K
    for _ in range(n_frames):
        tilt = float(rng.uniform(-35, 35))
        roll = float(rng.uniform(-25, 25))
        R, t = look_at_pose(
            tilt,
            roll,
            float(rng.uniform(1.1, 1.6)),
            (float(rng.uniform(-0.15, 0.15)), float(rng.uniform(-0.1, 0.1))),
        )
        # also turn about the plane's Y axis
        Ry = cv2.Rodrigues(np.array([0.0, np.radians(rng.uniform(-30, 30)), 0.0]))[0]
        H = homography_for_pose(R @ Ry, t, K, (bw, bh))
        img = cv2.warpPerspective(board, H, (intrinsics.width, intrinsics.height), borderValue=200)
        yield cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)


def write_sample(
    folder: str | os.PathLike[str], *, frames: int = 120, size: tuple[int, int] = (640, 480)
) -> dict:
    """Write the embedded sample: ``reference.png``, ``video.mp4`` and ``truth.csv`` (true H)."""
    from pathlib import Path

    from cgvr.ar.video import VideoWriter
    from cgvr.core.io import write_bytes_atomic, write_text_atomic

    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    ref = poster()
    _, png = cv2.imencode(".png", ref)
    write_bytes_atomic(out / "reference.png", png.tobytes())
    rows = ["frame,h00,h01,h02,h10,h11,h12,h20,h21,h22,visible"]
    with VideoWriter(out / "video.mp4", 30.0, size) as vw:
        for i, f in enumerate(synthetic_sequence(ref, frames, size, max_tilt=50.0, occlusion=0.2)):
            vw.write(f.image)
            rows.append(
                f"{i}," + ",".join(f"{v:.9g}" for v in f.H.ravel()) + f",{f.visible_fraction:.4f}"
            )
    write_text_atomic(out / "truth.csv", "\n".join(rows) + "\n")
    return {
        "reference": str(out / "reference.png"),
        "video": str(out / "video.mp4"),
        "truth": str(out / "truth.csv"),
        "frames": frames,
    }


#: A box's faces as corner quads over its vertices (index = 4·x + 2·y + z, each 0 or 1).
BOX_QUADS = ((0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5))


def box_vertices(size: tuple[float, float, float]) -> np.ndarray:
    """The 8 corners of an axis-aligned box from the origin (index = 4·x + 2·y + z)."""
    a, b, c = size
    return np.array([[x, y, z] for x in (0, a) for y in (0, b) for z in (0, c)], np.float64)


def box_triangles() -> np.ndarray:
    """The box's 12 triangles (two per face of :data:`BOX_QUADS`)."""
    tris = [(q[0], q[1], q[2]) for q in BOX_QUADS] + [(q[0], q[2], q[3]) for q in BOX_QUADS]
    return np.array(tris, np.int64)


def textured_box_view(
    size: tuple[float, float, float],
    rvec: np.ndarray,
    tvec: np.ndarray,
    intrinsics: Intrinsics,
    *,
    textures: list[np.ndarray] | None = None,
    seed: int = 11,
) -> np.ndarray:
    """A textured box (a generated poster on each face) seen by the camera at (rvec, tvec):
    exact truth for the 3-D model tracker. Only faces turned to the camera are drawn (a box is
    convex, so they do not overlap)."""
    K = intrinsics.K
    w, h = intrinsics.width, intrinsics.height
    V = box_vertices(size)
    R = cv2.Rodrigues(np.asarray(rvec, np.float64).reshape(3, 1))[0]
    t = np.asarray(tvec, np.float64).ravel()
    cam = V @ R.T + t
    pix = cv2.projectPoints(V, rvec, tvec, K, None)[0].reshape(-1, 2)
    centre = cam.mean(axis=0)
    out = background(w, h, seed=seed + 100)
    texs = textures or [poster(320, 240, seed=seed + k) for k in range(6)]
    for k, q in enumerate(BOX_QUADS):
        fc = cam[list(q)].mean(axis=0)
        n = np.cross(cam[q[1]] - cam[q[0]], cam[q[2]] - cam[q[0]])
        if n @ (fc - centre) < 0:
            n = -n
        if n @ (-fc) <= 0:
            continue  # turned away
        tex = texs[k % len(texs)]
        th, tw = tex.shape[:2]
        # texel areas: the texture's outer edges (not its outer texel centres) on the corners
        src = np.array(
            [[-0.5, -0.5], [tw - 0.5, -0.5], [tw - 0.5, th - 0.5], [-0.5, th - 0.5]], np.float32
        )
        Hf = cv2.getPerspectiveTransform(src, pix[list(q)].astype(np.float32))
        warped = cv2.warpPerspective(tex, Hf, (w, h), flags=cv2.INTER_LINEAR)
        mask = cv2.warpPerspective(np.full((th, tw), 255, np.uint8), Hf, (w, h))
        out[mask > 127] = warped[mask > 127]
    return out
