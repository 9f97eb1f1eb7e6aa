"""Long computations off the request thread: a bounded pool, progress, cancel, output files.

A job is a plain function ``fn(progress, workdir) -> dict`` (the same ``ProgressFn`` the CLI
passes to a progress bar). It runs in a bounded :class:`~concurrent.futures.ThreadPoolExecutor`
in its own temporary folder; the page follows it through server-sent events. Cancellation is
cooperative: after a cancel request the ``progress`` function raises
:class:`~cgvr.core.errors.Cancelled`, so the job stops at its next report.

Output files: the function writes them into ``workdir`` and lists their names under the key
``"outputs"`` of the dict it returns; only those can be downloaded, by name, from that folder.

A client that disconnects cancels its job. "Disconnect" is defined on the job's progress
stream (the page's server-sent events, or a page's websocket through :meth:`JobManager.watch`):
once a job has been watched, when its last stream closes and none reopens within
``disconnect_grace`` seconds (10 s by default) the job is cancelled. A page reload, or the
browser's EventSource reconnecting after the stream's 25 s lifetime, reopens it well within the
grace, so neither cancels; a script that only polls ``/api/jobs/<id>`` never opened a stream
and is never cancelled this way.
"""

from __future__ import annotations

import asyncio
import contextlib
import contextvars
import json
import logging
import math
import os
import re
import secrets
import shutil
import tempfile
import threading
import time
import weakref
from collections.abc import AsyncIterator, Callable, Iterable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Depends, Request
from fastapi.responses import FileResponse, JSONResponse, StreamingResponse

from cgvr.core.command import to_jsonable
from cgvr.core.errors import Cancelled, CgvrError
from cgvr.core.progress import ProgressFn

log = logging.getLogger("cgvr.studio")

JobFn = Callable[[ProgressFn, Path], dict[str, Any] | None]
Status = Literal["queued", "running", "done", "failed", "cancelled"]
TERMINAL: frozenset[str] = frozenset({"done", "failed", "cancelled"})

#: Content types for the files jobs produce (the stdlib table lacks the 3-D formats).
MEDIA_TYPES = {
    ".glb": "model/gltf-binary",
    ".gltf": "model/gltf+json",
    ".bvh": "text/plain",
    ".dae": "model/vnd.collada+xml",
    ".obj": "text/plain",
    ".ply": "application/octet-stream",
    ".wav": "audio/wav",
    ".flac": "audio/flac",
    ".ogg": "audio/ogg",
    ".csv": "text/csv",
    ".json": "application/json",
    ".png": "image/png",
    ".jpg": "image/jpeg",
    ".gif": "image/gif",
    ".pdf": "application/pdf",
    ".textgrid": "text/plain",
    ".mp4": "video/mp4",
    ".webm": "video/webm",
    ".txt": "text/plain",
    ".js": "text/javascript",
    ".mjs": "text/javascript",
    ".css": "text/css",
    ".svg": "image/svg+xml",
    ".html": "text/html",
}


def media_type(path: str | os.PathLike[str]) -> str:
    """Content type of a file by its extension; ``application/octet-stream`` when unknown."""
    return MEDIA_TYPES.get(Path(path).suffix.lower(), "application/octet-stream")


class JobNotFound(CgvrError):
    """An unknown or expired job id, or a file a job did not produce."""

    http_status = 404


class Busy(CgvrError):
    """Too many jobs are already waiting; the client should retry later."""

    http_status = 503


class TooManyJobs(CgvrError):
    """One client has too many unfinished jobs; it should wait for (or cancel) one."""

    http_status = 429


#: The address of the client whose request is being served (set by the studio's guard), so a
#: job knows whom it belongs to without every page passing the request along.
CLIENT: contextvars.ContextVar[str | None] = contextvars.ContextVar("cgvr_client", default=None)


@dataclass(eq=False)
class Job:
    """One job's state. Mutated only by :class:`JobManager`, under its lock."""

    id: str
    title: str
    workdir: Path
    status: Status = "queued"
    progress: float = 0.0
    message: str = "waiting for a free worker"
    result: dict[str, Any] | None = None
    error: str | None = None
    outputs: dict[str, Path] = field(default_factory=dict)
    created: float = field(default_factory=time.time)
    started: float | None = None
    finished: float | None = None
    version: int = 0  # bumped on every change: the event stream sends when it moves
    cancel_requested: threading.Event = field(default_factory=threading.Event, repr=False)
    future: Future | None = field(default=None, repr=False)
    client: str | None = field(default=None, repr=False)  # who started it (per-client limit)
    watchers: int = field(default=0, repr=False)  # progress streams open now
    watch_epoch: int = field(default=0, repr=False)  # bumped on every open: stale timers see it
    cancel_reason: str = field(default="", repr=False)
    used: float = field(default_factory=time.time, repr=False)  # last asked about (pruning)

    def to_dict(self) -> dict[str, Any]:
        """The JSON the API returns for this job."""
        return {
            "id": self.id,
            "title": self.title,
            "status": self.status,
            "progress": self.progress,
            "message": self.message,
            "result": self.result,
            "error": self.error,
            "outputs": [
                {
                    "name": name,
                    "size": path.stat().st_size if path.exists() else 0,
                    "url": f"/api/jobs/{self.id}/files/{name}",
                }
                for name, path in self.outputs.items()
            ],
            "created": self.created,
            "started": self.started,
            "finished": self.finished,
        }


class JobManager:
    """Runs jobs in a bounded pool and keeps their state, folders and outputs.

    ``max_queued`` bounds the jobs waiting for a worker (more are refused with 503, so a burst
    of requests cannot pile up unbounded work); finished jobs are kept for ``keep`` jobs /
    ``ttl`` seconds, whichever ends first, then their folders are removed.
    """

    def __init__(
        self,
        *,
        workers: int = 2,
        max_queued: int = 16,
        keep: int = 100,
        ttl: float = 3600.0,
        root: Path | None = None,
        per_client: int = 12,
        disconnect_grace: float = 10.0,
    ) -> None:
        if workers < 1:
            raise ValueError("workers must be at least 1")
        self.workers = workers
        self.disconnect_grace = disconnect_grace
        self.max_queued = max_queued
        self.per_client = per_client
        self.keep = keep
        self.ttl = ttl
        if root is None:
            sweep_stale_roots()  # what studios killed with -9 left behind
            root = Path(tempfile.mkdtemp(prefix=ROOT_PREFIX))
            (root / OWNER_FILE).write_text(_process_identity(os.getpid()) or "", encoding="utf-8")
        self.root = Path(root)
        self._jobs: dict[str, Job] = {}
        self._lock = threading.RLock()
        self._closed = True
        self.open_streams = 0  # event streams being served (tests check that they end)
        self.open()

    def open(self) -> None:
        """Make the folders and the pool (again, after :meth:`shutdown`: a restarted app)."""
        with self._lock:
            if not self._closed:
                return
            (self.root / "jobs").mkdir(parents=True, exist_ok=True)
            self._jobs.clear()
            self._pool = ThreadPoolExecutor(max_workers=self.workers, thread_name_prefix="cgvr-job")
            # The folders go even if shutdown() is never called (a test app without lifespan).
            self._finalizer = weakref.finalize(self, shutil.rmtree, str(self.root), True)
            self._closed = False

    # -- submitting and querying ------------------------------------------------------------

    def submit(self, fn: JobFn, *, title: str = "job", inputs: Iterable[Path] = ()) -> Job:
        """Queue ``fn``; its folder first gets ``inputs`` (hard-linked or copied by name).

        Raises :class:`Busy` (503) when ``max_queued`` jobs are already waiting, and
        :class:`TooManyJobs` (429) when the requesting client (:data:`CLIENT`) already has
        ``per_client`` unfinished jobs.
        """
        self.prune()
        client = CLIENT.get()
        with self._lock:
            if self._closed:
                raise Busy("the studio is shutting down; no new jobs are accepted")
            waiting = sum(1 for j in self._jobs.values() if j.status == "queued")
            if waiting >= self.max_queued:
                raise Busy(
                    f"the studio is busy: {waiting} jobs are already waiting; "
                    "try again when one has finished (or cancel one)"
                )
            if client is not None:
                mine = sum(
                    1
                    for j in self._jobs.values()
                    if j.client == client and j.status not in TERMINAL
                )
                if mine >= self.per_client:
                    raise TooManyJobs(
                        f"you already have {mine} unfinished jobs; wait for one to finish "
                        "(or cancel one) before starting another"
                    )
            job_id = secrets.token_urlsafe(12)
            workdir = self.root / "jobs" / job_id
            workdir.mkdir()
            job = Job(id=job_id, title=title, workdir=workdir, client=client)
            self._jobs[job_id] = job
        try:
            for src in inputs:
                _link_or_copy(Path(src), workdir / Path(src).name)
            job.future = self._pool.submit(self._run, job, fn)
        except BaseException:
            with self._lock:
                self._jobs.pop(job_id, None)
            shutil.rmtree(workdir, ignore_errors=True)
            raise
        return job

    def get(self, job_id: str) -> Job:
        """The job with this id, or :class:`JobNotFound` (404)."""
        with self._lock:
            job = self._jobs.get(job_id)
            if job is not None:
                job.used = time.time()
        if job is None:
            raise JobNotFound(
                f"no job {job_id!r}: it never existed or finished long ago and was cleaned up; "
                "start it again"
            )
        return job

    def snapshot(self, job_id: str) -> tuple[dict[str, Any], int]:
        """A consistent copy of the job's JSON and its version number."""
        job = self.get(job_id)
        with self._lock:
            return job.to_dict(), job.version

    def cancel(self, job_id: str, *, reason: str = "") -> Job:
        """Ask a job to stop. A queued job stops at once; a running one at its next report.

        ``reason`` (e.g. "its page closed") ends up in the job's final message.
        """
        job = self.get(job_id)
        with self._lock:
            if job.status in TERMINAL:
                return job
            job.cancel_reason = reason
            job.cancel_requested.set()
            if job.status == "queued" and job.future is not None and job.future.cancel():
                self._finish(job, "cancelled", message=_cancelled("before it started", reason))
            else:
                job.message = "cancelling…"
                job.version += 1
        return job

    def wait(self, job_id: str, timeout: float = 30.0) -> Job:
        """Block until the job ends (tests and scripts); TimeoutError if it does not."""
        job = self.get(job_id)
        deadline = time.monotonic() + timeout
        while job.status not in TERMINAL:
            if time.monotonic() > deadline:
                raise TimeoutError(f"job {job_id} still {job.status} after {timeout} s")
            time.sleep(0.01)
        return job

    # -- running ----------------------------------------------------------------------------

    def _reporter(self, job: Job) -> ProgressFn:
        def progress(fraction: float, message: str = "") -> None:
            if job.cancel_requested.is_set():
                raise Cancelled("cancelled by the user")
            f = float(fraction)
            f = 0.0 if not math.isfinite(f) else min(1.0, max(0.0, f))
            with self._lock:
                job.progress = f
                job.message = str(message)[:200]
                job.version += 1

        return progress

    def _run(self, job: Job, fn: JobFn) -> None:
        with self._lock:
            if job.cancel_requested.is_set():
                self._finish(
                    job, "cancelled", message=_cancelled("before it started", job.cancel_reason)
                )
                return
            job.status = "running"
            job.started = time.time()
            job.message = "started"
            job.version += 1
        try:
            raw = fn(self._reporter(job), job.workdir)
            if job.cancel_requested.is_set():
                raise Cancelled("cancelled by the user")
            result, outputs = self._checked_result(job, raw)
        except Cancelled:
            with self._lock:
                self._finish(job, "cancelled", message=_cancelled("", job.cancel_reason))
        except CgvrError as exc:
            with self._lock:
                self._finish(job, "failed", error=self.scrub(str(exc)), message="failed")
        except Exception as exc:
            message, ref = internal_error_message(exc)
            log.error(
                "cgvr studio: job %s (%s) crashed [ref %s]", job.id, job.title, ref, exc_info=exc
            )
            with self._lock:
                self._finish(job, "failed", error=message, message="failed")
        else:
            with self._lock:
                job.result = result
                job.outputs = outputs
                job.progress = 1.0
                self._finish(job, "done", message="done")

    def _checked_result(self, job: Job, raw: object) -> tuple[dict[str, Any], dict[str, Path]]:
        """Validate what a job function returned: a JSON-able dict, outputs inside its folder."""
        if raw is None:
            raw = {}
        if not isinstance(raw, dict):
            raise TypeError(f"job function returned {type(raw).__name__}, not a dict")
        result = to_jsonable(raw)
        json.dumps(result)  # TypeError here is a bug in the job function
        names = result.pop("outputs", [])
        if isinstance(names, str) or not isinstance(names, list):
            raise TypeError("'outputs' must be a list of file names in the job's folder")
        outputs: dict[str, Path] = {}
        base = job.workdir.resolve()
        for name in names:
            path = (job.workdir / str(name)).resolve()
            if Path(str(name)).name != name or path.parent != base or not path.is_file():
                raise ValueError(f"output {name!r} is not a file directly in the job's folder")
            outputs[str(name)] = path
        return result, outputs

    def _finish(self, job: Job, status: Status, *, message: str, error: str | None = None) -> None:
        job.status = status
        job.message = message
        job.error = error
        job.finished = time.time()
        job.version += 1

    def scrub(self, text: str) -> str:
        """Drop our temp folders from a message: ``/tmp/.../jobs/<id>/take.bvh`` → ``take.bvh``.

        Messages name files (good); the user knows them by their own names, not our paths.
        """
        return _scrub_re(self.root).sub("", text)

    # -- disconnects ------------------------------------------------------------------------

    def stream_opened(self, job_id: str) -> None:
        """A progress stream for the job opened (a pending disconnect-cancel is called off)."""
        job = self.get(job_id)
        with self._lock:
            job.watchers += 1
            job.watch_epoch += 1

    def stream_closed(self, job_id: str) -> None:
        """A progress stream closed; with none left, cancel after ``disconnect_grace`` s."""
        with self._lock:
            job = self._jobs.get(job_id)
            if job is None:
                return
            job.watchers = max(0, job.watchers - 1)
            if job.watchers or job.status in TERMINAL:
                return
            epoch = job.watch_epoch
        timer = threading.Timer(self.disconnect_grace, self._abandoned, (job, epoch))
        timer.daemon = True
        timer.start()

    def _abandoned(self, job: Job, epoch: int) -> None:
        with self._lock:
            if job.watchers or job.watch_epoch != epoch or job.status in TERMINAL:
                return  # a stream reopened in time (a reload), or the job already ended
            if self._jobs.get(job.id) is not job:
                return
        log.info("cgvr studio: job %s (%s) lost its page; cancelling it", job.id, job.title)
        self.cancel(job.id, reason="its page closed")

    @contextlib.contextmanager
    def watch(self, job_id: str) -> Iterator[None]:
        """Count a page's own stream (e.g. a websocket) as watching the job while it is open."""
        self.stream_opened(job_id)
        try:
            yield
        finally:
            self.stream_closed(job_id)

    # -- events -----------------------------------------------------------------------------

    async def events(
        self,
        job_id: str,
        *,
        poll: float = 0.05,
        lifetime: float = 25.0,
        keepalive: float = 10.0,
    ) -> AsyncIterator[str]:
        """Server-sent events for one job: ``progress`` on each change, then one ``end``.

        The stream also ends after ``lifetime`` seconds (the browser's EventSource reconnects
        by itself), so no response outlives a server shutdown by long.
        """
        self.get(job_id)
        loop = asyncio.get_running_loop()
        start = last_sent = loop.time()
        last_version = -1
        self.stream_opened(job_id)
        self.open_streams += 1
        try:
            yield "retry: 1000\n\n"
            while True:
                try:
                    snap, version = self.snapshot(job_id)
                except JobNotFound as exc:
                    yield f"event: gone\ndata: {json.dumps({'error': str(exc)})}\n\n"
                    return
                now = loop.time()
                if version != last_version:
                    last_version = version
                    kind = "end" if snap["status"] in TERMINAL else "progress"
                    yield f"id: {version}\nevent: {kind}\ndata: {json.dumps(snap)}\n\n"
                    last_sent = now
                    if kind == "end":
                        return
                elif now - last_sent > keepalive:
                    yield ": keep-alive\n\n"
                    last_sent = now
                if now - start > lifetime:
                    return
                await asyncio.sleep(poll)
        finally:
            self.open_streams -= 1
            self.stream_closed(job_id)

    # -- cleaning up ------------------------------------------------------------------------

    def prune(self) -> None:
        """Forget finished jobs beyond the ``keep`` most recently used (finished, or asked
        about: a client still downloading its outputs keeps them) or unused for ``ttl``."""
        now = time.time()

        def last(j: Job) -> float:
            return max(j.finished or 0.0, j.used)

        with self._lock:
            finished = sorted(
                (j for j in self._jobs.values() if j.status in TERMINAL and j.finished),
                key=last,
                reverse=True,
            )
            gone = [j for i, j in enumerate(finished) if i >= self.keep or now - last(j) > self.ttl]
            for j in gone:
                del self._jobs[j.id]
        for j in gone:
            shutil.rmtree(j.workdir, ignore_errors=True)

    def shutdown(self, timeout: float = 5.0) -> None:
        """Cancel everything, wait up to ``timeout`` s for running jobs, remove the folders."""
        with self._lock:
            self._closed = True
            jobs = list(self._jobs.values())
        for job in jobs:
            with contextlib.suppress(JobNotFound):
                self.cancel(job.id)
        self._pool.shutdown(wait=False, cancel_futures=True)
        deadline = time.monotonic() + timeout
        while any(j.status not in TERMINAL for j in jobs) and time.monotonic() < deadline:
            time.sleep(0.02)
        self._finalizer()


def _cancelled(when: str, reason: str) -> str:
    """ "cancelled", "cancelled before it started", "cancelled: its page closed"."""
    text = f"cancelled {when}".strip()
    return f"{text}: {reason}" if reason else text


ROOT_PREFIX = "cgvr-studio-"
OWNER_FILE = "owner"


def _process_identity(pid: int) -> str | None:
    """``"<pid namespace> <pid> <start time>"`` of a live process (Linux ``/proc``), None if
    it is gone.

    The start time tells a recycled pid from the process that made the folder; the namespace
    keeps a studio in another container (which may share ``/tmp``) from judging ours.
    """
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat.rsplit(")", 1)[-1].split()
    return f"{_pid_namespace()} {pid} {fields[19]}" if len(fields) > 19 else None


def _pid_namespace() -> str:
    try:
        return str(Path("/proc/self/ns/pid").stat().st_ino)
    except OSError:
        return "0"


def sweep_stale_roots(parent: Path | None = None) -> list[Path]:
    """Remove the job folders of studios that died without cleaning up (kill -9, power cut).

    A folder is stale when the process named in its ``owner`` file (in our pid namespace) no
    longer exists, or its pid now belongs to a process started later; folders without a
    readable owner file, or owned by another user or namespace, are left alone.
    """
    removed: list[Path] = []
    base = Path(parent or tempfile.gettempdir())
    namespace = _pid_namespace()
    with contextlib.suppress(OSError):
        for folder in base.glob(f"{ROOT_PREFIX}*"):
            try:
                owner = (folder / OWNER_FILE).read_text(encoding="utf-8").split()
                if not folder.is_dir() or folder.stat().st_uid != os.getuid() or len(owner) != 3:
                    continue
                pid = int(owner[1])
            except (OSError, ValueError):
                continue
            if owner[0] != namespace:
                continue
            if _process_identity(pid) != " ".join(owner):
                shutil.rmtree(folder, ignore_errors=True)
                removed.append(folder)
    return removed


def internal_error_message(exc: BaseException) -> tuple[str, str]:
    """(message for the client, reference for the log) about a bug of ours.

    The client learns the kind of failure and a reference to find it in the server's log;
    never the traceback or the exception's text (which may hold paths or data).
    """
    ref = secrets.token_hex(3)
    message = (
        f"internal error: {type(exc).__name__} (ref {ref}); this is a bug in cgvr: the "
        "terminal running the studio shows the details, please report them"
    )
    return message, ref


def _scrub_re(root: Path) -> re.Pattern[str]:
    return re.compile(re.escape(str(root)) + r"[/\\](?:jobs|uploads)[/\\][A-Za-z0-9_-]+[/\\]")


def _link_or_copy(src: Path, dst: Path) -> None:
    try:
        os.link(src, dst)
    except OSError:
        shutil.copyfile(src, dst)


def get_jobs(request: Request) -> JobManager:
    """FastAPI dependency: the app's job manager (``Depends(get_jobs)``)."""
    return request.app.state.jobs


#: Route parameter type for pages: ``def start(jobs: Jobs) -> dict``.
Jobs = Annotated[JobManager, Depends(get_jobs)]

router = APIRouter(prefix="/api/jobs", tags=["jobs"])


@router.get("/{job_id}")
def job_status(job_id: str, request: Request) -> dict[str, Any]:
    """The job's status, progress, result, error and output files."""
    return get_jobs(request).snapshot(job_id)[0]


@router.get("/{job_id}/events")
async def job_events(job_id: str, request: Request) -> StreamingResponse:
    """Follow a job as server-sent events until it ends."""
    jobs = get_jobs(request)
    jobs.get(job_id)  # 404 now, as JSON, rather than inside the stream
    return StreamingResponse(
        jobs.events(job_id),
        media_type="text/event-stream",
        headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"},
    )


@router.post("/{job_id}/cancel")
def job_cancel(job_id: str, request: Request) -> JSONResponse:
    """Request cancellation; answers 202 with the job's state."""
    jobs = get_jobs(request)
    jobs.cancel(job_id)
    return JSONResponse(jobs.snapshot(job_id)[0], status_code=202)


@router.get("/{job_id}/files/{name}")
def job_file(job_id: str, name: str, request: Request) -> FileResponse:
    """Download one of the job's registered output files (by name, never by path)."""
    job = get_jobs(request).get(job_id)
    path = job.outputs.get(name)
    if path is None or not path.is_file():
        raise JobNotFound(f"job {job_id} has no output file named {name!r}")
    return FileResponse(path, media_type=media_type(path), filename=name)


__all__ = [
    "MEDIA_TYPES",
    "TERMINAL",
    "Busy",
    "Job",
    "JobFn",
    "JobManager",
    "JobNotFound",
    "Jobs",
    "get_jobs",
    "internal_error_message",
    "media_type",
    "router",
    "sweep_stale_roots",
]
