"""The AR page's API: uploads typed by content, 4xx with messages, the job, the live socket."""

from __future__ import annotations

import json
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import pytest
from fastapi.testclient import TestClient

from cgvr.ar.synth import poster, synthetic_sequence
from cgvr.ar.video import write_video
from cgvr.studio.app import create_app


@pytest.fixture(scope="module")
def client() -> Iterator[TestClient]:
    with TestClient(create_app(), base_url="http://127.0.0.1") as c:
        yield c


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("studio-ar")
    ref = poster()
    _, png = cv2.imencode(".png", ref)
    seq = list(synthetic_sequence(ref, 12, (320, 240), max_tilt=30))
    write_video(d / "v.mp4", [f.image for f in seq], 30.0)
    _, jpg = cv2.imencode(".jpg", seq[3].image)
    return {"png": png.tobytes(), "mp4": (d / "v.mp4").read_bytes(), "frame": jpg.tobytes()}


def _upload(client, route, name, data):
    return client.post(f"/api/ar/{route}", files={"file": (name, data)})


def test_reference_features_and_region(client, files):
    r = _upload(client, "reference", "poster.png", files["png"])
    assert r.status_code == 200, r.text
    ref = r.json()
    assert (ref["width"], ref["height"]) == (480, 360)
    all_ = client.post(f"/api/ar/reference/{ref['upload']}/features", json={"region": None}).json()
    part = client.post(
        f"/api/ar/reference/{ref['upload']}/features", json={"region": [0, 0, 240, 180]}
    ).json()
    assert 0 < part["features"] < all_["features"]
    assert all(x <= 241 and y <= 181 for x, y in part["points"])
    bad = client.post(
        f"/api/ar/reference/{ref['upload']}/features", json={"region": [400, 300, 200, 200]}
    )
    assert bad.status_code == 400 and "outside" in bad.json()["error"]


def test_bad_uploads_are_refused_with_messages(client, files):
    r = _upload(client, "reference", "notes.png", b"hello, not an image at all" * 10)
    assert r.status_code == 415 and "PNG" in r.json()["error"]
    flat = cv2.imencode(".png", np.full((100, 100, 3), 80, np.uint8))[1].tobytes()
    up = _upload(client, "reference", "flat.png", flat).json()
    r = client.post(f"/api/ar/reference/{up['upload']}/features", json={})
    assert r.status_code == 400 and "textured" in r.json()["error"]
    r = _upload(client, "video", "clip.mp4", b"\x00\x00\x00\x18ftypmp42" + b"\x00" * 3000)
    assert r.status_code == 400 and "decode" in r.json()["error"]
    r = _upload(client, "video", "clip.mp4", files["png"])
    assert r.status_code == 415
    r = _upload(client, "object", "m.obj", b"v 0 0 0\nv 1 0 0\nf 1 2 9\n")
    assert r.status_code == 400
    r = client.post("/api/ar/track", json={"reference": "nope", "video": "nope"})
    assert r.status_code == 404


def test_tracking_job_gives_video_csv_and_inliers(client, files):
    ref = _upload(client, "reference", "poster.png", files["png"]).json()
    vid = _upload(client, "video", "v.mp4", files["mp4"]).json()
    assert vid["frames"] == 12
    r = client.post(
        "/api/ar/track", json={"reference": ref["upload"], "video": vid["upload"], "object": "axes"}
    )
    assert r.status_code == 200, r.text
    job_id = r.json()["job"]
    for _ in range(600):
        job = client.get(f"/api/jobs/{job_id}").json()
        if job["status"] in {"done", "failed", "cancelled"}:
            break
        time.sleep(0.1)
    assert job["status"] == "done", job
    res = job["result"]
    assert res["tracked"] == 12 and len(res["inliers"]) == 12 and min(res["inliers"]) >= 12
    names = {o["name"]: o["url"] for o in job["outputs"]}
    video = client.get(names["tracked.mp4"])
    assert video.status_code == 200 and video.content[4:8] == b"ftyp"
    csv = client.get(names["poses.csv"]).text.splitlines()
    assert csv[0].startswith("frame,time,tracked,h00") and len(csv) == 13


def test_live_socket_tracks_frames_and_reports_errors(client, files):
    ref = _upload(client, "reference", "poster.png", files["png"]).json()
    with client.websocket_connect(f"/api/ar/live?reference={ref['upload']}") as ws:
        assert json.loads(ws.receive_text())["ready"]
        ws.send_bytes(files["frame"])
        a = json.loads(ws.receive_text())
        assert a["tracked"] and a["inliers"] >= 12 and len(a["outline"]) == 4
        assert len(a["K"]) == 3 and len(a["rvec"]) == 3
        ws.send_bytes(b"garbage")
        err = json.loads(ws.receive_text())
        assert "JPEG" in err["error"]
    with client.websocket_connect("/api/ar/live?reference=missing") as ws:
        assert "upload" in json.loads(ws.receive_text())["error"]


def test_sample_routes(client):
    r = client.get("/api/ar/sample/reference.png")
    assert r.status_code == 200 and r.content[:4] == b"\x89PNG"


def test_live_over_http_when_there_is_no_websocket(client, files):
    ref = _upload(client, "reference", "poster.png", files["png"]).json()
    assert isinstance(client.get("/api/ar/live/transport").json()["websocket"], bool)
    sess = client.post("/api/ar/live", json={"reference": ref["upload"], "region": None})
    assert sess.status_code == 200, sess.text
    sid = sess.json()["session"]
    a = client.post(
        f"/api/ar/live/{sid}/frame", content=files["frame"], headers={"content-type": "image/jpeg"}
    )
    assert a.status_code == 200 and a.json()["tracked"] and a.json()["inliers"] >= 12
    bad = client.post(f"/api/ar/live/{sid}/frame", content=b"nope")
    assert bad.status_code == 400 and "JPEG" in bad.json()["error"]
    assert client.delete(f"/api/ar/live/{sid}").json()["ended"]
    gone = client.post(f"/api/ar/live/{sid}/frame", content=files["frame"])
    assert gone.status_code == 404 and "ended" in gone.json()["error"]


def test_uploaded_mesh_for_the_live_view(client):
    """The live view gets the mesh fitted exactly as the video job fits it; bad asks are 4xx."""
    from cgvr.ar.render import make_object

    obj = b"v 0 0 0\nv 2 0 0\nv 0 0 2\nv 0 3 0\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n"
    up = _upload(client, "object", "tet.obj", obj).json()
    assert up["triangles"] == 4
    r = client.get(f"/api/ar/object/{up['upload']}/mesh", params={"size": 0.8})
    assert r.status_code == 200, r.text
    doc = r.json()
    with tempfile.TemporaryDirectory() as d:
        (Path(d) / "tet.obj").write_bytes(obj)
        ref = make_object(str(Path(d) / "tet.obj"), size=0.8)
    assert np.allclose(np.reshape(doc["positions"], (-1, 3)), ref.positions, atol=1e-5)
    assert np.array_equal(np.reshape(doc["triangles"], (-1, 3)), ref.triangles)
    assert len(doc["colors"]) == len(doc["positions"])
    bad = client.get(f"/api/ar/object/{up['upload']}/mesh", params={"size": 0})
    assert bad.status_code == 400 and "size" in bad.json()["error"]
    gone = client.get("/api/ar/object/nosuchid/mesh")
    assert 400 <= gone.status_code < 500 and gone.json()["error"]
