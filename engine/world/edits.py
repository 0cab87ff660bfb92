"""The checks and helpers behind the Sandbox's editing verbs.

* the blast queue (``"explosions"``): :func:`check_blast` (one blast's numbers, checked)
  and :func:`blast_codec` (how the queue is saved and loaded, in place);
* :func:`spray_velocities` -- a spray's seeded jitter, uniform in a disc;
* :func:`fresh_cells` -- the air cells a paint is about to fill that a buried pixel may
  be pushed out through.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from pixel_terrain.engine.ecs.resources import FunctionCodec, plain_data
from pixel_terrain.engine.limits import MAX_COORDINATE, MAX_RADIUS, MAX_SPEED, MAX_SPRAY, bounded
from pixel_terrain.engine.world.materials import AIR
from pixel_terrain.engine.world.pixels import PixelStore
from pixel_terrain.engine.world.terrain import Terrain

Blast = tuple[float, float, float, float]  # x, y, radius, debris_speed


def check_blast(x: float, y: float, radius: float, debris_speed: float) -> Blast:
    """A blast's numbers, checked (``ValueError`` naming the argument and its range)."""
    x = bounded("x", x, MAX_COORDINATE)
    y = bounded("y", y, MAX_COORDINATE)
    radius = bounded("radius", radius, MAX_RADIUS)
    if radius < 0:
        raise ValueError(f"radius must be in 0..{MAX_RADIUS:g}, got {radius!r}")
    debris_speed = bounded("debris_speed", debris_speed, MAX_SPEED)
    if debris_speed < 0:
        raise ValueError(f"debris_speed must be in 0..{MAX_SPEED:g}, got {debris_speed!r}")
    return x, y, radius, debris_speed


def blast_codec(queue: list[Blast]) -> FunctionCodec:
    """The save codec of the blast queue ``queue`` (loading refills that same list)."""

    def encode(blasts: list[Blast]) -> Any:
        return plain_data([list(blast) for blast in blasts], "explosions")

    def decode(data: Any) -> list[Blast]:
        if not isinstance(data, list) or len(data) > MAX_SPRAY:
            raise ValueError("explosions must be a list of [x, y, radius, debris_speed]")
        blasts = []
        for item in data:
            if not isinstance(item, list) or len(item) != 4:
                raise ValueError(f"explosions: expected [x, y, radius, debris_speed], got {item!r}")
            blasts.append(check_blast(*item))
        queue[:] = blasts
        return queue

    return FunctionCodec(encode, decode)


def spray_velocities(rng: np.random.Generator, vx: float, vy: float, spread: float,
                     count: int) -> tuple[np.ndarray, np.ndarray]:
    """``count`` velocities about ``(vx, vy)``, jittered uniformly in a disc (not a square)
    of radius ``spread`` times the speed (draws from ``rng``)."""
    speed = math.sqrt(vx * vx + vy * vy)
    angle = rng.uniform(0.0, 2.0 * math.pi, count)
    reach = np.sqrt(rng.uniform(0.0, 1.0, count)) * (spread * speed)
    return vx + np.cos(angle) * reach, vy + np.sin(angle) * reach


def fresh_cells(pixels: PixelStore, terrain: Terrain, x0: int, y0: int, x1: int, y1: int) -> np.ndarray:
    """The air cells of the rectangle a paint is about to fill that an unbury search
    can reach: those within the search radius of a moving pixel inside it (sorted
    flat indices; empty when no moving pixel is inside, so a huge paint costs nothing)."""
    from pixel_terrain.engine.kernels.deposit import UNBURY_RADII
    if len(pixels) == 0:
        return np.zeros(0, dtype=np.int64)
    px = np.floor(pixels.x).astype(np.int64)
    py = np.floor(pixels.y).astype(np.int64)
    inside = (px >= x0) & (px < x1) & (py >= y0) & (py < y1)
    if not inside.any():
        return np.zeros(0, dtype=np.int64)
    reach = UNBURY_RADII[-1]
    bx0, bx1 = max(x0, int(px[inside].min()) - reach), min(x1, int(px[inside].max()) + reach + 1)
    by0, by1 = max(y0, int(py[inside].min()) - reach), min(y1, int(py[inside].max()) + reach + 1)
    ys, xs = np.mgrid[by0:by1, bx0:bx1]
    flat = (xs + ys * terrain.width).reshape(-1).astype(np.int64)
    return flat[terrain.material[flat] == AIR]
