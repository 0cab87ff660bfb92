"""The shipped weapons, each a plugin: ``Sandbox(plugins=[physics_plugin, game_plugin, rifle, ...])``.

A weapon plugin is a module with ``register(sandbox)`` that calls
:func:`systems.game.register_weapon` with a factory of the weapon entity's
components: a :class:`components.Weapon` plus any bullet traits -- data that the
projectile toolkit (:mod:`systems.projectiles`) acts on, so no weapon brings a system
of its own.  Players spawned afterwards carry every registered weapon in registration
order; ``Intent.switch`` (mouse wheel, Q/E) picks the one in hand.
"""

from pixel_terrain.systems.weapons import bouncer, cluster_bomb, grenade, penetrator, rifle, shotgun

ALL_WEAPON_PLUGINS = (rifle, shotgun, penetrator, bouncer, grenade, cluster_bomb)

__all__ = ["ALL_WEAPON_PLUGINS", "bouncer", "cluster_bomb", "grenade", "penetrator", "rifle", "shotgun"]
