"""The bouncer: bullets that ricochet off metal about the surface normal and explode on anything else.

Pure data for the projectile toolkit: :class:`components.Bouncing` off metal, up to
``BOUNCES`` times at full speed.
"""

from __future__ import annotations

from pixel_terrain.components import Bouncing, Weapon
from pixel_terrain.systems.game import register_weapon

BOUNCES = 5


def make() -> list[object]:
    return [Weapon(name="bouncer", fire_interval=0.4, muzzle_speed=1600.0, radius=35.0),
            Bouncing(bounces=BOUNCES, off=("metal",), restitution=1.0)]


def register(sandbox) -> None:
    register_weapon(sandbox, "bouncer", make)
