"""Water: a liquid that levels out (its id is assigned by the material table).

Flow is a material's ``repose`` (``engine.kernels.settle``): water's is the shallowest
the grid holds, 7° (one cell of step per eight columns), so a deposited drop spreads
up to eight cells sideways every settle pass until its surface is level within a
cell per eight columns.  A repose below ``MIN_REPOSE`` (6.71°) would need a longer
reach than the settle pass looks, and is refused with a ``ValueError``.  Sprayed
water sticks at any speed (a splash does not bounce) and a blast carves all of it.
No system is needed: the rule runs on every kernel path because it is data.
"""

from __future__ import annotations

import math

from pixel_terrain.engine.world.materials import pack_bgra

NAME = "water"
PALETTE = (pack_bgra(48, 110, 200), pack_bgra(40, 100, 190), pack_bgra(58, 122, 212))
PROPERTIES = dict(stickiness=math.inf, bounciness=0.0, strength=0.0, repose=7.0)


def register(sandbox) -> None:
    """Add water to ``sandbox.materials`` (the table assigns its id)."""
    sandbox.materials.add(NAME, PALETTE, **PROPERTIES)
