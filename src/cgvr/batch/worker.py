"""What runs in a worker process (local pool or Ray): one item, outputs into a work folder.

Errors come back as values, not exceptions, so that a bad input is the job's own message
(recorded as the item's failure) and never a pickled traceback; a worker that dies (SIGKILL, OOM)
is seen by the engine through its backend.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import signal
import socket
import tempfile
import time
import traceback
from pathlib import Path
from typing import Any

from cgvr.batch.journal import record_pid
from cgvr.batch.registry import load_job
from cgvr.core.errors import CgvrError, InputError

CHUNK = 1 << 20


#: Set in every batch worker: the batch already fills the cores, so systems do not start helper
#: processes of their own (cgvr.speech's alignment helper).
WORKER_ENV = {"CGVR_SPEECH_WORKERS": "0"}


_warm: dict[tuple[str, str], float] = {}


def warm(job_name: str, job_module: str) -> float:
    """Import the job's module and run its warm-up, once per process; the seconds it took (0
    when already warm). A failing warm-up is not an error: the item itself reports it."""
    key = (job_name, job_module)
    if key in _warm:
        return 0.0
    t0 = time.perf_counter()
    try:
        job = load_job(job_name, job_module)
        if job.warmup is not None:
            job.warmup()
    except Exception:  # an optimisation only: execute_item gives the item's own message
        pass
    _warm[key] = time.perf_counter() - t0
    return _warm[key]


def init_worker(job_name: str | None = None, job_module: str | None = None) -> None:
    """Pool initializer: Ctrl-C is the driver's to handle (it stops the workers itself); the
    job is warmed (imports, models) before the worker takes its first item."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.environ.update(WORKER_ENV)
    if job_name and job_module:
        warm(job_name, job_module)


def ready() -> int:
    """A no-op task: submitted once a worker so that the pool starts (and warms) them all at
    once, while the driver is still planning."""
    return os.getpid()


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        while block := f.read(CHUNK):
            h.update(block)
    return h.hexdigest()


def execute_item(
    job_name: str,
    job_module: str,
    input_path: str,
    params: dict[str, Any],
    work_dir: str,
    stem: str,
    journal_path: str | None = None,
    key: str | None = None,
) -> dict[str, Any]:
    """Run one item; its outputs land in ``work_dir`` (flat). Returns ``ok``, ``outputs``
    (name, sha256, bytes), ``seconds``, ``worker``, or ``error`` and ``input_error``."""
    if journal_path and key:
        record_pid(journal_path, key, os.getpid())
    os.environ.update(WORKER_ENV)
    warm(job_name, job_module)  # a no-op in a warmed worker
    t0 = time.perf_counter()
    worker = f"{socket.gethostname()}:{os.getpid()}"
    work = Path(work_dir)
    try:
        work.mkdir(parents=True, exist_ok=True)
        job = load_job(job_name, job_module)
        paths = job.run(Path(input_path), params, work / stem, None)
        outputs = []
        for p in paths:
            p = Path(p)
            if p.parent.resolve() != work.resolve():
                raise RuntimeError(f"job {job_name!r} wrote {p} outside its work folder")
            outputs.append({"name": p.name, "sha256": file_sha256(p), "bytes": p.stat().st_size})
    except InputError as exc:
        return _failure(str(exc), True, t0, worker)
    except CgvrError as exc:
        return _failure(str(exc), False, t0, worker)
    except Exception as exc:  # our fault: the message and where it happened
        tb = traceback.extract_tb(exc.__traceback__)
        where = f" (at {Path(tb[-1].filename).name}:{tb[-1].lineno})" if tb else ""
        return _failure(f"{type(exc).__name__}: {exc}{where}", False, t0, worker)
    return {
        "ok": True,
        "outputs": outputs,
        "seconds": time.perf_counter() - t0,
        "worker": worker,
    }


def _failure(message: str, input_error: bool, t0: float, worker: str) -> dict[str, Any]:
    return {
        "ok": False,
        "error": message,
        "input_error": input_error,
        "seconds": time.perf_counter() - t0,
        "worker": worker,
    }


def execute_remote(
    job_name: str, job_module: str, input_name: str, data: bytes, params: dict[str, Any], stem: str
) -> dict[str, Any]:
    """The same on a machine that does not share OUTDIR: the input arrives as bytes and the
    outputs go back as bytes (``files``: name → bytes)."""
    tmp = Path(tempfile.mkdtemp(prefix="cgvr-batch-"))
    try:
        src = tmp / "in" / input_name
        src.parent.mkdir()
        src.write_bytes(data)
        result = execute_item(job_name, job_module, str(src), params, str(tmp / "out"), stem)
        if result["ok"]:
            result["files"] = {
                o["name"]: (tmp / "out" / o["name"]).read_bytes() for o in result["outputs"]
            }
        return result
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


__all__ = ["execute_item", "execute_remote", "file_sha256", "init_worker", "ready", "warm"]
