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
:func:`deposit_cells` and :func:`nearest_free_cell` are the plain-loop twins (over arrays,
so the compiled path runs them too); :func:`deposit_scalar` and :func:`nearest_free_scalar`
call them on a :class:`Terrain`.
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
    remaining, cells = deposit_cells(terrain.material, terrain.colour, terrain.width, terrain.height,
                                     np.asarray(cell_x, dtype=np.int64), np.asarray(cell_y, dtype=np.int64),
                                     np.asarray(mass, dtype=np.int64), np.asarray(material, dtype=np.uint8),
                                     np.asarray(colour, dtype=np.uint32), WINDOW_OFFSETS)
    terrain.record_written(cells, 0, loose=True)
    return remaining


def deposit_cells(terrain_material: np.ndarray, terrain_colour: np.ndarray, width: int, height: int,
                  cell_x: np.ndarray, cell_y: np.ndarray, mass: np.ndarray, material: np.ndarray,
                  colour: np.ndarray, offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The deposit rule one pixel and one cell at a time, writing the terrain arrays in place.

    Returns ``(remaining, cells)``: the mass left per pixel and the flat cells written
    (all were air; the caller tells the terrain with :meth:`Terrain.record_written`).
    A cell written in a round is no longer air, so a later (higher-index) pixel of the
    same round cannot take it: the lowest index wins, as the rule says.
    """
    count = len(cell_x)
    remaining = np.empty(count, dtype=np.int64)
    left = 0
    for i in range(count):
        remaining[i] = mass[i]
        left += mass[i]
    cells = np.empty(left, dtype=np.int64)
    written = 0
    for k in range(len(offsets)):
        if left == 0:
            break
        offset_x = offsets[k, 0]
        offset_y = offsets[k, 1]
        for i in range(count):
            if remaining[i] == 0:
                continue
            x = cell_x[i] + offset_x
            y = cell_y[i] + offset_y
            if 0 <= x < width and 0 <= y < height and terrain_material[x + y * width] == 0:
                cell = x + y * width
                terrain_material[cell] = material[i]
                terrain_colour[cell] = colour[i]
                cells[written] = cell
                written += 1
                remaining[i] -= 1
                left -= 1
    return remaining, cells[:written]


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
    taken_cells: list[np.ndarray] = []
    if 0 < len(active) <= _GRID_CELLS // len(WINDOW_OFFSETS):
        _deposit_rounds_pruned(terrain, cell_x, cell_y, remaining, material, colour, active, taken_cells)
    else:
        _deposit_rounds(terrain, cell_x, cell_y, remaining, material, colour, active, taken_cells)
    if taken_cells:
        # Cells were written in place, round by round (each round sees the earlier ones
        # taken); the terrain's books are brought up to date once, here.
        terrain.record_written(np.concatenate(taken_cells), 0, loose=True)
    return remaining


def _claim(terrain: Terrain, claimants: np.ndarray, wanted: np.ndarray, remaining: np.ndarray,
           material: np.ndarray, colour: np.ndarray, taken_cells: list[np.ndarray]) -> np.ndarray:
    """One round's claims (``claimants`` ascending, each wanting a free cell): the lowest
    index takes a contested cell.  Writes the cells in place; returns the winners."""
    # Claimants are in ascending pixel order, so the first occurrence of a cell is its
    # lowest-index claimant: the winner of a contested cell.
    taken, first = np.unique(wanted, return_index=True)
    winners = claimants[first]
    terrain.material[taken] = material[winners]
    terrain.colour[taken] = colour[winners]
    taken_cells.append(taken)
    remaining[winners] -= 1
    return winners


def _deposit_rounds(terrain: Terrain, cell_x: np.ndarray, cell_y: np.ndarray, remaining: np.ndarray,
                    material: np.ndarray, colour: np.ndarray, active: np.ndarray,
                    taken_cells: list[np.ndarray]) -> None:
    """The rounds as the rule states them, one offset at a time over the active pixels."""
    width, height = terrain.width, terrain.height
    for offset_x, offset_y in WINDOW_OFFSETS:
        if len(active) == 0:
            break
        x = cell_x[active] + offset_x
        y = cell_y[active] + offset_y
        inside = (x >= 0) & (x < width) & (y >= 0) & (y < height)
        cells = np.where(inside, x + y * width, 0)
        free = inside & (terrain.material[cells] == 0)
        if free.any():
            _claim(terrain, active[free], cells[free], remaining, material, colour, taken_cells)
            active = active[remaining[active] > 0]


def _deposit_rounds_pruned(terrain: Terrain, cell_x: np.ndarray, cell_y: np.ndarray,
                           remaining: np.ndarray, material: np.ndarray, colour: np.ndarray,
                           active: np.ndarray, taken_cells: list[np.ndarray]) -> None:
    """The same rounds with every candidate cell looked up once, up front.

    Cells only fill during a deposit, so a candidate that is not free before the first
    round is never free in a later one: a pixel takes part in round ``t`` only if its
    candidate ``t`` was free at the start, and leaves the rounds as soon as none of its
    remaining candidates was (a pile-up's buried pixels stop at once instead of trying
    all 49 offsets).  Same claims, same order, as :func:`_deposit_rounds`.
    """
    width, height = terrain.width, terrain.height
    x = cell_x[active, None] + WINDOW_OFFSETS[None, :, 0]
    y = cell_y[active, None] + WINDOW_OFFSETS[None, :, 1]
    inside = (x >= 0) & (x < width) & (y >= 0) & (y < height)
    grid = np.where(inside, x + y * width, 0)
    open_at_start = inside & (terrain.material[grid] == 0)
    # later[r, t]: some candidate t' >= t of row r was free at the start.
    later = np.logical_or.accumulate(open_at_start[:, ::-1], axis=1)[:, ::-1]
    rows = np.arange(len(active))
    for t in range(len(WINDOW_OFFSETS)):
        rows = rows[later[rows, t]]
        if len(rows) == 0:
            break
        tries = rows[open_at_start[rows, t]]
        if len(tries) == 0:
            continue
        cells = grid[tries, t]
        free = terrain.material[cells] == 0
        if free.any():
            _claim(terrain, active[tries[free]], cells[free], remaining, material, colour, taken_cells)
            rows = rows[remaining[active[rows]] > 0]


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
    """Scalar twin of :func:`nearest_free` for one cell (see :func:`nearest_free_cell`)."""
    return int(nearest_free_cell(terrain.material, terrain.width, terrain.height, int(x), int(y)))


def nearest_free_cell(material: np.ndarray, width: int, height: int, x: int, y: int) -> int:
    """Flat index of the air cell nearest ``(x, y)`` (distance, then lower, then left), -1 if none.

    A search in growing square rings: ring ``r`` holds the cells at Chebyshev distance
    ``r``; once a free cell at squared distance ``d2`` is known, rings with
    ``r * r > d2`` cannot hold a nearer one.
    """
    best_d2 = -1  # the best free cell so far: (d2, -dy, dx) smallest
    best_dx = 0
    best_dy = 0
    limit = max(width, height) + abs(x) + abs(y)
    for r in range(limit + 1):
        if best_d2 >= 0 and r * r > best_d2:
            break
        for dy in range(-r, r + 1):
            step = 1 if abs(dy) == r else 2 * r  # inner rows of a ring: only its two ends
            for dx in range(-r, r + 1, max(step, 1)):
                cx = x + dx
                cy = y + dy
                if 0 <= cx < width and 0 <= cy < height and material[cx + cy * width] == 0:
                    d2 = dx * dx + dy * dy
                    if best_d2 < 0 or d2 < best_d2 or (d2 == best_d2 and (
                            dy > best_dy or (dy == best_dy and dx < best_dx))):
                        best_d2 = d2
                        best_dx = dx
                        best_dy = dy
    if best_d2 < 0:
        return -1
    return (x + best_dx) + (y + best_dy) * width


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
