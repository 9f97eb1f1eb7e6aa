"""Alien Invasion's components (paper §2, Figs. 2-5): plain data, no behaviour, no references.

Every field is typed, so all of them are columnar (the move and collision systems are single
vectorized passes). They live in the game's own registry, which its prefab file names.
"""

from __future__ import annotations

import enum

from cgvr.ecs.component import ComponentRegistry, component

GAME_REGISTRY = ComponentRegistry()


class Sprite(enum.Enum):
    """What the draw system blits (the paper's Drawable holds "the sprite to draw")."""

    SHIP = 0
    ALIEN_SQUID = 1
    ALIEN_CRAB = 2
    ALIEN_OCTOPUS = 3
    SHOT = 4
    ALIEN_SHOT = 5
    EXPLOSION = 6


class Team(enum.Enum):
    """Who a collider belongs to: shots only hit the other team."""

    PLAYER = 0
    ALIENS = 1


@component(registry=GAME_REGISTRY)
class Position:
    """Centre of the entity, in pixels."""

    x: float = 0.0
    y: float = 0.0


@component(registry=GAME_REGISTRY)
class Velocity:
    """Pixels per second (the paper's Fig. 2 component)."""

    x: float = 0.0
    y: float = 0.0


@component(registry=GAME_REGISTRY)
class Drawable:
    """The sprite to draw (the draw system reads it with the Position, Fig. 4)."""

    sprite: Sprite = Sprite.SHIP


@component(registry=GAME_REGISTRY, storage="sparse")
class UserMove:
    """Controlled by the keyboard (the user system runs first). Sparse-set storage: handing
    the ship over (the swap below) moves none of the ship's other components."""

    speed: float = 260.0


@component(registry=GAME_REGISTRY, storage="sparse")
class AIMove:
    """Controlled by the computer: swap it with UserMove to hand over the ship (§1.1)."""

    speed: float = 260.0


@component(registry=GAME_REGISTRY)
class Collider:
    """A circle that collides with the other team's colliders."""

    radius: float = 10.0
    team: Team = Team.ALIENS


@component(registry=GAME_REGISTRY)
class Health:
    hp: int = 1


@component(registry=GAME_REGISTRY)
class Damage:
    """What a shot takes away from what it hits."""

    amount: int = 1


@component(registry=GAME_REGISTRY)
class Weapon:
    """Fires shots of ``shot_speed`` (upwards for the player) every ``cooldown`` seconds."""

    cooldown: float = 0.35
    timer: float = 0.0
    shot_speed: float = 520.0
    firing: bool = False


@component(registry=GAME_REGISTRY)
class Alien:
    """Marches with the fleet; ``points`` go to the score when it is destroyed."""

    points: int = 10
    row: int = 0


@component(registry=GAME_REGISTRY)
class Ship:
    """The player's ship: invulnerable for ``shield`` seconds after a hit."""

    shield: float = 0.0


@component(registry=GAME_REGISTRY)
class Lifetime:
    """Deleted after ``seconds``."""

    seconds: float = 1.0


@component(registry=GAME_REGISTRY)
class Score:
    """The game's state, on one entity: the systems read and write it."""

    points: int = 0
    lives: int = 3
    aliens_destroyed: int = 0
    wave: int = 0
    shots_fired: int = 0
    game_over: bool = False
    ai_control: bool = False


__all__ = [
    "GAME_REGISTRY",
    "AIMove",
    "Alien",
    "Collider",
    "Damage",
    "Drawable",
    "Health",
    "Lifetime",
    "Position",
    "Score",
    "Ship",
    "Sprite",
    "Team",
    "UserMove",
    "Velocity",
    "Weapon",
]
