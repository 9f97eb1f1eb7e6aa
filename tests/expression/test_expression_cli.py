"""`cgvr expression ...` end to end, and every bad input: one message, exit 2, no output file."""

from __future__ import annotations

import json
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from cgvr.cli import main
from cgvr.expression import load_image, sample_dir


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(["expression", *argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def shots() -> list[Path]:
    return sorted(sample_dir().glob("*_0.jpg"))


def test_classify_image_json_and_annotated_output(capsys, tmp_path, shots) -> None:
    code, out, _ = run(capsys, "classify", str(shots[3]), "--json", "-o", str(tmp_path / "a.png"))
    assert code == 0
    doc = json.loads(out)
    face = doc["faces"][0]
    assert set(face) >= {"label", "distances", "landmarks", "confidence"}
    assert len(face["distances"]) == 7 and len(face["landmarks"]["points"]) == 68
    assert face["label"] == min(face["distances"], key=face["distances"].get)
    assert Image.open(tmp_path / "a.png").size == (256, 256)


def test_several_faces_one_result_each(capsys, tmp_path, shots) -> None:
    both = np.hstack([load_image(shots[0]), load_image(shots[20])])
    Image.fromarray(both).save(tmp_path / "two.png")
    code, out, _ = run(capsys, "classify", str(tmp_path / "two.png"), "--json")
    assert code == 0
    faces = json.loads(out)["faces"]
    assert len(faces) == 2
    xs = sorted(f["landmarks"]["box"][0] for f in faces)
    assert xs[0] < 256 <= xs[1]


def test_grey_and_cmyk_pictures_work(capsys, tmp_path, shots) -> None:
    img = Image.open(shots[5])
    img.convert("L").save(tmp_path / "grey.png")
    img.convert("CMYK").save(tmp_path / "cmyk.jpg")
    for name in ("grey.png", "cmyk.jpg"):
        code, out, _ = run(capsys, "classify", str(tmp_path / name), "--json")
        assert code == 0 and len(json.loads(out)["faces"]) == 1, name


def _huge_png(path: Path) -> None:
    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        )

    ihdr = struct.pack(">IIBBBBB", 20000, 20000, 8, 2, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IEND", b""))


def test_bad_pictures(capsys, tmp_path, shots) -> None:
    Image.new("RGB", (300, 300), (120, 130, 140)).save(tmp_path / "blank.png")
    Image.new("RGB", (12, 12)).save(tmp_path / "tiny.png")
    (tmp_path / "broken.jpg").write_bytes(shots[0].read_bytes()[:900])
    (tmp_path / "text.jpg").write_text("not a picture")
    _huge_png(tmp_path / "huge.png")
    cases = {
        "blank.png": "no face found",
        "tiny.png": "too small",
        "broken.jpg": "not a readable image",
        "text.jpg": "not a readable image",
        "huge.png": "too large",
        "missing.jpg": "no such file",
    }
    for name, msg in cases.items():
        out_png = tmp_path / f"out_{name}.png"
        code, _out, err = run(capsys, "classify", str(tmp_path / name), "-o", str(out_png))
        assert code == 2, name
        assert msg in err and "Traceback" not in err, (name, err)
        assert err.count("error:") == 1
        if name != "blank.png":
            assert not out_png.exists()


def test_train_evaluate_adapt_and_profile(capsys, tmp_path) -> None:
    tpl = tmp_path / "t.json"
    lin = tmp_path / "lin.json"
    code, out, _ = run(
        capsys,
        "train",
        str(sample_dir()),
        "-o",
        str(tpl),
        "--points",
        "full",
        "--weighted",
        "--linear",
        str(lin),
        "--json",
    )
    assert code == 0 and json.loads(out)["point_set"] == "full"
    code, out, _ = run(capsys, "evaluate", "--json", "--plot", str(tmp_path / "f.png"))
    ev = json.loads(out)
    assert code == 0 and len(ev["rates"]) == 7 and ev["faces"] > 30
    assert sum(ev["matches"].values()) + sum(ev["false_alarms"].values()) == ev["faces"]
    assert np.trace(np.array(ev["confusion"])) == sum(ev["matches"].values())
    assert (tmp_path / "f.png").stat().st_size > 10_000
    code, out, _ = run(capsys, "evaluate", str(sample_dir()), "--templates", str(tpl))
    assert code == 0 and "overall" in out and "rate" in out
    # a person's frames: a folder of <expression>/ sub-folders
    me = tmp_path / "me"
    for c in ("neutral", "happiness"):
        (me / c).mkdir(parents=True)
        for f in sorted(sample_dir().glob(f"id01000_{c}_*.jpg")):
            (me / c / f.name).write_bytes(f.read_bytes())
    prof = tmp_path / "me.json"
    code, out, _ = run(capsys, "adapt", str(me), "--templates", str(tpl), "-o", str(prof), "--json")
    assert code == 0 and json.loads(out)["frames"] == {"neutral": 2, "happiness": 2}
    code, out, _ = run(
        capsys,
        "classify",
        str(next(me.glob("happiness/*"))),
        "--templates",
        str(prof),
        "--points",
        "full",
        "--json",
    )
    assert code == 0
    # templates from another point set
    code, _, err = run(
        capsys,
        "classify",
        str(next(me.glob("happiness/*"))),
        "--templates",
        str(tpl),
        "--points",
        "basic",
    )
    assert code == 2 and "another point set" in err
    code, _, err = run(
        capsys,
        "classify",
        str(next(me.glob("happiness/*"))),
        "--method",
        "linear",
        "--model",
        str(lin),
        "--json",
    )
    assert code == 0


def test_bad_training_inputs(capsys, tmp_path) -> None:
    (tmp_path / "empty").mkdir()
    code, _, err = run(capsys, "train", str(tmp_path / "empty"), "-o", str(tmp_path / "t.json"))
    assert code == 2 and "sub-folders" in err and not (tmp_path / "t.json").exists()
    (tmp_path / "bored").mkdir()
    Image.new("RGB", (64, 64)).save(tmp_path / "bored" / "x.png")
    code, _, err = run(capsys, "train", str(tmp_path), "-o", str(tmp_path / "t.json"))
    assert code == 2 and "unknown expression" in err
    (tmp_path / "bad.csv").write_text("a,b\n1,2\n")
    code, _, err = run(capsys, "train", str(tmp_path / "bad.csv"), "-o", str(tmp_path / "t.json"))
    assert code == 2 and "'file' and 'expression'" in err
    (tmp_path / "t2.json").write_text('{"format": "cgvr-expression-templates", "version": 9}')
    code, _, err = run(
        capsys,
        "classify",
        str(sorted(sample_dir().glob("*.jpg"))[0]),
        "--templates",
        str(tmp_path / "t2.json"),
    )
    assert code == 2 and "version" in err


def test_video_csv_and_mp4(capsys, tmp_path, shots) -> None:
    from cgvr.expression.recognize import Mp4Writer, open_video

    w = Mp4Writer(tmp_path / "in.mp4", 256, 256, 10.0)
    for f in shots[:4]:
        for _ in range(3):
            w.write(load_image(f))
    w.close()
    code, out, _ = run(
        capsys,
        "classify",
        str(tmp_path / "in.mp4"),
        "-o",
        str(tmp_path / "out.mp4"),
        "--csv",
        str(tmp_path / "f.csv"),
        "--json",
    )
    assert code == 0
    res = json.loads(out)
    assert res["frames"] == 12 and res["frames_with_face"] >= 10
    lines = (tmp_path / "f.csv").read_text().splitlines()
    assert lines[0].startswith("frame,time,face,label,smoothed,confidence,d_anger")
    assert len(lines) == 13
    (w2, h2, _, _), frames = open_video(tmp_path / "out.mp4")
    assert (w2, h2) == (256, 256) and sum(1 for _ in frames) == 12
    (tmp_path / "bad.mp4").write_bytes(b"\x00\x00\x00\x18ftypmp42" + b"junk" * 50)
    code, _, err = run(
        capsys, "classify", str(tmp_path / "bad.mp4"), "-o", str(tmp_path / "o2.mp4")
    )
    assert code == 2 and "cannot decode" in err and not (tmp_path / "o2.mp4").exists()


def test_demo_runs_out_of_the_box(capsys) -> None:
    code, out, _ = run(capsys, "demo", "--json")
    doc = json.loads(out)
    assert code == 0 and set(doc["methods"]) == {"template", "weighted", "linear"}
    assert doc["methods"]["template"]["accuracy"] > 0.45
    ad = doc["adaptive_on_neutral"]
    assert set(ad["rates"]) == set(doc["methods"]["template"]["rates"])
    assert ad["faces"] == doc["test"] - 4  # one neutral calibration frame a held-out person


def test_evaluate_adaptive_on_neutral(capsys) -> None:
    code, out, _ = run(capsys, "evaluate", "--adapt-on", "neutral", "--json")
    doc = json.loads(out)
    assert code == 0 and "adapted on their first neutral frame" in doc["note"]
    assert doc["method"] == "template, adapted"
    code, _, err = run(capsys, "evaluate", "--adapt-on", "neutral", "--method", "linear")
    assert code == 2 and "adapts templates" in err
    code, _, err = run(capsys, "evaluate", "--adapt-on", "bored")
    assert code == 2 and "unknown expression" in err


def test_webcam_absent_is_a_clear_error(capsys) -> None:
    code, _, err = run(capsys, "classify", "--webcam", "57")
    assert code == 2 and "no camera 57" in err


def test_webcam_path_through_a_capture_source(capsys, tmp_path, shots) -> None:
    """No camera here: the --webcam code path (OpenCV VideoCapture → frames → smoothing → CSV /
    MP4) fed by a video file that OpenCV opens like a device; its per-frame labels agree with
    the video-file path's (imageio/ffmpeg decoding)."""
    import csv

    from cgvr.expression.recognize import Mp4Writer, open_video

    w = Mp4Writer(tmp_path / "cam.mp4", 256, 256, 10.0)
    for f in shots[:3]:
        for _ in range(3):
            w.write(load_image(f))
    w.close()
    code, out, err = run(
        capsys,
        "classify",
        "--webcam",
        str(tmp_path / "cam.mp4"),
        "--frames",
        "8",
        "--csv",
        str(tmp_path / "live.csv"),
        "-o",
        str(tmp_path / "live.mp4"),
        "--json",
    )
    assert code == 0, err
    res = json.loads(out)
    assert res["frames"] == 8 and res["frames_with_face"] >= 7
    live = list(csv.DictReader((tmp_path / "live.csv").open()))
    assert len(live) == 8
    (_, _, _, _), frames = open_video(tmp_path / "live.mp4")
    assert sum(1 for _ in frames) == 8
    code, _, _ = run(
        capsys, "classify", str(tmp_path / "cam.mp4"), "--csv", str(tmp_path / "f.csv")
    )
    assert code == 0
    ref = list(csv.DictReader((tmp_path / "f.csv").open()))[:8]
    same = sum(a["label"] == b["label"] for a, b in zip(live, ref, strict=True))
    assert same >= 6
    code, _, err = run(capsys, "classify", "--webcam", str(tmp_path / "nothing.mp4"))
    assert code == 2 and "cannot open the camera or stream" in err
