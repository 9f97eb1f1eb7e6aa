"""The component types and values the ECS property tests run their random sequences over: two
columnar types, one with a `Vec[2]` field, one plain class (an object column, or a sparse set
with `plain_storage="sparse"`) and an int column; every 1- to 3-term query over them."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

from cgvr.ecs import Vec, component


@component(name="PropA")
class A:
    x: float = 0.0


@component(name="PropB")
class B:
    v: Vec[2] = (0.0, 0.0)


@dataclass
class C:
    """A plain class: an object column, or a sparse set with plain_storage="sparse"."""

    tag: str = "c"


@component(name="PropD")
class D:
    n: int = 0


TYPES = (A, B, C, D)
QUERIES = [q for r in (1, 2, 3) for q in itertools.combinations(TYPES, r)]


def make(t: type, k: int) -> object:
    """A value of type ``t`` that says which ``k`` made it."""
    if t is A:
        return A(float(k))
    if t is B:
        return B((float(k), -float(k)))
    if t is C:
        return C(f"c{k}")
    return D(k)
