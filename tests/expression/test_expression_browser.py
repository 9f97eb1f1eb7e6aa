"""The "Expression" page in Debian's chromium: a sample face, the webcam (Chromium's fake camera
playing a rendered face), adapt to me, a bad upload shown on the page."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from cgvr.expression import sample_dir
from cgvr_testing import open_tab

pytestmark = pytest.mark.browser


def _y4m(path: Path, pictures: list[Path], repeat: int = 5) -> None:
    """A Y4M (4:2:0) clip for Chromium's fake camera: each picture held for `repeat` frames."""
    first = Image.open(pictures[0])
    w, h = first.size
    out = [f"YUV4MPEG2 W{w} H{h} F10:1 Ip A1:1 C420jpeg\n".encode()]
    for p in pictures:
        ycc = np.asarray(Image.open(p).convert("RGB").convert("YCbCr"))
        y = ycc[:, :, 0].tobytes()
        u = ycc[::2, ::2, 1].tobytes()
        v = ycc[::2, ::2, 2].tobytes()
        out += [b"FRAME\n" + y + u + v] * repeat
    path.write_bytes(b"".join(out))


def _wait_attr(page: object, selector: str, attr: str, pred, timeout: float = 60.0) -> str:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        v = page.get_attribute(selector, attr)
        if v is not None and pred(v):
            return v
        if page.is_visible("#ex-error"):
            pytest.fail(f"the page shows an error: {page.inner_text('#ex-error')}")
        page.wait_for_timeout(100)
    pytest.fail(f"{selector}[{attr}] never became what was expected")


def test_sample_webcam_adapt_and_bad_upload(
    launch_chromium, studio_url: str, tmp_path: Path
) -> None:
    faces = sorted(sample_dir().glob("id01001_*_0.jpg"))
    clip = tmp_path / "face.y4m"
    _y4m(clip, faces)
    browser = launch_chromium(
        [
            "--use-fake-device-for-media-stream",
            "--use-fake-ui-for-media-stream",
            f"--use-file-for-fake-video-capture={clip}",
        ]
    )
    try:
        page, errors = open_tab(browser, studio_url + "/expression/", height=1000)
        # the first sample is classified at once: points drawn, seven bars, a label
        _wait_attr(page, "#ex-canvas", "data-frames", lambda v: int(v) >= 1)
        assert page.locator("#ex-bars .ex-bar").count() == 7
        assert page.locator("#ex-bars .ex-win").count() == 1
        label = page.get_attribute("#ex-canvas", "data-label")
        assert label in {"anger", "disgust", "fear", "happiness", "neutral", "sadness", "surprise"}
        assert page.locator("#ex-recipes dt").count() == 7
        # the points are drawn in green over the picture
        green = page.evaluate("""() => {
            const c = document.getElementById('ex-canvas');
            const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
            let n = 0;
            for (let i = 0; i < d.length; i += 4) {
              if (d[i + 1] > 200 && d[i] < 60 && d[i + 2] < 160) n++;
            }
            return n; }""")
        assert green > 68
        # webcam: frames go to the studio and come back with a face
        page.click("#ex-camera")
        n0 = int(page.get_attribute("#ex-canvas", "data-frames"))
        _wait_attr(page, "#ex-canvas", "data-frames", lambda v: int(v) >= n0 + 4)
        _wait_attr(page, "#ex-canvas", "data-label", lambda v: v != "")
        # adapt to me: two labelled frames, then adapt
        page.select_option("#ex-adapt-label", "neutral")
        page.click("#ex-capture")
        _wait_attr(page, "#ex-captures", "data-total", lambda v: v == "1")
        page.click("#ex-capture")
        _wait_attr(page, "#ex-captures", "data-total", lambda v: v == "2")
        page.click("#ex-apply")
        _wait_attr(page, "#ex-captures", "data-adapted", lambda v: v == "1")
        assert page.is_visible("#ex-profile")
        page.click("#ex-camera")  # stop
        # a file that is not a picture: the studio's message on the page
        (tmp_path / "notes.png").write_text("hello, not a picture")
        page.set_input_files("#ex-upload input[type=file]", str(tmp_path / "notes.png"))
        page.click("#ex-upload button[type=submit]")
        page.locator("#ex-error:not([hidden])").wait_for()
        assert page.inner_text("#ex-error").strip()
        expected = [e for e in errors if "415" in e or "400" in e]
        assert [e for e in errors if e not in expected] == [], errors
    finally:
        browser.close()
