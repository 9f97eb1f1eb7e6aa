"""Sparse-set storage for often-toggled components (beyond the paper: flecs/EnTT/Bevy).

A component type declared ``storage="sparse"`` is not part of any archetype: it lives in one
*sparse set* of its own (a dense block of rows + an entity-slot → row map), so adding or
removing it is an append or a swap-remove in that set, never an archetype row move of every
other component the entity has. Table storage (archetype columns) stays the default: it gives
vectorized systems contiguous columns, which a sparse term cannot (a query with a sparse term
gathers its rows, see :class:`cgvr.ecs.world.Batch`).

Two layouts, one interface:

* :class:`ColumnStore` (``@component`` types with fields): the dense block is a one-type
  :class:`~cgvr.ecs.world.Table` (the same NumPy columns, added/changed ticks and live views as
  archetype storage); ``pos`` maps an entity slot index to its row (-1: absent), rows are
  swap-removed.
* :class:`ObjectStore` (tags and other object components): a Python dict entity → object *is*
  a sparse set (CPython's dict keeps a dense, insertion-ordered entry array and a sparse hash
  index into it), with one more dict for the (added, changed) ticks; adding or removing is a
  few dict operations, the cost esper pays for any component. A removal leaves the entity's
  ticks behind (one dict operation less on the per-entity path): a tick entry counts only
  while the entity is in ``vals``, the next add overwrites it, deleting the entity drops it.

Deleting an entity removes it from every sparse set first, so a reused slot never finds a
stale entry.
"""

from __future__ import annotations

import collections
import itertools
from array import array
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from cgvr.ecs.component import from_record, schema_of
from cgvr.ecs.errors import ComponentTypeError

if TYPE_CHECKING:
    from cgvr.ecs.world import Table

Storage = Literal["table", "sparse"]
STORAGES = ("table", "sparse")
_MASK = (1 << 32) - 1


def storage_of(cls: type) -> Storage:
    """The storage a class declares (``@component(storage=...)`` or a class attribute
    ``__ecs_storage__ = "sparse"`` in its own body; subclasses do not inherit it)."""
    return declared_storage(cls) or "table"


def declared_storage(cls: type) -> Storage | None:
    """What :func:`storage_of` reads, None where the class declares nothing (a world's
    ``plain_storage`` then decides for a plain class)."""
    try:
        s = cls.__dict__.get("__ecs_storage__")
    except AttributeError:
        return None
    if s is not None and s not in STORAGES:
        raise ComponentTypeError(
            f"{cls.__name__}.__ecs_storage__ is {s!r}; it must be 'table' or 'sparse'"
        )
    return s


class ObjectStore:
    """A sparse set of object components: ``vals`` entity → object, ``ticks`` entity →
    (added tick, changed tick), valid for the entities in ``vals`` (a removed one's entry is
    left behind, see the module docstring). ``version`` counts every put and take (caches key
    on it)."""

    __slots__ = ("_mask", "_mver", "_version", "stale", "t", "ticks", "vals")
    columnar = False

    def __init__(self, t: type) -> None:
        self.t = t
        self.vals: dict[int, Any] = {}
        self.ticks: dict[int, tuple[int, int]] = {}
        self._version = 0
        # set by a change (one attribute store on the per-entity paths), folded into
        # ``version`` when a cache asks
        self.stale = False
        self._mver = -1
        self._mask = np.zeros(0, bool)

    @property
    def version(self) -> int:
        """Counts the changes (every put and take) seen by the caches that key on it."""
        if self.stale:
            self._version += 1
            self.stale = False
        return self._version

    def __len__(self) -> int:
        return len(self.vals)

    def has(self, entity: int) -> bool:
        return entity in self.vals

    def get(self, entity: int) -> Any:
        return self.vals[entity]

    value = get

    def put(self, entity: int, value: Any, tick: int) -> int:
        """Add (1) or replace (0) an entity's component."""
        vals = self.vals
        old = self.ticks.get(entity) if entity in vals else None
        self.ticks[entity] = (tick, tick) if old is None else (old[0], tick)
        vals[entity] = value
        self.stale = True  # a replaced object too: cached lists hold the old one
        return int(old is None)

    def take(self, entity: int) -> Any:
        """Remove an entity's component (it must have one); returns it."""
        self.ticks.pop(entity, None)
        self.stale = True
        return self.vals.pop(entity)

    def forget(self, entity: int) -> None:
        """Drop what a removal left behind of a deleted entity (its ticks)."""
        self.ticks.pop(entity, None)

    def entities(self) -> np.ndarray:
        return np.fromiter(self.vals, np.int64, len(self.vals))

    def has_mask(self, idx: np.ndarray) -> np.ndarray:
        """Which of many slot indices have this component."""
        if self._mver != self.version:
            slots = self.entities() & _MASK
            mask = np.zeros(int(slots.max()) + 1 if len(slots) else 0, bool)
            mask[slots] = True
            self._mask, self._mver = mask, self.version
        mask = self._mask
        out = np.zeros(len(idx), bool)
        inb = idx < len(mask)
        out[inb] = mask[idx[inb]]
        return out

    def gather(self, ents: np.ndarray) -> list[Any]:
        """The objects of many entities (None where absent)."""
        get = self.vals.get
        return [get(e) for e in ents.tolist()]

    def ticks_of(self, ents: np.ndarray, kind: str) -> np.ndarray:
        """The added or changed ticks of many entities (0 where absent)."""
        i = 0 if kind == "added" else 1
        get, vals = self.ticks.get, self.vals
        none = (0, 0)
        return np.fromiter(
            ((get(e, none) if e in vals else none)[i] for e in ents.tolist()), np.uint64, len(ents)
        )

    def put_many(self, ents: np.ndarray, value: Any, tick: int) -> None:
        """Give each of ``ents`` (distinct) the object ``value`` (dict updates at C speed)."""
        el = ents.tolist()
        vals, ticks = self.vals, self.ticks
        for e in filter(vals.__contains__, el):  # replaced: keep the added tick
            ticks[e] = (ticks[e][0], tick)
        new = itertools.filterfalse(vals.__contains__, el)
        ticks.update(zip(new, itertools.repeat((tick, tick))))
        vals.update(zip(el, itertools.repeat(value)))
        self.stale = True

    def take_many(self, ents: np.ndarray) -> np.ndarray:
        """Remove the component from those of ``ents`` that have it; returns them."""
        vals = self.vals
        gone = list(filter(vals.__contains__, ents.tolist()))
        collections.deque(map(vals.__delitem__, gone), maxlen=0)
        ticks = self.ticks
        collections.deque(map(ticks.pop, gone, itertools.repeat(None)), maxlen=0)
        self.stale = True
        return np.array(gone, np.int64)


class ColumnStore:
    """A sparse set of a columnar component: the rows in ``table`` (a one-type Table), ``pos``
    the slot → row map. ``version`` counts structural changes."""

    __slots__ = ("pos", "t", "table", "version")
    columnar = True

    def __init__(self, t: type, table: Table) -> None:
        self.t = t
        self.table = table
        self.pos = array("q")
        self.version = 0

    def __len__(self) -> int:
        return self.table.n

    def has(self, entity: int) -> bool:
        return self.row(entity) >= 0

    def entities(self) -> np.ndarray:
        return self.table.entities[: self.table.n].copy()

    def value(self, entity: int) -> Any:
        """A detached instance of an entity's component."""
        t = self.t
        return from_record(t, schema_of(t), self.table.read(t, self.row(entity)))  # type: ignore[arg-type]

    def ticks_of(self, ents: np.ndarray, kind: str) -> np.ndarray:
        """The added or changed ticks of many entities (0 where absent)."""
        tb = self.table
        rows = self.rows_of(ents & _MASK)
        have = rows >= 0
        src = (tb.added if kind == "added" else tb.changed)[self.t][: tb.n]
        out = np.zeros(len(rows), np.uint64)
        out[have] = src[rows[have]]
        return out

    def row(self, entity: int) -> int:
        """The row of a (live) entity's component, or -1."""
        idx = entity & _MASK
        pos = self.pos
        return pos[idx] if idx < len(pos) else -1

    def put(self, entity: int, value: Any, tick: int) -> int:
        """Add or replace ``entity``'s component (a record for a columnar type). Returns 0 when
        a value was replaced in place, 1 when a row was appended, 2 when appending reallocated
        the columns (live views must re-locate)."""
        idx = entity & _MASK
        pos = self.pos
        if idx >= len(pos):
            pos.frombytes(b"\xff" * (8 * max(idx + 1 - len(pos), len(pos), 64)))
        tb = self.table
        t = self.t
        r = pos[idx]
        if r >= 0:
            tb.write(t, r, value)
            tb.changed_a[t][r] = tick
            return 0
        r = tb.n
        grew = tb.reserve(r + 1)
        tb.ents_a[r] = entity
        tb.write(t, r, value)
        tb.added_a[t][r] = tick
        tb.changed_a[t][r] = tick
        tb.n = r + 1
        pos[idx] = r
        self.version += 1
        return 2 if grew else 1

    def forget(self, entity: int) -> None:
        """Nothing is left behind by a removal here."""

    def take(self, entity: int) -> None:
        """Remove ``entity``'s component (it must have one): swap-remove its row."""
        idx = entity & _MASK
        pos = self.pos
        r = pos[idx]
        moved = self.table.remove_row(r)
        if moved is not None:
            pos[moved & _MASK] = r
        pos[idx] = -1
        self.version += 1

    # -- vectorized --------------------------------------------------------------------------

    def rows_of(self, idx: np.ndarray) -> np.ndarray:
        """Rows of many slot indices (-1 where absent)."""
        out = np.full(len(idx), -1, np.int64)
        pos = np.frombuffer(self.pos, np.int64) if len(self.pos) else np.zeros(0, np.int64)
        inb = idx < len(pos)
        out[inb] = pos[idx[inb]]
        del pos  # no view may outlive the call: ``pos`` must stay growable
        return out

    def has_mask(self, idx: np.ndarray) -> np.ndarray:
        """Which of many slot indices have this component."""
        return self.rows_of(idx) >= 0

    def put_many(self, ents: np.ndarray, value: Any, tick: int) -> None:
        """Give each of ``ents`` (live, distinct) a copy of one value (a record for a columnar
        type): present ones are replaced in place, the others appended in one block."""
        idx = ents & _MASK
        need = int(idx.max()) + 1 if len(idx) else 0
        if need > len(self.pos):
            self.pos.frombytes(b"\xff" * (8 * max(need - len(self.pos), len(self.pos))))
        rows = self.rows_of(idx)
        tb, t = self.table, self.t
        have = rows[rows >= 0]
        new = ents[rows < 0]
        start, k = tb.n, len(new)
        tb.reserve(start + k)
        sl = slice(start, start + k)
        tb.entities[sl] = new
        for spec, f in zip(tb.specs[t], value, strict=True):
            col = tb.np[t][spec.name]
            col[have] = np.asarray(f) if spec.shape else f
            col[sl] = np.asarray(f) if spec.shape else f
        tb.changed[t][have] = tick
        tb.added[t][sl] = tick
        tb.changed[t][sl] = tick
        tb.n = start + k
        pos = np.frombuffer(self.pos, np.int64)
        pos[new & _MASK] = np.arange(start, start + k)
        del pos
        self.version += 1

    def take_many(self, ents: np.ndarray) -> np.ndarray:
        """Remove the component from those of ``ents`` (distinct) that have it; returns them."""
        idx = ents & _MASK
        rows = self.rows_of(idx)
        keep = rows >= 0
        gone, rows = ents[keep], rows[keep]
        if not len(rows):
            return gone
        tb = self.table
        n = tb.n
        new_n = n - len(rows)
        rows = np.sort(rows)
        holes = rows[rows < new_n]
        leaving = np.zeros(n - new_n, bool)
        leaving[rows[rows >= new_n] - new_n] = True
        movers = np.flatnonzero(~leaving) + new_n
        pos = np.frombuffer(self.pos, np.int64)
        pos[gone & _MASK] = -1
        if len(holes):
            tb.entities[holes] = tb.entities[movers]
            for views in tb.np.values():
                for arr in views.values():
                    arr[holes] = arr[movers]
            for d in (tb.added, tb.changed):
                for arr in d.values():
                    arr[holes] = arr[movers]
            pos[tb.entities[holes] & _MASK] = holes
        del pos
        tb.n = new_n
        self.version += 1
        return gone


SparseStore = ObjectStore | ColumnStore

__all__ = [
    "STORAGES",
    "ColumnStore",
    "ObjectStore",
    "SparseStore",
    "Storage",
    "declared_storage",
    "storage_of",
]
