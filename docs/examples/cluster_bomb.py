"""A weapon plugin: a lobbed bomb that bursts into bomblets where it lands."""

from dataclasses import dataclass

import esper

from pixel_terrain.components import Bullet, Position, PreviousPosition, Weapon
from pixel_terrain.engine.ecs import query
from pixel_terrain.engine.raycast import raycast_first_hit_scalar
from pixel_terrain.engine.schedule import Phase, system
from pixel_terrain.systems.game import bullet_escaped, fire_bullet, register_weapon


@dataclass(slots=True)
class Cluster:
    """Bullet trait: on impact, burst into `bomblets` small bullets."""

    bullet_trait = True  # copied from the weapon entity onto every bullet it fires
    bomblets: int = 6
    bomblet_speed: float = 500.0


@system(phase=Phase.COLLIDE, reads=("terrain",), writes=("cluster_bombs", "bullets"),
        emits=("explosions",), after=("collide_bullets",))
def burst_clusters(sb) -> None:
    t = sb.terrain
    for entity, (bullet, cluster, pos, prev) in query(Bullet, Cluster, Position,
                                                                      PreviousPosition):
        hit = raycast_first_hit_scalar(t.material, t.width, t.height, int(prev.x), int(prev.y),
                                       int(pos.x), int(pos.y))
        if hit is None:
            if bullet_escaped(sb, pos):
                esper.delete_entity(entity, immediate=True)
            continue
        _, hx, hy, px, py = hit
        sb.queue_explosion(hx + 0.5, hy + 0.5, bullet.radius, debris_speed=bullet.debris_speed)
        for k in range(cluster.bomblets):  # a fan of bomblets thrown up from the last free cell
            vx = cluster.bomblet_speed * (k / (cluster.bomblets - 1) * 2 - 1)
            fire_bullet(sb, px + 0.5, py + 0.5, vx, -cluster.bomblet_speed, radius=10.0)
        esper.delete_entity(entity, immediate=True)


def register(sandbox) -> None:
    sandbox.register_component(Cluster, access="cluster_bombs")
    register_weapon(sandbox, "cluster bomb",
                    lambda: [Weapon(name="cluster bomb", fire_interval=1.0, muzzle_speed=900.0,
                                    radius=25.0), Cluster()],
                    takes_over_collision=(Cluster,))
    sandbox.add_system(burst_clusters)
