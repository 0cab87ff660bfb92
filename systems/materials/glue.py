"""Glue: everything sticks to it (its id is assigned by the material table).

Static glue has ``surface_stickiness = math.inf``: any pixel that hits it sticks, at
any speed, where on dirt it would bounce.  Sprayed glue pixels have ``stickiness =
math.inf``: they stick to any surface that has no rule of its own (a surface rule,
such as rubber's, still decides for hits on that surface).  Glue is soft: blasts
leave 20 % of it.  No system is needed.
"""

from __future__ import annotations

import math

from pixel_terrain.engine.world.materials import pack_bgra

NAME = "glue"
PALETTE = (pack_bgra(236, 228, 160), pack_bgra(226, 216, 146), pack_bgra(244, 238, 178))
PROPERTIES = dict(stickiness=math.inf, bounciness=0.0, strength=0.2, surface_stickiness=math.inf)


def register(sandbox) -> None:
    """Add glue to ``sandbox.materials`` (the table assigns its id)."""
    sandbox.materials.add(NAME, PALETTE, **PROPERTIES)
