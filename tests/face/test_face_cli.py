"""`cgvr lipsync` and `cgvr face ...` as a user runs them: exit codes, stdout, files."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from cgvr.face import default_profile_dict
from cgvr_testing import one_error
from cgvr_testing import run_cli as run


@pytest.fixture(scope="module")
def speech(shared_data: Path) -> tuple[Path, Path]:
    d = shared_data / "speech"
    return d / "LJ050-0276.wav", d / "LJ050-0276.TextGrid"


def test_lipsync_tsv_to_stdout_from_textgrid(capsys, speech) -> None:  # type: ignore[no-untyped-def]
    wav, tg = speech
    out = run(capsys, "lipsync", wav, "--textgrid", tg)
    assert out.returncode == 0, out.stderr
    rows = [ln.split("\t") for ln in out.stdout.splitlines()]
    assert rows[0][0] == "0.00" and rows[-1][1] == "X"
    assert {r[1] for r in rows} <= set("ABCDEFGHX")


def test_lipsync_every_format(capsys, speech, tmp_path: Path, gltf_validate) -> None:  # type: ignore[no-untyped-def]
    wav, tg = speech
    for ext in ("json", "xml", "dat", "csv", "glb"):
        target = tmp_path / f"out.{ext}"
        out = run(capsys, "lipsync", wav, "--textgrid", tg, "-o", target, "--json")
        assert out.returncode == 0, out.stderr
        doc = json.loads(out.stdout)
        assert doc["format"] == ext and doc["phones_source"] == "textgrid" and target.is_file()
    assert json.loads((tmp_path / "out.json").read_text())["mouthCues"]
    assert (tmp_path / "out.wav").is_file()  # the audio alongside the glb
    assert gltf_validate(tmp_path / "out.glb")["numErrors"] == 0


def test_lipsync_with_transcript_and_preview(capsys, shared_data: Path, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    d = shared_data / "speech"
    png = tmp_path / "p.png"
    wav, lab = d / "61-70968-0000.wav", d / "61-70968-0000.lab"
    opts = ["--json", "--face-emphasis", "0.5", "--method", "dominance", "--preview", png]
    out = run(capsys, "lipsync", wav, "-t", lab, *opts)
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert doc["phones_source"] == "alignment" and doc["emphatic_vowels"] >= 1
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_face_profile_and_visemes(capsys, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    prof = tmp_path / "p.json"
    assert run(capsys, "face", "profile", "-o", prof).returncode == 0
    assert json.loads(prof.read_text()) == json.loads(json.dumps(default_profile_dict()))
    sheet = tmp_path / "v.png"
    out = run(capsys, "face", "visemes", "--profile", prof, "-o", sheet, "--json")
    assert out.returncode == 0 and json.loads(out.stdout)["cells"] == 25


def test_bad_inputs_exit_2_with_one_message(capsys, speech, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    wav, tg = speech
    assert "no such" in one_error(run(capsys, "lipsync", tmp_path / "missing.wav"))
    notaudio = tmp_path / "x.wav"
    notaudio.write_text("hello")
    one_error(run(capsys, "lipsync", notaudio))
    assert "[-1, +1]" in one_error(run(capsys, "lipsync", wav, "--face-emphasis", "2"))
    assert "-o" in one_error(run(capsys, "lipsync", wav, "--format", "glb"))
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert "JSON" in one_error(run(capsys, "lipsync", wav, "--textgrid", tg, "--profile", bad))
    doc = default_profile_dict()
    doc["blendshapes"].append("noSuchMorph")
    extra = tmp_path / "extra.json"
    extra.write_text(json.dumps(doc))
    target = tmp_path / "o.glb"
    msg = one_error(run(capsys, "lipsync", wav, "--textgrid", tg, "--profile", extra, "-o", target))
    assert "noSuchMorph" in msg and not target.exists()
    notg = tmp_path / "words.TextGrid"
    notg.write_text(tg.read_text().replace('name = "phones"', 'name = "other"'))
    assert "phones" in one_error(run(capsys, "lipsync", wav, "--textgrid", notg))
    assert one_error(run(capsys, "lipsync"))
    empty = tmp_path / "empty.wav"
    import numpy as np
    import soundfile as sf

    sf.write(empty, np.zeros(0), 16000)
    assert "empty" in one_error(run(capsys, "lipsync", empty))


def test_silence_gives_rest(capsys, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    import numpy as np
    import soundfile as sf

    quiet = tmp_path / "quiet.wav"
    sf.write(quiet, np.zeros(16000 * 2), 16000)
    out = run(capsys, "lipsync", quiet, "--json")
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert [c["value"] for c in doc["mouth_cues"]] == ["X"] and doc["warnings"]


def test_real_subprocess_help() -> None:
    out = subprocess.run([sys.executable, "-m", "cgvr", "lipsync", "--help"],
                         capture_output=True, text=True, timeout=60)  # fmt: skip
    assert out.returncode == 0 and "Rhubarb" in out.stdout and "examples" in out.stdout
