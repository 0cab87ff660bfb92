"""The explosive rifle: the seed demo's left click (150 ms, 2000 px/s, radius 60)."""

from __future__ import annotations

from pixel_terrain.components import Weapon
from pixel_terrain.systems.game import register_weapon


def make() -> list[object]:
    return [Weapon(name="rifle", fire_interval=0.150, muzzle_speed=2000.0, radius=60.0)]


def register(sandbox) -> None:
    register_weapon(sandbox, "rifle", make)
