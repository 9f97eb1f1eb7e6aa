"""The kiosk in Debian's chromium: fake webcam → studio → composite on the monitor; the
sample visitor; a denied camera; snapshot QR; file mode; bad input shown on the page."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from cgvr.chromakey import synth
from cgvr.chromakey.media import write_image

pytestmark = pytest.mark.browser

#: A bound on a wait that makes no progress, so a hang fails with the page's state in the
#: message before pytest-timeout cuts it short. Not a timing assertion: a loaded machine may
#: take most of it for the first start, which compiles the keyer's kernels.
HANG = 240.0


def _wait_frames(page: object, n: int) -> None:
    """Wait until the monitor has shown ``n`` composites (polled: no eval, the page's CSP
    forbids it). What fails is the page itself saying something went wrong — an error shown,
    or the live view stopped — not a count in a fixed time: a websocket that closes under
    load is reopened by the page (frames go over HTTP meanwhile), and the wait goes on."""
    deadline = time.monotonic() + HANG
    while int(page.get_attribute("#ck-monitor", "data-frames") or 0) < n:
        if page.is_visible("#kit-error"):
            pytest.fail(f"the page shows an error: {page.inner_text('#kit-error')}")
        if page.get_attribute("#ck-monitor", "data-state") == "stopped":
            pytest.fail(f"the live view stopped: {page.inner_text('#ck-status')}")
        if time.monotonic() > deadline:
            pytest.fail(f"no {n} composites and no error: {page.inner_text('#ck-status')}")
        page.wait_for_timeout(100)


def _tab(browser: object, url: str) -> tuple[object, list[str]]:
    context = browser.new_context(viewport={"width": 1200, "height": 900})
    page = context.new_page()
    page.set_default_timeout(20_000)
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(f"uncaught: {e}"))
    page.goto(url + "/chromakey/", wait_until="networkidle")
    return page, errors


def test_live_kiosk_with_a_fake_webcam(fake_camera, studio_url: str) -> None:
    browser = fake_camera()
    try:
        page, errors = _tab(browser, studio_url)
        page.wait_for_selector("#ck-artwork option", state="attached")
        page.fill("#ck-height", "174")
        page.click("#ck-decide")
        assert "190 : 174 = 1 : 0.916" in page.inner_text("#ck-ratio")
        page.click("#ck-camera")
        # frames go to the studio and composites come back, repeatedly (a clean checkout
        # compiles the keyer's kernels first: the page starts that on load)
        _wait_frames(page, 3)
        assert page.get_attribute("#ck-monitor", "data-state") in ("live", "reconnecting")
        assert page.is_visible("#ck-output") and page.is_hidden("#ck-painting")
        assert "Transport" in page.inner_text("#ck-facts")
        size = page.evaluate(
            "[document.getElementById('ck-output').naturalWidth,"
            " document.getElementById('ck-output').naturalHeight]"
        )
        assert size == [341, 600]
        page.click("#ck-stop")
        assert page.get_attribute("#ck-monitor", "data-state") == "stopped"
        assert errors == [], errors
    finally:
        browser.close()


def test_denied_camera_says_so(fake_camera, studio_url: str) -> None:
    browser = fake_camera(granted=False)
    try:
        page, errors = _tab(browser, studio_url)
        page.wait_for_selector("#ck-artwork option", state="attached")
        page.click("#ck-camera")
        page.wait_for_selector("#kit-error:not([hidden])")
        assert "denied access to the camera" in page.inner_text("#kit-error")
        assert page.get_attribute("#ck-monitor", "data-camera") == "denied"
        assert [e for e in errors if "camera" not in e.lower()] == []
    finally:
        browser.close()


def test_sample_snapshot_qr_file_mode_and_bad_input(
    launch_chromium, studio_url: str, tmp_path: Path
) -> None:
    browser = launch_chromium()
    try:
        page, errors = _tab(browser, studio_url)
        page.wait_for_selector("#ck-artwork option", state="attached")
        # a height out of human range: asked again, nothing starts
        page.fill("#ck-height", "320")
        page.click("#ck-decide")
        assert "enter your height again" in page.inner_text("#kit-error")
        page.fill("#ck-height", "180")
        page.click("#ck-decide")
        page.select_option("#ck-artwork", "great-wave")
        # the live websocket goes through Playwright, which can close it as a loaded studio
        # does when its keep-alive ping times out (code 1011)
        sockets: list[object] = []

        def through(ws: object) -> None:
            ws.connect_to_server()
            sockets.append(ws)

        page.route_web_socket("**/api/chromakey/ws", through)
        page.click("#ck-sample")
        _wait_frames(page, 2)
        assert "180 cm" in page.inner_text("#ck-facts")
        assert len(sockets) == 1 and page.get_attribute("#ck-monitor", "data-reconnects") == "0"
        sockets[0].close(code=1011, reason="keepalive ping timeout")
        # the page reopens the socket and the composites go on; nothing is shown as an error
        deadline = time.monotonic() + HANG
        while page.get_attribute("#ck-monitor", "data-reconnects") == "0":
            assert not page.is_visible("#kit-error"), page.inner_text("#kit-error")
            assert time.monotonic() < deadline, page.inner_text("#ck-status")
            page.wait_for_timeout(100)
        seen = int(page.get_attribute("#ck-monitor", "data-frames") or 0)
        _wait_frames(page, seen + 2)
        assert len(sockets) == 2 and "reopened 1×" in page.inner_text("#ck-facts")
        page.click("#ck-snapshot")
        page.wait_for_selector("#ck-snap:not([hidden]) #ck-qr img")
        url = page.get_attribute("#ck-qr", "data-url")
        assert url and "/api/chromakey/snapshots/" in url
        page.click("#ck-stop")
        # file mode: the generated sample as a photo
        frames, _ = synth.green_screen_sample(480, 270)
        write_image(tmp_path / "visitor.png", frames[0])
        page.set_input_files("#ck-file", str(tmp_path / "visitor.png"))
        page.click("#ck-file-form button[type=submit]")
        page.wait_for_selector("#ck-file-preview:not([hidden])", timeout=60_000)
        assert page.locator("#ck-file-jobs a.kit-button").count() == 1
        # a file that is not an image or video: the studio's 415 message on the page
        (tmp_path / "notes.png").write_text("hello, not a picture")
        page.set_input_files("#ck-file", str(tmp_path / "notes.png"))
        page.click("#ck-file-form button[type=submit]")
        shown = page.locator(".kit-error:not([hidden])", has_text="judging by its content")
        shown.first.wait_for()
        expected_415 = [e for e in errors if "415" in e]
        assert [e for e in errors if e not in expected_415] == [], errors
    finally:
        browser.close()


def test_in_browser_webgl2_keying(launch_chromium, studio_url: str) -> None:
    browser = launch_chromium()
    try:
        page, errors = _tab(browser, studio_url)
        page.wait_for_selector("#ck-artwork option", state="attached")
        page.select_option("#ck-mode", "browser")
        page.fill("#ck-height", "174")
        page.click("#ck-decide")
        page.click("#ck-sample")
        _wait_frames(page, 5)
        assert page.is_visible("#ck-gl") and "WebGL2" in page.inner_text("#ck-facts")
        assert "174 cm → 447 px" in page.inner_text("#ck-facts")
        # the visitor's red shirt is drawn into the painting beside Henry
        red = page.evaluate(
            """() => {
              const isRed = (p, i) => p[i] > 170 && p[i + 1] < 90 && p[i + 2] < 100;
              const c = document.getElementById('ck-gl');
              const g = c.getContext('webgl2');
              const px = new Uint8Array(c.width * c.height * 4);
              g.readPixels(0, 0, c.width, c.height, g.RGBA, g.UNSIGNED_BYTE, px);
              let n = 0;
              for (let i = 0; i < px.length; i += 4) if (isRed(px, i)) n++;
              const img = document.getElementById('ck-painting');
              const k = document.createElement('canvas');
              k.width = c.width; k.height = c.height;
              const ctx = k.getContext('2d');
              ctx.drawImage(img, 0, 0, c.width, c.height);
              const q = ctx.getImageData(0, 0, c.width, c.height).data;
              let m = 0;
              for (let i = 0; i < q.length; i += 4) if (isRed(q, i)) m++;
              return [c.width, c.height, n, m];
            }"""
        )
        assert red[:2] == [341, 600] and red[2] > red[3] + 2000, red
        page.click("#ck-snapshot")
        page.wait_for_selector("#ck-snap:not([hidden]) #ck-qr img")
        assert "/api/chromakey/snapshots/" in (page.get_attribute("#ck-qr", "data-url") or "")
        assert errors == [], errors
    finally:
        browser.close()


# A sheet lit from the right only (40 % → 100 % brightness left to right) with a grey visitor:
# keyed against one global colour the thresholds must swallow the sheet's whole brightness
# range, and the grey visitor (close to the sheet in chroma) comes out nearly transparent;
# against the clean plate estimated in the browser the sheet goes and the visitor stays.
_PLATE_JS = """async (cleanPlate) => {
  const { analyse, GLKeyer } = await import('/static/chromakey/gl-keyer.js');
  const w = 320, h = 180;
  const src = document.createElement('canvas');
  src.width = w; src.height = h;
  const sctx = src.getContext('2d');
  const img = sctx.createImageData(w, h);
  const px = img.data;
  for (let y = 0; y < h; y++) for (let x = 0; x < w; x++) {
    const l = 0.4 + 0.6 * x / w, i = 4 * (y * w + x);
    const inside = x >= 140 && x < 180 && y >= 30 && y < 160;
    px[i] = inside ? 90 : 48 * l; px[i + 1] = inside ? 90 : 178 * l;
    px[i + 2] = inside ? 90 : 72 * l; px[i + 3] = 255;
  }
  sctx.putImageData(img, 0, 0);
  const info = analyse(px, w, h, null, { cleanPlate });
  const painting = document.createElement('canvas');
  painting.width = 200; painting.height = 200;
  const pctx = painting.getContext('2d');
  pctx.fillStyle = 'rgb(0, 0, 255)';
  pctx.fillRect(0, 0, 200, 200);
  const out = document.createElement('canvas');
  const k = new GLKeyer(out, { cleanPlate });
  k.setPainting(painting, 200, 200);
  const res = k.draw(src, w, h, { heightCm: 100, reference: { size_cm: 100, pixels: 150 },
                                  anchor: [100, 190] });
  const gl = out.getContext('webgl2');
  const buf = new Uint8Array(200 * 200 * 4);
  gl.readPixels(0, 0, 200, 200, gl.RGBA, gl.UNSIGNED_BYTE, buf);
  let grey = 0, green = 0;
  for (let i = 0; i < buf.length; i += 4) {
    const [r, g, b] = [buf[i], buf[i + 1], buf[i + 2]];
    if (Math.abs(r - 90) < 12 && Math.abs(g - 90) < 12 && Math.abs(b - 90) < 12) grey++;
    if (g > r + 25 && g > b - 60 && g > 40) green++;
  }
  return { tLo: info.tLo, tHi: info.tHi, visitor: info.visitor, plate: res.plate,
           placed: res.placed, grey, green };
}"""


def test_webgl2_keying_uses_the_clean_plate(launch_chromium, studio_url: str) -> None:
    browser = launch_chromium()
    try:
        page, errors = _tab(browser, studio_url)
        with_plate = page.evaluate(_PLATE_JS, True)
        global_key = page.evaluate(_PLATE_JS, False)
        assert with_plate["plate"] is True and global_key["plate"] is False, global_key
        # the plate keeps the thresholds at the sheet's noise and finds the visitor's box
        # (columns 140–179 of 320, rows 30–159); the global key's thresholds span the sheet's
        # brightness range, and the grey visitor falls below them
        v = with_plate["visitor"]
        assert (v["left"], v["right"], v["top"], v["bottom"]) == (140, 179, 30, 159), with_plate
        assert with_plate["tHi"] < 30 < global_key["tLo"], (with_plate, global_key)
        # 150 px tall × 40/130 of that wide: ≈ 6900 opaque grey pixels in the painting
        placed = with_plate["placed"]
        assert placed["height_px"] == 150
        assert with_plate["grey"] > 5500, with_plate
        assert global_key["grey"] < 0.2 * with_plate["grey"], global_key
        # and no sheet shows in the painting
        assert with_plate["green"] < 50, with_plate
        assert errors == [], errors
    finally:
        browser.close()
