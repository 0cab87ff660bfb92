"""ECS plumbing: deterministic queries, events, the schedule, plugins, resources and the
step transaction.  Nothing here knows about terrain or physics.

``from pixel_terrain.engine.ecs import query`` is the documented way to iterate entities.
"""

from pixel_terrain.engine.ecs.queries import WorldSnapshot, entity_ids, is_entity_field, query, query_one

__all__ = ["WorldSnapshot", "entity_ids", "is_entity_field", "query", "query_one"]
