"""An uploaded mesh in the AR page's live view: drawn by WebGL2 where the pose puts it, and by
the 2-D fallback when the browser has no WebGL2 (chromium with its 3-D APIs off)."""

from __future__ import annotations

import base64
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from cgvr.ar.render import make_object
from cgvr.core.exchange.ply import write_ply
from cgvr.core.mesh import Mesh
from cgvr_testing import open_tab

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def pyramid(tmp_path_factory) -> Path:
    """A red square pyramid (Y up, as glTF/OBJ files are): 5 vertices, 6 triangles."""
    p = tmp_path_factory.mktemp("mesh") / "pyramid.ply"
    V = np.array([[-1, 0, -1], [1, 0, -1], [1, 0, 1], [-1, 0, 1], [0, 1.6, 0]], float)
    T = np.array([[0, 1, 2], [0, 2, 3], [0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]])
    write_ply(p, Mesh("pyramid", V, T, colors=np.tile([0.9, 0.05, 0.05], (5, 1))))
    return p


def _live_with_mesh(browser, url: str, mesh: Path) -> tuple[object, list[str]]:
    page, errors = open_tab(browser, url + "/ar/", timeout_ms=90_000)
    page.locator("#ar-sample").click()
    page.wait_for_selector("#ar-video-facts:has-text('48 at')")
    page.select_option("#ar-object", "upload")
    page.set_input_files("#ar-object-file", str(mesh))
    page.locator("#ar-object-form button[type=submit]").click()
    page.wait_for_selector("#ar-object-form[data-triangles='6']", state="attached")
    page.locator("#ar-play-live").click()
    status = page.locator("#ar-live-status")
    for _ in range(900):  # the page's CSP forbids wait_for_function's eval: poll the attribute
        if int(status.get_attribute("data-tracked") or 0) >= 3:
            break
        if page.is_visible("#ar-live-error"):
            pytest.fail(page.inner_text("#ar-live-error"))
        page.wait_for_timeout(100)
    assert int(status.get_attribute("data-tracked") or 0) >= 3, status.inner_text()
    page.locator("#ar-stop").click()
    page.wait_for_selector("#ar-live-status:has-text('stopped')")
    return page, errors


def _canvas_rgba(page, canvas_id: str) -> np.ndarray:
    url = page.evaluate(f"document.getElementById('{canvas_id}').toDataURL('image/png')")
    png = base64.b64decode(url.split(",", 1)[1])
    img = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_UNCHANGED)
    return img if img.shape[2] == 4 else cv2.cvtColor(img, cv2.COLOR_BGR2BGRA)


def _projected_hull(mesh: Path, pose: dict) -> np.ndarray:
    """The mesh as the server fits it (the video job's own fit), projected by OpenCV."""
    obj = make_object(str(mesh), size=pose["size"])
    K = np.array(pose["K"], float)
    proj, _ = cv2.projectPoints(
        obj.positions, np.array(pose["rvec"]), np.array(pose["tvec"]), K, None
    )
    return cv2.convexHull(proj.reshape(-1, 2).astype(np.float32)).reshape(-1, 2)


def test_live_view_draws_the_uploaded_mesh_with_webgl2(launch_chromium, studio_url, pyramid):
    browser = launch_chromium()
    page, errors = _live_with_mesh(browser, studio_url, pyramid)
    gl = page.locator("#ar-live-gl")
    assert gl.get_attribute("data-renderer") == "webgl2"
    pose = json.loads(gl.get_attribute("data-pose"))
    assert pose["kind"] == "mesh" and pose["triangles"] == 6  # the pyramid, not the cube
    rgba = _canvas_rgba(page, "ar-live-gl")
    hull = _projected_hull(pyramid, pose)
    alpha = rgba[:, :, 3]
    c = hull.mean(axis=0)
    assert alpha[int(c[1]), int(c[0])] > 200
    b, g, r = rgba[int(c[1]), int(c[0]), :3].astype(int)
    assert r > 80 and g < 60 and b < 60, (r, g, b)  # the mesh's own (red) colour, lit
    ys, xs = np.nonzero(alpha > 0)
    d = [
        cv2.pointPolygonTest(hull, (float(x), float(y)), True) for x, y in zip(xs, ys, strict=True)
    ]
    assert len(xs) > 50 and min(d) > -2.5, f"mesh pixels {-min(d):.1f} px outside its projection"
    assert errors == [], errors


def test_live_view_without_webgl2_draws_the_mesh_in_2d(launch_chromium, studio_url, pyramid):
    browser = launch_chromium(["--disable-webgl", "--disable-3d-apis"])
    page, errors = _live_with_mesh(browser, studio_url, pyramid)
    assert page.locator("#ar-live-gl").get_attribute("data-renderer") == "2d"
    pose = json.loads(page.locator("#ar-live-canvas").get_attribute("data-pose"))
    assert pose["kind"] == "mesh"
    rgba = _canvas_rgba(page, "ar-live-canvas")
    hull = _projected_hull(pyramid, pose)
    c = hull.mean(axis=0)
    b, g, r = rgba[int(c[1]), int(c[0]), :3].astype(int)
    assert r > 80 and g < 60 and b < 60, (r, g, b)
    # the pyramid is convex: its projected hull is its silhouette, red all over inside (the
    # cube the page drew before would be yellow, green, blue… there)
    for v in hull:
        x, y = c + 0.6 * (v - c)
        b, g, r = rgba[int(y), int(x), :3].astype(int)
        assert r > 80 and g < 60 and b < 60, ((x, y), (r, g, b))
    # the WebGL warning is logged, not an error
    assert [e for e in errors if "webgl" not in e.lower()] == [], errors
