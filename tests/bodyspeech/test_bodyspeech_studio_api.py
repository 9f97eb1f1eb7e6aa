"""The "BodySpeech" page's API: profiles, graph and generation jobs, concurrency, bad input."""

from __future__ import annotations

import io
import json
import zipfile
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
from fastapi.testclient import TestClient

from cgvr.core.exchange.gltf import read_glb
from cgvr.studio import create_app, discover_pages


@pytest.fixture(scope="module")
def client(tmp_path_factory) -> Iterator[TestClient]:  # type: ignore[no-untyped-def]
    mp = pytest.MonkeyPatch()
    mp.setenv("CGVR_BODYSPEECH_PROFILES", str(tmp_path_factory.mktemp("profiles")))
    app = create_app(pages=discover_pages(), workers=2)
    with TestClient(app, base_url="http://127.0.0.1") as c:
        yield c
    mp.undo()


def _wav_bytes(x: np.ndarray, rate: int) -> bytes:
    buf = io.BytesIO()
    sf.write(buf, x, rate, format="WAV")
    return buf.getvalue()


def test_bad_uploads_and_requests_get_4xx_with_a_message(client: TestClient) -> None:
    r = client.post("/api/bodyspeech/audio", files={"file": ("x.wav", b"hello there", "audio/wav")})
    assert r.status_code == 415 and "WAV" in r.json()["error"]
    r = client.post(
        "/api/bodyspeech/audio", files={"file": ("e.wav", _wav_bytes(np.zeros(0), 16000))}
    )
    assert r.status_code == 400 and "empty" in r.json()["error"]
    r = client.post(
        "/api/bodyspeech/bvh", files={"file": ("a.bvh", b"HIERARCHY\nROOT x {", "text/plain")}
    )
    assert r.status_code == 400 and "error" in r.json()
    r = client.post(
        "/api/bodyspeech/bvh", files={"file": ("a.bvh", _wav_bytes(np.zeros(10), 8000))}
    )
    assert r.status_code == 415
    r = client.post("/api/bodyspeech/generate", json={})
    assert r.status_code == 400 and "sample" in r.json()["error"]
    r = client.post("/api/bodyspeech/generate", json={"sample": True, "gesture_emphasis": 3})
    assert r.status_code == 422
    r = client.post("/api/bodyspeech/generate", json={"sample": True, "profile": "nope"})
    assert r.status_code == 404 and "nope" in r.json()["error"]
    r = client.post("/api/bodyspeech/generate", json={"upload": "gone"})
    assert r.status_code == 404
    r = client.post("/api/bodyspeech/profiles", json={"name": "has space"})
    assert r.status_code == 400 and "no spaces" in r.json()["error"]
    r = client.post("/api/bodyspeech/profiles", json={"name": "default"})
    assert r.status_code == 400
    bad = json.loads(json.dumps(client.get("/api/bodyspeech/setup").json()["visemes"]))
    bad["visemes"]["r"]["neutral"]["jawOpen"] = 7
    r = client.post("/api/bodyspeech/profiles", json={"name": "bad", "visemes": bad})
    assert r.status_code == 400 and "[0, 1]" in r.json()["error"]
    r = client.post("/api/bodyspeech/mouth.png", json={"weights": {"noSuchMorph": 0.5}})
    assert r.status_code == 400
    r = client.post("/api/bodyspeech/graph", json={})
    assert r.status_code == 400 and "database" in r.json()["error"]
    r = client.post(
        "/api/bodyspeech/profiles/import", files={"file": ("p.bsprofile", b"PK\x03\x04junk")}
    )
    assert r.status_code == 400 and "profile" in r.json()["error"]


def test_huge_upload_is_refused_with_413(tmp_path: Path) -> None:
    app = create_app(pages=discover_pages(), max_upload_bytes=64 * 1024)
    with TestClient(app, base_url="http://127.0.0.1") as c:
        big = _wav_bytes(np.zeros(200_000, np.float32), 16000)
        r = c.post("/api/bodyspeech/audio", files={"file": ("big.wav", big)})
        assert r.status_code == 413 and "limit" in r.json()["error"]


def test_profiles_save_list_load_import(client: TestClient) -> None:
    setup = client.get("/api/bodyspeech/setup").json()
    assert "Head" in setup["joints"] and len(setup["categories"]) == 15
    vis = setup["visemes"]
    vis["visemes"]["ae_ax_ah_aa"]["high"]["jawOpen"] = 1.0
    r = client.post("/api/bodyspeech/profiles", json={"name": "wide", "visemes": vis})
    assert r.status_code == 200, r.text
    assert r.json()["revision"] == 1
    r2 = client.post("/api/bodyspeech/profiles", json={"name": "wide", "visemes": vis})
    assert r2.json()["revision"] == 2  # last save wins, counted
    names = [p["name"] for p in client.get("/api/bodyspeech/profiles").json()["profiles"]]
    assert names[0] == "default" and "wide" in names
    got = client.get("/api/bodyspeech/profiles/wide").json()
    assert got["visemes"]["visemes"]["ae_ax_ah_aa"]["high"]["jawOpen"] == 1.0
    f = client.get("/api/bodyspeech/profiles/wide/file")
    assert f.status_code == 200 and zipfile.is_zipfile(io.BytesIO(f.content))
    old = json.dumps(vis).encode()  # an older form: a bare viseme profile, migrated on import
    r = client.post("/api/bodyspeech/profiles/import", files={"file": ("legacy.json", old)})
    assert r.status_code == 200 and r.json()["name"] == "legacy" and r.json()["migration"]
    png = client.post("/api/bodyspeech/mouth.png", json={"weights": {"jawOpen": 0.8}})
    assert png.status_code == 200 and png.content[:4] == b"\x89PNG"
    closed = client.post("/api/bodyspeech/mouth.png", json={"weights": {}}).content
    assert closed != png.content  # the preview shows the weights


def _generate(client: TestClient, wait_job, **body) -> dict:  # type: ignore[no-untyped-def]
    r = client.post("/api/bodyspeech/generate", json={"sample": True, **body})
    assert r.status_code == 200, r.text
    job = wait_job(client, r.json()["job"], timeout=180)
    assert job["status"] == "done", job.get("error")
    return job


def test_generation_outputs_and_server_pose(client: TestClient, wait_job) -> None:  # type: ignore[no-untyped-def]
    job = _generate(client, wait_job, face_emphasis=0.3)
    names = {o["name"] for o in job["outputs"]}
    assert {"bodyspeech.glb", "bodyspeech.wav", "bodyspeech.bvh", "bodyspeech-face.csv",
            "bodyspeech-timeline.json", "bodyspeech-timeline.png"} == names  # fmt: skip
    res = job["result"]
    assert res["accents"] and res["params"]["face_emphasis"] == 0.3
    glb = next(o for o in job["outputs"] if o["name"] == "bodyspeech.glb")
    data = client.get(glb["url"]).content
    path = Path(client.app.state.jobs.root) / "check.glb"
    path.write_bytes(data)
    doc = read_glb(path)
    pose = client.get("/api/bodyspeech/pose", params={"job": job["id"], "t": 2.0}).json()
    assert pose["joints"][0] == "Hips" and len(pose["matrices"]) == len(pose["joints"])
    # the server's pose at t is what the glb's keyframes give at t (glTF sampling by hand)
    anim = doc.animations[0]
    head = pose["joints"].index("Head")
    ch = next(c for c in anim.channels if c.node == head and c.path == "rotation")
    k = np.searchsorted(ch.times, 2.0) - 1
    u = (2.0 - ch.times[k]) / (ch.times[k + 1] - ch.times[k])
    from scipy.spatial.transform import Rotation, Slerp

    local = Slerp([0, 1], Rotation.from_quat(ch.values[[k, k + 1]]))([u])
    m = np.array(pose["matrices"][head]).reshape(4, 4).T
    parent = np.array(pose["matrices"][pose["joints"].index("Neck1")]).reshape(4, 4).T
    got_local = Rotation.from_matrix(parent[:3, :3].T @ m[:3, :3])
    assert (got_local.inv() * local).magnitude()[0] < 1e-3
    gens = client.get("/api/bodyspeech/generations").json()["generations"]
    assert gens[0]["job"] == job["id"]
    assert client.get("/api/bodyspeech/pose", params={"job": "nope", "t": 0}).status_code == 404


def test_concurrent_generations_equal_the_one_alone(client: TestClient, wait_job) -> None:  # type: ignore[no-untyped-def]
    """10 simultaneous requests (HTTP level) each give exactly the result of one made alone."""
    body = {"sample": True, "gesture_emphasis": 0.2, "face_emphasis": 0.1, "seed": 5}
    alone = _generate(client, wait_job, **body)
    want = client.get(
        next(o["url"] for o in alone["outputs"] if o["name"] == "bodyspeech.glb")
    ).content

    def one(_: int) -> bytes:
        job = _generate(client, wait_job, **body)
        return client.get(
            next(o["url"] for o in job["outputs"] if o["name"] == "bodyspeech.glb")
        ).content

    with ThreadPoolExecutor(10) as pool:
        got = list(pool.map(one, range(10)))
    assert all(g == want for g in got)


def test_annotation_uploads_take_the_documented_json_and_csv(
    client: TestClient, tmp_path: Path
) -> None:
    from cgvr.gesture import default_databases
    from cgvr.gesture.annotate import write_annotation

    db = default_databases()[0]
    for suffix in (".json", ".csv"):
        path = write_annotation(
            tmp_path / f"db.gestures{suffix}", db.phrases, db.motion.num_frames, db.motion.fps
        )
        r = client.post(
            "/api/bodyspeech/annotation", files={"file": (path.name, path.read_bytes())}
        )
        assert r.status_code == 200, r.text
    bad = b"gesture_id,phase,start,end,apex\nbeat,stroke,ten,20,15\n"
    r = client.post("/api/bodyspeech/annotation", files={"file": ("db.gestures.csv", bad)})
    assert r.status_code == 400 and "line" in r.json()["error"]
    r = client.post("/api/bodyspeech/annotation", files={"file": ("x.csv", b"\x00\x01\x02binary")})
    assert r.status_code == 415 and "CSV" in r.json()["error"]
