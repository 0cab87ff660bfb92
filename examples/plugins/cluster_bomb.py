"""A weapon plugin: a lobbed bomb that bursts into bomblets where it lands."""

from dataclasses import dataclass

import esper

from pixel_terrain.components import Bullet, Position, PreviousPosition, Weapon
from pixel_terrain.engine.ecs import query
from pixel_terrain.engine.raycast import raycast_first_hit_scalar
from pixel_terrain.engine.schedule import BULLET_COLLISION, Phase, system
from pixel_terrain.systems.game import bullet_escaped, fire_bullet, register_weapon


@dataclass(slots=True)
class Cluster:
    """Bullet trait: on impact, burst into `bomblets` small bullets."""

    bullet_trait = True  # copied from the weapon entity onto every bullet it fires
    bomblets: int = 6
    bomblet_speed: float = 500.0


@system(phase=Phase.COLLIDE, reads=("terrain", "bullets"), writes=("cluster_bombs", "cluster_bursts"),
        emits=("explosions",), in_sets=(BULLET_COLLISION,))
def burst_clusters(sb) -> None:
    """A cluster bomb that hits explodes and leaves a burst (bomblets fly from the respond phase)."""
    t = sb.terrain
    for entity, (bullet, cluster, pos, prev) in query(Bullet, Cluster, Position, PreviousPosition):
        hit = raycast_first_hit_scalar(t.material, t.width, t.height, int(prev.x), int(prev.y),
                                       int(pos.x), int(pos.y))
        if hit is None:
            if bullet_escaped(sb, pos):
                esper.delete_entity(entity, immediate=True)
            continue
        _, hx, hy, px, py = hit
        sb.queue_explosion(hx + 0.5, hy + 0.5, bullet.radius, debris_speed=bullet.debris_speed)
        sb.resource("cluster_bursts").append([px + 0.5, py + 0.5, cluster.bomblets, cluster.bomblet_speed])
        esper.delete_entity(entity, immediate=True)


@system(phase=Phase.RESPOND, writes=("cluster_bursts", "bullets"))
def throw_bomblets(sb) -> None:
    """Each burst throws a fan of bomblets up from the last free cell."""
    for x, y, count, speed in sb.resource("cluster_bursts"):
        for k in range(count):
            vx = speed * (k / (count - 1) * 2 - 1)
            fire_bullet(sb, x, y, vx, -speed, radius=10.0)
    sb.resource("cluster_bursts").clear()


def make() -> list:
    return [Weapon(name="cluster bomb", fire_interval=1.0, muzzle_speed=900.0, radius=25.0), Cluster()]


def register(sandbox) -> None:
    sandbox.register_component(Cluster, access="cluster_bombs")
    sandbox.add_resource("cluster_bursts", [])  # saved and hashed: bursts wait for the respond phase
    register_weapon(sandbox, "cluster bomb", make, takes_over_collision=(Cluster,))
    sandbox.add_system(burst_clusters)
    sandbox.add_system(throw_bomblets)
