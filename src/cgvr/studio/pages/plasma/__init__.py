"""Studio page "Plasma": the plasma ball of paper 04 live in WebGL2, and offline video jobs.

Live: a websocket starts a simulation thread; the page asks for a frame whenever it has drawn
the last one, so the simulation never waits for rendering (it runs on, and the page gets the
newest state). Frames are binary float32: a header, positions, charges, kinetic energies. Every
half second a JSON message carries the plots' data: the speed histogram with its
Maxwell–Boltzmann fit (Fig. 6) and the energies over time. Offline: a job renders an MP4 with
the CPU renderer (the same four methods).
"""

from __future__ import annotations

import asyncio
import json
import logging
import threading
import time
from pathlib import Path
from typing import Any, Literal
from urllib.parse import urlsplit

import numpy as np
from fastapi import APIRouter, WebSocket
from pydantic import BaseModel, Field

from cgvr.core.errors import CgvrError, InputError
from cgvr.core.progress import ProgressFn
from cgvr.plasma.pipeline import resolve_device, simulate, stepper, video_writer
from cgvr.plasma.render import Camera, render
from cgvr.plasma.sim import (
    PlasmaParams,
    init_plasma,
    kinetic_energy,
    maxwell_boltzmann_fit,
    maxwell_boltzmann_pdf,
    speeds,
)
from cgvr.studio.jobs import Jobs
from cgvr.studio.registry import StudioPage
from cgvr.studio.sockets import socket_errors

log = logging.getLogger("cgvr.studio")
router = APIRouter()

#: Most particles a live session may simulate (the page must stay interactive).
LIVE_MAX = 65_536
#: Header floats of a binary frame: n, step, steps/s, kinetic, potential, time, 0, 0.
HEADER = 8
HIST_BINS = 40


class LiveSession:
    """A simulation thread that steps as fast as it can and publishes its newest frame."""

    def __init__(self, n: int, seed: int, params: PlasmaParams) -> None:
        self.params = params
        #: CUDA (Algorithm 1's kernels) when a GPU is present, else the CPU neighbour list
        self.device = resolve_device("auto")
        self.advance = stepper(self.device)
        self.state = init_plasma(n, params, seed)
        self.lock = threading.Lock()
        self.stop = threading.Event()
        self.error: str | None = None
        self.steps_per_second = 0.0
        self.history: list[tuple[int, float, float]] = []
        self.frame = self._pack()
        self.thread = threading.Thread(target=self._loop, daemon=True, name="plasma-live")
        self.thread.start()

    def _pack(self) -> bytes:
        s = self.state
        ke = kinetic_energy(s).astype(np.float32)
        head = np.array(
            [s.n, s.steps, self.steps_per_second, float(ke.sum()), s.potential, s.time, 0, 0],
            np.float32,
        )
        body = [head, s.positions.astype(np.float32).ravel(), s.charges.astype(np.float32), ke]
        return b"".join(a.tobytes() for a in body)

    def _loop(self) -> None:
        t0 = time.perf_counter()
        count = 0
        try:
            while not self.stop.is_set():
                self.advance(self.state, self.params)
                count += 1
                now = time.perf_counter()
                if now - t0 > 0.5:
                    self.steps_per_second = count / (now - t0)
                    t0, count = now, 0
                ke = float(kinetic_energy(self.state).sum())
                frame = self._pack()
                with self.lock:
                    self.frame = frame
                    if self.state.steps % 5 == 0:
                        self.history.append((self.state.steps, ke, self.state.potential))
                        del self.history[:-600]
                time.sleep(0)  # let the event loop breathe
        except CgvrError as exc:
            self.error = str(exc)
        except Exception:
            log.exception("cgvr studio: plasma simulation failed")
            self.error = "internal error in the simulation; see the studio's log"

    def stats(self) -> dict[str, Any]:
        v = speeds(self.state)
        kt = maxwell_boltzmann_fit(v, self.params.mass)
        top = float(np.percentile(v, 99.5)) * 1.2 or 1.0
        counts, edges = np.histogram(v, bins=HIST_BINS, range=(0.0, top))
        centres = 0.5 * (edges[1:] + edges[:-1])
        width = edges[1] - edges[0]
        fit = (
            maxwell_boltzmann_pdf(centres, kt, self.params.mass) * len(v) * width
            if kt > 0
            else np.zeros_like(centres)
        )
        with self.lock:
            hist = list(self.history)
        return {
            "histogram": {
                "edges": edges.tolist(),
                "counts": counts.tolist(),
                "fit": fit.tolist(),
                "kT": kt,
            },
            "energy": {
                "step": [h[0] for h in hist],
                "kinetic": [h[1] for h in hist],
                "potential": [h[2] for h in hist],
            },
            "neighbours": self.state.neighbours,
            "device": self.device,
            "steps_per_second": self.steps_per_second,
        }

    def close(self) -> None:
        self.stop.set()
        self.thread.join(timeout=5)


def _origin_ok(ws: WebSocket) -> bool:
    origin = ws.headers.get("origin")
    return origin is None or urlsplit(origin).netloc == ws.headers.get("host", "")


def _live_params(q: Any) -> tuple[int, int, PlasmaParams]:
    try:
        n = int(q.get("n", 8192))
        seed = int(q.get("seed", 0))
        d = PlasmaParams()
        params = PlasmaParams(
            coulomb=float(q.get("coulomb", d.coulomb)),
            cutoff=float(q.get("cutoff", d.cutoff)),
            damping=float(q.get("damping", d.damping)),
            dt=float(q.get("dt", d.dt)),
        ).validate()
    except ValueError as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError("n, seed, coulomb, cutoff, damping and dt must be numbers") from None
    if not (1 <= n <= LIVE_MAX):
        raise InputError(
            f"live sessions take 1..{LIVE_MAX} particles (got {n}); use `cgvr plasma run` for more"
        )
    return n, seed, params


@router.websocket("/live")
async def live(ws: WebSocket) -> None:
    """Query ``n``, ``seed``, ``coulomb``, ``cutoff``, ``damping``, ``dt``. The client sends
    ``"frame"`` for the newest binary frame and ``"stats"`` for the plots' JSON."""
    if not _origin_ok(ws):
        await ws.close(code=1008)
        return
    await ws.accept()
    session: LiveSession | None = None
    try:
        async with socket_errors(
            ws,
            failed="plasma live session failed",
            internal="internal error in the live session; see the studio's log",
        ):
            n, seed, params = _live_params(ws.query_params)
            session = await asyncio.to_thread(LiveSession, n, seed, params)
            await ws.send_text(json.dumps({"ready": True, "n": n, "device": session.device}))
            while True:
                msg = await ws.receive_text()
                if session.error:
                    raise InputError(session.error)
                if msg == "frame":
                    with session.lock:
                        frame = session.frame
                    await ws.send_bytes(frame)
                elif msg == "stats":
                    stats = await asyncio.to_thread(session.stats)
                    await ws.send_text(json.dumps({"stats": stats}))
    finally:
        if session is not None:
            await asyncio.to_thread(session.close)


class VideoRequest(BaseModel):
    """An offline render: the CLI's ``cgvr plasma run ... -o plasma.mp4``."""

    n: int = Field(default=4096, ge=1, le=262_144)
    steps: int = Field(default=300, ge=1, le=20_000)
    every: int = Field(default=4, ge=1, le=1000)
    method: Literal["charge", "energy", "sphere", "sprite"] = "sprite"
    width: int = Field(default=640, ge=16, le=3840)
    height: int = Field(default=360, ge=16, le=2160)
    distance: float = Field(default=3.0, gt=0.2, le=100)
    seed: int = 0


@router.post("/video")
def video(body: VideoRequest, jobs: Jobs) -> dict[str, str]:
    """Start a job that simulates and renders an MP4 (CPU renderer, progress reported)."""
    if body.width % 2 or body.height % 2:  # libx264 (yuv420p) codes 2x2 chroma blocks
        raise InputError(
            f"an MP4 needs an even width and height (H.264), got {body.width}x{body.height}; "
            f"use {body.width - body.width % 2}x{body.height - body.height % 2}"
        )
    params = PlasmaParams()
    cam = Camera(distance=body.distance)
    size = (body.width, body.height)

    def job(progress: ProgressFn, workdir: Path) -> dict[str, Any]:
        with video_writer(workdir / "plasma.mp4", size, 30.0) as send:
            _, stats, _ = simulate(
                body.n,
                body.steps,
                params,
                seed=body.seed,
                frame_every=body.every,
                on_frame=lambda s: send(render(s, body.method, cam, size)),
                progress=progress,
            )
        return {
            "seconds_per_step": stats.seconds_per_step,
            "frames": stats.frames,
            "mean_neighbours": stats.mean_neighbours,
            "outputs": ["plasma.mp4"],
        }

    return {"job": jobs.submit(job, title=f"Plasma video ({body.method})").id}


PAGE = StudioPage(
    slug="plasma",
    title="Plasma",
    summary="A ball of charged particles (Lyes & Hawick): live WebGL2 in four renderings, "
    "speed histogram with a Maxwell–Boltzmann fit, energies, and MP4 renders.",
    router=router,
    static_dir=Path(__file__).parent / "static",
    order=40,
)

__all__ = ["PAGE", "router"]
