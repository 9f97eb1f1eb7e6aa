"""Random create/delete/add/remove/process sequences against esper itself and a brute-force
reference (a dict of sets): identical entity sets for every query after every step, including
changes made from inside a running system (esper's processor vs our buffered system)."""

from __future__ import annotations

import contextlib
import itertools
import os
import uuid
from collections.abc import Iterator

import esper
import numpy as np
import pytest
from ecs_prop_types import QUERIES, TYPES, A, B, C, D, make
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cgvr.ecs import StaleEntityError, World
from cgvr.ecs import esper as cesper

type_st = st.sampled_from(TYPES)
mask_st = st.integers(0, 15)
ent_st = st.integers(0, 1000)
inner_st = st.one_of(
    st.tuples(st.just("create"), mask_st),
    st.tuples(st.just("delete"), ent_st, st.booleans()),
    st.tuples(st.just("add"), ent_st, type_st),
    st.tuples(st.just("remove"), ent_st, type_st),
    st.tuples(st.just("iterate"), type_st, st.booleans()),
)
op_st = st.one_of(
    st.tuples(st.just("create"), mask_st),
    st.tuples(st.just("delete"), ent_st, st.booleans()),
    st.tuples(st.just("add"), ent_st, type_st),
    st.tuples(st.just("remove"), ent_st, type_st),
    st.tuples(st.just("process"), st.lists(inner_st, max_size=6)),
)


class Harness:
    """Runs each operation on our World, on esper and on the reference, then compares."""

    def __init__(self, world: World | None = None) -> None:
        self.world = World() if world is None else world
        self.ours: list[int] = []
        self.theirs: list[int] = []
        self.ref: dict[int, set[type]] = {}  # k -> types, for entities not yet destroyed
        self.marked: set[int] = set()
        self.inv_ours: dict[int, int] = {}
        self.inv_theirs: dict[int, int] = {}

    # -- one operation on all three ------------------------------------------------------------

    def create(self, mask: int) -> None:
        k = len(self.ours)
        comps = [t for i, t in enumerate(TYPES) if mask >> i & 1]
        e1 = self.world.create_entity(*[make(t, k) for t in comps])
        e2 = esper.create_entity(*[make(t, k) for t in comps])
        self.ours.append(e1)
        self.theirs.append(e2)
        self.inv_ours[e1] = k
        self.inv_theirs[e2] = k
        self.ref[k] = set(comps)

    def pick(self, i: int) -> int | None:
        return None if not self.ours else i % len(self.ours)

    def delete(self, k: int, immediate: bool) -> None:
        if k not in self.ref:  # destroyed: ours must refuse the stale id
            with pytest.raises(StaleEntityError):
                self.world.delete_entity(self.ours[k], immediate)
            return
        if immediate and k in self.marked:
            # esper 3 breaks here (its next process() raises KeyError on the entity it already
            # removed), so there is nothing to compare: deleting twice is tested on its own
            return
        self.world.delete_entity(self.ours[k], immediate)
        esper.delete_entity(self.theirs[k], immediate)
        if immediate:
            del self.ref[k]
            self.marked.discard(k)
        else:
            self.marked.add(k)

    def add(self, k: int, t: type) -> None:
        if k not in self.ref:
            with pytest.raises(StaleEntityError):
                self.world.add_component(self.ours[k], make(t, k))
            return
        self.world.add_component(self.ours[k], make(t, k + 1000))
        esper.add_component(self.theirs[k], make(t, k + 1000))
        self.ref[k].add(t)

    def remove(self, k: int, t: type) -> None:
        if k not in self.ref:
            with pytest.raises(StaleEntityError):
                self.world.remove_component(self.ours[k], t)
            return
        if t not in self.ref[k]:
            with pytest.raises(KeyError):
                self.world.remove_component(self.ours[k], t)
            with pytest.raises(KeyError):
                esper.remove_component(self.theirs[k], t)
            return
        a = self.world.remove_component(self.ours[k], t)
        b = esper.remove_component(self.theirs[k], t)
        assert _same_value(a, b)
        self.ref[k].discard(t)

    def process(self, inner: list[tuple]) -> None:
        """Run one tick with a system performing ``inner``; ours buffers, esper does not."""
        h = self
        start_n = len(self.ours)
        # esper deletes the marked entities first, as we do
        for k in list(self.marked):
            self.ref.pop(k, None)
        self.marked.clear()
        touched: set[int] = set()
        plan: list[tuple] = []  # what both systems will do, decided on the reference

        def valid(k: int) -> bool:
            return k < start_n and k in h.ref and k not in touched

        ref_after = {k: set(v) for k, v in self.ref.items()}
        marked_after: set[int] = set()
        creates: list[list[type]] = []
        for op in inner:
            if op[0] == "create":
                comps = [t for i, t in enumerate(TYPES) if op[1] >> i & 1]
                plan.append(("create", comps))
                creates.append(comps)
            elif op[0] == "iterate":
                t, vectorized = op[1], op[2]
                members = sorted(k for k, ts in ref_after.items() if t in ts and valid(k))
                actions = []
                for k in members:
                    touched.add(k)
                    kind = k % 3
                    if kind == 0:
                        actions.append((k, "delete"))
                        marked_after.add(k)
                    elif kind == 1:
                        other = TYPES[(TYPES.index(t) + 1) % len(TYPES)]
                        actions.append((k, "add", other))
                        ref_after[k].add(other)
                    else:
                        actions.append((k, "remove", t))
                        ref_after[k].discard(t)
                plan.append(("iterate", t, vectorized, {a[0]: a[1:] for a in actions}))
            else:
                if start_n == 0:
                    continue
                k = op[1] % start_n
                if not valid(k):
                    continue
                touched.add(k)
                if op[0] == "delete":
                    plan.append(("delete", k, op[2]))
                    if op[2]:
                        del ref_after[k]
                    else:
                        marked_after.add(k)
                elif op[0] == "add":
                    plan.append(("add", k, op[2]))
                    ref_after[k].add(op[2])
                elif op[0] == "remove" and op[2] in ref_after[k]:
                    plan.append(("remove", k, op[2]))
                    ref_after[k].discard(op[2])

        visited: dict[str, list[int]] = {"ours": [], "theirs": []}
        created: dict[str, list[int]] = {"ours": [], "theirs": []}

        def run(api, ids: list[int], inv: dict[int, int], who: str, vector_ok: bool) -> None:
            for step in plan:
                if step[0] == "create":
                    e = api.create_entity(*[make(t, 5000) for t in step[1]])
                    created[who].append(e)
                elif step[0] == "delete":
                    api.delete_entity(ids[step[1]], step[2])
                elif step[0] == "add":
                    api.add_component(ids[step[1]], make(step[2], 7000))
                elif step[0] == "remove":
                    api.remove_component(ids[step[1]], step[2])
                else:
                    _, t, vectorized, actions = step
                    if vectorized and vector_ok:
                        # act while the batches are being iterated: a structural change that
                        # took effect at once would move rows under the loop (skip/repeat)
                        ents = (
                            int(b.entities[i])
                            for b in h.world.query(t).batches()
                            for i in range(len(b))
                        )
                    else:
                        ents = (e for e, _ in api.get_component(t))
                    for e in ents:
                        k = inv.get(e)
                        if k is None or k not in actions:
                            continue
                        visited[who].append(k)
                        act = actions[k]
                        if act[0] == "delete":
                            api.delete_entity(e)
                        elif act[0] == "add":
                            api.add_component(e, make(act[1], 9000))
                        else:
                            api.remove_component(e, act[1])

        class Theirs(esper.Processor):
            def process(self) -> None:
                run(esper, h.theirs, h.inv_theirs, "theirs", False)

        class Ours:
            priority = 0

            def process(self) -> None:
                run(h.world, h.ours, h.inv_ours, "ours", True)

        esper.add_processor(Theirs())
        ours = self.world.add_system(Ours())
        esper.process()
        self.world.process()
        esper.remove_processor(Theirs)
        self.world.remove_system(type(ours))

        assert sorted(visited["ours"]) == sorted(visited["theirs"])
        assert len(set(visited["ours"])) == len(visited["ours"]), "an entity was visited twice"
        self.ref = ref_after
        self.marked = marked_after
        for e1, e2, comps in zip(created["ours"], created["theirs"], creates, strict=True):
            k = len(self.ours)
            self.ours.append(e1)
            self.theirs.append(e2)
            self.inv_ours[e1] = k
            self.inv_theirs[e2] = k
            self.ref[k] = set(comps)

    # -- the comparison --------------------------------------------------------------------------

    def check(self) -> None:
        for q in QUERIES:
            ours = {self.inv_ours[e] for e, _ in self.world.get_components(*q)}
            theirs = {self.inv_theirs[e] for e, _ in esper.get_components(*q)}
            ref = {k for k, ts in self.ref.items() if set(q) <= ts}
            assert ours == ref, f"query {[t.__name__ for t in q]}: ours {ours} ref {ref}"
            assert theirs == ref, f"esper disagrees with the reference on {q}"
            vec = {self.inv_ours[int(e)] for e in self.world.query(*q).entities()}
            assert vec == ref
        # with / without / optional terms against the reference
        for t, u in itertools.permutations(TYPES, 2):
            got = {self.inv_ours[int(e)] for e in self.world.query(t, without=(u,)).entities()}
            assert got == {k for k, ts in self.ref.items() if t in ts and u not in ts}
            rows = list(self.world.query(t, optional=(u,)))
            assert {self.inv_ours[e] for e, _ in rows} == {
                k for k, ts in self.ref.items() if t in ts
            }
            for e, (_, opt) in rows:
                assert (opt is not None) == (u in self.ref[self.inv_ours[e]])
        # values: the per-entity views read what esper's objects hold
        theirs_a = {self.inv_theirs[e]: c.x for e, c in esper.get_component(A)}
        ours_a = {self.inv_ours[e]: c.x for e, c in self.world.get_component(A)}
        assert ours_a == theirs_a
        theirs_b = {self.inv_theirs[e]: tuple(c.v) for e, c in esper.get_component(B)}
        ours_b = {self.inv_ours[e]: tuple(c.v.tolist()) for e, c in self.world.get_component(B)}
        assert ours_b == theirs_b
        theirs_c = {self.inv_theirs[e]: c.tag for e, c in esper.get_component(C)}
        assert {self.inv_ours[e]: c.tag for e, c in self.world.get_component(C)} == theirs_c
        theirs_d = {self.inv_theirs[e]: c.n for e, c in esper.get_component(D)}
        assert {self.inv_ours[e]: c.n for e, c in self.world.get_component(D)} == theirs_d
        for k in self.ref:
            assert self.world.entity_exists(self.ours[k]) == esper.entity_exists(self.theirs[k])
            for t in TYPES:
                assert self.world.has_component(self.ours[k], t) == (t in self.ref[k])


def _same_value(a: object, b: object) -> bool:
    if isinstance(a, B):
        return np.array_equal(np.asarray(a.v), np.asarray(b.v))  # type: ignore[attr-defined]
    return a == b


@pytest.fixture
def esper_world():
    name = f"cgvr-test-{uuid.uuid4().hex}"
    esper.switch_world(name)
    yield
    esper.switch_world("default")
    esper.delete_world(name)


# Our side: World() (plain classes in archetype object columns), World(plain_storage="sparse")
# (plain classes in sparse sets), and cgvr.ecs.esper's module functions (their own inline
# fast paths over the current world, sparse by default; a fresh world context per example)


class _ModuleAPI:
    """cgvr.ecs.esper's module functions where it has one, else the current world's method
    (queries, systems)."""

    def __getattr__(self, name: str) -> object:
        if name in _MODULE_CALLS:
            return getattr(cesper, name)
        return getattr(cesper.world(), name)


_MODULE_CALLS = {
    "create_entity",
    "delete_entity",
    "add_component",
    "remove_component",
    "component_for_entity",
    "has_component",
    "try_component",
    "get_component",
    "get_components",
    "entity_exists",
    "components_for_entity",
}
MODES = ("table", "sparse", "esper-module")
EXTRA = max(1, int(os.environ.get("CGVR_ECS_EXAMPLES", "120")) // 2)


@contextlib.contextmanager
def our_world(mode: str) -> Iterator[World]:
    if mode == "table":
        yield World()
        return
    if mode == "sparse":
        yield World(plain_storage="sparse")
        return
    name = f"cgvr-ours-{uuid.uuid4().hex}"
    cesper.switch_world(name)
    try:
        yield _ModuleAPI()  # type: ignore[misc]
    finally:
        cesper.switch_world("default")
        cesper.delete_world(name)


def _examples(mode: str) -> int:
    return int(os.environ.get("CGVR_ECS_EXAMPLES", "120")) if mode == "table" else EXTRA


@settings(
    max_examples=int(os.environ.get("CGVR_ECS_EXAMPLES", "120")),
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(ops=st.lists(op_st, min_size=1, max_size=40), data=st.data())
@pytest.mark.parametrize("mode", MODES)
def test_random_operations_match_esper_and_the_reference(esper_world, mode, ops, data) -> None:
    if data.draw(st.integers(0, 119)) >= _examples(mode):
        return  # the sparse modes run a share of the examples (suite time)
    name = f"cgvr-prop-{uuid.uuid4().hex}"
    esper.switch_world(name)
    try:
        with our_world(mode) as world:
            h = Harness(world)
            for op in ops:
                kind = op[0]
                if kind == "create":
                    h.create(op[1])
                elif kind == "process":
                    h.process(op[1])
                else:
                    k = h.pick(op[1])
                    if k is None:
                        continue
                    getattr(h, kind)(k, op[2])
                h.check()
    finally:
        esper.switch_world("default")
        esper.delete_world(name)


# -- the per-entity fast paths: deferred adds/removes, row objects in per-entity loops ----------

fast_op_st = st.one_of(
    st.tuples(st.just("create"), mask_st),
    st.tuples(st.just("delete"), ent_st, st.booleans()),
    st.tuples(st.just("add"), ent_st, type_st),
    st.tuples(st.just("remove"), ent_st, type_st),
    st.tuples(st.just("loop"), st.sampled_from((A, B, D))),
    st.tuples(st.just("vector"), st.sampled_from((A, B, D))),
    st.tuples(st.just("hold"), ent_st),
)


def _loop(h: Harness, t: type) -> None:
    """A per-entity esper-style loop writing every component (row objects on our side)."""
    if t is B:  # a Vec field: ours in place (row views) on even k, a new value on odd ones
        for e, c in h.world.get_component(B):
            if h.inv_ours[e] % 2:
                c.v = (c.v[0] - 1.0, c.v[1] * 2.0)
            else:
                c.v[1] += 3.0
        for e, c in esper.get_component(B):  # esper's holds a tuple: always a new value
            c.v = (c.v[0] - 1.0, c.v[1] * 2.0) if h.inv_theirs[e] % 2 else (c.v[0], c.v[1] + 3.0)
        return
    f = "x" if t is A else "n"
    for _, c in h.world.get_component(t):
        setattr(c, f, getattr(c, f) + 1)
    for _, c in esper.get_component(t):
        setattr(c, f, getattr(c, f) + 1)


def _vector(h: Harness, t: type) -> None:
    """A vectorized write over the columns (must see the loop's writes, and they its)."""
    if t is B:
        for b in h.world.query(B).batches():
            b[B].v[:, 0] += 2
        for _, c in esper.get_component(B):
            c.v = (c.v[0] + 2, c.v[1])
        return
    f = "x" if t is A else "n"
    for b in h.world.query(t).batches():
        b[t][f] += 2
    for _, c in esper.get_component(t):
        setattr(c, f, getattr(c, f) + 2)


@settings(
    max_examples=int(os.environ.get("CGVR_ECS_EXAMPLES", "120")),
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(ops=st.lists(st.tuples(fast_op_st, st.booleans()), min_size=1, max_size=40))
@pytest.mark.parametrize("mode", MODES)
def test_deferred_changes_and_row_objects_match_esper(esper_world, mode, ops) -> None:
    """Runs of adds/removes with no read in between (all deferred, applied together at the
    next read), per-entity loops over row objects, vectorized writes and views held across
    all of it: the same entity sets and values as esper and the reference whenever checked."""
    name = f"cgvr-fast-{uuid.uuid4().hex}"
    esper.switch_world(name)
    held: list[tuple[int, object, object]] = []  # (k, our component, esper's), held across ops
    try:
        with our_world(mode) as world:
            h = Harness(world)
            for op, check in ops:
                kind = op[0]
                if kind == "create":
                    h.create(op[1])
                elif kind == "loop":
                    _loop(h, op[1])
                elif kind == "vector":
                    _vector(h, op[1])
                else:
                    k = h.pick(op[1])
                    if k is None:
                        continue
                    if kind == "hold":
                        if k in h.ref and A in h.ref[k] and k not in h.marked:
                            held.append(
                                (
                                    k,
                                    h.world.component_for_entity(h.ours[k], A),
                                    esper.component_for_entity(h.theirs[k], A),
                                )
                            )
                        continue
                    getattr(h, kind)(k, op[2])
                    # esper's held object is detached once replaced or removed; ours follows the
                    # entity: compare only while neither happened
                    held = [x for x in held if x[0] != k]
                if check:
                    h.check()
                    for k, ours, theirs in held:
                        if k in h.ref and A in h.ref[k]:
                            assert ours.x == theirs.x  # type: ignore[attr-defined]
            h.check()
    finally:
        esper.switch_world("default")
        esper.delete_world(name)
