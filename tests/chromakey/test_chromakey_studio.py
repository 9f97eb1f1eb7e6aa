"""The kiosk page's API through FastAPI's test client: live frames (HTTP and websocket),
snapshots with QR, file-mode jobs, user artworks, and every bad input as a 4xx message."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
from fastapi.testclient import TestClient

from cgvr.chromakey import synth
from cgvr.chromakey.media import decode_image, encode_image
from cgvr.studio.app import create_app


@pytest.fixture(scope="module")
def client() -> TestClient:
    from cgvr.studio.pages.chromakey import PAGE

    with TestClient(create_app(pages=[PAGE])) as c:
        yield c


@pytest.fixture(scope="module")
def frame_jpeg() -> bytes:
    frames, _ = synth.green_screen_sample(640, 360)
    return encode_image(frames[0], "jpg", quality=90)


def test_page_and_artworks(client: TestClient) -> None:
    page = client.get("/chromakey/")
    assert page.status_code == 200 and "ck-monitor" in page.text
    arts = client.get("/api/chromakey/artworks").json()
    assert [a["id"] for a in arts[:2]] == ["henry-viii", "great-wave"]
    img = client.get(arts[0]["image_url"])
    assert img.status_code == 200 and decode_image(img.content).shape == (600, 341, 3)


def test_live_frame_over_http(client: TestClient, frame_jpeg: bytes) -> None:
    r = client.post(
        "/api/chromakey/frame?artwork=great-wave&height=174&session=t1",
        content=frame_jpeg,
        headers={"content-type": "image/jpeg"},
    )
    assert r.status_code == 200 and r.headers["content-type"] == "image/jpeg"
    info = json.loads(r.headers["x-cgvr-info"])
    assert info["placement"]["height_px"] == round(174 / 90 * 65)
    assert decode_image(r.content).shape == (1095, 1600, 3)


def test_live_frame_over_the_websocket(client: TestClient, frame_jpeg: bytes) -> None:
    with client.websocket_connect("/api/chromakey/ws") as ws:
        ws.send_text(json.dumps({"artwork": "henry-viii", "height": 174, "session": "ws1"}))
        assert json.loads(ws.receive_text())["ok"] is True
        for _ in range(2):
            ws.send_bytes(frame_jpeg)
            info = json.loads(ws.receive_text())
            picture = decode_image(ws.receive_bytes())
            assert info["placement"]["height_px"] == 447 and picture.shape == (600, 341, 3)
        ws.send_text(json.dumps({"height": 400}))
        assert "enter your height again" in json.loads(ws.receive_text())["error"]
        ws.send_text(json.dumps({"artwork": "nope"}))
        assert "no artwork" in json.loads(ws.receive_text())["error"]
        ws.send_text("{not json")
        assert "JSON object" in json.loads(ws.receive_text())["error"]
        ws.send_bytes(b"garbage")
        assert "not a readable" in json.loads(ws.receive_text())["error"]
    # the snapshot of that session, with its QR code
    snap = client.post("/api/chromakey/snapshot", json={"session": "ws1"}).json()
    assert snap["qr_svg"].lstrip().startswith("<svg") and snap["url"].endswith(snap["path"])
    got = client.get(snap["path"])
    assert got.status_code == 200 and decode_image(got.content).shape == (600, 341, 3)


def test_qr_code_decodes_to_the_snapshot_url(client: TestClient, frame_jpeg: bytes) -> None:
    import cv2

    client.post("/api/chromakey/frame?artwork=henry-viii&height=170&session=qr", content=frame_jpeg)
    snap = client.post("/api/chromakey/snapshot", json={"session": "qr"}).json()
    import segno

    qr = segno.make(snap["url"], error="m")
    buf = io.BytesIO()
    qr.save(buf, kind="png", scale=8, border=4)
    img = cv2.imdecode(np.frombuffer(buf.getvalue(), np.uint8), cv2.IMREAD_GRAYSCALE)
    text, _, _ = cv2.QRCodeDetector().detectAndDecode(img)
    assert text == snap["url"]
    assert "<path" in snap["qr_svg"]


@pytest.mark.parametrize(
    ("query", "body", "status", "message"),
    [
        ("artwork=henry-viii&height=30", "frame", 400, "enter your height again"),
        ("artwork=henry-viii&height=tall", "frame", 400, "not a number"),
        ("artwork=nope&height=170", "frame", 400, "no artwork"),
        ("artwork=henry-viii&height=170", b"", 400, "empty"),
        ("artwork=henry-viii&height=170", b"<html>", 400, "not a readable"),
    ],
)
def test_bad_live_frames_get_a_message(
    client: TestClient, frame_jpeg: bytes, query: str, body: object, status: int, message: str
) -> None:
    data = frame_jpeg if body == "frame" else body
    r = client.post(f"/api/chromakey/frame?{query}", content=data)
    assert r.status_code == status and message in r.json()["error"]


def test_live_frame_with_a_measured_height(client: TestClient) -> None:
    from cgvr.chromakey.realsize import CameraCalibration, project_person

    cal = CameraCalibration(210, 15, 45)
    top, bottom = project_person(168, 340, 540, cal)
    v = synth.draw_visitor(960, 540, figure_height=bottom - top, feet_row=bottom, seed=8)
    jpeg = encode_image(synth.green_screen(v.rgb, v.alpha, seed=8), "jpg", quality=92)
    q = "artwork=henry-viii&session=m&cam_height=210&cam_pitch=15&cam_vfov=45"
    r = client.post(f"/api/chromakey/frame?{q}", content=jpeg)
    info = json.loads(r.headers["x-cgvr-info"])
    assert info["height_source"] == "measured" and info["height_cm"] == pytest.approx(168, abs=4)
    # the entered height wins when both are given
    r = client.post(f"/api/chromakey/frame?{q}&height=190", content=jpeg)
    assert json.loads(r.headers["x-cgvr-info"])["height_source"] == "entered"
    bad = client.post(
        "/api/chromakey/frame?artwork=henry-viii&cam_height=x&cam_pitch=1&cam_vfov=40", content=jpeg
    )
    assert bad.status_code == 400 and "as numbers" in bad.json()["error"]
    none = client.post("/api/chromakey/frame?artwork=henry-viii", content=jpeg)
    assert none.status_code == 400 and "Decide" in none.json()["error"]


def test_snapshot_before_any_frame(client: TestClient) -> None:
    r = client.post("/api/chromakey/snapshot", json={"session": "never"})
    assert r.status_code == 400 and "no picture yet" in r.json()["error"]
    assert client.get("/api/chromakey/snapshots/none.jpg").status_code == 404


def test_file_mode_job(client: TestClient, frame_jpeg: bytes) -> None:
    up = client.post("/api/chromakey/upload", files={"file": ("v.jpg", frame_jpeg)}).json()
    job = client.post(
        f"/api/chromakey/upload/{up['upload']}/composite",
        json={"artwork": "henry-viii", "height": 174},
    ).json()["job"]
    client.app.state.jobs.wait(job, 60)
    done = client.get(f"/api/jobs/{job}").json()
    assert done["status"] == "done", done
    out = client.get(done["outputs"][0]["url"])
    assert decode_image(out.content).shape == (600, 341, 3)
    bad = client.post(
        f"/api/chromakey/upload/{up['upload']}/composite",
        json={"artwork": "henry-viii", "height": 999},
    )
    assert bad.status_code == 400 and "again" in bad.json()["error"]


def test_file_mode_refuses_other_files(client: TestClient) -> None:
    r = client.post("/api/chromakey/upload", files={"file": ("v.png", b"just text, no image")})
    assert r.status_code == 415 and "PNG" in r.json()["error"]
    r = client.post("/api/chromakey/upload", files={"file": ("v.png", b"")})
    assert r.status_code == 400 and "empty" in r.json()["error"]


def test_guided_form_adds_an_artwork(client: TestClient) -> None:
    wall = np.full((300, 400, 3), 200, np.uint8)
    up = client.post(
        "/api/chromakey/artwork-image", files={"file": ("wall.png", encode_image(wall, "png"))}
    ).json()
    assert (up["width"], up["height"]) == (400, 300)
    body = {
        "upload": up["upload"],
        "title": "My wall",
        "reference_name": "door",
        "size_cm": 200,
        "p0": [40, 40],
        "p1": [40, 240],
        "anchor": [200, 280],
    }
    art = client.post("/api/chromakey/artworks", json=body).json()
    assert art["user"] and art["reference"]["pixels"] == 200
    ids = [a["id"] for a in client.get("/api/chromakey/artworks").json()]
    assert art["id"] in ids
    bad = client.post("/api/chromakey/artworks", json={**body, "anchor": [900, 900]})
    assert bad.status_code == 400 and "outside" in bad.json()["error"]
    same = client.post("/api/chromakey/artworks", json={**body, "p1": [41, 41]})
    assert same.status_code == 400 and "apart" in same.json()["error"]
    neg = client.post("/api/chromakey/artworks", json={**body, "size_cm": -3})
    assert neg.status_code == 422


def test_browser_snapshots_are_kept_and_checked(client: TestClient, frame_jpeg: bytes) -> None:
    snap = client.post("/api/chromakey/snapshot-image", content=frame_jpeg).json()
    got = client.get(snap["path"])
    assert got.status_code == 200 and decode_image(got.content).shape == (360, 640, 3)
    empty = client.post("/api/chromakey/snapshot-image", content=b"")
    assert empty.status_code == 400 and "empty" in empty.json()["error"]
    junk = client.post("/api/chromakey/snapshot-image", content=b"GIF89a-not-really")
    assert junk.status_code == 400 and "not a readable" in junk.json()["error"]


def test_qr_link_carries_the_access_token_beyond_loopback(frame_jpeg: bytes) -> None:
    """A studio started with a token (``--host 0.0.0.0``): the QR's address opens on a phone
    that has no cookie, and the same address without the token is refused."""
    from cgvr.studio.pages.chromakey import PAGE

    app = create_app(pages=[PAGE], token="s3cret/+tok", allowed_hosts=["*"])
    with TestClient(app) as kiosk, TestClient(app) as phone:
        q = "artwork=henry-viii&height=170&session=tok"
        r = kiosk.post(f"/api/chromakey/frame?{q}&token=s3cret%2F%2Btok", content=frame_jpeg)
        assert r.status_code == 200  # the kiosk keeps the token as a cookie from here on
        snap = kiosk.post("/api/chromakey/snapshot", json={"session": "tok"}).json()
        assert snap["url"].endswith(f"{snap['path']}?token=s3cret%2F%2Btok")
        assert phone.get(snap["path"]).status_code == 401  # no token, no cookie: refused
        got = phone.get(snap["url"])
        assert got.status_code == 200 and decode_image(got.content).shape == (600, 341, 3)
        # the browser-composited (WebGL2) snapshot too
        shot = kiosk.post("/api/chromakey/snapshot-image", content=frame_jpeg).json()
        assert "?token=s3cret%2F%2Btok" in shot["url"]
    # loopback studio (no token): a plain address
    with TestClient(create_app(pages=[PAGE])) as c:
        c.post(f"/api/chromakey/frame?{q}", content=frame_jpeg)
        snap = c.post("/api/chromakey/snapshot", json={"session": "tok"}).json()
        assert "token" not in snap["url"] and snap["url"].endswith(snap["path"])
