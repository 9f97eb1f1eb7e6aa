"""A studio started after one was killed (-9) sweeps the dead one's job folder; 'busy' answers
say when to retry."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from fastapi.testclient import TestClient
from studio_helpers import make_test_page

from cgvr.studio import create_app
from cgvr.studio.jobs import OWNER_FILE, _process_identity, sweep_stale_roots


def _root(parent: Path, name: str, owner: str | None) -> Path:
    folder = parent / f"cgvr-studio-{name}"
    (folder / "jobs" / "abc").mkdir(parents=True)
    (folder / "jobs" / "abc" / "take.glb").write_bytes(b"glTF")
    if owner is not None:
        (folder / OWNER_FILE).write_text(owner)
    return folder


def test_the_folders_of_dead_studios_are_swept_and_live_ones_kept(tmp_path: Path) -> None:
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)  # fmt: skip
    dead_pid = int(dead.stdout)
    me = _process_identity(os.getpid())
    assert me is not None
    ns = me.split()[0]
    gone = _root(tmp_path, "dead", f"{ns} {dead_pid} 12345")
    recycled = _root(tmp_path, "recycled", f"{ns} {os.getpid()} 1")  # our pid, later start
    live = _root(tmp_path, "live", me)
    unknown = _root(tmp_path, "unknown", None)
    garbage = _root(tmp_path, "garbage", "not a pid")
    elsewhere = _root(tmp_path, "elsewhere", f"1{ns} {dead_pid} 12345")  # another namespace
    removed = sweep_stale_roots(tmp_path)
    assert sorted(removed) == sorted([gone, recycled])
    assert not gone.exists() and not recycled.exists()
    assert live.is_dir() and unknown.is_dir() and garbage.is_dir() and elsewhere.is_dir()


def test_a_new_studio_names_itself_owner_of_its_folder() -> None:
    app = create_app(pages=[make_test_page()])
    root = app.state.jobs.root
    assert (root / OWNER_FILE).read_text() == _process_identity(os.getpid())
    assert root not in sweep_stale_roots(root.parent)  # we are alive: kept
    app.state.jobs.shutdown()


def test_busy_and_too_many_jobs_say_when_to_retry() -> None:
    app = create_app(pages=[make_test_page()], workers=1, max_queued=1)
    app.state.jobs.per_client = 3
    with TestClient(app, base_url="http://127.0.0.1") as client:
        ids = [client.post("/api/testjobs/run/slow").json()["job"] for _ in range(2)]
        r = client.post("/api/testjobs/run/slow")
        assert r.status_code == 503 and "busy" in r.json()["error"]
        assert r.headers["retry-after"].isdigit()
        for job_id in ids:
            client.post(f"/api/jobs/{job_id}/cancel")
    app2 = create_app(pages=[make_test_page()], workers=4, max_queued=8)
    app2.state.jobs.per_client = 2
    with TestClient(app2, base_url="http://127.0.0.1") as client:
        ids = [client.post("/api/testjobs/run/slow").json()["job"] for _ in range(2)]
        r = client.post("/api/testjobs/run/slow")
        assert r.status_code == 429 and "unfinished jobs" in r.json()["error"]
        assert r.headers["retry-after"].isdigit()
        for job_id in ids:
            client.post(f"/api/jobs/{job_id}/cancel")
