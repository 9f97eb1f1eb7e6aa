"""What the load, kill and schema runs share: a studio (in a thread or its own process), a BVH.

``studio_thread(app)`` serves a FastAPI app on a free loopback port in a background thread
(the tests' choice: no start-up cost); ``studio_process(...)`` starts ``cgvr studio`` as its
own process (the load script's choice: the clients do not share the server's interpreter)
and ``kill_studio`` ends it with SIGKILL, as a power cut would.
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from typing import Any


@contextlib.contextmanager
def studio_thread(app: Any, *, start_timeout: float = 20.0) -> Iterator[str]:
    """Serve ``app`` on ``127.0.0.1:<free port>`` in a thread; yields the base URL."""
    import uvicorn

    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.bind(("127.0.0.1", 0))
    sock.listen(256)
    port = sock.getsockname()[1]
    server = uvicorn.Server(
        uvicorn.Config(app, log_level="warning", timeout_graceful_shutdown=2, lifespan="on")
    )
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    deadline = time.monotonic() + start_timeout
    try:
        while not server.started:
            if not thread.is_alive() or time.monotonic() > deadline:
                raise RuntimeError("the studio server did not start")
            time.sleep(0.02)
        yield f"http://127.0.0.1:{port}"
    finally:
        server.should_exit = True
        thread.join(15)
        sock.close()


_ADDRESS = re.compile(rb"http://127\.0\.0\.1:(\d+)")


def studio_process(
    *, workers: int = 2, env: dict[str, str] | None = None, start_timeout: float = 60.0
) -> tuple[subprocess.Popen[bytes], str]:
    """Start ``python -m cgvr studio --port 0`` and wait for the address it prints."""
    cmd = [sys.executable, "-m", "cgvr", "studio", "--port", "0", "--workers", str(workers)]
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        env={**os.environ, **(env or {})},
        start_new_session=True,
    )
    assert proc.stdout is not None
    deadline = time.monotonic() + start_timeout
    seen = b""
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            if proc.poll() is not None:
                break
            continue
        seen += line
        m = _ADDRESS.search(line)
        if m:
            threading.Thread(target=_drain, args=(proc,), daemon=True).start()
            return proc, f"http://127.0.0.1:{int(m.group(1))}"
    kill_studio(proc)
    raise RuntimeError(f"the studio did not start: {seen.decode(errors='replace')[-2000:]}")


def _drain(proc: subprocess.Popen[bytes]) -> None:
    assert proc.stdout is not None
    for _ in proc.stdout:
        pass


def kill_studio(proc: subprocess.Popen[bytes]) -> None:
    """SIGKILL the studio (no clean-up runs: that is the point) and reap it."""
    with contextlib.suppress(ProcessLookupError):
        os.kill(proc.pid, signal.SIGKILL)
    proc.wait(10)


def make_bvh(frames: int = 600) -> bytes:
    """A seven-joint figure waving for ``frames`` frames at 60 fps (deterministic)."""
    import numpy as np

    joints = [("Hips", -1, (0, 90, 0)), ("Spine", 0, (0, 10, 0)), ("Head", 1, (0, 20, 0)),
              ("LeftArm", 1, (10, 15, 0)), ("LeftForeArm", 3, (25, 0, 0)),
              ("RightArm", 1, (-10, 15, 0)), ("RightForeArm", 5, (-25, 0, 0))]  # fmt: skip
    children: dict[int, list[int]] = {}
    for j, (_n, parent, _o) in enumerate(joints):
        children.setdefault(parent, []).append(j)
    lines = ["HIERARCHY"]

    def emit(j: int, depth: int) -> None:
        name, parent, off = joints[j]
        pad = "  " * depth
        lines.append(f"{pad}{'ROOT' if parent < 0 else 'JOINT'} {name}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}  OFFSET {off[0]:.2f} {off[1]:.2f} {off[2]:.2f}")
        chans = "6 Xposition Yposition Zposition" if parent < 0 else "3"
        lines.append(f"{pad}  CHANNELS {chans} Zrotation Xrotation Yrotation")
        kids = children.get(j, [])
        for k in kids:
            emit(k, depth + 1)
        if not kids:
            lines.extend([f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET 0.00 5.00 0.00",
                      f"{pad}  }}"])  # fmt: skip
        lines.append(f"{pad}}}")

    emit(0, 0)
    t = np.arange(frames) / 60.0
    phase = np.random.default_rng(7).uniform(0, 2 * np.pi, (len(joints), 3))
    rot = 20.0 * np.sin(2 * np.pi * 0.5 * t[:, None, None] + phase[None])
    root = np.stack([np.sin(t), np.full_like(t, 90.0), np.cos(t)], axis=1)
    lines += ["MOTION", f"Frames: {frames}", "Frame Time: 0.0166667"]
    for f in range(frames):
        values = [*root[f], *rot[f].reshape(-1)]
        lines.append(" ".join(f"{v:.4f}" for v in values))
    return ("\n".join(lines) + "\n").encode()
