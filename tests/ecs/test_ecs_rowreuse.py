"""Row objects reused across a vectorized pass (Table.spare): the per-entity loop after the
pass sees the pass's writes, objects someone holds become live views, and a change of the
table's rows (create, delete, add, remove) gives fresh objects with the right values."""

from __future__ import annotations

import enum

import numpy as np

from cgvr.ecs import Vec, World, component


class Mode(enum.Enum):
    A = 1
    B = 2


@component(name="RRBody")
class Body:
    xy: Vec[2] = (0.0, 0.0)
    mass: float = 1.0
    mode: Mode = Mode.A
    on: bool = True


def loop_values(w: World) -> list[tuple[float, float, float, str, bool]]:
    return [
        (float(b.xy[0]), float(b.xy[1]), b.mass, b.mode.name, b.on)
        for _, b in w.get_component(Body)
    ]


def test_loop_after_a_vectorized_pass_sees_its_writes() -> None:
    w = World()
    ents = [w.create_entity(Body((i, -i), float(i))) for i in range(6)]
    for _, b in w.get_component(Body):  # a per-entity loop: row objects handed out
        b.xy += 1.0
        b.mass *= 2.0
    first = [b for _, b in w.get_component(Body)]
    ids = list(map(id, first))
    del first
    tick = w.advance_tick()
    for batch in w.query(Body).batches():  # the pass writes the columns
        cols = batch[Body]
        cols.mass += 0.5
        cols.xy[:, 1] = 9.0
        cols.mode[:] = 1  # Mode.B
        cols.on[2:] = False
    again = [b for _, b in w.get_component(Body)]
    # the same objects, refreshed; but the loop variable ``b`` still holds the last one: it
    # became a live view, and a new object took its place in the list
    assert list(map(id, again))[:5] == ids[:5] and id(again[5]) != ids[5]
    assert (b.mass, b.mode, b.on) == (10.5, Mode.B, False)
    assert loop_values(w) == [(i + 1.0, 9.0, 2.0 * i + 0.5, "B", i < 2) for i in range(6)]
    assert sorted(w.query(Body, changed=(Body,), since=tick).entities().tolist()) == ents
    held = again[3]
    del again
    for batch in w.query(Body).batches():
        batch[Body].mass[:] = 100.0
    assert held.mass == 100.0  # a held object became a live view of its row
    held.mass = 7.0
    assert w.component_for_entity(ents[3], Body).mass == 7.0


def test_a_change_of_rows_gives_fresh_objects() -> None:
    w = World()
    ents = [w.create_entity(Body((i, 0), 1.0)) for i in range(5)]
    for _, b in w.get_component(Body):
        b.xy[0] += 10.0
    w.delete_entity(ents[1], immediate=True)
    w.create_entity(Body((50.0, 0.0), 3.0))
    for batch in w.query(Body).batches():
        batch[Body].mass += 1.0
    got = {e: (float(b.xy[0]), b.mass) for e, b in w.get_component(Body)}
    want = {e: (10.0 + i, 2.0) for i, e in enumerate(ents) if i != 1}
    assert {e: v for e, v in got.items() if e in want} == want
    assert sorted(v for e, v in got.items() if e not in want) == [(50.0, 4.0)]
    col = np.concatenate([b.read(Body).xy[:, 0] for b in w.query(Body).batches()])
    assert sorted(col.tolist()) == sorted(v[0] for v in got.values())
