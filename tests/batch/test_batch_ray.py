"""The Ray backend on a local instance (num_cpus=2): the same outputs as the local pool, the bad
file failed alone with its message, a Ray worker killed mid-item retried, and Ctrl-C (once: the
running items finish; twice: they stop) with a consistent journal and a re-run that does
nothing twice."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from batch_helpers import (
    batch_in_thread,
    ctrl_c_as_in_a_terminal,
    journal_rows,
    running_pid,
    wait_running_pid,
)

from cgvr.batch import Journal, run_batch

pytest.importorskip("ray", reason="the cluster extra (ray) is not installed")


def test_ray_batch_equals_local_and_survives_a_killed_worker(plugin_jobs, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    src = tmp_path / "in"
    src.mkdir()
    for name in ("a", "b", "c"):
        (src / f"{name}.txt").write_text(f"line {name}\n")
    (src / "bad.txt").write_text("BAD")
    release = tmp_path / "release"
    rows = [f"in/{n}.txt,{60 if n == 'b' else 0},{release},> \n" for n in ["a", "b", "c", "bad"]]
    manifest = tmp_path / "m.csv"
    manifest.write_text("input,seconds,until,prefix\n" + "".join(rows))

    local = tmp_path / "local"
    release.write_text("")  # the local run does not wait
    rep_local = run_batch("test-upper", [str(manifest)], local, workers=2)
    assert (rep_local.done, rep_local.failed) == (3, 1)
    release.unlink()

    out = tmp_path / "ray"
    t, result = batch_in_thread("test-upper", [str(manifest)], out, workers=2, ray=True)
    pid = wait_running_pid(out, "b", t, seconds=300, poll=0.2)
    assert pid, f"item b never started on Ray: {result}"
    os.kill(pid, signal.SIGKILL)
    time.sleep(0.5)
    release.write_text("")
    t.join(timeout=240)
    assert not t.is_alive() and "error" not in result, result
    rep = result["rep"]
    assert rep.backend == "ray"
    assert (rep.done, rep.failed, rep.retried) == (3, 1, 1)
    recs = {r.key: r for r in Journal.read(out).records()}
    assert recs["b"].attempts == 2 and recs["b"].state == "done"
    assert "Ray worker running it died" in (recs["b"].error or "") or recs["b"].error is None
    assert "this file says BAD" in recs["bad"].error
    for name in ("a", "b", "c"):
        assert (out / f"{name}.upper.txt").read_bytes() == (
            local / f"{name}.upper.txt"
        ).read_bytes()
    assert (out / "a.upper.txt").read_text() == ">LINE A\n"  # the per-row prefix (cells trimmed)

    # the same batch again on Ray: nothing done twice, the failure reported from before
    mtimes = {p.name: p.stat().st_mtime_ns for p in out.glob("*.upper.txt")}
    again = run_batch("test-upper", [str(manifest)], out, workers=2, ray=True)
    assert (again.ran, again.skipped, again.failed_before) == (0, 4, 1)
    assert {p.name: p.stat().st_mtime_ns for p in out.glob("*.upper.txt")} == mtimes


def _states(out: Path) -> dict[str, str]:
    return dict(journal_rows(out, "SELECT key, state FROM items") or [])


def _wait_for(cond, proc: subprocess.Popen, seconds: float, what: str) -> None:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if cond():
            return
        assert proc.poll() is None, f"the batch ended before {what}: {proc.communicate()}"
        time.sleep(0.05)
    proc.kill()
    raise AssertionError(f"timed out waiting for {what}: {proc.communicate()}")


def test_ray_ctrl_c_finishes_running_items_then_stops_on_the_second(
    plugin_jobs, tmp_path: Path
) -> None:  # type: ignore[no-untyped-def]
    """Ctrl-C as a terminal sends it (SIGINT to the whole process group: the driver and the
    local Ray instance it started): the running items finish and nothing new starts; a second
    Ctrl-C stops the ones still running. The journal stays consistent and a re-run does nothing
    twice."""
    src = tmp_path / "in"
    src.mkdir()
    for name in ("a", "b", "c", "d"):
        (src / f"{name}.txt").write_text(name)
    release = tmp_path / "release"
    seconds = {"a": 2, "b": 120, "c": 0.2, "d": 0.2}  # b waits for the release file
    manifest = tmp_path / "m.csv"
    manifest.write_text(
        "input,seconds,until\n" + "".join(f"in/{k}.txt,{v},{release}\n" for k, v in seconds.items())
    )
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "cgvr", "batch", "test-upper", str(manifest), "-o", str(out),
           "--workers", "2", "--ray"]  # fmt: skip
    proc = subprocess.Popen(cmd, env=plugin_jobs, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True,
                            preexec_fn=ctrl_c_as_in_a_terminal)  # fmt: skip
    try:
        _wait_for(
            lambda: running_pid(out, "a") and running_pid(out, "b"), proc, 300, "a and b to run"
        )
        os.killpg(proc.pid, signal.SIGINT)  # the first Ctrl-C
        _wait_for(lambda: _states(out).get("a") == "done", proc, 120, "a to finish")
        states = _states(out)
        assert (states["b"], states["c"], states["d"]) == ("running", "pending", "pending")
        os.killpg(proc.pid, signal.SIGINT)  # the second: b is stopped, not waited for
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130, err.decode()
    assert "Traceback" not in err.decode()
    recs = {r.key: r for r in Journal.read(out).records()}
    assert {k: r.state for k, r in recs.items()} == {
        "a": "done",
        "b": "pending",
        "c": "pending",
        "d": "pending",
    }
    assert sorted(p.name for p in out.glob("*.upper.txt")) == ["a.upper.txt"]  # b: no half file
    a_mtime = (out / "a.upper.txt").stat().st_mtime_ns

    release.write_text("")  # b need not wait now
    # The re-run on the local pool (the journal is the backend's no more than the outputs are;
    # a re-run on Ray is the test above): a, done before, is not done again.
    again = subprocess.run(cmd[:-1], env=plugin_jobs, capture_output=True, timeout=400)
    assert again.returncode == 0, again.stderr.decode()
    recs = {r.key: r for r in Journal.read(out).records()}
    assert all(r.state == "done" and r.attempts == 1 for r in recs.values()), recs
    assert (out / "a.upper.txt").stat().st_mtime_ns == a_mtime  # not done twice
    assert {p.name: p.read_text() for p in out.glob("*.upper.txt")} == {
        f"{k}.upper.txt": k.upper() for k in seconds
    }
