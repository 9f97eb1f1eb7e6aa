"""cgvr.ecs against esper, side by side in one process (issue 9's figures).

Rows: one move pass over Position+Velocity (100 k entities), a 3-term query, creating 100 k
entities, adding + removing a component on 10 k — a table-stored one (an archetype move per
toggle, deferred and batched) and a sparse-set one (``storage="sparse"``: no move) — and the
per-entity esper-style API, twice: on ``cgvr.ecs.World``'s own methods (plain classes in
archetype tables unless declared sparse) and on ``cgvr.ecs.esper``, the drop-in module
(``esper surface`` rows: plain classes in sparse sets, esper's layout), each against the same
calls on esper's module.

The anchor is esper run on the same data in the same process; ratio = esper time / our time
(>1: we are faster). Vectorized rows keep the best of several runs; per-entity rows run ours
and esper alternately and keep the median of each (a shared machine's noise hits both
alike); the creation rows start each run after an untimed full ``gc.collect()`` (see
``median_pair``). Times are the process's CPU time (``time.process_time``: on a loaded
machine the wall clock mostly measures waiting for a core; everything here runs on one
thread); ``--wall`` uses the wall clock instead.

Run: ``uv run python benchmarks/ecs.py [--n 100000] [--rounds 3] [--json] [--wall]``
(``--rounds``: the whole table several times, each row's medians).
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import sys
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass

import esper
import numpy as np

from cgvr.ecs import System, Vec, World, component
from cgvr.ecs import esper as cesper
from cgvr.ecs.kernels import integrate


@component(name="BenchPosition")
class Position:
    xy: Vec[2] = (0.0, 0.0)


@component(name="BenchVelocity")
class Velocity:
    xy: Vec[2] = (0.0, 0.0)


@component(name="BenchPosition2")
class Position2:
    x: float = 0.0
    y: float = 0.0


@component(name="BenchVelocity2")
class Velocity2:
    x: float = 0.0
    y: float = 0.0


@dataclass
class EPosition:
    x: float = 0.0
    y: float = 0.0


@dataclass
class EVelocity:
    x: float = 0.0
    y: float = 0.0


@dataclass
class EPositionV:
    """esper's counterpart of a ``Vec[2]`` component: a dataclass holding a NumPy vector."""

    xy: np.ndarray


@dataclass
class EVelocityV:
    xy: np.ndarray


@dataclass
class Health:
    hp: int = 3


@dataclass
class Tag:
    pass


class SparseFlag:
    """An often-toggled marker, declared sparse (esper ignores the attribute)."""

    __ecs_storage__ = "sparse"


class MoveNumba(System):
    requires = (Position, Velocity)

    def process_batch(self, batch, dt: float) -> None:
        integrate(batch[Position].xy, batch.read(Velocity).xy, dt)


class MoveNumpy(System):
    requires = (Position2, Velocity2)

    def process_batch(self, batch, dt: float) -> None:
        p, v = batch[Position2], batch.read(Velocity2)
        p.x += v.x * dt
        p.y += v.y * dt


CLOCK: Callable[[], float] = time.process_time


def best(fn: Callable[[], object], repeat: int) -> float:
    """Best time of ``repeat`` runs, in ms."""
    times = []
    for _ in range(repeat):
        t = CLOCK()
        fn()
        times.append(CLOCK() - t)
    return 1000.0 * min(times)


def median_pair(
    ours: Callable[[], object],
    anchor: Callable[[], object],
    repeat: int,
    *,
    collect: bool = False,
) -> tuple[float, float]:
    """Median times (ms) of two functions run alternately, ``repeat`` times each.

    ``collect``: a full ``gc.collect()`` (untimed) before each run, for the rows that create
    hundreds of thousands of objects: otherwise whichever side happens to push CPython's
    collector over its full-collection threshold pays for traversing the whole heap —
    everything every earlier row left alive, the other side's objects included — an
    artefact of the order of the runs, not of either library. Each run still pays the
    collections its own allocations cause."""
    a, b = [], []
    for _ in range(repeat):
        if collect:
            gc.collect()
        t = CLOCK()
        ours()
        a.append(CLOCK() - t)
        if collect:
            gc.collect()
        t = CLOCK()
        anchor()
        b.append(CLOCK() - t)
    return 1000.0 * float(np.median(a)), 1000.0 * float(np.median(b))


def row(
    figure: str, ours: float, anchor: float, anchor_name: str = "esper 3 (same process)"
) -> dict:
    return {
        "figure": figure,
        "unit": "ms",
        "ours": round(ours, 4),
        "anchor": anchor_name,
        "anchor_value": round(anchor, 4),
        "ratio": round(anchor / ours, 2) if ours > 0 else None,
    }


def run(n: int = 100_000, repeat: int = 5, edits: int | None = None) -> list[dict]:
    edits = edits if edits is not None else max(1, n // 10)
    rows: list[dict] = []
    dt = 1.0 / 60.0
    name = f"bench-{uuid.uuid4().hex}"
    esper.switch_world(name)
    try:
        rng = np.random.default_rng(0)
        vel = rng.normal(size=(n, 2))
        vl = vel.tolist()  # Python floats for the per-entity objects (as users write them)

        # -- creating n entities ----------------------------------------------------------------
        def esper_create() -> None:
            esper.clear_database()
            for i in range(n):
                esper.create_entity(EPosition(), EVelocity(*vl[i]))

        holder: dict[str, World] = {}

        def ours_bulk() -> None:
            w = World()
            w.create_entities(n, Position(), Velocity(), columns={Velocity: {"xy": vel}})
            holder["w"] = w

        def ours_loop() -> None:
            holder.pop("loop", None)  # esper_create clears its database first: free ours too
            w = World()
            for i in range(n):
                w.create_entity(EPosition(), EVelocity(*vl[i]))
            w.flush()  # place whatever is still deferred: counted in our time
            holder["loop"] = w

        def ours_loop_columnar() -> None:
            holder.pop("loop_c", None)
            w = World()
            for i in range(n):
                w.create_entity(Position2(), Velocity2(*vl[i]))
            w.flush()
            holder["loop_c"] = w

        t_ours_loop, t_esper_create = median_pair(ours_loop, esper_create, repeat, collect=True)
        t_ours_loop_c, t_esper_create_c = median_pair(
            ours_loop_columnar, esper_create, repeat, collect=True
        )
        rows.append(
            row(
                f"create {n} entities (bulk create_entities)",
                best(ours_bulk, repeat),
                t_esper_create,
            )
        )
        rows.append(
            row(f"create {n} entities (per-entity create_entity)", t_ours_loop, t_esper_create)
        )
        rows.append(
            row(
                f"create {n} entities (per-entity create_entity, @component values)",
                t_ours_loop_c,
                t_esper_create_c,
            )
        )

        # -- one move pass --------------------------------------------------------------------
        w = holder["w"]
        w.add_system(MoveNumba())
        w.process(dt)  # compile
        esper_move = _esper_move
        esper_move(dt)
        t_esper_move = best(lambda: esper_move(dt), repeat)
        rows.append(
            row(
                f"move pass, {n} Position+Velocity (Numba system, world.process)",
                best(lambda: w.process(dt), repeat * 4),
                t_esper_move,
            )
        )
        w2 = World()
        w2.create_entities(
            n, Position2(), Velocity2(), columns={Velocity2: {"x": vel[:, 0], "y": vel[:, 1]}}
        )
        w2.add_system(MoveNumpy())
        w2.process(dt)
        rows.append(
            row(
                f"move pass, {n} Position+Velocity (NumPy system)",
                best(lambda: w2.process(dt), repeat * 4),
                t_esper_move,
            )
        )

        # -- per-entity esper-style loop ------------------------------------------------------
        wl = holder["loop"]
        # the loop rows iterate the same kind of objects on both sides: build both worlds
        # interleaved, one entity each in turn, so their objects are laid out alike in
        # memory (a world built after the other's garbage was freed would iterate slower or
        # faster for that reason alone)
        wp, ep = _interleaved_plain_worlds(World(), f"{name}-loop", vl)

        def ours_per_entity() -> None:
            for _, (p, v) in wp.get_components(EPosition, EVelocity):
                p.x += v.x * dt
                p.y += v.y * dt

        def esper_per_entity() -> None:
            esper.switch_world(ep)
            _esper_move(dt)
            esper.switch_world(name)

        ours_per_entity()
        esper_per_entity()
        t_ours, t_esper = median_pair(ours_per_entity, esper_per_entity, repeat + 2)
        # (both stay alive to the end: freeing 300 k objects here would leave holes that the
        # next rows' new objects fill, scattered, and their loops would pay for it)
        rows.append(
            row(
                f"per-entity loop over get_components, {n} (plain components)",
                t_ours,
                t_esper,
            )
        )
        wc = World()
        wc.create_entities(
            n, Position2(), Velocity2(), columns={Velocity2: {"x": vel[:, 0], "y": vel[:, 1]}}
        )

        def ours_per_entity_columnar() -> None:
            for _, (p, v) in wc.get_components(Position2, Velocity2):
                p.x += v.x * dt
                p.y += v.y * dt

        ours_per_entity_columnar()
        t_ours, t_esper = median_pair(ours_per_entity_columnar, lambda: esper_move(dt), repeat + 2)
        rows.append(
            row(
                f"per-entity loop over get_components, {n} (@component components)", t_ours, t_esper
            )
        )

        wv = World()
        wv.create_entities(n, Position(), Velocity(), columns={Velocity: {"xy": vel}})
        ev = f"{name}-vec"
        esper.switch_world(ev)
        for i in range(n):
            esper.create_entity(EPositionV(np.zeros(2)), EVelocityV(vel[i].copy()))
        esper.switch_world(name)

        def ours_per_entity_vec() -> None:
            for _, (p, v) in wv.get_components(Position, Velocity):
                p.xy += v.xy * dt

        def esper_per_entity_vec() -> None:
            esper.switch_world(ev)
            for _, (p, v) in esper.get_components(EPositionV, EVelocityV):
                p.xy += v.xy * dt
            esper.switch_world(name)

        ours_per_entity_vec()
        esper_per_entity_vec()
        t_ours, t_esper = median_pair(ours_per_entity_vec, esper_per_entity_vec, repeat + 2)
        rows.append(
            row(
                f"per-entity loop over get_components, {n} (@component Vec[2] fields; "
                "esper: NumPy-vector fields)",
                t_ours,
                t_esper,
            )
        )

        def ours_frame() -> None:  # a vectorized pass touches the columns, then the loop
            for b in wv.query(Position, Velocity).batches():
                integrate(b[Position].xy, b.read(Velocity).xy, dt)
            ours_per_entity_vec()

        def esper_frame() -> None:  # esper has no vectorized pass: the same two, per entity
            esper_per_entity_vec()
            esper_per_entity_vec()

        ours_frame()
        t_ours, t_esper = median_pair(ours_frame, esper_frame, repeat + 2)
        rows.append(
            row(
                f"frame: move pass, then a per-entity Vec[2] loop, {n} (ours: vectorized "
                "pass; esper: both per entity)",
                t_ours,
                t_esper,
            )
        )
        esper.delete_world(ev)

        # -- a 3-term query -------------------------------------------------------------------
        flags = rng.random((n, 2))
        ids = list(range(1, n + 1))  # esper ids
        for i, e in enumerate(ids):
            if flags[i, 0] < 0.5:
                esper.add_component(e, Health())
            if flags[i, 1] < 0.33:
                esper.add_component(e, Tag())
        ents = w.get_entities()
        w.add_components([e for i, e in enumerate(ents) if flags[i, 0] < 0.5], Health())
        w.add_components([e for i, e in enumerate(ents) if flags[i, 1] < 0.33], Tag())

        def esper_query() -> int:
            esper.clear_cache()
            return len(esper.get_components(EPosition, Health, Tag))

        def ours_query() -> int:
            return len(w.query(Position, Health, Tag).entities())

        def ours_query_rows() -> int:
            w._rows_cache.clear()  # as esper.clear_cache(): build the list afresh
            return len(w.get_components(Position, Health, Tag))

        assert esper_query() == ours_query() == ours_query_rows()
        rows.append(
            row(
                f"3-term query over {n}, per-entity (entity, components) list, uncached",
                best(ours_query_rows, repeat),
                best(esper_query, repeat),
            )
        )
        rows.append(
            row(
                f"3-term query over {n}, entity ids (vectorized)",
                best(ours_query, repeat * 4),
                best(esper_query, repeat),
            )
        )

        # -- add + remove a component on `edits` entities -------------------------------------
        some = ids[:edits]
        ours_some = np.array(ents[:edits], np.int64)

        class Flag:
            pass

        def esper_edit() -> None:
            for e in some:
                esper.add_component(e, Flag())
            for e in some:
                esper.remove_component(e, Flag)

        def ours_bulk_edit() -> None:
            w.add_components(ours_some, Flag())
            w.remove_components(ours_some, Flag)

        ours_list = ours_some.tolist()

        def ours_loop_edit() -> None:
            for e in ours_list:
                w.add_component(e, Flag())
            for e in ours_list:
                w.remove_component(e, Flag)
            w.flush()  # apply whatever is still deferred: counted in our time

        def ours_edit_read() -> int:
            for e in ours_list:
                w.add_component(e, Flag())
            k = len(w.get_components(Position, Flag))  # a read: the deferred moves happen
            for e in ours_list:
                w.remove_component(e, Flag)
            return k + len(w.get_components(Position, Flag))

        def esper_edit_read() -> int:
            for e in some:
                esper.add_component(e, Flag())
            k = len(esper.get_components(EPosition, Flag))
            for e in some:
                esper.remove_component(e, Flag)
            return k + len(esper.get_components(EPosition, Flag))

        assert ours_edit_read() == esper_edit_read() == edits

        def ours_sparse_edit() -> None:
            for e in ours_list:
                w.add_component(e, SparseFlag())
            for e in ours_list:
                w.remove_component(e, SparseFlag)
            w.flush()

        def esper_sparse_edit() -> None:
            for e in some:
                esper.add_component(e, SparseFlag())
            for e in some:
                esper.remove_component(e, SparseFlag)

        def ours_sparse_bulk() -> None:
            w.add_components(ours_some, SparseFlag())
            w.remove_components(ours_some, SparseFlag)

        def ours_sparse_read() -> int:
            for e in ours_list:
                w.add_component(e, SparseFlag())
            k = len(w.get_components(Position, SparseFlag))
            for e in ours_list:
                w.remove_component(e, SparseFlag)
            return k + len(w.get_components(Position, SparseFlag))

        def esper_sparse_read() -> int:
            for e in some:
                esper.add_component(e, SparseFlag())
            k = len(esper.get_components(EPosition, SparseFlag))
            for e in some:
                esper.remove_component(e, SparseFlag)
            return k + len(esper.get_components(EPosition, SparseFlag))

        assert ours_sparse_read() == esper_sparse_read() == edits

        # the same, in the world created per entity: plain EPosition/EVelocity (esper's own
        # component classes) in archetype object columns, Flag table-stored
        plain_list = wl.get_entities()[:edits]

        def ours_plain_read() -> int:
            for e in plain_list:
                wl.add_component(e, Flag())
            k = len(wl.get_components(EPosition, Flag))
            for e in plain_list:
                wl.remove_component(e, Flag)
            return k + len(wl.get_components(EPosition, Flag))

        assert ours_plain_read() == edits

        t_ours_bulk, t_esper_edit = median_pair(ours_bulk_edit, esper_edit, repeat + 2)
        t_ours_edit, t_esper_edit_med = median_pair(ours_loop_edit, esper_edit, repeat + 2)
        t_ours_er, t_esper_er = median_pair(ours_edit_read, esper_edit_read, repeat + 2)
        t_ours_sb, t_esper_sb = median_pair(ours_sparse_bulk, esper_sparse_edit, repeat + 2)
        t_ours_se, t_esper_se = median_pair(ours_sparse_edit, esper_sparse_edit, repeat + 2)
        t_ours_sr, t_esper_sr = median_pair(ours_sparse_read, esper_sparse_read, repeat + 2)
        t_ours_pr, t_esper_pr = median_pair(ours_plain_read, esper_edit_read, repeat + 2)
        rows.append(
            row(
                f"add + remove a component on {edits} (bulk add_components; table storage)",
                t_ours_bulk,
                t_esper_edit,
            )
        )
        rows.append(
            row(
                f"add + remove a component on {edits} (bulk add_components; sparse storage)",
                t_ours_sb,
                t_esper_sb,
            )
        )
        rows.append(
            row(
                f"add + remove a component on {edits} (per-entity calls, then flush; table)",
                t_ours_edit,
                t_esper_edit_med,
            )
        )
        rows.append(
            row(
                f"add + remove a component on {edits} (per-entity calls; sparse storage)",
                t_ours_se,
                t_esper_se,
            )
        )
        rows.append(
            row(
                f"add on {edits}, query, remove on {edits}, query (per-entity; table storage,"
                " @component Vec[2] Position)",
                t_ours_er,
                t_esper_er,
            )
        )
        rows.append(
            row(
                f"add on {edits}, query, remove on {edits}, query (per-entity; table storage,"
                " plain Position)",
                t_ours_pr,
                t_esper_pr,
            )
        )
        rows.append(
            row(
                f"add on {edits}, query, remove on {edits}, query (per-entity; sparse storage)",
                t_ours_sr,
                t_esper_sr,
            )
        )
        rows.extend(_surface_rows(n, edits, repeat, vl))
    finally:
        esper.switch_world("default")
        esper.delete_world(name)
        if f"{name}-loop" in esper.list_worlds():
            esper.delete_world(f"{name}-loop")
    return rows


def _surface_rows(n: int, edits: int, repeat: int, vl: list[list[float]]) -> list[dict]:
    """The per-entity rows on ``cgvr.ecs.esper`` (the module esper users switch to by an
    import) against the same calls on esper's module, each in a fresh world context."""
    rows: list[dict] = []
    name = f"bench-surface-{uuid.uuid4().hex}"
    esper.switch_world(name)
    cesper.switch_world(name)
    try:

        def ours_create() -> None:
            cesper.clear_database()
            for i in range(n):
                cesper.create_entity(EPosition(), EVelocity(*vl[i]))
            cesper.world().flush()  # place the staged rows: counted in our time

        def esper_create() -> None:
            esper.clear_database()
            for i in range(n):
                esper.create_entity(EPosition(), EVelocity(*vl[i]))

        t_o, t_e = median_pair(ours_create, esper_create, repeat, collect=True)
        rows.append(row(f"esper surface: create {n} entities (create_entity)", t_o, t_e))

        cesper.clear_database()  # both loop worlds built interleaved (see run())
        esper.clear_database()
        _interleaved_plain_worlds(cesper, name, vl)

        def ours_loop() -> None:
            for _, (p, v) in cesper.get_components(EPosition, EVelocity):
                p.x += v.x * 0.01
                p.y += v.y * 0.01

        def esper_loop() -> None:
            for _, (p, v) in esper.get_components(EPosition, EVelocity):
                p.x += v.x * 0.01
                p.y += v.y * 0.01

        ours_loop()
        esper_loop()
        t_o, t_e = median_pair(ours_loop, esper_loop, repeat + 2)
        rows.append(row(f"esper surface: per-entity loop over get_components, {n}", t_o, t_e))

        ours_ids = [e for e, _ in cesper.get_component(EPosition)][:edits]
        esper_ids = list(range(1, edits + 1))

        class Flag:
            pass

        def edit(api: object, ids: list[int]) -> Callable[[], None]:
            add, rm = api.add_component, api.remove_component  # type: ignore[attr-defined]

            def run() -> None:
                for e in ids:
                    add(e, Flag())
                for e in ids:
                    rm(e, Flag)

            return run

        def edit_read(api: object, ids: list[int]) -> Callable[[], int]:
            def run() -> int:
                for e in ids:
                    api.add_component(e, Flag())  # type: ignore[attr-defined]
                k = len(api.get_components(EPosition, Flag))  # type: ignore[attr-defined]
                for e in ids:
                    api.remove_component(e, Flag)  # type: ignore[attr-defined]
                return k + len(api.get_components(EPosition, Flag))  # type: ignore[attr-defined]

            return run

        assert edit_read(cesper, ours_ids)() == edit_read(esper, esper_ids)() == edits
        t_o, t_e = median_pair(edit(cesper, ours_ids), edit(esper, esper_ids), repeat + 2)
        rows.append(row(f"esper surface: add + remove a component on {edits}", t_o, t_e))
        t_o, t_e = median_pair(edit_read(cesper, ours_ids), edit_read(esper, esper_ids), repeat + 2)
        rows.append(
            row(f"esper surface: add on {edits}, query, remove on {edits}, query", t_o, t_e)
        )
    finally:
        esper.switch_world("default")
        esper.delete_world(name)
        cesper.switch_world("default")
        cesper.delete_world(name)
    return rows


def load() -> str:
    """The 1-minute load average (the machine is shared: figures move with it)."""
    try:
        return f"{os.getloadavg()[0]:.2f}"
    except OSError:
        return "?"


def _interleaved_plain_worlds(
    ours: object, esper_name: str, vl: list[list[float]]
) -> tuple[object, str]:
    """``ours`` (a World, or the cgvr.ecs.esper module) and a new esper world context
    ``esper_name`` (left current), given the same plain entities one at a time in turn."""
    back = esper.current_world
    esper.switch_world(esper_name)
    for xy in vl:
        ours.create_entity(EPosition(), EVelocity(*xy))  # type: ignore[attr-defined]
        esper.create_entity(EPosition(), EVelocity(*xy))
    esper.switch_world(back)
    return ours, esper_name


def _esper_move(dt: float) -> None:
    for _, (p, v) in esper.get_components(EPosition, EVelocity):
        p.x += v.x * dt
        p.y += v.y * dt


def median_rows(rounds: list[list[dict]]) -> list[dict]:
    """Per row, the median of each side over several rounds of the whole table."""
    if len(rounds) == 1:
        return rounds[0]
    out = []
    for same in zip(*rounds, strict=True):
        ours = float(np.median([r["ours"] for r in same]))
        anchor = float(np.median([r["anchor_value"] for r in same]))
        out.append(row(same[0]["figure"], ours, anchor, same[0]["anchor"]))
    return out


def table(rows: list[dict]) -> str:
    w = max(len(r["figure"]) for r in rows)
    out = [f"{'figure':<{w}}  {'ours (ms)':>10}  {'esper (ms)':>10}  {'ratio':>8}"]
    for r in rows:
        out.append(
            f"{r['figure']:<{w}}  {r['ours']:>10.3f}  {r['anchor_value']:>10.3f}"
            f"  {r['ratio']:>7.1f}x"
        )
    out.append(
        "ratio = esper / ours (> 1: cgvr.ecs is faster); same process; vectorized rows: best of"
        f" several runs, per-entity rows: medians of alternating runs; {CLOCK.__name__}; "
        f"1-min load {load()}"
    )
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--n", type=int, default=100_000, help="entities")
    ap.add_argument("--repeat", type=int, default=5, help="runs per figure (best is kept)")
    ap.add_argument("--json", action="store_true", help="print the rows as one JSON list")
    ap.add_argument("--wall", action="store_true", help="wall-clock times (default: CPU time)")
    ap.add_argument(
        "--rounds",
        type=int,
        default=1,
        help="run the whole table this many times and print each row's medians (ours, esper; "
        "the ratio of the medians): steadier on a shared machine",
    )
    args = ap.parse_args(argv)
    if args.rounds < 1:
        ap.error("--rounds must be at least 1")
    global CLOCK
    CLOCK = time.perf_counter if args.wall else time.process_time
    rounds = []
    for i in range(args.rounds):
        rounds.append(run(args.n, args.repeat))
        if args.rounds > 1:
            print(f"round {i + 1}/{args.rounds} done (load {load()})", file=sys.stderr)
    rows = median_rows(rounds)
    if args.json:
        json.dump(rows, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
