"""One definition: each file job's single-file command and `cgvr batch` give identical outputs
for the same input and parameters (bytes, or the same JSON document less its timings), and the
command's options are the job's parameters, checked the same way."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cgvr.batch import run_batch
from cgvr.batch.registry import file_jobs
from cgvr.cli import build_parser, main
from cgvr.core.audio import save_audio
from cgvr.core.errors import InputError

TEXT = "hello there, how are you today"

#: job → the command line that runs it on one file (the converted commands).
COMMANDS = {
    "accents": ["speech", "accents"],
    "phones": ["speech", "phones"],
    "dae2json": ["dae2json"],
    "planet": ["planet", "build"],
    "lipsync": ["lipsync"],
    "bodyspeech": ["bodyspeech"],
    "chromakey": ["chromakey", "composite"],
    "ar-track": ["ar", "track"],
    "expression": ["expression", "classify"],
}
#: The parameters that choose which files the batch writes; the command names the files instead.
OUTPUT_PARAMS = {
    "planet": ("mesh", "maps", "render"),
    "bodyspeech": ("bvh", "face_csv", "timeline"),
    "ar-track": ("reference", "video"),  # REFERENCE is positional; -o names the video
    "expression": ("draw",),  # -o names the drawn picture
}


def _cli(capsys: pytest.CaptureFixture[str], *argv: str | Path) -> str:
    capsys.readouterr()
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    assert code == 0, out.err
    return out.out


def _batch(job: str, inp: Path, out: Path, params: dict[str, Any]) -> None:
    rep = run_batch(job, [str(inp)], out, params, workers=1)
    assert (rep.done, rep.failed) == (1, 0), rep.failures


def _untimed(doc: Any) -> Any:
    """A summary without what differs from run to run (timings) or names the files."""
    if isinstance(doc, dict):
        return {
            k: _untimed(v) for k, v in doc.items() if "seconds" not in k and k not in ("outputs",)
        }
    return doc


@pytest.fixture(scope="module")
def line(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from cgvr.speech import synthesize

    folder = tmp_path_factory.mktemp("line")
    syn = synthesize(TEXT)
    save_audio(folder / "line.wav", np.asarray(syn.audio), syn.sample_rate)
    return folder / "line.wav"


def test_each_command_is_built_from_its_job() -> None:
    """Every parameter of the job is an option of its command, with the job's default."""
    import importlib

    parser = build_parser(
        [
            importlib.import_module(f"cgvr.{m}.cli")
            for m in (
                "speech",
                "collada",
                "planet",
                "face",
                "bodyspeech",
                "chromakey",
                "ar",
                "expression",
            )
        ]
    )
    jobs = file_jobs()
    for job_name, argv in COMMANDS.items():
        job = jobs[job_name]
        sub = parser
        for word in argv:
            action = next(a for a in sub._actions if isinstance(a, argparse._SubParsersAction))
            sub = action.choices[word]
        options = {o for a in sub._actions for o in a.option_strings}
        assert sub.get_default("file_job") == job_name
        for p in job.params:
            if p.name in OUTPUT_PARAMS.get(job_name, ()):
                continue
            assert p.option in options, (job_name, p.name)
            if p.type is bool:
                assert "--no-" + p.option[2:] in options


def test_phones_and_accents(line: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    _batch("phones", line, out, {"transcript": TEXT})
    _cli(capsys, "speech", "phones", line, "-t", TEXT, "-o", tmp_path / "cli.TextGrid")
    doc = json.loads(_cli(capsys, "speech", "phones", line, "-t", TEXT, "--json"))
    assert doc == json.loads((out / "line.phones.json").read_text())
    assert (tmp_path / "cli.TextGrid").read_bytes() == (out / "line.TextGrid").read_bytes()
    _cli(capsys, "speech", "phones", line, "-t", TEXT, "-o", tmp_path / "cli.json")
    assert (tmp_path / "cli.json").read_bytes() == (out / "line.phones.json").read_bytes()

    params = {"transcript": TEXT, "min_gap": "0.2", "strength_threshold": "0.3"}
    out = tmp_path / "out2"
    _batch("accents", line, out, params)
    text = _cli(capsys, "speech", "accents", line, "-t", TEXT, "--min-gap", "0.2",
                "--strength-threshold", "0.3", "--json")  # fmt: skip
    assert text == (out / "line.accents.json").read_text()  # byte for byte


def test_lipsync(
    line: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch
) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "out"
    params = {"transcript": TEXT, "format": "json", "face_emphasis": "0.3", "seed": "4"}
    _batch("lipsync", line, out, params)
    monkeypatch.chdir(line.parent)  # the Rhubarb JSON names the sound file as given
    _cli(capsys, "lipsync", line.name, "-t", TEXT, "--face-emphasis", "0.3", "--seed", "4",
         "-o", tmp_path / "cli.json")  # fmt: skip
    assert (tmp_path / "cli.json").read_bytes() == (out / "line.lipsync.json").read_bytes()
    _batch("lipsync", line, out, {**params, "format": "glb", "model": "simple", "idle": "no"})
    _cli(capsys, "lipsync", line.name, "-t", TEXT, "--face-emphasis", "0.3", "--seed", "4",
         "--model", "simple", "--no-idle", "-o", tmp_path / "cli.glb")  # fmt: skip
    assert (tmp_path / "cli.glb").read_bytes() == (out / "line.glb").read_bytes()
    sound = line.read_bytes()
    assert (tmp_path / "cli.wav").read_bytes() == sound == (out / "line.wav").read_bytes()


def test_dae2json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from cgvr.collada.samples import tube_dae

    dae = tmp_path / "tube.dae"
    dae.write_bytes(tube_dae())
    out = tmp_path / "out"
    _batch("dae2json", dae, out, {"max_influences": "3", "fps": "12"})
    _cli(capsys, "dae2json", dae, "--max-influences", "3", "--fps", "12", "-o", tmp_path / "c.json")
    assert (tmp_path / "c.json").read_bytes() == (out / "tube.json").read_bytes()
    _batch("dae2json", dae, out, {"format": "glb"})
    _cli(capsys, "dae2json", dae, "-o", tmp_path / "c.glb")  # the format from the extension
    assert (tmp_path / "c.glb").read_bytes() == (out / "tube.glb").read_bytes()


def test_planet(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    palette = tmp_path / "pal.json"
    palette.write_text(json.dumps({"deep_water": [1, 0, 0]}))
    out = tmp_path / "out"
    common = {"levels": "3", "seed": "5", "map_width": "64", "render_size": "32", "yaw": "50",
              "ice_latitude": "60"}  # fmt: skip
    _batch("planet", palette, out, {**common, "mesh": "ply"})
    argv = [f"--{k.replace('_', '-')}={v}" for k, v in common.items()]
    c = tmp_path / "c"
    doc = json.loads(_cli(capsys, "planet", "build", "--palette", palette, *argv,
                          "-o", f"{c}.ply", "--heightmap", f"{c}.h.png", "--colormap",
                          f"{c}.c.png", "--render", f"{c}.r.png", "--json"))  # fmt: skip
    assert _untimed(doc) == _untimed(json.loads((out / "pal.planet.json").read_text()))
    for mine, theirs in (("ply", "ply"), ("h.png", "height.png"), ("c.png", "color.png"),
                         ("r.png", "render.png")):  # fmt: skip
        assert Path(f"{c}.{mine}").read_bytes() == (out / f"pal.{theirs}").read_bytes(), mine


def test_bad_parameters_read_the_same_in_both(line: Path, tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    """The command's check is the batch's (Param.parse): the same words, exit 2."""
    with pytest.raises(InputError, match=r"parameter min_gap.*below the minimum 0"):
        run_batch("accents", [str(line)], tmp_path / "o", {"min_gap": "-1"})
    capsys.readouterr()
    assert main(["speech", "accents", str(line), "--min-gap", "-1"]) == 2
    err = capsys.readouterr().err
    assert "parameter min_gap (--min-gap): -1.0 is below the minimum 0" in err
    missing = tmp_path / "nope.txt"
    with pytest.raises(InputError, match="no such transcript file"):
        run_batch("phones", [str(line)], tmp_path / "o", {"transcript": str(missing)})
    assert main(["speech", "phones", str(line), "-t", str(missing)]) == 2
    assert "no such transcript file" in capsys.readouterr().err


def test_add_file_command_builds_and_checks_the_options(tmp_path: Path) -> None:
    """The builder itself on a job of its own: types, ranges, choices, bool switches with an
    extra spelling, text-or-file, and "not given" told apart from "given the default"."""
    from cgvr.core.command import ArgumentParser
    from cgvr.core.filejobs import FileJob, Param, add_file_command, given

    job = FileJob("t", "a test job", lambda *a: [], (".txt",), (".out",), (
        Param("level", int, 3, "how much", minimum=1, maximum=5),
        Param("mode", str, "a", "which", choices=("a", "b")),
        Param("loud", bool, True, "be loud"),
        Param("text", str, "", "text or a file of it", text_or_file=True),
    ))  # fmt: skip
    seen: dict[str, Any] = {}

    def handler(args: argparse.Namespace, params: dict[str, Any]) -> None:
        seen.update(params=params, given={p.name for p in job.params if given(args, p.name)})

    parser = ArgumentParser(prog="t")
    sub = parser.add_subparsers()
    add_file_command(sub, job, handler, flags={"level": ("-l",)}, negations={"loud": "--quiet"})
    add_file_command(sub, job, lambda args, params: seen.update(input=args.input), name="opt",
                     input_optional=True)  # fmt: skip
    args = parser.parse_args(["opt"])
    args.handler(args)
    assert seen["input"] is None  # not a Path made of argparse's default
    args = parser.parse_args(["opt", "a.txt"])
    args.handler(args)
    assert seen["input"] == Path("a.txt")
    (tmp_path / "words.txt").write_text("hello there\n")

    def call(*argv: str) -> None:
        args = parser.parse_args(["t", "in.txt", *argv])
        args.handler(args)

    call("-l", "4", "--quiet", "--text", str(tmp_path / "words.txt"))
    assert seen["params"] == {"level": 4, "mode": "a", "loud": False, "text": "hello there"}
    assert seen["given"] == {"level", "loud", "text"}
    call("--level", "3")
    assert seen["given"] == {"level"} and seen["params"]["loud"] is True
    with pytest.raises(InputError, match=r"parameter level \(--level\): 9 is above the maximum 5"):
        call("--level", "9")
    with pytest.raises(InputError, match="no such text file"):
        call("--text", str(tmp_path / "missing.txt"))
    for bad in (["--mode", "c"], ["--level", "x"]):
        with pytest.raises(SystemExit):
            call(*bad)
    text = sub.choices["t"].format_help()
    assert "min 1, max 5" in text and "--no-loud" in text and "--quiet" in text


def test_bodyspeech(line: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    params = {"transcript": TEXT, "gesture_emphasis": "0.4", "seed": "3", "bvh": "yes",
              "timeline": "no"}  # fmt: skip
    _batch("bodyspeech", line, out, params)
    c = tmp_path / "c"
    _cli(capsys, "bodyspeech", line, "-t", TEXT, "--gesture-emphasis", "0.4", "--seed", "3",
         "-o", f"{c}.glb", "--bvh", f"{c}.bvh")  # fmt: skip
    assert Path(f"{c}.glb").read_bytes() == (out / "line.glb").read_bytes()
    assert Path(f"{c}.bvh").read_bytes() == (out / "line.bvh").read_bytes()
    assert Path(f"{c}.wav").read_bytes() == line.read_bytes() == (out / "line.wav").read_bytes()


def test_chromakey(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The keyer's options (``--no-guided`` among them) are the job's: the same composite."""
    photo, clip = tmp_path / "visitor.png", tmp_path / "visitor.mp4"
    _cli(capsys, "chromakey", "sample", "-o", photo, "--size", "320x240")
    _cli(capsys, "chromakey", "sample", "-o", clip, "--size", "160x120", "--frames", "3")
    out = tmp_path / "out"
    params = {"artwork": "great-wave", "height": "181", "anchor_x": "700", "erode": "1",
              "guided": "no", "despill": "max"}  # fmt: skip
    _batch("chromakey", photo, out, params)
    doc = json.loads(_cli(capsys, "chromakey", "composite", photo, "--artwork", "great-wave",
                          "--height", "181", "--anchor-x", "700", "--erode", "1", "--no-guided",
                          "--despill", "max", "-o", tmp_path / "c.png", "--json"))  # fmt: skip
    assert (tmp_path / "c.png").read_bytes() == (out / "visitor.composite.png").read_bytes()
    meta = json.loads((out / "visitor.composite.json").read_text())
    assert doc["placement"] == meta["placement"] and doc["height_cm"] == 181
    # the default keyer (guided) gives a different matte edge: the option is honoured
    _cli(capsys, "chromakey", "composite", photo, "--artwork", "great-wave", "--height", "181",
         "--anchor-x", "700", "--erode", "1", "--despill", "max",
         "-o", tmp_path / "g.png")  # fmt: skip
    assert (tmp_path / "g.png").read_bytes() != (tmp_path / "c.png").read_bytes()
    _batch("chromakey", clip, out, {"height": "170", "max_frames": "2", "temporal": "0.3"})
    _cli(capsys, "chromakey", "composite", clip, "--height", "170", "--max-frames", "2",
         "--temporal", "0.3", "-o", tmp_path / "c.mp4")  # fmt: skip
    assert (tmp_path / "c.mp4").read_bytes() == (out / "visitor.composite.mp4").read_bytes()


def _cli_fresh(*argv: str | Path) -> str:
    """The command in a process of its own, as a batch worker is one (spawned, native libraries
    single-threaded): for a system whose results depend on the process's history — the AR
    tracker's FLANN matcher is randomized k-d trees, shared by every match in a process."""
    import os
    import subprocess
    import sys

    from cgvr.batch.backends import THREAD_LIMITS

    env = {**os.environ, **THREAD_LIMITS}
    done = subprocess.run([sys.executable, "-m", "cgvr", *map(str, argv)], env=env,
                          capture_output=True, text=True, timeout=300)  # fmt: skip
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_ar_track(tmp_path: Path) -> None:
    """REFERENCE VIDEO on the command line, the reference a parameter in the batch: the same
    poses and annotated video, byte for byte."""
    import cv2

    from cgvr.ar.synth import poster, synthetic_sequence
    from cgvr.ar.video import write_video

    ref = poster()
    cv2.imwrite(str(tmp_path / "cover.png"), ref)
    seq = list(synthetic_sequence(ref, 6, (320, 240), max_tilt=30, occlusion=0.1))
    write_video(tmp_path / "clip.mp4", [f.image for f in seq], 30.0)
    out = tmp_path / "out"
    params = {"reference": str(tmp_path / "cover.png"), "object": "axes", "fov": "55",
              "redetect_every": "2", "filter": "no", "max_frames": "5"}  # fmt: skip
    _batch("ar-track", tmp_path / "clip.mp4", out, params)
    common = ["ar", "track", tmp_path / "cover.png", tmp_path / "clip.mp4", "--object", "axes",
              "--fov", "55", "--redetect-every", "2", "--max-frames", "5"]  # fmt: skip
    doc = json.loads(_cli_fresh(*common, "--no-filter", "-o", tmp_path / "c.mp4",
                                "--poses", tmp_path / "c.csv", "--json"))  # fmt: skip
    assert (tmp_path / "c.csv").read_bytes() == (out / "clip.poses.csv").read_bytes()
    assert (tmp_path / "c.mp4").read_bytes() == (out / "clip.ar.mp4").read_bytes()
    meta = json.loads((out / "clip.ar.json").read_text())
    plane = {k: v for k, v in doc["planes"][0].items() if k != "reference"}
    assert _untimed(plane) == _untimed({k: v for k, v in meta.items() if k in plane})
    assert doc["intrinsics"] == meta["intrinsics"] and plane["frames"] == 5
    # the filter option is honoured: the filtered poses differ
    _cli_fresh(*common, "-o", tmp_path / "f.mp4", "--poses", tmp_path / "f.csv")
    assert (tmp_path / "f.csv").read_bytes() != (tmp_path / "c.csv").read_bytes()


def test_expression(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The same faces, distances and drawn picture; the model options are the job's."""
    from cgvr.expression import sample_dir

    face = sorted(sample_dir().glob("*_0.jpg"))[3]
    out = tmp_path / "out"
    params = {"method": "weighted", "max_faces": "2", "draw": "yes"}
    _batch("expression", face, out, params)
    doc = json.loads(_cli(capsys, "expression", "classify", face, "--method", "weighted",
                          "--max-faces", "2", "-o", tmp_path / "c.png", "--json"))  # fmt: skip
    stem = face.stem
    meta = json.loads((out / f"{stem}.expression.json").read_text())
    assert doc["faces"] == meta["faces"] and doc["size"] == meta["size"]
    assert doc["file"] == str(face) and meta["file"] == face.name
    assert (tmp_path / "c.png").read_bytes() == (out / f"{stem}.expression.png").read_bytes()
    plain = json.loads(_cli(capsys, "expression", "classify", face, "--json"))
    assert plain["faces"][0]["distances"] != doc["faces"][0]["distances"]  # weighted differs
    capsys.readouterr()
    assert main(["expression", "classify", str(face), "--max-faces", "0"]) == 2
    assert "parameter max_faces (--max-faces): 0 is below the minimum 1" in capsys.readouterr().err


def test_add_file_command_leading_positionals_and_many_inputs() -> None:
    """``leading``: a parameter as a positional before the input (REFERENCE VIDEO), required and
    checked by Param.parse; ``input_many``: zero or more inputs as a list of Paths."""
    from cgvr.core.command import ArgumentParser
    from cgvr.core.filejobs import FileJob, Param, add_file_command

    job = FileJob("t", "a test job", lambda *a: [], (".mp4",), (".out",), (
        Param("reference", str, "", "the reference"),
        Param("scale", float, 1.0, "how big", minimum=0.5),
        Param("count", int, 2, "how many"),
    ))  # fmt: skip
    seen: dict[str, Any] = {}

    def handler(args: argparse.Namespace, params: dict[str, Any]) -> None:
        seen.update(input=args.input, params=params)

    parser = ArgumentParser(prog="t")
    sub = parser.add_subparsers()
    add_file_command(sub, job, handler, leading=("reference",), input_optional=True)
    add_file_command(sub, job, handler, name="many", input_many=True)
    add_file_command(sub, job, handler, name="two", leading=("count", "scale"))

    def call(*argv: str) -> None:
        args = parser.parse_args(list(argv))
        args.handler(args)

    call("t", "ref.png", "clip.mp4", "--scale", "2")
    assert seen == {"input": Path("clip.mp4"),
                    "params": {"reference": "ref.png", "scale": 2.0, "count": 2}}  # fmt: skip
    call("t", "ref.png")
    assert seen["input"] is None and seen["params"]["reference"] == "ref.png"
    with pytest.raises(SystemExit):  # the leading positional is required
        call("t")
    opts = {o for a in sub.choices["t"]._actions for o in a.option_strings}
    assert "--reference" not in opts and "--scale" in opts
    call("two", "7", "0.75", "x.mp4")  # in the order given, typed by the job
    assert seen["params"] == {"reference": "", "scale": 0.75, "count": 7}
    with pytest.raises(InputError, match=r"parameter count \(--count\): expected a whole number"):
        call("two", "seven", "1", "x.mp4")
    with pytest.raises(InputError, match=r"below the minimum 0\.5"):
        call("two", "1", "0.1", "x.mp4")
    call("many", "a.mp4", "b.mp4", "--count", "3")
    assert seen["input"] == [Path("a.mp4"), Path("b.mp4")] and seen["params"]["count"] == 3
    call("many")
    assert seen["input"] == []
