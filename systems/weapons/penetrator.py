"""The penetrator: a bullet that bores through ``DEPTH`` solid pixels, then explodes.

Pure data for the projectile toolkit: :class:`components.Penetrating` on its bullets.
"""

from __future__ import annotations

from pixel_terrain.components import Penetrating, Weapon
from pixel_terrain.systems.game import register_weapon

DEPTH = 40


def make() -> list[object]:
    return [Weapon(name="penetrator", fire_interval=0.5, muzzle_speed=2200.0, radius=30.0),
            Penetrating(depth=DEPTH)]


def register(sandbox) -> None:
    register_weapon(sandbox, "penetrator", make)
