"""esper's module-level API over cgvr :class:`~cgvr.ecs.world.World`\\ s: switch by an import.

``import esper`` becomes ``from cgvr.ecs import esper``; the calls (``create_entity``,
``delete_entity``, ``add_component``, ``remove_component``, ``component_for_entity``,
``has_component``, ``get_component``, ``get_components``, processors, ``process``, world
contexts) keep esper 3's names and semantics (checked against esper itself in the tests).

Storage: this module's worlds are ``World(plain_storage="sparse")``. A plain class (anything
not declared with ``@component``, and not declaring ``__ecs_storage__`` itself) lives in a
sparse set of its own — esper's own layout, one dict per type — so adding, removing and
creating cost a few dict operations and never move an archetype row. ``@component`` types
keep their archetype tables (vectorized systems over contiguous NumPy columns) and come back
as live views of their columns. ``cgvr.ecs.World()`` itself stores plain classes in archetype
tables unless told otherwise (``plain_storage=``, ``set_storage``, ``__ecs_storage__``).

Like esper's, the functions read the current world from a module global (``_w``, which
:func:`switch_world` rebinds), so a name imported with ``from cgvr.ecs.esper import
add_component`` follows a switch too. The per-entity ones run the World's sparse-set fast
path inline (one call each, as esper's: no wrapper around a method call) and hand everything
else to the World's method.
"""

from __future__ import annotations

from typing import Any

from cgvr.ecs.world import _GONE, INDEX_BITS, System, World


class Processor(System):
    """esper's Processor: override ``process(*args)``; ``self.world`` is the World."""

    def process(self, *args: Any, **kwargs: Any) -> None:  # pragma: no cover - abstract
        raise NotImplementedError


def _new_world() -> World:
    return World(plain_storage="sparse")


_worlds: dict[str, World] = {"default": _new_world()}
current_world = "default"
_w: World = _worlds["default"]


def world() -> World:
    """The World of the current context."""
    return _worlds[current_world]


def switch_world(name: str) -> None:
    """Switch to (creating if needed) the world context ``name``."""
    global current_world, _w
    w = _worlds.get(name)
    if w is None:
        w = _worlds[name] = _new_world()
    _w = w
    current_world = name


def list_worlds() -> list[str]:
    return list(_worlds)


def delete_world(name: str) -> None:
    if name == current_world:
        raise PermissionError("The active World context cannot be deleted.")
    del _worlds[name]


# -- the per-entity calls: the World's sparse-set fast path inline, else its method ----------


def create_entity(*components: Any) -> int:
    w = _w
    if w._sstages_live:  # signatures of unobserved sparse object types only (World's path)
        k = len(components)
        if k == 2:
            c0, c1 = components
            sst = w._sstages_live.get((type(c0), type(c1)))
        elif k == 1:
            c0 = components[0]
            sst = w._sstages_live.get((type(c0),))
        else:
            sst = w._sstages_live.get(tuple(map(type, components)))
        if sst is not None:
            free = w._free
            if free:
                idx = free.pop()
                g = w._gen[idx] = -1 - w._gen[idx]
                entity = (g << INDEX_BITS) | idx
            else:
                gen = w._gen
                entity = len(gen)
                gen.append(0)
            w._live.add(entity)
            w._sst_ids.append(entity)
            tick2 = w._tick2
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
            w._dirty = True
            return entity
    return w.create_entity(*components)


def add_component(entity: int, component_instance: Any, type_alias: type | None = None) -> None:
    w = _w
    s = w._sp_live.get(type(component_instance))
    if s is not None and type(entity) is int and entity in w._live and type_alias is None:
        vals = s.vals
        if entity not in vals:
            s.ticks[entity] = w._tick2
        else:  # replaced: a new changed tick, the same added one
            s.ticks[entity] = (s.ticks[entity][0], w._change_tick)
        vals[entity] = component_instance
        s.stale = True
        return
    w.add_component(entity, component_instance, type_alias)


def remove_component(entity: int, component_type: type) -> Any:
    w = _w
    s = w._sp_live.get(component_type)
    if s is not None and type(entity) is int:
        v = s.vals.pop(entity, _GONE)
        if v is not _GONE:  # it was in the set, so it lives (deleting empties its sets)
            s.stale = True
            if w._extra:
                w._extra.pop((entity, component_type), None)
            return v
    return w.remove_component(entity, component_type)


def component_for_entity(entity: int, component_type: type) -> Any:
    w = _w
    s = w._sp_live.get(component_type)
    if s is not None and type(entity) is int and entity in w._live:
        v = s.vals.get(entity, _GONE)
        if v is not _GONE:
            return v
    return w.component_for_entity(entity, component_type)


def has_component(entity: int, component_type: type) -> bool:
    w = _w
    s = w._sp_live.get(component_type)
    if s is not None and type(entity) is int and entity in w._live:
        return entity in s.vals
    return w.has_component(entity, component_type)


def try_component(entity: int, component_type: type) -> Any:
    w = _w
    s = w._sp_live.get(component_type)
    if s is not None and type(entity) is int and entity in w._live:
        return s.vals.get(entity)
    return w.try_component(entity, component_type)


def get_component(component_type: type) -> list[tuple[int, Any]]:
    return _w.get_component(component_type)


def get_components(*component_types: type) -> list[tuple[int, tuple[Any, ...]]]:
    return _w.get_components(*component_types)


def delete_entity(entity: int, immediate: bool = False) -> None:
    _w.delete_entity(entity, immediate)


def entity_exists(entity: int) -> bool:
    return _w.entity_exists(entity)


def try_remove_component(entity: int, component_type: type) -> Any:
    return _w.try_remove_component(entity, component_type)


def has_components(entity: int, *component_types: type) -> bool:
    return _w.has_components(entity, *component_types)


def try_components(entity: int, *component_types: type) -> Any:
    return _w.try_components(entity, *component_types)


def clear_dead_entities() -> None:
    _w.clear_dead_entities()


def clear_database() -> None:
    _w.clear_database()


def process(*args: Any, **kwargs: Any) -> None:
    _w.process(*args, **kwargs)


def get_entities() -> list[int]:
    return _w.get_entities()


def components_for_entity(entity: int) -> tuple[Any, ...]:
    return _w.components_for_entity(entity)


def clear_cache() -> None:
    """esper's cache reset: nothing to do (cgvr's caches follow every change)."""


def add_processor(processor_instance: Any, priority: int = 0) -> None:
    _w.add_system(processor_instance, priority)


def remove_processor(processor_type: type) -> None:
    _w.remove_system(processor_type)


def get_processor(processor_type: type) -> Any:
    return _w.get_system(processor_type)


def timed_process(*args: Any, **kwargs: Any) -> None:
    _w.process(*args, **kwargs)
    process_times.clear()
    process_times.update({k: int(v * 1000) for k, v in _w.system_times.items()})


process_times: dict[str, int] = {}
