"""``cgvr game alien-invasion`` and ``cgvr ecs ...``: results on stdout, one-line errors, exit 2."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from cgvr.cli import main

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    try:
        code = main(list(argv))
    except SystemExit as exc:  # argparse usage errors
        code = int(exc.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


def test_headless_game_with_a_script_prints_one_json_summary(capsys, tmp_path: Path) -> None:
    script = tmp_path / "play.json"
    script.write_text(json.dumps([{"frame": 0, "keys": ["fire"]}, {"frame": 150, "keys": []}]))
    frames = tmp_path / "frames"
    frames.mkdir()
    code, out, err = run(
        capsys,
        "game",
        "alien-invasion",
        "--headless",
        "--script",
        str(script),
        "--seed",
        "2",
        "--frames-dir",
        str(frames),
        "--frame-every",
        "100",
        "--fire-rate",
        "0",
        "--json",
    )
    assert code == 0, err
    result = json.loads(out)
    assert result["frames"] == 210  # last script frame + 60
    assert result["aliens_destroyed"] > 0 and result["score"] >= 10 * result["aliens_destroyed"]
    assert result["lives"] == 3 and result["game_over"] is False
    assert sorted(p.name for p in frames.iterdir()) == result["frames_written"]


def test_headless_human_output_and_ai(capsys) -> None:
    code, out, _ = run(capsys, "game", "alien-invasion", "--headless", "--frames", "30", "--ai")
    assert code == 0
    assert "score: " in out and "game over: no" in out


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        ('[{"frame": 0, "keys": ["warp"]}]', "unknown key"),
        ("not json at all", "not valid JSON"),
        ("\xff\xfe", "not a UTF-8"),
    ],
)
def test_bad_scripts_exit_2_with_one_line(
    capsys, tmp_path: Path, content: str, needle: str
) -> None:
    f = tmp_path / "s.json"
    f.write_bytes(content.encode("latin-1") if content.startswith("\xff") else content.encode())
    code, out, err = run(capsys, "game", "alien-invasion", "--headless", "--script", str(f))
    assert code == 2 and out == ""
    assert err.startswith("error: ") and needle in err and err.count("\n") == 1


def test_other_bad_input(capsys, tmp_path: Path) -> None:
    code, _, err = run(capsys, "game", "alien-invasion", "--headless", "--script", "nope.json")
    assert code == 2 and "no such file" in err
    code, _, err = run(capsys, "game", "alien-invasion", "--script", "x.json")
    assert code == 2 and "--headless" in err
    code, _, err = run(
        capsys, "game", "alien-invasion", "--headless", "--frames-dir", str(tmp_path / "no")
    )
    assert code == 2 and "not a folder" in err
    code, _, err = run(capsys, "game", "alien-invasion", "--headless", "--frames", "0")
    assert code == 2 and "at least 1" in err
    code, _, err = run(capsys, "game", "alien-invasion", "--headless", "--fire-rate", "-3")
    assert code == 2 and "fire rate" in err


def test_interactive_loop_runs_under_the_dummy_driver(capsys) -> None:
    code, out, err = run(capsys, "game", "alien-invasion", "--frames", "3", "--json")
    assert code == 0, err
    assert json.loads(out)["frames"] == 3


def test_prefabs_command(capsys, tmp_path: Path) -> None:
    from cgvr.ecs.game.play import PREFABS

    code, out, _ = run(capsys, "ecs", "prefabs", str(PREFABS), "--json")
    assert code == 0
    prefabs = json.loads(out)["prefabs"]
    assert prefabs["alien_squid"]["Alien"]["points"] == 30
    assert prefabs["alien_squid"]["Collider"]["team"] == "ALIENS"  # inherited
    bad = tmp_path / "bad.toml"
    bad.write_text("[ufo]\nPosition = {}\nColider = { radius = 3.0 }\n")
    code, out, err = run(capsys, "ecs", "prefabs", str(bad))
    assert code == 2 and out == ""
    assert f"{bad}:3:" in err and "did you mean Collider" in err


def test_inspect_command(capsys) -> None:
    code, out, _ = run(capsys, "ecs", "inspect", "--frames", "20", "--json")
    assert code == 0
    stats = json.loads(out)
    names = [s["name"] for s in stats["systems"]]
    assert names[0] == "ControlSystem" and names[-1] == "DrawSystem"
    assert sum(a["entities"] for a in stats["archetypes"]) == stats["entities"]
    assert any("Alien" in a["components"] and a["entities"] == 55 for a in stats["archetypes"])
    pilots = {s["component"]: s["entities"] for s in stats["sparse"]}
    assert pilots.get("UserMove", 0) + pilots.get("AIMove", 0) == 1  # the ship's, sparse
    code, out, _ = run(capsys, "ecs", "inspect", "--frames", "5")
    assert code == 0 and "sparse sets (outside the archetypes):" in out


def test_help_has_examples(capsys) -> None:
    with pytest.raises(SystemExit):
        main(["game", "alien-invasion", "--help"])
    out = capsys.readouterr().out
    assert "examples:" in out and "--headless" in out and "UserMove" in out
