"""The world: entities, archetype tables with columnar storage, queries, systems (paper §2).

* **Entity** (§2.2): nothing but an id. Ids are ints ``generation << 32 | index``; a deleted
  index is reused with the next generation, so an old id is never mistaken for a new entity.
* **Components** (§2.1): kept per *archetype* (the exact set of component types an entity has).
  A ``@component`` type is one NumPy structured array per archetype (a column per field); any
  other object lives in an object column (a list). Entities move between archetypes when
  components are added or removed — except for types declared ``storage="sparse"``, which
  live in sparse sets of their own (:mod:`cgvr.ecs.sparse`) and move nothing.
* **Systems** (§2.3): lock and key. A system declares the component types it needs; the system
  manager (:meth:`World.process`) runs the systems in priority order every tick. An entity that
  loses a component simply stops matching ("an entity dies: the move system just stops
  updating it").

Structural changes made while a system runs (create, delete, add, remove) go through a command
buffer applied at the safe point after that system, so no iteration ever sees a half-moved
entity, skips one or repeats one. Outside a system the per-entity calls are deferred too (staged
creations, per-type pending adds/removes, as flecs defers table moves) and applied by
``World._sync`` before anything reads the structure: one vectorized row move
(``World._move_rows``) per component type and source archetype.
"""

from __future__ import annotations

import collections
import contextlib
import gc
import itertools
import operator
import sys
import time
from array import array
from collections.abc import Callable, Iterable, Iterator
from typing import Any, Literal

import numpy as np

from cgvr.ecs.component import (
    VEC_CODES,
    ComponentView,
    FieldSpec,
    from_record,
    is_columnar,
    record_maker,
    schema_of,
    to_record,
)
from cgvr.ecs.errors import (
    ComponentTypeError,
    EcsError,
    MissingComponentError,
    StaleEntityError,
)
from cgvr.ecs.sparse import (
    STORAGES,
    ColumnStore,
    ObjectStore,
    SparseStore,
    Storage,
    declared_storage,
)

INDEX_BITS = 32
INDEX_MASK = (1 << INDEX_BITS) - 1
OnDelete = Literal["cascade", "orphan"]
_INT = (int, np.integer)
_GONE = object()  # a pending removal in the per-entity fast path
_NONE: dict[Any, Any] = {}  # what the fast paths look up in while a system runs (never written)


class _Fresh:
    """A pending add that follows a pending removal of the same type (a new component: fresh
    added tick, appended extras dropped), as opposed to a plain replacement."""

    __slots__ = ("value",)

    def __init__(self, value: Any) -> None:
        self.value = value


def _typecode(spec: FieldSpec) -> str:
    code = VEC_CODES.get(spec.dtype.str[1:])
    if code is None or array(code).itemsize != spec.dtype.itemsize:
        raise ComponentTypeError(f"field {spec.name}: {spec.dtype} columns are not supported")
    return code


_each = collections.deque(maxlen=0).extend  # run an iterator of calls at C speed


def _record_or_self(maker: Callable[[Any], Any] | None, comp: Any) -> Any:
    """A staged creation's stored value: the checked record of a columnar component (None
    when the fast check fails), a plain component itself."""
    return comp if maker is None else maker(comp)


def _table_ids(tids: np.ndarray) -> list[int]:
    """The distinct table ids (small non-negative ints) among ``tids``, ascending: a count
    per id (``np.unique`` sorts or hashes, ~100x slower on 10 k ids)."""
    if not len(tids):
        return []
    return np.flatnonzero(np.bincount(tids)).tolist()


def _as_slice(rows: np.ndarray) -> slice | None:
    """``rows`` as a slice when they are one ascending run of consecutive rows, else None."""
    k = len(rows)
    if not k or int(rows[-1]) - int(rows[0]) != k - 1:
        return None
    if k > 1 and not (np.diff(rows) == 1).all():
        return None
    return slice(int(rows[0]), int(rows[0]) + k)


def _i64(a: array) -> np.ndarray:
    """A transient NumPy view of an int64 array (use it within one expression: while a view
    lives, the array cannot grow)."""
    return np.frombuffer(a, np.int64)


@contextlib.contextmanager
def _gc_paused() -> Iterator[None]:
    """Pause the cyclic garbage collector while building a per-entity list (one tuple and a
    row object or two per entity, none in a reference cycle): left on, it would traverse the
    whole heap again and again as the allocations pile up — most of the cost of the list."""
    if not gc.isenabled():
        yield
        return
    gc.disable()
    try:
        yield
    finally:
        gc.enable()


def entity_index(entity: int) -> int:
    """The slot index of an entity id (low 32 bits)."""
    return entity & INDEX_MASK


def entity_generation(entity: int) -> int:
    """The generation of an entity id (high bits): bumped each time its slot is reused."""
    return entity >> INDEX_BITS


def _zeros(typecode: str, count: int) -> array:
    return array(typecode, [0]) * count  # one allocation, filled by doubling memcpy


class Table:
    """One archetype: the entities with exactly ``types``, their components column-wise.

    A columnar field is one flat :class:`array.array` (fast per-entity reads and writes, as a
    list) that NumPy views without copying (``np[t][name]``: ``(cap,)`` or ``(cap, d)``), so
    vectorized systems and the per-entity API share the same memory.
    """

    def __init__(self, tid: int, types: frozenset[type]) -> None:
        self.id = tid
        self.type_set = types
        self.types = tuple(sorted(types, key=lambda t: (t.__module__, t.__qualname__)))
        self._n = 0
        self.layout = 0  # bumped whenever rows are added, removed, moved or reallocated
        # per columnar type, row objects nobody held when they were written back, with their
        # Vec row views: (layout then, objects, {field: row views}); reused while the layout
        # is unchanged (World._row_objects), so a vectorized pass between two per-entity
        # loops costs a refresh of the scalar fields, not new objects and views
        # (also the allocation then: while the column buffers are the same, a row view still
        # views its row, so after rows moved the objects and views are reused as well, their
        # entities and scalar fields refreshed, new ones made only for added rows)
        # (and the entity ids the objects were given: when rows moved but the same entities
        # sit in the same rows again, the objects' ids need no resetting)
        self.spare: dict[type, tuple[int, list[Any], dict[str, list[np.ndarray]], int, array]] = {}
        self.rowents: dict[type, array] = {}  # per type out as row objects: their entity ids
        self.alloc = 0  # bumped whenever the column buffers are reallocated
        self.cap = 0
        self.ents_a = array("q")  # the ids, per-entity access; ``entities`` views it
        self.entities = np.zeros(0, np.int64)
        self.cols: dict[type, list[array]] = {}
        self.specs: dict[type, tuple[FieldSpec, ...]] = {}
        self.widths: dict[type, tuple[int, ...]] = {}
        self._flat: list[tuple[array, int]] = []  # every columnar field, for row moves
        self._ticks: list[array] = []
        self.np: dict[type, dict[str, np.ndarray]] = {}
        self.fields: dict[type, dict[str, Any]] = {}
        self.objs: dict[type, list[Any]] = {}
        self.added: dict[type, np.ndarray] = {}
        self.changed: dict[type, np.ndarray] = {}
        self.added_a: dict[type, array] = {}
        self.changed_a: dict[type, array] = {}
        # a type whose every row a vectorized system wrote: the tick, applied to the rows
        # lazily (effective changed tick = max(row's, this)); settle() before rows move
        self.chg_all: dict[type, int] = {}
        # columnar types whose rows are out as plain row objects (they hold the values until
        # World._retract writes them back): {type: [row object per row]}
        self.rowobj: dict[type, list[Any]] = {}
        # for their Vec fields: (the row views handed out, a copy of the column at the last
        # write-back: change detection)
        self.rowvec: dict[tuple[type, str], tuple[list[np.ndarray], np.ndarray]] = {}
        self.edge_add: dict[type, Table] = {}
        self.edge_remove: dict[type, Table] = {}
        for t in self.types:
            schema = schema_of(t)
            if schema is not None:
                self.specs[t] = schema.fields
                self.widths[t] = tuple(f.shape[0] if f.shape else 1 for f in schema.fields)
                self.cols[t] = [array(_typecode(f)) for f in schema.fields]
                self.np[t] = {}
                self.fields[t] = {}
            else:
                self.objs[t] = []
            self.added_a[t] = array("Q")
            self.changed_a[t] = array("Q")
            self.added[t] = np.zeros(0, np.uint64)
            self.changed[t] = np.zeros(0, np.uint64)

    @property
    def n(self) -> int:
        """The number of rows."""
        return self._n

    @n.setter
    def n(self, value: int) -> None:
        self._n = value
        self.layout += 1

    def reserve(self, need: int) -> bool:
        """Make room for ``need`` rows; True when the arrays were reallocated."""
        if need <= self.cap:
            return False
        self.layout += 1
        self.alloc += 1
        cap = max(8, self.cap * 2, need)
        n = self.n
        ents = _zeros("q", cap)
        ents[:n] = self.ents_a[:n]
        self.ents_a = ents
        self.entities = np.frombuffer(ents, dtype=np.int64)
        for t, arrs in self.cols.items():
            new_arrs = []
            views: dict[str, np.ndarray] = {}
            access: dict[str, Any] = {}
            for spec, old in zip(self.specs[t], arrs, strict=True):
                w = spec.shape[0] if spec.shape else 1
                new = _zeros(old.typecode, cap * w)
                new[: n * w] = old[: n * w]
                new_arrs.append(new)
                view = np.frombuffer(new, dtype=spec.dtype)
                if spec.shape:
                    view = view.reshape(cap, w)
                views[spec.name] = view
                access[spec.name] = view if spec.shape else new
            self.cols[t] = new_arrs
            self.np[t] = views
            self.fields[t] = access
        for t in self.types:
            for arrays, views in ((self.added_a, self.added), (self.changed_a, self.changed)):
                new = _zeros("Q", cap)
                new[:n] = arrays[t][:n]
                arrays[t] = new
                views[t] = np.frombuffer(new, dtype=np.uint64)
        self._flat = [
            (a, w) for t in self.cols for a, w in zip(self.cols[t], self.widths[t], strict=True)
        ]
        self._ticks = [*self.added_a.values(), *self.changed_a.values()]
        self.cap = cap
        return True

    def settle(self) -> None:
        """Fold the whole-column changed ticks into the rows (before rows move in or out)."""
        n = self.n
        for t, tick in self.chg_all.items():
            col = self.changed[t][:n]
            np.maximum(col, tick, out=col)
        self.chg_all.clear()

    def changed_since(self, t: type, since: int) -> np.ndarray:
        """Rows whose ``t`` was added or written after change tick ``since``."""
        if self.chg_all.get(t, 0) > since:
            return np.ones(self.n, bool)
        return self.changed[t][: self.n] > since

    def read(self, t: type, row: int) -> tuple[Any, ...]:
        """One columnar component's stored values at ``row`` (a record, in field order)."""
        out = []
        for spec, a in zip(self.specs[t], self.cols[t], strict=True):
            if spec.shape:
                w = spec.shape[0]
                out.append(a[row * w : (row + 1) * w])
            else:
                out.append(a[row])
        return tuple(out)

    def write(self, t: type, row: int, record: tuple[Any, ...]) -> None:
        for spec, a, v in zip(self.specs[t], self.cols[t], record, strict=True):
            if spec.shape:
                w = spec.shape[0]
                a[row * w : (row + 1) * w] = v
            else:
                a[row] = v

    def put_records(self, t: type, rows: Any, records: list[tuple[Any, ...]]) -> None:
        """Write one record per row (``rows``: an index array or a slice), field by field."""
        views = self.np[t]
        for j, spec in enumerate(self.specs[t]):
            views[spec.name][rows] = np.array([rec[j] for rec in records], spec.dtype)

    def remove_row(self, row: int) -> int | None:
        """Swap-remove ``row``; returns the entity moved into it (or None)."""
        last = self.n - 1
        moved = None
        if row != last:
            ents = self.ents_a
            ents[row] = ents[last]
            for a, w in self._flat:
                if w == 1:
                    a[row] = a[last]
                else:
                    a[row * w : (row + 1) * w] = a[last * w : (last + 1) * w]
            for lst in self.objs.values():
                lst[row] = lst[last]
            for a in self._ticks:
                a[row] = a[last]
            moved = ents[row]
        for lst in self.objs.values():
            lst.pop()
        self.n = last
        return moved


class Columns:
    """The field arrays of one columnar component in one batch: ``cols.x``, ``cols["pos"]``."""

    __slots__ = ("_arrays", "component_type")

    def __init__(self, component_type: type, arrays: dict[str, np.ndarray]) -> None:
        self.component_type = component_type
        self._arrays = arrays

    def __getattr__(self, name: str) -> np.ndarray:
        try:
            return self._arrays[name]
        except KeyError:
            raise AttributeError(
                f"{self.component_type.__name__} has no field {name!r}; "
                f"fields: {sorted(self._arrays)}"
            ) from None

    __getitem__ = __getattr__

    def __setattr__(self, name: str, value: Any) -> None:
        if name in Columns.__slots__:
            object.__setattr__(self, name, value)
            return
        arrays = self._arrays
        if name not in arrays:
            raise AttributeError(f"{self.component_type.__name__} has no field {name!r}")
        target = arrays[name]
        if value is not target:  # `cols.x += v` already wrote in place
            target[...] = value

    __setitem__ = __setattr__

    def fields(self) -> list[str]:
        return list(self._arrays)


class Batch:
    """The entities of one archetype that match a query, as arrays (the vectorized API).

    ``read(T)`` gives read-only field arrays, ``write(T)`` (also ``batch[T]``) writable ones and
    marks the component changed on every row. Object components come as the list of objects.
    ``mask`` is set (a bool array over the rows) when the query filters on added/changed.

    A query with a sparse-set term (``storage="sparse"``) cannot hand out contiguous columns:
    its batches are the archetype's matching rows only (``rows``, the table rows, ascending)
    and every array is *gathered* (a copy). Arrays from ``write(T)`` are scattered back into
    the storage — those rows marked changed — when the loop moves on to the next batch (or
    ends); ``mask`` is then never set (the added/changed filter already chose ``rows``).
    Sparse components come gathered in every batch; ``present(T)`` says which rows have an
    optional one (absent rows hold zeros / None).
    """

    def __init__(
        self,
        world: World,
        table: Table,
        mask: np.ndarray | None = None,
        rows: np.ndarray | None = None,
    ) -> None:
        if table.rowobj:
            world._retract(table)
        self.world = world
        self.table = table
        self.rows = rows
        self.mask = mask
        self._commit: list[tuple[Table, type, np.ndarray, Columns]] = []
        if rows is None:
            self.n = table.n
            ents = table.entities[: table.n]
        else:
            self.n = len(rows)
            ents = table.entities[rows]
        ents.flags.writeable = False
        self.entities = ents

    def __len__(self) -> int:
        return self.n

    def has(self, component_type: type) -> bool:
        """Whether the archetype has ``component_type`` (a sparse type: any row has it)."""
        s = self.world._sparse.get(component_type)
        if s is not None:
            return bool(self.present(component_type).any())
        return component_type in self.table.type_set

    def present(self, component_type: type) -> np.ndarray:
        """Which rows of the batch have ``component_type`` (for optional terms)."""
        s = self.world._sparse.get(component_type)
        if s is not None:
            return s.has_mask(self.entities & INDEX_MASK)
        return np.full(self.n, component_type in self.table.type_set)

    def _table_rows(self) -> Any:
        """The table rows of the batch (for per-entity iteration)."""
        if self.rows is not None:
            return self.rows.tolist()
        if self.mask is not None:
            return np.flatnonzero(self.mask).tolist()
        return range(self.n)

    def _cols(self, t: type, writeable: bool) -> Columns | list[Any] | None:
        table = self.table
        s = self.world._sparse.get(t) if self.world._sparse else None
        if s is not None:
            if not s.columnar:
                return s.gather(self.entities)
            return self._gather(s.table, t, s.rows_of(self.entities & INDEX_MASK), writeable)
        if t not in table.type_set:
            return None
        if self.rows is not None:
            return self._gather(table, t, self.rows, writeable)
        if t in table.objs:
            return table.objs[t]
        n = table.n
        arrays = {}
        for name, view in table.np[t].items():
            a = view[:n]
            if not writeable:
                a = a.view()
                a.flags.writeable = False
            arrays[name] = a
        return Columns(t, arrays)

    def _gather(self, table: Table, t: type, rows: np.ndarray, writeable: bool) -> Any:
        """Copies of ``t``'s values at ``rows`` of ``table`` (-1: absent → zeros / None)."""
        have = rows >= 0
        if t in table.objs:
            objs = table.objs[t]
            return [objs[r] if r >= 0 else None for r in rows.tolist()]
        n = table.n
        arrays = {}
        for name, view in table.np[t].items():
            if have.all():
                a = view[:n][rows]
            else:
                a = np.zeros((len(rows), *view.shape[1:]), view.dtype)
                a[have] = view[:n][rows[have]]
            if not writeable:
                a.flags.writeable = False
            arrays[name] = a
        cols = Columns(t, arrays)
        if writeable:
            self._commit.append((table, t, rows, cols))
        return cols

    def commit(self) -> None:
        """Scatter what was written into gathered arrays back into the storage (rows marked
        changed). Called by the query when the loop leaves the batch."""
        commit, self._commit = self._commit, []
        tick = self.world._change_tick
        for table, t, rows, cols in commit:
            if table.rowobj:
                self.world._retract(table)
            if table.chg_all:
                table.settle()
            have = rows >= 0
            sel = rows[have]
            n = table.n
            if len(sel) and sel.max() >= n:  # rows moved under the batch: nothing to write
                continue
            for name, view in table.np[t].items():
                view[:n][sel] = cols._arrays[name][have]
            table.changed[t][sel] = tick

    def read(self, component_type: type) -> Any:
        """Read-only arrays of a component's fields (None for an absent optional one)."""
        return self._cols(component_type, False)

    def write(self, component_type: type) -> Any:
        """Writable arrays of a component's fields; marks the rows changed."""
        cols = self._cols(component_type, True)
        if cols is not None and self.rows is None and component_type in self.table.type_set:
            # every row changed: one tick for the column (Table.settle)
            self.table.chg_all[component_type] = self.world._change_tick
        return cols

    __getitem__ = write

    def added_mask(self, component_type: type, since: int) -> np.ndarray:
        """Rows whose ``component_type`` was added after change tick ``since``."""
        return self.world._tick_mask(self, component_type, since, "added")

    def changed_mask(self, component_type: type, since: int) -> np.ndarray:
        """Rows whose ``component_type`` was added or written after change tick ``since``."""
        return self.world._tick_mask(self, component_type, since, "changed")


class Query:
    """Entities with all of ``types``, none of ``without``; ``optional`` ones when present."""

    def __init__(
        self,
        world: World,
        types: tuple[type, ...],
        without: tuple[type, ...] = (),
        optional: tuple[type, ...] = (),
        added: tuple[type, ...] = (),
        changed: tuple[type, ...] = (),
        since: int = 0,
    ) -> None:
        self.world = world
        self.types = tuple(types)
        self.without = tuple(without)
        self.optional = tuple(optional)
        self.added = tuple(added)
        self.changed = tuple(changed)
        self.since = since
        required = set(self.types) | set(self.added) | set(self.changed)
        self._required = frozenset(required)

    def _has_sparse(self) -> bool:
        w = self.world
        if not w._sparse:
            return False
        for t in (*self._required, *self.without, *self.optional):
            if w._store(t) is not None:
                return True
        return False

    def tables(self) -> list[Table]:
        if self._has_sparse():
            return [t for t, _ in self.world._sparse_plan(self._required, frozenset(self.without))]
        return self.world._match(self._required, frozenset(self.without))

    def batches(self) -> Iterator[Batch]:
        """One :class:`Batch` per non-empty matching archetype."""
        if self.world._vwatch and (self.changed or self.added):
            self.world._settle_vecs()
        if self._has_sparse():
            yield from self._sparse_batches()
            return
        for table in self.tables():
            if table.n == 0:
                continue
            if table.rowobj:
                self.world._retract(table)
            mask = None
            n = table.n
            for t in self.added:
                m = table.added[t][:n] > self.since
                mask = m if mask is None else mask & m
            for t in self.changed:
                m = table.changed_since(t, self.since)
                mask = m if mask is None else mask & m
            if mask is not None and not mask.any():
                continue
            yield Batch(self.world, table, mask)

    def _sparse_batches(self) -> Iterator[Batch]:
        """Batches of a query with a sparse term: the matching rows of each archetype,
        decided up front (a snapshot: changes made while iterating never skip or repeat)."""
        w = self.world
        plan = w._sparse_plan(self._required, frozenset(self.without))
        for table, rows in plan:
            if table.rowobj:
                w._retract(table)
            if self.added or self.changed:
                if rows is None:
                    rows = np.arange(table.n)
                keep = np.ones(len(rows), bool)
                ents = table.entities[rows]
                for t in self.added:
                    keep &= w._ticks_at(table, rows, ents, t, "added") > self.since
                for t in self.changed:
                    keep &= w._ticks_at(table, rows, ents, t, "changed") > self.since
                rows = rows[keep]
            if rows is not None and not len(rows):
                continue
            batch = Batch(w, table, None, rows)
            try:
                yield batch
            finally:
                batch.commit()

    def entities(self) -> np.ndarray:
        """The matching entity ids (int64)."""
        parts = [b.entities if b.mask is None else b.entities[b.mask] for b in self.batches()]
        return np.concatenate(parts) if parts else np.zeros(0, np.int64)

    def count(self) -> int:
        return sum(int(b.n if b.mask is None else b.mask.sum()) for b in self.batches())

    def __iter__(self) -> Iterator[tuple[int, tuple[Any, ...]]]:
        """Per entity: ``(entity, (component, ...))`` for ``types`` then ``optional`` (or None)."""
        want = self.types + self.optional
        for b in self.batches():
            yield from self.world._rows(b.table, want, b._table_rows())


class System:
    """A system (paper §2.3): the lock is ``requires`` (+ ``without``); the key an entity's types.

    Override :meth:`process_batch` for a vectorized system (NumPy/Numba over whole columns) or
    :meth:`update` for a per-entity one; :meth:`process` itself for anything else. The system
    manager calls ``process(*args)`` each tick, higher ``priority`` first, and sets
    ``self.world``; ``self.last_tick`` is the change tick of its previous run (for
    :meth:`Batch.changed_mask`).
    """

    requires: tuple[type, ...] = ()
    without: tuple[type, ...] = ()
    optional: tuple[type, ...] = ()
    priority: int = 0
    world: World
    last_tick: int = 0

    @property
    def name(self) -> str:
        return type(self).__name__

    def query(self) -> Query:
        return self.world.query(*self.requires, without=self.without, optional=self.optional)

    def process(self, *args: Any, **kwargs: Any) -> None:
        for batch in self.query().batches():
            self.process_batch(batch, *args, **kwargs)

    def process_batch(self, batch: Batch, *args: Any, **kwargs: Any) -> None:
        want = self.requires + self.optional
        for entity, comps in self.world._rows(batch.table, want, batch._table_rows()):
            self.update(entity, comps, *args, **kwargs)

    def update(self, entity: int, components: tuple[Any, ...], *args: Any, **kwargs: Any) -> None:
        raise NotImplementedError(
            f"{self.name}: override update(entity, components, ...) or process_batch(batch, ...)"
        )


class Entity:
    """The paper's sealed Entity class (Fig. 3): an id and accessors, nothing else.

    A convenience handle over an id (``world.entity(e)``); the world's API takes the plain
    ids. Subclassing is refused: behaviour belongs in components and systems (§2.2).
    """

    __slots__ = ("id", "world")

    def __init__(self, world: World, entity_id: int) -> None:
        world._index(entity_id)
        self.world = world
        self.id = int(entity_id)

    def __init_subclass__(cls, **kwargs: Any) -> None:
        raise TypeError(
            "Entity is sealed (paper §2.2): put new behaviour in a component and a system"
        )

    def get(self, component_type: type) -> Any:
        """The first component of a type (the paper's ``GetComponent<T>()``)."""
        return self.world.component_for_entity(self.id, component_type)

    def get_all(self, component_type: type) -> list[Any]:
        """All components of a type (the paper's ``components.OfType<T>()``)."""
        return self.world.components_for_entity(self.id, component_type)

    def has(self, *component_types: type) -> bool:
        return self.world.has_components(self.id, *component_types)

    def add(self, component: Any) -> Entity:
        self.world.add_component(self.id, component)
        return self

    def remove(self, component_type: type) -> Any:
        return self.world.remove_component(self.id, component_type)

    @property
    def components(self) -> tuple[Any, ...]:
        return self.world.components_for_entity(self.id)

    def __int__(self) -> int:
        return self.id

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Entity) and other.id == self.id and other.world is self.world

    def __hash__(self) -> int:
        return hash(self.id)

    def __repr__(self) -> str:
        return f"Entity({self.id})"


class World:
    """Entities, their components in archetype tables, and the system manager."""

    # Slots, not an instance dict: CPython 3.11 keeps at most 30 attributes of an instance
    # inline; a World has about fifty, so its dict would be materialized and every method
    # call (``w.add_component(...)``) and attribute load would lose its specialization (about
    # 20 ns a call, measured). ``__dict__`` stays for anything else set on a world.
    __slots__ = (
        "__dict__",
        "__weakref__",
        "_buffer",
        "_bulk_rows",
        "_by_types",
        "_change_tick",
        "_children",
        "_colset",
        "_cstages",
        "_cstages_live",
        "_dead",
        "_dirty",
        "_epoch",
        "_extra",
        "_fast",
        "_free",
        "_freshes",
        "_gen",
        "_known",
        "_live",
        "_loc_r",
        "_loc_t",
        "_match_cache",
        "_observers",
        "_parent",
        "_pd",
        "_pd_add",
        "_pd_add_live",
        "_pd_live",
        "_pd_rm",
        "_plain",
        "_rows_cache",
        "_running",
        "_sp_live",
        "_sp_objs",
        "_sparse",
        "_srows_cache",
        "_sst_ids",
        "_sstages",
        "_sstages_live",
        "_stage_table",
        "_stages",
        "_stages_live",
        "_storage",
        "_systems",
        "_table_only",
        "_tables",
        "_tick2",
        "_vwatch",
        "_watched",
        "plain_storage",
        "strict",
        "system_times",
        "ticks",
    )

    def __init__(self, *, strict: bool = False, plain_storage: Storage = "table") -> None:
        """``strict``: only ``@component`` types may be added (every component columnar).
        ``plain_storage``: how plain (non-``@component``) classes that declare no storage of
        their own are stored — ``"table"`` (archetype object columns, the default) or
        ``"sparse"`` (one sparse set per type, esper's layout: what ``cgvr.ecs.esper``'s worlds
        use)."""
        if plain_storage not in STORAGES:
            raise EcsError(f"plain_storage must be 'table' or 'sparse', not {plain_storage!r}")
        self.strict = strict
        self.plain_storage: Storage = plain_storage
        # per slot, flat int arrays (no GC traversal; NumPy views them for bulk updates)
        # per slot: its generation while an entity lives in it; a free slot holds -1 - the
        # generation its next entity gets (one comparison validates an id)
        self._gen = array("q", [-1])
        self._live: set[int] = set()  # the live ids (one set lookup validates an id)
        self._loc_t = array("q", [-1])
        self._loc_r = array("q", [-1])
        self._free: list[int] = []
        self._tables: list[Table] = []
        self._by_types: dict[frozenset[type], Table] = {}
        self._epoch = 0
        self._change_tick = 1
        self._tick2 = (1, 1)  # (added, changed) of a component added now (ObjectStore)
        self._dead: dict[int, None] = {}
        self._buffer: list[tuple[Any, ...]] = []
        self._running = 0
        self._systems: list[Any] = []
        self._observers: dict[str, dict[type, list[Callable[[int, Any], None]]]] = {
            "add": {},
            "remove": {},
        }
        self._parent: dict[int, int] = {}
        self._children: dict[int, dict[int, OnDelete]] = {}
        self._extra: dict[tuple[int, type], list[Any]] = {}
        self._match_cache: dict[tuple[frozenset[type], frozenset[type]], list[Table]] = {}
        self._rows_cache: dict[tuple[type, ...], tuple[int, list[Any]]] = {}
        self._srows_cache: dict[tuple[type, ...], tuple[tuple[int, ...], list[Any]]] = {}
        # Vec fields read through live views since the last safe point: (view id, field) ->
        # (view, field, the vector then); an in-place write shows as a difference
        self._vwatch: dict[tuple[int, str], tuple[ComponentView, str, np.ndarray]] = {}
        self._known: set[type] = set()
        # Deferred per-entity structural changes (flecs-style), applied by _sync before the
        # next read. _dirty: something is pending. _pd: per unobserved type, {entity: value |
        # _Fresh | _GONE}; _pd_add: the same dicts for the plain types add_component may record
        # unvalidated. _stages: per signature (the component types of a create_entity call, in
        # call order), the (entity, components) created but not yet placed. The *_live names
        # are what the fast paths read: these dicts, or an empty one while a system runs.
        self._dirty = False
        self._freshes = False  # a _Fresh value is pending somewhere
        self._pd: dict[type, dict[int, Any]] = {}
        self._pd_add: dict[type, Any] = {}
        self._stages: dict[tuple[type, ...], tuple[array, list[Any]]] = {}
        self._stage_table: dict[tuple[type, ...], Table] = {}
        # ... and per signature with @component values: (ids, records, per type a record maker)
        self._cstages: dict[tuple[type, ...], tuple[array, list[Any], tuple[Any, ...]]] = {}
        self._pd_rm: dict[type, Any] = {}  # _pd's dicts (table types only: the sparse object
        # stores sit in _sp_objs, so the lookup itself says table or sparse)
        self._pd_live, self._pd_add_live, self._stages_live = (
            self._pd_rm,
            self._pd_add,
            self._stages,
        )
        self._cstages_live = self._cstages
        # ... and per signature of unobserved sparse object types only: their stores (the
        # entity is staged into the empty archetype, its components written to the stores)
        self._sstages: dict[tuple[type, ...], tuple[ObjectStore, ...]] = {}
        self._sstages_live = self._sstages
        self._sst_ids = array("q")  # is _stages[()]'s id array once a sparse signature is known
        self._colset: set[type] = set()  # columnar types _prep validated
        self._plain: set[type] = set()  # object component types _prep accepted as they are
        self._fast: set[type] = set()  # ... and not observed: add_component's fast path
        self._watched: set[type] = set()  # types with an observer (no deferred fast path)
        # Sparse-set storage (cgvr.ecs.sparse): per sparse type its store (the unobserved
        # object stores also sit in _sp_objs: add/remove_component's fast paths);
        # each store's ``version`` counts its changes (the per-entity query caches key on it);
        # _table_only: types seen to be table-stored; _storage: per-world declarations
        self._sparse: dict[type, SparseStore] = {}
        # ... the unobserved sparse object stores alone (one lookup answers "a fast sparse
        # type" on the per-entity paths); _sp_live: it, or an empty dict while a system runs
        self._sp_objs: dict[type, ObjectStore] = {}
        self._sp_live = self._sp_objs
        self._table_only: set[type] = set()
        self._storage: dict[type, Storage] = getattr(self, "_storage", {})
        self.system_times: dict[str, float] = {}
        self.ticks = 0
        self._table(frozenset())

    # -- tables -------------------------------------------------------------------------------

    def _table(self, types: frozenset[type]) -> Table:
        table = self._by_types.get(types)
        if table is None:
            table = Table(len(self._tables), types)
            self._tables.append(table)
            self._by_types[types] = table
            self._match_cache.clear()
            self._known |= types
        return table

    def _with(self, table: Table, t: type) -> Table:
        nxt = table.edge_add.get(t)
        if nxt is None:
            nxt = table.edge_add[t] = self._table(table.type_set | {t})
        return nxt

    def _without(self, table: Table, t: type) -> Table:
        nxt = table.edge_remove.get(t)
        if nxt is None:
            nxt = table.edge_remove[t] = self._table(table.type_set - {t})
        return nxt

    def _match(self, required: frozenset[type], without: frozenset[type]) -> list[Table]:
        if self._dirty:
            self._sync()
        key = (required, without)
        hit = self._match_cache.get(key)
        if hit is None:
            hit = [t for t in self._tables if required <= t.type_set and not (without & t.type_set)]
            self._match_cache[key] = hit
        return hit

    # -- entity ids ---------------------------------------------------------------------------

    def _index(self, entity: int) -> int:
        """The slot of a live entity, or StaleEntityError saying why the id is not usable."""
        if type(entity) is not int:
            if not isinstance(entity, _INT) or isinstance(entity, bool):
                raise StaleEntityError(f"{entity!r} is not an entity id (ids are ints)")
            entity = int(entity)
        idx = entity & INDEX_MASK
        gen = entity >> INDEX_BITS
        if entity <= 0 or idx >= len(self._gen) or idx == 0:
            raise StaleEntityError(f"entity {entity} was never created in this world")
        slot = self._gen[idx]
        if slot != gen:
            raise StaleEntityError(
                f"entity {entity} was deleted (index {idx}, generation {gen}; the slot is now "
                f"at generation {slot if slot >= 0 else -1 - slot}): drop the stale id"
            )
        return idx

    def _new_id(self) -> int:
        if self._free:
            idx = self._free.pop()
            g = self._gen[idx] = -1 - self._gen[idx]
        else:
            idx = len(self._gen)
            g = 0
            self._gen.append(0)
            self._pad_locations()
        entity = (g << INDEX_BITS) | idx
        self._live.add(entity)
        return entity

    def _pad_locations(self) -> None:
        """Staged creations append to ``_gen`` only; give their slots locations."""
        pad = len(self._gen) - len(self._loc_t)
        if pad > 0:
            minus_one = b"\xff" * (8 * pad)  # int64 -1
            self._loc_t.frombytes(minus_one)
            self._loc_r.frombytes(minus_one)

    def _set_running(self, delta: int) -> None:
        """Enter (+1) or leave (-1) a running system; the deferred fast paths are off inside."""
        self._running += delta
        self._cstages_live = _NONE if self._running else self._cstages
        self._sstages_live = _NONE if self._running else self._sstages
        self._sp_live = _NONE if self._running else self._sp_objs
        if self._running:
            self._pd_live, self._pd_add_live, self._stages_live = _NONE, _NONE, _NONE
        else:
            self._pd_live, self._pd_add_live, self._stages_live = (
                self._pd_rm,
                self._pd_add,
                self._stages,
            )

    def _where(self, entity: int) -> tuple[Table, int]:
        if self._dirty:
            self._sync()
        idx = self._index(entity)
        t = self._loc_t[idx]
        if t < 0:
            raise EcsError(
                f"entity {entity} was created inside the running system; it exists once that "
                "system has finished (the command buffer is applied at the safe point)"
            )
        return self._tables[t], self._loc_r[idx]

    # -- components in and out ---------------------------------------------------------------

    def _prep(self, comp: Any, alias: type | None = None) -> tuple[type, Any]:
        """(storage type, stored value): columnar values become validated records."""
        if comp is None or isinstance(comp, type):
            what = "None" if comp is None else f"the class {comp.__name__}"
            raise ComponentTypeError(
                f"cannot add {what} as a component: pass an instance, e.g. Position(x=0, y=0)"
            )
        if isinstance(comp, ComponentView):
            comp = comp.value()
        t = type(comp)
        if alias is not None:
            if is_columnar(t) or is_columnar(alias):
                raise ComponentTypeError(
                    f"type_alias is for object components; {t.__name__} is columnar"
                )
            t = alias
        schema = schema_of(t)
        if schema is None:
            sparse = self._store(t) is not None
            if self.strict and not (sparse and "__ecs_name__" in t.__dict__):
                raise ComponentTypeError(
                    f"{t.__name__} is not a @component type; this world is strict (columnar "
                    "only): declare it with @component and typed fields"
                )
            if alias is None:
                self._plain.add(t)
                if not sparse and t not in self._watched:
                    self._fast.add(t)
            return t, comp
        if t not in self._colset:
            self._colset.add(t)
            self._store(t)
        return t, to_record(t, schema, comp)

    # -- sparse-set storage ------------------------------------------------------------------

    def set_storage(self, component_type: type, storage: Storage) -> None:
        """Store ``component_type`` as ``"sparse"`` (a sparse set: adding or removing it moves
        no archetype row; for often-toggled tags) or ``"table"`` (archetype columns, the
        default: contiguous columns for vectorized systems) in this world, overriding what the
        class declares. Declare it before the type is first used in the world."""
        if storage not in STORAGES:
            raise EcsError(f"storage must be 'table' or 'sparse', not {storage!r}")
        if not isinstance(component_type, type):
            raise ComponentTypeError(f"{component_type!r} is not a component type")
        used = (
            component_type in self._known
            or component_type in self._sparse
            or component_type in self._plain
            or component_type in self._colset
        )
        if used and self.storage(component_type) != storage:
            raise EcsError(
                f"{component_type.__name__} is already stored as {self.storage(component_type)!r}"
                " in this world; set its storage before its first use (or declare it on the "
                "class: @component(storage=...))"
            )
        self._storage[component_type] = storage
        self._table_only.discard(component_type)

    def storage(self, component_type: type) -> Storage:
        """How this world stores ``component_type``: ``"table"`` or ``"sparse"``."""
        return "sparse" if self._store(component_type) is not None else "table"

    def _store(self, t: Any) -> SparseStore | None:
        """The sparse store of ``t`` (made on first use of a sparse type), None for a table
        type."""
        s = self._sparse.get(t)
        if s is not None or t in self._table_only:
            return s
        if not isinstance(t, type):
            return None
        storage = self._storage.get(t) or declared_storage(t)
        if storage is None:
            storage = "table" if is_columnar(t) else self.plain_storage
        if storage != "sparse":
            self._table_only.add(t)
            return None
        s = self._sparse[t] = (
            ColumnStore(t, Table(-1, frozenset({t}))) if is_columnar(t) else ObjectStore(t)
        )
        if t not in self._watched and isinstance(s, ObjectStore):
            self._sp_objs[t] = s  # add/remove_component's fast paths
        return s

    def _sparse_plan(
        self, required: frozenset[type], without: frozenset[type]
    ) -> list[tuple[Table, np.ndarray | None]]:
        """The archetypes and rows matching a query with sparse terms: ``(table, rows)``,
        rows ascending (None: every row). With a required sparse term the smallest sparse set
        drives the search (its entities, filtered by the other sparse sets, grouped by the
        archetype they live in); otherwise each matching archetype's rows are filtered."""
        sp = self._sparse
        req_s = [sp[t] for t in required if self._store(t) is not None]
        wo_s = [sp[t] for t in without if self._store(t) is not None]
        tables = self._match(
            frozenset(t for t in required if t not in sp),
            frozenset(t for t in without if t not in sp),
        )
        out: list[tuple[Table, np.ndarray | None]] = []
        if req_s:
            base = min(req_s, key=len)
            n = len(base)
            if not n or not tables:
                return out
            idx = base.entities() & INDEX_MASK
            keep = np.ones(n, bool)
            for s in req_s:
                if s is not base:
                    keep &= s.has_mask(idx)
            for s in wo_s:
                keep &= ~s.has_mask(idx)
            idx = idx[keep]
            tids = _i64(self._loc_t)[idx]
            rows = _i64(self._loc_r)[idx]
            by_id = {t.id: t for t in tables}
            order = np.argsort(tids, kind="stable")
            tids, rows = tids[order], rows[order]
            cuts = np.flatnonzero(np.diff(tids)) + 1
            for ts, rs in zip(np.split(tids, cuts), np.split(rows, cuts), strict=True):
                table = by_id.get(int(ts[0])) if len(ts) else None
                if table is not None:
                    out.append((table, np.sort(rs)))
            out.sort(key=lambda tr: tr[0].id)
            return out
        for table in tables:
            n = table.n
            if not n:
                continue
            if wo_s:
                idx = table.entities[:n] & INDEX_MASK
                keep = np.ones(n, bool)
                for s in wo_s:
                    keep &= ~s.has_mask(idx)
                if not keep.all():
                    if keep.any():
                        out.append((table, np.flatnonzero(keep)))
                    continue
            out.append((table, None))
        return out

    def _ticks_at(
        self, table: Table, rows: np.ndarray, ents: np.ndarray, t: type, kind: str
    ) -> np.ndarray:
        """The added or changed ticks of ``t`` for some rows of ``table`` (0 where absent)."""
        s = self._sparse.get(t) if self._sparse else None
        if s is not None:
            return s.ticks_of(ents, kind)
        have = rows >= 0
        src = (table.added if kind == "added" else table.changed)[t][: table.n]
        out = np.zeros(len(rows), np.uint64)
        out[have] = src[rows[have]]
        if kind == "changed" and t in table.chg_all:
            out[have] = np.maximum(out[have], table.chg_all[t])
        return out

    def _tick_mask(self, batch: Batch, t: type, since: int, kind: str) -> np.ndarray:
        table = batch.table
        if batch.rows is None and not (self._sparse and t in self._sparse):
            if kind == "added":
                return table.added[t][: batch.n] > since
            return table.changed_since(t, since)
        rows = batch.rows if batch.rows is not None else np.arange(batch.n)
        return self._ticks_at(table, rows, batch.entities, t, kind) > since

    def _sget(self, s: SparseStore, entity: int) -> Any:
        """What the per-entity API hands out for an entity's sparse component (_GONE: none)."""
        if not s.columnar:
            return s.vals.get(entity, _GONE)  # type: ignore[union-attr]
        r = s.row(entity)  # type: ignore[union-attr]
        return _GONE if r < 0 else self._sview(s, r, entity)  # type: ignore[arg-type]

    def _sview(self, s: ColumnStore, r: int, entity: int) -> Any:
        """A live view of row ``r`` of a columnar sparse store."""
        tb, t = s.table, s.t
        view = t.__ecs_view__.__new__(t.__ecs_view__)  # type: ignore[attr-defined]
        view._world = self
        view.entity = entity
        view._cols = tb.fields[t]
        view._ch = tb.changed_a[t]
        view._row = r
        view._ep = self._epoch
        return view

    def _sparse_add(self, entity: int, s: SparseStore, value: Any) -> None:
        """Add or replace a sparse component now (outside a running system)."""
        code = s.put(entity, value, self._change_tick)
        if code == 2:
            self._epoch += 1  # the columns were reallocated: live views re-locate
        if code and self._extra:
            self._extra.pop((entity, s.t), None)
        if self._observers["add"].get(s.t):
            self._notify("add", s.t, entity, self._sget(s, entity))

    def _sparse_remove(self, entity: int, s: SparseStore) -> Any:
        """Remove a sparse component now; returns its (detached) value."""
        value = s.value(entity)
        s.take(entity)
        if s.columnar:
            self._epoch += 1  # views of it (and of the row moved into its place) re-locate
        if self._extra:
            self._extra.pop((entity, s.t), None)
        if self._observers["remove"].get(s.t):
            self._notify("remove", s.t, entity, value)
        return value

    def _place(self, entity: int, table: Table, values: dict[type, Any], ticks: dict) -> None:
        if table.rowobj:
            self._retract(table)
        if table.chg_all:
            table.settle()
        idx = entity & INDEX_MASK
        row = table.n
        table.reserve(row + 1)
        table.ents_a[row] = entity
        for t in table.cols:
            table.write(t, row, values[t])
        for t, lst in table.objs.items():
            lst.append(values[t])
        tick = self._change_tick
        added, changed = table.added_a, table.changed_a
        for t in table.types:
            a, c = ticks.get(t, (tick, tick))
            added[t][row] = a
            changed[t][row] = c
        table.n = row + 1
        self._loc_t[idx] = table.id
        self._loc_r[idx] = row
        self._epoch += 1

    def _prepare_move(self, src: Table, dst: Table) -> None:
        """Before rows move: row objects written back, whole-column ticks folded in."""
        for table in (src, dst):
            if table.rowobj:
                self._retract(table)
            if table.chg_all:
                table.settle()

    def _unplace(self, table: Table, row: int) -> None:
        if table.rowobj:
            self._retract(table)
        moved = table.remove_row(row)
        if moved is not None:
            self._loc_r[moved & INDEX_MASK] = row
        self._epoch += 1

    def _value(self, table: Table, row: int, t: type) -> Any:
        """A detached value of a stored component (columnar: a dataclass instance)."""
        if t in table.objs:
            return table.objs[t][row]
        ro = table.rowobj.get(t)
        if ro is not None:
            return ro[row].value()
        return from_record(t, schema_of(t), table.read(t, row))  # type: ignore[arg-type]

    def _view(self, table: Table, row: int, t: type, entity: int) -> Any:
        if t in table.objs:
            return table.objs[t][row]
        ro = table.rowobj.get(t)
        if ro is not None:
            return ro[row]
        view = t.__ecs_view__.__new__(t.__ecs_view__)  # type: ignore[attr-defined]
        view._world = self
        view.entity = entity
        view._cols = table.fields[t]
        view._ch = table.changed_a[t]
        view._row = row
        view._ep = self._epoch
        return view

    def _view_row(self, view: ComponentView) -> tuple[Table, int, type]:
        """Where a view's component lives now (MissingComponentError once it was removed)."""
        table, row = self._where(view.entity)
        t = view.component_type
        s = self._sparse.get(t) if self._sparse else None
        if s is not None:
            r = s.row(view.entity)
            if r < 0:
                raise MissingComponentError(
                    f"entity {view.entity} no longer has a {t.__name__} component (it was removed)"
                )
            return s.table, r, t
        if table.rowobj:
            self._retract(table)
        if t not in table.cols:
            raise MissingComponentError(
                f"entity {view.entity} no longer has a {t.__name__} component (it was removed)"
            )
        return table, row, t

    def _view_value(self, view: ComponentView) -> Any:
        return self._value(*self._view_row(view))

    def _locate_view(self, view: ComponentView) -> None:
        table, row, t = self._view_row(view)
        view._cols = table.fields[t]
        view._ch = table.changed_a[t]
        view._row = row
        view._ep = self._epoch

    def _rows(
        self, table: Table, want: tuple[type, ...], rows: Iterable[int]
    ) -> Iterator[tuple[int, tuple[Any, ...]]]:
        ents = table.ents_a
        sp = self._sparse
        if sp and not sp.keys().isdisjoint(want):
            for r in rows:
                e = ents[r]
                out = []
                for t in want:
                    if t in sp:
                        c = self._sparse_get(e, t)
                        out.append(None if c is _GONE else c)
                    else:
                        out.append(self._view(table, r, t, e) if t in table.type_set else None)
                yield e, tuple(out)
            return
        present = [t if t in table.type_set else None for t in want]
        for r in rows:
            e = ents[r]
            yield e, tuple(None if t is None else self._view(table, r, t, e) for t in present)

    def _notify(self, kind: str, t: type, entity: int, value: Any) -> None:
        fns = self._observers[kind].get(t)
        if fns:
            with self.deferred():
                for fn in list(fns):
                    fn(entity, value)

    # -- the per-entity API (esper's names and semantics) ------------------------------------

    def entity(self, entity: int) -> Entity:
        """A sealed :class:`Entity` handle for an id."""
        return Entity(self, entity)

    def create_entity(self, *components: Any) -> int:
        """A new entity with optional components; returns its id.

        The fast paths (esper's cost): once a signature (the component types of a call, in
        order) has been seen with only plain, unobserved object components, a new entity of it
        is staged (id allocated, row appended at the next read in one batch per archetype);
        with only unobserved sparse object components, they go into their sparse sets at once
        and the entity's (empty-archetype) row is staged; with ``@component`` values too, the
        values are staged as checked records.
        """
        k = len(components)  # the signature, without tuple(map(...))'s ~150 ns
        if k == 2:
            c0, c1 = components
            sig: tuple[type, ...] = (type(c0), type(c1))
        elif k == 1:
            sig = (type(components[0]),)
        elif k == 3:
            c0, c1, c2 = components
            sig = (type(c0), type(c1), type(c2))
        else:
            sig = tuple(map(type, components))
        st = None if self._sstages_live else self._stages_live.get(sig)
        if st is not None:
            free = self._free
            if free:
                idx = free.pop()
                g = self._gen[idx] = -1 - self._gen[idx]
                entity = (g << INDEX_BITS) | idx
            else:
                gen = self._gen
                entity = len(gen)
                gen.append(0)
            self._live.add(entity)
            st[0].append(entity)
            st[1].extend(components)  # one flat list: no object kept per entity (GC)
            self._dirty = True
            return entity
        sst = self._sstages_live.get(sig)
        if sst is not None:  # sparse object components only: into their sets now, row staged
            free = self._free
            if free:
                idx = free.pop()
                g = self._gen[idx] = -1 - self._gen[idx]
                entity = (g << INDEX_BITS) | idx
            else:
                gen = self._gen
                entity = len(gen)
                gen.append(0)
            self._live.add(entity)
            self._sst_ids.append(entity)
            tick2 = self._tick2
            if k == 2:
                s0, s1 = sst
                s0.vals[entity] = c0
                s0.ticks[entity] = tick2
                s0.stale = True
                s1.vals[entity] = c1
                s1.ticks[entity] = tick2
                s1.stale = True
            else:
                for s, c in zip(sst, components, strict=True):
                    s.vals[entity] = c
                    s.ticks[entity] = tick2
                    s.stale = True
            self._dirty = True
            return entity
        if self._sstages_live:
            st = self._stages_live.get(sig)
            if st is not None:
                return self._create_staged(st, components)
        cst = self._cstages_live.get(sig)
        if cst is not None:  # with @component values: staged as checked records
            if k == 2:
                m0, m1 = cst[2]
                recs = [c0 if m0 is None else m0(c0), c1 if m1 is None else m1(c1)]
            else:
                recs = list(map(_record_or_self, cst[2], components))
            if None not in recs:
                free = self._free
                if free:
                    idx = free.pop()
                    g = self._gen[idx] = -1 - self._gen[idx]
                    entity = (g << INDEX_BITS) | idx
                else:
                    gen = self._gen
                    entity = len(gen)
                    gen.append(0)
                self._live.add(entity)
                cst[0].append(entity)
                cst[1].extend(recs)
                self._dirty = True
                return entity
        plain = self._plain
        items = [(type(c), c) if type(c) in plain else self._prep(c) for c in components]
        entity = self._new_id()
        if self._running:
            self._buffer.append(("create", entity, items))
            return entity
        if self._dirty:
            self._sync()  # staged creations first: rows keep the order of creation
        self._materialize(entity, items)
        self._learn_signature(sig)
        return entity

    def _create_staged(self, st: tuple[array, list[Any]], components: tuple[Any, ...]) -> int:
        """create_entity's staged path (a known signature of plain table components)."""
        entity = self._new_id()
        st[0].append(entity)
        st[1].extend(components)
        self._dirty = True
        return entity

    def _learn_signature(self, sig: tuple[type, ...]) -> None:
        """Let later create_entity calls of this signature be staged (see create_entity)."""
        if sig in self._stages or sig in self._cstages or len(set(sig)) != len(sig):
            return
        if self._sparse and any(t in self._sparse for t in sig):
            stores = tuple(self._sp_objs.get(t) for t in sig)
            if sig and all(type(s) is ObjectStore for s in stores):  # unobserved object sets
                self._sstages[sig] = stores  # type: ignore[assignment]
                self._sst_ids = self._stages.setdefault((), (array("q"), []))[0]
                self._stage_table[()] = self._by_types[frozenset()]
            return  # other sparse components take the immediate path
        if all(t in self._fast for t in sig):
            self._stages[sig] = (array("q"), [])
        else:
            makers = []
            for t in sig:
                if t in self._fast:
                    makers.append(None)
                    continue
                schema = schema_of(t) if t in self._colset and t not in self._watched else None
                mk = record_maker(schema) if schema is not None else None
                if mk is None:
                    return
                makers.append(mk)
            self._cstages[sig] = (array("q"), [], tuple(makers))
        self._stage_table[sig] = self._by_types[frozenset(sig)]

    def _place_staged(self) -> None:
        """Append the staged creations, one batch of rows per archetype (vectorized ticks)."""
        self._pad_locations()
        for stages in (self._stages, self._cstages):
            for sig, st in stages.items():
                if not len(st[0]):
                    continue
                if not sig:  # the empty signature's array stays (create_entity holds it)
                    ids = array("q", st[0])
                    del st[0][:]
                    self._place_stage(self._stage_table[sig], sig, ids, [])
                    continue
                stages[sig] = (array("q"), [], *st[2:])  # type: ignore[assignment]
                self._place_stage(self._stage_table[sig], sig, st[0], st[1])

    def _place_stage(self, table: Table, sig: tuple[type, ...], ents: array, comps: list) -> None:
        """One signature's staged rows: ``comps`` holds per entity its values in ``sig`` order
        (records for columnar types), flat."""
        if table.rowobj:
            self._retract(table)
        if table.chg_all:
            table.settle()
        tick = self._change_tick
        k = len(ents)
        start = table.n
        table.reserve(start + k)
        sl = slice(start, start + k)
        ids = np.frombuffer(ents, np.int64)
        table.entities[sl] = ids
        m = len(sig)
        for j, t in enumerate(sig):
            col = comps[j::m] if m > 1 else comps
            if t in table.cols:
                table.put_records(t, sl, col)
            elif start:
                table.objs[t].extend(col)
            else:  # an empty table takes the list as it is
                table.objs[t] = col
        for t in table.types:
            table.added[t][sl] = tick
            table.changed[t][sl] = tick
        table.n = start + k
        idx = ids & INDEX_MASK
        _i64(self._loc_t)[idx] = table.id
        _i64(self._loc_r)[idx] = np.arange(start, start + k)

    def _materialize(self, entity: int, items: list[tuple[type, Any]]) -> None:
        values = dict(items)
        sparse = [t for t in values if self._store(t) is not None] if self._sparse else []
        if sparse:
            for t in sparse:
                del values[t]
        key = frozenset(values)
        table = self._by_types.get(key)
        self._place(entity, table if table is not None else self._table(key), values, {})
        if self._watched and not self._watched.isdisjoint(values):
            for t in values:
                if self._observers["add"].get(t):
                    self._notify("add", t, entity, self.component_for_entity(entity, t))
        for t in sparse:
            self._sparse_add(entity, self._sparse[t], dict(items)[t])

    def create_entities(
        self, count: int, *components: Any, columns: dict[type, dict[str, Any]] | None = None
    ) -> np.ndarray:
        """``count`` entities at once (vectorized): each gets ``components`` as a template,
        with per-entity values from ``columns`` (``{Position: {"x": array}}``). Returns ids."""
        if self._dirty:
            self._sync()
        if count < 0:
            raise EcsError(f"count must be >= 0, not {count}")
        if self._running:
            raise EcsError("create_entities cannot run inside a system; use create_entity")
        items = dict(self._prep(c) for c in components)
        columns = columns or {}
        for t in columns:
            if t not in items:
                raise EcsError(f"columns names {t.__name__}, which is not among the components")
        sparse = {t: items.pop(t) for t in list(items) if self._store(t) is not None}
        for t in sparse:
            if t in columns:
                fields = set(schema_of(t).names) if schema_of(t) else set()  # type: ignore[union-attr]
                for name in columns[t]:
                    if name not in fields:
                        raise EcsError(f"{t.__name__} has no field {name!r}")
        ids = self._create_in_table(count, items, columns)
        for t, value in sparse.items():
            s = self._sparse[t]
            s.put_many(ids, value, self._change_tick)
            if t in columns and isinstance(s, ColumnStore):
                rows = s.rows_of(ids & INDEX_MASK)
                for name, values in columns[t].items():
                    s.table.np[t][name][rows] = values
            self._epoch += 1
            if self._observers["add"].get(t):
                for e in ids.tolist():
                    self._notify("add", t, e, self._sget(s, e))
        return ids

    def _create_in_table(
        self, count: int, items: dict[type, Any], columns: dict[type, dict[str, Any]]
    ) -> np.ndarray:
        table = self._table(frozenset(items))
        if table.rowobj:
            self._retract(table)
        if table.chg_all:
            table.settle()
        new_slots = count - min(count, len(self._free))
        reused = [self._free.pop() for _ in range(count - new_slots)]
        base = len(self._gen)
        self._gen.frombytes(bytes(8 * new_slots))
        self._loc_t.extend([table.id] * new_slots)
        start = table.n
        self._loc_r.extend(range(start + len(reused), start + count))
        idx = np.concatenate([np.array(reused, np.int64), np.arange(base, base + new_slots)])
        gens = np.array([-1 - self._gen[i] for i in reused] + [0] * new_slots, np.int64)
        ids = (gens << INDEX_BITS) | idx
        self._live.update(ids.tolist())
        for k, i in enumerate(reused):
            self._gen[i] = int(gens[k])
            self._loc_t[i] = table.id
            self._loc_r[i] = start + k
        table.reserve(start + count)
        sl = slice(start, start + count)
        table.entities[sl] = ids
        for t in table.cols:
            views = table.np[t]
            for name in columns.get(t, {}):
                if name not in views:
                    raise EcsError(f"{t.__name__} has no field {name!r}")
            for spec, value in zip(table.specs[t], items[t], strict=True):
                views[spec.name][sl] = np.asarray(value) if spec.shape else value
            for name, values in columns.get(t, {}).items():
                views[name][sl] = values
        for t, lst in table.objs.items():
            lst.extend([items[t]] * count)
        for t in table.types:
            table.added[t][sl] = self._change_tick
            table.changed[t][sl] = self._change_tick
        table.n = start + count
        self._epoch += 1
        return ids

    def delete_entity(self, entity: int, immediate: bool = False) -> None:
        """Delete an entity (as esper: at the next :meth:`process`, unless ``immediate``).

        Marking an already-marked entity again does nothing; a deleted id is an error.
        """
        self._index(entity)
        entity = int(entity)
        if immediate and not self._running:
            self._destroy(entity)
        elif immediate:
            self._buffer.append(("destroy", entity))
        else:
            self._dead[entity] = None

    def _destroy(self, entity: int) -> None:
        if self._dirty:
            self._sync()
        try:
            idx = self._index(entity)
        except StaleEntityError:
            return
        self._dead.pop(entity, None)
        t = self._loc_t[idx]
        removed: list[tuple[type, Any]] = []
        if t >= 0:
            table = self._tables[t]
            row = self._loc_r[idx]
            watched = [c for c in table.types if self._observers["remove"].get(c)]
            removed = [(c, self._value(table, row, c)) for c in watched]
            self._unplace(table, row)
        for s in self._sparse.values():
            if s.has(entity):
                if self._observers["remove"].get(s.t):
                    removed.append((s.t, s.value(entity)))
                s.take(entity)
                if s.columnar:
                    self._epoch += 1
            else:
                s.forget(entity)
        for key in [k for k in self._extra if k[0] == entity] if self._extra else []:
            del self._extra[key]
        self._live.discard(entity)
        self._gen[idx] = -2 - self._gen[idx]  # free; the next entity here: generation + 1
        self._loc_t[idx] = -1
        self._free.append(idx)
        parent = self._parent.pop(entity, None)
        if parent is not None:
            self._children.get(parent, {}).pop(entity, None)
        for child, policy in list(self._children.pop(entity, {}).items()):
            self._parent.pop(child, None)
            if policy == "cascade":
                self._destroy(child)
        for c, v in removed:
            self._notify("remove", c, entity, v)

    def clear_dead_entities(self) -> None:
        """Delete the entities marked by :meth:`delete_entity` (done by :meth:`process`)."""
        if self._dirty:
            self._sync()
        while self._dead:
            entity = next(iter(self._dead))
            self._dead.pop(entity)
            self._destroy(entity)

    def entity_exists(self, entity: int) -> bool:
        """A live entity not marked for deletion."""
        try:
            self._index(entity)
        except StaleEntityError:
            return False
        return int(entity) not in self._dead

    def get_entities(self) -> list[int]:
        """The ids of all created and not yet deleted entities."""
        if self._dirty:
            self._sync()
        out: list[int] = []
        for table in self._tables:
            out.extend(table.entities[: table.n].tolist())
        return out

    def add_component(self, entity: int, component: Any, type_alias: type | None = None) -> None:
        """Add a component; one of the same type is replaced (esper semantics).

        Outside a running system (and with no observer on the type) the archetype move is
        deferred, as flecs defers table moves: the change is recorded per type and entity and
        every pending change is applied in one vectorized pass before anything reads the
        structure again (:meth:`_sync`), so an add followed by a remove costs two dict writes.
        """
        # the fast paths: which dict holds the type says sparse (its object store) or table
        # (a pending-change dict), so no further test of the kind is made; sparse is tried
        # first (a table type pays one missed lookup, a sparse one a lookup less: measured,
        # the order that keeps both per-entity rows of the benchmark above esper's)
        t = type(component)
        s = self._sp_live.get(t)
        if s is None:
            d = self._pd_add_live.get(t)
            if (
                d is not None
                and type(entity) is int
                and entity in self._live
                and type_alias is None
            ):
                prev = d.setdefault(entity, component)
                if prev is not component:
                    if prev is _GONE or type(prev) is _Fresh:
                        d[entity] = _Fresh(component)
                        self._freshes = True
                    else:
                        d[entity] = component
                self._dirty = True
                return
        elif type(entity) is int and entity in self._live and type_alias is None:
            vals = s.vals  # sparse: a few dict writes in its set, no move
            if entity not in vals:
                s.ticks[entity] = self._tick2
            else:  # replaced: a new changed tick, the same added one
                s.ticks[entity] = (s.ticks[entity][0], self._change_tick)
            vals[entity] = component
            s.stale = True
            return
        self._index(entity)
        t, value = self._prep(component, type_alias)
        if self._running:
            self._buffer.append(("add", int(entity), t, value))
        elif self._sparse and t in self._sparse:
            self._sparse_add(int(entity), self._sparse[t], value)
        elif t in self._watched:
            self._add(int(entity), t, value)
        else:
            e = int(entity)
            d = self._pending(t)
            prev = d.get(e)
            if prev is _GONE or type(prev) is _Fresh:
                d[e] = _Fresh(value)
                self._freshes = True
            else:
                d[e] = value
            self._dirty = True
            self._epoch += 1  # live views re-locate (and so apply the pending changes)

    def _pending(self, t: type) -> dict[int, Any]:
        """The deferred-change dict of an unobserved type (made on first use)."""
        d = self._pd.get(t)
        if d is None:
            d = self._pd[t] = self._pd_rm[t] = {}
            if t in self._fast:
                self._pd_add[t] = d
        return d

    def _add(self, entity: int, t: type, value: Any) -> None:
        s = self._sparse.get(t)
        if s is not None:
            self._where(entity)
            self._sparse_add(entity, s, value)
            return
        table, row = self._where(entity)
        if table.rowobj:
            self._retract(table)
        if t in table.type_set:
            if t in table.objs:
                table.objs[t][row] = value
                self._epoch += 1  # cached (entity, components) lists hold the old object
            else:
                table.write(t, row, value)
            table.changed_a[t][row] = self._change_tick
            return
        self._move(entity, table, row, self._with(table, t), {t: (value, True)})
        if self._observers["add"].get(t):
            self._notify("add", t, entity, self.component_for_entity(entity, t))

    def append_component(self, entity: int, component: Any) -> None:
        """Add one more component of a type the entity may already have (paper §2.2, the
        "two resources of the same type" case); read them with :meth:`components_for_entity`."""
        t, _ = self._prep(component)
        if not self.has_component(entity, t):
            self.add_component(entity, component)
            return
        if self._running:
            self._buffer.append(("append", int(entity), t, component))
        else:
            self._extra.setdefault((int(entity), t), []).append(component)

    def remove_component(self, entity: int, component_type: type) -> Any:
        """Remove (all components of) a type and return the first; KeyError if absent.

        Deferred like :meth:`add_component` when no system runs and nothing observes the type.
        """
        d = self._pd_live.get(component_type)  # a table type's pending-change dict
        if d is not None and type(entity) is int:
            prev = d.get(entity)
            if prev is None:  # nothing pending: a plain component in the entity's row
                if entity in self._live:
                    idx = entity & INDEX_MASK
                    try:
                        tid = self._loc_t[idx]
                    except IndexError:  # created, still staged
                        tid = -1
                    if tid >= 0:
                        objs = self._tables[tid].objs.get(component_type)
                        if objs is not None:
                            d[entity] = _GONE
                            self._dirty = True
                            return objs[self._loc_r[idx]]
            elif prev is not _GONE and component_type in self._plain:
                d[entity] = _GONE  # cancels a pending add (or replacement) of a plain type
                return prev.value if type(prev) is _Fresh else prev
        elif d is None:  # sparse (its object store): one dict deletion, no move
            s = self._sp_live.get(component_type)  # (ticks stay behind)
            if s is not None and type(entity) is int:
                v = s.vals.pop(entity, _GONE)
                if v is not _GONE:  # it was in the set, so it lives (deleting empties its sets)
                    s.stale = True
                    if self._extra:
                        self._extra.pop((entity, component_type), None)
                    return v
        if d is None and self._sparse and component_type in self._sparse:
            self._index(entity)
            s = self._sparse[component_type]
            if not s.has(int(entity)):
                raise MissingComponentError(
                    f"entity {entity} has no {component_type.__name__} component to remove"
                )
            if self._running:
                self._buffer.append(("remove", int(entity), component_type))
                return s.value(int(entity))
            return self._sparse_remove(int(entity), s)
        if (
            d is None
            and not self._running
            and component_type in self._known
            and component_type not in self._watched
        ):
            d = self._pending(component_type)
        if d is not None and type(entity) is int:
            prev = d.get(entity)
            if prev is not None:  # a pending change (so the entity is alive): cancel it
                if prev is _GONE:
                    raise MissingComponentError(
                        f"entity {entity} has no {component_type.__name__} component to remove"
                    )
                d[entity] = _GONE  # _sync ignores it if the type was added since the last one
                if type(prev) is _Fresh:
                    prev = prev.value
                if component_type in self._colset:  # a columnar record
                    self._epoch += 1
                    return from_record(component_type, schema_of(component_type), prev)  # type: ignore[arg-type]
                return prev
            if entity in self._live:
                idx = entity & INDEX_MASK
                try:
                    tid = self._loc_t[idx]
                except IndexError:  # created, still staged
                    tid = -1
                if tid < 0:
                    self._sync()
                    tid = self._loc_t[idx]
                table = self._tables[tid]
                if component_type not in table.type_set:
                    raise MissingComponentError(
                        f"entity {entity} has no {component_type.__name__} component to remove"
                    )
                d[entity] = _GONE
                self._dirty = True
                objs = table.objs.get(component_type)
                if objs is not None:
                    return objs[self._loc_r[idx]]
                self._epoch += 1  # views of the removed columnar component see it gone
                return self._value(table, self._loc_r[idx], component_type)
        table, row = self._where(entity)
        if component_type not in table.type_set:
            raise MissingComponentError(
                f"entity {entity} has no {getattr(component_type, '__name__', component_type)} "
                "component to remove"
            )
        value = self._value(table, row, component_type)
        if self._running:
            self._buffer.append(("remove", int(entity), component_type))
        else:
            self._remove(int(entity), component_type)
        return value

    def _sync(self) -> None:
        """Apply the deferred structural changes (what flecs does when a deferred batch ends):
        staged creations first, then per component type one vectorized row move per source
        archetype (:meth:`_move_rows`), replacements written in place."""
        self._dirty = False
        self._epoch += 1
        if self._stages or self._cstages:
            self._place_staged()
        for t, d in self._pd.items():
            if d:
                self._apply_pending(t, d)
        self._freshes = False

    def _apply_pending(self, t: type, d: dict[int, Any]) -> None:
        vals = list(d.values())
        if not any(tb.n and t in tb.type_set for tb in self._tables) and all(
            map(operator.is_, vals, itertools.repeat(_GONE))
        ):  # only removals, and nobody has the type (adds and removes that cancelled)
            d.clear()
            return
        es = np.fromiter(d.keys(), np.int64, len(d))
        d.clear()
        idx = es & INDEX_MASK
        tids = _i64(self._loc_t)[idx]
        live = (_i64(self._gen)[idx] == (es >> INDEX_BITS)) & (tids >= 0)
        if not live.all():  # deleted since (their changes died with them)
            keep = np.flatnonzero(live)
            es, tids, vals = es[keep], tids[keep], [vals[i] for i in keep.tolist()]
        tick = self._change_tick
        extra = self._extra
        gone = np.fromiter(map(operator.is_, vals, itertools.repeat(_GONE)), bool, len(vals))
        if self._freshes and _Fresh in set(map(type, vals)):
            is_fresh = np.fromiter((type(v) is _Fresh for v in vals), bool, len(vals))
            vals = [v.value if type(v) is _Fresh else v for v in vals]
        else:
            is_fresh = np.zeros(len(vals), bool)
        pick = vals.__getitem__
        for tid in _table_ids(tids):
            src = self._tables[tid]
            sel = tids == tid
            if t in src.type_set:
                put = np.flatnonzero(sel & ~gone)
                if len(put):  # replacements, in place (a _Fresh one: a new component)
                    e_put = es[put]
                    rows = _i64(self._loc_r)[e_put & INDEX_MASK]
                    new = list(map(pick, put.tolist()))
                    fresh = is_fresh[put]
                    if src.rowobj:
                        self._retract(src)
                    if t in src.objs:
                        _each(map(src.objs[t].__setitem__, rows.tolist(), new))
                    else:
                        src.put_records(t, rows, new)
                    src.changed[t][rows] = tick
                    src.added[t][rows[fresh]] = tick
                    if extra:
                        for e in e_put[fresh].tolist():
                            extra.pop((e, t), None)
                out = np.flatnonzero(sel & gone)
                if len(out):
                    e_out = es[out]
                    if extra:
                        for e in e_out.tolist():
                            extra.pop((e, t), None)
                    rows = _i64(self._loc_r)[e_out & INDEX_MASK]
                    self._move_rows(src, self._without(src, t), e_out, rows, {})
            else:
                add = np.flatnonzero(sel & ~gone)
                if len(add):
                    e_add = es[add]
                    rows = _i64(self._loc_r)[e_add & INDEX_MASK]
                    new = list(map(pick, add.tolist()))
                    self._move_rows(src, self._with(src, t), e_add, rows, {t: new}, per_row=True)

    def _move(
        self, entity: int, src: Table, row: int, dst: Table, new: dict[type, tuple[Any, bool]]
    ) -> None:
        """Move one row from ``src`` to ``dst`` (field by field, no temporaries), writing the
        ``new`` values (``(value, is_new)``: a new component gets fresh added/changed ticks, a
        replaced one a fresh changed tick) and dropping what ``dst`` lacks."""
        self._prepare_move(src, dst)
        drow = dst.n
        dst.reserve(drow + 1)
        dst.ents_a[drow] = entity
        tick = self._change_tick
        s_objs, s_cols = src.objs, src.cols
        for c in dst.types:
            nv = new.get(c)
            if nv is not None:
                if c in dst.objs:
                    dst.objs[c].append(nv[0])
                else:
                    dst.write(c, drow, nv[0])
                dst.added_a[c][drow] = tick if nv[1] else src.added_a[c][row]
                dst.changed_a[c][drow] = tick
                continue
            if c in s_objs:
                dst.objs[c].append(s_objs[c][row])
            else:
                for w, da, sa in zip(dst.widths[c], dst.cols[c], s_cols[c], strict=True):
                    if w == 1:
                        da[drow] = sa[row]
                    else:
                        da[drow * w : (drow + 1) * w] = sa[row * w : (row + 1) * w]
            dst.added_a[c][drow] = src.added_a[c][row]
            dst.changed_a[c][drow] = src.changed_a[c][row]
        dst.n = drow + 1
        idx = entity & INDEX_MASK
        self._loc_t[idx] = dst.id
        self._loc_r[idx] = drow
        self._unplace(src, row)

    def try_remove_component(self, entity: int, component_type: type) -> Any | None:
        """As :meth:`remove_component`, but None when the entity lacks the type."""
        if not self.has_component(entity, component_type):
            return None
        return self.remove_component(entity, component_type)

    def _remove(self, entity: int, t: type) -> None:
        s = self._sparse.get(t)
        if s is not None:
            self._where(entity)
            if s.has(entity):
                self._sparse_remove(entity, s)
            return
        table, row = self._where(entity)
        if t not in table.type_set:
            return
        watched = bool(self._observers["remove"].get(t))
        old = self._value(table, row, t) if watched else None
        self._move(entity, table, row, self._without(table, t), {})
        if self._extra:
            self._extra.pop((entity, t), None)
        if watched:
            self._notify("remove", t, entity, old)

    # -- bulk structural changes (vectorized archetype moves) --------------------------------

    def _group(self, entities: Iterable[int]) -> tuple[np.ndarray, dict[int, np.ndarray]]:
        if self._dirty:
            self._sync()
        ents = np.asarray(list(entities) if not isinstance(entities, np.ndarray) else entities)
        ents = ents.astype(np.int64, copy=False).ravel()
        if len(ents) == 0:
            return ents, {}
        if len(set(ents.tolist())) != len(ents):
            raise EcsError("the same entity appears more than once; pass each entity once")
        idx = ents & INDEX_MASK
        if ents.min() <= 0 or idx.max() >= len(self._gen):
            for e in ents.tolist():
                self._where(e)
        gens = _i64(self._gen)[idx]
        tids = _i64(self._loc_t)[idx]
        bad = (gens != (ents >> INDEX_BITS)) | (tids < 0)
        if bad.any():
            self._where(int(ents[np.argmax(bad)]))  # raises the precise error
        self._bulk_rows = _i64(self._loc_r)[idx]
        groups = {t: np.flatnonzero(tids == t) for t in _table_ids(tids)}
        return ents, groups

    def add_components(self, entities: Iterable[int], component: Any) -> None:
        """Add (a copy of) one component value to many entities: each archetype's rows move
        in one vectorized copy. Same result as calling :meth:`add_component` for each."""
        if self._running:
            for e in list(entities):
                self.add_component(int(e), component)
            return
        t, value = self._prep(component)
        ents, groups = self._group(entities)
        s = self._sparse.get(t) if self._sparse else None
        if s is not None:  # one block append (and in-place replacements) in the sparse set
            if len(ents):
                if self._extra:
                    for e in ents.tolist():
                        if not s.has(e):
                            self._extra.pop((e, t), None)
                s.put_many(ents, value, self._change_tick)
                self._epoch += 1
            if self._observers["add"].get(t):
                for e in ents.tolist():
                    self._notify("add", t, e, self._sget(s, e))
            return
        all_rows = self._bulk_rows
        tick = self._change_tick
        for tid, sel in groups.items():
            src = self._tables[tid]
            if src.rowobj:
                self._retract(src)
            es = ents[sel]
            rows = all_rows[sel]
            if t in src.type_set:
                if t in src.objs:
                    for r in rows.tolist():
                        src.objs[t][r] = value
                    self._epoch += 1
                else:
                    for spec, v in zip(src.specs[t], value, strict=True):
                        src.np[t][spec.name][rows] = np.asarray(v) if spec.shape else v
                src.changed[t][rows] = tick
                continue
            self._move_rows(src, self._with(src, t), es, rows, {t: value})
        self._epoch += 1
        if self._observers["add"].get(t):
            for e in ents.tolist():
                self._notify("add", t, e, self.component_for_entity(e, t))

    def remove_components(self, entities: Iterable[int], component_type: type) -> None:
        """Remove a component type from many entities (those without it are left alone)."""
        if self._running:
            for e in list(entities):
                self.try_remove_component(int(e), component_type)
            return
        ents, groups = self._group(entities)
        s = self._sparse.get(component_type) if self._sparse else None
        if s is not None:  # one vectorized swap-remove in the sparse set
            watched = bool(self._observers["remove"].get(component_type))
            old = []
            if watched:
                old = [(e, s.value(e)) for e in ents.tolist() if s.has(e)]
            gone = s.take_many(ents) if len(ents) else ents
            if self._extra:
                for e in gone.tolist():
                    self._extra.pop((e, component_type), None)
            self._epoch += 1
            for e, v in old:
                self._notify("remove", component_type, e, v)
            return
        all_rows = self._bulk_rows
        watched = bool(self._observers["remove"].get(component_type))
        old: list[tuple[int, Any]] = []
        for tid, sel in groups.items():
            src = self._tables[tid]
            if component_type not in src.type_set:
                continue
            es = ents[sel]
            rows = all_rows[sel]
            if watched:
                old.extend(
                    (e, self._value(src, r, component_type))
                    for e, r in zip(es.tolist(), rows.tolist(), strict=True)
                )
            if self._extra:
                for e in es.tolist():
                    self._extra.pop((e, component_type), None)
            self._move_rows(src, self._without(src, component_type), es, rows, {})
        self._epoch += 1
        for e, v in old:
            self._notify("remove", component_type, e, v)

    def _move_rows(
        self,
        src: Table,
        dst: Table,
        es: np.ndarray,
        rows: np.ndarray,
        new: dict[type, Any],
        *,
        per_row: bool = False,
    ) -> None:
        """Move rows ``src`` → ``dst`` at once (one vectorized copy per column), giving each
        type in ``new`` (absent from ``src``) its value — one for all rows, or with ``per_row``
        a list of one value (a record for a columnar type) per row — and fresh ticks."""
        self._prepare_move(src, dst)
        k = len(rows)
        start = dst.n
        dst.reserve(start + k)
        sl = slice(start, start + k)
        dst.entities[sl] = es
        tick = self._change_tick
        run = _as_slice(rows)  # ascending consecutive rows (often: created together)
        pick: Any = rows if run is None else run  # NumPy: a slice copies without a gather
        rl: list[int] | None = None
        for c in dst.types:
            if c in new:
                v = new[c]
                if c in dst.objs:
                    dst.objs[c].extend(v if per_row else [v] * k)
                elif per_row:
                    dst.put_records(c, sl, v)
                else:
                    for spec, f in zip(dst.specs[c], v, strict=True):
                        dst.np[c][spec.name][sl] = np.asarray(f) if spec.shape else f
                dst.added[c][sl] = tick
                dst.changed[c][sl] = tick
            else:
                if c in dst.objs:
                    if run is not None:
                        dst.objs[c].extend(src.objs[c][run])
                    else:
                        if rl is None:
                            rl = rows.tolist()
                        dst.objs[c].extend(map(src.objs[c].__getitem__, rl))
                else:
                    for name, view in dst.np[c].items():
                        view[sl] = src.np[c][name][pick]
                dst.added[c][sl] = src.added[c][pick]
                dst.changed[c][sl] = src.changed[c][pick]
        dst.n = start + k
        idx = es & INDEX_MASK
        _i64(self._loc_t)[idx] = dst.id
        _i64(self._loc_r)[idx] = np.arange(start, start + k)
        self._remove_rows(src, rows)

    def _remove_rows(self, table: Table, rows: np.ndarray) -> None:
        """Remove many rows at once: the holes below the new end are filled from the tail."""
        if table.rowobj:
            self._retract(table)
        n = table.n
        new_n = n - len(rows)
        rows = np.sort(rows)
        holes = rows[rows < new_n]
        leaving = np.zeros(n - new_n, bool)
        leaving[rows[rows >= new_n] - new_n] = True
        movers = np.flatnonzero(~leaving) + new_n  # the tail rows that stay
        if len(holes):
            hs, ms = _as_slice(holes), _as_slice(movers)
            h: Any = holes if hs is None or ms is None else hs
            mv: Any = movers if hs is None or ms is None else ms
            table.entities[h] = table.entities[mv]
            for views in table.np.values():
                for arr in views.values():
                    arr[h] = arr[mv]
            for d in (table.added, table.changed):
                for arr in d.values():
                    arr[h] = arr[mv]
            if hs is not None and ms is not None:  # one run each: list slices, C speed
                for lst in table.objs.values():
                    lst[hs] = lst[ms]
            elif table.objs:
                hl, ml = holes.tolist(), movers.tolist()
                for lst in table.objs.values():
                    _each(map(lst.__setitem__, hl, list(map(lst.__getitem__, ml))))
            _i64(self._loc_r)[table.entities[holes] & INDEX_MASK] = holes
        for lst in table.objs.values():
            del lst[new_n:]
        table.n = new_n

    def has_component(self, entity: int, component_type: type) -> bool:
        s = self._sp_live.get(component_type)
        if s is not None and type(entity) is int and entity in self._live:
            return entity in s.vals  # a sparse object set: one lookup (esper's cost)
        table, _ = self._where(entity)
        s = self._sparse.get(component_type) if self._sparse else None
        if s is not None:
            return s.has(int(entity))
        return component_type in table.type_set

    def has_components(self, entity: int, *component_types: type) -> bool:
        table, _ = self._where(entity)
        sp = self._sparse
        return all(
            sp[t].has(int(entity)) if t in sp else t in table.type_set for t in component_types
        )

    def _sparse_get(self, entity: int, t: type) -> Any:
        """A sparse component of a live entity (its view / object), or _GONE."""
        return self._sget(self._sparse[t], int(entity))

    def component_for_entity(self, entity: int, component_type: type) -> Any:
        """The (first) component of a type: a live view for columnar types; KeyError if none."""
        s = self._sp_live.get(component_type)
        if s is not None and type(entity) is int and entity in self._live:
            got = s.vals.get(entity, _GONE)  # a sparse object set: one lookup
            if got is not _GONE:
                return got
        table, row = self._where(entity)
        if self._sparse and component_type in self._sparse:
            got = self._sparse_get(entity, component_type)
            if got is _GONE:
                raise MissingComponentError(
                    f"entity {entity} has no {component_type.__name__} component"
                )
            return got
        if component_type not in table.type_set:
            raise MissingComponentError(
                f"entity {entity} has no "
                f"{getattr(component_type, '__name__', component_type)} component"
            )
        return self._view(table, row, component_type, int(entity))

    def try_component(self, entity: int, component_type: type) -> Any | None:
        s = self._sp_live.get(component_type)
        if s is not None and type(entity) is int and entity in self._live:
            return s.vals.get(entity)  # a sparse object set: one lookup
        table, row = self._where(entity)
        if self._sparse and component_type in self._sparse:
            got = self._sparse_get(entity, component_type)
            return None if got is _GONE else got
        if component_type not in table.type_set:
            return None
        return self._view(table, row, component_type, int(entity))

    def try_components(self, entity: int, *component_types: type) -> tuple[Any, ...] | None:
        table, row = self._where(entity)
        if not self.has_components(entity, *component_types):
            return None
        return tuple(self._get_at(table, row, t, int(entity)) for t in component_types)

    def _get_at(self, table: Table, row: int, t: type, entity: int) -> Any:
        """A component the entity (in ``table`` at ``row``) has, table or sparse."""
        if self._sparse and t in self._sparse:
            return self._sparse_get(entity, t)
        return self._view(table, row, t, entity)

    def components_for_entity(self, entity: int, component_type: type | None = None) -> Any:
        """All components of the entity (a tuple, as esper), or with a type all of that type
        (a list, the paper's ``OfType<>``: first the main one, then the appended ones)."""
        table, row = self._where(entity)
        if component_type is None:
            own = tuple(self._view(table, row, t, int(entity)) for t in table.types)
            if not self._sparse:
                return own
            extra = (self._sparse_get(entity, t) for t in self._sparse)
            return own + tuple(c for c in extra if c is not _GONE)
        if not self.has_component(entity, component_type):
            return []
        first = self._get_at(table, row, component_type, int(entity))
        return [first, *self._extra.get((int(entity), component_type), [])]

    def get_component(self, component_type: type) -> list[tuple[int, Any]]:
        """``[(entity, component), ...]`` for every entity with the type (empty if unknown)."""
        return [(e, c[0]) for e, c in self._cached_rows((component_type,))]

    def get_components(self, *component_types: type) -> list[tuple[int, tuple[Any, ...]]]:
        """``[(entity, (c1, c2, ...)), ...]`` for every entity with all the types."""
        if not component_types:
            return []
        return self._cached_rows(tuple(component_types))

    def _cached_rows(self, types: tuple[type, ...]) -> list[tuple[int, tuple[Any, ...]]]:
        if self._dirty:
            self._sync()
        if self._sparse and any(self._store(t) is not None for t in types):
            return self._sparse_rows(types)
        hit = self._rows_cache.get(types)
        if hit is not None and hit[0] == self._epoch:
            return hit[1]
        out: list[tuple[int, tuple[Any, ...]]] = []
        with _gc_paused():
            self._build_rows(types, out)
        if len(self._rows_cache) > 256:
            self._rows_cache.clear()
        self._rows_cache[types] = (self._epoch, out)
        return out

    def _build_rows(self, types: tuple[type, ...], out: list[Any]) -> None:
        for table in self._match(frozenset(types), frozenset()):
            n = table.n
            if not n:
                continue
            cols: list[list[Any]] = []
            for t in types:
                if t in table.objs:
                    cols.append(table.objs[t])
                elif t in table.rowobj:
                    cols.append(table.rowobj[t])
                elif getattr(t, "__ecs_row__", None) is not None:
                    cols.append(self._row_objects(table, t))
                else:
                    cols.append(
                        [self._view(table, r, t, e) for r, e in enumerate(table.ents_a[:n])]
                    )
            out.extend(zip(table.ents_a[:n].tolist(), zip(*cols, strict=True), strict=True))

    def _sparse_rows(self, types: tuple[type, ...]) -> list[tuple[int, tuple[Any, ...]]]:
        """get_components over types of which some are sparse: the (entity, components)
        list built from :meth:`_sparse_plan` (live views for columnar values), cached until
        the next structural change."""
        key = self._skey()
        hit = self._srows_cache.get(types)
        if hit is not None and hit[0] == key:
            return hit[1]
        out: list[tuple[int, tuple[Any, ...]]] = []
        with _gc_paused():
            self._build_sparse_rows(types, out)
        if len(self._srows_cache) > 256:
            self._srows_cache.clear()
        key = self._skey()  # retracting row objects while building bumps the epoch
        self._srows_cache[types] = (key, out)
        return out

    def _build_sparse_rows(self, types: tuple[type, ...], out: list[Any]) -> None:
        sp = self._sparse
        for table, rows in self._sparse_plan(frozenset(types), frozenset()):
            if table.rowobj:
                self._retract(table)
            rl = rows.tolist() if rows is not None else list(range(table.n))
            es = list(map(table.ents_a.__getitem__, rl))
            cols: list[list[Any]] = []
            for t in types:
                s = sp.get(t)
                if isinstance(s, ColumnStore):
                    srows = s.rows_of(np.array(es, np.int64) & INDEX_MASK).tolist()
                    cols.append(self._views(s.table, t, srows, es))
                elif s is not None:
                    cols.append(list(map(s.vals.__getitem__, es)))
                elif t in table.objs:
                    cols.append(list(map(table.objs[t].__getitem__, rl)))
                else:
                    cols.append(self._views(table, t, rl, es))
            out.extend(zip(es, zip(*cols, strict=True), strict=True))

    def _skey(self) -> tuple[int, ...]:
        """What a cached per-entity list with sparse types depends on."""
        return (self._epoch, *[s.version for s in self._sparse.values()])

    def _views(self, table: Table, t: type, rows: list[int], ents: list[int]) -> list[Any]:
        """Live views of columnar ``t`` at ``rows`` of ``table`` (one per entity)."""
        cls = t.__ecs_view__  # type: ignore[attr-defined]
        new = cls.__new__
        cols, ch, ep = table.fields[t], table.changed_a[t], self._epoch
        out = []
        for r, e in zip(rows, ents, strict=True):
            v = new(cls)
            v._world = self
            v.entity = e
            v._cols = cols
            v._ch = ch
            v._row = r
            v._ep = ep
            out.append(v)
        return out

    def _row_objects(self, table: Table, t: type) -> list[Any]:
        """Hand the rows of columnar ``t`` out as plain row objects (esper's attribute speed
        in a per-entity loop); they hold the values until :meth:`_retract` writes them back,
        which everything else that touches the table's columns does first."""
        n = table.n
        cls = t.__ecs_row__  # type: ignore[attr-defined]
        spare = table.spare.pop(t, None)
        views = table.np[t]
        moved = True  # the objects' entities must be (re)set
        ents = table.ents_a[:n]  # (a copy: what the objects are given)
        if spare is not None and spare[3] == table.alloc:  # the same column buffers
            objs, spare_vecs = spare[1], spare[2]
            moved = spare[0] != table.layout
            m = len(objs)
            if moved and m >= n and spare[4][:n] == ents:  # the same entities in the rows
                moved = False
            if m > n:
                objs = objs[:n]
                spare_vecs = {k: v[:n] for k, v in spare_vecs.items()}
            elif m < n:  # rows were added: objects and row views for them
                new = list(map(cls.__new__, itertools.repeat(cls, n - m)))
                for name, lst in spare_vecs.items():
                    more = list(views[name][m:n])
                    _each(map(cls.__dict__[name].__set__, new, more))
                    lst.extend(more)
                objs = objs + new
        else:
            objs = list(map(cls.__new__, itertools.repeat(cls, n)))
            spare_vecs = None
        for spec in table.specs[t]:
            vals = views[spec.name][:n]
            if spec.kind == "vec":  # NumPy views of the rows, and a copy to see writes by
                if spare_vecs is not None:  # the objects point at these views already
                    table.rowvec[(t, spec.name)] = (spare_vecs[spec.name], vals.copy())
                    continue
                py = list(vals)
                table.rowvec[(t, spec.name)] = (py, vals.copy())
            elif spec.kind == "enum":
                members = spec.enum_members
                py = [members[i] for i in vals.tolist()]
            elif spec.kind == "bool":
                py = vals.astype(bool).tolist()
            else:
                py = vals.tolist()
            _each(map(cls.__dict__[spec.name].__set__, objs, py))
        if moved:
            _each(map(ComponentView.entity.__set__, objs, ents.tolist()))  # type: ignore[attr-defined]
        table.rowobj[t] = objs
        table.rowents[t] = ents
        self._epoch += 1  # live views of these rows re-locate, and so call _retract first
        return objs

    def _write_back(self, table: Table, t: type, objs: list[Any]) -> None:
        """Copy row objects' values into the columns; rows whose value differs are marked
        changed at the current tick. A value the field cannot hold is a ComponentTypeError."""
        n = table.n
        views = table.np[t]
        diff = np.zeros(n, bool)
        for spec in table.specs[t]:
            if spec.kind == "vec":
                diff |= self._write_back_vec(table, t, spec, objs)
                continue
            vals = list(map(operator.attrgetter(spec.name), objs))
            ok = {"float": "fiub", "int": "iub", "bool": "biu"}.get(spec.kind, "")
            try:
                if spec.kind == "enum":
                    code = {m: i for i, m in enumerate(spec.enum_members)}
                    new = np.array([code[v] for v in vals], spec.dtype)
                else:
                    raw = np.array(vals)
                    if n and raw.dtype.kind not in ok:
                        raise TypeError
                    new = raw.astype(spec.dtype)
            except (KeyError, TypeError, ValueError, OverflowError):
                raise ComponentTypeError(
                    f"{t.__name__}.{spec.name} is a {spec.kind} field; a per-entity loop stored "
                    "a value of another type in it"
                ) from None
            col = views[spec.name][:n]
            diff |= new != col
            col[...] = new
        table.changed[t][:n][diff] = self._change_tick

    @staticmethod
    def _write_back_vec(table: Table, t: type, spec: FieldSpec, objs: list[Any]) -> np.ndarray:
        """A Vec field of row objects: in-place writes are already in the column (the objects
        hold row views); another value assigned to the attribute is checked, copied in and
        the attribute pointed back at its row. Returns the rows whose vector differs from the
        copy taken at the last write-back."""
        rows, snap = table.rowvec[(t, spec.name)]
        col = table.np[t][spec.name][: table.n]
        get = operator.attrgetter(spec.name)
        if not all(map(operator.is_, map(get, objs), rows)):  # (no list while all are)
            vals = list(map(get, objs))
            setter = type(objs[0]).__dict__[spec.name].__set__
            for i, (v, r) in enumerate(zip(vals, rows, strict=True)):
                if v is r:
                    continue
                try:
                    arr = np.asarray(v)
                    if arr.shape != spec.shape or arr.dtype.kind not in "fiub":
                        raise TypeError
                    col[i] = arr
                except (TypeError, ValueError, OverflowError):
                    raise ComponentTypeError(
                        f"{t.__name__}.{spec.name} is a vector of {spec.shape[0]} numbers; a "
                        f"per-entity loop stored {v!r} in it"
                    ) from None
                setter(objs[i], r)
        diff = (col != snap).any(axis=1)
        snap[...] = col
        return diff

    def _settle_vecs(self) -> None:
        """Mark changed the Vec fields written in place through live views (``v.xy[0] += 1``
        goes straight to the column, unseen by the view's setter): each field read through a
        view since the last safe point is compared with the copy taken at that read."""
        watch, self._vwatch = self._vwatch, {}
        tick = self._change_tick
        for view, name, snap in watch.values():
            try:
                if view._ep != self._epoch:
                    view._locate()
                if not np.array_equal(view._cols[name][view._row], snap):
                    view._ch[view._row] = tick
            except (MissingComponentError, StaleEntityError, EcsError):
                continue  # removed or deleted since: nothing left to mark
        self._vwatch.clear()  # reads made while locating are not writes

    def _write_back_all(self) -> None:
        """Attribute the writes made through row objects (and Vec fields of live views) to the
        tick now ending."""
        if self._vwatch:
            self._settle_vecs()
        for table in self._tables:
            for t, objs in table.rowobj.items():
                self._write_back(table, t, objs)

    def _retract(self, table: Table) -> None:
        """Write the row objects' values back into the columns (rows whose value differs are
        marked changed) and turn each object into a live view of its row, in place.

        Only objects someone still holds are turned: the cached (entity, components) lists
        are dropped first, so an object referenced by nothing but the table's own list (a
        reference count of 2 in ``sys.getrefcount``) can no longer be seen and is let go."""
        self._rows_cache.clear()
        for t, objs in list(table.rowobj.items()):
            self._write_back(table, t, objs)
            del table.rowobj[t]
            ents = table.rowents.pop(t)
            vecs = {}
            for spec in table.specs[t]:
                rv = table.rowvec.pop((t, spec.name), None)
                if rv is not None:
                    vecs[spec.name] = rv[0]
            view_cls = t.__ecs_view__  # type: ignore[attr-defined]
            cols, ch, ep = table.fields[t], table.changed_a[t], self._epoch + 1
            refs = np.fromiter(map(sys.getrefcount, objs), np.int64, len(objs))
            held = np.flatnonzero(refs > 2).tolist()
            if len(held) <= len(objs) // 2:  # kept for the next per-entity loop, the held
                spare = list(objs)  # ones (about to become views) replaced by new objects
                row_cls = type(objs[0]) if objs else None
                for r in held:
                    o = row_cls.__new__(row_cls)  # type: ignore[union-attr]
                    o.entity = objs[r].entity
                    for name, py in vecs.items():
                        setattr(o, name, py[r])
                    spare[r] = o
                table.spare[t] = (table.layout, spare, vecs, table.alloc, ents)
            for r in held:
                o = objs[r]
                o.__class__ = view_cls
                o._world = self
                o._cols = cols
                o._ch = ch
                o._row = r
                o._ep = ep
        self._epoch += 1  # cached (entity, components) lists hand out fresh row objects

    def clear_database(self) -> None:
        """Delete every entity (systems, observers and the registry stay)."""
        systems, observers, watched = self._systems, self._observers, self._watched
        self.__init__(strict=self.strict, plain_storage=self.plain_storage)  # type: ignore[misc]
        self._systems, self._observers, self._watched = systems, observers, watched
        for t in watched:
            self._fast.discard(t)

    # -- queries ------------------------------------------------------------------------------

    def query(
        self,
        *types: type,
        without: Iterable[type] = (),
        optional: Iterable[type] = (),
        added: Iterable[type] = (),
        changed: Iterable[type] = (),
        since: int | None = None,
    ) -> Query:
        """Entities with all ``types`` and none of ``without``; ``optional`` types come along
        when present; ``added``/``changed`` keep those whose component was added / written
        after change tick ``since`` (default: the running system's previous run)."""
        if since is None:
            since = self._since_default
        return Query(
            self, tuple(types), tuple(without), tuple(optional), tuple(added), tuple(changed), since
        )

    _since_default = 0

    @property
    def change_tick(self) -> int:
        """The current change tick (take it, then query ``changed=..., since=tick`` later)."""
        return self._change_tick

    def advance_tick(self) -> int:
        """Start a new change tick outside the system manager; returns the previous one."""
        if self._dirty:
            self._sync()
        self._write_back_all()
        self._change_tick += 1
        self._tick2 = (self._change_tick, self._change_tick)
        return self._change_tick - 1

    # -- deferral -----------------------------------------------------------------------------

    @contextlib.contextmanager
    def deferred(self) -> Iterator[None]:
        """Buffer structural changes until the block ends (systems run inside one)."""
        if self._dirty:
            self._sync()
        self._set_running(1)
        try:
            yield
        finally:
            self._set_running(-1)
            if not self._running:
                self.flush()

    def flush(self) -> None:
        """Apply the command buffer (the safe point)."""
        if self._dirty:
            self._sync()
        while self._buffer and not self._running:
            ops, self._buffer = self._buffer, []
            for op in ops:
                kind, entity = op[0], op[1]
                if kind == "create":
                    if self.entity_alive(entity):
                        self._materialize(entity, op[2])
                    continue
                if not self.entity_alive(entity) or self._loc_t[entity & INDEX_MASK] < 0:
                    continue
                if kind == "add":
                    self._add(entity, op[2], op[3])
                elif kind == "remove":
                    self._remove(entity, op[2])
                elif kind == "append":
                    self.append_component(entity, op[3])
                elif kind == "destroy":
                    self._destroy(entity)

    def entity_alive(self, entity: int) -> bool:
        """Created and not yet deleted (marked-for-deletion entities are still alive)."""
        try:
            self._index(entity)
        except StaleEntityError:
            return False
        return True

    # -- observers and relations -------------------------------------------------------------

    def on_add(self, component_type: type, fn: Callable[[int, Any], None]) -> None:
        """Call ``fn(entity, component)`` whenever an entity gains ``component_type``."""
        if self._dirty:
            self._sync()
        self._observers["add"].setdefault(component_type, []).append(fn)
        self._watch(component_type)

    def on_remove(self, component_type: type, fn: Callable[[int, Any], None]) -> None:
        """Call ``fn(entity, old_value)`` whenever an entity loses ``component_type`` (also
        when it is deleted)."""
        if self._dirty:
            self._sync()
        self._observers["remove"].setdefault(component_type, []).append(fn)
        self._watch(component_type)

    def _watch(self, t: type) -> None:
        """An observed type takes the immediate path: no deferral, no staged creation."""
        self._watched.add(t)
        self._fast.discard(t)
        self._pd.pop(t, None)
        self._pd_rm.pop(t, None)
        self._pd_add.pop(t, None)
        self._sp_objs.pop(t, None)
        for stages in (self._stages, self._cstages):
            for sig in [sig for sig in stages if t in sig]:
                del stages[sig]  # type: ignore[attr-defined]
                del self._stage_table[sig]
        for sig in [sig for sig in self._sstages if t in sig]:
            del self._sstages[sig]

    def set_parent(self, child: int, parent: int, on_delete: OnDelete = "cascade") -> None:
        """Make ``child`` a child of ``parent``; when the parent is deleted the child is deleted
        too (``"cascade"``) or just loses its parent (``"orphan"``)."""
        self._index(child)
        self._index(parent)
        if on_delete not in ("cascade", "orphan"):
            raise EcsError(f"on_delete must be 'cascade' or 'orphan', not {on_delete!r}")
        p: int | None = int(parent)
        while p is not None:
            if p == int(child):
                raise EcsError(f"entity {parent} is {child} or one of its descendants: no cycles")
            p = self._parent.get(p)
        self.remove_parent(child)
        self._parent[int(child)] = int(parent)
        self._children.setdefault(int(parent), {})[int(child)] = on_delete

    def remove_parent(self, child: int) -> None:
        parent = self._parent.pop(int(child), None)
        if parent is not None:
            self._children.get(parent, {}).pop(int(child), None)

    def parent_of(self, entity: int) -> int | None:
        self._index(entity)
        return self._parent.get(int(entity))

    def children_of(self, entity: int) -> list[int]:
        self._index(entity)
        return list(self._children.get(int(entity), {}))

    # -- the system manager -------------------------------------------------------------------

    def add_system(self, system: Any, priority: int | None = None) -> Any:
        """Add a system (a :class:`System`, or any object with ``process(*args)`` such as an
        esper Processor); higher ``priority`` runs first, equal ones in the order added."""
        if not callable(getattr(system, "process", None)):
            raise EcsError(f"{system!r} has no process() method; it cannot be a system")
        if priority is not None:
            system.priority = priority
        elif not hasattr(system, "priority"):
            system.priority = 0
        system.world = self
        self._systems.append(system)
        self._systems.sort(key=lambda s: -s.priority)
        return system

    add_processor = add_system

    def remove_system(self, system_type: type) -> None:
        self._systems = [s for s in self._systems if type(s) is not system_type]

    remove_processor = remove_system

    def get_system(self, system_type: type) -> Any | None:
        return next((s for s in self._systems if type(s) is system_type), None)

    get_processor = get_system

    @property
    def systems(self) -> list[Any]:
        return list(self._systems)

    def process(self, *args: Any, **kwargs: Any) -> None:
        """One tick: delete the marked entities, then run every system in priority order,
        each inside the command buffer (applied after it), timing each."""
        if self._dirty:
            self._sync()
        self.clear_dead_entities()
        for system in list(self._systems):
            last = getattr(system, "last_tick", 0)
            start = time.perf_counter()
            self._set_running(1)
            prev_since = self._since_default
            self._since_default = last
            try:
                system.process(*args, **kwargs)
            finally:
                self._since_default = prev_since
                self._set_running(-1)
                if not self._running:
                    self.flush()
            self.system_times[getattr(system, "name", type(system).__name__)] = (
                time.perf_counter() - start
            )
            # the system's own writes carry this tick; everything after it a newer one
            self._write_back_all()
            system.last_tick = self._change_tick
            self._change_tick += 1
            self._tick2 = (self._change_tick, self._change_tick)
        self.ticks += 1

    # -- inspection ---------------------------------------------------------------------------

    def stats(self) -> dict[str, Any]:
        """Entities per archetype and the systems with their last time per tick (for the
        studio's inspector and ``cgvr ecs``)."""
        if self._dirty:
            self._sync()
        archetypes = [
            {
                "components": [getattr(t, "__ecs_name__", t.__name__) for t in table.types],
                "columnar": [getattr(t, "__ecs_name__", t.__name__) for t in table.cols],
                "entities": table.n,
            }
            for table in self._tables
            if table.n
        ]
        archetypes.sort(key=lambda a: -a["entities"])
        return {
            "entities": sum(t.n for t in self._tables),
            "archetypes": archetypes,
            "sparse": [
                {"component": getattr(t, "__ecs_name__", t.__name__), "entities": len(s)}
                for t, s in self._sparse.items()
            ],
            "archetype_count": len(self._tables),
            "ticks": self.ticks,
            "systems": [
                {
                    "name": getattr(s, "name", type(s).__name__),
                    "priority": s.priority,
                    "ms": 1000.0 * self.system_times.get(getattr(s, "name", type(s).__name__), 0.0),
                }
                for s in self._systems
            ],
        }


__all__ = [
    "Batch",
    "Columns",
    "Entity",
    "Query",
    "System",
    "Table",
    "World",
    "entity_generation",
    "entity_index",
]
