"""Components: plain, autonomous data (paper §2.1), optionally with a typed, columnar schema.

The paper's component interface is empty (Fig. 1: ``public abstract class IComponent {}``): any
Python object can be a component, and cgvr stores such objects as they are (an object column).
A class decorated with :func:`component` additionally declares typed fields (``float``, ``int``,
``bool``, an :class:`enum.Enum`, NumPy scalar types, fixed-size vectors ``Vec[n]``), so the world
keeps it *column-wise per archetype* in one NumPy structured array and a system can run one
vectorized NumPy or Numba kernel over every matching entity (the part beyond the paper).
"""

from __future__ import annotations

import dataclasses
import enum
import typing
from array import array
from dataclasses import dataclass
from typing import Any, ClassVar, TypeVar

import numpy as np

from cgvr.ecs.errors import ComponentTypeError

T = TypeVar("T")


class _VecType:
    """The annotation ``Vec[n]`` (float64) or ``Vec[n, np.int32]``: a fixed-size vector field."""

    __slots__ = ("dtype", "size")

    def __init__(self, size: int, dtype: Any = np.float64) -> None:
        self.size = int(size)
        self.dtype = np.dtype(dtype)

    def __repr__(self) -> str:
        return f"Vec[{self.size}, {self.dtype}]"


class Vec:
    """Annotation for a fixed-size vector field: ``pos: Vec[2] = (0.0, 0.0)``."""

    def __class_getitem__(cls, item: Any) -> _VecType:
        if isinstance(item, tuple):
            size, dtype = item
        else:
            size, dtype = item, np.float64
        if not isinstance(size, int) or size < 1:
            raise ComponentTypeError(f"Vec[{size!r}]: the size must be a positive integer")
        return _VecType(size, dtype)


@dataclass(frozen=True)
class FieldSpec:
    """One typed field of a columnar component."""

    name: str
    kind: str  # "float" | "int" | "bool" | "enum" | "vec"
    dtype: np.dtype
    shape: tuple[int, ...] = ()
    enum_type: type[enum.Enum] | None = None
    enum_members: tuple[enum.Enum, ...] = ()


@dataclass(frozen=True)
class Schema:
    """The typed fields of a columnar component and the structured dtype holding one row."""

    fields: tuple[FieldSpec, ...]
    dtype: np.dtype
    names: tuple[str, ...]


def _field_spec(owner: str, name: str, hint: Any) -> FieldSpec:
    if isinstance(hint, _VecType):
        if hint.dtype.kind not in "fiub":
            raise ComponentTypeError(f"{owner}.{name}: Vec of {hint.dtype} is not numeric")
        return FieldSpec(name, "vec", hint.dtype, (hint.size,))
    if hint is bool or hint is np.bool_:
        return FieldSpec(name, "bool", np.dtype(np.bool_))
    if hint is float:
        return FieldSpec(name, "float", np.dtype(np.float64))
    if hint is int:
        return FieldSpec(name, "int", np.dtype(np.int64))
    if isinstance(hint, type) and issubclass(hint, enum.Enum):
        members = tuple(hint)
        if not members:
            raise ComponentTypeError(f"{owner}.{name}: enum {hint.__name__} has no members")
        return FieldSpec(name, "enum", np.dtype(np.int32), (), hint, members)
    if isinstance(hint, type) and issubclass(hint, np.generic):
        dt = np.dtype(hint)
        if dt.kind == "f":
            return FieldSpec(name, "float", dt)
        if dt.kind in "iu":
            return FieldSpec(name, "int", dt)
    raise ComponentTypeError(
        f"{owner}.{name} has type {getattr(hint, '__name__', hint)!s}; a @component field must "
        "be float, int, bool, an Enum, a NumPy scalar type or Vec[n]. Leave @component off the "
        "class to keep it as a plain object component"
    )


def component(
    cls: type[T] | None = None,
    *,
    name: str | None = None,
    registry: ComponentRegistry | None = None,
    storage: str = "table",
) -> Any:
    """Make ``cls`` a dataclass with a typed schema, stored column-wise per archetype.

    ``storage="sparse"`` keeps it out of the archetypes, in a sparse set of its own
    (:mod:`cgvr.ecs.sparse`): adding or removing it moves no row of the entity's other
    components; meant for often-toggled tags and markers. A sparse component may have no
    fields (a tag: stored as the object itself).

    ``name`` is how prefab files refer to it (default: the class name), in ``registry`` (default:
    the shared :data:`REGISTRY`; a name registered again there replaces the older class).
    Instances are ordinary
    dataclass objects; once added to a world their values live in its columns and the world
    hands out live *views* (attribute reads/writes go to the columns).
    """

    if storage not in ("table", "sparse"):
        raise ComponentTypeError(f"storage must be 'table' or 'sparse', not {storage!r}")

    def wrap(c: type[T]) -> type[T]:
        if not dataclasses.is_dataclass(c):
            c = dataclass(c)
        c.__ecs_storage__ = storage  # type: ignore[attr-defined]
        hints = typing.get_type_hints(c)
        specs = tuple(_field_spec(c.__name__, f.name, hints[f.name]) for f in dataclasses.fields(c))
        if not specs and storage == "sparse":  # a sparse tag: an object component
            c.__ecs_name__ = name or c.__name__  # type: ignore[attr-defined]
            _SCHEMAS[c] = None
            (registry if registry is not None else REGISTRY).register(c, name=name)
            return c
        if not specs:
            raise ComponentTypeError(
                f"@component {c.__name__} has no fields; a tag needs no decorator: use a plain "
                "class (an object component)"
            )
        dtype = np.dtype([(s.name, s.dtype, s.shape) for s in specs])
        schema = Schema(specs, dtype, tuple(s.name for s in specs))
        c.__ecs_schema__ = schema  # type: ignore[attr-defined]
        _SCHEMAS[c] = schema
        c.__ecs_name__ = name or c.__name__  # type: ignore[attr-defined]
        c.__ecs_view__ = _make_view(c, schema)  # type: ignore[attr-defined]
        (registry if registry is not None else REGISTRY).register(c, name=name)
        return c

    return wrap(cls) if cls is not None else wrap


_SCHEMAS: dict[type, Schema | None] = {}


def schema_of(cls: type) -> Schema | None:
    """The columnar schema of a component class, or None for a plain object component.

    Looked up in the class's own ``__dict__`` (a subclass of a ``@component`` class that was
    not decorated itself is a plain object component), cached per class.
    """
    try:
        return _SCHEMAS[cls]
    except KeyError:
        schema = cls.__dict__.get("__ecs_schema__")
        _SCHEMAS[cls] = schema
        return schema
    except TypeError:  # an unhashable "class"
        return None


def is_columnar(cls: type) -> bool:
    """Whether ``cls`` was declared with :func:`component` (stored in NumPy columns)."""
    return schema_of(cls) is not None


_NUMBER = (int, float, np.integer, np.floating)
_FLOAT = (float, np.floating)


def to_record(cls: type, schema: Schema, value: Any) -> tuple[Any, ...]:
    """One row (a tuple in field order) from a component instance; enums become their index."""
    out = []
    for spec in schema.fields:
        v = getattr(value, spec.name)
        if spec.kind == "enum":
            if not isinstance(v, spec.enum_type):  # type: ignore[arg-type]
                raise ComponentTypeError(
                    f"{cls.__name__}.{spec.name} must be a {spec.enum_type.__name__} member, "  # type: ignore[union-attr]
                    f"not {v!r}"
                )
            v = spec.enum_members.index(v)
            out.append(v)
            continue
        elif spec.kind in ("float", "int", "bool"):
            tv = type(v)
            if spec.kind == "bool":
                ok = tv is bool or tv is np.bool_
            elif tv is float or (tv is int and spec.kind == "int"):
                ok = tv is int or spec.kind == "float"
            else:
                ok = isinstance(v, _NUMBER) and not isinstance(v, bool)
                if spec.kind == "int" and isinstance(v, _FLOAT) and not float(v).is_integer():
                    ok = False
            if not ok:
                raise ComponentTypeError(
                    f"{cls.__name__}.{spec.name} is a {spec.kind} field; got {v!r} "
                    f"({type(v).__name__})"
                )
            v = float(v) if spec.kind == "float" else int(v)
        else:
            arr = np.asarray(v)
            if arr.shape != spec.shape or arr.dtype.kind not in "fiub":
                raise ComponentTypeError(
                    f"{cls.__name__}.{spec.name} is a vector of {spec.shape[0]} numbers; got {v!r}"
                )
            v = array(VEC_CODES[spec.dtype.str[1:]], arr.astype(spec.dtype).tolist())
        out.append(v)
    return tuple(out)


#: array.array type codes of the NumPy dtypes (``dtype.str[1:]``) a column may hold
VEC_CODES = {
    "f8": "d",
    "f4": "f",
    "i8": "q",
    "i4": "i",
    "i2": "h",
    "i1": "b",
    "u8": "Q",
    "u4": "I",
    "u2": "H",
    "u1": "B",
    "b1": "B",
}


_INT64 = (-(1 << 63), (1 << 63) - 1)


def record_maker(schema: Schema) -> Any:
    """A compiled fast check-and-convert for the common schema (float64/int64/bool scalar
    fields): ``make(c)`` is the record of instance ``c`` when every field already holds a value
    of exactly its type (ints in range), else None (then :func:`to_record` decides, with its
    error). None for other schemas."""
    exact = {"float": ("float", "f8"), "int": ("int", "i8"), "bool": ("bool", "b1")}
    checks = []
    for f in schema.fields:
        if f.kind not in exact or f.dtype.str[1:] != exact[f.kind][1] or not f.name.isidentifier():
            return None
        checks.append(f"type(c.{f.name}) is {exact[f.kind][0]}")
        if f.kind == "int":
            checks.append(f"{_INT64[0]} <= c.{f.name} <= {_INT64[1]}")
    fields = "".join(f"c.{n}, " for n in schema.names)
    cond = " and ".join(checks)
    src = f"def make(c):\n    if {cond}:\n        return ({fields})\n    return None\n"
    ns: dict[str, Any] = {}
    # the source is built from the schema's own field names (identifiers, checked above)
    builtins = {"type": type, "float": float, "int": int, "bool": bool}
    exec(src, {"__builtins__": builtins}, ns)
    return ns["make"]


def from_record(cls: type, schema: Schema, record: tuple[Any, ...]) -> Any:
    """A detached instance of ``cls`` holding the values of one stored row."""
    kwargs: dict[str, Any] = {}
    for spec, v in zip(schema.fields, record, strict=True):
        if spec.kind == "enum":
            kwargs[spec.name] = spec.enum_members[int(v)]
        elif spec.kind == "vec":
            kwargs[spec.name] = np.array(v, dtype=spec.dtype)
        elif spec.kind == "bool":
            kwargs[spec.name] = bool(v)
        else:
            kwargs[spec.name] = v
    return cls(**kwargs)


class ComponentView:
    """A live view of one entity's columnar component: attribute reads/writes go to the columns.

    The view follows its entity when structural changes move rows between archetypes (it
    re-locates itself when the world's structure epoch changed); writes mark the component
    changed for change detection.
    """

    __slots__ = ("_ch", "_cols", "_ep", "_row", "_world", "entity")
    component_type: ClassVar[type]

    def __init__(self, world: Any, entity: int) -> None:
        self._world = world
        self.entity = entity
        self._ep = -1

    def _locate(self) -> None:
        self._world._locate_view(self)

    def value(self) -> Any:
        """A detached dataclass instance with the current values."""
        return self._world._view_value(self)

    def __eq__(self, other: object) -> bool:
        if isinstance(other, ComponentView):
            return type(self) is type(other) and self.value() == other.value()
        if isinstance(other, self.component_type):
            return bool(_values_equal(self.value(), other))
        return NotImplemented

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        try:
            return f"<view of {self.value()!r} on entity {self.entity}>"
        except Exception:
            return f"<stale view of {self.component_type.__name__} on entity {self.entity}>"


def _values_equal(a: Any, b: Any) -> bool:
    for f in dataclasses.fields(a):
        va, vb = getattr(a, f.name), getattr(b, f.name)
        if isinstance(va, np.ndarray) or isinstance(vb, np.ndarray):
            if not np.array_equal(np.asarray(va), np.asarray(vb)):
                return False
        elif va != vb:
            return False
    return True


def _make_view(cls: type, schema: Schema) -> type[ComponentView]:
    """A view class for ``cls`` with one property per field (fast: no per-access lookups).

    The view class derives from a *row class* with one plain ``__slots__`` attribute per
    field (``cls.__ecs_row__``). Both have the same memory layout, so the world can hand out
    row objects (plain attribute speed, esper's cost) for a per-entity loop and later turn
    each one into a live column view in place by assigning ``__class__`` after writing its
    values back (World._retract). A row object's ``Vec`` field holds a NumPy view of its row
    of the column (in-place writes go straight to the column); another value assigned to it
    is held, as a dataclass would, until the write-back copies it into the column.
    """
    base: type[ComponentView] = ComponentView
    row_cls = None
    if not (set(schema.names) & {*ComponentView.__slots__, "value", "component_type"}):
        row_cls = type(
            f"{cls.__name__}Row",
            (ComponentView,),
            {"__slots__": schema.names, "component_type": cls, "value": _row_value},
        )
        base = row_cls
    cls.__ecs_row__ = row_cls  # type: ignore[attr-defined]
    ns: dict[str, Any] = {"__slots__": (), "component_type": cls, "value": ComponentView.value}
    for spec in schema.fields:
        ns[spec.name] = _make_property(spec)
    return type(f"{cls.__name__}View", (base,), ns)


def _row_value(self: Any) -> Any:
    """A detached instance holding a row object's own values (vectors copied)."""
    cls = self.component_type
    out = {}
    for spec in cls.__ecs_schema__.fields:
        v = getattr(self, spec.name)
        out[spec.name] = np.array(v, dtype=spec.dtype) if spec.kind == "vec" else v
    return cls(**out)


def _make_property(spec: FieldSpec) -> property:
    name = spec.name
    if spec.kind == "vec":

        def fget(self: ComponentView) -> np.ndarray:
            w = self._world
            if self._ep != w._epoch:
                self._locate()
            arr = self._cols[name][self._row]
            key = (id(self), name)
            watch = w._vwatch
            if key not in watch:  # an in-place write through arr: seen at the next safe
                if len(watch) >= 65536:  # point (World._settle_vecs), or now if many wait
                    w._settle_vecs()
                    watch = w._vwatch
                watch[key] = (self, name, arr.copy())
            return arr

    elif spec.kind == "enum":
        members = spec.enum_members

        def fget(self: ComponentView) -> Any:
            if self._ep != self._world._epoch:
                self._locate()
            return members[self._cols[name][self._row]]

    elif spec.kind == "bool":

        def fget(self: ComponentView) -> Any:
            if self._ep != self._world._epoch:
                self._locate()
            return bool(self._cols[name][self._row])

    else:

        def fget(self: ComponentView) -> Any:
            if self._ep != self._world._epoch:
                self._locate()
            return self._cols[name][self._row]

    if spec.kind == "enum":
        members_ = spec.enum_members

        def fset(self: ComponentView, value: Any) -> None:
            if self._ep != self._world._epoch:
                self._locate()
            try:
                code = members_.index(value)
            except ValueError:
                raise ComponentTypeError(
                    f"{self.component_type.__name__}.{name} must be one of "
                    f"{[m.name for m in members_]}, not {value!r}"
                ) from None
            self._cols[name][self._row] = code
            self._ch[self._row] = self._world._change_tick

    else:

        def fset(self: ComponentView, value: Any) -> None:
            if self._ep != self._world._epoch:
                self._locate()
            try:
                self._cols[name][self._row] = value
            except (TypeError, ValueError, OverflowError):
                raise ComponentTypeError(
                    f"{self.component_type.__name__}.{name} is a {spec.kind} field; "
                    f"cannot store {value!r}"
                ) from None
            self._ch[self._row] = self._world._change_tick

    return property(fget, fset, doc=f"{spec.kind} field {name}")


class ComponentRegistry:
    """Component classes by the names prefab files use."""

    def __init__(self) -> None:
        self._by_name: dict[str, type] = {}

    def register(self, cls: type, *, name: str | None = None) -> type:
        """Make ``cls`` (a @component or a dataclass) known to prefab files as ``name``."""
        key = name or getattr(cls, "__ecs_name__", None) or cls.__name__
        self._by_name[key] = cls
        return cls

    def get(self, name: str) -> type | None:
        return self._by_name.get(name)

    def names(self) -> list[str]:
        return sorted(self._by_name)


#: The registry @component classes join; prefab loading looks names up here by default.
REGISTRY = ComponentRegistry()

__all__ = [
    "REGISTRY",
    "ComponentRegistry",
    "ComponentView",
    "FieldSpec",
    "Schema",
    "Vec",
    "component",
    "from_record",
    "is_columnar",
    "schema_of",
    "to_record",
]
