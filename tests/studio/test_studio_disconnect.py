"""A client that disconnects cancels its job: the job's progress stream closed and not reopened
within the grace period (here 1 s instead of 10) cancels it; a reload (the stream reopened in
time) keeps it; a job nobody ever watched (a script polling its status) is never cancelled so."""

from __future__ import annotations

import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from studio_helpers import make_test_page

from cgvr.studio import create_app

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "loadtest"))
from cgvr_loadtest import studio_thread

GRACE = 1.0


@pytest.fixture(scope="module")
def base() -> Iterator[str]:
    app = create_app(pages=[make_test_page()], workers=3, max_queued=8, disconnect_grace=GRACE)
    with studio_thread(app) as url:
        yield url


def _start_slow(http: httpx.Client) -> str:
    return http.post("/api/testjobs/run/slow").json()["job"]


def _open_stream_and_read_once(http: httpx.Client, job: str) -> None:
    """Open the job's event stream, read until its first progress event, close it."""
    with http.stream("GET", f"/api/jobs/{job}/events") as r:
        assert r.status_code == 200
        for line in r.iter_lines():
            if line.startswith("event: "):
                break


def _status(http: httpx.Client, job: str) -> dict:
    return http.get(f"/api/jobs/{job}").json()


def _wait_for(http: httpx.Client, job: str, want: str, timeout: float = 10.0) -> dict:
    deadline = time.monotonic() + timeout
    while True:
        j = _status(http, job)
        if j["status"] == want or time.monotonic() > deadline:
            return j
        time.sleep(0.05)


def test_closing_the_stream_cancels_the_job_after_the_grace(base: str) -> None:
    with httpx.Client(base_url=base, timeout=10) as http:
        job = _start_slow(http)
        _open_stream_and_read_once(http, job)
        assert _status(http, job)["status"] in {"queued", "running"}  # not at once
        j = _wait_for(http, job, "cancelled", timeout=GRACE + 6)
        assert j["status"] == "cancelled", j
        assert "page closed" in j["message"]


def test_a_reload_within_the_grace_keeps_the_job(base: str) -> None:
    with httpx.Client(base_url=base, timeout=10) as http:
        job = _start_slow(http)
        _open_stream_and_read_once(http, job)
        time.sleep(GRACE / 4)
        # the reloaded page follows the job again, for longer than the grace
        with http.stream("GET", f"/api/jobs/{job}/events") as r:
            t_end = time.monotonic() + GRACE * 2.5
            for _line in r.iter_lines():
                if time.monotonic() > t_end:
                    break
            assert _status(http, job)["status"] == "running"
        j = _wait_for(http, job, "cancelled", timeout=GRACE + 6)  # closed for good: cancelled
        assert j["status"] == "cancelled", j


def test_a_job_nobody_watches_is_not_cancelled(base: str) -> None:
    with httpx.Client(base_url=base, timeout=10) as http:
        job = _start_slow(http)
        time.sleep(GRACE * 2.5)
        assert _status(http, job)["status"] in {"queued", "running"}
        http.post(f"/api/jobs/{job}/cancel")
        assert _wait_for(http, job, "cancelled")["status"] == "cancelled"


def test_two_tabs_one_closes_the_job_goes_on(base: str) -> None:
    with httpx.Client(base_url=base, timeout=10) as http:
        job = _start_slow(http)
        with http.stream("GET", f"/api/jobs/{job}/events") as r:
            _open_stream_and_read_once(http, job)  # the second tab closes
            t_end = time.monotonic() + GRACE * 2.5
            for _line in r.iter_lines():
                if time.monotonic() > t_end:
                    break
            assert _status(http, job)["status"] == "running"
        http.post(f"/api/jobs/{job}/cancel")


def test_a_pages_own_websocket_counts_as_watching(tmp_path: Path) -> None:
    from studio_helpers import JOB_FNS

    from cgvr.studio.jobs import JobManager

    jobs = JobManager(workers=1, max_queued=2, root=tmp_path / "root", disconnect_grace=0.3)
    try:
        job = jobs.submit(JOB_FNS["slow"], title="slow")
        with jobs.watch(job.id):
            time.sleep(0.6)
            assert job.status == "running"  # watched: kept past the grace
        jobs.wait(job.id, timeout=10)
        assert job.status == "cancelled" and "page closed" in job.message
    finally:
        jobs.shutdown()
