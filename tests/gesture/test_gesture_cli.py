"""`cgvr gesture ...` as a user runs it: outputs, round trips, the glTF validator, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cgvr.cli import main
from cgvr.core.exchange.bvh import read_bvh
from cgvr.core.exchange.gltf import read_glb
from cgvr.gesture import default_databases
from cgvr.gesture.annotate import write_annotation
from cgvr.gesture.export import write_gesture_bvh
from cgvr_testing import one_error
from cgvr_testing import run_cli as run


@pytest.fixture(scope="module")
def accents(tmp_path_factory) -> Path:  # type: ignore[no-untyped-def]
    p = tmp_path_factory.mktemp("acc") / "accents.json"
    p.write_text(json.dumps([[0.9, 0.4], [2.1, 0.9], [3.4, 0.6], [5.0, 0.3], [6.2, 1.0]]))
    return p


@pytest.fixture(scope="module")
def user_bvh(tmp_path_factory) -> Path:  # type: ignore[no-untyped-def]
    """A user's BVH database (the generated neutral clip written out) with no annotation."""
    d = tmp_path_factory.mktemp("db")
    db = default_databases()[0]
    p = d / "mine.bvh"
    write_gesture_bvh(p, db.motion)
    return p


def test_synth_bvh_round_trip_and_timeline(capsys, tmp_path: Path, accents: Path) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "a.bvh"
    tl = tmp_path / "a.json"
    r = run(
        capsys,
        "gesture",
        "synth",
        "--accents",
        accents,
        "--duration",
        "8",
        "-o",
        out,
        "--timeline",
        tl,
        "--plot",
        tmp_path / "a.png",
        "--json",
    )
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    assert res["gestures"] + res["skipped"] == 5 and res["frames"] == 240
    doc = json.loads(tl.read_text())
    for g in doc["gestures"]:
        for key in (
            "accent_time",
            "accent_strength",
            "apex_time",
            "gp",
            "case",
            "warp",
            "cost_smooth",
            "cost_emphasis",
            "cost_time",
        ):
            assert key in g
    m = read_bvh(out)
    assert m.num_frames == 240 and m.fps == pytest.approx(30.0, rel=1e-6)
    again = tmp_path / "b.bvh"
    write_gesture_bvh(again, m)
    assert again.read_bytes() == out.read_bytes()  # re-reads identically
    assert (tmp_path / "a.png").stat().st_size > 10_000


def test_synth_glb_drives_the_avatar_and_validates(
    capsys, tmp_path: Path, accents: Path, gltf_validate
) -> None:  # type: ignore[no-untyped-def]
    from cgvr.face.avatar import load_avatar

    out = tmp_path / "a.glb"
    r = run(capsys, "gesture", "synth", "--accents", accents, "--duration", "8", "-o", out)
    assert r.returncode == 0, r.stderr
    report = gltf_validate(out)
    assert report["numErrors"] == 0, report["messages"][:5]
    doc = read_glb(out)
    av = load_avatar()
    assert doc.meshes and doc.meshes[0].positions.shape == av.mesh.positions.shape
    assert doc.animations and doc.animations[0].name == "gestures"
    names = {doc.nodes[c.node].name for c in doc.animations[0].channels}
    assert {"LeftArm", "RightForeArm", "Head"} <= names


def test_annotate_graph_info_with_user_bvh(capsys, tmp_path: Path, user_bvh: Path) -> None:  # type: ignore[no-untyped-def]
    ann = tmp_path / "mine.gestures.json"
    r = run(
        capsys, "gesture", "annotate", user_bvh, "-o", ann, "--plot", tmp_path / "m.png", "--json"
    )
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    assert res["phrases"] >= 30 and res["phases"]["stroke"] == res["phrases"]
    doc = json.loads(ann.read_text())
    assert doc["frames"] == res["frames"] and doc["format"] == "cgvr-gestures"
    prof = tmp_path / "mine.gmg"
    r = run(
        capsys, "gesture", "graph", user_bvh, "-o", prof, "--plot", tmp_path / "g.png", "--json"
    )
    assert r.returncode == 0, r.stderr
    rep = json.loads(r.stdout)
    assert rep["gps_final"] > 20 and rep["edges_final"] > rep["gps_final"]
    r = run(capsys, "gesture", "info", prof, "--json")
    assert r.returncode == 0 and json.loads(r.stdout)["edges_final"] == rep["edges_final"]
    r = run(capsys, "gesture", "info")
    assert r.returncode == 0 and "Final GP" in r.stdout
    out = tmp_path / "u.bvh"
    r = run(
        capsys,
        "gesture",
        "synth",
        "--accents",
        json.dumps([[1.0, 0.5]]) and _write(tmp_path / "acc.json", [[1.0, 0.5], [2.5, 0.8]]),
        "--duration",
        "4",
        "--profile",
        prof,
        "-o",
        out,
    )
    assert r.returncode == 0, r.stderr
    assert read_bvh(out).num_frames == 120


def _write(p: Path, obj: object) -> Path:
    p.write_text(json.dumps(obj))
    return p


def test_synth_from_audio(capsys, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    import soundfile as sf

    from cgvr.speech import synthesize

    s = synthesize("We will win this, because we never give up.")
    wav = tmp_path / "talk.wav"
    sf.write(wav, s.audio, s.sample_rate)
    r = run(
        capsys,
        "gesture",
        "synth",
        wav,
        "-o",
        tmp_path / "t.bvh",
        "--timeline",
        tmp_path / "t.json",
        "--gesture-emphasis",
        "0.3",
        "--seed",
        "2",
    )
    assert r.returncode == 0, r.stderr
    doc = json.loads((tmp_path / "t.json").read_text())
    assert doc["params"]["gesture_emphasis"] == 0.3 and doc["params"]["seed"] == 2
    assert doc["duration"] == pytest.approx(len(s.audio) / s.sample_rate, abs=1e-3)


def test_bad_input(capsys, tmp_path: Path, user_bvh: Path, accents: Path) -> None:  # type: ignore[no-untyped-def]
    assert "no such file" in one_error(run(capsys, "gesture", "annotate", tmp_path / "no.bvh"))
    bad = _write(tmp_path / "bad.bvh", "HIERARCHY\nROOT x {")
    one_error(run(capsys, "gesture", "annotate", bad))
    assert ".json" in one_error(
        run(capsys, "gesture", "annotate", user_bvh, "-o", tmp_path / "x.txt")
    )
    assert "emphasis" in one_error(
        run(
            capsys,
            "gesture",
            "synth",
            "--accents",
            accents,
            "--duration",
            "5",
            "--gesture-emphasis",
            "3",
            "-o",
            tmp_path / "x.bvh",
        )
    )
    assert ".bvh or .glb" in one_error(
        run(
            capsys,
            "gesture",
            "synth",
            "--accents",
            accents,
            "--duration",
            "5",
            "-o",
            tmp_path / "x.fbx",
        )
    )
    assert "AUDIO" in one_error(run(capsys, "gesture", "synth", "-o", tmp_path / "x.bvh"))
    assert "--duration" in one_error(
        run(capsys, "gesture", "synth", "--accents", accents, "-o", tmp_path / "x.bvh")
    )
    junk = _write(tmp_path / "junk.gmg", "nope")
    assert "profile" in one_error(
        run(
            capsys,
            "gesture",
            "synth",
            "--accents",
            accents,
            "--duration",
            "5",
            "--profile",
            junk,
            "-o",
            tmp_path / "x.bvh",
        )
    )
    assert "--threshold" in one_error(
        run(
            capsys,
            "gesture",
            "graph",
            user_bvh,
            "-o",
            tmp_path / "e.gmg",
            "--threshold",
            "0.0000001",
        )
    )
    assert not (tmp_path / "e.gmg").exists()
    weights = _write(tmp_path / "w.json", {"Tail": 1})
    assert "Tail" in one_error(
        run(
            capsys,
            "gesture",
            "graph",
            user_bvh,
            "-o",
            tmp_path / "w.gmg",
            "--joint-weights",
            weights,
        )
    )
    # an annotation for another file
    db = default_databases()[0]
    wrong = tmp_path / "mine2.bvh"
    wrong.write_bytes(user_bvh.read_bytes())
    write_annotation(tmp_path / "mine2.gestures.json", db.phrases, db.motion.num_frames + 7, 30)
    assert "frames" in one_error(run(capsys, "gesture", "graph", wrong, "-o", tmp_path / "z.gmg"))
    bad_acc = _write(tmp_path / "acc_bad.json", {"nope": 1})
    assert "time, strength" in one_error(
        run(
            capsys,
            "gesture",
            "synth",
            "--accents",
            bad_acc,
            "--duration",
            "5",
            "-o",
            tmp_path / "x.bvh",
        )
    )
    # no partial outputs were left behind
    assert not list(tmp_path.glob("*.part")) and not (tmp_path / "x.bvh").exists()


def test_silent_audio_gives_rest_not_an_error(capsys, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    import soundfile as sf

    wav = tmp_path / "silence.wav"
    sf.write(wav, np.zeros(16000 * 2, dtype=np.float32), 16000)
    r = run(capsys, "gesture", "synth", wav, "-o", tmp_path / "s.bvh", "--json")
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    assert res["accents"] == 0 and res["gestures"] == 0 and res["frames"] == 60


def test_annotate_rest_frame(capsys, tmp_path: Path, user_bvh: Path) -> None:  # type: ignore[no-untyped-def]
    ann = tmp_path / "r.json"
    r = run(capsys, "gesture", "annotate", user_bvh, "-o", ann, "--rest-frame", "5")
    assert r.returncode == 0, r.stderr
    assert json.loads(ann.read_text())["rest_frame"] == 5
    assert "outside" in one_error(
        run(capsys, "gesture", "annotate", user_bvh, "-o", ann, "--rest-frame", "99999")
    )


def test_help_explains_with_examples(capsys) -> None:  # type: ignore[no-untyped-def]
    for cmd in ("annotate", "graph", "synth", "info"):
        with pytest.raises(SystemExit) as e:
            main(["gesture", cmd, "--help"])
        assert e.value.code == 0
        assert "examples:" in capsys.readouterr().out
    assert np.isfinite(1.0)


def test_annotate_to_csv_and_graph_from_it(capsys, tmp_path: Path, user_bvh: Path) -> None:  # type: ignore[no-untyped-def]
    """`annotate -o X.csv` writes the CSV; beside the BVH it is used like the JSON; a CSV that
    disagrees with the BVH is one clear error."""
    import shutil

    bvh = tmp_path / "talk.bvh"
    shutil.copy(user_bvh, bvh)
    csv_path = tmp_path / "talk.gestures.csv"
    r = run(capsys, "gesture", "annotate", bvh, "-o", csv_path, "--json")
    assert r.returncode == 0, r.stderr
    assert csv_path.read_text().count("\n") > 20 and ",stroke," in csv_path.read_text()
    r = run(capsys, "gesture", "graph", bvh, "-o", tmp_path / "t.gmg", "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["gps_final"] > 10 and "talk.gestures.csv" in r.stderr
    text = csv_path.read_text().replace("# frames: ", "# frames: 1")
    csv_path.write_text(text)
    err = one_error(run(capsys, "gesture", "graph", bvh, "-o", tmp_path / "u.gmg"))
    assert "frames but the BVH has" in err and not (tmp_path / "u.gmg").exists()
    csv_path.write_text("gesture_id,phase,start\n")
    assert "missing column" in one_error(
        run(capsys, "gesture", "graph", bvh, "-o", tmp_path / "u.gmg")
    )
    err = one_error(run(capsys, "gesture", "annotate", bvh, "-o", tmp_path / "x.txt"))
    assert ".json or .csv" in err
