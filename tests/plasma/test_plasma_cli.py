"""``cgvr plasma`` end to end: outputs, JSON, and bad input with exit code 2."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image


def cgvr(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "cgvr", "plasma", *args],
        capture_output=True,
        text=True,
        timeout=240,
    )


def test_run_writes_png_video_frames_and_states(tmp_path: Path) -> None:
    png = tmp_path / "last.png"
    r = cgvr(
        "run",
        "--n",
        "800",
        "--steps",
        "30",
        "--render",
        "charge",
        "-o",
        str(png),
        "--size",
        "160x120",
        "--state-out",
        str(tmp_path / "s.npz"),
        "--state-every",
        "10",
        "--frames",
        str(tmp_path / "frames"),
        "--every",
        "10",
        "--json",
    )
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["n"] == 800 and doc["steps"] == 30 and doc["device"] == "cpu"
    assert len(doc["kinetic"]) == len(doc["energy_steps"]) > 2
    assert Image.open(png).size == (160, 120)
    frames = sorted((tmp_path / "frames").glob("frame_*.png"))
    assert [f.name for f in frames] == [f"frame_{k:06d}.png" for k in (0, 10, 20, 30)]
    z = np.load(tmp_path / "s.npz")
    assert list(z["step"]) == [0, 10, 20, 30]
    assert z["positions"].shape == (4, 800, 3) and z["velocities"].shape == (4, 800, 3)
    assert np.linalg.norm(z["positions"], axis=2).max() <= 1.0

    mp4 = tmp_path / "run.mp4"
    r = cgvr(
        "run",
        "--n",
        "500",
        "--steps",
        "20",
        "--render",
        "sprite",
        "-o",
        str(mp4),
        "--size",
        "160x96",
        "--every",
        "5",
    )
    assert r.returncode == 0, r.stderr
    assert "ms/step" in r.stdout
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(mp4))
    meta = next(reader)
    assert tuple(meta["size"]) == (160, 96)
    assert sum(1 for _ in reader) == 5
    assert not list(tmp_path.glob(".*part*")) and not list(tmp_path.glob(".run.mp4*"))


def test_bench_json() -> None:
    r = cgvr("bench", "--sizes", "1024,4096", "--steps", "2", "--json")
    assert r.returncode == 0, r.stderr
    rows = json.loads(r.stdout)
    assert [row["n"] for row in rows] == [1024, 4096]
    assert rows[1]["paper_gtx680"] == 0.00348 and rows[0]["paper_gtx680"] is None
    assert all(row["seconds_per_step"] > 0 for row in rows)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["run", "--n", "0"], "positive integer"),
        (["run", "--n", "1000000000000"], "GiB"),
        (["run", "--n", "100", "--cutoff", "0"], "cutoff"),
        (["run", "--n", "100", "--cutoff", "-1"], "cutoff"),
        (["run", "--n", "100", "--device", "cuda"], "no CUDA GPU"),
        (["run", "--n", "100", "-o", "x.gif"], ".mp4"),
        (["run", "--n", "100", "-o", "/nonexistent/dir/x.mp4"], "does not exist"),
        (["run", "--n", "100", "--size", "big"], "WIDTHxHEIGHT"),
        (["run", "--n", "100", "--dt", "nan"], "dt"),
        (
            [
                "run",
                "--n",
                "3000",
                "--steps",
                "200",
                "--dt",
                "1",
                "--coulomb",
                "1",
                "--softening",
                "0",
                "--damping",
                "0",
            ],
            "diverged at step",
        ),
        (["bench", "--sizes", "a,b"], "integers"),
        (["run", "--n", "100", "--box", "1,1,1", "--cutoff", "0.6"], "half the periodic box"),
        (["run", "--n", "100", "--box", "1,1"], "three box lengths"),
        (["run", "--n", "100", "--box", "a,b,c"], "three box lengths"),
        (["run", "--n", "100", "--box", "1,-1,1"], "positive"),
        (["run", "--n", "100", "--skin", "-1"], "skin"),
        (["run", "--n", "100", "--algorithm", "magic"], "invalid choice"),
        (["run", "--n", "100", "--box", "2,2,2", "--device", "cuda"], "CPU only"),
    ],
)
def test_bad_input_exits_2(
    args: list[str], message: str, tmp_path: Path, monkeypatch, capsys
) -> None:
    from cgvr.cli import main
    from cgvr.plasma.pipeline import cuda_present

    if message in ("no CUDA GPU",) and cuda_present():
        pytest.skip("a GPU is present: --device cuda is valid here")
    monkeypatch.chdir(tmp_path)
    try:
        code = main(["plasma", *args])
    except SystemExit as exc:  # argparse usage errors
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2, err
    assert message in err
    assert "Traceback" not in err
    assert not list(tmp_path.iterdir())


def test_bad_input_in_a_real_process(tmp_path: Path) -> None:
    r = subprocess.run(
        [sys.executable, "-m", "cgvr", "plasma", "run", "--n", "0"],
        capture_output=True,
        text=True,
        timeout=240,
        cwd=tmp_path,
    )
    assert r.returncode == 2 and "positive integer" in r.stderr and "Traceback" not in r.stderr
    assert r.stdout == ""


def test_help_has_examples() -> None:
    r = cgvr("run", "--help")
    assert r.returncode == 0 and "examples:" in r.stdout and "--render" in r.stdout


def test_periodic_box_and_algorithm1_runs(tmp_path: Path) -> None:
    states = tmp_path / "box.npz"
    r = cgvr(
        "run", "--n", "600", "--steps", "20", "--box", "2,2,3", "--cutoff", "0.3",
        "--skin", "0.05", "--render", "sphere", "-o", str(tmp_path / "box.png"),
        "--size", "96x64", "--state-out", str(states), "--state-every", "10", "--json",
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["algorithm"] == "nlist" and doc["device"] == "cpu" and doc["mean_neighbours"] > 0
    z = np.load(states)
    assert z["positions"].shape == (3, 600, 3)
    assert list(z["param_box"]) == [2.0, 2.0, 3.0]
    # rows stay in the original particle order (charges never reshuffle between snapshots)
    assert z["charges"].shape == (600,)
    assert np.abs(z["positions"][1] - z["positions"][0]).max() < 0.5
    img = np.asarray(Image.open(tmp_path / "box.png"))
    assert img.shape == (64, 96, 3) and img.max() > 0
    r = cgvr("run", "--n", "400", "--steps", "5", "--algorithm", "cells", "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["algorithm"] == "cells"
