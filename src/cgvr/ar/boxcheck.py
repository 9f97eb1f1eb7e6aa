"""Pose consistency on OpenCV's real-time-pose sample (``box.mp4`` + its registered 3-D model).

The sample ships a photo of the box (``resized_IMG_3875.JPG``) and 5914 ORB descriptors with
their 3-D model coordinates (``cookies_ORB.yml``; box 18.9 × 25.8 × 7.5 cm). The top face's
outline in the photo is *registered from the model*: the model's descriptors are matched to the
photo's ORB keypoints and the photo's pose solved (PnP + RANSAC, as the sample does), and the
face's 3-D corners projected. We track that face as the user's plane, take each frame's pose
from our homography (IPPE), and measure:

* the **reprojection error of the model keypoints**: per frame, the model's descriptors are
  matched to the frame's ORB keypoints; the matches the sample's own method (PnP + RANSAC, 8 px)
  accepts are the reference correspondences, and we report the median distance between their
  3-D points projected with *our* pose and the keypoints seen (the sample's own PnP pose, same
  frames, is the anchor: its residual is the floor set by ORB's localization);
* the silhouette of the whole 3-D box (top and bottom corners) to the nearest Canny edge.

Intrinsics are the sample's own (f = 55 mm, sensor 22.3 × 14.9 mm).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from cgvr.ar.pose import Intrinsics, Pose
from cgvr.ar.tracker import Tracker, TrackerConfig
from cgvr.ar.video import frames_of, open_video, read_image

BOX = (18.9, 25.8, 7.5)


@dataclass
class BoxModel:
    points: np.ndarray  # (N, 3) model cm
    keypoints: np.ndarray  # (N, 2) px in the registered photo
    descriptors: np.ndarray  # (N, 32) uint8 ORB
    photo: np.ndarray  # BGR
    top_to_photo: np.ndarray  # 3×3: top-face (x, y) cm → photo px


#: The top face's corners in resized_IMG_3875.JPG as the last session marked them by hand. Kept
#: to show the mistake: the quad is right but its corner order is one step round, so the pose
#: turned the box by 90° (the keypoints reprojected ~70 px off). :func:`register_top_face` now
#: registers the face from the model instead (its YAML 2-D keypoints belong to another image
#: size, so they cannot be used directly).
TOP_FACE_IN_PHOTO = ((118.0, 178.0), (345.0, 315.0), (547.0, 205.0), (318.0, 83.0))


def _orb_model_matches(
    orb: cv2.ORB, bf: cv2.BFMatcher, gray: np.ndarray, model: BoxModel, ratio: float = 0.8
) -> tuple[np.ndarray, np.ndarray]:
    """Frame px and model 3-D points of ORB matches to the model's descriptors (ratio test)."""
    kps, desc = orb.detectAndCompute(gray, None)
    if desc is None or len(kps) < 10:
        return np.zeros((0, 2)), np.zeros((0, 3))
    knn = bf.knnMatch(desc, model.descriptors, k=2)
    good = [
        (m[0].queryIdx, m[0].trainIdx)
        for m in knn
        if len(m) == 2 and m[0].distance < ratio * m[1].distance
    ]
    if not good:
        return np.zeros((0, 2)), np.zeros((0, 3))
    q, t = np.array(good).T
    return np.array([kps[i].pt for i in q], np.float64), model.points[t]


def _pnp(
    img: np.ndarray, obj: np.ndarray, intr: Intrinsics
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The sample's pose method: EPnP in RANSAC (8 px), refined by Levenberg–Marquardt."""
    if len(img) < 8:
        return None
    ok, rv, tv, inl = cv2.solvePnPRansac(
        obj, img, intr.K, None, reprojectionError=8.0, iterationsCount=500,
        flags=cv2.SOLVEPNP_EPNP,
    )  # fmt: skip
    if not ok or inl is None or len(inl) < 8:
        return None
    inl = inl.ravel()
    rv, tv = cv2.solvePnPRefineLM(obj[inl], img[inl], intr.K, None, rv, tv)
    return rv, tv, inl


def register_top_face(model: BoxModel) -> np.ndarray:
    """The top face's corners (model (0,0), (18.9,0), (18.9,25.8), (0,25.8) at z = 7.5) in the
    photo, from the model: ORB matches → PnP + RANSAC on the photo → projected corners."""
    gray = cv2.cvtColor(model.photo, cv2.COLOR_BGR2GRAY)
    intr = sample_intrinsics(gray.shape[1], gray.shape[0])
    img, obj = _orb_model_matches(
        cv2.ORB_create(3000), cv2.BFMatcher(cv2.NORM_HAMMING), gray, model
    )
    sol = _pnp(img, obj, intr)
    if sol is None:
        raise ValueError("the box model could not be registered to its photo")
    rv, tv, _ = sol
    top = np.array(
        [[0, 0, BOX[2]], [BOX[0], 0, BOX[2]], [BOX[0], BOX[1], BOX[2]], [0, BOX[1], BOX[2]]]
    )
    return cv2.projectPoints(top, rv, tv, intr.K, None)[0].reshape(-1, 2)


def load_box_model(folder: str | Path, corners: tuple | None = None) -> BoxModel:
    """The sample's model, photo and registered top face (cached: parsing the 2 MB YAML and
    registering the photo take seconds; the model is not to be modified)."""
    key = (str(Path(folder).resolve()), None if corners is None else tuple(map(tuple, corners)))
    if key not in _MODELS:
        _MODELS[key] = _load_box_model(Path(folder), corners)
    return _MODELS[key]


_MODELS: dict[tuple, BoxModel] = {}


def _load_box_model(d: Path, corners: tuple | None) -> BoxModel:
    fs = cv2.FileStorage(str(d / "cookies_ORB.yml"), cv2.FILE_STORAGE_READ)
    pts = fs.getNode("points_3d").mat().reshape(-1, 3).astype(np.float64)
    node = fs.getNode("keypoints")
    kp = np.array([node.at(i).real() for i in range(node.size())]).reshape(-1, 7)[:, :2]
    desc = fs.getNode("descriptors").mat()
    fs.release()
    face = np.array([[0, 0], [BOX[0], 0], [BOX[0], BOX[1]], [0, BOX[1]]], float)
    model = BoxModel(pts, kp, desc, read_image(d / "resized_IMG_3875.JPG"), np.eye(3))
    quad = register_top_face(model) if corners is None else np.asarray(corners, np.float64)
    model.top_to_photo = cv2.getPerspectiveTransform(
        face.astype(np.float32), quad.astype(np.float32)
    )
    return model


def sample_intrinsics(width: int = 640, height: int = 480) -> Intrinsics:
    f, sx, sy = 55.0, 22.3, 14.9
    return Intrinsics(width * f / sx, height * f / sy, width / 2, height / 2, width, height)


@dataclass
class BoxReport:
    frames: int
    tracked: int
    per_frame_median_px: list[float]  # silhouette-to-edge distance, per tracked frame
    mean_reprojection_px: float  # mean of those
    keypoint_median_px: list[float]  # model keypoints under our pose, per frame (median)
    keypoint_reprojection_px: float  # mean over frames of those medians
    pnp_reprojection_px: float  # the same keypoints under the sample's own PnP pose
    keypoint_matches: int  # accepted model keypoint matches, all frames together
    method: str = "plane"  # "plane": the top face's homography; "model": the 3-D model tracker
    #: the same silhouette distance to edges found in any colour channel (B, G, R) or grey: the
    #: yellow box on the white table is hardly an edge in grey, so grey Canny misses parts of
    #: its outline and measures to texture edges inside (too high, whatever the pose)
    per_frame_median_color_px: list[float] = field(default_factory=list)
    tracking_s: float = 0.0  # time spent in the tracker (not the measurement), all frames

    @property
    def silhouette_p95_px(self) -> float:
        m = self.per_frame_median_px
        return float(np.percentile(m, 95)) if m else float("nan")

    @property
    def silhouette_max_px(self) -> float:
        m = self.per_frame_median_px
        return float(np.max(m)) if m else float("nan")

    @property
    def color_stats(self) -> tuple[float, float, float]:
        """Mean, p95 and max of :attr:`per_frame_median_color_px`."""
        m = self.per_frame_median_color_px
        if not m:
            return (float("nan"),) * 3
        return float(np.mean(m)), float(np.percentile(m, 95)), float(np.max(m))

    def to_dict(self) -> dict:
        return {
            "method": self.method,
            "frames": self.frames,
            "tracked": self.tracked,
            "silhouette_mean_px": self.mean_reprojection_px,
            "silhouette_p95_px": self.silhouette_p95_px,
            "silhouette_max_px": self.silhouette_max_px,
            "silhouette_color_mean_px": self.color_stats[0],
            "silhouette_color_p95_px": self.color_stats[1],
            "silhouette_color_max_px": self.color_stats[2],
            "keypoint_reprojection_px": self.keypoint_reprojection_px,
            "sample_pnp_reprojection_px": self.pnp_reprojection_px,
            "keypoint_matches": self.keypoint_matches,
            "tracking_fps": self.frames / self.tracking_s if self.tracking_s > 0 else None,
        }


def box_mesh() -> tuple[np.ndarray, np.ndarray]:
    """The sample's box (``box.ply``: 18.9 × 25.8 × 7.5 cm, 8 vertices, 12 triangles)."""
    v = np.array([[x, y, z] for x in (0, BOX[0]) for y in (0, BOX[1]) for z in (0, BOX[2])])
    quads = [(0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5)]
    tri = [(a, b, c) for a, b, c, d in quads] + [(a, c, d) for a, b, c, d in quads]
    return v.astype(np.float64), np.array(tri, np.int64)


def _plane_poses(folder: Path, model: BoxModel, intr: Intrinsics, config, fps: float):
    """Per frame: the pose from the top face's homography (IPPE), or None (the old path)."""
    corners = np.array([[0, 0], [BOX[0], 0], [BOX[0], BOX[1]], [0, BOX[1]]], float)
    quad = cv2.perspectiveTransform(corners[None], model.top_to_photo)[0]
    tracker = Tracker(model.photo, quad, intr, config or TrackerConfig(filter_pose=False), fps=fps)
    obj3 = np.column_stack([corners, np.full(4, BOX[2])])

    def pose_of(frame: np.ndarray) -> Pose | None:
        r = tracker.update(frame)
        if not r.tracked or r.H is None:
            return None
        img_corners = cv2.perspectiveTransform(corners[None], r.H @ model.top_to_photo)[0]
        ok, rvec, tvec = cv2.solvePnP(obj3, img_corners, intr.K, None, flags=cv2.SOLVEPNP_IPPE)
        return Pose(rvec.ravel(), tvec.ravel()) if ok else None

    return pose_of


def _model_poses(folder: Path, model: BoxModel, intr: Intrinsics, config, fps: float):
    """Per frame: the pose of the 3-D model tracker (all faces + edges), or None."""
    from cgvr.ar.model import Model3D, ModelTracker, load_mesh

    v, t = load_mesh(folder / "box.ply") if (folder / "box.ply").is_file() else box_mesh()
    m3 = Model3D(model.points, model.descriptors, v, t, name="cookies_ORB.yml")
    tracker = ModelTracker(m3, intr, config, fps=fps)

    def pose_of(frame: np.ndarray) -> Pose | None:
        r = tracker.update(frame)
        return r.pose if r.tracked else None

    return pose_of


def box_consistency(
    folder: str | Path,
    *,
    max_frames: int | None = None,
    config: object | None = None,
    keep_frames: list[np.ndarray] | None = None,
    corners_in_photo: tuple | None = None,
    method: str = "plane",
) -> BoxReport:
    """Track the box through box.mp4 — ``method`` "plane": the top face as the user's plane,
    pose from its homography; "model": :class:`cgvr.ar.model.ModelTracker` with the sample's
    model and mesh — and per tracked frame measure the median distance (px) from the
    reprojected box silhouette (all 8 model corners through our pose) to the nearest image
    edge, and the model keypoints' reprojection under our pose and the sample's."""
    model = load_box_model(folder, corners_in_photo)
    corners = np.array([[0, 0], [BOX[0], 0], [BOX[0], BOX[1]], [0, BOX[1]]], float)
    cap, info = open_video(Path(folder) / "box.mp4")
    intr = sample_intrinsics(info.width, info.height)
    if method == "plane":
        pose_of = _plane_poses(Path(folder), model, intr, config, info.fps)
    elif method == "model":
        pose_of = _model_poses(Path(folder), model, intr, config, info.fps)
    else:
        raise ValueError(f"method is 'plane' or 'model', not {method!r}")
    orb = cv2.ORB_create(nfeatures=2000)
    bf = cv2.BFMatcher(cv2.NORM_HAMMING)
    kp_medians: list[float] = []
    pnp_medians: list[float] = []
    kp_total = 0
    medians: list[float] = []
    medians_c: list[float] = []
    n = tracked = 0
    spent = 0.0
    try:
        for frame in frames_of(cap, max_frames):
            n += 1
            t0 = time.perf_counter()
            pose = pose_of(frame)
            spent += time.perf_counter() - t0
            if pose is None:
                continue
            tracked += 1
            gray = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
            img, obj = _orb_model_matches(orb, bf, gray, model)
            sol = _pnp(img, obj, intr)
            if sol is not None:
                rv, tv, inl = sol
                seen, pts3 = img[inl], obj[inl]
                ours = cv2.projectPoints(pts3, pose.rvec, pose.tvec, intr.K, None)[0]
                theirs = cv2.projectPoints(pts3, rv, tv, intr.K, None)[0]
                kp_medians.append(
                    float(np.median(np.linalg.norm(ours.reshape(-1, 2) - seen, axis=1)))
                )
                pnp_medians.append(
                    float(np.median(np.linalg.norm(theirs.reshape(-1, 2) - seen, axis=1)))
                )
                kp_total += len(inl)
            box = np.array([[x, y, z] for z in (0, BOX[2]) for x, y in corners])
            proj, _ = cv2.projectPoints(box, pose.rvec, pose.tvec, intr.K, None)
            hull = cv2.convexHull(proj.reshape(-1, 2).astype(np.float32)).reshape(-1, 2)
            edges = cv2.Canny(cv2.GaussianBlur(gray, (5, 5), 1.2), 40, 120)
            dist = cv2.distanceTransform(255 - edges, cv2.DIST_L2, 5)
            samples = np.vstack(
                [
                    np.linspace(a, b, 20, endpoint=False)
                    for a, b in zip(hull, np.roll(hull, -1, axis=0), strict=True)
                ]
            )
            inside = (
                (samples[:, 0] >= 0)
                & (samples[:, 1] >= 0)
                & (samples[:, 0] < info.width - 1)
                & (samples[:, 1] < info.height - 1)
            )
            if inside.sum() < 20:
                continue
            s = np.round(samples[inside]).astype(int)
            medians.append(float(np.median(dist[s[:, 1], s[:, 0]])))
            blurred = cv2.GaussianBlur(frame, (5, 5), 1.2)
            edges_c = edges.copy()
            for c in range(3):
                edges_c |= cv2.Canny(blurred[:, :, c], 40, 120)
            dist_c = cv2.distanceTransform(255 - edges_c, cv2.DIST_L2, 5)
            medians_c.append(float(np.median(dist_c[s[:, 1], s[:, 0]])))
            if keep_frames is not None and len(keep_frames) < 4 and n % 40 == 1:
                shown = frame.copy()
                cv2.polylines(shown, [np.round(hull).astype(np.int32)], True, (0, 255, 255), 2)
                keep_frames.append(shown)
    finally:
        cap.release()
    return BoxReport(
        n,
        tracked,
        medians,
        float(np.mean(medians)) if medians else float("nan"),
        kp_medians,
        float(np.mean(kp_medians)) if kp_medians else float("nan"),
        float(np.mean(pnp_medians)) if pnp_medians else float("nan"),
        kp_total,
        method,
        medians_c,
        spent,
    )


__all__ = [
    "BoxModel",
    "BoxReport",
    "box_consistency",
    "box_mesh",
    "load_box_model",
    "register_top_face",
    "sample_intrinsics",
]
