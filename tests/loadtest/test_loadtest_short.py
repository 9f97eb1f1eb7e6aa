"""The short versions of the load and kill runs (the long ones: ``loadtest/run.py --clients 50
--minutes 2`` and ``loadtest/kill.py --kills 50``, figures in SECURITY.md)."""

from __future__ import annotations

import asyncio
import sys
from pathlib import Path
from types import ModuleType

import pytest

from cgvr_testing import load_script

LOADTEST = Path(__file__).resolve().parents[2] / "loadtest"
sys.path.insert(0, str(LOADTEST))
from cgvr_loadtest import kill_studio, make_bvh, studio_process  # noqa: E402


def _script(name: str) -> ModuleType:
    """loadtest/<name>.py under a name of its own (``run`` is too common to put in sys.modules)."""
    return load_script(f"loadtest/{name}.py", f"cgvr_loadtest_{name}", register=True)


run = _script("run")
kill = _script("kill")

pytestmark = pytest.mark.slow


def test_a_few_clients_for_a_few_seconds_hold_with_results_identical_to_alone() -> None:
    proc, base = studio_process(workers=2)
    try:
        material = run.Material(wav=run.make_material().wav, bvh=make_bvh(300))
        r = asyncio.run(
            run.run_load(
                base,
                clients=4,
                seconds=6,
                material=material,
                jobs=["bvh-to-glb", "audio-to-16k"],
                log=lambda s: None,
            )
        )
        assert proc.poll() is None, "the studio died under load"
    finally:
        kill_studio(proc)
    assert r["errors"] == 0, r["error_samples"]
    assert r["mismatches"] == 0, r["mismatch_samples"]
    assert r["pages"] > 0 and r["page_p95_ms"] is not None
    assert sum(r["jobs"].values()) >= 1


def test_a_result_that_differs_from_alone_is_caught() -> None:
    want = ({"frames": 300}, {"take.glb": "aa"})
    assert run._diff(want, ({"frames": 300}, {"take.glb": "bb"})).startswith("output files")
    assert "frames" in run._diff(want, ({"frames": 299}, {"take.glb": "aa"}))
    assert run.normalized({"id": "x", "job": "y", "a": [{"url": "u", "b": 1}]}) == {"a": [{"b": 1}]}


def test_the_load_script_refuses_anything_but_loopback() -> None:
    with pytest.raises(SystemExit, match="not on loopback"):
        run._loopback_url("http://192.0.2.7:8000")
    assert run._loopback_url("http://127.0.0.1:8000/") == "http://127.0.0.1:8000"
    with pytest.raises(SystemExit):
        run.main(["--clients", "5000"])


def test_ten_kills_leave_only_complete_files_and_a_clean_restart() -> None:
    # the suite kills the CLI's output writer; the long run also its profile writer
    r = kill.run_kills(7, studio_kills=3, seed=3, frames=12_000, writers=("output",))
    for kind in ("cli", "studio"):
        assert r[kind]["corrupt"] == 0, r[kind]["corrupt_samples"]
    assert r["cli"]["kills"] == 7 and r["studio"]["kills"] == 3
    assert r["cli"]["old_version"] + r["cli"]["new_version"] == 7
    assert r["studio"]["restarts"] == 4


def test_a_torn_file_is_told_from_both_versions() -> None:
    import io
    import zipfile

    def profile(saved_at: str, graph: bytes) -> bytes:
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w") as z:
            z.writestr("bodyspeech.json", f'{{"version": 1, "saved_at": "{saved_at}"}}')
            z.writestr("graph.gmg", graph)
        return buf.getvalue()

    whole = profile("now", b"x" * 5000)
    assert kill.fingerprint(whole) == kill.fingerprint(profile("later", b"x" * 5000))
    assert kill.fingerprint(whole) != kill.fingerprint(profile("now", b"y" * 5000))
    assert kill.fingerprint(whole[: len(whole) // 2]) is None
