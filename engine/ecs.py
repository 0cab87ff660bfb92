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
