"""Deterministic esper queries.

esper answers a query by iterating Python sets of entity ids, whose order depends on
the set's history (insertions, deletions, resizes).  Two worlds holding the same
entities -- say a game and its copy loaded from a save -- can therefore visit them in
different orders, and order decides which bullet's explosion is queued first.  Every
system that iterates entities uses these instead: results sorted by entity id.
"""

from __future__ import annotations

from operator import itemgetter
from typing import Any

import esper

_BY_ENTITY = itemgetter(0)


def query(*kinds: type) -> list[tuple[int, Any]]:
    """``esper.get_components(*kinds)`` -- ``(entity, [components])`` -- by entity id."""
    return sorted(esper.get_components(*kinds), key=_BY_ENTITY)


def query_one(kind: type) -> list[tuple[int, Any]]:
    """``esper.get_component(kind)`` -- ``(entity, component)`` -- by entity id."""
    return sorted(esper.get_component(kind), key=_BY_ENTITY)


# ------------------------------------------------------------ entity references
#: ``dataclasses.field(metadata=ENTITY_REF)`` marks a component field that holds an
#: entity id (or a list of them): saving keeps it, hashing replaces it by the entity's
#: rank, so two worlds whose ids differ only in the gaps hash the same.
ENTITY_REF = {"pixel_terrain.entity": True}


def is_entity_field(f: Any) -> bool:
    return bool(f.metadata.get("pixel_terrain.entity"))


def entity_ids() -> list[int]:
    """Every living entity of the current world, in id order."""
    return sorted(esper.get_entities())
