"""World's per-entity fast paths after the call-cost work: the World's slots (a world still
takes other attributes, weak references and subclasses), the sparse-first / table-second
lookup of add_component, the sparse remove that trusts set membership for liveness, and row
objects whose entity ids are reused when the same entities come back to the same rows."""

from __future__ import annotations

import weakref

import pytest

from cgvr.ecs import Vec, World, component
from cgvr.ecs import esper as cesper
from cgvr.ecs.errors import MissingComponentError, StaleEntityError


@component(name="CPBody")
class Body:
    xy: Vec[2] = (0.0, 0.0)
    mass: float = 1.0


class Tag:
    pass


class Sp:
    __ecs_storage__ = "sparse"

    def __init__(self, v: int = 0) -> None:
        self.v = v


def test_a_world_keeps_other_attributes_weak_references_and_subclasses() -> None:
    w = World()
    w.note = "mine"  # type: ignore[attr-defined]  # __dict__ stays for anything else
    assert w.note == "mine"  # type: ignore[attr-defined]
    assert weakref.ref(w)() is w

    class Counting(World):
        def __init__(self, **kwargs) -> None:  # type: ignore[no-untyped-def]
            super().__init__(**kwargs)
            self.adds = 0

        def add_component(self, entity, component, type_alias=None) -> None:  # type: ignore[override]
            self.adds += 1
            super().add_component(entity, component, type_alias)

    c = Counting()
    e = c.create_entity()
    c.add_component(e, Tag())
    c.add_component(e, Sp(3))
    assert c.adds == 2 and c.has_component(e, Tag) and c.component_for_entity(e, Sp).v == 3
    c.clear_database()  # re-runs __init__ over the slots
    assert c.get_entities() == [] and c.adds == 0
    e = c.create_entity(Sp(1))
    assert c.component_for_entity(e, Sp).v == 1


def test_table_and_sparse_adds_interleaved_land_in_their_storage() -> None:
    w = World()
    ents = [w.create_entity(Body((i, 0))) for i in range(6)]
    for i, e in enumerate(ents):
        w.add_component(e, Sp(i))
        if i % 2:
            w.add_component(e, Tag())
    w.add_component(ents[1], Sp(10))  # a replacement keeps its added tick, bumps changed
    assert w.storage(Sp) == "sparse" and w.storage(Tag) == "table"
    assert sorted(e for e, _ in w.get_components(Body, Tag)) == ents[1::2]
    assert {e: s.v for e, s in w.get_component(Sp)} == {
        e: (10 if i == 1 else i) for i, e in enumerate(ents)
    }
    assert w.remove_component(ents[1], Sp).v == 10
    with pytest.raises(MissingComponentError):
        w.remove_component(ents[1], Sp)


@pytest.mark.parametrize("api", ["world", "esper"])
def test_sparse_remove_refuses_dead_and_non_int_ids_and_serves_marked_ones(api: str) -> None:
    if api == "esper":
        cesper.switch_world("cp-test")
        w = cesper.world()
        remove = cesper.remove_component
    else:
        w = World()
        remove = w.remove_component
    try:
        a, b = w.create_entity(Sp(1)), w.create_entity(Sp(2))
        w.add_component(a, Sp(1))
        w.delete_entity(b)  # marked: alive until the next process / clear_dead_entities
        assert remove(b, Sp).v == 2
        w.add_component(b, Sp(5))
        w.delete_entity(b, immediate=True)
        with pytest.raises(StaleEntityError):  # its set lost it: the id check says why
            remove(b, Sp)
        with pytest.raises(StaleEntityError):  # True == 1 == a's id, but not an entity id
            remove(True, Sp)
        assert w.component_for_entity(a, Sp).v == 1  # ... so a kept its component
        assert remove(a, Sp).v == 1
        with pytest.raises(MissingComponentError):
            remove(a, Sp)
    finally:
        if api == "esper":
            cesper.switch_world("default")
            cesper.delete_world("cp-test")


def test_row_objects_follow_their_entities_when_rows_leave_and_come_back() -> None:
    w = World()
    ents = [w.create_entity(Body((i, 0), float(i))) for i in range(8)]
    for e in ents:
        w.add_component(e, Tag())

    def objects() -> dict[int, tuple[int, int, float, float]]:
        return {
            e: (id(b), b.entity, float(b.xy[0]), b.mass)
            for e, (b, _) in w.get_components(Body, Tag)
        }

    first = objects()
    assert all(v[1] == e for e, v in first.items())
    for order in (ents, ents[::-1], ents[3:] + ents[:3], ents[:5]):
        for e in ents:
            if w.has_component(e, Tag):
                w.remove_component(e, Tag)
        w.get_components(Body)  # the rows leave the Tag table
        for e in order:
            w.add_component(e, Tag())
        got = objects()
        assert sorted(got) == sorted(order)
        for e, (_, ent, x, m) in got.items():  # each object answers for its own entity
            i = ents.index(e)
            assert ent == e and x == float(i) and m == float(i)
        assert len({v[0] for v in got.values()} & {v[0] for v in first.values()}) >= 4
    for e, (b, _) in w.get_components(Body, Tag):  # and writes through them reach the row
        b.mass = 100.0 + e
    for e in ents[:5]:
        assert w.component_for_entity(e, Body).mass == 100.0 + e
