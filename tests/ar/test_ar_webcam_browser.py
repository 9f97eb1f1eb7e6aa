"""The AR page's webcam path in Debian's chromium: Chromium's fake camera plays a generated
clip of the sample poster (Y4M), getUserMedia → websocket → tracking → WebGL2 object; and a
denied camera says so."""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import numpy as np
import pytest
from ar_glcheck import check_webgl_object

from cgvr.ar.synth import poster, synthetic_sequence
from cgvr_testing import open_tab

pytestmark = pytest.mark.browser


def write_y4m(path: Path, frames: list[np.ndarray], fps: int = 30) -> None:
    """A YUV4MPEG2 (4:2:0) file, the format Chromium's fake camera plays from a file."""
    h, w = frames[0].shape[:2]
    with path.open("wb") as f:
        f.write(f"YUV4MPEG2 W{w} H{h} F{fps}:1 Ip A1:1 C420jpeg\n".encode())
        for fr in frames:
            f.write(b"FRAME\n")
            f.write(cv2.cvtColor(fr, cv2.COLOR_BGR2YUV_I420).tobytes())


def _tab(browser: object, url: str) -> tuple[object, list[str]]:
    return open_tab(browser, url + "/ar/")


def _upload_reference(page: object) -> None:
    _, png = cv2.imencode(".png", poster())
    page.set_input_files(
        "#ar-ref-file",
        files=[{"name": "poster.png", "mimeType": "image/png", "buffer": png.tobytes()}],
    )
    page.locator("#ar-ref-form button[type=submit]").click()
    page.wait_for_selector("#ar-ref-facts[data-features]", state="attached")


def test_webcam_tracks_the_plane_and_draws_the_object(
    fake_camera, studio_url: str, tmp_path: Path
) -> None:
    clip = [f.image for f in synthetic_sequence(poster(), 60, (480, 360), max_tilt=35.0)]
    cam = tmp_path / "camera.y4m"
    write_y4m(cam, clip)
    browser = fake_camera(video=cam)
    try:
        page, errors = _tab(browser, studio_url)
        _upload_reference(page)
        page.click("#ar-webcam")
        status = page.locator("#ar-live-status")
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            if int(status.get_attribute("data-tracked") or 0) >= 5:
                break
            if page.is_visible("#ar-live-error"):
                pytest.fail(page.inner_text("#ar-live-error"))
            page.wait_for_timeout(100)
        assert int(status.get_attribute("data-tracked") or 0) >= 5, status.inner_text()
        assert "inliers" in status.inner_text() or "searching" in status.inner_text()
        assert page.is_disabled("#ar-webcam") and page.is_enabled("#ar-stop")
        page.click("#ar-stop")
        page.wait_for_selector("#ar-live-status:has-text('stopped')")
        check_webgl_object(page)
        assert errors == [], errors
    finally:
        browser.close()


def test_denied_camera_is_said_on_the_page(fake_camera, studio_url: str) -> None:
    # no fake UI: the prompt is denied
    browser = fake_camera(granted=False)
    try:
        page, errors = _tab(browser, studio_url)
        _upload_reference(page)
        page.click("#ar-webcam")
        page.wait_for_selector("#ar-live-error:not([hidden])")
        assert "cannot start the webcam" in page.inner_text("#ar-live-error")
        assert page.is_enabled("#ar-webcam")
        assert [
            e for e in errors if "camera" not in e.lower() and "permission" not in e.lower()
        ] == []
    finally:
        browser.close()
