"""Tracking a textured 3-D object with a registered model: pose from every visible face.

The paper (09 §3) tracks one plane through its homography. When the target is a solid (a box)
and a 3-D model of it is known (feature descriptors with their 3-D model points, as the OpenCV
real-time pose sample's ``cookies_ORB.yml``, and optionally its mesh), the pose is better taken
from all its faces at once, because the homography of one face leaves the depth and tilt of the
others free. Per frame:

1. prediction: constant velocity on the pose (the last two poses), no lag on steady motion;
2. 2-D/3-D correspondences: ORB (or SIFT) features of the frame matched to the model's
   descriptors; while tracking, *guided* — each keypoint is compared only with the model points
   the predicted pose projects near it, with a more permissive ratio test (the paper's §3 idea
   of a restricted, more sensitive search, carried over to 3-D); when lost, over the whole model;
3. ``solvePnPRansac`` (SQPnP minimal solver) and ``solvePnPRefineLM`` on the inliers of all
   faces;
4. a hybrid Gauss–Newton refinement (Vacchetti, Lepetit & Fua, ISMAR 2004): the keypoint
   reprojection residuals together with the distances, along the projected edge normals, from
   the mesh's visible silhouette and crease edges to the nearest image gradient maximum (the
   RAPiD-style 1-D search of Drummond & Cipolla, PAMI 2002), Tukey-weighted; the outline then
   lies on the object's edges.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from cgvr.ar.pose import Intrinsics, Pose
from cgvr.ar.tracker import TrackResult
from cgvr.core.errors import FileFormatError, InputError
from cgvr.core.io import existing_file, write_text_atomic


@dataclass
class Model3D:
    """A registered 3-D model: ``points`` (N, 3) in model units with their ``descriptors``
    (N, 32 uint8 for ORB, N, 128 float32 for SIFT); ``vertices``/``triangles`` the mesh (edges
    for the edge refinement and the outline), or None."""

    points: np.ndarray
    descriptors: np.ndarray
    vertices: np.ndarray | None = None
    triangles: np.ndarray | None = None
    name: str = "model"

    @property
    def kind(self) -> str:
        return "orb" if self.descriptors.dtype == np.uint8 else "sift"

    def corners(self) -> np.ndarray:
        """The points the outline is drawn from: mesh vertices, else the points' bounding box."""
        if self.vertices is not None:
            return self.vertices
        lo, hi = self.points.min(axis=0), self.points.max(axis=0)
        return np.array(
            [[x, y, z] for z in (lo[2], hi[2]) for y in (lo[1], hi[1]) for x in (lo[0], hi[0])]
        )


# -- files ------------------------------------------------------------------------------------


def load_model(path: str | Path, mesh: str | Path | None = None) -> Model3D:
    """The OpenCV sample's model YAML (``points_3d``, ``descriptors``; what :func:`save_model`
    writes) and, optionally, a mesh (.ply/.obj) in the same units."""
    p = existing_file(path)
    try:
        fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_READ)
        ok = fs.isOpened()
    except (cv2.error, SystemError):  # OpenCV's parser raises either on a malformed file
        ok = False
    if not ok:
        raise FileFormatError(
            "not an OpenCV YAML/XML model file; give a model with points_3d and descriptors "
            "(e.g. the OpenCV real-time pose sample's cookies_ORB.yml)",
            path=p,
        )
    try:
        pts_node, desc_node = fs.getNode("points_3d"), fs.getNode("descriptors")
        pts = None if pts_node.empty() else pts_node.mat()
        desc = None if desc_node.empty() else desc_node.mat()
    except (cv2.error, SystemError):
        pts = desc = None
    finally:
        fs.release()
    if pts is None or desc is None:
        raise FileFormatError(
            "the model has no points_3d / descriptors matrices (OpenCV FileStorage); see the "
            "OpenCV real-time pose sample's cookies_ORB.yml for the layout",
            path=p,
        )
    pts = np.asarray(pts, np.float64).reshape(-1, 3)
    desc = np.asarray(desc)
    if len(pts) != len(desc) or len(pts) < 6 or not np.all(np.isfinite(pts)):
        raise FileFormatError(
            f"the model has {len(pts)} 3-D points and {len(desc)} descriptors; they must be "
            "equal in number (at least 6) and finite",
            path=p,
        )
    if desc.dtype == np.uint8 and desc.shape[1] == 32:
        pass
    elif desc.shape[1] == 128:
        desc = desc.astype(np.float32)
    else:
        raise FileFormatError(
            f"descriptors of {desc.shape[1]} {desc.dtype} values: expected ORB (32 bytes) or "
            "SIFT (128 floats)",
            path=p,
        )
    model = Model3D(pts, np.ascontiguousarray(desc), name=p.name)
    if mesh is not None:
        model.vertices, model.triangles = load_mesh(mesh)
    return model


def load_mesh(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and triangles of a .ply or .obj mesh (model units, not refitted)."""
    p = existing_file(path)
    ext = p.suffix.lower()
    if ext == ".ply":
        from cgvr.core.exchange.ply import read_ply

        m = read_ply(p)
    elif ext == ".obj":
        from cgvr.core.exchange.obj import read_obj

        m = read_obj(p).mesh
    else:
        raise InputError(f"{p}: a model mesh is a .ply or .obj file")
    tri = np.asarray(m.triangles, np.int64).reshape(-1, 3)
    if len(tri) == 0:
        raise InputError(f"{p}: the mesh has no faces; give the object's surface mesh")
    return np.asarray(m.positions, np.float64), tri


def save_model(path: str | Path, model: Model3D) -> None:
    """Write the model as OpenCV FileStorage YAML (the sample's layout), atomically."""
    fs = cv2.FileStorage(
        "model.yml", cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_MEMORY | cv2.FILE_STORAGE_FORMAT_YAML
    )
    fs.write("points_3d", model.points.astype(np.float32).reshape(-1, 1, 3))
    fs.write("descriptors", model.descriptors)
    write_text_atomic(path, fs.releaseAndGetString())


# -- mesh edges -------------------------------------------------------------------------------


@dataclass
class EdgeSet:
    """The mesh's feature edges: (E, 2) vertex indices, their faces' outward normals (E, 2, 3;
    a boundary edge repeats its one face) and centres, for visibility per pose."""

    edges: np.ndarray
    normals: np.ndarray
    centres: np.ndarray


def feature_edges(vertices: np.ndarray, triangles: np.ndarray, crease_deg: float = 20.0) -> EdgeSet:
    """Edges between faces that meet at more than ``crease_deg`` (and boundary edges): the
    lines a camera sees as silhouettes and creases. A box gives its 12 edges (the triangles'
    diagonals are flat). Normals point away from the mesh centroid (the model files'
    windings are not consistent; exact for convex objects)."""
    v = np.asarray(vertices, np.float64)
    t = np.asarray(triangles, np.int64)
    n = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    fc = v[t].mean(axis=1)
    flip = np.einsum("ij,ij->i", n, fc - v.mean(axis=0)) < 0
    n[flip] *= -1
    pairs: dict[tuple[int, int], list[int]] = {}
    for f, tri in enumerate(t):
        for a, b in ((tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])):
            pairs.setdefault((min(a, b), max(a, b)), []).append(f)
    keep, normals, centres = [], [], []
    cos_c = np.cos(np.radians(crease_deg))
    for (a, b), faces in pairs.items():
        f0, f1 = faces[0], faces[-1]
        if len(faces) == 1 or float(n[f0] @ n[f1]) < cos_c:
            keep.append((a, b))
            normals.append((n[f0], n[f1]))
            centres.append((fc[f0], fc[f1]))
    return EdgeSet(np.array(keep, np.int64).reshape(-1, 2), np.array(normals), np.array(centres))


def edge_visibility(edges: EdgeSet, pose: Pose) -> np.ndarray:
    """Per edge: at least one adjacent face turned to the camera (exact for convex objects)."""
    if len(edges.edges) == 0:
        return np.zeros(0, bool)
    cam_c = edges.centres @ pose.R.T + pose.tvec  # (E, 2, 3) face centres, camera frame
    cam_n = edges.normals @ pose.R.T
    return (np.einsum("ijk,ijk->ij", cam_n, -cam_c) > 0).any(axis=1)


def visible_edge_samples(
    edges: EdgeSet, vertices: np.ndarray, pose: Pose, per_edge: int = 16
) -> np.ndarray:
    """(M, 2, 3): points along the visible edges (silhouette and creases) and the edge's
    direction; the ends are left out (corners are ambiguous)."""
    e = edges.edges[edge_visibility(edges, pose)]
    if len(e) == 0:
        return np.zeros((0, 2, 3))
    s = np.linspace(0.1, 0.9, per_edge)
    a, b = vertices[e[:, 0]], vertices[e[:, 1]]
    pts = a[:, None, :] + s[None, :, None] * (b - a)[:, None, :]  # (E', S, 3)
    direction = np.broadcast_to((b - a)[:, None, :], pts.shape)
    return np.stack([pts, direction], axis=2).reshape(-1, 2, 3)


def draw_model(
    frame: np.ndarray,
    vertices: np.ndarray,
    edges: EdgeSet,
    pose: Pose,
    intrinsics: Intrinsics,
    color: tuple[int, int, int] = (0, 255, 0),
) -> np.ndarray:
    """The mesh's feature edges on ``frame`` (in place): visible ones thick, hidden ones thin
    (the OpenCV sample draws its box the same way)."""
    if len(edges.edges) == 0:
        return frame
    pix, _ = cv2.projectPoints(vertices, pose.rvec, pose.tvec, intrinsics.K, intrinsics.dist_coeffs)
    pix = pix.reshape(-1, 2)
    if not np.all(np.isfinite(pix)) or np.abs(pix).max() > 1e5:
        return frame
    vis = edge_visibility(edges, pose)
    for (a, b), v in zip(edges.edges, vis, strict=True):
        pa = (round(float(pix[a, 0])), round(float(pix[a, 1])))
        pb = (round(float(pix[b, 0])), round(float(pix[b, 1])))
        dim = tuple(int(c * 0.55) for c in color)
        cv2.line(frame, pa, pb, color if v else dim, 2 if v else 1, cv2.LINE_AA)
    return frame


# -- the tracker ------------------------------------------------------------------------------


@dataclass(frozen=True)
class ModelTrackerConfig:
    """What :class:`ModelTracker` does per frame."""

    features: int = 2000  # ORB/SIFT keypoints per frame
    ratio: float = 0.8  # Lowe's ratio, global matching (lost)
    guided_ratio: float = 0.9  # more sensitive while tracking (candidates near the prediction)
    guided_radius: float = 20.0  # px around the predicted projection of each model point
    ransac_px: float = 6.0  # RANSAC reprojection threshold
    inlier_px: float = 3.0  # LM refinement keeps correspondences within this after RANSAC
    min_inliers: int = 15
    edges: bool = True  # hybrid keypoint + edge refinement when the model has a mesh
    edge_search: float = 8.0  # px along the normal
    edge_iterations: int = 5
    edge_weight: float = 1.0  # the edge term's total weight relative to the keypoints'
    crease_deg: float = 20.0
    color_edges: bool = True  # edges from each colour channel's gradient (BGR frames)


@dataclass
class _State:
    pose: Pose | None = None
    before: Pose | None = None
    lost_for: int = 0
    history: list[int] = field(default_factory=list)


def _compose_predict(p1: Pose, p0: Pose) -> Pose:
    """Constant velocity: T2 = T1 · T0⁻¹ · T1 (camera-from-model transforms)."""
    M1, M0 = p1.matrix(), p0.matrix()
    M2 = M1 @ np.linalg.inv(M0) @ M1
    return Pose(cv2.Rodrigues(M2[:3, :3])[0].ravel(), M2[:3, 3].copy())


def _bilinear(img: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``img`` (H, W) or (H, W, C) sampled at (x, y); channels last."""
    h, w = img.shape[:2]
    x = np.clip(x, 0, w - 1.001)
    y = np.clip(y, 0, h - 1.001)
    x0, y0 = np.floor(x).astype(np.int64), np.floor(y).astype(np.int64)
    fx, fy = x - x0, y - y0
    if img.ndim == 3:
        fx, fy = fx[..., None], fy[..., None]
    return (
        img[y0, x0] * (1 - fx) * (1 - fy)
        + img[y0, x0 + 1] * fx * (1 - fy)
        + img[y0 + 1, x0] * (1 - fx) * fy
        + img[y0 + 1, x0 + 1] * fx * fy
    )


def edge_search(
    gx: np.ndarray,
    gy: np.ndarray,
    points: np.ndarray,
    normals: np.ndarray,
    reach: float,
    min_gradient: float = 20.0,
) -> tuple[np.ndarray, np.ndarray]:
    """For each projected edge point, the signed offset (px) along its normal to the nearest
    strong gradient maximum across the edge (RAPiD's 1-D search), sub-pixel; ``found`` False
    where there is none within ``reach``. Colour gradients (H, W, 3) take the strongest
    channel: a yellow box on a white table is an edge in blue, hardly in grey."""
    offs = np.arange(-np.ceil(reach), np.ceil(reach) + 1)
    qx = points[:, 0:1] + offs[None, :] * normals[:, 0:1]
    qy = points[:, 1:2] + offs[None, :] * normals[:, 1:2]
    if gx.ndim == 3:
        nx, ny = normals[:, 0:1, None], normals[:, 1:2, None]
        g = np.abs(_bilinear(gx, qx, qy) * nx + _bilinear(gy, qx, qy) * ny).max(axis=2)
    else:
        g = np.abs(
            _bilinear(gx, qx, qy) * normals[:, 0:1] + _bilinear(gy, qx, qy) * normals[:, 1:2]
        )
    peak = np.zeros_like(g, dtype=bool)
    peak[:, 1:-1] = (g[:, 1:-1] >= g[:, :-2]) & (g[:, 1:-1] > g[:, 2:])
    strong = peak & (g >= np.maximum(min_gradient, 0.5 * g.max(axis=1, keepdims=True)))
    score = np.where(strong, np.abs(offs)[None, :], np.inf)
    k = np.argmin(score, axis=1)
    found = np.isfinite(score[np.arange(len(k)), k])
    kk = np.clip(k, 1, len(offs) - 2)
    r = np.arange(len(k))
    gm, g0, gp = g[r, kk - 1], g[r, kk], g[r, kk + 1]
    den = gm - 2 * g0 + gp
    sub = np.where(np.abs(den) > 1e-9, 0.5 * (gm - gp) / np.where(den == 0, 1, den), 0.0)
    return offs[kk] + np.clip(sub, -0.5, 0.5), found


def _tukey(r: np.ndarray, c: float) -> np.ndarray:
    u = np.abs(r) / c
    return np.where(u < 1, (1 - u**2) ** 2, 0.0)


def refine_pose(
    pose: Pose,
    intrinsics: Intrinsics,
    image_points: np.ndarray,
    object_points: np.ndarray,
    *,
    gray: np.ndarray | None = None,
    vertices: np.ndarray | None = None,
    edges: EdgeSet | None = None,
    config: ModelTrackerConfig | None = None,
) -> Pose:
    """Gauss–Newton on the keypoint reprojection residuals and (given the image and the
    mesh's edges) the edge residuals along the projected normals, both Tukey-weighted.
    ``gray`` is the frame, grey or BGR (then every channel's gradient counts)."""
    cfg = config or ModelTrackerConfig()
    K, dist = intrinsics.K, intrinsics.dist_coeffs
    rv, tv = pose.rvec.astype(np.float64).copy(), pose.tvec.astype(np.float64).copy()
    use_edges = gray is not None and edges is not None and vertices is not None and cfg.edges
    if use_edges:
        g = cv2.GaussianBlur(gray, (5, 5), 1.0).astype(np.float32)
        gx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3)
        gy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3)
    obj = np.asarray(object_points, np.float64).reshape(-1, 3)
    img = np.asarray(image_points, np.float64).reshape(-1, 2)
    for it in range(cfg.edge_iterations if use_edges else 3):
        rows, res, wts = [], [], []
        if len(obj):
            proj, jac = cv2.projectPoints(obj, rv, tv, K, dist)
            r = (proj.reshape(-1, 2) - img).ravel()
            J = jac[:, :6]
            e = np.linalg.norm(r.reshape(-1, 2), axis=1)
            w = np.repeat(_tukey(e, 4.0), 2)
            rows.append(J)
            res.append(r)
            wts.append(w)
        if use_edges:
            samples = visible_edge_samples(edges, vertices, Pose(rv, tv))  # type: ignore[arg-type]
            if len(samples):
                P, D = samples[:, 0], samples[:, 1]
                proj, jac = cv2.projectPoints(np.vstack([P, P + 1e-3 * D]), rv, tv, K, dist)
                proj = proj.reshape(-1, 2)
                p, q = proj[: len(P)], proj[len(P) :]
                d = q - p
                d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
                nrm = np.column_stack([-d[:, 1], d[:, 0]])
                h, wd = gray.shape[:2]  # type: ignore[union-attr]
                inside = (p[:, 0] > 2) & (p[:, 1] > 2) & (p[:, 0] < wd - 3) & (p[:, 1] < h - 3)
                reach = max(cfg.edge_search / (1 + it), 2.0)
                off, found = edge_search(gx, gy, p, nrm, reach)
                ok = inside & found
                if ok.sum() >= 6:
                    Jp = jac[: 2 * len(P), :6].reshape(-1, 2, 6)
                    Je = np.einsum("ij,ijk->ik", nrm, Jp)[ok]
                    re = -off[ok]
                    # the edge term's total weight: edge_weight × the keypoints' count
                    scale = np.sqrt(cfg.edge_weight * max(len(obj), 20) / max(ok.sum(), 1))
                    rows.append(Je * scale)
                    res.append(re * scale)
                    wts.append(_tukey(re, reach))
        if not rows:
            break
        J, r, w = np.vstack(rows), np.concatenate(res), np.concatenate(wts)
        A = J.T @ (J * w[:, None])
        b = J.T @ (w * r)
        try:
            delta = -np.linalg.solve(A + 1e-6 * np.trace(A) / 6 * np.eye(6), b)
        except np.linalg.LinAlgError:
            break
        rv, tv = rv + delta[:3], tv + delta[3:]
        if np.abs(delta).max() < 1e-6:
            break
    return Pose(rv, tv)


class ModelTracker:
    """``ModelTracker(model, intrinsics).update(frame) -> TrackResult``: the pose of a
    textured 3-D object from its registered model (see the module's docstring). The result's
    ``H`` is None (a solid has no one homography); ``outline`` is the projected convex hull
    of the mesh (or of the points' bounding box); the pose maps model units to the camera."""

    def __init__(
        self,
        model: Model3D,
        intrinsics: Intrinsics | None = None,
        config: ModelTrackerConfig | None = None,
        *,
        fps: float = 30.0,
        name: str = "model",
    ) -> None:
        self.model = model
        self.intrinsics = intrinsics
        self.config = cfg = config or ModelTrackerConfig()
        self.fps = fps
        self.name = name
        if model.kind == "orb":
            self.detector = cv2.ORB_create(nfeatures=cfg.features)
            self.matcher = cv2.BFMatcher(cv2.NORM_HAMMING)
        else:
            self.detector = cv2.SIFT_create(nfeatures=cfg.features)
            self.matcher = cv2.BFMatcher(cv2.NORM_L2)
        self.edges = (
            feature_edges(model.vertices, model.triangles, cfg.crease_deg)
            if model.vertices is not None and model.triangles is not None
            else None
        )
        self.reset()

    def reset(self) -> None:
        self.index = -1
        self.state = _State()
        self.last_correspondences: tuple[np.ndarray, np.ndarray] = (
            np.zeros((0, 2)),
            np.zeros((0, 3)),
        )

    def _matches(
        self, kps: np.ndarray, desc: np.ndarray, pred: Pose | None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Frame px and model points of the accepted descriptor matches (guided by ``pred``)."""
        cfg = self.config
        model = self.model
        if pred is not None:
            assert self.intrinsics is not None
            from scipy.spatial import cKDTree

            proj, _ = cv2.projectPoints(
                model.points, pred.rvec, pred.tvec, self.intrinsics.K, self.intrinsics.dist_coeffs
            )
            pairs = cKDTree(kps).sparse_distance_matrix(
                cKDTree(proj.reshape(-1, 2)), cfg.guided_radius, output_type="ndarray"
            )
            mask = np.zeros((len(kps), len(model.points)), np.uint8)
            mask[pairs["i"], pairs["j"]] = 1
            ratio = cfg.guided_ratio
        else:
            mask, ratio = None, cfg.ratio
        # OpenCV's brute force (SIMD popcount / L2) over the allowed pairs beats NumPy on them
        knn = self.matcher.knnMatch(desc, model.descriptors, k=2, mask=mask)
        good = [
            (m[0].queryIdx, m[0].trainIdx, m[0].distance)
            for m in knn
            if len(m) == 2 and m[0].distance < ratio * m[1].distance
        ]
        g = np.array(good, np.float64).reshape(-1, 3)
        q, t, dist = g[:, 0].astype(np.int64), g[:, 1].astype(np.int64), g[:, 2]
        if len(q) == 0:
            return np.zeros((0, 2)), np.zeros((0, 3))
        # one model point, one keypoint: each model point keeps its closest match
        order = np.argsort(dist, kind="stable")
        _, first = np.unique(t[order], return_index=True)
        sel = order[first]
        return kps[q[sel]].astype(np.float64), model.points[t[sel]]

    def _solve(
        self, img: np.ndarray, obj: np.ndarray, pred: Pose | None
    ) -> tuple[Pose, np.ndarray] | None:
        cfg = self.config
        intr = self.intrinsics
        assert intr is not None
        if len(img) < max(cfg.min_inliers, 6):
            return None
        ok, rv, tv, inl = cv2.solvePnPRansac(
            obj, img, intr.K, intr.dist_coeffs, reprojectionError=cfg.ransac_px,
            iterationsCount=300, confidence=0.999, flags=cv2.SOLVEPNP_SQPNP,
        )  # fmt: skip
        if not ok or inl is None or len(inl) < cfg.min_inliers:
            return None
        inl = inl.ravel()
        rv, tv = cv2.solvePnPRefineLM(obj[inl], img[inl], intr.K, intr.dist_coeffs, rv, tv)
        proj, _ = cv2.projectPoints(obj, rv, tv, intr.K, intr.dist_coeffs)
        err = np.linalg.norm(proj.reshape(-1, 2) - img, axis=1)
        keep = np.flatnonzero(err < cfg.inlier_px)
        if len(keep) < cfg.min_inliers or float(tv[2, 0]) <= 0:
            return None
        rv, tv = cv2.solvePnPRefineLM(obj[keep], img[keep], intr.K, intr.dist_coeffs, rv, tv)
        return Pose(rv.ravel(), tv.ravel()), keep

    def update(self, frame: np.ndarray, time: float | None = None) -> TrackResult:
        """The object's pose in the next frame (BGR or grey)."""
        gray = frame if frame.ndim == 2 else cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
        self.index += 1
        t = self.index / self.fps if time is None else float(time)
        h, w = gray.shape
        if self.intrinsics is None:
            self.intrinsics = Intrinsics.from_fov(w, h)
        elif (self.intrinsics.width, self.intrinsics.height) != (w, h):
            self.intrinsics = self.intrinsics.scaled_to(w, h)
        st = self.state
        pred = None
        if st.pose is not None:
            pred = _compose_predict(st.pose, st.before) if st.before is not None else st.pose
        kp, desc = self.detector.detectAndCompute(gray, None)
        sol = None
        method = "lost"
        img = obj = np.zeros((0, 2))
        if desc is not None and len(kp) >= self.config.min_inliers:
            kps = np.array([k.pt for k in kp], np.float64)
            if pred is not None:
                img, obj = self._matches(kps, desc, pred)
                sol = self._solve(img, obj, pred)
                method = "model-guided"
            if sol is None:
                img, obj = self._matches(kps, desc, None)
                sol = self._solve(img, obj, None)
                method = "model"
        if sol is None:
            st.pose = st.before = None
            st.lost_for += 1
            return TrackResult(self.index, t, False, None, None, 0, "lost")
        pose, keep = sol
        img, obj = img[keep], obj[keep]
        if self.edges is not None and self.config.edges:
            pose = refine_pose(
                pose, self.intrinsics, img, obj, gray=frame if self.config.color_edges else gray,
                vertices=self.model.vertices,
                edges=self.edges, config=self.config,
            )  # fmt: skip
        if not np.all(np.isfinite(pose.tvec)) or pose.tvec[2] <= 0:
            st.pose = st.before = None
            return TrackResult(self.index, t, False, None, None, 0, "lost")
        self.last_correspondences = (img, obj)
        st.before, st.pose = st.pose, pose
        st.lost_for = 0
        outline = self.outline(pose)
        return TrackResult(self.index, t, True, None, outline, len(keep), method, pose, pose)

    def outline(self, pose: Pose) -> np.ndarray:
        """The object's projected silhouette (convex hull of its projected mesh/box corners)."""
        assert self.intrinsics is not None
        proj, _ = cv2.projectPoints(
            self.model.corners(), pose.rvec, pose.tvec, self.intrinsics.K,
            self.intrinsics.dist_coeffs,
        )  # fmt: skip
        return cv2.convexHull(proj.reshape(-1, 2).astype(np.float32)).reshape(-1, 2).astype(float)


# -- building a model -------------------------------------------------------------------------


def ray_mesh_hits(
    origins: np.ndarray, directions: np.ndarray, vertices: np.ndarray, triangles: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nearest hit of each ray on the mesh (Möller–Trumbore, all rays × all triangles):
    (distance along the ray (inf: none), triangle index, |cos| of the incidence)."""
    v0 = vertices[triangles[:, 0]]
    e1 = vertices[triangles[:, 1]] - v0
    e2 = vertices[triangles[:, 2]] - v0
    n_rays = len(directions)
    best_t = np.full(n_rays, np.inf)
    best_f = np.full(n_rays, -1, np.int64)
    for lo in range(0, len(triangles), 256):  # chunks keep the (rays × triangles) arrays small
        sl = slice(lo, lo + 256)
        d = directions[:, None, :]
        p = np.cross(d, e2[None, sl])
        det = np.einsum("tk,rtk->rt", e1[sl], p)
        ok = np.abs(det) > 1e-12
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        s = origins[:, None, :] - v0[None, sl]
        u = np.einsum("rtk,rtk->rt", s, p) * inv
        q = np.cross(s, e1[None, sl])
        v = np.einsum("rk,rtk->rt", directions, q) * inv
        t = np.einsum("tk,rtk->rt", e2[sl], q) * inv
        hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-9)
        t = np.where(hit, t, np.inf)
        k = np.argmin(t, axis=1)
        tk = t[np.arange(n_rays), k]
        better = tk < best_t
        best_t[better], best_f[better] = tk[better], k[better] + lo
    n = np.cross(e1, e2)
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    dn = directions / np.maximum(np.linalg.norm(directions, axis=1, keepdims=True), 1e-12)
    cos = np.where(best_f >= 0, np.abs(np.einsum("rk,rk->r", dn, n[np.maximum(best_f, 0)])), 0.0)
    return best_t, best_f, cos


def register_model(
    photo: np.ndarray,
    vertices: np.ndarray,
    triangles: np.ndarray,
    pose: Pose,
    intrinsics: Intrinsics,
    *,
    kind: str = "orb",
    features: int = 3000,
    min_cos: float = 0.25,
    name: str = "model",
) -> Model3D:
    """A model from one photo of the object at a known ``pose`` (model → camera): the photo's
    keypoints back-projected onto the mesh (the OpenCV sample's registration step). Points on
    faces seen at a grazing angle (|cos| < ``min_cos``) are left out. Solve the pose from a
    few clicked vertices with ``cv2.solvePnP`` first if it is not known."""
    gray = photo if photo.ndim == 2 else cv2.cvtColor(photo, cv2.COLOR_BGR2GRAY)
    det = cv2.ORB_create(nfeatures=features) if kind == "orb" else cv2.SIFT_create(features)
    kps, desc = det.detectAndCompute(gray, None)
    if desc is None or len(kps) < 6:
        raise InputError(
            "the photo has too few features to build a model; use a sharper, more textured photo"
        )
    px = np.array([k.pt for k in kps], np.float64).reshape(-1, 1, 2)
    und = cv2.undistortPoints(px, intrinsics.K, intrinsics.dist_coeffs).reshape(-1, 2)
    rays_cam = np.column_stack([und, np.ones(len(und))])
    R = pose.R
    origin = -R.T @ pose.tvec
    dirs = rays_cam @ R  # R^T · d for each ray
    t, _, cos = ray_mesh_hits(np.tile(origin, (len(dirs), 1)), dirs, vertices, triangles)
    keep = np.isfinite(t) & (cos >= min_cos)
    if keep.sum() < 6:
        raise InputError(
            f"only {int(keep.sum())} keypoints of the photo fall on the mesh at this pose; check "
            "the pose (or the clicked vertices) and that the mesh is in the model's units"
        )
    pts = origin + dirs[keep] * t[keep, None]
    return Model3D(pts, np.ascontiguousarray(desc[keep]), vertices, triangles, name=name)


__all__ = [
    "EdgeSet",
    "Model3D",
    "ModelTracker",
    "ModelTrackerConfig",
    "draw_model",
    "edge_search",
    "edge_visibility",
    "feature_edges",
    "load_mesh",
    "load_model",
    "ray_mesh_hits",
    "refine_pose",
    "register_model",
    "save_model",
    "visible_edge_samples",
]
