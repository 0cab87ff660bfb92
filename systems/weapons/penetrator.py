"""The penetrator: a bullet that bores through ``depth`` solid pixels, then explodes.

Its bullets carry :class:`components.Penetrating`; :func:`collide_penetrating` walks
each step's Bresenham ray, spends one unit of depth per solid cell it passes, and
queues the explosion at the first solid cell it meets with no depth left.
"""

from __future__ import annotations

import math

import esper
import numpy as np

from pixel_terrain.components import Bullet, Penetrating, Position, PreviousPosition, Weapon
from pixel_terrain.engine.ecs import query
from pixel_terrain.engine.raycast import bresenham_points
from pixel_terrain.engine.schedule import BULLET_COLLISION, Phase, system
from pixel_terrain.systems.game import bullet_escaped, register_weapon

DEPTH = 40


def make() -> list[object]:
    return [Weapon(name="penetrator", fire_interval=0.5, muzzle_speed=2200.0, radius=30.0),
            Penetrating(depth=DEPTH)]


@system(phase=Phase.COLLIDE, reads=("terrain", "bullets"), writes=("penetrating_bullets",),
        emits=("explosions", "bullet_hits"), in_sets=(BULLET_COLLISION,))
def collide_penetrating(sb) -> None:
    """Spend depth on solid cells along the path; explode when none is left."""
    terrain = sb.terrain
    for entity, (bullet, trait, position, previous) in query(Bullet, Penetrating, Position,
                                                                             PreviousPosition):
        _, _, xs, ys = bresenham_points(np.array([math.floor(previous.x)]), np.array([math.floor(previous.y)]),
                                        np.array([math.floor(position.x)]), np.array([math.floor(position.y)]))
        # Point 0 is where the last step ended: already counted then (or the muzzle).
        xs, ys = xs[1:], ys[1:]
        solid = np.flatnonzero(terrain.are_solid(xs, ys))
        if len(solid) > trait.depth:
            cell = solid[trait.depth]
            hit_x, hit_y = int(xs[cell]), int(ys[cell])
            sb.queue_explosion(hit_x + 0.5, hit_y + 0.5, bullet.radius, debris_speed=bullet.debris_speed)
            sb.resource("bullet_hits").append((hit_x, hit_y))
            esper.delete_entity(entity, immediate=True)
            continue
        trait.depth -= len(solid)
        if bullet_escaped(sb, position):
            esper.delete_entity(entity, immediate=True)


def register(sandbox) -> None:
    sandbox.register_component(Penetrating, access="penetrating_bullets")
    register_weapon(sandbox, "penetrator", make, takes_over_collision=(Penetrating,))
    sandbox.add_system(collide_penetrating)
