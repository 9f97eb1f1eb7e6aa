"""The `cgvr` command as a user runs it: a real subprocess, stdout/stderr/exit code."""

from __future__ import annotations

import json
import subprocess
import sys
import wave
from pathlib import Path

import numpy as np
import pytest

from cgvr.cli import main


def run_cgvr(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "cgvr", *map(str, args)], capture_output=True, text=True, timeout=120
    )


def test_help_lists_the_groups() -> None:
    out = run_cgvr("--help")
    assert out.returncode == 0
    for group in ("audio", "motion", "doctor", "studio"):
        assert group in out.stdout


def test_version() -> None:
    out = run_cgvr("--version")
    assert out.returncode == 0 and out.stdout.startswith("cgvr ")


def test_no_command_prints_help_and_exits_2() -> None:
    out = run_cgvr()
    assert out.returncode == 2 and "usage: cgvr" in out.stderr


def test_unknown_option_is_bad_input() -> None:
    out = run_cgvr("audio", "info", "x.wav", "--frobnicate")
    lines = out.stderr.strip().splitlines()
    assert out.returncode == 2 and len(lines) == 1 and lines[0].startswith("error: ")
    assert "--help" in lines[0]


def test_doctor_json_is_one_document() -> None:
    out = run_cgvr("doctor", "--json")
    assert out.returncode == 0
    checks = json.loads(out.stdout)
    names = {c["name"] for c in checks}
    assert {"espeak-ng library", "GPU (CUDA)"} <= names
    assert all(isinstance(c["ok"], bool) and c["enables"] for c in checks)


def _write_wav(path: Path, rate: int = 8000, seconds: float = 0.5, channels: int = 2) -> None:
    n = int(rate * seconds)
    x = (0.3 * np.sin(2 * np.pi * 220 * np.arange(n) / rate) * 32767).astype("<i2")
    with wave.open(str(path), "wb") as w:
        w.setnchannels(channels)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes(np.repeat(x[:, None], channels, axis=1).tobytes())


def test_audio_info_and_convert(tmp_path: Path) -> None:
    src = tmp_path / "in.wav"
    _write_wav(src)
    out = run_cgvr("audio", "info", src, "--json")
    assert out.returncode == 0, out.stderr
    info = json.loads(out.stdout)
    assert (info["sample_rate"], info["channels"], info["frames"]) == (8000, 2, 4000)
    dst = tmp_path / "out.flac"
    out = run_cgvr("audio", "convert", src, "-o", dst, "--rate", "16000", "--mono")
    assert out.returncode == 0, out.stderr
    with wave.open(str(src)) as w:
        assert w.getnframes() == 4000
    info = json.loads(run_cgvr("audio", "info", dst, "--json").stdout)
    assert (info["sample_rate"], info["channels"], info["frames"]) == (16000, 1, 8000)


def test_bad_wav_gives_one_error_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.wav"
    bad.write_bytes(b"RIFF\x10\x00\x00\x00WAVEjunk-junk-junk")
    out = run_cgvr("audio", "info", bad)
    assert out.returncode == 2
    assert out.stdout == ""
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "bad.wav" in lines[0]
    assert "Traceback" not in out.stderr


def test_missing_file_is_bad_input(tmp_path: Path) -> None:
    out = run_cgvr("audio", "info", tmp_path / "nope.wav")
    assert out.returncode == 2 and out.stderr.startswith("error: ") and "no such file" in out.stderr


def test_failed_convert_leaves_no_output(tmp_path: Path) -> None:
    bad = tmp_path / "bad.wav"
    bad.write_text("not audio")
    dst = tmp_path / "out.wav"
    out = run_cgvr("audio", "convert", bad, "-o", dst)
    assert out.returncode == 2
    assert not dst.exists()


def test_debug_shows_the_traceback(tmp_path: Path) -> None:
    bad = tmp_path / "bad.wav"
    bad.write_text("not audio")
    out = run_cgvr("audio", "info", bad, "--debug")
    assert out.returncode == 2 and "Traceback" in out.stderr


def test_internal_failure_is_exit_1(monkeypatch: pytest.MonkeyPatch, capsys) -> None:
    import cgvr.core.cli as core_cli

    def boom(args):
        raise ZeroDivisionError("division by zero")

    monkeypatch.setattr(core_cli, "audio_info", lambda path: boom(None))
    assert main(["audio", "info", "x.wav"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: internal failure (ZeroDivisionError") and "--debug" in err


def test_motion_info_and_convert(tmp_path: Path, shared_data: Path) -> None:
    src = shared_data / "mocap" / "makehuman" / "walk1.bvh"
    out = run_cgvr("motion", "info", src, "--json", "--joints")
    assert out.returncode == 0, out.stderr
    info = json.loads(out.stdout)
    assert info["joints"] == 75 and info["root"] == "Root"
    assert info["joint_list"][1] == {"name": "Spine1", "parent": "Root"}
    dst = tmp_path / "walk.bvh"
    out = run_cgvr("motion", "convert", src, "-o", dst, "--fps", "12")
    assert out.returncode == 0, out.stderr
    assert json.loads(run_cgvr("motion", "info", dst, "--json").stdout)["fps"] == pytest.approx(12)


def test_bad_bvh_gives_one_error_line(tmp_path: Path) -> None:
    bad = tmp_path / "broken.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n")
    dst = tmp_path / "o.glb"
    for args in (("motion", "info", bad), ("motion", "convert", bad, "-o", dst)):
        out = run_cgvr(*args)
        assert out.returncode == 2
        lines = out.stderr.strip().splitlines()
        assert len(lines) == 1, out.stderr
        assert lines[0].startswith("error: ") and "broken.bvh:4" in lines[0]
    assert not dst.exists()


def test_command_table_matches_what_each_package_registers() -> None:
    """COMMAND_PACKAGES (which lets a command import only its own package) names exactly the
    top-level commands each package's ``register`` adds: a stale table would slow a command
    down or, worse, send it to the wrong package."""
    import argparse

    from cgvr import cli

    registered: dict[str, str] = {}
    for module in cli.discover_command_modules():
        sub = argparse.ArgumentParser().add_subparsers()
        module.register(sub)
        package = module.__name__.split(".")[1]
        registered.update(dict.fromkeys(sub.choices, package))
    assert registered == cli.COMMAND_PACKAGES


def test_a_command_imports_only_its_own_package() -> None:
    """`cgvr audio info` must not import the systems (seconds of NumPy/SciPy/Numba/OpenCV)."""
    code = (
        "import sys; from cgvr.cli import main\n"
        "try:\n    main(['audio', '--help'])\nexcept SystemExit:\n    pass\n"
        "loaded = sorted({m.split('.')[1] for m in sys.modules if m.startswith('cgvr.')})\n"
        "print(' '.join(loaded), file=sys.stderr)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    loaded = done.stderr.strip().splitlines()[-1].split()
    assert set(loaded) <= {"core", "cli"}, loaded
    assert "usage: cgvr audio" in done.stdout
