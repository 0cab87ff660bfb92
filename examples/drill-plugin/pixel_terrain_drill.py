"""The drill: a weapon plugin in its own distribution.

Its bullets bore through 80 solid pixels, then burst and throw four bomblets.  It is data for
the projectile toolkit only (no system of its own): a ``Weapon`` and two bullet traits.
Installed, the entry point ``drill`` in the ``pixel_terrain.plugins`` group names this module,
so a scene may list ``weapons = ["drill"]`` and a save that used it loads without being told.
"""

from pixel_terrain.components import Penetrating, Splitting, Weapon
from pixel_terrain.systems.game import register_weapon

DEPTH = 80  # solid pixels a drill bullet bores through before it bursts


def make() -> list[object]:
    """The drill's weapon entity: the weapon and the traits every bullet it fires carries."""
    return [Weapon(name="drill", fire_interval=0.8, muzzle_speed=1800.0, radius=24.0),
            Penetrating(depth=DEPTH), Splitting(parts=4, speed=350.0, radius=10.0)]


def register(sandbox) -> None:
    """Plugin entry: register the drill with the game layer (``game_plugin`` must be applied)."""
    register_weapon(sandbox, "drill", make)
