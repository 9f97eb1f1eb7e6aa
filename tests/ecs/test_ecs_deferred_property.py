"""Batches of per-entity adds and removes with no read in between (all deferred, applied in
one vectorized sync at the next read) against esper itself and a brute-force reference:
entity sets for every query, component values (the latest replacement wins) and added ticks
(a removed-then-added component is new, a replaced one is not), on World() and on
World(plain_storage="sparse")."""

from __future__ import annotations

import os
import uuid

import esper
import numpy as np
import pytest
from ecs_prop_types import QUERIES, TYPES, A, B, C, make
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cgvr.ecs import World

op_st = st.tuples(st.sampled_from(("add", "remove")), st.integers(0, 200), st.sampled_from(TYPES))


def _value(t: type, c: object) -> object:
    if t is A:
        return c.x  # type: ignore[attr-defined]
    if t is B:
        return tuple(np.asarray(c.v).tolist())  # type: ignore[attr-defined]
    if t is C:
        return c.tag  # type: ignore[attr-defined]
    return c.n  # type: ignore[attr-defined]


@settings(
    max_examples=int(os.environ.get("CGVR_ECS_EXAMPLES", "120")),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(
    masks=st.lists(st.integers(0, 15), min_size=1, max_size=10),
    batches=st.lists(st.lists(op_st, max_size=30), min_size=1, max_size=4),
    sparse=st.booleans(),
)
def test_deferred_batches_match_esper_and_the_reference(masks, batches, sparse) -> None:
    w = World(plain_storage="sparse" if sparse else "table")
    name = f"cgvr-deferred-{uuid.uuid4().hex}"
    esper.switch_world(name)
    try:
        ours, theirs = [], []
        ref: list[dict[type, tuple[object, int]]] = []  # per entity: type -> (value, added)
        for k, m in enumerate(masks):
            comps = [t for i, t in enumerate(TYPES) if m >> i & 1]
            ours.append(w.create_entity(*[make(t, k) for t in comps]))
            theirs.append(esper.create_entity(*[make(t, k) for t in comps]))
            ref.append({t: (_value(t, make(t, k)), w.change_tick) for t in comps})
        w.flush()
        serial = 1000
        for batch in batches:
            w.advance_tick()
            tick = w.change_tick
            for kind, i, t in batch:
                k = i % len(ours)
                serial += 1
                if kind == "add":
                    c = make(t, serial)
                    w.add_component(ours[k], c)
                    esper.add_component(theirs[k], make(t, serial))
                    old = ref[k].get(t)
                    ref[k][t] = (_value(t, c), tick if old is None else old[1])
                elif t in ref[k]:
                    a = w.remove_component(ours[k], t)
                    b = esper.remove_component(theirs[k], t)
                    assert _value(t, a) == _value(t, b) == ref[k].pop(t)[0]
                else:
                    with pytest.raises(KeyError):
                        w.remove_component(ours[k], t)
                    with pytest.raises(KeyError):
                        esper.remove_component(theirs[k], t)
            for q in QUERIES:  # the first read applies everything pending
                want = {k for k, r in enumerate(ref) if set(q) <= set(r)}
                got = {ours.index(e) for e, _ in w.get_components(*q)}
                assert got == want, [t.__name__ for t in q]
                assert {theirs.index(e) for e, _ in esper.get_components(*q)} == want
            for t in TYPES:
                vals = {ours.index(e): _value(t, c) for e, c in w.get_component(t)}
                assert vals == {k: r[t][0] for k, r in enumerate(ref) if t in r}
                new = {
                    ours.index(int(e)) for e in w.query(t, added=(t,), since=tick - 1).entities()
                }
                assert new == {k for k, r in enumerate(ref) if t in r and r[t][1] == tick}
    finally:
        esper.switch_world("default")
        esper.delete_world(name)
