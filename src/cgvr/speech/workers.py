"""One helper process that works beside this one during a long :func:`cgvr.speech.analyze`.

Praat (parselmouth) and pocketsphinx both hold the GIL, so threads do not overlap them. On a
machine with two or more cores a long recording's prosody (Praat) and half of its alignment
stretches run in a worker process while this process aligns the other half. The worker is
a ``python -c`` child running :func:`_serve` (not multiprocessing: it never re-imports the caller's
``__main__``), started once and kept, its pocketsphinx model loaded once (~0.6 s). Tasks and
results travel as pickles over its stdin/stdout, first in first out. Any failure of the worker
itself makes the caller do that part in this process, so results never depend on it.
``CGVR_SPEECH_WORKERS=0`` turns it off (e.g. when a batch already runs one analysis per core).
"""

from __future__ import annotations

import atexit
import collections
import importlib
import os
import pickle
import queue
import struct
import subprocess
import sys
import threading
from concurrent.futures import Future
from typing import Any, BinaryIO

#: Recordings shorter than this (s) are analyzed in this process alone: the hand-over costs
#: more than it saves.
MIN_SECONDS = 20.0
#: Functions a worker may run (module, name): nothing else is ever called there.
ALLOWED = {
    ("cgvr.speech.prosody", "extract_prosody"),
    ("cgvr.speech.align", "_align_pieces_locked"),
    ("cgvr.speech.align", "_recognize_locked"),
}


def _frame(obj: object) -> bytes:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    return struct.pack("<Q", len(data)) + data


def _send(stream: BinaryIO, obj: object) -> None:
    stream.write(_frame(obj))
    stream.flush()


def _recv(stream: BinaryIO) -> object:
    head = stream.read(8)
    if len(head) < 8:
        raise EOFError("the speech worker closed its pipe")
    (n,) = struct.unpack("<Q", head)
    data = stream.read(n)
    if len(data) < n:
        raise EOFError("the speech worker closed its pipe")
    return pickle.loads(data)  # our own child process


class Worker:
    """A child process running :func:`_serve`; :meth:`submit` returns a Future.

    Tasks are written by a thread of their own: a task carries megabytes of audio, more than
    a pipe holds, and the caller should go on with its own half while the worker (perhaps
    still starting) reads it.
    """

    def __init__(self) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-c", "from cgvr.speech.workers import _serve; _serve()"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            env={**os.environ, "CGVR_SPEECH_WORKERS": "0"},
        )
        self.pending: collections.deque[Future] = collections.deque()
        self.lock = threading.Lock()
        self.broken = False
        self.outbox: queue.SimpleQueue[bytes | None] = queue.SimpleQueue()
        self.reader = threading.Thread(target=self._read, name="speech-worker", daemon=True)
        self.writer = threading.Thread(target=self._write, name="speech-tasks", daemon=True)
        self.reader.start()
        self.writer.start()

    def _write(self) -> None:
        assert self.proc.stdin is not None
        try:
            while (data := self.outbox.get()) is not None:
                self.proc.stdin.write(data)
                self.proc.stdin.flush()
            self.proc.stdin.close()
        except (OSError, ValueError):
            self._fail("the speech worker's pipe closed")

    def _fail(self, why: str) -> None:
        with self.lock:
            self.broken = True
            while self.pending:
                self.pending.popleft().set_exception(RuntimeError(why))

    def _read(self) -> None:
        assert self.proc.stdout is not None
        try:
            while True:
                ok, value = _recv(self.proc.stdout)  # type: ignore[misc]
                with self.lock:
                    fut = self.pending.popleft()
                if ok:
                    fut.set_result(value)
                else:
                    fut.set_exception(RuntimeError(f"speech worker: {value}"))
        except Exception:
            self._fail("speech worker stopped")

    def submit(self, fn: Any, *args: Any) -> Future | None:
        key = (fn.__module__, fn.__name__)
        if key not in ALLOWED:
            raise ValueError(f"{key} may not run in the speech worker")
        fut: Future = Future()
        data = _frame((key, args))
        with self.lock:
            if self.broken or self.proc.poll() is not None:
                self.broken = True
                return None
            self.pending.append(fut)
            self.outbox.put(data)
        return fut

    def close(self) -> None:
        try:
            self.outbox.put(None)  # the writer closes stdin after what is queued
            self.writer.join(timeout=5)
            self.proc.wait(timeout=5)
        except (OSError, subprocess.TimeoutExpired):
            self.proc.kill()


_worker: Worker | None = None
_worker_lock = threading.Lock()


def enabled(parallel: bool | None, seconds: float) -> bool:
    """Whether to use the worker: ``parallel`` if given, else long audio on ≥ 2 cores.

    Not gated on the machine's load: the scheduler shares cores between processes, so two
    processes get more of a busy machine than one (measured on 2 cores at load 7–8: 66 s of
    speech in 1.98 s with the worker, 2.93 s without). Where every core already runs one
    analysis (``cgvr batch``), ``CGVR_SPEECH_WORKERS=0`` turns it off.
    """
    if os.environ.get("CGVR_SPEECH_WORKERS", "").strip() == "0":
        return False
    if parallel is not None:
        return parallel
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return (cores or 1) >= 2 and seconds >= MIN_SECONDS


def get(parallel: bool | None, seconds: float) -> Worker | None:
    """The shared worker (started on first use), or None when it is not wanted or cannot start."""
    global _worker
    if not enabled(parallel, seconds):
        return None
    with _worker_lock:
        if _worker is not None and (_worker.broken or _worker.proc.poll() is not None):
            _worker = None
        if _worker is None:
            try:
                _worker = Worker()
            except OSError:
                return None
        return _worker


def submit(worker: Worker | None, fn: Any, *args: Any) -> Future | None:
    """Run ``fn(*args)`` in the worker; None when there is no usable worker."""
    return None if worker is None else worker.submit(fn, *args)


def result(fut: Future | None) -> Any | None:
    """The task's result, or None when it failed (the caller then does it itself)."""
    if fut is None:
        return None
    try:
        return fut.result()
    except Exception:
        return None


def shutdown() -> None:
    """Stop the worker (it is also stopped when the interpreter exits)."""
    global _worker
    with _worker_lock:
        if _worker is not None:
            _worker.close()
            _worker = None


atexit.register(shutdown)


def _serve() -> None:
    """The worker's loop: read a task, run it, write ``(ok, result or message)``."""
    stdin, stdout = sys.stdin.buffer, sys.stdout.buffer
    sys.stdout = sys.stderr  # nothing but results on the pipe
    from cgvr.speech import align

    with align._lock:
        align._decoder(bestpath=False)  # load the model before the first task
    while True:
        try:
            (module, name), args = _recv(stdin)  # type: ignore[misc]
        except EOFError:
            return
        try:
            if (module, name) not in ALLOWED:
                raise ValueError(f"{module}.{name} is not a worker task")
            out = (True, getattr(importlib.import_module(module), name)(*args))
        except Exception as exc:
            out = (False, f"{type(exc).__name__}: {exc}")
        _send(stdout, out)


__all__ = ["MIN_SECONDS", "Worker", "enabled", "get", "result", "shutdown", "submit"]
