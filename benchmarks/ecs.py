"""cgvr.ecs against esper, side by side in one process (issue 9's figures).

Rows: one move pass over Position+Velocity (100 k entities), a 3-term query, creating 100 k
entities, adding + removing a component on 10 k — a table-stored one (an archetype move per
toggle, deferred and batched) and a sparse-set one (``storage="sparse"``: no move) — and the
per-entity esper-style API. The anchor
is esper run on the same data in the same process; ratio = esper time / our time (>1: we are
faster). Vectorized rows keep the best of several runs; per-entity rows run ours and esper
alternately and keep the median of each (a shared machine's noise hits both alike). Times are
the process's CPU time (``time.process_time``: on a loaded machine the wall clock mostly
measures waiting for a core; everything here runs on one thread); ``--wall`` uses the wall
clock instead. Run: ``uv run python benchmarks/ecs.py [--n 100000] [--json] [--wall]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass

import esper
import numpy as np

from cgvr.ecs import System, Vec, World, component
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
    ours: Callable[[], object], anchor: Callable[[], object], repeat: int
) -> tuple[float, float]:
    """Median times (ms) of two functions run alternately, ``repeat`` times each."""
    a, b = [], []
    for _ in range(repeat):
        t = CLOCK()
        ours()
        a.append(CLOCK() - t)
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
            w = World()
            for i in range(n):
                w.create_entity(EPosition(), EVelocity(*vl[i]))
            w.flush()  # place whatever is still deferred: counted in our time
            holder["loop"] = w

        def ours_loop_columnar() -> None:
            w = World()
            for i in range(n):
                w.create_entity(Position2(), Velocity2(*vl[i]))
            w.flush()
            holder["loop_c"] = w

        t_ours_loop, t_esper_create = median_pair(ours_loop, esper_create, repeat)
        t_ours_loop_c, t_esper_create_c = median_pair(ours_loop_columnar, esper_create, repeat)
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

        def ours_per_entity() -> None:
            for _, (p, v) in wl.get_components(EPosition, EVelocity):
                p.x += v.x * dt
                p.y += v.y * dt

        ours_per_entity()
        t_ours, t_esper = median_pair(ours_per_entity, lambda: esper_move(dt), repeat + 2)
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

        t_ours_bulk, t_esper_edit = median_pair(ours_bulk_edit, esper_edit, repeat + 2)
        t_ours_edit, t_esper_edit_med = median_pair(ours_loop_edit, esper_edit, repeat + 2)
        t_ours_er, t_esper_er = median_pair(ours_edit_read, esper_edit_read, repeat + 2)
        t_ours_sb, t_esper_sb = median_pair(ours_sparse_bulk, esper_sparse_edit, repeat + 2)
        t_ours_se, t_esper_se = median_pair(ours_sparse_edit, esper_sparse_edit, repeat + 2)
        t_ours_sr, t_esper_sr = median_pair(ours_sparse_read, esper_sparse_read, repeat + 2)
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
                f"add on {edits}, query, remove on {edits}, query (per-entity; table storage)",
                t_ours_er,
                t_esper_er,
            )
        )
        rows.append(
            row(
                f"add on {edits}, query, remove on {edits}, query (per-entity; sparse storage)",
                t_ours_sr,
                t_esper_sr,
            )
        )
    finally:
        esper.switch_world("default")
        esper.delete_world(name)
    return rows


def _esper_move(dt: float) -> None:
    for _, (p, v) in esper.get_components(EPosition, EVelocity):
        p.x += v.x * dt
        p.y += v.y * dt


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
        f" several runs, per-entity rows: medians of alternating runs; {CLOCK.__name__}"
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
    args = ap.parse_args(argv)
    global CLOCK
    CLOCK = time.perf_counter if args.wall else time.process_time
    rows = run(args.n, args.repeat)
    if args.json:
        json.dump(rows, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
