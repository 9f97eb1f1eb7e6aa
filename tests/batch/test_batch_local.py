"""The local backend: good outputs equal the single-file command's, a bad file fails alone, a
killed worker costs one attempt, re-runs do nothing twice, Ctrl-C leaves the journal consistent."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from batch_helpers import batch_in_thread, ctrl_c_as_in_a_terminal, journal_row, wait_running_pid

from cgvr.batch import Journal, run_batch
from cgvr.core.audio import save_audio
from cgvr.core.errors import InputError

SENTENCES = ["hello there", "how are you today", "the quick brown fox jumps"]


@pytest.fixture(scope="module")
def speech_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from cgvr.speech import synthesize

    folder = tmp_path_factory.mktemp("speech")
    for i, text in enumerate(SENTENCES):
        syn = synthesize(text)
        save_audio(folder / f"line{i}.wav", np.asarray(syn.audio), syn.sample_rate)
    (folder / "corrupt.wav").write_bytes(b"RIFF\x10\x00\x00\x00WAVEjunkjunkjunk")
    return folder


def _mtimes(folder: Path, pattern: str) -> dict[str, int]:
    return {p.name: p.stat().st_mtime_ns for p in sorted(folder.glob(pattern))}


def test_speech_batch_matches_the_single_file_command(
    speech_folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from cgvr.cli import main

    out = tmp_path / "out"
    rep = run_batch("accents", [str(speech_folder)], out, {"recognize": "false"}, workers=2)
    assert (rep.done, rep.failed, rep.items) == (3, 1, 4)
    [failure] = rep.failures
    assert failure["input"].endswith("corrupt.wav")
    assert "not an audio file that can be read" in failure["error"]  # the system's own message
    for i in range(3):
        capsys.readouterr()
        assert main(["speech", "accents", str(speech_folder / f"line{i}.wav"), "--no-phones",
                     "--json"]) == 0  # fmt: skip
        single = json.loads(capsys.readouterr().out)
        batch = json.loads((out / f"line{i}.accents.json").read_text())
        assert batch == single
    assert not (out / "corrupt.accents.json").exists()
    report = json.loads((out / "report.json").read_text())
    assert report["done"] == 3 and len(report["records"]) == 4
    assert "corrupt.wav" in (out / "report.html").read_text()

    # the same command again: nothing runs, no output is touched
    before = _mtimes(out, "*.accents.json")
    again = run_batch("accents", [str(speech_folder)], out, {"recognize": "false"}, workers=2)
    assert (again.ran, again.skipped, again.failed_before) == (0, 4, 1)
    assert _mtimes(out, "*.accents.json") == before
    # a changed parameter re-runs every item; --retry-failed retries the bad one
    changed = run_batch("accents", [str(speech_folder)], out,
                        {"recognize": "false", "min_gap": "0.5"}, workers=2)  # fmt: skip
    assert changed.ran == 4 and changed.done == 3
    doc = json.loads((out / "line0.accents.json").read_text())
    assert doc["params"]["min_gap"] == 0.5


def test_a_killed_worker_costs_its_item_one_attempt(plugin_jobs, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    src = tmp_path / "in"
    src.mkdir()
    for name in ("a", "b", "c", "d"):
        (src / f"{name}.txt").write_text(name)
    (src / "bad.txt").write_text("BAD")
    manifest = tmp_path / "m.csv"
    release = tmp_path / "release"
    names = ["a", "b", "c", "d", "bad"]
    rows = [f"in/{n}.txt,{60 if n == 'b' else 0.2},{release}\n" for n in names]
    manifest.write_text("input,seconds,until\n" + "".join(rows))
    out = tmp_path / "out"
    t, result = batch_in_thread("test-upper", [str(manifest)], out, workers=2, retries=2)
    pid = wait_running_pid(out, "b", t, seconds=120, poll=0.1)
    assert pid, f"item b never started: {result}"
    os.kill(pid, signal.SIGKILL)
    time.sleep(0.5)
    release.write_text("")  # the retry need not wait
    t.join(timeout=200)
    assert not t.is_alive() and "error" not in result, result
    rep = result["rep"]
    assert (rep.done, rep.failed, rep.retried) == (4, 1, 1)
    j = Journal.read(out)
    recs = {r.key: r for r in j.records()}
    assert recs["b"].state == "done" and recs["b"].attempts == 2  # killed once, then done
    assert all(recs[k].attempts == 1 for k in ("a", "c", "d", "bad"))
    assert recs["bad"].state == "failed" and "this file says BAD" in recs["bad"].error
    assert (out / "b.upper.txt").read_text() == "B"


def test_ctrl_c_leaves_a_consistent_journal_and_resumes(plugin_jobs, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    src = tmp_path / "in"
    src.mkdir()
    for i in range(6):
        (src / f"t{i}.txt").write_text(f"t{i}")
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "cgvr", "batch", "test-upper", str(src), "-o", str(out),
           "--workers", "2", "--params", "seconds=4"]  # fmt: skip
    proc = subprocess.Popen(cmd, env=plugin_jobs, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            preexec_fn=ctrl_c_as_in_a_terminal)  # fmt: skip
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        time.sleep(0.05)
        row = journal_row(out, "SELECT COUNT(*) FROM items WHERE state = 'done'")
        if row and row[0] >= 1:
            break
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err.decode()
    states = {r.key: r.state for r in Journal.read(out).records()}
    assert set(states.values()) <= {"done", "pending"}  # nothing left "running"
    done_before = {k for k, s in states.items() if s == "done"}
    assert 1 <= len(done_before) < 6
    mtimes = _mtimes(out, "*.upper.txt")
    assert set(mtimes) == {f"{k}.upper.txt" for k in done_before}  # no half-written output
    again = subprocess.run(cmd, env=plugin_jobs, capture_output=True, timeout=180)
    assert again.returncode == 0, again.stderr.decode()
    after = _mtimes(out, "*.upper.txt")
    assert len(after) == 6
    assert {k: after[k] for k in mtimes} == mtimes  # the done ones were not done twice
    recs = Journal.read(out).records()
    assert all(r.state == "done" and r.attempts == 1 for r in recs)


def test_bad_batches_say_what_to_do(plugin_jobs, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    from cgvr.cli import main

    (tmp_path / "x.txt").write_text("x")
    with pytest.raises(InputError, match=r"unknown job 'lipsink'; the jobs are: .*lipsync"):
        run_batch("lipsink", [str(tmp_path)], tmp_path / "o")
    run_batch("test-upper", [str(tmp_path / "x.txt")], tmp_path / "o")
    with pytest.raises(
        InputError, match="holds the journal of a 'test-upper' batch, not 'accents'"
    ):
        run_batch("accents", [str(tmp_path / "x.txt")], tmp_path / "o")
    with pytest.raises(InputError, match=r"cannot reach a Ray cluster at 127\.0\.0\.1:9 within"):
        run_batch(
            "test-upper", [str(tmp_path / "x.txt")], tmp_path / "o2", ray_address="127.0.0.1:9"
        )
    (tmp_path / "afile").write_text("")
    with pytest.raises(InputError, match="is a file; OUTDIR must be a folder"):
        run_batch("test-upper", [str(tmp_path / "x.txt")], tmp_path / "afile")
    # through the command: one line, exit 2
    assert main(["batch", "nope", str(tmp_path), "-o", str(tmp_path / "o3")]) == 2
    assert (
        main(["batch", "test-upper", str(tmp_path / "none*.txt"), "-o", str(tmp_path / "o3")]) == 2
    )
    assert not (tmp_path / "o3").exists()  # nothing written for a batch that never started
