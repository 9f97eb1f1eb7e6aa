"""Studio page "AR": mark a plane in a reference image, track it in a video or a webcam, see the
outline and a virtual object on it (paper 09).

Offline: upload → tracking job with progress → annotated H.264 video, poses CSV, inlier plot.
Live: the page sends camera (or video) frames over a websocket and draws each answer's outline
and object itself. Uses only the public API of :mod:`cgvr.ar`.
"""

from __future__ import annotations

import json
import logging
import secrets
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np
from fastapi import APIRouter, Request, UploadFile, WebSocket
from fastapi.responses import Response
from pydantic import BaseModel, Field
from starlette.concurrency import run_in_threadpool

from cgvr.ar import (
    Intrinsics,
    PlaneTarget,
    Tracker,
    TrackerConfig,
    build_reference,
    make_object,
    poses_csv,
    poster,
    track_frames,
    write_sample,
)
from cgvr.ar.pipeline import summary
from cgvr.ar.video import VideoWriter, frames_of, open_video, read_image
from cgvr.core.errors import InputError, TooLargeError
from cgvr.core.io import write_text_atomic
from cgvr.core.progress import ProgressFn
from cgvr.studio.jobs import Jobs
from cgvr.studio.registry import StudioPage
from cgvr.studio.sockets import same_origin, socket_errors
from cgvr.studio.uploads import Upload, UploadNotFound, Uploads

IMAGE_KINDS = frozenset({"png", "jpeg", "bmp", "webp"})
VIDEO_KINDS = frozenset({"mp4", "webm"})
OBJECT_KINDS = frozenset({"obj", "glb", "ply"})
#: The studio tracks at most this many frames of an uploaded video (30 s at 30 fps).
MAX_FRAMES = 900
#: Keypoints sent back for drawing on the reference (the paper's Fig. 3).
MAX_SHOWN_POINTS = 800
#: A live frame larger than this is refused (a 1280×720 JPEG is ~150 kB).
MAX_LIVE_FRAME = 4 * 1024 * 1024

log = logging.getLogger("cgvr.studio")
router = APIRouter()
_sample_lock = threading.Lock()
_sample_cache: dict[str, bytes] = {}


async def _checked(uploads: Uploads, up: Upload, fn: Any) -> Any:
    """Run ``fn(path)`` off the loop; a file it rejects is forgotten at once."""
    try:
        return await run_in_threadpool(fn, up.path)
    except BaseException:
        uploads.discard(up.id)
        raise


def _region(values: list[float] | None) -> tuple[float, float, float, float] | None:
    if values is None:
        return None
    if len(values) != 4:
        raise InputError("region is [x, y, w, h]")
    return (values[0], values[1], values[2], values[3])


@router.post("/reference")
async def upload_reference(file: UploadFile, uploads: Uploads) -> dict[str, Any]:
    """Upload the reference image of the plane: its size (the region is drawn on the page)."""
    up = await uploads.receive(file, kinds=IMAGE_KINDS)
    img = await _checked(uploads, up, read_image)
    return {
        "upload": up.id,
        "name": up.client_name or up.path.name,
        "width": img.shape[1],
        "height": img.shape[0],
    }


class RegionBody(BaseModel):
    region: list[float] | None = Field(default=None, min_length=4, max_length=4)


@router.post("/reference/{upload_id}/features")
def reference_features(upload_id: str, body: RegionBody, uploads: Uploads) -> dict[str, Any]:
    """SIFT keypoints of the region (§3: the user's area), to draw on the reference."""
    up = uploads.get(upload_id, kinds=IMAGE_KINDS)
    ref = build_reference(read_image(up.path), _region(body.region))
    pts = ref.features.points
    if len(pts) > MAX_SHOWN_POINTS:
        pts = pts[np.linspace(0, len(pts) - 1, MAX_SHOWN_POINTS).astype(int)]
    return {
        "features": len(ref.features),
        "points": np.round(pts, 1).tolist(),
        "outline": ref.outline.tolist(),
    }


@router.post("/video")
async def upload_video(file: UploadFile, uploads: Uploads) -> dict[str, Any]:
    """Upload the video to track in (MP4 or WebM)."""
    up = await uploads.receive(file, kinds=VIDEO_KINDS)

    def info(path: Path) -> dict[str, Any]:
        cap, vi = open_video(path)
        cap.release()
        return {"width": vi.width, "height": vi.height, "fps": vi.fps, "frames": vi.frames}

    return {
        "upload": up.id,
        "name": up.client_name or up.path.name,
        **(await _checked(uploads, up, info)),
    }


@router.post("/object")
async def upload_object(file: UploadFile, uploads: Uploads) -> dict[str, Any]:
    """Upload a mesh (.obj, .glb, .ply) to put on the plane."""
    up = await uploads.receive(file, kinds=OBJECT_KINDS)
    obj = await _checked(uploads, up, lambda p: make_object(str(p)))
    return {
        "upload": up.id,
        "name": up.client_name or up.path.name,
        "triangles": len(obj.triangles),
    }


#: The live view draws an uploaded mesh in the browser up to this many triangles.
MAX_LIVE_TRIANGLES = 200_000


@router.get("/object/{upload_id}/mesh")
def object_mesh(upload_id: str, uploads: Uploads, size: float = 0.5) -> dict[str, Any]:
    """The uploaded mesh fitted on the plane exactly as the video job draws it (footprint
    ``size`` plane widths, base on the plane), for the live view to draw itself: flat lists of
    positions (x, y, z plane units), triangles (vertex indices) and colours (RGB in [0, 1])."""
    if not (0 < size <= 5):
        raise InputError("size is the object's footprint in plane widths, above 0 and up to 5")
    up = uploads.get(upload_id, kinds=OBJECT_KINDS)
    obj = make_object(str(up.path), size=size)
    if len(obj.triangles) > MAX_LIVE_TRIANGLES:
        raise InputError(
            f"the mesh has {len(obj.triangles)} triangles; the live view draws up to "
            f"{MAX_LIVE_TRIANGLES} (the tracking job draws any size): simplify it first"
        )
    return {
        "name": obj.name,
        "size": size,
        "positions": np.round(obj.positions, 6).ravel().tolist(),
        "triangles": obj.triangles.ravel().tolist(),
        "colors": np.round(np.clip(obj.colors, 0, 1), 4).ravel().tolist(),
    }


def _sample_files() -> dict[str, bytes]:
    with _sample_lock:
        if not _sample_cache:
            import tempfile

            with tempfile.TemporaryDirectory(prefix="cgvr-ar-sample-") as tmp:
                write_sample(tmp, frames=48, size=(480, 360))
                for name in ("reference.png", "video.mp4"):
                    _sample_cache[name] = Path(tmp, name).read_bytes()
        return _sample_cache


@router.get("/sample/reference.png")
def sample_reference() -> Response:
    """The embedded sample poster (generated)."""
    _, png = cv2.imencode(".png", poster())
    return Response(png.tobytes(), media_type="image/png")


@router.get("/sample/video.mp4")
async def sample_video() -> Response:
    """A generated clip of the sample poster under a moving camera with an occluder."""
    files = await run_in_threadpool(_sample_files)
    return Response(files["video.mp4"], media_type="video/mp4")


class TrackBody(BaseModel):
    reference: str
    video: str
    region: list[float] | None = Field(default=None, min_length=4, max_length=4)
    object: Literal["cube", "axes", "upload", "none"] = "cube"
    object_upload: str | None = None
    object_size: float = Field(default=0.5, gt=0, le=5)
    fov: float = Field(default=60.0, ge=5, le=170)


@router.post("/track")
def track(body: TrackBody, uploads: Uploads, jobs: Jobs) -> dict[str, str]:
    """Start a tracking job: annotated video, poses CSV, per-frame inliers."""
    ref_up = uploads.get(body.reference, kinds=IMAGE_KINDS)
    vid_up = uploads.get(body.video, kinds=VIDEO_KINDS)
    obj_up = None
    if body.object == "upload":
        if not body.object_upload:
            raise InputError("choose a mesh file to upload first, or pick cube / axes")
        obj_up = uploads.get(body.object_upload, kinds=OBJECT_KINDS)
    region = _region(body.region)
    reference = build_reference(read_image(ref_up.path), region)  # refuse bad input now (400)
    inputs = [vid_up.path] + ([obj_up.path] if obj_up else [])
    vid_name = vid_up.path.name
    obj_name = obj_up.path.name if obj_up else None

    def job(progress: ProgressFn, workdir: Path) -> dict[str, Any]:
        progress(0.0, "opening the video")
        cap, info = open_video(workdir / vid_name)
        try:
            intr = Intrinsics.from_fov(info.width, info.height, body.fov)
            if body.object == "none":
                obj = None
            elif obj_name:
                obj = make_object(str(workdir / obj_name), size=body.object_size)
            else:
                obj = make_object(body.object, size=body.object_size)
            target = PlaneTarget(Tracker(reference, None, intr, fps=info.fps), obj)
            total = min(info.frames, MAX_FRAMES) if info.frames else MAX_FRAMES
            t0 = time.perf_counter()
            with VideoWriter(workdir / "tracked.mp4", info.fps, (info.width, info.height)) as out:
                (results,) = track_frames(
                    frames_of(cap, MAX_FRAMES),
                    [target],
                    fps=info.fps,
                    total=total,
                    sink=out,
                    progress=progress,
                )
            elapsed = time.perf_counter() - t0
        finally:
            cap.release()
        write_text_atomic(workdir / "poses.csv", poses_csv(results))
        return {
            **summary(results),
            "fps": len(results) / elapsed if elapsed > 0 else None,
            "inliers": [r.inliers if r.tracked else 0 for r in results],
            "tracked_frames": [bool(r.tracked) for r in results],
            "methods_per_frame": [r.method for r in results],
            "truncated": bool(info.frames and info.frames > MAX_FRAMES),
            "outputs": ["tracked.mp4", "poses.csv"],
        }

    return {"job": jobs.submit(job, title="Tracking the plane", inputs=inputs).id}


# -- live: frames over a websocket (or, without a websocket library, over HTTP) ---------------


def _decode_frame(data: bytes) -> np.ndarray:
    if len(data) > MAX_LIVE_FRAME:
        raise TooLargeError("a live frame is larger than 4 MiB; send smaller JPEG frames")
    frame = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR) if data else None
    if frame is None:
        raise InputError("a live frame is not a JPEG or PNG image")
    return frame


def _live_answer(tracker: Tracker, frame: np.ndarray, fov: float) -> dict[str, Any]:
    """Track one frame; what the page draws (outline, pose, K) and shows (inliers, time)."""
    if tracker.intrinsics is None or (tracker.intrinsics.width, tracker.intrinsics.height) != (
        frame.shape[1],
        frame.shape[0],
    ):
        tracker.intrinsics = Intrinsics.from_fov(frame.shape[1], frame.shape[0], fov)
    t0 = time.perf_counter()
    r = tracker.update(frame)
    intr = tracker.intrinsics
    return {
        "frame": r.frame,
        "tracked": r.tracked,
        "inliers": r.inliers,
        "method": r.method,
        "outline": None if r.outline is None else np.round(r.outline, 2).tolist(),
        "H": None if r.H is None else r.H.tolist(),
        "rvec": None if r.pose is None else r.pose.rvec.tolist(),
        "tvec": None if r.pose is None else r.pose.tvec.tolist(),
        "K": intr.K.tolist() if intr else None,
        "ms": (time.perf_counter() - t0) * 1000.0,
    }


def _websocket_available() -> bool:
    """uvicorn serves websockets only with the ``websockets`` or ``wsproto`` package."""
    import importlib.util

    return any(importlib.util.find_spec(m) is not None for m in ("websockets", "wsproto"))


@router.get("/live/transport")
def live_transport() -> dict[str, bool]:
    """Whether the page can use the websocket (else it posts frames over HTTP)."""
    return {"websocket": _websocket_available()}


class LiveBody(BaseModel):
    reference: str
    region: list[float] | None = Field(default=None, min_length=4, max_length=4)
    fov: float = Field(default=60.0, ge=5, le=170)


@dataclass
class _Session:
    tracker: Tracker
    fov: float
    lock: threading.Lock
    used: float


_sessions: dict[str, _Session] = {}
_sessions_lock = threading.Lock()
MAX_SESSIONS = 8
SESSION_TTL = 600.0


@router.post("/live")
def live_session(body: LiveBody, uploads: Uploads) -> dict[str, Any]:
    """Open an HTTP live session (the websocket's fallback): a tracker for the reference."""
    up = uploads.get(body.reference, kinds=IMAGE_KINDS)
    reference = build_reference(read_image(up.path), _region(body.region))
    sid = secrets.token_urlsafe(12)
    now = time.time()
    with _sessions_lock:
        for k in [k for k, v in _sessions.items() if now - v.used > SESSION_TTL]:
            del _sessions[k]
        while len(_sessions) >= MAX_SESSIONS:
            del _sessions[min(_sessions, key=lambda k: _sessions[k].used)]
        tracker = Tracker(reference, None, None, TrackerConfig(asift_every=0), fps=30.0)
        _sessions[sid] = _Session(tracker, body.fov, threading.Lock(), now)
    return {"session": sid, "features": len(reference.features)}


@router.post("/live/{session_id}/frame")
async def live_frame(session_id: str, request: Request) -> dict[str, Any]:
    """One JPEG/PNG frame (the request body) → the tracking answer."""
    with _sessions_lock:
        sess = _sessions.get(session_id)
    if sess is None:
        raise UploadNotFound("this live session has ended; press Start again")
    frame = _decode_frame(await request.body())

    def run() -> dict[str, Any]:
        with sess.lock:
            sess.used = time.time()
            return _live_answer(sess.tracker, frame, sess.fov)

    return await run_in_threadpool(run)


@router.delete("/live/{session_id}")
def live_end(session_id: str) -> dict[str, bool]:
    with _sessions_lock:
        return {"ended": _sessions.pop(session_id, None) is not None}


@router.websocket("/live")
async def live(ws: WebSocket) -> None:
    """Binary JPEG/PNG frames in, one JSON answer per frame out (outline, pose, K, inliers).

    Query: ``reference`` (upload id), optional ``region=x,y,w,h`` and ``fov``. Errors are sent
    as ``{"error": ...}`` and the socket is closed with code 1008 (policy) / 1011 (ours).
    """
    if not same_origin(ws):
        await ws.close(code=1008)
        return
    await ws.accept()
    uploads = ws.app.state.uploads
    async with socket_errors(
        ws,
        failed="AR live tracking failed",
        internal="internal error while tracking; see the studio's log",
    ):
        q = ws.query_params
        up = uploads.get(q.get("reference", ""), kinds=IMAGE_KINDS)
        region = None
        if q.get("region"):
            try:
                region = tuple(float(v) for v in q["region"].split(","))
            except ValueError:
                raise InputError("region is x,y,w,h") from None
            if len(region) != 4:
                raise InputError("region is x,y,w,h")
        fov = float(q.get("fov", 60))
        reference = await run_in_threadpool(lambda: build_reference(read_image(up.path), region))
        tracker = Tracker(reference, None, None, TrackerConfig(asift_every=0), fps=30.0)
        await ws.send_text(json.dumps({"ready": True, "features": len(reference.features)}))
        while True:
            frame = _decode_frame(await ws.receive_bytes())
            answer = await run_in_threadpool(_live_answer, tracker, frame, fov)
            await ws.send_text(json.dumps(answer))


PAGE = StudioPage(
    slug="ar",
    title="AR: track a plane",
    summary="Mark a textured plane in a photo; SIFT finds it in a video or your webcam, and a "
    "3-D object is drawn on it with the camera's pose.",
    router=router,
    static_dir=Path(__file__).parent / "static",
    order=90,
)

__all__ = ["PAGE", "router"]
