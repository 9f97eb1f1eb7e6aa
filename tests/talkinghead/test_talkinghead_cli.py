"""`cgvr talk` and `cgvr talkinghead ...` as a user runs them: outputs, exit codes, messages."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from cgvr.cli import main
from cgvr.core.exchange.gltf import read_glb
from cgvr.talkinghead import POLLY_VISEMES
from cgvr_testing import one_error
from cgvr_testing import run_cli as run


def test_talk_writes_glb_wav_and_speech_marks(capsys, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    glb, wav, marks = tmp_path / "h.glb", tmp_path / "h.wav", tmp_path / "h.jsonl"
    out = run(
        capsys,
        "talk",
        "Hello there. Bob made a mistake!",
        "-o",
        glb,
        "--wav",
        wav,
        "--speech-marks",
        marks,
        "--json",
    )
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout)
    audio, rate = sf.read(wav)
    assert rate == 22050 and abs(len(audio) / rate - res["duration"]) < 0.01
    rows = [json.loads(line) for line in marks.read_text().splitlines()]
    assert [r["value"] for r in rows if r["type"] == "word"] == [
        "Hello",
        "there",
        "Bob",
        "made",
        "a",
        "mistake",
    ]
    assert {r["value"] for r in rows if r["type"] == "viseme"} <= set(POLLY_VISEMES)
    assert "p" in {r["value"] for r in rows if r["type"] == "viseme"}  # b, m of "Bob made"
    doc = read_glb(glb)
    anims = {a.name: a for a in doc.morph_animations}
    assert "talk" in anims
    w = anims["talk"].weights
    assert w.shape[0] > 30 and np.ptp(w) > 0.3  # the mouth moves


def test_talk_from_stdin_and_file(capsys, tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    import io

    monkeypatch.setattr("sys.stdin", io.StringIO("Read from standard input."))
    out = run(capsys, "talk", "-", "--wav", tmp_path / "a.wav")
    assert out.returncode == 0, out.stderr
    assert "wrote" in out.stdout
    f = tmp_path / "t.txt"
    f.write_text("From a file, with préférence.", encoding="utf-8")
    out = run(
        capsys,
        "talk",
        "--file",
        f,
        "--speech-marks",
        tmp_path / "m.jsonl",
        "--visemes",
        "preston-blair",
    )
    assert out.returncode == 0, out.stderr


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["talk", "", "--wav", "x.wav"], "empty"),
        (["talk", "😀🎉", "--wav", "x.wav"], "nothing in the text"),
        (["talk", "hi"], "choose an output"),
        (["talk", "hi", "--wav", "x.mp3"], ".wav"),
        (["talk", "hi", "--wav", "no/such/dir/x.wav"], "does not exist"),
        (["talk", "hi", "--wav", "x.wav", "--voice", "zz-bad voice"], "voice"),
        (["talk", "hi", "--wav", "x.wav", "--rate", "5"], "rate"),
        (["talk", "--file", "missing.txt", "--wav", "x.wav"], "no such text file"),
        (["talkinghead", "meta", "missing.dae"], "no such file"),
        (["talkinghead", "meta", "x.txt"], "no such file"),
    ],
)
def test_bad_input_one_message_exit_2(capsys, tmp_path: Path, monkeypatch, args, message) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.chdir(tmp_path)
    err = one_error(run(capsys, *args))
    assert message in err
    assert not list(tmp_path.glob("*.wav")) and not list(tmp_path.glob("*.part"))


def test_meta_base_diff_rebuild_info(capsys, tmp_path: Path, shared_data: Path) -> None:  # type: ignore[no-untyped-def]
    dae = (
        shared_data / "collada/khronos-cts/collada/library_controllers/controller/morph/"
        "morph_two_targets/morph_two_targets.dae"
    )
    b, v, full = tmp_path / "b.meta", tmp_path / "v.meta", tmp_path / "full.meta"
    assert run(capsys, "talkinghead", "meta", dae, "-o", b).returncode == 0
    out = run(
        capsys, "talkinghead", "meta", dae, "--morph", "cube2=1", "--base", b, "-o", v, "--json"
    )
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout)
    assert res["bytes"] < res["full_bytes"]
    assert run(capsys, "talkinghead", "rebuild", b, v, "-o", full).returncode == 0
    ref = tmp_path / "ref.meta"
    assert run(capsys, "talkinghead", "meta", dae, "--morph", "cube2=1", "-o", ref).returncode == 0
    assert full.read_text().splitlines()[1:] == ref.read_text().splitlines()[1:]
    out = run(capsys, "talkinghead", "info", v, "--base", b, "--json")
    assert json.loads(out.stdout)["objects"][0]["vertices"] == 12
    # a diff against the wrong base, a broken file, a bad --morph
    other = tmp_path / "other.meta"
    other.write_text(ref.read_text().replace("0f,1f,0f", "0f,2f,0f", 1))
    assert "made against" in one_error(run(capsys, "talkinghead", "rebuild", other, v, "-o", full))
    broken = tmp_path / "broken.meta"
    broken.write_text(b.read_text().replace("vertices:12", "vertices:13"))
    assert "line" in one_error(run(capsys, "talkinghead", "info", broken))
    assert "NAME=WEIGHT" in one_error(run(capsys, "talkinghead", "meta", dae, "--morph", "a=b"))
    assert "cube1" in one_error(run(capsys, "talkinghead", "meta", dae, "--morph", "nope=1"))


def test_help_has_examples(capsys) -> None:  # type: ignore[no-untyped-def]
    for args in (["talk", "--help"], ["talkinghead", "meta", "--help"]):
        with pytest.raises(SystemExit) as e:
            main(args)
        assert e.value.code == 0
        assert "examples:" in capsys.readouterr().out


def test_users_collada_head_with_its_own_profile(
    capsys, tmp_path: Path, shared_data: Path, gltf_validate
) -> None:  # type: ignore[no-untyped-def]
    from cgvr.face.profile import CATEGORY_NAMES

    dae = (
        shared_data / "collada/khronos-cts/collada/library_controllers/controller/morph/"
        "morph_two_targets/morph_two_targets.dae"
    )
    # the head's morphs are cube1/cube2: the profile maps every viseme onto them
    visemes = {c: {"neutral": {"cube1": 0.2 + 0.05 * k}} for k, c in enumerate(CATEGORY_NAMES)}
    visemes[CATEGORY_NAMES[0]] = {"neutral": {}}
    profile = tmp_path / "p.json"
    profile.write_text(json.dumps({"blendshapes": ["cube1", "cube2"], "visemes": visemes}))
    glb = tmp_path / "cube.glb"
    out = run(capsys, "talk", "Hello there.", "--head", dae, "--profile", profile, "-o", glb)
    assert out.returncode == 0, out.stderr
    report = gltf_validate(glb)
    assert report["numErrors"] == 0, report["messages"]
    doc = read_glb(glb)
    w = {a.name: a for a in doc.morph_animations}["talk"].weights
    assert w.shape[1] == 2 and w[:, 0].max() > 0.2 and np.all(w[:, 1] == 0)
    # the default profile names ARKit morphs this head lacks: refused with the names
    err = one_error(run(capsys, "talk", "Hi.", "--head", dae, "-o", glb))
    assert "jawOpen" in err


def test_default_head_glb_is_valid(capsys, tmp_path: Path, gltf_validate) -> None:  # type: ignore[no-untyped-def]
    glb = tmp_path / "h.glb"
    assert run(capsys, "talk", "Hi there.", "-o", glb).returncode == 0
    report = gltf_validate(glb)
    assert report["numErrors"] == 0, report["messages"]


def test_meta_file_head_speaks_with_its_variants(capsys, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    d = tmp_path / "head"
    out = run(capsys, "talkinghead", "head", "-o", d, "--variants", "blink,mouth_AI,mouth_MBP",
              "--json")  # fmt: skip
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout)
    assert res["files"]["blink"]["bytes"] < res["files"]["blink"]["full_bytes"]
    assert res["startup"]["background_base_ready_s"] <= res["startup"]["sequential_s"]
    glb = tmp_path / "m.glb"
    out = run(capsys, "talk", "Mama made a pie.", "--head", d / "base.meta", "--profile",
              d / "profile.json", "-o", glb)  # fmt: skip
    assert out.returncode == 0, out.stderr
    doc = read_glb(glb)
    names = [t.name for t in doc.meshes[0].morph_targets]
    assert set(names) == {"blink", "mouth_AI", "mouth_MBP"}
    w = {a.name: a for a in doc.morph_animations}["talk"].weights
    assert w[:, names.index("mouth_MBP")].max() > 0.5  # the closed lips of "Mama made"
    assert w[:, names.index("mouth_AI")].max() > 0.5
    assert "no default variant" in one_error(
        run(capsys, "talkinghead", "head", "-o", d, "--variants", "smile")
    )
