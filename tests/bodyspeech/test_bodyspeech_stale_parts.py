"""A kill -9 in the middle of a save leaves the atomic writer's ``.part`` temporary behind:
never listed, and now removed (once older than a minute) when a profile is saved or the
folder listed; a save in progress (a fresh ``.part``) and other files are left alone."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from cgvr.bodyspeech import (
    list_profile_files,
    make_profile,
    read_bodyspeech_profile,
    save_bodyspeech_profile,
    sweep_stale_parts,
)
from cgvr.bodyspeech.profile import STALE_PART_SECONDS

_KILLED_MID_SAVE = """
import os, signal, sys
from cgvr.bodyspeech import make_profile, profile_bytes
from cgvr.core.io import atomic_write
data = profile_bytes(make_profile("calm", None))
with atomic_write(sys.argv[1], "wb") as fh:
    fh.write(data[: len(data) // 2])
    fh.flush()
    os.kill(os.getpid(), signal.SIGKILL)  # as a power cut: no clean-up code runs
"""


def _kill_mid_save(target: Path) -> Path:
    r = subprocess.run([sys.executable, "-c", _KILLED_MID_SAVE, str(target)], timeout=120)
    assert r.returncode == -signal.SIGKILL
    parts = list(target.parent.glob(".*.part"))
    assert len(parts) == 1 and parts[0].name.startswith(f".{target.name}.")
    return parts[0]


def _age(p: Path, seconds: float) -> None:
    t = time.time() - seconds
    os.utime(p, (t, t))


def test_save_removes_what_a_killed_save_left(tmp_path: Path) -> None:
    old = save_bodyspeech_profile(make_profile("calm", None), tmp_path / "calm.bsprofile")
    part = _kill_mid_save(tmp_path / "calm.bsprofile")
    assert read_bodyspeech_profile(tmp_path / "calm.bsprofile").revision == old.revision
    _age(part, STALE_PART_SECONDS + 5)
    fresh = tmp_path / ".other.bsprofile.abc123.part"  # a save still in progress: kept
    fresh.write_bytes(b"PK")
    foreign = tmp_path / ".notes.txt.part"  # not a profile's temporary: kept
    foreign.write_bytes(b"x")
    _age(foreign, 3600)
    save_bodyspeech_profile(make_profile("brisk", None), tmp_path / "brisk.bsprofile")
    assert not part.exists() and fresh.exists() and foreign.exists()


def test_listing_sweeps_and_lists_only_complete_profiles(tmp_path: Path) -> None:
    save_bodyspeech_profile(make_profile("calm", None), tmp_path / "calm.bsprofile")
    part = _kill_mid_save(tmp_path / "new.bsprofile")
    assert list_profile_files(tmp_path) == [tmp_path / "calm.bsprofile"]
    assert part.exists()  # under a minute old: it might still be a save in progress
    _age(part, STALE_PART_SECONDS + 1)
    assert list_profile_files(tmp_path) == [tmp_path / "calm.bsprofile"]
    assert not part.exists()
    assert not (tmp_path / "new.bsprofile").exists()


def test_sweep_reports_and_tolerates_a_missing_folder(tmp_path: Path) -> None:
    assert sweep_stale_parts(tmp_path / "none") == []
    p = tmp_path / ".a.bsprofile.x.part"
    p.write_bytes(b"")
    _age(p, 120)
    assert sweep_stale_parts(tmp_path) == [p] and sweep_stale_parts(tmp_path) == []
