"""Shared fixtures: the real test data in ../shared/data, and the external checkers.

Set ``CGVR_REQUIRE_TOOLS=1`` (CI does) to make tests that need chromium or the Khronos glTF
validator fail instead of skip when those are missing.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import subprocess
from collections.abc import Callable, Sequence
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _missing_tool(reason: str) -> None:
    if os.environ.get("CGVR_REQUIRE_TOOLS") == "1":
        pytest.fail(f"{reason} (CGVR_REQUIRE_TOOLS=1 makes this a failure)")
    pytest.skip(reason)


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The project's real, licensed test material (``../shared/data``), or skip saying why."""
    candidates = [os.environ.get("CGVR_SHARED_DATA"), REPO.parent / "shared" / "data"]
    for c in candidates:
        if c and Path(c, "README.md").is_file():
            return Path(c)
    pytest.skip("../shared/data is absent (a user's clone has no shared test material)")


@pytest.fixture(scope="session")
def gltf_validate() -> Callable[[Path], dict]:
    """Run the official Khronos glTF validator on a file; return its report."""
    node = shutil.which("node")
    script = REPO / "tools" / "validate_gltf.mjs"
    if node is None or not (REPO / "node_modules" / "gltf-validator").is_dir():
        _missing_tool("node and the npm package gltf-validator are needed (run: npm ci)")

    def validate(path: Path) -> dict:
        out = subprocess.run(
            [node, str(script), str(path)], capture_output=True, text=True, timeout=120
        )
        if not out.stdout:
            raise AssertionError(f"glTF validator crashed: {out.stderr}")
        return json.loads(out.stdout)[0]

    return validate


@pytest.fixture(scope="session")
def chromium_path() -> str:
    """Debian's chromium for Playwright, or skip (fail under CGVR_REQUIRE_TOOLS=1)."""
    path = os.environ.get("CGVR_CHROMIUM", "/usr/bin/chromium")
    if not Path(path).exists():
        _missing_tool(f"chromium not found at {path} (apt-get install chromium)")
    return path


# --- studio: a real server and a browser, shared by every system's studio tests ---------------
# (appended after the fixtures above, hence the late imports)

from collections.abc import Iterator  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402

CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--autoplay-policy=no-user-gesture-required",
]


@dataclass
class StudioServer:
    """A uvicorn server running ``create_app()`` in a thread; ``app`` is the FastAPI app."""

    url: str
    app: object


@pytest.fixture(scope="session")
def studio_server() -> Iterator[StudioServer]:
    """The studio on a free port of 127.0.0.1 for the whole session, shut down at the end."""
    import socket
    import threading
    import time

    import uvicorn

    from cgvr.studio.app import create_app

    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.bind(("127.0.0.1", 0))
    sock.listen(64)
    port = sock.getsockname()[1]
    app = create_app()
    server = uvicorn.Server(
        uvicorn.Config(
            app,
            log_level="warning",
            timeout_graceful_shutdown=2,
            lifespan="on",
            ws_ping_timeout=60.0,
        )
    )
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    deadline = time.monotonic() + 15
    while not server.started:
        if not thread.is_alive() or time.monotonic() > deadline:
            pytest.fail("the studio server did not start")
        time.sleep(0.02)
    yield StudioServer(f"http://127.0.0.1:{port}", app)
    server.should_exit = True
    thread.join(10)
    sock.close()


@pytest.fixture(scope="session")
def studio_url(studio_server: StudioServer) -> str:
    """Base URL of the running studio, e.g. ``http://127.0.0.1:41234`` (no trailing slash)."""
    return studio_server.url


@pytest.fixture(scope="module")
def studio_browser(chromium_path: str) -> Iterator[object]:
    """Headless Debian chromium driven by Playwright's sync API, one per test module.

    While it runs, Playwright's event loop is the main thread's running loop, so
    ``asyncio.run`` fails in the same thread: keep browser tests in modules of their own
    (the browser is closed when the module ends).
    """
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(
            executable_path=chromium_path, headless=True, args=CHROMIUM_ARGS
        )
        yield browser
        browser.close()


@pytest.fixture(scope="module")
def launch_chromium(chromium_path: str) -> Iterator[Callable[..., object]]:
    """Launch Debian's chromium headless with the suite's flags plus ``args`` (a fake camera,
    say: ``launch_chromium(["--use-fake-device-for-media-stream"])``); all closed at the end of
    the module. For tests that need their own browser flags (``studio_browser`` is shared)."""
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as pw:
        browsers: list[object] = []

        def launch(args: Sequence[str] = ()) -> object:
            browser = pw.chromium.launch(
                executable_path=chromium_path, headless=True, args=[*CHROMIUM_ARGS, *args]
            )
            browsers.append(browser)
            return browser

        yield launch
        for browser in browsers:
            with contextlib.suppress(Exception):  # a test may have closed it already
                browser.close()


@pytest.fixture(scope="module")
def fake_camera(launch_chromium: Callable[..., object]) -> Callable[..., object]:
    """Launch chromium with its fake webcam: ``fake_camera()`` grants it (a test pattern),
    ``fake_camera(video=path)`` plays a Y4M/MJPEG file as the camera, and
    ``fake_camera(granted=False)`` denies the page's camera prompt."""

    def launch(*, granted: bool = True, video: Path | None = None) -> object:
        args = ["--use-fake-device-for-media-stream"]
        if granted:
            args.append("--use-fake-ui-for-media-stream")
        if video is not None:
            args.append(f"--use-file-for-fake-video-capture={video}")
        return launch_chromium(args)

    return launch


@dataclass
class StudioTab:
    """A fresh browser page on the studio that records what went wrong in it.

    ``console_errors``: console messages of type error and uncaught page errors;
    ``failed_requests``: requests that got no answer, and answers with status >= 400.
    """

    page: object
    base_url: str
    console_errors: list[str] = field(default_factory=list)
    failed_requests: list[str] = field(default_factory=list)

    def goto(self, path: str = "/") -> object:
        return self.page.goto(self.base_url + path, wait_until="networkidle")

    def assert_clean(self) -> None:
        assert self.console_errors == [], f"console errors: {self.console_errors}"
        assert self.failed_requests == [], f"failed requests: {self.failed_requests}"


@pytest.fixture
def studio_tab(studio_browser: object, studio_url: str) -> Iterator[StudioTab]:
    """A new browser context + page on the running studio (closed afterwards)."""
    context = studio_browser.new_context(viewport={"width": 1200, "height": 900})
    page = context.new_page()
    page.set_default_timeout(15_000)
    tab = StudioTab(page, studio_url)
    page.on(
        "console",
        lambda m: tab.console_errors.append(m.text) if m.type == "error" else None,
    )
    page.on("pageerror", lambda e: tab.console_errors.append(f"uncaught: {e}"))

    def request_failed(request) -> None:  # type: ignore[no-untyped-def]
        # net::ERR_ABORTED is the browser cancelling a request itself (a navigation or a URL
        # change while, say, the favicon loads): no answer was refused, so it is not a failure.
        if "ERR_ABORTED" not in str(request.failure):
            tab.failed_requests.append(f"{request.url}: {request.failure}")

    page.on("requestfailed", request_failed)
    page.on(
        "response",
        lambda r: tab.failed_requests.append(f"{r.url}: {r.status}") if r.status >= 400 else None,
    )
    yield tab
    context.close()


@pytest.fixture(scope="session")
def wait_job() -> Callable[..., dict]:
    """Poll a studio job (``GET /api/jobs/{id}``) until it ends; return its final state.

    ``client`` is a TestClient or an httpx.Client on the studio; fails after ``timeout`` s.
    """
    import time

    def wait(client, job_id: str, timeout: float = 120.0) -> dict:  # type: ignore[no-untyped-def]
        deadline = time.monotonic() + timeout
        while True:
            job = client.get(f"/api/jobs/{job_id}").json()
            if job["status"] in {"done", "failed", "cancelled"}:
                return job
            assert time.monotonic() < deadline, f"job did not finish in {timeout} s: {job}"
            time.sleep(0.05)

    return wait
