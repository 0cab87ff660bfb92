"""The cluster bomb: a lobbed bomb that bursts where it lands and throws six bomblets.

Pure data for the projectile toolkit: :class:`components.Splitting` -- the bomb's own
blast (radius 25) plus ``BOMBLETS`` bomblets in a fan around straight up, each a plain
bullet that explodes (radius 10) where it lands.
"""

from __future__ import annotations

from pixel_terrain.components import Splitting, Weapon
from pixel_terrain.systems.game import register_weapon

BOMBLETS = 6
BOMBLET_RADIUS = 10.0


def make() -> list[object]:
    return [Weapon(name="cluster bomb", fire_interval=1.0, muzzle_speed=900.0, radius=25.0),
            Splitting(parts=BOMBLETS, speed=350.0, radius=BOMBLET_RADIUS, fan=2.0)]


def register(sandbox) -> None:
    register_weapon(sandbox, "cluster_bomb", make)  # the name scenes list; the HUD shows Weapon.name
