"""Studio page "Talking head" (paper 02): type or pick a message, the head speaks it.

The speech streams over a websocket (``/api/talkinghead/stream``): the page sends the text, the
server runs :meth:`cgvr.talkinghead.TalkingHead.say` and sends each clause as one binary
message (audio + visemes + morph frames) as soon as it is spoken; the page plays the chunks
back to back with Web Audio and sends its playback clock back (``played``), which advances the
ring's animation head — the paper's producer/consumer loop across the network, so the server
never synthesizes more than ``C1`` characters ahead of what is heard. Idle life (blinks, brows,
head sway, yawns) comes from :func:`cgvr.face.idle_behaviour` (``/idle``) and is interrupted
while the head speaks.

Binary chunk message: ``uint32 LE n`` | ``n`` bytes of JSON header | pad to 4 | int16 audio
(``n_samples``) | pad to 4 | float32 weights (``n_frames × len(names)``, frame-major).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import queue
import secrets
import struct
import tempfile
import threading
from collections import OrderedDict
from collections.abc import Iterator
from functools import lru_cache
from pathlib import Path
from typing import Any, Literal

import numpy as np
from fastapi import APIRouter, Query, WebSocket, WebSocketDisconnect
from fastapi.responses import Response
from pydantic import BaseModel, Field
from starlette.concurrency import run_in_threadpool

from cgvr.core.errors import CgvrError, InputError
from cgvr.core.exchange.gltf import write_glb
from cgvr.core.progress import ProgressFn
from cgvr.face import default_profile, idle_behaviour
from cgvr.studio.jobs import Jobs
from cgvr.studio.registry import StudioPage
from cgvr.studio.sockets import same_origin
from cgvr.talkinghead import TalkingHead
from cgvr.talkinghead.files import talk_to_files
from cgvr.talkinghead.head import default_head

log = logging.getLogger("cgvr.studio")
router = APIRouter()

#: Longest message the page may send (characters); it streams, so this is generous.
MAX_TEXT = 120_000
PRESETS = [
    "Hello! I am a talking head. Type a message and I will say it.",
    "Bob made a huge mistake, but nobody saw it. Now he wonders what to do.",
    "The quick brown fox jumps over the lazy dog.",
    "Peter Piper picked a peck of pickled peppers.",
    "When nobody talks to me, I blink, raise my brows, look around, and sometimes I yawn.",
    "Open-source tools made this: espeak-ng speaks, and the visemes follow its phonemes.",
]
_streams: OrderedDict[str, dict[str, Any]] = OrderedDict()
_streams_lock = threading.Lock()
MAX_KEPT = 8


@lru_cache(maxsize=1)
def _head_glb() -> bytes:
    """The default avatar's head with the profile's morphs, as glb bytes (built once)."""
    prof = default_profile()
    head = default_head(tuple(prof.blendshapes))
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "head.glb"
        write_glb(p, head.meshes, scene_name="cgvr talking head")
        return p.read_bytes()


@router.get("/head.glb")
def head_glb() -> Response:
    return Response(_head_glb(), media_type="model/gltf-binary")


@router.get("/info")
def info() -> dict[str, Any]:
    prof = default_profile()
    head = default_head(tuple(prof.blendshapes))
    return {
        "presets": PRESETS,
        "morphs": list(prof.blendshapes),
        "focus": list(head.focus),
        "radius": head.radius,
        "viseme_sets": ["oculus", "preston-blair"],
        "max_text": MAX_TEXT,
    }


@router.get("/idle")
def idle(seconds: float = Query(60.0, ge=5, le=600), seed: int = Query(0, ge=0)) -> dict:
    """Idle curves (cgvr.face): blinks, brows, head sway, yawns, at 30 fps, looped by the page."""
    fps = 30.0
    times = np.arange(int(seconds * fps)) / fps
    curves = idle_behaviour(times, seed=seed)
    names = [k for k in curves if k != "head"]
    return {
        "fps": fps,
        "names": names,
        "weights": np.round(np.stack([curves[n] for n in names], 1), 3).tolist(),
        "head": np.round(curves["head"], 3).tolist(),
    }


@router.get("/streams/{stream_id}")
def stream_log(stream_id: str) -> dict[str, Any]:
    """What the server sent on a stream: chunk starts and the viseme timeline (the reference a
    sync check compares the page's shown visemes with)."""
    with _streams_lock:
        s = _streams.get(stream_id)
    if s is None:
        raise InputError(f"no stream {stream_id!r} (only the last {MAX_KEPT} are kept)")
    return s


class RenderRequest(BaseModel):
    """A message to render to files (the CLI's `cgvr talk` as a job)."""

    text: str = Field(max_length=MAX_TEXT)
    visemes: Literal["oculus", "preston-blair"] = "oculus"
    rate: int = Field(default=160, ge=80, le=450)
    idle: bool = True


@router.post("/render")
def render(body: RenderRequest, jobs: Jobs) -> dict[str, str]:
    """Job: the message as a .glb of the head (visemes, blinks, head sway), a WAV and Amazon
    Polly speech marks, to download."""
    if not body.text.strip():
        raise InputError("the message is empty; type something for the head to say")
    th = TalkingHead(viseme_set=body.visemes, rate=body.rate)

    def job(progress: ProgressFn, workdir: Path) -> dict[str, Any]:
        res = talk_to_files(
            body.text,
            th,
            glb=workdir / "talk.glb",
            wav=workdir / "talk.wav",
            marks=workdir / "talk-marks.jsonl",
            idle=body.idle,
            progress=progress,
        )
        return res.to_dict() | {"outputs": ["talk.glb", "talk.wav", "talk-marks.jsonl"]}

    return {"job": jobs.submit(job, title="Rendering the message").id}


def _pack(chunk: Any, fps: float, audio: bool = True) -> bytes:
    """One chunk as the binary message the page reads (``audio=False``: the timeline only,
    ``n_samples`` still says how long the chunk's audio is)."""
    pcm = (np.clip(chunk.audio, -1, 1) * 32767).astype("<i2")
    n_samples = len(pcm)
    if not audio:
        pcm = pcm[:0]
    w = np.ascontiguousarray(chunk.weights, dtype="<f4")
    header = {
        "index": chunk.index,
        "start": chunk.start,
        "n_samples": int(n_samples),
        "has_audio": bool(audio),
        "sample_rate": chunk.sample_rate,
        "n_frames": int(w.shape[0]),
        "frame_t0": float(chunk.times[0] - chunk.start) if len(chunk.times) else 0.0,
        "fps": fps,
        "visemes": [
            [round(v.start - chunk.start, 5), round(v.end - chunk.start, 5), v.value]
            for v in chunk.visemes
        ],
        "words": [[round(t - chunk.start, 4), word] for t, _, _, word in chunk.word_marks],
        "text": chunk.text,
        "chars": [chunk.char_start, chunk.char_end],
    }
    hb = json.dumps(header, ensure_ascii=False).encode("utf-8")
    pad1 = (-(4 + len(hb))) % 4
    body = pcm.tobytes()
    pad2 = (-len(body)) % 4
    return b"".join([struct.pack("<I", len(hb)), hb, b" " * pad1, body, b"\0" * pad2, w.tobytes()])


def _check_request(msg: dict) -> tuple[str, str, int]:
    text = msg.get("text", "")
    live = msg.get("live") is True
    if not isinstance(text, str) or (not text.strip() and not live):
        raise InputError("the message is empty; type something for the head to say")
    if len(text) > MAX_TEXT:
        raise InputError(
            f"the message has {len(text)} characters; the page speaks up to "
            f"{MAX_TEXT} (use `cgvr talk --file` for longer texts)"
        )
    vs = msg.get("visemes", "oculus")
    if vs not in ("oculus", "preston-blair"):
        raise InputError("visemes must be 'oculus' or 'preston-blair'")
    rate = msg.get("rate", 160)
    if not isinstance(rate, int | float) or not 80 <= rate <= 450:
        raise InputError("rate must be 80..450 words per minute")
    return text, vs, int(rate)


def _drain(q: queue.Queue[str | None]) -> Iterator[str]:
    """The typed pieces, until ``None`` (done, stop or the page leaving)."""
    while (piece := q.get()) is not None:
        yield piece


@router.websocket("/stream")
async def stream(ws: WebSocket) -> None:
    """``{"type": "say", text, visemes, rate, audio, live}`` in (``audio: false``: the
    timeline without the sound, for silent previews and the sync check; ``live: true``: more
    text follows as ``{"type": "type", text}`` messages until ``{"type": "done"}``, spoken
    while it arrives); chunks out;
    ``{"type": "played", t}`` in while playing; ``{"type": "stop"}`` ends the speech early.
    Errors: ``{"type": "error"}``."""
    if not same_origin(ws):
        await ws.close(code=1008)
        return
    await ws.accept()
    try:
        while True:
            msg = json.loads(await ws.receive_text())
            if msg.get("type") == "say":
                await _speak(ws, msg)
    except WebSocketDisconnect:
        return
    except (json.JSONDecodeError, AttributeError):
        await _send_error(ws, "messages are JSON objects with a 'type'")
    except Exception:
        log.exception("cgvr studio: talking-head stream failed")
        await _send_error(ws, "internal error while speaking; see the studio's log")


async def _send_error(ws: WebSocket, message: str) -> None:
    with contextlib.suppress(RuntimeError, WebSocketDisconnect):
        await ws.send_text(json.dumps({"type": "error", "error": message}))


async def _speak(ws: WebSocket, msg: dict) -> None:
    try:
        text, vs, rate = _check_request(msg)
        th = await run_in_threadpool(lambda: TalkingHead(viseme_set=vs, rate=rate))
    except CgvrError as exc:
        await _send_error(ws, str(exc))
        return
    want_audio = msg.get("audio", True) is not False
    sid = secrets.token_urlsafe(8)
    record: dict[str, Any] = {"stream": sid, "chunks": [], "visemes": [], "done": False}
    with _streams_lock:
        _streams[sid] = record
        while len(_streams) > MAX_KEPT:
            _streams.popitem(last=False)
    live = msg.get("live") is True
    pieces: queue.Queue[str | None] = queue.Queue()
    typed = len(text)
    if live:
        # the paper's input thread: what the person types goes into the ring as it comes;
        # a pause of 0.8 s speaks what is there
        if text:
            pieces.put(text)
        s = th.say(_drain(pieces), idle_flush=0.8, auto_played=False)
    else:
        s = th.say(text, auto_played=False)
    await ws.send_text(
        json.dumps(
            {
                "type": "start",
                "stream": sid,
                "names": th.profile.blendshapes,
                "fps": th.fps,
                "viseme_set": vs,
            }
        )
    )
    stop = asyncio.Event()

    async def listen() -> None:
        nonlocal typed
        while not stop.is_set():
            m = json.loads(await ws.receive_text())
            kind = m.get("type")
            if kind == "played":
                s.played(float(m.get("t", 0.0)))
            elif kind == "stop":
                stop.set()
                pieces.put(None)
            elif kind == "type" and live and isinstance(m.get("text"), str):
                typed += len(m["text"])
                if typed > MAX_TEXT:
                    await _send_error(ws, f"more than {MAX_TEXT} characters typed; press Speak")
                    pieces.put(None)
                else:
                    pieces.put(m["text"])
            elif kind == "done":
                pieces.put(None)

    listener = asyncio.create_task(listen())
    n, duration = 0, 0.0
    try:
        while not stop.is_set():
            nxt = asyncio.ensure_future(run_in_threadpool(next, s, None))
            done, _ = await asyncio.wait({nxt, listener}, return_when=asyncio.FIRST_COMPLETED)
            if listener in done and nxt not in done:
                listener.result()  # a disconnect or a stop: raise / leave
                s.close()
                break
            chunk = nxt.result()
            if chunk is None:
                break
            record["chunks"].append([chunk.start, len(chunk.audio), chunk.sample_rate])
            record["visemes"] += [[v.start, v.end, v.value] for v in chunk.visemes]
            await ws.send_bytes(_pack(chunk, th.fps, want_audio))
            n, duration = n + 1, chunk.end
        record["done"] = True
        await ws.send_text(
            json.dumps(
                {
                    "type": "end",
                    "stream": sid,
                    "chunks": n,
                    "duration": duration,
                    "warnings": s.warnings,
                    "stopped": stop.is_set(),
                }
            )
        )
    finally:
        pieces.put(None)
        s.close()
        if not listener.done():
            listener.cancel()
        # the page went away or sent nonsense: the speech is over either way
        with contextlib.suppress(
            asyncio.CancelledError, WebSocketDisconnect, RuntimeError, ValueError
        ):
            await listener


PAGE = StudioPage(
    slug="talkinghead",
    title="Talking head",
    summary="Type a message and a 3D head says it, lips in sync with the speech as it "
    "streams; idle, it blinks, raises its brows, looks around and yawns (paper 02).",
    router=router,
    static_dir=Path(__file__).parent / "static",
    order=14,
)

__all__ = ["PAGE", "router"]
