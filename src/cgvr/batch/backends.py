"""Where items run: a local process pool (default) or Ray (a local instance or a cluster).

Both answer the same three questions for the engine: submit a task, which tasks finished, and —
when a worker died — which item it was running. No scheduling of our own beyond keeping at most
``capacity`` items in flight: Ray places tasks on the cluster by their declared CPU/GPU needs.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import socket
import sys
import time
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cgvr.batch.worker import WORKER_ENV, execute_item, execute_remote, init_worker, ready, warm
from cgvr.core.errors import CgvrError, InputError, MissingDependencyError
from cgvr.core.filejobs import FileJob

RAY_CONNECT_TIMEOUT_S = 10.0
#: Threads of the native libraries in a local worker (unless the user set them).
THREAD_LIMITS = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "NUMBA_NUM_THREADS": "1",
}
#: Tries to start a local Ray instance (each gives the raylet Ray's fixed 30 s to register).
RAY_START_ATTEMPTS = 3
#: A local Ray instance's object store: items travel as paths, results are small dicts.
RAY_OBJECT_STORE_BYTES = 96 << 20
REMOTE_BYTES_LIMIT = 256 << 20


@dataclass
class Task:
    """One item handed to a backend."""

    key: str
    job: str
    module: str
    input: Path
    params: dict[str, Any]
    work_dir: Path
    stem: str
    journal: Path


def job_module_of(job: FileJob) -> str | None:
    """The module that declares ``job`` (None for a job not from the registry)."""
    from cgvr.batch.registry import file_jobs, job_module

    return job_module(job.name) if file_jobs().get(job.name) is job else None


class WorkerDied(Exception):
    """The worker running an item ended without an answer (killed, out of memory, crashed)."""


def _signal_name(code: int | None) -> str:
    if code is None:
        return "no exit code"
    if code < 0:
        try:
            return signal.Signals(-code).name
        except ValueError:
            return f"signal {-code}"
    return f"exit code {code}"


def _exit_code(proc: multiprocessing.process.BaseProcess | None, wait: float = 5.0) -> int | None:
    """A pool worker's exit code once it has ended. The pool's own thread reaps its workers
    too, and the one that loses that race reads "no status" for a moment: ask again."""
    if proc is None:
        return None
    deadline = time.monotonic() + wait
    while True:
        proc.join(timeout=0.1)
        if proc.exitcode is not None or time.monotonic() > deadline:
            return proc.exitcode
        time.sleep(0.02)


class LocalBackend:
    """``concurrent.futures.ProcessPoolExecutor`` with ``workers`` spawned processes.

    When a worker dies the pool breaks and every item it was running ends; the journal knows
    which process ran which item, so only the item whose process was killed (not the ones the
    pool then stopped) is charged an attempt.
    """

    name = "local"

    def __init__(self, workers: int, job: str | None = None, module: str | None = None) -> None:
        self.workers = workers
        # No item queued behind a running one: the pool hands queued items to its workers'
        # call queue at once, where they can no longer be cancelled, and Ctrl-C must leave
        # everything not yet running for the next run.
        self.capacity = workers
        self._job = (job, module)
        self._ctx = multiprocessing.get_context("spawn")
        self._procs: dict[int, multiprocessing.process.BaseProcess] = {}
        self._pool = self._new_pool()

    def _new_pool(self) -> ProcessPoolExecutor:
        """A pool whose workers all start at once and warm the job (imports, models) in their
        initializer, in parallel, while the driver journals and submits the first items."""
        pool = ProcessPoolExecutor(self.workers, mp_context=self._ctx, initializer=init_worker,
                                   initargs=self._job)  # fmt: skip
        before = {p.pid for p in multiprocessing.active_children()}
        # One thread a worker for the native libraries (what Ray does for a task of one CPU):
        # N workers each running a core's worth of BLAS/OpenMP/Numba threads oversubscribe the
        # cores. Set while the workers spawn (they inherit it before importing NumPy).
        saved = {k: os.environ.get(k) for k in THREAD_LIMITS}
        for k, v in THREAD_LIMITS.items():
            os.environ.setdefault(k, v)
        try:
            for _ in range(self.workers):
                pool.submit(ready)
        finally:
            for k, old in saved.items():
                if old is None:
                    os.environ.pop(k, None)
        self._track(before)
        return pool

    def _track(self, before: set[int | None]) -> None:
        for p in multiprocessing.active_children():  # the workers this pool just started
            if p.pid is not None and p.pid not in before:
                self._procs.setdefault(p.pid, p)

    def submit(self, task: Task) -> Future[dict[str, Any]]:
        before = {p.pid for p in multiprocessing.active_children()}
        try:
            fut = self._pool.submit(
                execute_item, task.job, task.module, str(task.input), task.params,
                str(task.work_dir),
                task.stem, str(task.journal), task.key,
            )  # fmt: skip
        except BrokenProcessPool:
            died = WorkerDied("the pool lost a worker")
            died.collateral = True  # type: ignore[attr-defined]
            raise died from None
        self._track(before)
        return fut

    def wait(self, handles: list[Any], timeout: float) -> list[Any]:
        done, _ = wait(handles, timeout=timeout, return_when=FIRST_COMPLETED)
        return list(done)

    def result(self, handle: Future[dict[str, Any]], pid: int | None) -> dict[str, Any]:
        """The item's answer, or WorkerDied (``collateral`` when the pool stopped it)."""
        try:
            return handle.result()
        except BrokenProcessPool:
            proc = self._procs.get(pid) if pid else None
            code = _exit_code(proc)
            exc = WorkerDied(f"the worker running it died ({_signal_name(code)})")
            # Only a worker seen dead by another cause than the pool's own stop (SIGTERM) is
            # the culprit; one not started, unknown or not yet reaped was stopped with the pool.
            died = code is not None and code not in (0, -signal.SIGTERM)
            exc.collateral = not died  # type: ignore[attr-defined]
            raise exc from None

    def reset(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._pool = self._new_pool()

    def cancel(self, handle: Future[dict[str, Any]]) -> bool:
        """Take back an item that is queued and not started yet (after Ctrl-C)."""
        return handle.cancel()

    def stop_now(self) -> None:
        """Stop every worker at once (second Ctrl-C, or an error in the driver)."""
        self._pool.shutdown(wait=False, cancel_futures=True)
        ours = [p for p in self._procs.values() if p.is_alive()]
        for p in ours:
            p.terminate()
        for p in ours:
            p.join(timeout=5)

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


def _check_reachable(address: str) -> None:
    """Fail fast, with the time-out stated, when nothing answers at a Ray address."""
    target = address.removeprefix("ray://")
    host, _, port = target.rpartition(":")
    if not host or not port.isdigit():
        raise InputError(f"--ray {address!r}: give HOST:PORT (e.g. 10.0.0.5:6379), or no address")
    try:
        with socket.create_connection((host, int(port)), timeout=RAY_CONNECT_TIMEOUT_S):
            pass
    except OSError as exc:
        raise InputError(
            f"cannot reach a Ray cluster at {address} within {RAY_CONNECT_TIMEOUT_S:g} s "
            f"({exc.strerror or exc}); start one with `ray start --head` there, or run "
            "without --ray"
        ) from None


class RayBackend:
    """Ray tasks: ``address=None`` starts a local instance with ``workers`` CPUs; an address
    joins a running cluster, and inputs/outputs then travel as bytes (no shared folder needed)."""

    name = "ray"

    def __init__(self, job: FileJob, workers: int, address: str | None) -> None:
        # Workers run this interpreter (a local instance) or the cluster's own cgvr install;
        # Ray's hook that re-creates a `uv run` environment on each worker is not wanted.
        os.environ.setdefault("RAY_ENABLE_UV_RUN_RUNTIME_ENV", "0")
        try:
            import ray
        except ImportError:
            raise MissingDependencyError(
                "--ray needs Ray: install the cluster extra (uv sync --extra cluster, or "
                "pip install 'cgvr[cluster]')"
            ) from None
        self._ray = ray
        self.remote_mode = address is not None
        env_vars = {k: v for k, v in os.environ.items() if k == "CGVR_JOB_MODULES"}
        env_vars.update(WORKER_ENV)
        if address is None:  # a local instance: workers see the driver's modules (plug-ins too)
            paths = [p for p in sys.path if p and Path(p).is_dir()]
            env_vars["PYTHONPATH"] = os.pathsep.join(paths)
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # no usage report at start-up
        if address is not None:
            _check_reachable(address)
            ray.init(address=address, logging_level="ERROR", log_to_driver=False,
                     runtime_env={"env_vars": env_vars})  # fmt: skip
            cpus = float(ray.cluster_resources().get("CPU", workers))
            self.capacity = max(1, int(2 * cpus / max(job.num_cpus, 0.01)))
        else:
            # The minimum: no dashboard, no log streaming, a small object store (items travel
            # as paths), and no runtime env: the instance's processes inherit the variables
            # from this one, so the workers Ray starts with it serve the tasks as they are.
            saved = {k: os.environ.get(k) for k in env_vars}
            os.environ.update(env_vars)
            try:
                for attempt in range(1, RAY_START_ATTEMPTS + 1):
                    try:
                        ray.init(num_cpus=workers, include_dashboard=False,
                                 logging_level="ERROR", log_to_driver=False,
                                 object_store_memory=RAY_OBJECT_STORE_BYTES)  # fmt: skip
                        break
                    except Exception as exc:  # Ray's start-up failures are plain Exceptions
                        # Ray gives its raylet a fixed 30 s to register; a busy machine can
                        # take longer, and the next try usually makes it.
                        if ray.is_initialized():
                            ray.shutdown()
                        if attempt == RAY_START_ATTEMPTS:
                            raise CgvrError(
                                f"Ray could not start a local instance in {attempt} tries "
                                f"({str(exc).splitlines()[0]}); the machine may be "
                                "overloaded: try again, or run without --ray"
                            ) from exc
            finally:
                for k, v in saved.items():
                    if v is None:
                        os.environ.pop(k, None)
                    else:
                        os.environ[k] = v
            self.capacity = max(1, int(workers / max(job.num_cpus, 0.01)))
        fn = execute_remote if self.remote_mode else execute_item
        self._fn = ray.remote(fn).options(
            num_cpus=job.num_cpus, num_gpus=job.num_gpus, max_retries=0
        )
        # Warm the workers (imports, models) while the driver submits: one warm-up a slot.
        module = job_module_of(job)
        if module is not None:
            warmer = ray.remote(warm).options(num_cpus=job.num_cpus, num_gpus=job.num_gpus,
                                              max_retries=0)  # fmt: skip
            self._warming = [warmer.remote(job.name, module) for _ in range(self.capacity)]

    def submit(self, task: Task) -> Any:
        if self.remote_mode:
            size = task.input.stat().st_size
            if size > REMOTE_BYTES_LIMIT:
                raise InputError(
                    f"{task.input}: {size >> 20} MiB is too large to send to the cluster; put "
                    "the inputs on a folder every machine mounts and run on that machine"
                )
            return self._fn.remote(
                task.job,
                task.module,
                task.input.name,
                task.input.read_bytes(),
                task.params,
                task.stem,
            )
        return self._fn.remote(
            task.job, task.module, str(task.input), task.params, str(task.work_dir),
            task.stem, str(task.journal), task.key,
        )  # fmt: skip

    def wait(self, handles: list[Any], timeout: float) -> list[Any]:
        done, _ = self._ray.wait(handles, num_returns=1, timeout=timeout)
        return list(done)

    def result(self, handle: Any, pid: int | None) -> dict[str, Any]:
        exc_mod = self._ray.exceptions
        try:
            return self._ray.get(handle)
        except (exc_mod.WorkerCrashedError, exc_mod.NodeDiedError, exc_mod.LocalRayletDiedError,
                exc_mod.ObjectLostError) as exc:  # fmt: skip
            died = WorkerDied(f"the Ray worker running it died ({type(exc).__name__})")
            died.collateral = False  # type: ignore[attr-defined]
            raise died from None
        except exc_mod.RayError as exc:
            died = WorkerDied(f"Ray could not run it: {str(exc).splitlines()[0]}")
            died.collateral = False  # type: ignore[attr-defined]
            raise died from None

    def reset(self) -> None:
        pass

    def cancel(self, handle: Any) -> bool:
        """Ray keeps no more items in flight than it runs: nothing queued to take back."""
        return False

    def stop_now(self) -> None:
        self.close()

    def close(self) -> None:
        if self._ray.is_initialized():
            self._ray.shutdown()
        time.sleep(0)


__all__ = ["LocalBackend", "RayBackend", "Task", "WorkerDied"]
