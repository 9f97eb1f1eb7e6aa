"""Row objects reused across a vectorized pass (Table.spare): the per-entity loop after the
pass sees the pass's writes, objects someone holds become live views, and a change of the
table's rows (create, delete, add, remove) gives objects with the right values — the same
objects and row views again while the column buffers are the same, new ones for new rows."""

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


def test_objects_and_row_views_are_reused_after_rows_move_in_the_same_buffers() -> None:
    w = World()
    ents = [w.create_entity(Body((i, 0), float(i))) for i in range(10)]  # capacity 16
    first = {e: id(b) for e, b in w.get_component(Body)}
    w.delete_entity(ents[2], immediate=True)  # the last row moves into row 2
    w.delete_entity(ents[5], immediate=True)
    new = [w.create_entity(Body((100 + i, 0), -1.0)) for i in range(4)]  # still 16 rows
    rows = w.get_component(Body)
    assert len({id(b) for _, b in rows} & set(first.values())) >= 7  # reused, not remade
    for e, b in rows:  # each object answers for its own entity's row
        b.xy[1] = float(e)  # in place: the row view
        b.mass += 0.5
    del rows, b
    live = [e for e in ents if e not in (ents[2], ents[5])] + new
    for e in live:
        c = w.component_for_entity(e, Body)
        assert c.xy[1] == float(e)
        i = ents.index(e) if e in ents else None
        assert c.mass == (float(i) + 0.5 if i is not None else -0.5)
        assert c.xy[0] == (float(i) if i is not None else 100.0 + new.index(e))
    w.create_entities(20, Body())  # the buffers grow: fresh objects and views
    assert sorted(c.xy[1] for _, c in w.get_component(Body))[-len(live) :] == sorted(
        float(e) for e in live
    )
