"""Studio page "Chroma key": the kiosk beside the painting (paper 10).

The visitor picks an artwork, enters their height and presses the decision button (§III.E);
the page films them with the webcam (getUserMedia) and sends each frame to the studio, which
keys it and composites the visitor into the painting at real size and sends the picture back
(a websocket when the server has one, else one HTTP request per frame; two frames in flight so
capture, keying and display overlap). A snapshot is kept on the studio and offered as a
download and a QR code a phone scans to take the picture home (the paper's future work).
File mode runs the same composite on an uploaded image or video as a job.

Only the public API of :mod:`cgvr.chromakey` is used.
"""

from __future__ import annotations

import importlib.util
import json
import secrets
import shutil
import subprocess
import sys
import threading
import time
from collections import OrderedDict
from pathlib import Path
from typing import Any

import numpy as np
from fastapi import APIRouter, Request, UploadFile, WebSocket, WebSocketDisconnect
from fastapi.responses import FileResponse, Response
from pydantic import BaseModel, Field
from starlette.concurrency import run_in_threadpool

from cgvr.chromakey import (
    Artwork,
    CameraCalibration,
    Keyer,
    KeySettings,
    check_height,
    composite_into_artwork,
    composite_video,
    green_screen_sample,
    list_artworks,
    load_artwork,
    save_artwork,
)
from cgvr.chromakey.media import decode_image, encode_image, read_image, write_image
from cgvr.core.errors import CgvrError, InputError, TooLargeError
from cgvr.core.io import safe_filename
from cgvr.core.progress import ProgressFn
from cgvr.studio.jobs import Jobs
from cgvr.studio.registry import StudioPage
from cgvr.studio.uploads import UploadNotFound, Uploads

router = APIRouter()

IMAGE_KINDS = frozenset({"png", "jpeg", "webp"})
MEDIA_KINDS = frozenset({"png", "jpeg", "webp", "mp4", "webm"})
MAX_FRAME_BYTES = 4 * 1024 * 1024
MAX_FRAME_PIXELS = 1920 * 1088
SESSIONS = 16
SNAPSHOTS = 64


class _State:
    """Per-app state: user artworks, live sessions (a keyer each), snapshots."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.art_dir = root / "artworks"
        self.snap_dir = root / "snapshots"
        self.art_dir.mkdir(parents=True, exist_ok=True)
        self.snap_dir.mkdir(parents=True, exist_ok=True)
        self.user_art: dict[str, Artwork] = {}
        self.sessions: OrderedDict[str, tuple[Keyer, np.ndarray | None]] = OrderedDict()
        self.snapshots: OrderedDict[str, Path] = OrderedDict()
        self.locks: dict[str, threading.Lock] = {}
        self.lock = threading.Lock()

    def artwork(self, art_id: str) -> Artwork:
        if art_id in self.user_art:
            return self.user_art[art_id]
        if art_id.endswith(".json") or "/" in art_id:
            raise InputError(f"no artwork {art_id!r}; choose one from the list")
        return load_artwork(art_id)

    def keyer(self, session: str) -> Keyer:
        with self.lock:
            item = self.sessions.get(session)
            if item is None:
                item = (Keyer(KeySettings(temporal=0.4)), None)
                self.sessions[session] = item
            self.sessions.move_to_end(session)
            while len(self.sessions) > SESSIONS:
                old, _ = self.sessions.popitem(last=False)
                self.locks.pop(old, None)
            return item[0]

    def session_lock(self, session: str) -> threading.Lock:
        with self.lock:
            return self.locks.setdefault(session, threading.Lock())

    def remember(self, session: str, image: np.ndarray) -> None:
        with self.lock:
            if session in self.sessions:
                self.sessions[session] = (self.sessions[session][0], image)

    def last(self, session: str) -> np.ndarray | None:
        with self.lock:
            item = self.sessions.get(session)
            return None if item is None else item[1]

    def add_snapshot(self, image: np.ndarray) -> str:
        sid = secrets.token_urlsafe(9)
        path = self.snap_dir / f"{sid}.jpg"
        write_image(path, image)
        with self.lock:
            self.snapshots[sid] = path
            while len(self.snapshots) > SNAPSHOTS:
                _, old = self.snapshots.popitem(last=False)
                old.unlink(missing_ok=True)
        return sid


_STATE_LOCK = threading.Lock()


def _state(app: Any) -> _State:
    with _STATE_LOCK:
        st = getattr(app.state, "chromakey", None)
        if st is None or not st.root.is_dir():
            root = Path(app.state.jobs.root) / "chromakey"
            st = _State(root)
            app.state.chromakey = st
        return st


def _artwork_json(art: Artwork, user: bool) -> dict[str, Any]:
    d = art.to_dict()
    d["user"] = user
    d["image_url"] = f"/api/chromakey/artworks/{art.id}/image"
    return d


_WARM_STARTED = threading.Event()
_WARM_DONE = threading.Event()


def _warm_up() -> None:
    """Compile the keyer's kernels in a child process: Numba writes them to its on-disk
    cache, and this process then only loads them (a compile here would hold the GIL for tens
    of seconds and starve the live websocket). The loading is done here too, before the
    first frame is answered: it holds the GIL for a while (seconds on a loaded machine), and
    is better paid while the page is still being read than between two live frames."""
    try:
        subprocess.run(
            [sys.executable, "-c", "from cgvr.chromakey.keyer import warm_up; warm_up()"],
            capture_output=True,
            timeout=300,
            check=False,
        )
        from cgvr.chromakey import warm_up

        warm_up()
    except (OSError, subprocess.SubprocessError):  # pragma: no cover - the frame compiles
        pass
    except Exception:  # pragma: no cover - the first frame compiles (and reports) instead
        pass
    finally:
        _WARM_DONE.set()


@router.get("/artworks")
def artworks(request: Request) -> list[dict[str, Any]]:
    """The catalogue, then the artworks added in this studio session.

    The kiosk asks for it first, so the first request also starts the keyer's warm-up."""
    if not _WARM_STARTED.is_set():
        _WARM_STARTED.set()
        threading.Thread(target=_warm_up, name="chromakey-warm-up", daemon=True).start()
    st = _state(request.app)
    return [_artwork_json(a, False) for a in list_artworks()] + [
        _artwork_json(a, True) for a in st.user_art.values()
    ]


@router.get("/artworks/{art_id}/image")
def artwork_image(art_id: str, request: Request) -> FileResponse:
    """The artwork's picture."""
    art = _state(request.app).artwork(art_id)
    return FileResponse(art.image_path)


@router.get("/live")
def live_info() -> dict[str, Any]:
    """Which transport the live kiosk can use on this server."""
    ws = any(importlib.util.find_spec(m) is not None for m in ("websockets", "wsproto"))
    # ready: the keyer's kernels are compiled and loaded (else the first frame waits for it)
    ready = _WARM_DONE.is_set() or not _WARM_STARTED.is_set()
    return {"websocket": ws, "max_frame_bytes": MAX_FRAME_BYTES, "ready": ready}


def _height_param(value: str | None) -> float | None:
    if value in (None, ""):
        return None
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(
            f"height {value!r} is not a number; please enter your height in cm"
        ) from None
    return check_height(number)


def _anchor_param(value: str | None) -> float | None:
    if value in (None, ""):
        return None
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(f"anchor_x {value!r} is not a number") from None


def _calibration_param(params: dict[str, Any]) -> CameraCalibration | None:
    """``cam_height``, ``cam_pitch``, ``cam_vfov`` (all or none) → a calibration."""
    raw = [params.get(k) for k in ("cam_height", "cam_pitch", "cam_vfov")]
    if all(v in (None, "") for v in raw):
        return None
    try:
        values = [float(v) for v in raw]  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(
            "to measure your height give the camera's height (cm), pitch (°) and field of "
            "view (°) as numbers"
        ) from None
    return CameraCalibration(*values).checked()


def _composite_bytes(st: _State, data: bytes, params: dict[str, Any]) -> tuple[bytes, dict]:
    """One live frame: JPEG/PNG bytes in → JPEG of the painting with the visitor out."""
    if _WARM_STARTED.is_set():  # (a worker thread) the kernels are being compiled: wait
        _WARM_DONE.wait(timeout=300)
    if not data:
        raise InputError("the frame is empty; the camera sent no picture")
    if len(data) > MAX_FRAME_BYTES:
        raise TooLargeError("a live frame must be under 4 MiB; lower the camera resolution")
    art = st.artwork(str(params.get("artwork") or "henry-viii"))
    height = _height_param(params.get("height"))
    frame = decode_image(data, "the camera frame")
    if frame.shape[0] * frame.shape[1] > MAX_FRAME_PIXELS:
        raise TooLargeError("live frames are limited to 1920×1080; lower the camera resolution")
    session = str(params.get("session") or "default")[:64]
    cal = _calibration_param(params)
    if height is None and cal is None:
        raise InputError("enter your height and press Decide (or give the camera calibration)")
    keyer = st.keyer(session)
    t0 = time.perf_counter()
    with st.session_lock(session):  # one session's frames keyed in order (temporal matte)
        out = composite_into_artwork(
            frame,
            art,
            height_cm=height,
            keyer=keyer,
            calibration=cal,
            anchor_x=_anchor_param(params.get("anchor_x")),
        )
    info = out.info()
    info["ms"] = round(1000 * (time.perf_counter() - t0), 1)
    info["artwork"] = art.id
    st.remember(session, out.image)
    return encode_image(out.image, "jpg", quality=85), info


@router.post("/frame")
async def frame(request: Request) -> Response:
    """HTTP transport: the body is one camera frame (JPEG); the answer the composite (JPEG),
    with the placement in the ``X-Cgvr-Info`` header (JSON)."""
    st = _state(request.app)
    data = await request.body()
    jpeg, info = await run_in_threadpool(_composite_bytes, st, data, dict(request.query_params))
    return Response(
        jpeg,
        media_type="image/jpeg",
        headers={"X-Cgvr-Info": json.dumps(info), "Cache-Control": "no-store"},
    )


@router.websocket("/ws")
async def live_socket(ws: WebSocket) -> None:
    """Websocket transport: a text message sets ``{artwork, height, anchor_x, session}``,
    each binary message is a frame; the answer to a frame is a text message with the
    placement (or ``{"error"}``) followed, on success, by the composite as binary JPEG."""
    origin = ws.headers.get("origin")
    host = ws.headers.get("host", "")
    if origin and origin != "null" and origin.split("://", 1)[-1] != host:
        await ws.close(code=1008)
        return
    await ws.accept()
    st = _state(ws.app)
    params: dict[str, Any] = {"session": secrets.token_urlsafe(6)}
    try:
        while True:
            msg = await ws.receive()
            if msg["type"] == "websocket.disconnect":
                return
            if msg.get("text") is not None:
                try:
                    update = json.loads(msg["text"])
                    if not isinstance(update, dict):
                        raise ValueError
                except ValueError:
                    await ws.send_text(json.dumps({"error": "settings must be a JSON object"}))
                    continue
                keys = (
                    "artwork",
                    "height",
                    "anchor_x",
                    "session",
                    "cam_height",
                    "cam_pitch",
                    "cam_vfov",
                )
                new = {k: update[k] for k in keys if k in update}
                try:  # refuse bad settings at once (the page asks again), keep the old ones
                    if new.get("height") is not None:
                        _height_param(new["height"])
                    if new.get("artwork") is not None:
                        st.artwork(str(new["artwork"]))
                    _calibration_param({**params, **new})
                except CgvrError as exc:
                    await ws.send_text(json.dumps({"error": str(exc), "settings": True}))
                    continue
                params.update(new)
                await ws.send_text(json.dumps({"ok": True, "session": params["session"]}))
                continue
            data = msg.get("bytes") or b""
            try:
                jpeg, info = await run_in_threadpool(_composite_bytes, st, data, params)
            except CgvrError as exc:
                await ws.send_text(json.dumps({"error": str(exc)}))
                continue
            await ws.send_text(json.dumps(info))
            await ws.send_bytes(jpeg)
    except WebSocketDisconnect:
        return


@router.get("/sample.jpg")
def sample_image() -> Response:
    """The generated green-screen visitor (a camera stand-in to try the kiosk)."""
    frames, _ = green_screen_sample(960, 540)
    return Response(
        encode_image(frames[0], "jpg", quality=92),
        media_type="image/jpeg",
        headers={"Cache-Control": "max-age=3600"},
    )


class SnapshotRequest(BaseModel):
    session: str = Field(min_length=1, max_length=64)


def _qr_svg(url: str) -> str:
    import io

    import segno

    buf = io.BytesIO()
    segno.make(url, error="m").save(
        buf, kind="svg", scale=6, border=2, dark="#111", light="#fff", xmldecl=False, svgns=True
    )
    return buf.getvalue().decode()


def _snapshot_url(request: Request, path: str) -> str:
    """The absolute address a phone opens: with ``?token=`` when the studio needs its token
    (a phone has no cookie yet; the guard accepts the token in the query once)."""
    from urllib.parse import quote

    url = str(request.base_url).rstrip("/") + path
    token = getattr(request.app.state, "access_token", None)
    return f"{url}?token={quote(token, safe='')}" if token else url


@router.post("/snapshot")
def snapshot(body: SnapshotRequest, request: Request) -> dict[str, Any]:
    """Keep the session's latest composite; its URL and a QR code of it for a phone."""
    st = _state(request.app)
    image = st.last(body.session)
    if image is None:
        raise InputError("no picture yet: start the camera (or the sample) before a snapshot")
    sid = st.add_snapshot(image)
    path = f"/api/chromakey/snapshots/{sid}.jpg"
    url = _snapshot_url(request, path)
    return {"id": sid, "url": url, "path": path, "qr_svg": _qr_svg(url)}


@router.post("/snapshot-image")
async def snapshot_image(request: Request) -> dict[str, Any]:
    """Keep a picture the browser composited itself (WebGL2 path); its URL and QR code."""
    st = _state(request.app)
    data = await request.body()
    if len(data) > MAX_FRAME_BYTES:
        raise TooLargeError("a snapshot must be under 4 MiB")
    image = await run_in_threadpool(decode_image, data, "the snapshot") if data else None
    if image is None:
        raise InputError("the snapshot is empty; start the camera (or the sample) first")
    sid = st.add_snapshot(image)
    path = f"/api/chromakey/snapshots/{sid}.jpg"
    url = _snapshot_url(request, path)
    return {"id": sid, "url": url, "path": path, "qr_svg": _qr_svg(url)}


@router.get("/snapshots/{name}")
def snapshot_file(name: str, request: Request) -> FileResponse:
    """A snapshot (what the phone fetches)."""
    st = _state(request.app)
    sid = name.removesuffix(".jpg")
    path = st.snapshots.get(sid)
    if path is None or not path.is_file():
        raise UploadNotFound(f"no snapshot {name!r}: it expired or the studio restarted")
    return FileResponse(path, media_type="image/jpeg", filename=f"cgvr-chromakey-{sid}.jpg")


# -- user artworks -----------------------------------------------------------------------


@router.post("/artwork-image")
async def artwork_image_upload(file: UploadFile, uploads: Uploads) -> dict[str, Any]:
    """Upload a painting for a new artwork: its size, for the guided form."""
    up = await uploads.receive(file, kinds=IMAGE_KINDS)
    try:
        img = await run_in_threadpool(read_image, up.path)
    except BaseException:
        uploads.discard(up.id)
        raise
    return {"upload": up.id, "width": img.shape[1], "height": img.shape[0], "name": up.client_name}


class NewArtwork(BaseModel):
    upload: str = Field(min_length=1, max_length=64)
    title: str = Field(min_length=1, max_length=120)
    reference_name: str = Field(default="reference", max_length=120)
    size_cm: float = Field(gt=0, le=100_000)
    p0: tuple[float, float]
    p1: tuple[float, float]
    anchor: tuple[float, float]


@router.post("/artworks")
def add_artwork(body: NewArtwork, request: Request, uploads: Uploads) -> dict[str, Any]:
    """Add an artwork from the guided form (reference ends, its size, the anchor)."""
    st = _state(request.app)
    up = uploads.get(body.upload, kinds=IMAGE_KINDS)
    base = safe_filename(body.title.lower().replace(" ", "-"), default="artwork")
    slug = "".join(c for c in base.split(".")[0] if c.isalnum() or c == "-").strip("-")[:32]
    art_id = f"user-{slug or 'artwork'}-{secrets.token_hex(2)}"
    image_name = f"{art_id}{up.path.suffix.lower()}"
    shutil.copyfile(up.path, st.art_dir / image_name)
    rec = {
        "id": art_id,
        "title": body.title,
        "image": image_name,
        "reference": {
            "name": body.reference_name,
            "size_cm": body.size_cm,
            "p0": list(body.p0),
            "p1": list(body.p1),
        },
        "anchor": {"kind": "floor", "point": list(body.anchor)},
    }
    try:
        path = save_artwork(rec, st.art_dir)
        art = load_artwork(path)
    except BaseException:
        (st.art_dir / image_name).unlink(missing_ok=True)
        raise
    st.user_art[art.id] = art
    return _artwork_json(art, True)


# -- file mode -------------------------------------------------------------------------------


@router.post("/upload")
async def upload_media(file: UploadFile, uploads: Uploads) -> dict[str, Any]:
    """Upload a green-screen image or video for file mode."""
    up = await uploads.receive(file, kinds=MEDIA_KINDS)
    return {
        "upload": up.id,
        "name": up.client_name or up.path.name,
        "kind": up.kind,
        "size": up.size,
    }


class CompositeRequest(BaseModel):
    artwork: str = Field(min_length=1, max_length=80)
    height: float
    anchor_x: float | None = None


@router.post("/upload/{upload_id}/composite")
def composite_upload(
    upload_id: str, body: CompositeRequest, request: Request, uploads: Uploads, jobs: Jobs
) -> dict[str, str]:
    """Start a job compositing the uploaded image or video into the artwork."""
    st = _state(request.app)
    up = uploads.get(upload_id, kinds=MEDIA_KINDS)
    art = st.artwork(body.artwork)
    height = check_height(body.height)
    video = up.kind in ("mp4", "webm")
    stem = Path(up.path).stem
    out_name = safe_filename(f"{stem}-{art.id}.{'mp4' if video else 'png'}")
    src_name = up.path.name

    def job(progress: ProgressFn, workdir: Path) -> dict[str, Any]:
        if video:
            res = composite_video(
                workdir / src_name, workdir / out_name, art, height_cm=height, progress=progress
            )
            res.pop("output", None)
            return {**res, "outputs": [out_name]}
        progress(0.1, "keying")
        frame_ = read_image(workdir / src_name)
        out = composite_into_artwork(frame_, art, height_cm=height, anchor_x=body.anchor_x)
        progress(0.8, "writing")
        write_image(workdir / out_name, out.image)
        return {**out.info(), "outputs": [out_name]}

    title = f"Compositing into {art.title}"
    return {"job": jobs.submit(job, title=title, inputs=[up.path]).id}


PAGE = StudioPage(
    slug="chromakey",
    title="Chroma key",
    summary="The visitor inside the painting, at real size, live: webcam in front of a "
    "green sheet, keyed and composited into Henry VIII or the Great Wave; snapshot by QR.",
    router=router,
    static_dir=Path(__file__).parent / "static",
    order=100,
)

__all__ = ["PAGE", "router"]
