"""``cgvr ecs ...`` (prefab files, a world's inspector) and ``cgvr game alien-invasion``."""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

from cgvr.core.command import add_command, add_group, emit
from cgvr.core.errors import InputError
from cgvr.core.progress import progress_bar

GAME_DESCRIPTION = """\
Alien Invasion, the paper's Component-Entity-System demo (Ehrlich, §2 and Fig. 5): a 2-D
arcade shooter built only from components (Position, Velocity, Drawable, UserMove, AIMove,
Collider, Health, Weapon, Score, ...) and systems run by a system manager every 1/60 s tick.

Keys: left/right arrows move, space fires, A hands the ship to the computer and back (the
ship's UserMove component is swapped for an AIMove one), R restarts after game over, Esc quits.

Headless (no window; SDL's dummy drivers): --script plays a JSON list of
{"frame": n, "keys": ["left", "fire", ...]} entries (keys held from frame n until the next
entry; names: left, right, fire/space, ai/a, restart/r) and prints a summary: frames, score,
lives, aliens_destroyed, game_over. --frames-dir saves PNG frames.

examples:
  cgvr game alien-invasion                                  # play in a window
  cgvr game alien-invasion --headless --frames 1800 --ai --json
  cgvr game alien-invasion --headless --script play.json --seed 3 --frames-dir out/ --json
  cgvr game alien-invasion --prefabs my_aliens.toml         # a designer's entity types
"""

PREFABS_DESCRIPTION = """\
Check a prefab file (TOML or JSON: entity types as components and field values, with
`extends` for inheritance) against Alien Invasion's components and print each prefab's
resolved components. Mistakes are reported with file:line and exit code 2.

examples:
  cgvr ecs prefabs src/cgvr/ecs/game/prefabs.toml
  cgvr ecs prefabs my_aliens.toml --json
"""

INSPECT_DESCRIPTION = """\
Run Alien Invasion headless (the computer flies the ship) for some ticks and print what the
world holds: entities per archetype (component set), the sparse sets (components stored
outside the archetypes, such as the ship's UserMove/AIMove pilot) and each system's time in
the last tick.

examples:
  cgvr ecs inspect --frames 600
  cgvr ecs inspect --frames 120 --seed 4 --json
"""


def _positive(value: str) -> int:
    try:
        n = int(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{value!r} is not an integer") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"{n} must be at least 1")
    return n


def _config(args: argparse.Namespace) -> Any:
    from cgvr.ecs.game.play import GameConfig

    prefabs = None
    if args.prefabs is not None:
        prefabs = Path(args.prefabs)
    return GameConfig(
        seed=args.seed,
        lives=args.lives,
        alien_fire_rate=args.fire_rate,
        prefabs=prefabs,
        ai=args.ai,
    )


def run_game(args: argparse.Namespace) -> int:
    from cgvr.ecs.game.play import load_script, play, run_headless

    config = _config(args)
    if not args.headless and (args.script or args.frames_dir):
        raise InputError("--script and --frames-dir need --headless")
    if args.headless:
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
        os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
        script = load_script(args.script) if args.script else []
        frames = args.frames
        if frames is None:
            frames = (script[-1][0] + 60) if script else 600
        with progress_bar("playing") as bar:
            result = run_headless(
                config,
                script,
                frames,
                frames_dir=Path(args.frames_dir) if args.frames_dir else None,
                frame_every=args.frame_every,
                stop_on_game_over=args.stop_on_game_over,
                progress=bar,
            )
    else:
        result = play(config, max_frames=args.frames)

    def human() -> str:
        lines = [
            f"frames: {result['frames']}",
            f"score: {result['score']}",
            f"lives: {result['lives']}",
            f"aliens destroyed: {result['aliens_destroyed']} (wave {result['wave']})",
            f"game over: {'yes' if result['game_over'] else 'no'}",
        ]
        if "frames_written" in result:
            lines.append(f"frames written: {len(result['frames_written'])} to {args.frames_dir}")
        return "\n".join(lines)

    emit(args, result, human)
    return 0


def run_prefabs(args: argparse.Namespace) -> int:
    from cgvr.ecs.game.components import GAME_REGISTRY
    from cgvr.ecs.prefab import PrefabLibrary

    lib = PrefabLibrary(GAME_REGISTRY)
    names = lib.load(args.file)
    result = {
        "file": str(args.file),
        "prefabs": {
            n: {
                c: {k: _plain(v) for k, v in vals.items()}
                for c, vals in lib.prefabs[n].components.items()
            }
            for n in names
        },
    }

    def human() -> str:
        out = [f"{args.file}: {len(names)} prefab(s)"]
        for n in names:
            comps = lib.prefabs[n].components
            out.append(f"  {n}: " + ", ".join(comps))
        return "\n".join(out)

    emit(args, result, human)
    return 0


def _plain(v: Any) -> Any:
    import enum

    import numpy as np

    if isinstance(v, enum.Enum):
        return v.name
    if isinstance(v, np.ndarray):
        return v.tolist()
    return v


def run_inspect(args: argparse.Namespace) -> int:
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
    from cgvr.ecs.game.play import AlienInvasion, GameConfig

    game = AlienInvasion(GameConfig(seed=args.seed, ai=True), render=False)
    with progress_bar("running") as bar:
        for f in range(args.frames):
            game.step(frozenset())
            if f % 30 == 0:
                bar(f / args.frames, f"tick {f}")
    stats = game.world.stats()
    stats["game"] = game.summary()

    def human() -> str:
        out = [f"{stats['entities']} entities in {len(stats['archetypes'])} archetypes:"]
        for a in stats["archetypes"]:
            out.append(f"  {a['entities']:5d}  {' + '.join(a['components'])}")
        if stats["sparse"]:
            out.append("sparse sets (outside the archetypes):")
            for sp in stats["sparse"]:
                out.append(f"  {sp['entities']:5d}  {sp['component']}")
        out.append("systems (priority order, last tick):")
        for s in stats["systems"]:
            out.append(f"  {s['priority']:4d}  {s['name']:<18} {s['ms']:.3f} ms")
        return "\n".join(out)

    emit(args, stats, human)
    return 0


def doctor_checks() -> list[Any]:
    """pygame-ce (the game) and Numba (the kernels) for ``cgvr doctor``."""
    import importlib.util

    from cgvr.core.doctor import Check

    out = []
    for module, name, enables in (
        (
            "pygame",
            "pygame-ce",
            "cgvr game alien-invasion (window and headless), ECS studio frames",
        ),
        ("numba", "numba", "cgvr.ecs.kernels (compiled vectorized systems)"),
    ):
        found = importlib.util.find_spec(module) is not None
        out.append(Check(name, found, "installed" if found else "missing: run `uv sync`", enables))
    return out


def register(subparsers: argparse._SubParsersAction) -> None:
    ecs = add_group(
        subparsers,
        "ecs",
        help="Component-Entity-System runtime (paper 05): prefab files, world inspector",
    )
    p = add_command(
        ecs,
        "prefabs",
        run_prefabs,
        help="check a prefab file and list its entity types",
        description=PREFABS_DESCRIPTION,
    )
    p.add_argument("file", help="prefab file (.toml or .json)")
    p = add_command(
        ecs,
        "inspect",
        run_inspect,
        help="entities per archetype and system times of a game",
        description=INSPECT_DESCRIPTION,
    )
    p.add_argument("--frames", type=_positive, default=300, help="ticks to run")
    p.add_argument("--seed", type=int, default=0, help="random seed")

    game = add_group(subparsers, "game", help="demo games built on cgvr systems")
    g = add_command(
        game,
        "alien-invasion",
        run_game,
        help="the paper's Alien Invasion (window, or --headless with a key script)",
        description=GAME_DESCRIPTION,
    )
    g.add_argument("--headless", action="store_true", help="no window: SDL dummy drivers")
    g.add_argument("--script", metavar="FILE", help="JSON key script for --headless")
    g.add_argument("--seed", type=int, default=0, help="random seed (alien fire)")
    g.add_argument(
        "--frames",
        type=_positive,
        default=None,
        help="ticks to run (headless default: the script's last frame + 60, or 600)",
    )
    g.add_argument("--frames-dir", metavar="DIR", help="save PNG frames into this folder")
    g.add_argument("--frame-every", type=_positive, default=30, help="save every Nth frame")
    g.add_argument("--lives", type=_positive, default=3, help="lives at the start")
    g.add_argument("--fire-rate", type=float, default=0.8, help="alien shots per second (average)")
    g.add_argument("--ai", action="store_true", help="start with the computer flying the ship")
    g.add_argument("--prefabs", metavar="FILE", help="extra prefab file (TOML/JSON)")
    g.add_argument("--stop-on-game-over", action="store_true", help="headless: stop at game over")


__all__ = ["doctor_checks", "register"]
