"""Camera intrinsics, pose of the plane from its homography, and checkerboard calibration.

The paper registers virtual objects with OpenGL once the plane is found (§3, Fig. 1); that needs
the camera's rotation and translation relative to the plane. We take them from the homography
and the intrinsics with ``solvePnP`` + IPPE (Collins & Bartoli 2014), the exact solution for
points on a plane. Plane frame: origin at the outline's centre, X right, Y up, Z out of the
plane towards the camera; units: ``plane_width`` of the outline's bounding box (1 by default).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from cgvr.core.errors import FileFormatError, InputError
from cgvr.core.io import read_text_limited, version_problem, write_text_atomic, writer_tag
from cgvr.core.progress import ProgressFn, report

#: The calibration file's format name and the newest version this cgvr reads and writes.
CALIBRATION_FORMAT = "cgvr-ar-calibration"
CALIBRATION_VERSION = 1


def check_calibration_version(doc: dict, path: str | Path = "calibration") -> int:
    """A calibration JSON's format version (SECURITY.md, saved files): none (the files
    written before the field) is version 1; a newer one is refused naming its writer."""
    fmt = doc.get("format", CALIBRATION_FORMAT)
    if fmt != CALIBRATION_FORMAT:
        raise FileFormatError(
            f"'format' is {str(fmt)[:80]!r}, not {CALIBRATION_FORMAT!r}: not a cgvr calibration",
            path=path,
        )
    version = doc.get("version", 1)
    problem = version_problem(
        version, current=CALIBRATION_VERSION, what="calibration",
        written_by=doc.get("written_by"), remake="make the file again with `cgvr ar calibrate`",
    )  # fmt: skip
    if problem:
        raise FileFormatError(problem, path=path)
    return version


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole camera: focal lengths and principal point in px, distortion (OpenCV order)."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    dist: tuple[float, ...] = ()
    rms: float | None = None  # reprojection RMS of a calibration, px

    @property
    def K(self) -> np.ndarray:  # noqa: N802 - the camera matrix is K in every text
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1]], dtype=np.float64)

    @property
    def dist_coeffs(self) -> np.ndarray:
        return np.asarray(self.dist or (0.0, 0.0, 0.0, 0.0), dtype=np.float64)

    @classmethod
    def from_fov(cls, width: int, height: int, fov_deg: float = 60.0) -> Intrinsics:
        """Square pixels, centred principal point, horizontal field of view ``fov_deg``."""
        if not (1.0 <= fov_deg <= 170.0):
            raise InputError(f"field of view {fov_deg}° is outside 1–170°")
        f = 0.5 * width / math.tan(math.radians(fov_deg) / 2.0)
        return cls(f, f, width / 2.0, height / 2.0, int(width), int(height))

    def scaled_to(self, width: int, height: int) -> Intrinsics:
        """The same camera at another resolution (calibrated at 1280×720, used at 640×360)."""
        if (width, height) == (self.width, self.height):
            return self
        sx, sy = width / self.width, height / self.height
        return Intrinsics(
            self.fx * sx,
            self.fy * sy,
            self.cx * sx,
            self.cy * sy,
            width,
            height,
            self.dist,
            self.rms,
        )

    def to_dict(self) -> dict:
        return {
            "width": self.width,
            "height": self.height,
            "camera_matrix": self.K.tolist(),
            "dist_coeffs": list(self.dist),
            "rms": self.rms,
        }

    def save(self, path: str | Path) -> None:
        doc = {"format": CALIBRATION_FORMAT, "version": CALIBRATION_VERSION,
               "written_by": writer_tag(), **self.to_dict()}  # fmt: skip
        write_text_atomic(path, json.dumps(doc, indent=2) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> Intrinsics:
        """Read what :meth:`save` (``cgvr ar calibrate``) wrote."""
        text = read_text_limited(path, 1 << 20, what="calibration JSON")
        try:
            d = json.loads(text)
            if isinstance(d, dict):
                check_calibration_version(d, path)
            K = np.asarray(d["camera_matrix"], dtype=np.float64)
            w, h = int(d["width"]), int(d["height"])
            dist = tuple(float(x) for x in d.get("dist_coeffs", []))
        except (ValueError, KeyError, TypeError) as exc:
            raise FileFormatError(
                f"not a cgvr calibration file ({type(exc).__name__}: {exc}); make one with "
                "`cgvr ar calibrate CHECKERBOARD.mp4 -o cam.json`",
                path=path,
            ) from None
        if (
            K.shape != (3, 3)
            or not np.all(np.isfinite(K))
            or K[0, 0] <= 0
            or K[1, 1] <= 0
            or w <= 0
            or h <= 0
        ):
            raise FileFormatError(
                "camera_matrix must be a 3×3 matrix with positive focal lengths", path=path
            )
        return cls(K[0, 0], K[1, 1], K[0, 2], K[1, 2], w, h, dist, d.get("rms"))


@dataclass
class Pose:
    """Plane → camera: ``x_cam = R @ X + t`` (rvec is Rodrigues), plane units."""

    rvec: np.ndarray  # (3,)
    tvec: np.ndarray  # (3,)

    @property
    def R(self) -> np.ndarray:  # noqa: N802 - a rotation matrix is R
        return cv2.Rodrigues(self.rvec.reshape(3, 1))[0]

    def matrix(self) -> np.ndarray:
        """4×4 plane-to-camera transform."""
        M = np.eye(4)
        M[:3, :3] = self.R
        M[:3, 3] = self.tvec
        return M


def plane_points(outline_corners: np.ndarray, plane_width: float = 1.0) -> tuple[np.ndarray, float]:
    """Metric plane coordinates of reference px: returns (3×3 map px → plane, scale)."""
    x0, y0 = outline_corners.min(axis=0)
    x1, y1 = outline_corners.max(axis=0)
    s = plane_width / max(x1 - x0, 1e-9)
    cx, cy = (x0 + x1) / 2.0, (y0 + y1) / 2.0
    # X right, Y up (image y is down)
    return np.array([[s, 0, -s * cx], [0, -s, s * cy], [0, 0, 1.0]]), s


def pose_from_homography(
    H: np.ndarray,
    corners: np.ndarray,
    intrinsics: Intrinsics,
    plane_width: float = 1.0,
) -> Pose | None:
    """Pose of the plane from H (reference px → frame px): solvePnP IPPE on a 3×3 grid of the
    reference rectangle ``corners`` and their images through H. None if it does not converge.
    """
    x0, y0 = corners.min(axis=0)
    x1, y1 = corners.max(axis=0)
    gx, gy = np.meshgrid(np.linspace(x0, x1, 3), np.linspace(y0, y1, 3))
    ref = np.column_stack([gx.ravel(), gy.ravel()])
    img = ref @ H[:, :2].T + H[:, 2]
    img = img[:, :2] / img[:, 2:3]
    M, _ = plane_points(corners, plane_width)
    obj = ref @ M[:2, :2].T + M[:2, 2]
    obj3 = np.column_stack([obj, np.zeros(len(obj))])
    ok, rvec, tvec = cv2.solvePnP(
        obj3, img.astype(np.float64), intrinsics.K, intrinsics.dist_coeffs, flags=cv2.SOLVEPNP_IPPE
    )
    if not ok or not np.all(np.isfinite(rvec)) or not np.all(np.isfinite(tvec)) or tvec[2, 0] <= 0:
        return None
    return Pose(rvec.ravel(), tvec.ravel())


def project(points: np.ndarray, pose: Pose, intrinsics: Intrinsics) -> np.ndarray:
    """Project ``(N, 3)`` plane-frame points to frame px (with distortion)."""
    img, _ = cv2.projectPoints(
        np.asarray(points, np.float64).reshape(-1, 1, 3),
        pose.rvec,
        pose.tvec,
        intrinsics.K,
        intrinsics.dist_coeffs,
    )
    return img.reshape(-1, 2)


class OneEuro:
    """One-Euro filter (Casiez et al., CHI 2012): low lag when moving, low jitter when still."""

    def __init__(self, min_cutoff: float = 1.5, beta: float = 0.05, d_cutoff: float = 1.0):
        self.min_cutoff, self.beta, self.d_cutoff = min_cutoff, beta, d_cutoff
        self.x: np.ndarray | None = None
        self.dx: np.ndarray | None = None

    @staticmethod
    def _alpha(cutoff: np.ndarray | float, dt: float) -> np.ndarray | float:
        tau = 1.0 / (2 * math.pi * cutoff)
        return 1.0 / (1.0 + tau / dt)

    def reset(self) -> None:
        self.x = self.dx = None

    def __call__(self, x: np.ndarray, dt: float) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        if self.x is None or dt <= 0:
            self.x, self.dx = x.copy(), np.zeros_like(x)
            return x
        dx = (x - self.x) / dt
        a_d = self._alpha(self.d_cutoff, dt)
        self.dx = a_d * dx + (1 - a_d) * self.dx
        cutoff = self.min_cutoff + self.beta * np.abs(self.dx)
        a = self._alpha(cutoff, dt)
        self.x = a * x + (1 - a) * self.x
        return self.x


class PoseFilter:
    """One-Euro on translation and on the rotation quaternion (sign kept continuous)."""

    def __init__(self, min_cutoff: float = 1.5, beta: float = 0.3):
        self.t = OneEuro(min_cutoff, beta)
        self.q = OneEuro(min_cutoff, beta)
        self._last_q: np.ndarray | None = None

    def reset(self) -> None:
        self.t.reset()
        self.q.reset()
        self._last_q = None

    def __call__(self, pose: Pose, dt: float) -> Pose:
        from scipy.spatial.transform import Rotation

        q = Rotation.from_rotvec(pose.rvec).as_quat()
        if self._last_q is not None and float(q @ self._last_q) < 0:
            q = -q
        qf = self.q(q, dt)
        qf = qf / max(np.linalg.norm(qf), 1e-12)
        self._last_q = qf
        tf = self.t(pose.tvec, dt)
        return Pose(Rotation.from_quat(qf).as_rotvec(), tf.copy())


# -- calibration ------------------------------------------------------------------------------


@dataclass
class Calibration:
    intrinsics: Intrinsics
    views_used: int
    frames_seen: int


def calibrate_from_frames(
    frames: list[np.ndarray] | object,
    pattern: tuple[int, int] = (9, 6),
    square: float = 1.0,
    *,
    max_views: int = 40,
    progress: ProgressFn | None = None,
    total: int | None = None,
) -> Calibration:
    """Zhang's calibration from checkerboard frames (``pattern`` = inner corners per row, col)."""
    objp = np.zeros((pattern[0] * pattern[1], 3), np.float32)
    objp[:, :2] = np.mgrid[0 : pattern[0], 0 : pattern[1]].T.reshape(-1, 2) * square
    found: list[np.ndarray] = []
    size: tuple[int, int] | None = None
    seen = 0
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 1e-3)
    for frame in frames:  # type: ignore[attr-defined]
        seen += 1
        gray = frame if frame.ndim == 2 else cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
        size = (gray.shape[1], gray.shape[0])
        ok, corners = cv2.findChessboardCorners(
            gray,
            pattern,
            flags=cv2.CALIB_CB_ADAPTIVE_THRESH
            | cv2.CALIB_CB_NORMALIZE_IMAGE
            | cv2.CALIB_CB_FAST_CHECK,
        )
        if ok:
            corners = cv2.cornerSubPix(gray, corners, (5, 5), (-1, -1), crit)
            found.append(corners)
        if total:
            report(progress, 0.8 * seen / total, f"frame {seen}: board in {len(found)}")
    if size is None:
        raise InputError("the calibration video has no frames")
    if len(found) < 3:
        raise InputError(
            f"a {pattern[0]}×{pattern[1]} checkerboard (inner corners) was found in only "
            f"{len(found)} of {seen} frames; at least 3 are needed: film the board from several "
            "angles, filling much of the view, or give its size with --pattern COLSxROWS"
        )
    if len(found) > max_views:
        found = [found[i] for i in np.linspace(0, len(found) - 1, max_views).round().astype(int)]
    report(progress, 0.85, f"solving with {len(found)} views")
    rms, K, dist, _, _ = cv2.calibrateCamera([objp] * len(found), found, size, None, None)
    report(progress, 1.0, f"RMS {rms:.3f} px")
    intr = Intrinsics(
        float(K[0, 0]),
        float(K[1, 1]),
        float(K[0, 2]),
        float(K[1, 2]),
        size[0],
        size[1],
        tuple(float(x) for x in dist.ravel()),
        float(rms),
    )
    return Calibration(intr, len(found), seen)


__all__ = [
    "CALIBRATION_FORMAT",
    "CALIBRATION_VERSION",
    "Calibration",
    "Intrinsics",
    "OneEuro",
    "Pose",
    "PoseFilter",
    "calibrate_from_frames",
    "check_calibration_version",
    "plane_points",
    "pose_from_homography",
    "project",
]
