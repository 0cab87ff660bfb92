"""Turning moving pixels back into terrain without losing one (the seed's Step 4, made exact).

The seed sticks a pixel by writing it at the last empty cell before the hit.  That
loses pixels when two stick into one cell, when the cell is outside the world, or
when a pixel carries the mass of an N×N block.  Here a pixel of mass ``m`` deposits
up to ``m`` static pixels into free cells near its target, by this rule (both twins):

* Candidate offsets are the cells of a 7×7 window ordered nearest first, ties broken
  by preferring lower cells (larger y: debris settles downward) and then left.
* Rounds ``t = 0, 1, ...``: every pixel that still carries mass tries its target plus
  offset ``t``.  A cell is taken if it is inside the world and air; when several
  pixels try one cell the lowest pixel index takes it.  One unit of mass per taken cell.
* Deposited cells are written *loose* (``Terrain.loose``): they may settle later.
* Mass that finds no cell in the window is *returned*: the caller keeps it in flight
  (a pile-up settles over the next steps, as sand does) instead of searching far away.

:func:`nearest_free` finds, for buried moving pixels, the nearest air cell: by
distance, then lower, then left, over the whole world.  It searches growing discs
first, so its cost follows the depth of burial, not the size of the world.
:func:`deposit_scalar` and :func:`nearest_free_scalar` are the plain-loop twins.
"""

from __future__ import annotations

import numpy as np

from pixel_terrain.engine.terrain import Terrain

DEPOSIT_RADIUS = 3
_SEARCH_RADII = (3, 8, 20, 48)
_GRID_CELLS = 1 << 21


def _ordered_offsets(radius: int, disc: bool) -> np.ndarray:
    """Offsets within ``radius`` ordered by (distance², -dy, dx); a disc or a square."""
    span = np.arange(-radius, radius + 1)
    dy, dx = np.meshgrid(span, span, indexing="ij")
    dx = dx.reshape(-1)
    dy = dy.reshape(-1)
    d2 = dx * dx + dy * dy
    if disc:
        dx, dy, d2 = dx[d2 <= radius * radius], dy[d2 <= radius * radius], d2[d2 <= radius * radius]
    order = np.lexsort((dx, -dy, d2))
    return np.stack([dx[order], dy[order]], axis=1).astype(np.int64)


WINDOW_OFFSETS = _ordered_offsets(DEPOSIT_RADIUS, disc=False)
_DISC_OFFSETS = tuple(_ordered_offsets(r, disc=True) for r in _SEARCH_RADII)


def deposit_scalar(terrain: Terrain, cell_x: np.ndarray, cell_y: np.ndarray, mass: np.ndarray,
                   material: np.ndarray, colour: np.ndarray) -> np.ndarray:
    """Deposit each pixel's mass near its cell; returns the mass left over per pixel."""
    width, height = terrain.width, terrain.height
    remaining = [int(m) for m in mass]
    for offset_x, offset_y in WINDOW_OFFSETS.tolist():
        if not any(remaining):
            break
        claimed: dict[int, int] = {}  # cell -> pixel, written once per round
        for i in range(len(remaining)):
            if remaining[i] == 0:
                continue
            x = int(cell_x[i]) + offset_x
            y = int(cell_y[i]) + offset_y
            cell = x + y * width
            if 0 <= x < width and 0 <= y < height and terrain.material[cell] == 0 \
                    and cell not in claimed:
                claimed[cell] = i
                remaining[i] -= 1
        if claimed:
            cells = list(claimed)
            owners = list(claimed.values())
            terrain.write(np.array(cells, dtype=np.int64), np.asarray(material)[owners],
                          np.asarray(colour)[owners], loose=True)
    return np.array(remaining, dtype=np.int64)


def deposit(terrain: Terrain, cell_x: np.ndarray, cell_y: np.ndarray, mass: np.ndarray,
            material: np.ndarray, colour: np.ndarray) -> np.ndarray:
    """Vectorised :func:`deposit_scalar`; returns the mass left over per pixel."""
    width, height = terrain.width, terrain.height
    cell_x = np.asarray(cell_x, dtype=np.int64)
    cell_y = np.asarray(cell_y, dtype=np.int64)
    remaining = np.asarray(mass, dtype=np.int64).copy()
    material = np.asarray(material, dtype=np.uint8)
    colour = np.asarray(colour, dtype=np.uint32)
    active = np.flatnonzero(remaining > 0)
    for offset_x, offset_y in WINDOW_OFFSETS:
        if len(active) == 0:
            break
        x = cell_x[active] + offset_x
        y = cell_y[active] + offset_y
        inside = (x >= 0) & (x < width) & (y >= 0) & (y < height)
        cells = np.where(inside, x + y * width, 0)
        free = inside & (terrain.material[cells] == 0)
        claimants = active[free]
        if len(claimants):
            wanted = cells[free]
            # Claimants are in ascending pixel order, so the first occurrence of a
            # cell is its lowest-index claimant: the winner of a contested cell.
            taken, first = np.unique(wanted, return_index=True)
            winners = claimants[first]
            terrain.write(taken, material[winners], colour[winners], loose=True)
            remaining[winners] -= 1
        active = active[remaining[active] > 0]
    return remaining


def nearest_free_cell_global(terrain: Terrain, x: int, y: int) -> int:
    """Flat index of the nearest air cell to ``(x, y)`` in the whole world, or -1 if none."""
    free = np.flatnonzero(terrain.material == 0)
    if len(free) == 0:
        return -1
    dx = free % terrain.width - x
    dy = free // terrain.width - y
    best = np.lexsort((dx, -dy, dx * dx + dy * dy))[0]
    return int(free[best])


def nearest_free_scalar(terrain: Terrain, x: int, y: int) -> int:
    """Scalar twin of :func:`nearest_free` for one cell: a search in growing square rings.

    Ring ``r`` holds the cells at Chebyshev distance ``r``; once a free cell at squared
    distance ``d2`` is known, rings with ``r * r > d2`` cannot hold a nearer one.
    """
    width, height = terrain.width, terrain.height
    best: tuple[int, int, int] | None = None  # (d2, -dy, dx) of the best free cell so far
    limit = max(width, height) + abs(x) + abs(y)
    for r in range(limit + 1):
        if best is not None and r * r > best[0]:
            break
        for dy in range(-r, r + 1):
            step = 1 if abs(dy) == r else 2 * r  # inner rows of a ring: only its two ends
            for dx in range(-r, r + 1, max(step, 1)):
                cx, cy = x + dx, y + dy
                if 0 <= cx < width and 0 <= cy < height and terrain.material[cx + cy * width] == 0:
                    key = (dx * dx + dy * dy, -dy, dx)
                    if best is None or key < best:
                        best = key
    if best is None:
        return -1
    return (x + best[2]) + (y - best[1]) * width


def nearest_free(terrain: Terrain, cell_x: np.ndarray, cell_y: np.ndarray) -> np.ndarray:
    """For each cell, the flat index of the nearest air cell (itself if air); -1 if the world is full.

    Equal to :func:`nearest_free_scalar`: a disc of radius R holds every cell nearer
    than R, so the first free cell in a disc's order is the nearest in the world.
    """
    width, height = terrain.width, terrain.height
    cell_x = np.asarray(cell_x, dtype=np.int64)
    cell_y = np.asarray(cell_y, dtype=np.int64)
    found = np.full(len(cell_x), -1, dtype=np.int64)
    pending = np.arange(len(cell_x))
    for offsets in _DISC_OFFSETS:
        if len(pending) == 0:
            break
        still_pending = []
        # Chunks keep the (rows, offsets) candidate grid near a few million cells.
        chunk = max(1, _GRID_CELLS // len(offsets))
        for start in range(0, len(pending), chunk):
            rows = pending[start:start + chunk]
            x = cell_x[rows, None] + offsets[None, :, 0]
            y = cell_y[rows, None] + offsets[None, :, 1]
            inside = (x >= 0) & (x < width) & (y >= 0) & (y < height)
            cells = np.where(inside, x + y * width, 0)
            free = inside & (terrain.material[cells] == 0)
            has_free = free.any(axis=1)
            first = free.argmax(axis=1)  # the first free column is the nearest
            hit = np.flatnonzero(has_free)
            found[rows[hit]] = cells[hit, first[hit]]
            still_pending.append(rows[~has_free])
        pending = np.concatenate(still_pending)
    for i in pending.tolist():
        found[i] = nearest_free_cell_global(terrain, int(cell_x[i]), int(cell_y[i]))
    return found
