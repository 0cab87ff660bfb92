"""Where a player box can stand: the topmost surface near a column (no pygame).

The demo and games built on the package spawn players with :func:`standing_spot`,
so a player starts on the ground of any map -- a tall image, a spire, an
overhang -- instead of being dropped from the sky onto whatever lies below.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from pixel_terrain.engine.limits import integer

if TYPE_CHECKING:
    from pixel_terrain.engine.world.terrain import Terrain

SPAWN_SEARCH = 256  # px either side of the requested column searched for room to stand


def standing_spot(terrain: "Terrain", x: float, width: int = 15, height: int = 15) -> tuple[float, float]:
    """Centre of a ``width`` x ``height`` player standing on the topmost surface near column ``x``.

    Among box positions whose columns have room above their topmost solid cell
    (a column with no solid at all stands on the world's bottom), the one nearest
    ``x`` within :data:`SPAWN_SEARCH` px wins, and the player rests on that surface:
    its collision footprint (a default :class:`components.Player` of that size, see
    :func:`systems.game.footprint`) touches the ground, as it would after landing.
    Where no position has room, the nearest one stands on top of the world.
    """
    from pixel_terrain.components import Player
    from pixel_terrain.systems.game import footprint

    integer("width", width, 1)
    integer("height", height, 1)
    if not np.isfinite(x):
        raise ValueError(f"x must be a finite number, got {x!r}")
    w = min(int(width), terrain.width)
    shape = footprint(Player(width=w, height=min(int(height), 1024)))
    # Free rows under each footprint column, above the box's bottom edge.
    clearance = np.argmax(shape[::-1], axis=0)
    grid = terrain.material.reshape(terrain.height, terrain.width) != 0
    top = np.where(grid.any(axis=0), grid.argmax(axis=0), terrain.height)   # first solid row per column
    windows = np.lib.stride_tricks.sliding_window_view(top, w)
    floors = (windows + clearance[None, :]).min(axis=1)                      # per box left edge
    lefts = np.arange(floors.size)
    distance = np.abs(lefts - (float(x) - w / 2))
    fits = (floors >= height) & (distance <= SPAWN_SEARCH)
    if not fits.any():
        fits = np.ones_like(fits)
    left = int(lefts[fits][np.argmin(distance[fits])])
    return left + w / 2, float(floors[left]) - height / 2


__all__ = ["SPAWN_SEARCH", "standing_spot"]
