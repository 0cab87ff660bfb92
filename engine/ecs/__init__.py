"""ECS plumbing: deterministic queries, events, the schedule, plugins, resources, the
plugin host (``host``: applying plugins, the registries) and the sandbox's declared
state (``state``: its hash, entity records and its one undo, reaching terrain and pixels
only through their own begin/commit/rollback).  Nothing here knows about physics.

``from pixel_terrain.engine.ecs import query`` is the documented way to iterate entities.
"""

from pixel_terrain.engine.ecs.queries import WorldSnapshot, entity_ids, is_entity_field, query, query_one

__all__ = ["WorldSnapshot", "entity_ids", "is_entity_field", "query", "query_one"]
