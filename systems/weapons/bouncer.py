"""The bouncer: bullets that ricochet off metal about the surface normal and explode on anything else.

Its bullets carry :class:`components.Bouncing`; :func:`collide_bouncing` raycasts
each step; on metal (or whatever ``off_material`` names) with bounces left the
bullet is put back on the last empty cell and its velocity reflected about the
terrain normal there, up to ``bounces`` times; any other hit explodes.
"""

from __future__ import annotations

import math

import esper

from pixel_terrain.components import Bouncing, Bullet, Position, PreviousPosition, Velocity, Weapon
from pixel_terrain.engine.ecs import query
from pixel_terrain.engine.raycast import raycast_first_hit_scalar
from pixel_terrain.engine.schedule import BULLET_COLLISION, Phase, system
from pixel_terrain.systems.game import bullet_escaped, register_weapon

BOUNCES = 5


def make() -> list[object]:
    return [Weapon(name="bouncer", fire_interval=0.4, muzzle_speed=1600.0, radius=35.0),
            Bouncing(bounces=BOUNCES, off_material="metal")]


@system(phase=Phase.COLLIDE, reads=("terrain", "bullets", "materials"), writes=("bouncing_bullets",),
        emits=("explosions", "bullet_hits", "bullet_bounces"), in_sets=(BULLET_COLLISION,))
def collide_bouncing(sb) -> None:
    """Reflect off the bounce material, explode on anything else."""
    terrain = sb.terrain
    w, h = terrain.width, terrain.height
    for entity, (bullet, trait, position, previous, velocity) in query(
            Bullet, Bouncing, Position, PreviousPosition, Velocity):
        found = raycast_first_hit_scalar(terrain.material, w, h, math.floor(previous.x), math.floor(previous.y),
                                         math.floor(position.x), math.floor(position.y))
        if found is None:
            if bullet_escaped(sb, position):
                esper.delete_entity(entity, immediate=True)
            continue
        step, hit_x, hit_y, prev_x, prev_y = found
        bounce_id = sb.materials.resolve(trait.off_material, "off_material")
        if terrain.material[hit_x + hit_y * w] == bounce_id and trait.bounces > 0 and step > 0:
            nx, ny = terrain.normal(hit_x, hit_y, sb.normal_radius)
            dot = velocity.vx * nx + velocity.vy * ny
            if dot < 0:
                velocity.vx -= 2 * dot * nx
                velocity.vy -= 2 * dot * ny
            velocity.vx *= trait.restitution
            velocity.vy *= trait.restitution
            position.x, position.y = prev_x + 0.5, prev_y + 0.5
            previous.x, previous.y = position.x, position.y
            trait.bounces -= 1
            sb.resource("bullet_bounces").append((hit_x, hit_y))
            continue
        sb.queue_explosion(hit_x + 0.5, hit_y + 0.5, bullet.radius, debris_speed=bullet.debris_speed)
        sb.resource("bullet_hits").append((hit_x, hit_y))
        esper.delete_entity(entity, immediate=True)


def register(sandbox) -> None:
    sandbox.add_resource("bullet_bounces", [], hashed=False)
    sandbox.register_component(Bouncing, access="bouncing_bullets")
    register_weapon(sandbox, "bouncer", make, takes_over_collision=(Bouncing,))
    sandbox.add_system(collide_bouncing)
