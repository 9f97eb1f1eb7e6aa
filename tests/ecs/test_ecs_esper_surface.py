"""cgvr.ecs.esper, the drop-in surface: plain classes in sparse sets by default (esper's
layout), one call per function, world contexts that every imported name follows."""

from __future__ import annotations

import uuid
from collections.abc import Iterator
from dataclasses import dataclass

import esper
import pytest

from cgvr.ecs import StaleEntityError, World, component
from cgvr.ecs import esper as cesper
from cgvr.ecs.esper import add_component, create_entity, get_components, remove_component


@dataclass
class Pos:
    x: float = 0.0


@dataclass
class Hit:
    n: int = 1


@component(name="SurfaceCol")
class Col:
    v: float = 0.0


@pytest.fixture
def ctx() -> Iterator[str]:
    name = f"surface-{uuid.uuid4().hex}"
    cesper.switch_world(name)
    yield name
    cesper.switch_world("default")
    cesper.delete_world(name)


def test_plain_classes_are_sparse_and_components_table_stored(ctx: str) -> None:
    w = cesper.world()
    assert w.plain_storage == "sparse"
    e = cesper.create_entity(Pos(1.0), Col(2.0))
    assert w.storage(Pos) == "sparse" and w.storage(Col) == "table"
    assert World().storage(Pos) == "table"  # the World's own default is unchanged
    assert cesper.component_for_entity(e, Pos).x == 1.0
    assert cesper.component_for_entity(e, Col).v == 2.0  # a live view of the column
    cesper.clear_database()
    assert cesper.world().plain_storage == "sparse"  # clearing keeps the layout


def test_imported_names_follow_switch_world(ctx: str) -> None:
    e = create_entity(Pos(3.0))
    other = f"surface-other-{uuid.uuid4().hex}"
    cesper.switch_world(other)
    try:
        assert get_components(Pos) == []  # the other world is empty ...
        f = create_entity(Pos(4.0), Hit())
        add_component(f, Hit(2))
        assert [c[0].x for _, c in get_components(Pos, Hit)] == [4.0]
    finally:
        cesper.switch_world(ctx)
        cesper.delete_world(other)
    assert [(x, c[0].x) for x, c in get_components(Pos)] == [(e, 3.0)]  # ... and this one kept
    assert remove_component(e, Pos).x == 3.0
    assert not cesper.has_component(e, Pos)


def test_views_and_processors_keep_their_own_world(ctx: str) -> None:
    e = cesper.create_entity(Col(1.0))
    view = cesper.component_for_entity(e, Col)
    seen: list[World] = []

    class P(cesper.Processor):
        def process(self) -> None:
            seen.append(self.world)

    cesper.add_processor(P())
    cesper.process()
    assert seen == [cesper.world()] and type(seen[0]) is World  # the owner, not the handle
    other = f"surface-view-{uuid.uuid4().hex}"
    cesper.switch_world(other)
    try:
        cesper.create_entity(Col(50.0), Pos())
        cesper.create_entity(Col(60.0))
        assert view.v == 1.0  # still reads the world it came from
        view.v = 5.0
    finally:
        cesper.switch_world(ctx)
        cesper.delete_world(other)
    assert cesper.component_for_entity(e, Col).v == 5.0


def test_same_answers_as_esper_for_toggled_plain_components(ctx: str) -> None:
    name = f"surface-esper-{uuid.uuid4().hex}"
    esper.switch_world(name)
    try:
        ours = [cesper.create_entity(Pos(float(i))) for i in range(40)]
        theirs = [esper.create_entity(Pos(float(i))) for i in range(40)]
        for api, ids in ((cesper, ours), (esper, theirs)):
            for i, e in enumerate(ids):
                if i % 3:
                    api.add_component(e, Hit(i))
            for i, e in enumerate(ids):
                if i % 3 == 1:
                    assert api.remove_component(e, Hit).n == i
            api.delete_entity(ids[2])
            api.process()
        got = sorted(c[1].n for _, c in cesper.get_components(Pos, Hit))
        assert got == sorted(c[1].n for _, c in esper.get_components(Pos, Hit)) != []
        assert (
            cesper.try_component(ours[1], Hit) is None
            and esper.try_component(theirs[1], Hit) is None
        )
        assert not cesper.entity_exists(ours[2]) and not esper.entity_exists(theirs[2])
        with pytest.raises(KeyError):
            cesper.remove_component(ours[1], Hit)
        with pytest.raises(KeyError):
            esper.remove_component(theirs[1], Hit)
    finally:
        esper.switch_world("default")
        esper.delete_world(name)


def test_bad_ids_on_the_fast_paths_are_clear_errors(ctx: str) -> None:
    e = cesper.create_entity(Pos())
    cesper.delete_entity(e, immediate=True)
    with pytest.raises(StaleEntityError, match="deleted"):
        cesper.add_component(e, Hit())
    with pytest.raises(StaleEntityError):
        cesper.remove_component(e, Pos)
    with pytest.raises(StaleEntityError):
        cesper.component_for_entity(e, Pos)
    f = cesper.create_entity(Pos())
    assert f & 0xFFFFFFFF == 1  # the freed slot, newer generation: True would alias id 1 ...
    with pytest.raises(StaleEntityError, match="not an entity id"):
        cesper.add_component(True, Hit())  # ... but a bool is not an id
    with pytest.raises(StaleEntityError):
        cesper.has_component(2.0, Pos)
