"""esper components of game objects: players, bullets, weapons and what they share.

Moving terrain pixels are *not* entities: there can be hundreds of thousands of
them, so they live as numpy columns in :class:`engine.world.pixels.PixelStore`.  esper
holds the few game objects, each a plain dataclass component on an entity of the
Sandbox's own world.  Defaults are the seed demo's constants.

Every component checks its numbers when it is made (``__post_init__``): a value
that is not finite, of the wrong type or out of range raises ``ValueError`` naming
the component and the field, so bad input stops where it enters instead of
failing a system mid-step.  Systems write these fields every step, so later
assignments are not re-checked; :func:`check_intent` re-checks an intent when a
controller hands it over.

The components live in modules by subject (``motion``, ``players``, ``weapons``; the
field checks in ``fields``); every name also imports from ``pixel_terrain.components``.
"""

from pixel_terrain.components.fields import entity_field, flag_field, int_field, name_field, real_field
from pixel_terrain.components.motion import Position, PreviousPosition, Velocity
from pixel_terrain.components.players import MAX_CLIMB_SLOPE, Controlled, Intent, IntentSource, Player, check_intent
from pixel_terrain.components.weapons import (EVERY_MATERIAL, SURFACE, Arsenal, Bouncing, Bullet, Fuse, HeldBy,
                                              Penetrating, Splitting, Sprayer, Weapon)

__all__ = [
    "Arsenal",
    "Bouncing",
    "Bullet",
    "Controlled",
    "EVERY_MATERIAL",
    "Fuse",
    "HeldBy",
    "Intent",
    "IntentSource",
    "MAX_CLIMB_SLOPE",
    "Penetrating",
    "Player",
    "Position",
    "PreviousPosition",
    "SURFACE",
    "Splitting",
    "Sprayer",
    "Velocity",
    "Weapon",
    "check_intent",
    "entity_field",
    "flag_field",
    "int_field",
    "name_field",
    "real_field",
]
