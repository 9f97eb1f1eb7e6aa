"""``cgvr planet ...`` end to end through the real entry point."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from cgvr.cli import main
from cgvr_testing import load_script


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_build_writes_every_output(tmp_path: Path, capsys, gltf_validate) -> None:
    code, out, err = run(
        capsys, "planet", "build", "--levels", "5", "--water", "71.113", "--variance", "0.1",
        "--roughness", "0.65", "--seed", "1", "-o", str(tmp_path / "p.glb"),
        "-o", str(tmp_path / "p.ply"),
        "--heightmap", str(tmp_path / "h.png"), "--colormap", str(tmp_path / "c.png"),
        "--map-width", "128", "--render", str(tmp_path / "v.png"), "--render-size", "64", "--json",
    )  # fmt: skip
    assert code == 0, err
    result = json.loads(out)
    assert result["faces"] == 4 * 4**5 and result["vertices"] == 2 * 4**5 + 2
    assert abs(result["water_percent"] - 71.113) < 0.1
    assert Image.open(tmp_path / "h.png").mode == "I;16"
    assert Image.open(tmp_path / "c.png").size == (128, 64)
    assert Image.open(tmp_path / "v.png").size == (64, 64)
    assert gltf_validate(tmp_path / "p.glb")["numErrors"] == 0


def test_same_seed_same_output_files(tmp_path: Path, capsys) -> None:
    for name in ("a", "b"):
        assert (
            run(
                capsys,
                "planet",
                "build",
                "-n",
                "3",
                "--seed",
                "5",
                "-o",
                str(tmp_path / f"{name}.ply"),
            )[0]
            == 0
        )
    assert (tmp_path / "a.ply").read_bytes() == (tmp_path / "b.ply").read_bytes()


def test_icosa_and_reference_builds(capsys) -> None:
    code, out, _ = run(capsys, "planet", "build", "-n", "3", "--base", "icosa", "--json")
    assert code == 0 and json.loads(out)["faces"] == 20 * 64
    code, out, _ = run(capsys, "planet", "build", "-n", "3", "--reference", "--json")
    assert code == 0 and json.loads(out)["vertices"] == 2 * 64 + 2


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--levels", "0"], "levels must be at least 1"),
        (["--roughness", "0"], "roughness must be in (0, 1]"),
        (["--variance", "2"], "variance must be in (0, 1]"),
        (["--water", "101"], "water must be a percentage in [0, 100]"),
        (["--water", "-1"], "water must be a percentage"),
        (["--base", "cube"], "unknown base 'cube'"),
        (["--heightmap", "h.png", "--map-width", "0"], "map width"),
        (["--heightmap", "h.png", "--map-width", "-64"], "map width"),
        (["-o", "planet.stl"], ".glb, .obj or .ply"),
        (["--levels", "40"], "beyond the supported maximum"),
        (["--levels", "abc"], "invalid int value"),
    ],
)
def test_bad_input_exits_2_with_one_message_and_no_file(
    tmp_path: Path, capsys, monkeypatch, argv, message
) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) if "abc" in argv else _Nothing():
        code, out, err = run(capsys, "planet", "build", "-n", "2", *argv)
        assert code == 2 and out == ""
        assert err.startswith("error:") and message in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


class _Nothing:
    def __enter__(self) -> None:
        return None

    def __exit__(self, *exc: object) -> bool:
        return False


def test_path_command(capsys) -> None:
    code, out, _ = run(capsys, "planet", "path", "CCLLL", "--json")
    assert code == 0
    r = json.loads(out)
    assert r["neighbours"]["left"]["path"] == "CRTTT" and r["index"] == 640
    code, out, _ = run(capsys, "planet", "path", "--index", "640", "--levels", "4")
    assert code == 0 and "CCLLL" in out
    code, _, err = run(capsys, "planet", "path", "CCXL")
    assert code == 2 and "L, T, C, R" in err


def test_info_states_memory_up_front(capsys) -> None:
    code, out, _ = run(capsys, "planet", "info", "--levels", "12", "--json")
    r = json.loads(out)
    assert code == 0 and r["faces"] == 67_108_864 and r["memory_bytes"] > 3 * 2**30


def test_simulate_writes_frames_and_gif(tmp_path: Path, capsys) -> None:
    code, out, err = run(
        capsys, "planet", "simulate", "-n", "4", "--water", "50", "--steps", "30", "--frames", "4",
        "-o", str(tmp_path / "s.npz"), "--gif", str(tmp_path / "s.gif"), "--size", "48", "--json",
    )  # fmt: skip
    assert code == 0, err
    r = json.loads(out)
    assert r["frames"] == 4 and len(r["totals"]["prey"]) == 4
    data = np.load(tmp_path / "s.npz")
    assert data["prey"].shape == (4, 4 * 4**4)
    gif = Image.open(tmp_path / "s.gif")
    assert gif.n_frames == 4
    code, _, err = run(capsys, "planet", "simulate", "-n", "3", "--steps", "0")
    assert code == 2 and "steps" in err


def test_benchmark_runs_at_a_tiny_size(capsys) -> None:
    bench = load_script("benchmarks/planet.py")
    assert (
        bench.main(
            [
                "--json",
                "--min-level",
                "3",
                "--max-level",
                "4",
                "--icosphere-max",
                "3",
                "--reference-budget",
                "0.5",
                "--uniformity-level",
                "4",
            ]
        )
        == 0
    )
    rows = json.loads(capsys.readouterr().out)
    assert {"figure", "unit", "ours", "anchor", "anchor_value", "ratio"} <= set(rows[0])
    water = next(r for r in rows if r["figure"].startswith("surface water"))
    assert water["ours"] < 0.5


def test_palette_file_edits_bands_and_bad_palettes_exit_2(tmp_path: Path, capsys) -> None:
    good = tmp_path / "pal.json"
    good.write_text(json.dumps({"deep_water": [1, 0, 0], "shallow_water": [1, 0, 0]}))
    out = tmp_path / "c.png"
    argv = ["planet", "build", "-n", "4", "--colormap", str(out), "--map-width", "64"]
    assert run(capsys, *argv, "--palette", str(good))[0] == 0
    rgb = np.asarray(Image.open(out).convert("RGB")).reshape(-1, 3)
    assert (rgb == [255, 0, 0]).all(axis=1).mean() > 0.5  # the seas are now red
    for text, message in (
        ("{not json", "not a JSON palette"),
        ('{"sky": [0, 0, 1]}', "unknown palette field"),
        ('{"beach": [2, 0, 0]}', "palette colour beach"),
        ('{"beach_height": "low"}', "must be numbers"),
        ("[1, 2]", "JSON object"),
    ):
        bad = tmp_path / "bad.json"
        bad.write_text(text)
        code, _, err = run(capsys, "planet", "build", "-n", "2", "--palette", str(bad))
        assert code == 2 and message in err, err
    code, _, err = run(capsys, "planet", "build", "-n", "2", "--palette", str(tmp_path / "no.json"))
    assert code == 2 and "does not exist" in err
