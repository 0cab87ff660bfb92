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


#: Peak bytes a blast needs per cell it may carve (candidates, draws, the removed cells'
#: journal, debris columns and the pixel store's growth; measured: 9.5 GB for the
#: 67M cells of a maximal blast on an 8192² world).
BLAST_BYTES_PER_CELL = 160
#: Blasts that may need less than this are never measured against free memory.
_BLAST_MEMORY_CHECKED_FROM = 64 << 20


def free_memory() -> int | None:
    """Bytes this process may still allocate (the smaller of the system's available
    memory and room under an address-space limit), or None where that is unknown."""
    room: int | None = None
    try:
        with open("/proc/meminfo", encoding="ascii") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    room = int(line.split()[1]) * 1024
                    break
    except (OSError, ValueError):
        pass
    try:
        import resource
        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
        if soft != resource.RLIM_INFINITY:
            with open("/proc/self/status", encoding="ascii") as status:
                size = next(int(line.split()[1]) * 1024 for line in status if line.startswith("VmSize:"))
            room = soft - size if room is None else min(room, soft - size)
    except (ImportError, OSError, ValueError, StopIteration):
        pass
    return room


def check_blast_memory(terrain: Terrain, x: float, y: float, radius: float) -> None:
    """Refuse, before anything is carved, a blast whose memory cannot fit: a
    ``ValueError`` naming ``radius``, the cells it may carve and the memory free."""
    x0, y0 = max(math.floor(x - radius), 0), max(math.floor(y - radius), 0)
    x1, y1 = min(math.ceil(x + radius), terrain.width - 1), min(math.ceil(y + radius), terrain.height - 1)
    if x1 < x0 or y1 < y0:
        return
    cells = min((x1 - x0 + 1) * (y1 - y0 + 1), terrain.solid_count())
    need = cells * BLAST_BYTES_PER_CELL
    if need < _BLAST_MEMORY_CHECKED_FROM:
        return
    room = free_memory()
    if room is not None and need > room:
        raise ValueError(f"radius {radius:g} at ({x:g}, {y:g}) may carve {cells} cells, which needs about "
                         f"{need >> 20} MiB; only {max(room, 0) >> 20} MiB are free: use a smaller radius")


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

    def check(blasts: Any) -> None:
        if not isinstance(blasts, list):
            raise ValueError(f"explosions must be a list of (x, y, radius, debris_speed), got {blasts!r}")
        for item in blasts:
            if not isinstance(item, (tuple, list)) or len(item) != 4:
                raise ValueError(f"explosions: expected (x, y, radius, debris_speed), got {item!r}")
            check_blast(*item)

    return FunctionCodec(encode, decode, check)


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
