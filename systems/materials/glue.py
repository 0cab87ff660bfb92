"""Glue (material id 6): everything sticks to it.

Static glue has ``surface_stickiness = math.inf``: any pixel that hits it sticks, at
any speed, where on dirt it would bounce.  Sprayed glue pixels have ``stickiness =
math.inf``: they stick to any surface that has no rule of its own (a surface rule,
such as rubber's, still decides for hits on that surface).  Glue is soft: blasts
leave 20 % of it.  No system is needed.
"""

from __future__ import annotations

import math

from pixel_terrain.engine.materials import Material, pack_bgra

GLUE_ID = 6

MATERIAL = Material(
    GLUE_ID, "glue",
    (pack_bgra(236, 228, 160), pack_bgra(226, 216, 146), pack_bgra(244, 238, 178)),
    stickiness=math.inf, bounciness=0.0, strength=0.2,
    surface_stickiness=math.inf,
)


def register(sandbox) -> None:
    """Add glue to ``sandbox.materials``."""
    from pixel_terrain.systems.materials import install_material
    install_material(sandbox, MATERIAL)
