"""The grenade: lobbed, bounces off every material losing half its speed, bursts after a 2 s fuse.

Pure data for the projectile toolkit: :class:`components.Bouncing` off ``"*"``
(every material, no limit) and a :class:`components.Fuse`.
"""

from __future__ import annotations

from pixel_terrain.components import EVERY_MATERIAL, Bouncing, Fuse, Weapon
from pixel_terrain.systems.game import register_weapon

FUSE = 2.0          # s
RESTITUTION = 0.5


def make() -> list[object]:
    return [Weapon(name="grenade", fire_interval=0.8, muzzle_speed=700.0, radius=45.0),
            Bouncing(bounces=None, off=(EVERY_MATERIAL,), restitution=RESTITUTION),
            Fuse(seconds=FUSE)]


def register(sandbox) -> None:
    register_weapon(sandbox, "grenade", make)
