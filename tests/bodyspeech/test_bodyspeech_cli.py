"""`cgvr bodyspeech` and `cgvr bodyspeech-profile` as a user runs them: exit codes, files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import soundfile as sf
from bodyspeech_helpers import SAMPLE, gesture_available

from cgvr.cli import main
from cgvr.core.exchange.gltf import read_glb
from cgvr_testing import BENCH_KEYS, load_script, one_error
from cgvr_testing import run_cli as run

#: Until cgvr.gesture lands, the command runs face-only (the rest of the pipeline is the same).
GESTURES: list[str] = [] if gesture_available() else ["--no-gestures"]


def test_one_command_writes_glb_audio_and_side_outputs(capsys, sample_wav, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    (tmp_path / "t.txt").write_text(SAMPLE)
    out_glb = tmp_path / "talk.glb"
    out = run(capsys, "bodyspeech", sample_wav, "-t", tmp_path / "t.txt", "-o", out_glb,
              "--bvh", tmp_path / "t.bvh", "--face-csv", tmp_path / "f.csv",
              "--timeline", tmp_path / "t.json", "--plot", tmp_path / "t.png",
              "--gesture-emphasis", "0.3", "--face-emphasis", "0.2",
              "--json", *GESTURES)  # fmt: skip
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert doc["accents"] > 3 and doc["phones_source"] == "alignment"
    assert set(doc["timings"]) >= {"speech", "gesture", "face", "export"}
    for key in ("glb", "audio", "bvh", "face_csv", "timeline", "plot"):
        assert Path(doc["outputs"][key]).is_file(), key
    assert (tmp_path / "talk.wav").read_bytes() == sample_wav.read_bytes()
    glb = read_glb(out_glb)
    assert glb.animations[0].name == "bodyspeech"
    timeline = json.loads((tmp_path / "t.json").read_text())
    assert timeline["params"]["gesture_emphasis"] == 0.3
    header = (tmp_path / "f.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "time" and "jawOpen" in header
    assert (tmp_path / "t.png").read_bytes()[:4] == b"\x89PNG"


def test_default_output_name_next_to_the_working_folder(
    capsys, sample_wav, tmp_path, monkeypatch
) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.chdir(tmp_path)
    out = run(capsys, "bodyspeech", sample_wav, *GESTURES)
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "talk-bodyspeech.glb").is_file() and (
        tmp_path / "talk-bodyspeech.wav"
    ).is_file()
    assert "pitch accents" in out.stdout


def test_bad_input_is_one_error_and_exit_2(capsys, sample_wav, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    o = tmp_path / "o.glb"
    assert "AUDIO" in one_error(run(capsys, "bodyspeech", "-o", o))
    assert "no such file" in one_error(run(capsys, "bodyspeech", tmp_path / "no.wav", "-o", o))
    (tmp_path / "notes.wav").write_text("these are not sounds")
    one_error(run(capsys, "bodyspeech", tmp_path / "notes.wav", "-o", o))
    sf.write(tmp_path / "empty.wav", np.zeros(0), 16000)
    assert "empty" in one_error(run(capsys, "bodyspeech", tmp_path / "empty.wav", "-o", o))
    assert ".glb" in one_error(run(capsys, "bodyspeech", sample_wav, "-o", tmp_path / "o.obj"))
    assert "[-1, +1]" in one_error(
        run(capsys, "bodyspeech", sample_wav, "-o", o, "--face-emphasis", "2")
    )
    assert "strength_threshold" in one_error(
        run(capsys, "bodyspeech", sample_wav, "-o", o, "--strength-threshold", "-1")
    )
    (tmp_path / "latin1.txt").write_bytes("caf\xe9 cr\xe8me".encode("latin-1"))
    assert "UTF-8" in one_error(
        run(capsys, "bodyspeech", sample_wav, "-o", o, "-t", tmp_path / "latin1.txt")
    )
    assert "English" in one_error(
        run(capsys, "bodyspeech", sample_wav, "-o", o, "-t", "会说话的化身需要手势")
    )
    (tmp_path / "p.bsprofile").write_bytes(b"PK\x03\x04garbage")
    assert "profile" in one_error(
        run(capsys, "bodyspeech", sample_wav, "-o", o, "--profile", tmp_path / "p.bsprofile")
    )
    assert "does not exist" in one_error(
        run(capsys, "bodyspeech", sample_wav, "-o", tmp_path / "nodir" / "o.glb")
    )
    assert not o.exists()  # nothing half-written by any of these


def test_other_language_transcript_fails_or_falls_back(capsys, sample_wav, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    spanish = "el perro come la manzana roja todos los dias en la casa de mi abuela"
    o = tmp_path / "o.glb"
    msg = one_error(run(capsys, "bodyspeech", sample_wav, "-o", o, "-t", spanish, *GESTURES))
    assert "English" in msg and "--fallback-recognition" in msg
    out = run(capsys, "bodyspeech", sample_wav, "-o", o, "-t", spanish, "--fallback-recognition",
              "--json", *GESTURES)  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["phones_source"].startswith("recognition")


def test_profile_new_show_migrate(capsys, tmp_path: Path, sample_wav) -> None:  # type: ignore[no-untyped-def]
    from cgvr.face import default_profile_dict

    vis = default_profile_dict()
    vis["visemes"]["ae_ax_ah_aa"]["high"]["jawOpen"] = 1.0
    (tmp_path / "v.json").write_text(json.dumps(vis))
    p = tmp_path / "wide.bsprofile"
    out = run(
        capsys, "bodyspeech-profile", "new", "wide", "-o", p, "--visemes", tmp_path / "v.json"
    )
    assert out.returncode == 0, out.stderr
    out = run(capsys, "bodyspeech-profile", "show", p, "--json")
    doc = json.loads(out.stdout)
    assert doc["name"] == "wide" and doc["gesture"] == "default" and doc["revision"] == 1
    out = run(
        capsys,
        "bodyspeech-profile",
        "migrate",
        tmp_path / "v.json",
        "-o",
        tmp_path / "m.bsprofile",
        "--json",
    )
    assert out.returncode == 0 and json.loads(out.stdout)["migration"]
    out = run(
        capsys,
        "bodyspeech",
        sample_wav,
        "-o",
        tmp_path / "w.glb",
        "--profile",
        p,
        "--json",
        *GESTURES,
    )
    assert out.returncode == 0 and json.loads(out.stdout)["profile"] == "wide"
    assert "no spaces" in one_error(run(capsys, "bodyspeech-profile", "new", "my wide", "-o", p))
    assert ".bsprofile" in one_error(
        run(capsys, "bodyspeech-profile", "new", "x", "-o", tmp_path / "x.zip")
    )


def test_help_explains_with_examples(capsys) -> None:  # type: ignore[no-untyped-def]
    import pytest

    with pytest.raises(SystemExit) as exc:
        main(["bodyspeech", "--help"])
    out = capsys.readouterr().out
    assert exc.value.code == 0 and "examples:" in out and "--gesture-emphasis" in out
    with pytest.raises(SystemExit):
        main(["bodyspeech-profile", "new", "--help"])
    assert "--threshold" in capsys.readouterr().out


def test_benchmark_runs_at_a_tiny_size() -> None:
    """benchmarks/bodyspeech.py (its rows, new-process runs included) at 4 s of speech."""
    mod = load_script("benchmarks/bodyspeech.py")
    rows = mod.rows(4.0, first_run=False)  # (the first run builds the default graph: slow)
    assert all(set(r) == BENCH_KEYS and r["ours"] > 0 for r in rows)
    names = " ".join(r["figure"] for r in rows)
    assert "cold, new process" in names and "stage gesture (cold, new process)" in names
