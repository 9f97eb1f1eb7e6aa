"""`cgvr ar track-model` as a user runs it: a generated box (exact truth) and the OpenCV sample;
bad input gives one `error:` line and exit 2, and no output file."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from cgvr.ar.model import register_model, save_model
from cgvr.ar.pipeline import POSE_COLUMNS
from cgvr.ar.pose import Intrinsics, Pose
from cgvr.ar.synth import box_triangles, box_vertices, textured_box_view
from cgvr.ar.video import read_frames, write_video
from cgvr.cli import main
from cgvr.core.exchange.ply import write_ply
from cgvr.core.mesh import Mesh

SIZE = (20.0, 14.0, 8.0)
INTR = Intrinsics.from_fov(480, 360, 55)


def run(capsys, *args) -> tuple[int, str, str]:
    """Exit code, stdout, stderr (a usage error raises SystemExit in argparse: its code)."""
    try:
        code = main([str(a) for a in args])
    except SystemExit as exc:
        code = int(exc.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


def orbit(angle_deg: float) -> Pose:
    c = np.array(SIZE) / 2
    a = np.radians(angle_deg)
    eye = c + np.array([32 * np.cos(a), 32 * np.sin(a), 24.0])
    z = (c - eye) / np.linalg.norm(c - eye)
    x = np.cross(z, [0, 0, 1.0])
    x /= np.linalg.norm(x)
    R = np.vstack([x, np.cross(z, x), z])
    return Pose(cv2.Rodrigues(R)[0].ravel(), -R @ eye)


@pytest.fixture(scope="module")
def box_files(tmp_path_factory) -> tuple[Path, Path, Path, list[Pose]]:
    d = tmp_path_factory.mktemp("box")
    V, T = box_vertices(SIZE), box_triangles()
    p0 = orbit(30)
    photo = textured_box_view(SIZE, p0.rvec, p0.tvec, INTR)
    save_model(d / "box.yml", register_model(photo, V, T, p0, INTR))
    write_ply(d / "box.ply", Mesh("box", V, T))
    poses = [orbit(a) for a in np.linspace(32, 44, 6)]
    write_video(d / "box.mp4", [textured_box_view(SIZE, p.rvec, p.tvec, INTR) for p in poses])
    return d / "box.yml", d / "box.ply", d / "box.mp4", poses


def intr_arg() -> str:
    return f"{INTR.fx},{INTR.fy},{INTR.cx},{INTR.cy}"


def test_track_model_writes_video_and_poses_near_the_truth(capsys, box_files, tmp_path):
    model, mesh, video, truth = box_files
    code, out, err = run(
        capsys, "ar", "track-model", model, video, "--mesh", mesh, "--intrinsics", intr_arg(),
        "-o", tmp_path / "out.mp4", "--poses", tmp_path / "p.csv", "--object", "axes", "--json",
    )  # fmt: skip
    assert code == 0, err
    doc = json.loads(out)
    assert doc["tracked"] == doc["frames"] == 6 and doc["mesh_edges"] == 12
    frames, info = read_frames(tmp_path / "out.mp4")
    assert len(frames) == 6 and (info.width, info.height) == (480, 360)
    rows = (tmp_path / "p.csv").read_text().strip().splitlines()
    assert rows[0].split(",") == POSE_COLUMNS and len(rows) == 7
    V = box_vertices(SIZE)
    for row, p in zip(rows[1:], truth, strict=True):
        v = row.split(",")
        assert v[2] == "1" and v[3:12] == [""] * 9  # no homography for a solid
        got = Pose(np.array(v[12:15], float), np.array(v[15:18], float))
        a = cv2.projectPoints(V, got.rvec, got.tvec, INTR.K, None)[0].reshape(-1, 2)
        b = cv2.projectPoints(V, p.rvec, p.tvec, INTR.K, None)[0].reshape(-1, 2)
        assert np.linalg.norm(a - b, axis=1).mean() < 1.5  # H.264 compression included


def test_track_model_on_the_opencv_sample(capsys, shared_data, tmp_path):
    d = shared_data / "vision" / "opencv_samples"
    code, out, err = run(
        capsys, "ar", "track-model", d / "cookies_ORB.yml", d / "box.mp4", "--mesh",
        d / "box.ply", "--intrinsics", "1578.5,1771.8,320,240", "--poses", tmp_path / "p.csv",
        "--max-frames", "4",
    )  # fmt: skip
    assert code == 0, err
    assert "tracked in 4" in out
    assert len((tmp_path / "p.csv").read_text().strip().splitlines()) == 5


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--intrinsics", "1,2,3"], "fx,fy,cx,cy"),
        (["--intrinsics=-5,5,1,1"], "fx,fy,cx,cy"),
        (["--intrinsics", "0,5,1,1"], "fx,fy,cx,cy"),
        (["--features", "3"], "--features"),
        (["--max-frames", "-1"], "--max-frames"),
    ],
)
def test_track_model_bad_options(capsys, box_files, tmp_path, extra, needle):
    model, _, video, _ = box_files
    out_mp4 = tmp_path / "out.mp4"
    code, _, err = run(capsys, "ar", "track-model", model, video, "-o", out_mp4, *extra)
    assert code == 2 and needle in err and "Traceback" not in err
    assert not out_mp4.exists()


def test_track_model_bad_files(capsys, box_files, tmp_path):
    model, _, video, _ = box_files
    junk = tmp_path / "junk.yml"
    junk.write_bytes(b"\x00\x01 not yaml")
    out_mp4 = tmp_path / "out.mp4"
    cases = [
        ([junk, video], "model"),
        ([model, junk], "video"),
        ([model, video, "--mesh", junk], ".ply or .obj"),
        ([model, tmp_path / "missing.mp4"], "missing.mp4"),
    ]
    for args, needle in cases:
        code, _, err = run(capsys, "ar", "track-model", *args, "-o", out_mp4)
        assert code == 2, err
        assert needle in err and "Traceback" not in err, err
        assert not out_mp4.exists()
    code, _, err = run(capsys, "ar", "track-model", model, video)
    assert code == 2 and "-o" in err


def test_track_model_help_has_an_example(capsys):
    code, out, _ = run(capsys, "ar", "track-model", "--help")
    assert code == 0 and "example" in out and "--intrinsics" in out and "cookies_ORB.yml" in out
