"""The Plasma page's API: live websocket frames and stats, the video job, bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
from fastapi.testclient import TestClient

from cgvr.studio.app import create_app


@pytest.fixture(scope="module")
def client():
    with TestClient(create_app()) as c:
        yield c


def test_live_frames_and_stats(client: TestClient) -> None:
    with client.websocket_connect("/api/plasma/live?n=500&seed=2") as ws:
        assert json.loads(ws.receive_text()) in [
            {"ready": True, "n": 500, "device": d} for d in ("cpu", "cuda")
        ]
        steps = []
        for _ in range(3):
            ws.send_text("frame")
            buf = ws.receive_bytes()
            a = np.frombuffer(buf, np.float32)
            assert a.size == 8 + 5 * 500
            assert int(a[0]) == 500
            steps.append(a[1])
            pos = a[8 : 8 + 1500].reshape(-1, 3)
            assert np.linalg.norm(pos, axis=1).max() <= 1.0 + 1e-6
            q = a[8 + 1500 : 8 + 2000]
            assert set(np.unique(q)) == {-1.0, 1.0}
            assert (a[8 + 2000 :] >= 0).all()
        assert steps == sorted(steps)
        ws.send_text("stats")
        stats = json.loads(ws.receive_text())["stats"]
        assert sum(stats["histogram"]["counts"]) == 500
        assert stats["histogram"]["kT"] > 0
        assert len(stats["histogram"]["fit"]) == len(stats["histogram"]["counts"])


@pytest.mark.parametrize("query", ["n=0", "n=10000000", "n=abc", "n=10&dt=-1"])
def test_live_bad_parameters(client: TestClient, query: str) -> None:
    with client.websocket_connect(f"/api/plasma/live?{query}") as ws:
        msg = json.loads(ws.receive_text())
        assert msg.get("error")


def test_video_job(client: TestClient) -> None:
    r = client.post(
        "/api/plasma/video",
        json={"n": 300, "steps": 8, "every": 4, "width": 64, "height": 48, "method": "energy"},
    )
    assert r.status_code == 200, r.text
    job_id = r.json()["job"]
    import time

    for _ in range(600):
        job = client.get(f"/api/jobs/{job_id}").json()
        if job["status"] in ("done", "failed", "cancelled"):
            break
        time.sleep(0.1)
    assert job["status"] == "done", job
    names = [o["name"] for o in job["outputs"]]
    assert "plasma.mp4" in names


@pytest.mark.parametrize(
    "body", [{"n": 0}, {"method": "glow"}, {"width": 1}, {"steps": -3}, {"n": "many"}]
)
def test_video_bad_input_is_4xx(client: TestClient, body: dict) -> None:
    r = client.post("/api/plasma/video", json=body)
    assert 400 <= r.status_code < 500
    assert r.json().get("detail") or r.json().get("error")
