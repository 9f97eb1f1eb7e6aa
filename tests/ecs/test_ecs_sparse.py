"""Sparse-set storage (``storage="sparse"``): declarations, the per-entity API against esper,
no archetype move on add/remove, bulk calls against their per-entity equivalents, gathered
batches (writes scattered back, change ticks), observers, systems, bad input."""

from __future__ import annotations

import uuid
from dataclasses import dataclass

import esper
import numpy as np
import pytest

from cgvr.ecs import (
    ComponentTypeError,
    EcsError,
    MissingComponentError,
    StaleEntityError,
    System,
    Vec,
    World,
    component,
)
from cgvr.ecs.sparse import storage_of


@component(name="SPos")
class Pos:
    xy: Vec[2] = (0.0, 0.0)


@component(name="SVel")
class Vel:
    xy: Vec[2] = (0.0, 0.0)


@component(name="SFrozen", storage="sparse")
class Frozen:
    """A sparse tag (no fields)."""


@component(name="SHeat", storage="sparse")
class Heat:
    t: float = 0.0
    hot: bool = False


@dataclass
class Marked:
    __ecs_storage__ = "sparse"
    why: str = "?"


@dataclass
class Plain:
    n: int = 0


def test_declarations() -> None:
    assert storage_of(Frozen) == storage_of(Heat) == storage_of(Marked) == "sparse"
    assert storage_of(Pos) == storage_of(Plain) == "table"
    w = World()
    assert w.storage(Frozen) == w.storage(Heat) == w.storage(Marked) == "sparse"
    assert w.storage(Pos) == "table"
    w.set_storage(Plain, "sparse")  # per world, before its first use
    assert w.storage(Plain) == "sparse"
    assert World().storage(Plain) == "table"
    e = w.create_entity(Plain(1))
    assert w.stats()["archetypes"][0]["components"] == []  # not in the archetype
    with pytest.raises(EcsError, match="before its first use"):
        w.set_storage(Plain, "table")
    with pytest.raises(EcsError, match="'table' or 'sparse'"):
        w.set_storage(Pos, "dense")  # type: ignore[arg-type]
    with pytest.raises(ComponentTypeError, match="'table' or 'sparse'"):
        component(storage="hash")
    with pytest.raises(ComponentTypeError, match="no fields"):

        @component
        class NoFields:
            pass

    class Bad:
        __ecs_storage__ = "heap"

    with pytest.raises(ComponentTypeError, match="heap"):
        w.add_component(e, Bad())


def test_adding_and_removing_a_sparse_component_moves_no_row() -> None:
    w = World()
    ents = [w.create_entity(Pos((i, 0)), Vel((1, 1))) for i in range(50)]
    w.flush()
    loc = [(w._loc_t[e & 0xFFFFFFFF], w._loc_r[e & 0xFFFFFFFF]) for e in ents]
    held = w.component_for_entity(ents[7], Pos)
    epoch = w._epoch
    for e in ents[::2]:
        w.add_component(e, Frozen())
        w.add_component(e, Marked("x"))
    for e in ents[::4]:
        w.remove_component(e, Frozen)
    assert [(w._loc_t[e & 0xFFFFFFFF], w._loc_r[e & 0xFFFFFFFF]) for e in ents] == loc
    assert w._epoch == epoch  # nothing moved: held views need not re-locate
    st = w.stats()
    assert st["archetype_count"] == 2  # the empty root and {Pos, Vel}
    assert {s["component"]: s["entities"] for s in st["sparse"]} == {"SFrozen": 12, "Marked": 25}
    assert held.xy.tolist() == [7.0, 0.0]


def _script(api, ents: list[int]) -> list[object]:
    """The same per-entity calls on esper and on ours; what each returned or raised."""
    out: list[object] = []
    m1, m2 = Marked("a"), Marked("b")
    api.add_component(ents[0], m1)
    api.add_component(ents[1], m2)
    api.add_component(ents[0], m2)  # replaces
    out.append(api.component_for_entity(ents[0], Marked) is m2)
    out.append([api.has_component(e, Marked) for e in ents])
    out.append(sorted(ents.index(e) for e, _ in api.get_component(Marked)))
    out.append(sorted((ents.index(e), c.n) for e, (c, _) in api.get_components(Plain, Marked)))
    out.append(api.remove_component(ents[0], Marked) is m2)
    try:
        api.remove_component(ents[0], Marked)
    except KeyError:
        out.append("KeyError")
    try:
        api.component_for_entity(ents[2], Marked)
    except KeyError:
        out.append("KeyError")
    out.append(sorted(ents.index(e) for e, _ in api.get_component(Marked)))
    api.delete_entity(ents[1], immediate=True)
    out.append(sorted(ents.index(e) for e, _ in api.get_component(Marked)))
    return out


def test_per_entity_api_matches_esper() -> None:
    name = f"sparse-{uuid.uuid4().hex}"
    esper.switch_world(name)
    try:
        theirs = _script(esper, [esper.create_entity(Plain(i)) for i in range(4)])
    finally:
        esper.switch_world("default")
        esper.delete_world(name)
    w = World()
    ours = _script(w, [w.create_entity(Plain(i)) for i in range(4)])
    assert ours == theirs


def test_stale_ids_and_deletion() -> None:
    w = World()
    a = w.create_entity(Pos())
    w.add_component(a, Frozen())
    w.add_component(a, Heat(3.0))
    w.delete_entity(a, immediate=True)
    for call in (
        lambda: w.add_component(a, Frozen()),
        lambda: w.remove_component(a, Frozen),
        lambda: w.has_component(a, Heat),
        lambda: w.component_for_entity(a, Heat),
    ):
        with pytest.raises(StaleEntityError):
            call()
    b = w.create_entity(Pos())  # reuses a's slot: must not inherit its sparse components
    assert b & 0xFFFFFFFF == a & 0xFFFFFFFF and b != a
    assert not w.has_component(b, Frozen) and not w.has_component(b, Heat)
    assert w.query(Frozen).count() == 0 and w.get_component(Heat) == []
    with pytest.raises(MissingComponentError):
        w.remove_component(b, Heat)
    with pytest.raises(ComponentTypeError):
        w.add_component(b, Heat(t="hot"))  # type: ignore[arg-type]
    assert not w.has_component(b, Heat)


def test_columnar_sparse_views_follow_swaps_and_mark_changes() -> None:
    w = World()
    ents = [w.create_entity(Pos(), Heat(float(i))) for i in range(5)]
    views = [w.component_for_entity(e, Heat) for e in ents]
    w.remove_component(ents[0], Heat)  # the last row is swapped into row 0
    assert [v.t for v in views[1:]] == [1.0, 2.0, 3.0, 4.0]
    with pytest.raises(MissingComponentError):
        _ = views[0].t
    tick = w.advance_tick()
    views[3].t = 30.0
    views[3].hot = True
    changed = w.query(Heat, changed=(Heat,), since=tick).entities().tolist()
    assert changed == [ents[3]]
    assert w.component_for_entity(ents[3], Heat).value() == Heat(30.0, True)
    assert w.remove_component(ents[3], Heat) == Heat(30.0, True)  # a detached value


def test_gathered_batches_write_back_only_matching_rows() -> None:
    w = World()
    ents = w.create_entities(
        10, Pos(), Vel(), columns={Pos: {"xy": np.arange(20.0).reshape(10, 2)}}
    ).tolist()
    for e in ents[::3]:
        w.add_component(e, Heat(1.0))
    tick = w.advance_tick()
    for b in w.query(Pos, Heat).batches():
        assert b.rows is not None and len(b) == 4
        b[Pos].xy[:, 0] = -1.0
        b[Heat].t += 10.0
        assert b.read(Heat).t.flags.writeable is False
    xs = [w.component_for_entity(e, Pos).xy[0] for e in ents]
    assert xs == [-1.0 if i % 3 == 0 else 2.0 * i for i in range(10)]
    assert [w.component_for_entity(e, Heat).t for e in ents[::3]] == [11.0] * 4
    assert sorted(w.query(Pos, changed=(Pos,), since=tick).entities().tolist()) == ents[::3]
    assert sorted(w.query(Heat, changed=(Heat,), since=tick).entities().tolist()) == ents[::3]
    # without a sparse type: the other rows; optional: present() says which have it
    got = sorted(w.query(Pos, without=(Heat,)).entities().tolist())
    assert got == [e for i, e in enumerate(ents) if i % 3]
    for b in w.query(Pos, optional=(Heat,)).batches():
        assert b.rows is None  # every row: contiguous columns for the table part
        pres = b.present(Heat)
        assert pres.tolist() == [i % 3 == 0 for i in range(10)]
        assert b.read(Heat).t[pres].tolist() == [11.0] * 4


class Cool(System):
    requires = (Heat,)

    def process_batch(self, batch, dt: float) -> None:
        batch[Heat].t -= dt


class Thaw(System):
    requires = (Pos, Frozen)
    seen: list[int]

    def update(self, entity, components, dt: float) -> None:
        self.seen.append(entity)
        self.world.remove_component(entity, Frozen)  # buffered until the system ends
        assert self.world.has_component(entity, Frozen)


def test_systems_over_sparse_terms() -> None:
    w = World()
    a, b, c = (w.create_entity(Pos(), Heat(5.0)) for _ in range(3))
    w.add_component(a, Frozen())
    w.add_component(c, Frozen())
    thaw = Thaw()
    thaw.seen = []
    w.add_system(Cool(), priority=1)
    w.add_system(thaw)
    w.process(0.5)
    assert sorted(thaw.seen) == sorted([a, c])
    assert [w.component_for_entity(e, Heat).t for e in (a, b, c)] == [4.5] * 3
    assert w.query(Frozen).count() == 0
    w.process(0.5)
    assert sorted(thaw.seen) == sorted([a, c])  # nothing frozen any more


def test_observers_and_bulk_calls() -> None:
    w = World()
    log: list[tuple[str, int, object]] = []
    w.on_add(Frozen, lambda e, c: log.append(("add", e, type(c))))
    w.on_remove(Heat, lambda e, c: log.append(("remove", e, c.t)))
    ents = w.create_entities(6, Pos(), Heat(2.0), columns={Heat: {"t": np.arange(6.0)}})
    assert [w.component_for_entity(int(e), Heat).t for e in ents] == [0, 1, 2, 3, 4, 5]
    w.add_components(ents[:3], Frozen())
    assert [x[0] for x in log] == ["add"] * 3
    w.remove_components(ents[1:4], Heat)
    assert [x[2] for x in log[3:]] == [1.0, 2.0, 3.0]
    w.delete_entity(int(ents[5]), immediate=True)
    assert log[-1] == ("remove", int(ents[5]), 5.0)
    # the bulk calls agree with per-entity calls on another world
    ref = World()
    rents = [ref.create_entity(Pos(), Heat(float(i))) for i in range(6)]
    for e in rents[:3]:
        ref.add_component(e, Frozen())
    for e in rents[1:4]:
        ref.remove_component(e, Heat)
    ref.delete_entity(rents[5], immediate=True)
    for t in (Frozen, Heat):
        ours = [int(np.flatnonzero(ents == e)[0]) for e, _ in w.get_component(t)]
        theirs = [rents.index(e) for e, _ in ref.get_component(t)]
        assert sorted(ours) == sorted(theirs)
    w.add_components(ents[:2], Heat(9.0, True))  # one present (replaced), one new
    assert w.component_for_entity(int(ents[0]), Heat).value() == Heat(9.0, True)
    assert w.component_for_entity(int(ents[1]), Heat).value() == Heat(9.0, True)


def test_strict_world_takes_declared_sparse_tags() -> None:
    w = World(strict=True)
    e = w.create_entity(Pos())
    w.add_component(e, Frozen())
    assert w.has_component(e, Frozen)
    with pytest.raises(ComponentTypeError, match="strict"):
        w.add_component(e, Marked())


def test_in_place_vec_writes_through_live_views_are_changes() -> None:
    w = World()
    a, b = w.create_entity(Pos((0.0, 0.0))), w.create_entity(Pos((5.0, 5.0)))
    tick = w.advance_tick()
    view = w.component_for_entity(a, Pos)
    view.xy[0] += 1.0  # straight into the column: no setter sees it
    _ = w.component_for_entity(b, Pos).xy[1]  # a read alone is no change
    assert w.query(Pos, changed=(Pos,), since=tick).entities().tolist() == [a]
    tick = w.advance_tick()
    view.xy[1] = 7.0
    w.create_entity(Pos())  # rows may move in between: the view re-locates
    w.advance_tick()
    assert w.query(Pos, changed=(Pos,), since=tick).entities().tolist() != [b]
    assert a in w.query(Pos, changed=(Pos,), since=tick).entities().tolist()
    assert w.component_for_entity(a, Pos).xy.tolist() == [1.0, 7.0]


def test_prefabs_spawn_sparse_components() -> None:
    from cgvr.ecs import ComponentRegistry, PrefabError, PrefabLibrary

    reg = ComponentRegistry()
    reg.register(Pos)
    reg.register(Heat)
    lib = PrefabLibrary(reg)
    lib.loads("[lava]\nSPos = { xy = [1.0, 2.0] }\nSHeat = { t = 900.0, hot = true }\n")
    w = World()
    e = lib.spawn(w, "lava")
    assert w.component_for_entity(e, Heat).value() == Heat(900.0, True)
    assert w.stats()["sparse"] == [{"component": "SHeat", "entities": 1}]
    with pytest.raises(PrefabError, match="hott"):
        lib.loads("[bad]\nSHeat = { hott = 1.0 }\n", source="bad.toml")


def test_a_removal_leaves_no_live_ticks_behind() -> None:
    """The per-entity removal drops the object only (one dict operation, as esper); the
    ticks left behind never count: not for an optional term, not after a re-add, not once
    the entity is gone."""
    w = World()
    e = w.create_entity(Pos(), Marked("a"))
    f = w.create_entity(Pos())
    t0 = w.change_tick
    w.advance_tick()
    w.remove_component(e, Marked)
    for b in w.query(Pos, optional=(Marked,)).batches():
        assert not b.present(Marked).any()
        assert not b.added_mask(Marked, 0).any() and not b.changed_mask(Marked, 0).any()
    assert w.query(Marked, added=(Marked,), since=0).count() == 0
    w.advance_tick()
    w.add_component(e, Marked("b"))  # a new component: the new tick, not the old one
    assert w.query(Marked, added=(Marked,), since=t0).count() == 1
    assert w.query(Marked, added=(Marked,), since=w.change_tick).count() == 0
    store = w._sparse[Marked]
    w.remove_component(e, Marked)
    w.delete_entity(e, immediate=True)
    assert e not in store.ticks  # deleting the entity drops what its removal left
    w.add_component(f, Marked("c"))
    assert [x for x, _ in w.get_component(Marked)] == [f]


def test_plain_storage_sets_the_default_for_undeclared_plain_classes() -> None:
    @dataclass
    class Declared:
        __ecs_storage__ = "table"

    w = World(plain_storage="sparse")
    e = w.create_entity(Plain(1), Declared(), Pos((1, 2)))
    assert w.storage(Plain) == "sparse"  # undeclared plain class: the world's default
    assert w.storage(Declared) == "table"  # the class's own declaration wins
    assert w.storage(Pos) == "table"  # @component types keep their archetype columns
    assert w.storage(Frozen) == "sparse"
    assert World().storage(Plain) == "table"
    w.set_storage(Heat, "table")  # per-world declarations still apply before first use
    assert w.storage(Heat) == "table"
    w.clear_database()
    assert w.plain_storage == "sparse"
    assert not w.entity_exists(e)
    with pytest.raises(EcsError, match="plain_storage"):
        World(plain_storage="columns")  # type: ignore[arg-type]


def test_sparse_only_creation_is_staged_and_placed_in_creation_order() -> None:
    w = World(plain_storage="sparse")
    ids = [w.create_entity(Plain(i), Marked(str(i))) for i in range(5)]
    empty = w.create_entity()
    more = [w.create_entity(Plain(10 + i)) for i in range(3)]
    assert w.has_component(ids[0], Plain)  # a read of a sparse set needs no placement ...
    assert w._dirty
    assert w.get_entities() == [*ids, empty, *more]  # ... a structural read places them
    assert [c.n for _, c in w.get_component(Plain)] == [0, 1, 2, 3, 4, 10, 11, 12]
    assert [c.why for _, (_, c) in w.get_components(Plain, Marked)] == list("01234")
    w.delete_entity(ids[1], immediate=True)
    again = w.create_entity(Plain(99), Marked("x"))  # the freed slot, a newer generation
    assert again != ids[1] and w.component_for_entity(again, Plain).n == 99
    with pytest.raises(StaleEntityError):
        w.component_for_entity(ids[1], Plain)
