"""The studio's "Face" page: API (upload, animation job, bad input) and the page in a browser."""

from __future__ import annotations

import io
from collections.abc import Iterator

import numpy as np
import pytest
import soundfile as sf
from fastapi.testclient import TestClient
from playwright.sync_api import expect

from cgvr.studio import create_app, discover_pages
from cgvr_testing import refuse_bad_wav


@pytest.fixture(scope="module")
def client() -> Iterator[TestClient]:
    app = create_app(pages=discover_pages(), workers=2)
    with TestClient(app, base_url="http://127.0.0.1") as c:
        yield c


def test_bad_uploads_and_requests_get_4xx_with_a_message(client: TestClient) -> None:
    r = client.post("/api/face/upload", files={"file": ("x.wav", b"hello", "audio/wav")})
    assert 400 <= r.status_code < 500 and "WAV" in r.text
    buf = io.BytesIO()
    sf.write(buf, np.zeros(0), 16000, format="WAV")
    r = client.post("/api/face/upload", files={"file": ("e.wav", buf.getvalue(), "audio/wav")})
    assert r.status_code == 400 and "empty" in r.text
    r = client.post("/api/face/animate", json={})
    assert r.status_code == 400 and "sample" in r.text
    r = client.post("/api/face/animate", json={"sample": True, "face_emphasis": 3})
    assert r.status_code == 422
    r = client.post("/api/face/animate", json={"upload": "nope"})
    assert 400 <= r.status_code < 500


def test_sample_job_writes_the_exports(client: TestClient, wait_job) -> None:
    r = client.post("/api/face/animate", json={"sample": True, "face_emphasis": 0.3})
    assert r.status_code == 200, r.text
    job = wait_job(client, r.json()["job"])
    assert job["status"] == "done", job.get("error")
    res = job["result"]
    # forced alignment; cgvr.speech falls back to recognition when it cannot align (see report)
    assert res["phones_source"].startswith(("alignment", "recognition"))
    assert res["emphatic_vowels"] >= 1 and len(res["cues"]) > 10
    names = {o["name"] for o in job["outputs"]}
    assert {"sample-face.glb", "sample.tsv", "sample-weights.csv"} <= names
    glb = next(o for o in job["outputs"] if o["name"] == "sample-face.glb")
    assert client.get(glb["url"]).content[:4] == b"glTF"
    png = client.get("/api/face/visemes.png")
    assert png.status_code == 200 and png.content[:4] == b"\x89PNG"


def test_a_mismatching_text_stops_unless_the_user_asks_for_recognition(  # type: ignore[no-untyped-def]
    client: TestClient, wait_job, shared_data
) -> None:
    wav = (shared_data / "speech" / "61-70968-0000.wav").read_bytes()
    r = client.post("/api/face/upload", files={"file": ("talk.wav", wav, "audio/wav")})
    assert r.status_code == 200, r.text
    up = r.json()["upload"]
    body = {"upload": up, "transcript": "hello", "idle": False}
    job = wait_job(client, client.post("/api/face/animate", json=body).json()["job"])
    assert job["status"] == "failed" and "does not match" in job["error"]
    r = client.post("/api/face/animate", json=body | {"fallback": True})
    job = wait_job(client, r.json()["job"])
    assert job["status"] == "done", job.get("error")
    assert job["result"]["fell_back"] is True
    assert job["result"]["phones_source"].startswith("recognition (")


@pytest.mark.browser
def test_face_page_plays_the_sample(studio_tab, tmp_path) -> None:  # type: ignore[no-untyped-def]
    studio_tab.goto("/face/")
    page = studio_tab.page
    assert page.locator("h1").inner_text() == "Face"
    refuse_bad_wav(studio_tab, "#face-file", "#face-input form", "#face-error", "/api/face/upload")

    # recognition instead of a mismatch error only when the user asks for it
    expect(page.locator("#face-fallback")).not_to_be_checked()
    page.locator("#face-sample").click()
    expect(page.locator("#face-result")).to_be_visible(timeout=90_000)
    expect(page.locator("#face-view")).to_have_attribute("data-ready", "1", timeout=30_000)
    assert page.locator("#face-downloads a").count() >= 5
    # the mouth moves with the audio clock: seek into speech and compare two renders
    page.evaluate("document.getElementById('face-player').currentTime = 0.0")
    page.wait_for_timeout(300)
    page.locator("#face-view").screenshot(path=str(tmp_path / "a.png"))
    page.evaluate("document.getElementById('face-player').currentTime = 1.0")
    page.wait_for_timeout(300)
    page.locator("#face-view").screenshot(path=str(tmp_path / "b.png"))
    assert (tmp_path / "a.png").read_bytes() != (tmp_path / "b.png").read_bytes()
    page.locator("#face-timeline").screenshot(path=str(tmp_path / "t.png"))
    assert (tmp_path / "t.png").stat().st_size > 3000
    assert page.locator("#face-sheet").evaluate("img => img.naturalWidth") > 100
    studio_tab.assert_clean()
