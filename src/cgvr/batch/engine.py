"""Running a batch: plan against the journal, run what is not done, move outputs in, report.

Nothing lost, nothing done twice: an item whose input content and parameters are unchanged and
whose outputs are in place is skipped; a bad input fails only its item (with the job's own
message, no retry: it would fail the same way); a worker that dies costs its item one attempt and
the item is retried up to ``retries`` times; Ctrl-C lets the running items finish (a second
Ctrl-C stops them at once) and leaves every row consistent.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import threading
import time
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cgvr.batch.backends import LocalBackend, RayBackend, Task, WorkerDied
from cgvr.batch.inputs import BatchItem, expand_inputs
from cgvr.batch.journal import Journal
from cgvr.batch.registry import get_job, job_module
from cgvr.batch.worker import file_sha256
from cgvr.core.errors import Cancelled, InputError
from cgvr.core.filejobs import FileJob
from cgvr.core.progress import ProgressFn, report

WORK_FOLDER = ".cgvr-work"


@dataclass(frozen=True)
class PlannedItem:
    """An item with its resolved parameters, hashes and what this run does with it."""

    item: BatchItem
    params: dict[str, Any]
    input_hash: str
    params_hash: str
    action: str  # "run", "skip-done", "skip-failed"
    reason: str = ""


@dataclass
class BatchReport:
    """What a batch did (also written as OUTDIR/report.json and report.html)."""

    job: str
    outdir: str
    backend: str
    workers: int
    items: int
    ran: int = 0
    done: int = 0
    failed: int = 0  # failed in this run
    failed_before: int = 0  # skipped: failed in an earlier run (--retry-failed retries them)
    skipped: int = 0
    retried: int = 0
    interrupted: bool = False
    dry_run: bool = False
    seconds: float = 0.0
    failures: list[dict[str, Any]] = field(default_factory=list)
    slowest: list[dict[str, Any]] = field(default_factory=list)
    plan: list[dict[str, Any]] = field(default_factory=list)

    @property
    def items_per_second(self) -> float:
        return self.ran / self.seconds if self.seconds > 0 else 0.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "job": self.job,
            "outdir": self.outdir,
            "backend": self.backend,
            "workers": self.workers,
            "items": self.items,
            "ran": self.ran,
            "done": self.done,
            "failed": self.failed,
            "failed_before": self.failed_before,
            "skipped": self.skipped,
            "retried": self.retried,
            "interrupted": self.interrupted,
            "dry_run": self.dry_run,
            "seconds": round(self.seconds, 3),
            "items_per_second": round(self.items_per_second, 3),
            "failures": self.failures,
            "slowest": self.slowest,
            **({"plan": self.plan} if self.dry_run else {}),
        }


def params_hash(job: FileJob, params: Mapping[str, Any]) -> str:
    doc = json.dumps({"job": job.name, "params": dict(params)}, sort_keys=True, default=str)
    return hashlib.sha256(doc.encode()).hexdigest()


def _outputs_in_place(outdir: Path, outputs: list[dict[str, Any]]) -> bool:
    for o in outputs:
        p = outdir / o["name"]
        try:
            if p.stat().st_size != o["bytes"]:
                return False
        except OSError:
            return False
    return True


def plan_batch(
    job: FileJob,
    inputs: Sequence[str],
    outdir: Path,
    params: Mapping[str, Any] | None = None,
    *,
    retry_failed: bool = False,
    journal: Journal | None = None,
    items: Sequence[BatchItem] | None = None,
) -> list[PlannedItem]:
    """Every item of the batch with what a run would do to it (nothing is written)."""
    given = dict(params or {})
    job.resolve(given)  # the common parameters are checked once, up front
    planned = []
    for it in items if items is not None else expand_inputs(list(inputs), job):
        p = job.resolve({**given, **it.params}, it.where)
        p = job.read_text_params(p, it.base or Path.cwd())
        try:
            ih = file_sha256(it.input)
        except OSError as exc:
            raise InputError(f"{it.input}: cannot read it: {exc.strerror or exc}") from None
        ph = params_hash(job, p)
        rec = journal.get(it.key) if journal is not None else None
        action, reason = "run", "new"
        if rec is not None:
            same = rec.input_hash == ih and rec.params_hash == ph
            if not same:
                reason = "input changed" if rec.input_hash != ih else "parameters changed"
            elif rec.state == "done" and _outputs_in_place(outdir, rec.outputs):
                action, reason = "skip-done", "done before, unchanged"
            elif rec.state == "done":
                reason = "an output is missing"
            elif rec.state == "failed" and not retry_failed:
                action, reason = "skip-failed", "failed before (--retry-failed retries it)"
            elif rec.state == "failed":
                reason = "retrying a failed item"
            else:
                reason = "not finished before"
        planned.append(PlannedItem(it, p, ih, ph, action, reason))
    return planned


def _default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1)


def run_batch(
    job_name: str,
    inputs: Sequence[str],
    outdir: str | os.PathLike[str],
    params: Mapping[str, Any] | None = None,
    *,
    workers: int | None = None,
    ray: bool = False,
    ray_address: str | None = None,
    retries: int = 2,
    retry_failed: bool = False,
    dry_run: bool = False,
    force: bool = False,
    progress: ProgressFn | None = None,
) -> BatchReport:
    """Run ``job_name`` over ``inputs`` into ``outdir`` (see the module docstring).

    ``workers`` defaults to the cores available; ``ray`` runs on a local Ray instance, or on
    the cluster at ``ray_address``.
    """
    job = get_job(job_name)
    out = Path(outdir).expanduser()
    if out.exists() and not out.is_dir():
        raise InputError(f"{out} is a file; OUTDIR must be a folder (it is created if missing)")
    n_workers = workers or _default_workers()
    if n_workers < 1:
        raise InputError(f"--workers must be at least 1, got {n_workers}")
    if retries < 0:
        raise InputError(f"--retries must be 0 or more, got {retries}")
    backend_name = "ray" if (ray or ray_address) else "local"
    t_start = time.perf_counter()

    if dry_run:
        journal = Journal.read(out) if out.is_dir() else None
        if journal is not None:
            found = journal.meta().get("job")
            if found not in (None, job.name) and not force:
                raise InputError(
                    f"{out} holds the journal of a {found!r} batch, not {job.name!r}; "
                    "choose another OUTDIR, or pass --force"
                )
        planned = plan_batch(job, inputs, out, params, retry_failed=retry_failed, journal=journal)
        rep = BatchReport(job.name, str(out), backend_name, n_workers, len(planned), dry_run=True)
        rep.skipped = sum(p.action != "run" for p in planned)
        rep.plan = [
            {
                "input": str(p.item.input),
                "outputs": job.output_names(p.item.stem, p.params),
                "action": p.action,
                "reason": p.reason,
            }
            for p in planned
        ]
        return rep

    job.resolve(dict(params or {}))
    items = expand_inputs(list(inputs), job)  # bad inputs: refused before OUTDIR is made
    journal = Journal.open(out, job.name, force=force)
    try:
        planned = plan_batch(
            job, inputs, out, params, retry_failed=retry_failed, journal=journal, items=items
        )
        rep = BatchReport(job.name, str(out), backend_name, n_workers, len(planned))
        todo = [p for p in planned if p.action == "run"]
        rep.skipped = len(planned) - len(todo)
        for p in todo:
            journal.upsert_pending(p.item.key, str(p.item.input), p.input_hash, p.params,
                                   p.params_hash, reset_attempts=retry_failed)  # fmt: skip
        for p in planned:
            if p.action == "skip-failed":
                rec = journal.get(p.item.key)
                rep.failures.append(
                    {"input": str(p.item.input), "error": rec.error if rec else "", "before": True}
                )
                rep.failed_before += 1
        if todo:
            with _CtrlC() as ctrl_c:
                _run_items(job, todo, out, journal, rep, n_workers, backend_name, ray_address,
                           retries, progress, ctrl_c)  # fmt: skip
        rep.seconds = time.perf_counter() - t_start
        timed = [r for r in journal.records() if r.state == "done" and r.seconds is not None]
        timed.sort(key=lambda r: -(r.seconds or 0.0))
        rep.slowest = [{"input": r.input, "seconds": round(r.seconds or 0.0, 3)} for r in timed[:5]]
        from cgvr.batch.report import write_reports

        write_reports(out, rep, journal.records())
        return rep
    finally:
        journal.close()


class _CtrlC:
    """SIGINT while a batch runs (in the main thread): the first one only counts, and the
    driver's loop stops between two steps — never between moving an item's outputs in and
    marking it done; the second raises KeyboardInterrupt at once (stop the workers). Elsewhere
    (a thread, a custom handler) Ctrl-C stays Python's KeyboardInterrupt."""

    def __init__(self) -> None:
        self.count = 0
        self._old: Any = None

    def _handler(self, signum: int, frame: Any) -> None:
        self.count += 1
        if self.count >= 2:
            raise KeyboardInterrupt

    def __enter__(self) -> _CtrlC:
        if threading.current_thread() is threading.main_thread():
            old = signal.getsignal(signal.SIGINT)
            if old is signal.default_int_handler:
                self._old = old
                signal.signal(signal.SIGINT, self._handler)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)


def _run_items(
    job: FileJob,
    todo: list[PlannedItem],
    out: Path,
    journal: Journal,
    rep: BatchReport,
    workers: int,
    backend_name: str,
    ray_address: str | None,
    retries: int,
    progress: ProgressFn | None,
    ctrl_c: _CtrlC,
) -> None:
    work_root = out / WORK_FOLDER
    work_root.mkdir(exist_ok=True)
    backend: LocalBackend | RayBackend
    module = job_module(job.name)
    if backend_name == "ray":
        backend = RayBackend(job, workers, ray_address)
    else:
        backend = LocalBackend(workers, job.name, module)
    queue: deque[PlannedItem] = deque(todo)
    running: dict[Any, PlannedItem] = {}
    resetting = False
    stopping = False
    total = len(todo)
    t0 = time.perf_counter()

    def tell() -> None:
        finished = rep.done + rep.failed
        rate = rep.done / max(time.perf_counter() - t0, 1e-9)
        left = total - finished
        eta = f", ETA {left / rate:.0f} s" if rate > 0 and left else ""
        message = f"{rep.done}/{total} done, {rep.failed} failed, {rate:.2f} items/s{eta}"
        report(progress, finished / total, message)

    def collect(handle: Any, *, draining: bool) -> None:
        """Handle one finished task: its outputs moved in and the item marked done, or its
        failure journalled (retried while attempts are left). ``draining``: after the first
        Ctrl-C nothing new starts, so a lost worker's item is only marked interrupted and a
        failed one is not queued again."""
        nonlocal resetting
        p = running.pop(handle)
        rec = journal.get(p.item.key)
        try:
            result = backend.result(handle, rec.pid if rec else None)
        except WorkerDied as died:
            if draining:
                journal.mark_interrupted(p.item.key)
                return
            if isinstance(backend, LocalBackend):
                resetting = True
            if getattr(died, "collateral", False):
                journal.mark_interrupted(p.item.key)
                queue.appendleft(p)
                return
            attempts = (rec.attempts if rec else 0) + 1
            final = attempts > retries
            msg = f"{died} (attempt {attempts} of {retries + 1})"
            journal.mark_failed(p.item.key, msg, final=final, seconds=None)
            if final:
                _failed(rep, p, str(died) + f" on all {attempts} attempts")
            else:
                rep.retried += 1
                queue.appendleft(p)
            tell()
            return
        _finish(job, p, result, out, work_root, journal, rep, retries, queue)
        if draining:
            queue.clear()
        else:
            tell()

    try:
        try:
            while queue or running:
                if ctrl_c.count:  # the first Ctrl-C, seen between two steps (never inside one)
                    raise KeyboardInterrupt
                while queue and not resetting and not stopping and len(running) < backend.capacity:
                    p = queue.popleft()
                    work = work_root / p.item.stem
                    shutil.rmtree(work, ignore_errors=True)
                    task = Task(p.item.key, job.name, module, p.item.input, p.params, work,
                                p.item.stem, journal.path)  # fmt: skip
                    journal.mark_running(p.item.key, backend.name)
                    try:
                        running[backend.submit(task)] = p
                    except InputError as exc:
                        journal.mark_failed(p.item.key, str(exc), final=True, seconds=None)
                        _failed(rep, p, str(exc))
                    except WorkerDied:  # the pool broke before we saw it: back in line
                        journal.mark_interrupted(p.item.key)
                        queue.appendleft(p)
                        resetting = True
                if not running:
                    if resetting:
                        backend.reset()
                        resetting = False
                        continue
                    break
                for handle in backend.wait(list(running), timeout=0.5):
                    collect(handle, draining=False)
        except (KeyboardInterrupt, Cancelled) as stop:
            rep.interrupted = True
            stopping = True
            queue.clear()
            if isinstance(stop, Cancelled):  # the studio's cancel: stop the workers at once
                backend.stop_now()
                for p in running.values():
                    journal.mark_interrupted(p.item.key)
                raise
            for handle in list(running):  # queued behind a running item: not started
                if backend.cancel(handle):
                    journal.mark_interrupted(running.pop(handle).item.key)
            try:  # let the running items finish, unless Ctrl-C comes again
                if ctrl_c.count >= 2:  # both came before the loop saw the first
                    raise KeyboardInterrupt
                while running:
                    for handle in backend.wait(list(running), timeout=0.5):
                        collect(handle, draining=True)
            except KeyboardInterrupt:
                backend.stop_now()
            for p in running.values():
                journal.mark_interrupted(p.item.key)
    finally:
        backend.close()
        journal.release_running([p.item.key for p in todo])  # nothing runs any more
        shutil.rmtree(work_root, ignore_errors=True)
        rep.ran = rep.done + rep.failed


def _failed(rep: BatchReport, p: PlannedItem, message: str) -> None:
    rep.failed += 1
    rep.failures.append({"input": str(p.item.input), "error": message})


def _finish(
    job: FileJob,
    p: PlannedItem,
    result: dict[str, Any],
    out: Path,
    work_root: Path,
    journal: Journal,
    rep: BatchReport,
    retries: int,
    queue: deque[PlannedItem],
) -> None:
    """Move a finished item's outputs into OUTDIR, then (only then) mark it done."""
    work = work_root / p.item.stem
    key = p.item.key
    if not result["ok"]:
        rec = journal.get(key)
        attempts = (rec.attempts if rec else 0) + 1
        final = result["input_error"] or attempts > retries
        journal.mark_failed(key, result["error"], final=final, seconds=result.get("seconds"))
        if final:
            _failed(rep, p, result["error"])
        else:
            rep.retried += 1
            queue.append(p)
        shutil.rmtree(work, ignore_errors=True)
        return
    work.mkdir(parents=True, exist_ok=True)
    for name, data in result.get("files", {}).items():  # from a remote worker
        (work / name).write_bytes(data)
    for o in result["outputs"]:
        (work / o["name"]).replace(out / o["name"])
    journal.mark_done(key, result["outputs"], result["seconds"])
    shutil.rmtree(work, ignore_errors=True)
    rep.done += 1


__all__ = ["BatchReport", "PlannedItem", "plan_batch", "run_batch"]
