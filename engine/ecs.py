"""Deterministic esper queries.

esper answers a query by iterating Python sets of entity ids, whose order depends on
the set's history (insertions, deletions, resizes).  Two worlds holding the same
entities -- say a game and its copy loaded from a save -- can therefore visit them in
different orders, and order decides which bullet's explosion is queued first.  Every
system that iterates entities uses these instead: results sorted by entity id.

:class:`WorldSnapshot` records a world's entities and components so that a failed
step can be undone (see :mod:`engine.transaction`).
"""

from __future__ import annotations

import itertools
from operator import itemgetter
from typing import Any

import esper
import numpy as np

_BY_ENTITY = itemgetter(0)


def query(*kinds: type) -> list[tuple[int, Any]]:
    """``esper.get_components(*kinds)`` -- ``(entity, [components])`` -- by entity id."""
    return sorted(esper.get_components(*kinds), key=_BY_ENTITY)


def query_one(kind: type) -> list[tuple[int, Any]]:
    """``esper.get_component(kind)`` -- ``(entity, component)`` -- by entity id."""
    return sorted(esper.get_component(kind), key=_BY_ENTITY)


# ------------------------------------------------------------------ snapshots
# esper has no public way to give a deleted entity its id back or to read and set
# the next id, which undoing a step needs; this section is the one place that
# touches esper's per-world tables (``_entities``, ``_dead_entities``,
# ``_entity_count``) directly, always of the current world.

_CONTAINERS = (list, dict, set, bytearray)
_FIELD_NAMES: dict[type, tuple[str, ...] | None] = {}


def _field_names(kind: type) -> tuple[str, ...] | None:
    """Attribute names of a ``__slots__`` class (None for ``__dict__`` classes and
    immutable ones, which have nothing to restore beyond their ``__dict__``)."""
    if kind not in _FIELD_NAMES:
        names: list[str] = []
        for klass in kind.__mro__:
            slots = klass.__dict__.get("__slots__", ())
            for name in (slots,) if isinstance(slots, str) else slots:
                if name not in ("__dict__", "__weakref__") and name not in names:
                    names.append(name)
        _FIELD_NAMES[kind] = tuple(names) if names else None
    return _FIELD_NAMES[kind]


def _copy_container(value: Any) -> Any:
    return value.copy() if isinstance(value, _CONTAINERS) or isinstance(value, np.ndarray) else None


def _fields_of(component: object) -> tuple[tuple[str, Any, Any], ...]:
    """(name, value, shallow copy of the value if it is a container) per attribute."""
    state = getattr(component, "__dict__", None)
    items: list[tuple[str, Any]] = list(state.items()) if state is not None else []
    for name in _field_names(type(component)) or ():
        if hasattr(component, name):
            items.append((name, getattr(component, name)))
    return tuple((name, value, _copy_container(value)) for name, value in items)


def _restore_fields(component: object, saved: tuple[tuple[str, Any, Any], ...]) -> None:
    state = getattr(component, "__dict__", None)
    if state is not None:
        state.clear()  # attributes added since the snapshot go
    for name, value, contents in saved:
        object.__setattr__(component, name, value)  # frozen dataclasses too
        if contents is None:
            continue
        if isinstance(value, np.ndarray):
            value[...] = contents
        elif isinstance(value, (list, bytearray)):
            value[:] = contents
        else:
            value.clear()
            value.update(contents)


class WorldSnapshot:
    """Every entity of the current esper world with its components' attribute values.

    :meth:`restore` puts the world back: entities created since are deleted, deleted
    ones come back under their ids, and every component object (the same objects, so
    references held elsewhere stay valid) gets its attribute values back.  Containers
    held in attributes (lists, dicts, sets, numpy arrays) are restored one level deep; the objects
    they hold, and controllers, are not copied.
    """

    __slots__ = ("entities", "dead", "next_id")

    def __init__(self) -> None:
        table = esper._entities
        self.entities = {entity: tuple((kind, component, _fields_of(component))
                                       for kind, component in components.items())
                         for entity, components in table.items()}
        self.dead = set(esper._dead_entities)
        self.next_id = _peek_count(esper._entity_count)

    def restore(self) -> None:
        table = esper._entities
        for entity in [e for e in table if e not in self.entities]:
            esper.delete_entity(entity, immediate=True)
        for entity, components in self.entities.items():
            if entity not in table:
                table[entity] = {}
            current = table[entity]
            kinds = {kind for kind, _, _ in components}
            for kind in [k for k in current if k not in kinds]:
                esper.remove_component(entity, kind)
            for kind, component, saved in components:
                _restore_fields(component, saved)
                if current.get(kind) is not component:
                    esper.add_component(entity, component, type_alias=kind)
        # Entities and their components back in their old order too: anything that
        # iterates the world (a state hash, a save) sees exactly the old world.
        for entity, components in self.entities.items():
            current = table.pop(entity)
            current_items = [(kind, current[kind]) for kind, _, _ in components]
            current.clear()
            current.update(current_items)
            table[entity] = current
        esper._dead_entities.clear()
        esper._dead_entities.update(self.dead)
        esper._entity_count = itertools.count(self.next_id)
        esper.clear_cache()


def _peek_count(counter: "itertools.count[int]") -> int:
    """The next value of an ``itertools.count`` without consuming it (``count(7)`` → 7)."""
    return int(repr(counter)[len("count("):-1])
