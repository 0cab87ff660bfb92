"""Endpoint-only collision: the naive alternative to the Bresenham raycast (for comparison).

A naive pixel simulation checks only the cell a pixel ends its step in: if that cell
is solid the pixel has hit it, otherwise it flew freely -- whatever lay between the
start and the end of the step.  A pixel fast enough to cross a thin wall within one
step therefore passes through it ("tunnels").  The engine's ``raycast_collide``
scans every cell of the Bresenham line instead and never does.

:func:`endpoint_collide` replaces ``raycast_collide`` in the COLLIDE phase and writes
``sandbox.contacts`` in the same form (:class:`engine.kernels.raycast.RayHits`), so the
respond system (``stick_or_bounce``) is unchanged: a pixel hits only when its end
cell is solid, the hit cell is the end cell, the cell before it is the start cell
(``step`` is the ray's length, or 0 when the start and end cell are the same).
Cells outside the world are air, as for the raycast.

``benchmarks.tradeoffs`` measures what the shortcut costs in accuracy and saves in
time::

    from pixel_terrain.engine import Sandbox
    from pixel_terrain.systems.collision_endpoint import endpoint_plugin

    with Sandbox(400, 200, plugins=[endpoint_plugin]) as sb: ...
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from pixel_terrain.engine.kernels.raycast import RayHits
from pixel_terrain.engine.ecs.schedule import Phase, system
from pixel_terrain.engine.physics import detonate, integrate, stick_or_bounce

if TYPE_CHECKING:
    from pixel_terrain.engine.sandbox import Sandbox


def endpoint_hits(material: np.ndarray, width: int, height: int, start_x: np.ndarray,
                  start_y: np.ndarray, last_x: np.ndarray, last_y: np.ndarray) -> RayHits:
    """Hits of rays whose *end cell* is solid (int arrays; cells outside the world are air)."""
    start_x = np.asarray(start_x, dtype=np.int64)
    start_y = np.asarray(start_y, dtype=np.int64)
    last_x = np.asarray(last_x, dtype=np.int64)
    last_y = np.asarray(last_y, dtype=np.int64)
    inside = (last_x >= 0) & (last_x < width) & (last_y >= 0) & (last_y < height)
    hit = np.zeros(len(last_x), dtype=bool)
    hit[inside] = material[last_x[inside] + last_y[inside] * width] != 0
    length = np.maximum(np.abs(last_x - start_x), np.abs(last_y - start_y))
    missing = np.int64(-1)
    return RayHits(hit=hit, step=np.where(hit, length, missing),
                   hit_x=np.where(hit, last_x, missing), hit_y=np.where(hit, last_y, missing),
                   prev_x=np.where(hit, start_x, missing), prev_y=np.where(hit, start_y, missing))


@system(phase=Phase.COLLIDE, reads=("pixels", "terrain"), writes=("contacts",))
def endpoint_collide(sb: Sandbox) -> None:
    """Check only the end cell of each pixel's step (tunnels through thin walls)."""
    pixels, terrain = sb.pixels, sb.terrain
    if len(pixels) == 0:
        sb.contacts = None
        return
    sb.contacts = endpoint_hits(terrain.material, terrain.width, terrain.height,
                                np.floor(pixels.prev_x).astype(np.int64),
                                np.floor(pixels.prev_y).astype(np.int64),
                                np.floor(pixels.x).astype(np.int64),
                                np.floor(pixels.y).astype(np.int64))


ENDPOINT_SYSTEMS = (integrate, endpoint_collide, stick_or_bounce, detonate)


def endpoint_plugin(sb: Sandbox) -> None:
    """The core physics with endpoint-only collision instead of the raycast."""
    for fn in ENDPOINT_SYSTEMS:
        sb.add_system(fn)


register = endpoint_plugin
