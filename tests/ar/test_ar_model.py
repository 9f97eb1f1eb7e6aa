"""The 3-D model tracker (cgvr.ar.model): against exact synthetic truth (a textured box rendered
at known poses) and against the OpenCV real-time-pose sample (box.mp4 with its own model)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from cgvr.ar.model import (
    Model3D,
    ModelTracker,
    ModelTrackerConfig,
    edge_search,
    feature_edges,
    load_model,
    ray_mesh_hits,
    refine_pose,
    register_model,
    save_model,
)
from cgvr.ar.pose import Intrinsics, Pose
from cgvr.ar.synth import background, box_triangles, box_vertices, textured_box_view
from cgvr.core.errors import CgvrError

SIZE = (20.0, 14.0, 8.0)
INTR = Intrinsics.from_fov(640, 480, 55)


def orbit(angle_deg: float, radius: float = 32.0, height: float = 24.0) -> Pose:
    """A camera on a circle round the box, looking at its centre (model → camera pose)."""
    c = np.array(SIZE) / 2
    a = np.radians(angle_deg)
    eye = c + np.array([radius * np.cos(a), radius * np.sin(a), height])
    z = (c - eye) / np.linalg.norm(c - eye)
    x = np.cross(z, [0, 0, 1.0])
    x /= np.linalg.norm(x)
    R = np.vstack([x, np.cross(z, x), z])
    return Pose(cv2.Rodrigues(R)[0].ravel(), -R @ eye)


def corner_px(pose: Pose, V: np.ndarray) -> np.ndarray:
    return cv2.projectPoints(V, pose.rvec, pose.tvec, INTR.K, None)[0].reshape(-1, 2)


@pytest.fixture(scope="module")
def box_model() -> Model3D:
    p0 = orbit(30)
    photo = textured_box_view(SIZE, p0.rvec, p0.tvec, INTR)
    return register_model(photo, box_vertices(SIZE), box_triangles(), p0, INTR)


def test_feature_edges_of_a_box_and_a_flat_square():
    es = feature_edges(box_vertices(SIZE), box_triangles())
    assert len(es.edges) == 12  # the faces' diagonals are flat: not edges
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    sq = feature_edges(V, np.array([[0, 1, 2], [0, 2, 3]]))
    assert sorted(map(tuple, sq.edges.tolist())) == [(0, 1), (0, 3), (1, 2), (2, 3)]


def test_ray_mesh_hits_match_the_analytic_plane():
    rng = np.random.default_rng(0)
    V, T = box_vertices(SIZE), box_triangles()
    o = np.column_stack([rng.uniform(1, 19, 50), rng.uniform(1, 13, 50), np.full(50, 30.0)])
    d = np.column_stack([rng.normal(0, 0.01, 50), rng.normal(0, 0.01, 50), -np.ones(50)])
    t, f, cos = ray_mesh_hits(o, d, V, T)
    hit = o + d * t[:, None]
    assert np.allclose(hit[:, 2], SIZE[2], atol=1e-9)  # the top face, not the bottom
    assert np.all(cos > 0.99) and np.all(f >= 0)
    t, f, _ = ray_mesh_hits(o, -d, V, T)  # pointing away: no hit
    assert np.all(np.isinf(t)) and np.all(f == -1)


def test_registered_points_lie_on_the_box_and_reproject(box_model):
    p = box_model.points
    on_face = np.isclose(p, 0, atol=1e-6) | np.isclose(p, np.array(SIZE), atol=1e-6)
    assert on_face.any(axis=1).all()
    assert len(p) > 500 and box_model.kind == "orb"
    # the three faces the registration photo sees all carry points
    assert np.isclose(p[:, 2], SIZE[2]).sum() > 100
    assert np.isclose(p[:, 0], SIZE[0]).sum() > 50 and np.isclose(p[:, 1], SIZE[1]).sum() > 50


def test_edge_search_finds_a_step_edge_to_subpixel():
    img = np.zeros((60, 200), np.float32)
    x = np.arange(200)
    edge = 100.3  # an area-sampled step at x = 100.3
    img[:] = np.clip(x + 0.5 - edge, 0, 1) * 200
    g = cv2.GaussianBlur(img, (5, 5), 1.0)
    gx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3)
    pts = np.array([[96.0, 30.0], [103.5, 20.0], [100.0, 40.0]])
    off, found = edge_search(gx, gy, pts, np.tile([1.0, 0.0], (3, 1)), 8.0)
    assert found.all()
    assert np.allclose(pts[:, 0] + off, edge, atol=0.25), pts[:, 0] + off
    _, found = edge_search(gx, gy, np.array([[30.0, 30.0]]), np.array([[1.0, 0.0]]), 8.0)
    assert not found.any()  # nothing within reach


def test_edge_refinement_alone_recovers_a_perturbed_pose():
    truth = orbit(40)
    V, T = box_vertices(SIZE), box_triangles()
    # plain painted faces: the edges are the only cue (texture would be the keypoints' job)
    paint = [
        np.full((240, 320, 3), c, np.uint8)
        for c in ((40, 90, 200), (200, 160, 40), (60, 180, 90), (180, 60, 160), (90, 90, 90))
    ]
    view = textured_box_view(SIZE, truth.rvec, truth.tvec, INTR, textures=paint)
    img = cv2.cvtColor(view, cv2.COLOR_BGR2GRAY)
    start = Pose(
        truth.rvec + np.array([0.004, -0.005, 0.003]), truth.tvec + np.array([0.2, -0.15, 0.3])
    )
    before = np.linalg.norm(corner_px(start, V) - corner_px(truth, V), axis=1).mean()
    cfg = ModelTrackerConfig(edge_iterations=10)
    got = refine_pose(
        start, INTR, np.zeros((0, 2)), np.zeros((0, 3)), gray=img, vertices=V,
        edges=feature_edges(V, T), config=cfg,
    )  # fmt: skip
    after = np.linalg.norm(corner_px(got, V) - corner_px(truth, V), axis=1).mean()
    assert before > 3.0 and after < 0.8, (before, after)  # measured 0.4–0.6 px


def test_model_tracker_follows_an_orbit_and_edges_help(box_model):
    V = box_vertices(SIZE)
    angles = np.linspace(30, 60, 8)
    frames = [textured_box_view(SIZE, orbit(a).rvec, orbit(a).tvec, INTR) for a in angles]
    errors = {}
    for edges in (True, False):
        tr = ModelTracker(box_model, INTR, ModelTrackerConfig(edges=edges))
        e = []
        for a, f in zip(angles, frames, strict=True):
            r = tr.update(f)
            assert r.tracked and r.outline is not None and r.H is None
            e.append(np.linalg.norm(corner_px(r.pose, V) - corner_px(orbit(a), V), axis=1).mean())
        errors[edges] = np.array(e)
    assert errors[True].max() < 0.6, errors[True]  # measured ≤ 0.37 px
    # far from the registration view the keypoints alone drift; the edges hold the pose
    assert errors[True][-3:].mean() < errors[False][-3:].mean(), errors


def test_model_tracker_loses_and_recovers(box_model):
    tr = ModelTracker(box_model, INTR)
    p = orbit(35)
    view = textured_box_view(SIZE, p.rvec, p.tvec, INTR)
    assert tr.update(view).tracked
    r = tr.update(background(640, 480, seed=5))
    assert not r.tracked and r.pose is None and r.outline is None
    r = tr.update(view)
    assert r.tracked and r.method == "model"  # found again by a full search
    r = tr.update(view)
    assert r.tracked and r.method == "model-guided"
    err = np.linalg.norm(
        corner_px(r.pose, box_vertices(SIZE)) - corner_px(p, box_vertices(SIZE)), axis=1
    )
    assert err.mean() < 0.6


def test_model_file_round_trip(box_model, tmp_path):
    save_model(tmp_path / "m.yml", box_model)
    m = load_model(tmp_path / "m.yml")
    assert np.allclose(m.points, box_model.points, atol=1e-4)
    assert np.array_equal(m.descriptors, box_model.descriptors) and m.vertices is None


@pytest.mark.parametrize(
    "text",
    [
        "not a yaml file \x00\x01",
        "%YAML:1.0\nfoo: 1\n",
        "%YAML:1.0\npoints_3d: !!opencv-matrix\n   rows: 2\n   cols: 3\n   dt: f\n"
        "   data: [0,0,0,1,1,1]\ndescriptors: !!opencv-matrix\n   rows: 2\n   cols: 32\n"
        "   dt: u\n   data: [" + ",".join(["0"] * 64) + "]\n",
        "%YAML:1.0\npoints_3d: !!opencv-matrix\n   rows: 6\n   cols: 3\n   dt: f\n"
        "   data: [" + ",".join(["0"] * 18) + "]\ndescriptors: !!opencv-matrix\n   rows: 6\n"
        "   cols: 5\n   dt: u\n   data: [" + ",".join(["0"] * 30) + "]\n",
    ],
)
def test_bad_model_files_are_refused_with_a_message(tmp_path, text):
    p = tmp_path / "bad.yml"
    p.write_text(text)
    with pytest.raises(CgvrError) as exc:
        load_model(p)
    assert "model" in str(exc.value) or "descriptor" in str(exc.value)


def test_a_mesh_without_faces_is_refused(tmp_path, box_model):
    p = tmp_path / "pts.ply"
    p.write_text("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
                 "property float z\nend_header\n0 0 0\n")  # fmt: skip
    save_model(tmp_path / "m.yml", box_model)
    with pytest.raises(CgvrError, match="no faces"):
        load_model(tmp_path / "m.yml", p)


def test_box_mp4_outline_is_tight_with_the_3d_model(shared_data):
    """The OpenCV sample's box: pose from every face + edges. On these 32 frames the top-face
    homography path (the old one) measured silhouette-to-grey-edge mean 2.11 px, max 12.3 px
    (colour edges: max 8.5 px) and keypoints 7.1 px vs 1.9 px under the sample's own pose:
    every threshold below fails it (its worst frame is the 31st); the model path measured
    about 1.4 / 2.2 (colour 2.0) / 1.7 px."""
    from cgvr.ar.boxcheck import box_consistency

    rep = box_consistency(shared_data / "vision" / "opencv_samples", max_frames=32, method="model")
    assert rep.tracked == rep.frames == 32
    assert rep.mean_reprojection_px < 2.0, rep.to_dict()
    assert rep.silhouette_max_px < 3.0, rep.to_dict()
    assert rep.color_stats[0] < 1.6 and rep.color_stats[2] < 3.0, rep.to_dict()
    # our pose explains the sample's own accepted matches as well as the sample's PnP pose does
    assert rep.keypoint_reprojection_px < 1.15 * rep.pnp_reprojection_px, rep.to_dict()
    assert rep.keypoint_reprojection_px < 2.5
