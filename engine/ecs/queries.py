"""Deterministic esper queries.

esper answers a query by iterating Python sets of entity ids, whose order depends on
the set's history (insertions, deletions, resizes).  Two worlds holding the same
entities -- say a game and its copy loaded from a save -- can therefore visit them in
different orders, and order decides which bullet's explosion is queued first.  Every
system that iterates entities uses these instead: results sorted by entity id.

:class:`WorldSnapshot` records a world's entities and components so that a failed
step can be undone (see :mod:`engine.ecs.transaction`), and :class:`WorldBlock` makes a
sandbox's esper world current for a block (``Sandbox.world``).
"""

from __future__ import annotations

import dataclasses
import threading
from operator import itemgetter
from typing import Any

import esper
import numpy as np

from pixel_terrain.engine.ecs.transaction import interrupts_held

_BY_ENTITY = itemgetter(0)

#: Held while a sandbox's esper world is current (see :class:`WorldBlock`): esper's
#: current world is process-global, so threads take turns with it.
ESPER_WORLD_LOCK = threading.RLock()


class WorldBlock:
    """``with WorldBlock(name):`` -- esper's world ``name`` current for the block, the
    one before it restored after, :data:`ESPER_WORLD_LOCK` held throughout (one
    thread's nested blocks go on; other threads wait their turn).

    A class rather than a generator, so that nothing is left suspended holding the lock:
    taking the lock and switching, and switching back and giving it up, each happen with
    Ctrl-C held, and an interrupt delivered as the first hold ends leaves as it came.  (A
    generator interrupted inside ``contextlib`` stayed suspended with the lock until the
    garbage collector closed it -- in whichever thread it ran, which cannot release
    another thread's lock: the next thread to step waited for ever.)
    """

    __slots__ = ("name", "previous")

    def __init__(self, name: str) -> None:
        self.name = name
        self.previous = "default"

    def __enter__(self) -> None:
        entered = False
        try:
            with interrupts_held():
                ESPER_WORLD_LOCK.acquire()
                try:
                    self.previous = esper.current_world
                    esper.switch_world(self.name)  # (esper swaps its globals one by one)
                except BaseException:
                    ESPER_WORLD_LOCK.release()
                    raise
                entered = True
        except BaseException:
            if entered:  # an interrupt held meanwhile, delivered as the hold ended
                self.__exit__()
            raise

    def __exit__(self, *exc: object) -> None:
        try:
            with interrupts_held():
                esper.switch_world(self.previous)
        finally:
            ESPER_WORLD_LOCK.release()  # (whatever the switch or the hold's end raised)


def query(*kinds: type) -> list[tuple[int, Any]]:
    """``esper.get_components(*kinds)`` -- ``(entity, [components])`` -- by entity id."""
    return sorted(esper.get_components(*kinds), key=_BY_ENTITY)


def components_of(entity: int) -> tuple[object, ...]:
    """``esper.components_for_entity(entity)``, typed (esper's own signature leaves the
    component type unbound)."""
    return esper.components_for_entity(entity)


def query_one(kind: type) -> list[tuple[int, Any]]:
    """``esper.get_component(kind)`` -- ``(entity, component)`` -- by entity id."""
    return sorted(esper.get_component(kind), key=_BY_ENTITY)


# ------------------------------------------------------------ entity references
#: ``dataclasses.field(metadata=ENTITY_REF)`` marks a component field that holds an
#: entity id (or a list of them): saving keeps it, hashing replaces it by the entity's
#: rank, so two worlds whose ids differ only in the gaps hash the same.
ENTITY_REF = {"pixel_terrain.entity": True}

#: The value of an entity reference that names no entity (a weapon nobody holds, an
#: empty slot).  esper's ids start at 1, so it is never a real id; saves write it and
#: loads accept it, and the hash sees it as it sees a dead entity's id.
NO_ENTITY = -1


def check_entity_ref(where: str, value: object, highest: int) -> int:
    """``value`` as an entity reference: :data:`NO_ENTITY` or an id in ``0..highest``;
    ``ValueError`` naming ``where`` otherwise (the one check saves and loads share)."""
    if isinstance(value, bool) or not isinstance(value, int) or not (value == NO_ENTITY or 0 <= value <= highest):
        raise ValueError(f"{where} must be an entity id in 0..{highest} or NO_ENTITY ({NO_ENTITY}), got {value!r}")
    return int(value)


def is_entity_field(f: Any) -> bool:
    return bool(f.metadata.get("pixel_terrain.entity"))


def entity_ids() -> list[int]:
    """Every living entity of the current world, in id order."""
    return sorted(esper.get_entities())


# ------------------------------------------------------------------ snapshots
# esper has no public way to give a deleted entity its id back, which undoing a step
# may need.  Through its public API a world can be rebuilt with the very same ids:
# clear it (the id counter starts again at 1) and create entities up to the highest id
# anyone names, deleting the placeholders for the gaps -- the loader of saves does the
# same.  Undo uses that only when entities came or went during the step.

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
    they hold, and controllers, are not copied.  Only esper's public API is used.
    """

    __slots__ = ("entities",)

    def __init__(self) -> None:
        self.entities = {entity: tuple((type(component), component, _fields_of(component))
                                       for component in components_of(entity))
                         for entity in esper.get_entities()}

    def _unchanged_membership(self) -> bool:
        """Whether the same entities hold the same component objects, in the same order."""
        living = list(esper.get_entities())
        if living != list(self.entities):
            return False
        return all(tuple(map(id, esper.components_for_entity(entity))) ==
                   tuple(id(component) for _, component, _ in components)
                   for entity, components in self.entities.items())

    def restore(self) -> None:
        for components in self.entities.values():
            for _, component, saved in components:
                _restore_fields(component, saved)
        if self._unchanged_membership():
            return
        # Entities or components came or went: rebuild the world with the old ids and
        # the old order, recreating ids up to the highest one alive or named by an
        # entity field, so an id a component still names is never reborn as another.
        highest = max(self.entities, default=0)
        for components in self.entities.values():
            for _, component, _ in components:
                highest = max(highest, _highest_reference(component))
        alive = set(self.entities)
        esper.clear_database()
        for expected in range(1, highest + 1):
            created = esper.create_entity()
            if created != expected:  # pragma: no cover - esper's id scheme changed
                raise RuntimeError(f"esper gave entity id {created}, expected {expected}: cannot undo the step")
            if created not in alive:
                esper.delete_entity(created, immediate=True)
        for entity, components in self.entities.items():
            for kind, component, _ in components:
                esper.add_component(entity, component, type_alias=kind)
        esper.clear_cache()


def _highest_reference(component: object) -> int:
    """The highest entity id an entity field of ``component`` names (0 if none)."""
    if not dataclasses.is_dataclass(component):
        return 0
    highest = 0
    for f in dataclasses.fields(component):
        if is_entity_field(f):
            value = getattr(component, f.name)
            for ref in (value if isinstance(value, (list, tuple)) else (value,)):
                if isinstance(ref, int) and not isinstance(ref, bool):
                    highest = max(highest, ref)
    return highest
