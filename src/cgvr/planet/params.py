"""Planet parameters, checked the way the paper's Algorithms 1 and 2 require.

Algorithm 1: ``0 < R <= 1`` and ``0 < V <= 1``; Algorithm 2: ``N >= 1``. Levels are also
bounded by memory: :func:`estimate_bytes` gives the figure up front and :func:`check_memory`
refuses a build that would not fit, saying how much it needs.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

from cgvr.core.errors import InputError, TooLargeError

BASES = ("tetra", "icosa")
#: Faces of the base polyhedron (level 0).
BASE_FACES = {"tetra": 4, "icosa": 20}
#: Hard ceiling on levels (int32 face / vertex ids): tetra level 14 has 1.07e9 faces.
MAX_LEVELS = 13
#: Bytes per final face the fast build holds at its peak (faces, neighbours, edge labels,
#: vertices, and the parent level's arrays during the last step), measured in the benchmark.
BYTES_PER_FACE = 52


@dataclass(frozen=True)
class PlanetParams:
    """Levels ``N``, elevation variance ``V``, roughness ``R``, seed and base polyhedron."""

    levels: int = 6
    variance: float = 0.1
    roughness: float = 0.65
    seed: int = 1
    base: str = "tetra"

    def __post_init__(self) -> None:
        check_params(self.levels, self.variance, self.roughness, self.seed, self.base)

    @property
    def faces(self) -> int:
        return face_count(self.levels, self.base)

    @property
    def vertices(self) -> int:
        return vertex_count(self.levels, self.base)


def face_count(levels: int, base: str = "tetra") -> int:
    """``F = 4 * 4^N`` for the tetrahedron, ``20 * 4^N`` for the icosahedron."""
    return BASE_FACES[base] * 4**levels


def vertex_count(levels: int, base: str = "tetra") -> int:
    """Euler: ``V = F/2 + 2`` for a closed triangle mesh of genus 0 (tetra: ``2*4^N + 2``)."""
    return face_count(levels, base) // 2 + 2


def _int_text(n: int) -> str:
    """``n`` for a message; a number too long to print (Python's int-to-str limit) by size."""
    if abs(n) < 10**30:
        return f"{n:,}" if abs(n) >= 10_000 else str(n)
    digits = int(abs(n).bit_length() * math.log10(2)) + 1
    return f"a {'negative ' if n < 0 else ''}number of about {digits:,} digits"


def _faces_text(levels: int, base: str) -> str:
    """The face count ``F0 * 4**levels``: exact when short, else as a power of ten."""
    if levels <= 40:
        return f"{face_count(levels, base):,} faces"
    if levels < 10**15:
        exponent = math.log10(BASE_FACES[base]) + levels * math.log10(4)
        whole = math.floor(exponent)
        mantissa = 10 ** (exponent - whole)
        return f"about {mantissa:.2f}·10^{whole:,} faces ({BASE_FACES[base]}·4^{_int_text(levels)})"
    return f"{BASE_FACES[base]}·4^levels faces"


def check_params(
    levels: object, variance: object, roughness: object, seed: object, base: object
) -> None:
    """Raise :class:`InputError` naming the first bad parameter and its allowed range."""
    if not isinstance(levels, int) or isinstance(levels, bool):
        raise InputError(f"levels must be an integer, got {levels!r}"[:300])
    if levels < 1:
        raise InputError(
            f"levels must be at least 1 (Algorithm 2 requires N >= 1), got {_int_text(levels)}"
        )
    if levels > MAX_LEVELS:
        raise TooLargeError(
            f"levels {_int_text(levels)} is beyond the supported maximum {MAX_LEVELS} "
            f"({_faces_text(levels, 'tetra')}); use {MAX_LEVELS} or fewer"
        )
    for name, value in (("variance", variance), ("roughness", roughness)):
        if not isinstance(value, int | float) or isinstance(value, bool):
            raise InputError(f"{name} must be a number in (0, 1], got {value!r}")
        if not (0.0 < float(value) <= 1.0):
            raise InputError(
                f"{name} must be in (0, 1] (Algorithm 1: 0 < R <= 1, 0 < V <= 1), got {value}"
            )
    if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed < 2**63:
        raise InputError(f"seed must be an integer in [0, 2^63), got {seed!r}")
    if base not in BASES:
        raise InputError(f"unknown base {base!r}: use one of {', '.join(BASES)}")


def check_water(percent: object) -> float:
    """Surface water in percent of the area: a number in [0, 100]."""
    if not isinstance(percent, int | float) or isinstance(percent, bool):
        raise InputError(f"water must be a percentage in [0, 100], got {percent!r}")
    value = float(percent)
    if not (0.0 <= value <= 100.0):
        raise InputError(f"water must be a percentage in [0, 100], got {percent}")
    return value


def estimate_bytes(levels: int, base: str = "tetra") -> int:
    """Peak memory of the fast build at ``levels`` (what :func:`check_memory` compares)."""
    return BYTES_PER_FACE * face_count(levels, base)


def available_bytes() -> int:
    """Memory the OS says it can give now (``MemAvailable``), else physical memory."""
    try:
        with Path("/proc/meminfo").open(encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError):
        return 1 << 62


def check_memory(levels: int, base: str = "tetra", *, extra_per_face: int = 0) -> int:
    """Refuse (``TooLargeError``) a build that would not fit in available memory; return bytes."""
    need = estimate_bytes(levels, base) + extra_per_face * face_count(levels, base)
    have = available_bytes()
    if need > 0.85 * have:
        raise TooLargeError(
            f"level {levels} ({base}) needs about {need / 2**30:.1f} GiB of memory "
            f"({face_count(levels, base):,} faces) but only {have / 2**30:.1f} GiB is available; "
            "use fewer levels or free memory"
        )
    return need


__all__ = [
    "BASES",
    "MAX_LEVELS",
    "PlanetParams",
    "available_bytes",
    "check_memory",
    "check_params",
    "check_water",
    "estimate_bytes",
    "face_count",
    "vertex_count",
]
