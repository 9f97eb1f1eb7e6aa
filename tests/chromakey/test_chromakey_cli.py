"""`cgvr chromakey ...` as a user runs it: results, files, exit codes, one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cgvr.chromakey.media import open_video, read_image
from cgvr.cli import main


def run(capsys: pytest.CaptureFixture[str], *args: object) -> tuple[int, str, str]:
    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_artworks_lists_the_catalogue(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "chromakey", "artworks", "--json")
    assert code == 0
    ids = [a["id"] for a in json.loads(out)]
    assert ids == ["henry-viii", "great-wave"]


def test_sample_matte_and_composite_an_image(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    sample, truth = tmp_path / "visitor.png", tmp_path / "truth.png"
    code, _, _ = run(
        capsys, "chromakey", "sample", "-o", sample, "--size", "640x360", "--alpha", truth
    )
    assert code == 0 and read_image(sample).shape == (360, 640, 3)
    alpha = tmp_path / "alpha.png"
    code, out, _ = run(
        capsys, "chromakey", "matte", sample, "-o", alpha, "--rgba", tmp_path / "cut.png", "--json"
    )
    assert code == 0 and json.loads(out)["keyed"] is True
    ours = read_image(alpha)[..., 0] / 255.0
    true = read_image(truth)[..., 0] / 255.0
    assert np.abs(ours - true).mean() < 0.01
    out_png = tmp_path / "henry.png"
    code, out, _ = run(
        capsys,
        "chromakey",
        "composite",
        sample,
        "--artwork",
        "henry-viii",
        "--height",
        "174",
        "-o",
        out_png,
        "--json",
    )
    res = json.loads(out)
    assert code == 0 and res["height_source"] == "entered"
    assert res["placement"]["height_px"] == round(174 / 190 * 488)
    assert read_image(out_png).shape == (600, 341, 3)


def test_scale_prints_the_papers_proportion(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "chromakey", "scale", "--artwork", "great-wave", "--height", "174")
    assert code == 0 and "90 : 174 = 1 : 1.933" in out


def test_video_in_video_out(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    clip = tmp_path / "visitor.mp4"
    code, _, _ = run(
        capsys, "chromakey", "sample", "-o", clip, "--frames", "6", "--size", "320x240"
    )
    assert code == 0
    out = tmp_path / "wave.mp4"
    code, text, _ = run(
        capsys,
        "chromakey",
        "composite",
        clip,
        "--artwork",
        "great-wave",
        "--height",
        "180",
        "-o",
        out,
        "--json",
    )
    res = json.loads(text)
    assert code == 0 and res["frames"] == 6 and res["frames_with_visitor"] == 6
    info, frames = open_video(out)
    assert (info.width, info.height) == (1600, 1096) and len(list(frames)) == 6


def test_measured_height_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from cgvr.chromakey import synth
    from cgvr.chromakey.media import write_image
    from cgvr.chromakey.realsize import CameraCalibration, project_person

    cal = CameraCalibration(200, 15, 45)
    top, bottom = project_person(170, 350, 480, cal)
    v = synth.draw_visitor(640, 480, figure_height=bottom - top, feet_row=bottom, seed=4)
    write_image(tmp_path / "v.png", synth.green_screen(v.rgb, v.alpha))
    code, out, _ = run(
        capsys,
        "chromakey",
        "measure",
        tmp_path / "v.png",
        "--camera-height",
        "200",
        "--camera-pitch",
        "15",
        "--camera-vfov",
        "45",
        "--json",
    )
    m = json.loads(out)
    assert code == 0 and m["height_cm"] == pytest.approx(170, abs=max(2.5, 2 * m["error_cm"]))


def test_sample_as_a_calibrated_camera_sees_it_then_measured_composite(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cam = ["--camera-height", "210", "--camera-pitch", "15", "--camera-vfov", "45"]
    img = tmp_path / "cal.png"
    code, _, _ = run(
        capsys,
        "chromakey",
        "sample",
        "-o",
        img,
        "--size",
        "960x540",
        "--visitor-height",
        "181",
        *cam,
    )
    assert code == 0
    code, out, _ = run(
        capsys,
        "chromakey",
        "composite",
        img,
        "--artwork",
        "henry-viii",
        *cam,
        "-o",
        tmp_path / "me.png",
        "--json",
    )
    res = json.loads(out)
    assert code == 0 and res["height_source"] == "measured"
    assert res["height_cm"] == pytest.approx(181, abs=4)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ["composite", "{sample}", "--artwork", "henry-viii", "--height", "300", "-o", "{out}"],
            "enter your height again",
        ),
        (
            ["composite", "{sample}", "--artwork", "mona-lisa", "--height", "170", "-o", "{out}"],
            "no artwork",
        ),
        (["composite", "{sample}", "--artwork", "henry-viii", "-o", "{out}"], "height"),
        (
            ["composite", "{junk}", "--artwork", "henry-viii", "--height", "170", "-o", "{out}"],
            "cannot read this image",
        ),
        (
            [
                "composite",
                "{badvideo}",
                "--artwork",
                "henry-viii",
                "--height",
                "170",
                "-o",
                "{outmp4}",
            ],
            "cannot decode this video",
        ),
        (
            [
                "composite",
                "{sample}",
                "--artwork",
                "henry-viii",
                "--height",
                "170",
                "-o",
                "{outmp4}",
            ],
            "video input needs",
        ),
        (["matte", "{sample}", "-o", "{out}", "--key-color", "green"], "hex colour"),
        (["matte", "{sample}", "-o", "{out}", "--garbage", "1,2;3"], "X,Y"),
        (["matte", "{missing}", "-o", "{out}"], "no such file"),
        (["matte", "{sample}", "-o", "{out}", "--plate-every", "0"], "plate_every 0"),
        (["sample", "-o", "{out}", "--size", "huge"], "WIDTHxHEIGHT"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], message: str
) -> None:
    sample = tmp_path / "s.png"
    main(["chromakey", "sample", "-o", str(sample), "--size", "160x120"])
    (tmp_path / "junk.png").write_bytes(b"not an image at all")
    (tmp_path / "bad.mp4").write_bytes(b"\x00\x00\x00\x18ftypmp42" + b"\x00" * 100)
    capsys.readouterr()
    subst = {
        "sample": sample,
        "out": tmp_path / "o.png",
        "outmp4": tmp_path / "o.mp4",
        "junk": tmp_path / "junk.png",
        "badvideo": tmp_path / "bad.mp4",
        "missing": tmp_path / "nope.png",
    }
    argv = ["chromakey", *(a.format(**subst) for a in args)]
    code, out, err = run(capsys, *argv)
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0]
    assert out == ""
    assert not (tmp_path / "o.png").exists() and not (tmp_path / "o.mp4").exists()
    assert not list(tmp_path.glob(".o.*"))  # no partial file left behind


def test_the_real_command_exits_2_on_a_bad_height(tmp_path: Path) -> None:
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "cgvr",
            "chromakey",
            "scale",
            "--artwork",
            "henry-viii",
            "--height",
            "20",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 2 and out.stderr.startswith("error: ")


def test_no_guided_turns_the_band_refinement_off(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from cgvr.chromakey import synth
    from cgvr.chromakey.keyer import KeySettings, key_frame
    from cgvr.chromakey.media import write_image

    v = synth.draw_visitor(320, 200, seed=4)
    frame = synth.green_screen(v.rgb, v.alpha, seed=4, jpeg=None)
    sample = tmp_path / "v.png"
    write_image(sample, frame)
    mattes = {}
    for flag in ((), ("--no-guided",)):
        out = tmp_path / f"alpha{len(flag)}.png"
        code, _, _ = run(capsys, "chromakey", "matte", sample, "-o", out, *flag)
        assert code == 0
        mattes[flag] = read_image(out)[..., 0].astype(int)
    for flag, guided in (((), True), (("--no-guided",), False)):
        want = np.round(key_frame(frame, KeySettings(guided=guided)).alpha * 255)
        assert np.abs(mattes[flag] - want).max() <= 1
    assert (mattes[()] != mattes[("--no-guided",)]).any()
