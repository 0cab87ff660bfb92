"""Turning moving pixels back into terrain without losing one (the seed's Step 4, made exact).

The seed sticks a pixel by writing it at the last empty cell before the hit.  That
loses pixels when two stick into one cell, when the cell is outside the world, or
when a pixel carries the mass of an N×N block.  Here a pixel of mass ``m`` deposits
``m`` static pixels into free cells near its target, by this rule (both twins):

* Candidate offsets are the cells of a 7×7 window ordered nearest first, ties broken
  by preferring lower cells (larger y: debris settles downward) and then left.
* Rounds ``t = 0, 1, ...``: every pixel that still carries mass tries its target plus
  offset ``t``.  A cell is taken if it is inside the world and air; when several
  pixels try one cell the lowest pixel index takes it.  One unit of mass per taken cell.
* Mass left after the window goes, in pixel order, one unit at a time to the nearest
  free cell anywhere in the world (:func:`nearest_free_cell_global`); if the world is
  full it is counted as ``crushed`` so the ledger still balances.

:func:`deposit_scalar` is the rule as a plain loop; :func:`deposit` its numpy twin.
:func:`nearest_free` relocates buried moving pixels with the same search order.
"""

from __future__ import annotations

import numpy as np

from engine.terrain import Terrain

DEPOSIT_RADIUS = 3


def _window_offsets(radius: int) -> np.ndarray:
    span = np.arange(-radius, radius + 1)
    dy, dx = np.meshgrid(span, span, indexing="ij")
    dx = dx.reshape(-1)
    dy = dy.reshape(-1)
    order = np.lexsort((dx, -dy, dx * dx + dy * dy))
    return np.stack([dx[order], dy[order]], axis=1).astype(np.int64)


WINDOW_OFFSETS = _window_offsets(DEPOSIT_RADIUS)


def nearest_free_cell_global(terrain: Terrain, x: int, y: int) -> int:
    """Flat index of the nearest air cell to ``(x, y)`` in the whole world, or -1 if none.

    Same ordering as the window: distance, then lower, then left.
    """
    free = np.flatnonzero(terrain.material == 0)
    if len(free) == 0:
        return -1
    dx = free % terrain.width - x
    dy = free // terrain.width - y
    best = np.lexsort((dx, -dy, dx * dx + dy * dy))[0]
    return int(free[best])


def deposit_scalar(terrain: Terrain, cell_x: np.ndarray, cell_y: np.ndarray, mass: np.ndarray,
                   material: np.ndarray, colour: np.ndarray) -> int:
    """Deposit every pixel's mass as static pixels; returns the mass crushed (world full)."""
    width, height = terrain.width, terrain.height
    remaining = [int(m) for m in mass]
    for offset_x, offset_y in WINDOW_OFFSETS.tolist():
        if not any(remaining):
            break
        for i in range(len(remaining)):
            if remaining[i] == 0:
                continue
            x = int(cell_x[i]) + offset_x
            y = int(cell_y[i]) + offset_y
            if 0 <= x < width and 0 <= y < height and terrain.material[x + y * width] == 0:
                terrain.write(np.array([x + y * width]), int(material[i]), int(colour[i]))
                remaining[i] -= 1
    return _deposit_leftovers(terrain, cell_x, cell_y, remaining, material, colour)


def _deposit_leftovers(terrain: Terrain, cell_x: np.ndarray, cell_y: np.ndarray,
                       remaining: list[int], material: np.ndarray, colour: np.ndarray) -> int:
    crushed = 0
    for i, left in enumerate(remaining):
        for _ in range(left):
            cell = nearest_free_cell_global(terrain, int(cell_x[i]), int(cell_y[i]))
            if cell < 0:
                crushed += 1
                continue
            terrain.write(np.array([cell]), int(material[i]), int(colour[i]))
    return crushed


def deposit(terrain: Terrain, cell_x: np.ndarray, cell_y: np.ndarray, mass: np.ndarray,
            material: np.ndarray, colour: np.ndarray) -> int:
    """Vectorised :func:`deposit_scalar`; returns the mass crushed."""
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
            terrain.write(taken, material[winners], colour[winners])
            remaining[winners] -= 1
        active = active[remaining[active] > 0]
    return _deposit_leftovers(terrain, cell_x, cell_y, remaining.tolist(), material, colour)


def nearest_free(terrain: Terrain, cell_x: np.ndarray, cell_y: np.ndarray) -> np.ndarray:
    """For each cell, the flat index of the nearest air cell (itself if air), -1 if the world is full.

    Search order as for deposits; nothing is claimed, so pixels may share a cell.
    """
    width, height = terrain.width, terrain.height
    cell_x = np.asarray(cell_x, dtype=np.int64)
    cell_y = np.asarray(cell_y, dtype=np.int64)
    found = np.full(len(cell_x), -1, dtype=np.int64)
    pending = np.arange(len(cell_x))
    for offset_x, offset_y in WINDOW_OFFSETS:
        if len(pending) == 0:
            break
        x = cell_x[pending] + offset_x
        y = cell_y[pending] + offset_y
        inside = (x >= 0) & (x < width) & (y >= 0) & (y < height)
        cells = np.where(inside, x + y * width, 0)
        free = inside & (terrain.material[cells] == 0)
        found[pending[free]] = cells[free]
        pending = pending[~free]
    for i in pending.tolist():
        found[i] = nearest_free_cell_global(terrain, int(cell_x[i]), int(cell_y[i]))
    return found


def nearest_free_scalar(terrain: Terrain, x: int, y: int) -> int:
    """Scalar twin of :func:`nearest_free` for one cell."""
    for offset_x, offset_y in WINDOW_OFFSETS.tolist():
        cx, cy = x + offset_x, y + offset_y
        if 0 <= cx < terrain.width and 0 <= cy < terrain.height \
                and terrain.material[cx + cy * terrain.width] == 0:
            return cx + cy * terrain.width
    return nearest_free_cell_global(terrain, x, y)
