"""Component-Entity-System runtime with columnar archetype storage (paper 05, Ehrlich).

Entities are ids, components plain data, systems run over the entities whose components fit
their lock (§2); ``@component`` types live column-wise in NumPy arrays per archetype so a
system can process every matching entity with one vectorized kernel; often-toggled types can
be kept in sparse sets instead (``@component(storage="sparse")``, :mod:`cgvr.ecs.sparse`).
``cgvr.ecs.esper`` is esper's module-level API on top; ``cgvr.ecs.game`` is the paper's Alien
Invasion.
"""

from cgvr.ecs.component import REGISTRY, ComponentRegistry, ComponentView, Vec, component
from cgvr.ecs.errors import (
    ComponentTypeError,
    EcsError,
    MissingComponentError,
    PrefabError,
    StaleEntityError,
)
from cgvr.ecs.prefab import Prefab, PrefabLibrary, load_prefabs
from cgvr.ecs.sparse import storage_of
from cgvr.ecs.world import (
    Batch,
    Columns,
    Entity,
    Query,
    System,
    World,
    entity_generation,
    entity_index,
)

__all__ = [
    "REGISTRY",
    "Batch",
    "Columns",
    "ComponentRegistry",
    "ComponentTypeError",
    "ComponentView",
    "EcsError",
    "Entity",
    "MissingComponentError",
    "Prefab",
    "PrefabError",
    "PrefabLibrary",
    "Query",
    "StaleEntityError",
    "System",
    "Vec",
    "World",
    "component",
    "entity_generation",
    "entity_index",
    "load_prefabs",
    "storage_of",
]
