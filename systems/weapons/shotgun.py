"""The shotgun: several pellets per shot with spread, small blasts, a two-shell magazine."""

from __future__ import annotations

from pixel_terrain.components import Weapon
from pixel_terrain.systems.game import register_weapon

PELLETS = 7


def make() -> list[object]:
    return [Weapon(name="shotgun", fire_interval=0.6, muzzle_speed=1800.0, radius=12.0, pellets=PELLETS,
                   spread=0.12, magazine=2, reload_time=1.5)]


def register(sandbox) -> None:
    register_weapon(sandbox, "shotgun", make)
