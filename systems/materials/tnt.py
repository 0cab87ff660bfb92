"""TNT: a reactive material -- carved TNT sets off a secondary blast.

Static TNT is soft (blasts take all of it).  :func:`react_tnt` reads the explosion
events (``engine.ecs.events.EXPLOSION``; every blast emits one, whatever caused it) and,
for each blast that carved TNT cells, queues a secondary blast at the centre of the
carved TNT, its radius growing with the square root of the TNT carved (a bigger
charge, a bigger blast).  Queued blasts are carved in the next step's explode phase,
so a chain of TNT goes off link by link, one step apart, through the same path as any
other explosion -- and it ends, since every link carves TNT that is then gone.  No
private state is touched: the system reads events and calls ``queue_explosion``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from pixel_terrain.engine.ecs.events import EXPLOSION
from pixel_terrain.engine.world.materials import pack_bgra
from pixel_terrain.engine.limits import MAX_RADIUS
from pixel_terrain.engine.ecs.schedule import EXPLOSION_REACTIONS, Phase, system

if TYPE_CHECKING:
    from pixel_terrain.engine.sandbox import Sandbox

NAME = "tnt"
PALETTE = (pack_bgra(200, 40, 36), pack_bgra(184, 30, 28), pack_bgra(214, 60, 48))
PROPERTIES = dict(stickiness=1500.0, bounciness=0.3, strength=0.0)
#: px of secondary-blast radius per sqrt(cell of TNT carved): 16 cells -> 24 px.
RADIUS_PER_ROOT_CELL = 6.0
MIN_RADIUS = 6.0
DEBRIS_SPEED = 900.0


def secondary_radius(cells: int) -> float:
    """The radius of the blast ``cells`` carved TNT cells set off."""
    return min(MAX_RADIUS, max(MIN_RADIUS, RADIUS_PER_ROOT_CELL * math.sqrt(cells)))


@system(phase=Phase.EXPLODE, reads=(EXPLOSION,), emits=("explosions",), in_sets=(EXPLOSION_REACTIONS,))
def react_tnt(sb: "Sandbox") -> None:
    """Every blast that carved TNT queues a secondary blast at the carved TNT's centre."""
    for event in sb.events.read(EXPLOSION, "tnt"):
        cells = event["carved"].get(NAME, 0)
        if cells:
            cx, cy = event["centroids"][NAME]
            sb.queue_explosion(cx, cy, secondary_radius(cells), debris_speed=DEBRIS_SPEED)


def register(sandbox: "Sandbox") -> None:
    """Add TNT to the material table and its reaction to the schedule."""
    sandbox.materials.add(NAME, PALETTE, **PROPERTIES)
    sandbox.add_system(react_tnt)
