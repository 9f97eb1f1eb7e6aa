"""Finished jobs make room by least recent use: a client still downloading its outputs keeps
its job while others finish (found by the load run: with 50 clients, jobs finished faster than a
slow client fetched its six lip-sync files, and its job was pruned under it)."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from cgvr.studio.jobs import JobManager, JobNotFound


def test_a_job_in_use_outlives_newer_finished_ones(tmp_path: Path) -> None:
    jobs = JobManager(workers=1, keep=2, root=tmp_path / "root")
    try:
        first = jobs.submit(lambda p, w: {"n": 1}, title="downloading")
        jobs.wait(first.id)
        idle = jobs.submit(lambda p, w: {"n": 2}, title="idle")
        jobs.wait(idle.id)
        time.sleep(0.01)
        jobs.get(first.id)  # its client fetches an output
        newer = jobs.submit(lambda p, w: {"n": 3}, title="newer")
        jobs.wait(newer.id)
        jobs.prune()
        assert jobs.get(first.id).status == "done"
        with pytest.raises(JobNotFound):
            jobs.get(idle.id)
    finally:
        jobs.shutdown()
