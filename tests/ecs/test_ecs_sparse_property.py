"""Sparse-set components mixed with archetype (table) ones, against a brute-force reference
world (plain dicts): random create/delete/add/remove/write/vectorized-write/advance/process
sequences, then every query (with / without / optional terms, added / changed since an earlier
tick, per-entity and vectorized, get_components) must give what the reference says, values
included; a system iterating a query while it deletes, adds and removes (buffered) visits each
matching entity exactly once."""

from __future__ import annotations

import itertools
import os
from dataclasses import dataclass

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cgvr.ecs import World, component


@component(name="SPTableA")
class TA:
    x: float = 0.0


@dataclass
class TC:
    """A plain table-stored object component."""

    tag: str = "c"


@dataclass
class SO:
    """A plain object component declared sparse by a class attribute."""

    __ecs_storage__ = "sparse"
    v: int = 0


@component(name="SPHeat", storage="sparse")
class SH:
    t: float = 0.0


TYPES = (TA, TC, SO, SH)
COLUMNAR = {TA: "x", SH: "t"}
QUERIES = [
    (req, wo)
    for r in (1, 2)
    for req in itertools.combinations(TYPES, r)
    for wo in [(), *[(u,) for u in TYPES if u not in req]]
]


def make(t: type, v: int) -> object:
    if t is TA:
        return TA(float(v))
    if t is TC:
        return TC(f"c{v}")
    if t is SO:
        return SO(v)
    return SH(float(v))


FIELD = {TA: "x", TC: "tag", SO: "v", SH: "t"}


def key(t: type, c: object) -> object:
    """The comparable value of a component (a view or an object)."""
    return getattr(c, FIELD[t])


def ref_key(t: type, v: int) -> object:
    return {TA: float(v), TC: f"c{v}", SO: v, SH: float(v)}[t]


class Ref:
    """The reference: per entity number k its components' values and added/changed ticks."""

    def __init__(self) -> None:
        self.w = World()
        self.ids: list[int] = []
        self.inv: dict[int, int] = {}
        self.comps: dict[int, dict[type, object]] = {}
        self.added: dict[tuple[int, type], int] = {}
        self.changed: dict[tuple[int, type], int] = {}
        self.ticks: list[int] = [0]

    def _put(self, k: int, t: type, value: object, tick: int) -> None:
        if t not in self.comps[k]:
            self.added[k, t] = tick
        self.comps[k][t] = value
        self.changed[k, t] = tick

    def _drop(self, k: int, t: type) -> None:
        del self.comps[k][t]
        del self.added[k, t]
        del self.changed[k, t]

    def pick(self, i: int) -> int | None:
        live = sorted(self.comps)
        return live[i % len(live)] if live else None

    # -- operations ----------------------------------------------------------------------------

    def create(self, mask: int, v: int) -> None:
        types = [t for i, t in enumerate(TYPES) if mask >> i & 1]
        e = self.w.create_entity(*[make(t, v) for t in types])
        k = len(self.ids)
        self.ids.append(e)
        self.inv[e] = k
        self.comps[k] = {}
        for t in types:
            self._put(k, t, ref_key(t, v), self.w.change_tick)

    def delete(self, k: int) -> None:
        self.w.delete_entity(self.ids[k], immediate=True)
        for t in list(self.comps[k]):
            self._drop(k, t)
        del self.comps[k]

    def add(self, k: int, t: type, v: int) -> None:
        self.w.add_component(self.ids[k], make(t, v))
        self._put(k, t, ref_key(t, v), self.w.change_tick)

    def remove(self, k: int, t: type) -> None:
        if t not in self.comps[k]:
            with pytest.raises(KeyError):
                self.w.remove_component(self.ids[k], t)
            return
        got = self.w.remove_component(self.ids[k], t)
        assert key(t, got) == self.comps[k][t]
        self._drop(k, t)

    def write(self, k: int, t: type, v: int) -> None:
        if t not in self.comps[k]:
            return
        setattr(self.w.component_for_entity(self.ids[k], t), COLUMNAR[t], float(v))
        self.comps[k][t] = float(v)
        self.changed[k, t] = self.w.change_tick

    def vwrite(self, which: int) -> None:
        """A vectorized write through a query with a sparse term (gathered batches)."""
        req, wo, target = [
            ((TA, SH), (), SH),
            ((TA, SO), (), TA),
            ((TA,), (SO,), TA),
            ((SH,), (TC,), SH),
        ][which]
        f = COLUMNAR[target]
        for b in self.w.query(*req, without=wo).batches():
            cols = b[target]
            cols[f] += 1.0
        tick = self.w.change_tick
        for k, ts in self.comps.items():
            if set(req) <= set(ts) and not set(wo) & set(ts):
                ts[target] = ts[target] + 1.0  # type: ignore[operator]
                self.changed[k, target] = tick

    def advance(self) -> None:
        self.w.advance_tick()
        self.ticks.append(self.w.change_tick - 1)

    def process(self, qi: int, vectorized: bool) -> None:
        """One tick: a system iterates a query and changes each entity it visits (deletes,
        adds, removes: buffered until it ends); the reference applies them afterwards."""
        req, wo = QUERIES[qi % len(QUERIES)]
        expect = {
            k for k, ts in self.comps.items() if set(req) <= set(ts) and not set(wo) & set(ts)
        }
        visited: list[int] = []
        w = self.w
        ref = self

        class Sys:
            priority = 0

            def process(self) -> None:
                if vectorized:
                    ents = [int(e) for b in w.query(*req, without=wo).batches() for e in b.entities]
                else:
                    ents = [e for e, _ in w.query(*req, without=wo)]
                for e in ents:
                    k = ref.inv[e]
                    visited.append(k)
                    act = k % 4
                    if act == 0:
                        w.delete_entity(e, immediate=True)
                    elif act == 1:
                        w.add_component(e, SO(100 + k))
                    elif act == 2:
                        for t in (SH, SO, TA):
                            if w.has_component(e, t):
                                w.remove_component(e, t)
                                break
                    else:
                        w.add_component(e, SH(float(200 + k)))

        tick = w.change_tick
        w.add_system(Sys())
        w.process()
        w.remove_system(Sys)
        assert sorted(visited) == sorted(expect), "a matching entity was skipped or repeated"
        for k in sorted(expect):
            act = k % 4
            if act == 0:
                for t in list(self.comps[k]):
                    self._drop(k, t)
                del self.comps[k]
            elif act == 1:
                self._put(k, SO, 100 + k, tick)
            elif act == 2:
                for t in (SH, SO, TA):
                    if t in self.comps[k]:
                        self._drop(k, t)
                        break
            else:
                self._put(k, SH, float(200 + k), tick)
        self.ticks.append(tick)

    # -- the comparison ------------------------------------------------------------------------

    def check(self, since_i: int) -> None:
        w = self.w
        for req, wo in QUERIES:
            want = {
                k for k, ts in self.comps.items() if set(req) <= set(ts) and not set(wo) & set(ts)
            }
            got = [self.inv[int(e)] for e in w.query(*req, without=wo).entities()]
            assert sorted(got) == sorted(want), (req, wo)
            assert w.query(*req, without=wo).count() == len(want)
            rows = list(w.query(*req, without=wo))
            assert sorted(self.inv[e] for e, _ in rows) == sorted(want)
            for e, comps in rows:
                k = self.inv[e]
                for t, c in zip(req, comps, strict=True):
                    assert key(t, c) == self.comps[k][t]
            if not wo:
                gc = w.get_components(*req)
                assert sorted(self.inv[e] for e, _ in gc) == sorted(want)
                for e, comps in gc:
                    for t, c in zip(req, comps, strict=True):
                        assert key(t, c) == self.comps[self.inv[e]][t]
        for t, u in itertools.permutations(TYPES, 2):
            rows = list(w.query(t, optional=(u,)))
            assert sorted(self.inv[e] for e, _ in rows) == sorted(
                k for k, ts in self.comps.items() if t in ts
            )
            for e, (_, opt) in rows:
                k = self.inv[e]
                assert (opt is not None) == (u in self.comps[k])
                if opt is not None:
                    assert key(u, opt) == self.comps[k][u]
            for b in w.query(t, optional=(u,)).batches():
                pres = b.present(u)
                for e, p in zip(b.entities.tolist(), pres.tolist(), strict=True):
                    assert p == (u in self.comps[self.inv[e]])
        since = self.ticks[since_i % len(self.ticks)]
        for t in TYPES:
            for kind, ticks in (("added", self.added), ("changed", self.changed)):
                want = {k for (k, u), tk in ticks.items() if u is t and tk > since}
                q = w.query(t, since=since, **{kind: (t,)})
                assert {self.inv[int(e)] for e in q.entities()} == want, (t.__name__, kind, since)
                mask_got = set()
                for b in w.query(t).batches():
                    m = b.added_mask(t, since) if kind == "added" else b.changed_mask(t, since)
                    mask_got |= {self.inv[int(e)] for e in b.entities[m]}
                assert mask_got == want
        for k, ts in self.comps.items():
            e = self.ids[k]
            for t in TYPES:
                assert w.has_component(e, t) == (t in ts)
                if t in ts:
                    assert key(t, w.component_for_entity(e, t)) == ts[t]
            assert len(w.components_for_entity(e)) == len(ts)
        assert len(w.get_entities()) == len(self.comps)


type_st = st.sampled_from(TYPES)
op_st = st.one_of(
    st.tuples(st.just("create"), st.integers(0, 15), st.integers(0, 99)),
    st.tuples(st.just("delete"), st.integers(0, 200)),
    st.tuples(st.just("add"), st.integers(0, 200), type_st, st.integers(0, 99)),
    st.tuples(st.just("add"), st.integers(0, 200), st.sampled_from((SO, SH)), st.integers(0, 99)),
    st.tuples(st.just("remove"), st.integers(0, 200), type_st),
    st.tuples(st.just("remove"), st.integers(0, 200), st.sampled_from((SO, SH))),
    st.tuples(st.just("write"), st.integers(0, 200), st.sampled_from((TA, SH)), st.integers(0, 99)),
    st.tuples(st.just("vwrite"), st.integers(0, 3)),
    st.tuples(st.just("advance")),
    st.tuples(st.just("process"), st.integers(0, 100), st.booleans()),
)


@settings(
    max_examples=int(os.environ.get("CGVR_ECS_EXAMPLES", "120")),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(
    ops=st.lists(st.tuples(op_st, st.booleans()), min_size=1, max_size=40), since=st.integers(0, 50)
)
def test_sparse_and_table_components_match_the_reference(ops, since) -> None:
    r = Ref()
    for op, check in ops:
        kind = op[0]
        if kind == "create":
            r.create(op[1], op[2])
        elif kind == "vwrite":
            r.vwrite(op[1])
        elif kind == "advance":
            r.advance()
        elif kind == "process":
            r.process(op[1], op[2])
        else:
            k = r.pick(op[1])
            if k is None:
                continue
            getattr(r, kind)(k, *op[2:])
        if check:
            r.check(since)
    r.check(since)
