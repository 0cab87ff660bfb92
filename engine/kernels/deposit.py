"""Turning moving pixels back into terrain without losing one (the seed's Step 4, made exact).

The seed sticks a pixel by writing it at the last empty cell before the hit.  That
loses pixels when two stick into one cell, when the cell is outside the world, or
when a pixel carries the mass of an N×N block.  Here a pixel of mass ``m`` deposits
up to ``m`` static pixels into free cells near its target, by this rule (both twins):

* Candidate offsets are the cells of a 7×7 window ordered nearest first, ties broken
  by preferring lower cells (larger y: debris settles downward) and then left.
* Only cells *reachable through air* from the target are candidates: 4-connected,
  without leaving the window, on the terrain as the call finds it (cells outside the
  world count as air for the path, as in the raycast).  So a pile-up against a 1-2 px
  wall never puts mass behind it.
* Rounds ``t = 0, 1, ...``: every pixel that still carries mass tries its target plus
  offset ``t``.  A cell is taken if it is inside the world and air; when several
  pixels try one cell the lowest pixel index takes it.  One unit of mass per taken cell.
* Mass that finds no cell in the window is *returned*: the caller keeps it in flight
  (a pile-up settles over the next steps, as sand does) instead of searching far away.

:func:`nearest_free` finds, for buried moving pixels, the nearest air cell reachable
from where they are without crossing solid that was there before (see its twin's
docstring): a bounded local search in tiers, never a scan of the world.
:func:`deposit_cells`, :func:`reachable_window_cells` and :func:`nearest_free_cell` are
the plain-loop twins, over arrays so that the compiled path runs them too;
:func:`deposit_scalar`, :func:`reachable_window_scalar` and :func:`nearest_free_scalar`
call them on a :class:`Terrain`.
"""

from __future__ import annotations

import numpy as np

from pixel_terrain.engine.kernels.compiled import leaf
from pixel_terrain.engine.world.terrain import Terrain

DEPOSIT_RADIUS = 3
_GRID_CELLS = 1 << 21


def _ordered_offsets(radius: int, disc: bool) -> np.ndarray:
    """Offsets within ``radius`` ordered by (distance², -dy, dx); a disc or a square."""
    span = np.arange(-radius, radius + 1)
    grid_y, grid_x = np.meshgrid(span, span, indexing="ij")
    dx = grid_x.reshape(-1)
    dy = grid_y.reshape(-1)
    d2 = dx * dx + dy * dy
    if disc:
        dx, dy, d2 = dx[d2 <= radius * radius], dy[d2 <= radius * radius], d2[d2 <= radius * radius]
    order = np.lexsort((dx, -dy, d2))
    return np.stack([dx[order], dy[order]], axis=1).astype(np.int64)


WINDOW_OFFSETS = _ordered_offsets(DEPOSIT_RADIUS, disc=False)
assert WINDOW_OFFSETS[0].tolist() == [0, 0]  # round 0 is the pixel's own cell (deposit_cells)


_SIDE = 2 * DEPOSIT_RADIUS + 1
# Window index of each candidate offset (row-major over the 7×7 window).
_WINDOW_INDEX = (WINDOW_OFFSETS[:, 1] + DEPOSIT_RADIUS) * _SIDE + WINDOW_OFFSETS[:, 0] + DEPOSIT_RADIUS


def neighbour(x: int, y: int, direction: int) -> tuple[int, int]:
    """The 4-neighbour of ``(x, y)`` in ``direction`` 0..3: right, left, below, above
    (the order every flood and search here visits them in)."""
    if direction == 0:
        return x + 1, y
    if direction == 1:
        return x - 1, y
    if direction == 2:
        return x, y + 1
    return x, y - 1


def reachable_window_scalar(terrain: Terrain, x: int, y: int, out: np.ndarray) -> None:
    """Mark in ``out`` (49 bools, row-major 7×7 window around ``(x, y)``) the cells reachable
    from the centre through air, 4-connected, without leaving the window.

    Cells outside the world are air (the sky over a wall is a way over it), as in the
    raycast; only cells inside the world can later be taken.  The centre counts only if
    it is air.  (:func:`reachable_window_cells` on the terrain's arrays.)
    """
    reachable_window_cells(terrain.material, terrain.width, terrain.height, int(x), int(y), out)


def reachable_window_cells(material: np.ndarray, width: int, height: int, x: int, y: int,
                           out: np.ndarray) -> None:
    """:func:`reachable_window_scalar` on the flat material array: a plain flood with a
    fixed-size stack (the twin the compiled path runs)."""
    for i in range(_SIDE * _SIDE):
        out[i] = False
    if 0 <= x < width and 0 <= y < height and material[x + y * width] != 0:
        return
    stack = np.empty(_SIDE * _SIDE, dtype=np.int64)
    centre = DEPOSIT_RADIUS * _SIDE + DEPOSIT_RADIUS
    out[centre] = True
    stack[0] = centre
    top = 1
    while top > 0:
        top -= 1
        here = stack[top]
        wy = here // _SIDE
        wx = here - wy * _SIDE
        for direction in range(4):
            nx, ny = neighbour(wx, wy, direction)
            if nx < 0 or nx >= _SIDE or ny < 0 or ny >= _SIDE or out[ny * _SIDE + nx]:
                continue
            cx = x + nx - DEPOSIT_RADIUS
            cy = y + ny - DEPOSIT_RADIUS
            if 0 <= cx < width and 0 <= cy < height and material[cx + cy * width] != 0:
                continue
            out[ny * _SIDE + nx] = True
            stack[top] = ny * _SIDE + nx
            top += 1


def reachable_windows(terrain: Terrain, cell_x: np.ndarray, cell_y: np.ndarray) -> np.ndarray:
    """Vectorised :func:`reachable_window_scalar`: an (n, 49) bool array."""
    cell_x = np.asarray(cell_x, dtype=np.int64)
    cell_y = np.asarray(cell_y, dtype=np.int64)
    if len(cell_x) == 0:
        return np.zeros((0, _SIDE * _SIDE), dtype=bool)
    _, free, outside = _windows(terrain, cell_x, cell_y)
    bits = _flood_bits(free if outside is None else free | outside)
    return ((bits[:, None] >> _WINDOW_BIT[None, :]) & _ONE) != 0


# Each cell of the 7×7 window has a bit in a uint64 that holds the window as 7 rows of
# 8 bits (bit 8·row + column; the eighth column and the eighth row stay clear, so a
# shift never wraps a flood).  _WINDOW_BIT is row-major, _OFFSET_BIT in deposit order.
_SPAN = np.arange(-DEPOSIT_RADIUS, DEPOSIT_RADIUS + 1, dtype=np.int64)
_WINDOW_BIT = ((np.repeat(_SPAN, _SIDE) + DEPOSIT_RADIUS) * 8 + np.tile(_SPAN, _SIDE)
               + DEPOSIT_RADIUS).astype(np.uint64)
_OFFSET_BIT = _WINDOW_BIT[_WINDOW_INDEX]
_OFFSET_WEIGHT = np.left_shift(np.uint64(1), _OFFSET_BIT)
_ONE = np.uint64(1)
_CENTRE_BIT = np.uint64(1 << (DEPOSIT_RADIUS * 8 + DEPOSIT_RADIUS))
_SHIFT_ROW = np.uint64(8)
_TOP_ROW = np.uint64((1 << _SIDE) - 1)  # the window's top row (dy = -3)
_NO_BITS = np.uint64(0)
# Per offset (deposit order), the row of _SPAN its dx and its dy are.
_OFFSET_DX_ROW = WINDOW_OFFSETS[:, 0] + DEPOSIT_RADIUS
_OFFSET_DY_ROW = WINDOW_OFFSETS[:, 1] + DEPOSIT_RADIUS
_OFFSET_FLAT: dict[int, np.ndarray] = {}
# Row-major window index -> its offset's place in deposit order, and its dx and dy rows.
_DEPOSIT_ORDER_OF_WINDOW = np.argsort(_WINDOW_INDEX)
_WINDOW_DX_ROW = np.tile(np.arange(_SIDE), _SIDE)
_WINDOW_DY_ROW = np.repeat(np.arange(_SIDE), _SIDE)


def may_deposit_into(terrain: Terrain, cell_x: np.ndarray, cell_y: np.ndarray) -> np.ndarray | None:
    """A superset of the cells deposits at ``(cell_x, cell_y)`` may write (the air of
    their windows), for ``Terrain.kernel_writes``; None outside a transaction (no undo)."""
    cell_x = np.asarray(cell_x, dtype=np.int64).reshape(-1)
    if not terrain.in_transaction or len(cell_x) == 0:
        return None
    cells, free, _ = _windows(terrain, cell_x, np.asarray(cell_y, dtype=np.int64).reshape(-1))
    return cells[free]


def _windows(terrain: Terrain, cell_x: np.ndarray, cell_y: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """``(cells, free, outside)`` of the 7×7 windows around the cells, (49, n) each with
    the offsets in deposit order (a row per round): the flat cell (0 outside the world),
    whether it is air inside the world, and whether it is outside the world (None when
    every window lies inside it)."""
    width, height = terrain.width, terrain.height
    flat = _OFFSET_FLAT.get(width)
    if flat is None:
        flat = _OFFSET_FLAT.setdefault(width, WINDOW_OFFSETS[:, 0] + WINDOW_OFFSETS[:, 1] * width)
    r = DEPOSIT_RADIUS
    if cell_x.min() >= r and cell_x.max() < width - r and cell_y.min() >= r and cell_y.max() < height - r:
        cells = (cell_x + cell_y * width)[None, :] + flat[:, None]
        return cells, terrain.material[cells] == 0, None
    x = cell_x[None, :] + _SPAN[:, None]
    y = cell_y[None, :] + _SPAN[:, None]
    inside = ((x >= 0) & (x < width))[_OFFSET_DX_ROW] & ((y >= 0) & (y < height))[_OFFSET_DY_ROW]
    cells = np.where(inside, (cell_x + cell_y * width)[None, :] + flat[:, None], 0)
    free = terrain.material[cells] == 0
    free &= inside
    return cells, free, ~inside


def _flood_bits(air: np.ndarray) -> np.ndarray:
    """The cells reachable from the centre through ``air`` ((49, n) bools, offsets in
    deposit order), 4-connected within the window, as one uint64 bit mask per window
    (see ``_OFFSET_BIT``): the flood of :func:`reachable_window_cells`, a shift per
    direction."""
    open_bits = _OFFSET_WEIGHT @ air  # distinct powers of two: the sum is the bitwise or
    # Most windows are open sky over a surface: the centre and the top row are air and
    # every air cell has air above it.  Then every air cell is reachable (up from the
    # centre, along the top row, down its column) and no flood is needed.
    open_sky = (open_bits & _TOP_ROW) == _TOP_ROW
    open_sky &= (open_bits & ~(open_bits << _SHIFT_ROW) & ~_TOP_ROW) == _NO_BITS
    open_sky &= (open_bits & _CENTRE_BIT) != _NO_BITS
    if open_sky.all():
        return open_bits
    rest = (~open_sky).nonzero()[0]
    open_rest = open_bits[rest]
    reach = open_rest & _CENTRE_BIT
    while True:
        grown = reach << _ONE
        grown |= reach >> _ONE
        grown |= reach << _SHIFT_ROW
        grown |= reach >> _SHIFT_ROW
        grown |= reach
        grown &= open_rest
        if np.array_equal(grown, reach):
            break
        reach = grown
    open_bits[rest] = reach
    return open_bits


def deposit_scalar(terrain: Terrain, cell_x: np.ndarray, cell_y: np.ndarray, mass: np.ndarray,
                   material: np.ndarray, colour: np.ndarray,
                   written: list[np.ndarray] | None = None) -> np.ndarray:
    """Deposit each pixel's mass near its cell; returns the mass left over per pixel.

    ``written``, if given, receives the arrays of cells written (for :func:`nearest_free`).
    """
    with terrain.kernel_writes(may_deposit_into(terrain, cell_x, cell_y)) as grid:  # (see deposit())
        remaining, cells = deposit_cells(grid.material, grid.colour, terrain.width, terrain.height,
                                         np.asarray(cell_x, dtype=np.int64), np.asarray(cell_y, dtype=np.int64),
                                         np.asarray(mass, dtype=np.int64), np.asarray(material, dtype=np.uint8),
                                         np.asarray(colour, dtype=np.uint32), WINDOW_OFFSETS, _WINDOW_INDEX)
        terrain.record_written(cells, 0, loose=True)
    if written is not None and len(cells):
        written.append(cells)
    return remaining


def deposit_cells(terrain_material: np.ndarray, terrain_colour: np.ndarray, width: int, height: int,
                  cell_x: np.ndarray, cell_y: np.ndarray, mass: np.ndarray, material: np.ndarray,
                  colour: np.ndarray, offsets: np.ndarray, window_index: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The deposit rule one pixel and one cell at a time, writing the terrain arrays in place.

    Returns ``(remaining, cells)``: the mass left per pixel and the flat cells written
    (all were air; the caller tells the terrain with :meth:`Terrain.record_written`).
    Reachability is decided on the terrain as the call finds it, before any write.  A
    cell written in a round is no longer air, so a later (higher-index) pixel of the
    same round cannot take it: the lowest index wins, as the rule says.  Windows are
    flooded only for pixels that round 0 (their own cell) leaves with mass.
    """
    count = len(cell_x)
    remaining = np.empty(count, dtype=np.int64)
    left = 0
    for i in range(count):
        remaining[i] = mass[i]
        left += mass[i]
    cells = np.empty(left, dtype=np.int64)
    written = 0
    # Round 0 is each pixel's own cell (offset (0, 0) comes first): reachable exactly when
    # it was air before the call, taken when it is air still, so no flood is needed yet.
    for i in range(count):
        if remaining[i] == 0:
            continue
        x = cell_x[i]
        y = cell_y[i]
        if 0 <= x < width and 0 <= y < height and terrain_material[x + y * width] == 0:
            cell = x + y * width
            terrain_material[cell] = material[i]
            terrain_colour[cell] = colour[i]
            cells[written] = cell
            written += 1
            remaining[i] -= 1
            left -= 1
    if left == 0:
        return remaining, cells[:written]
    # The pixels with mass left flood their windows on the terrain as the call found it:
    # the cells round 0 took are air again meanwhile.
    pending = 0
    for i in range(count):
        if remaining[i] > 0:
            pending += 1
    rows = np.empty(pending, dtype=np.int64)
    pending = 0
    for i in range(count):
        if remaining[i] > 0:
            rows[pending] = i
            pending += 1
    taken = np.empty(written, dtype=np.uint8)
    for j in range(written):
        taken[j] = terrain_material[cells[j]]
        terrain_material[cells[j]] = 0
    reach = np.zeros((pending, _SIDE * _SIDE), dtype=np.bool_)
    for r in range(pending):
        i = rows[r]
        reachable_window_cells(terrain_material, width, height, cell_x[i], cell_y[i], reach[r])
    for j in range(written):
        terrain_material[cells[j]] = taken[j]
    for k in range(1, len(offsets)):
        if left == 0:
            break
        offset_x = offsets[k, 0]
        offset_y = offsets[k, 1]
        window = window_index[k]
        for r in range(pending):
            i = rows[r]
            if remaining[i] == 0 or not reach[r, window]:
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
            material: np.ndarray, colour: np.ndarray,
            written: list[np.ndarray] | None = None) -> np.ndarray:
    """Vectorised :func:`deposit_scalar`; returns the mass left over per pixel."""
    cell_x = np.asarray(cell_x, dtype=np.int64)
    cell_y = np.asarray(cell_y, dtype=np.int64)
    remaining = np.array(mass, dtype=np.int64)
    material = np.asarray(material, dtype=np.uint8)
    colour = np.asarray(colour, dtype=np.uint32)
    active = np.flatnonzero(remaining > 0)
    if len(active) == 0:
        return remaining
    # Pixels sharing a target cell share its window, its candidates and their order:
    # each target is looked at once, its pixels queue for it in index order.
    queue, starts, ends = _queues(cell_x[active], cell_y[active])
    queue = active[queue]
    lead = queue[starts]
    # Every window cell looked up once, for the room test, the flood and the rounds.
    cells, free, outside = _windows(terrain, cell_x[lead], cell_y[lead])
    # A target whose window holds no free cell takes part in no round and needs no
    # flood: a pile-up waiting on a full pile costs one look at its window.
    room = free.any(axis=0)
    if not room.all():
        starts, ends, cells, free = starts[room], ends[room], cells[:, room], free[:, room]
        if outside is not None:
            outside = outside[:, room]
        if len(starts) == 0:
            return remaining
    with terrain.kernel_writes(cells[free]):  # (written, then recorded, uninterrupted; undone if it raises)
        taken = _deposit_rounds(terrain, remaining, material, colour, queue, starts, ends, cells, free, outside)
        if len(taken):
            # Cells were written in place, round by round (each round sees the earlier ones
            # taken); the terrain's books are brought up to date once, here.
            terrain.record_written(taken, 0, loose=True)
    if len(taken) and written is not None:
        written.append(taken)
    return remaining


def _queues(cell_x: np.ndarray, cell_y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rows grouped by target cell: ``(queue, starts, ends)``, the rows ordered by target
    and, within one target, ascending; target ``g`` holds ``queue[starts[g]:ends[g]]``."""
    count = len(cell_x)
    if count == 1:
        return np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64), np.ones(1, dtype=np.int64)
    queue = np.lexsort((cell_x, cell_y))  # stable: equal targets keep ascending rows
    qx, qy = cell_x[queue], cell_y[queue]
    new = np.empty(count, dtype=bool)
    new[0] = True
    np.not_equal(qx[1:], qx[:-1], out=new[1:])
    new[1:] |= qy[1:] != qy[:-1]
    starts = np.flatnonzero(new)
    ends = np.empty_like(starts)
    ends[:-1] = starts[1:]
    ends[-1] = count
    return queue, starts, ends


def _deposit_rounds(terrain: Terrain, remaining: np.ndarray, material: np.ndarray, colour: np.ndarray,
                    queue: np.ndarray, starts: np.ndarray, ends: np.ndarray, cells: np.ndarray,
                    free: np.ndarray, outside: np.ndarray | None) -> np.ndarray:
    """The rounds with every candidate cell looked up once, up front; returns the cells
    written (each once).

    Target ``g``'s pixels are ``queue[starts[g]:ends[g]]`` (ascending) and column ``g``
    of ``cells``, ``free`` and ``outside`` is its window (:func:`_windows`).  A
    target's candidates are the cells reachable through air in its window (on the
    terrain before any write).  Cells only fill during a deposit, so a candidate that is
    not free before the first round is never free in a later one: a target takes part
    in round ``t`` only if its candidate ``t`` was free and reachable at the start, and
    the rounds end once no target with a pixel left has such a candidate to come.  In
    one round every pixel tries the same offset, so only pixels of one target contend
    for a cell: the lowest index with mass left takes it, the others of that target find
    it taken.  Same claims, in the same order, as the rule.
    """
    reach = _flood_bits(free if outside is None else free | outside)
    # open_t[t, g]: candidate t of target g was free and reachable at the start (a row
    # per round, contiguous).
    open_t = (((reach[None, :] >> _OFFSET_BIT[:, None]) & _ONE) != 0)
    open_t &= free
    grid_t = cells
    rounds = np.flatnonzero(open_t.any(axis=1)).tolist()
    # The last round each target has a candidate in (-1: none).
    last_open = np.where(open_t.any(axis=0), len(WINDOW_OFFSETS) - 1 - np.argmax(open_t[::-1], axis=0), -1)
    horizon = int(last_open.max())
    # Each target's next pixel to serve (an index into queue) and whether it has one.
    head = starts.copy()
    alive = np.ones(len(starts), dtype=bool)
    single = bool((remaining[queue] == 1).all())
    terrain_material, terrain_colour, _ = terrain.kernel_arrays()  # written here, recorded by the caller
    taken_cells: list[np.ndarray] = []
    for t in rounds:
        if t > horizon:
            break
        tries = (open_t[t] & alive).nonzero()[0]
        if len(tries) == 0:
            continue
        claim = grid_t[t, tries]
        free_now = terrain_material[claim] == 0
        if not free_now.all():
            tries, claim = tries[free_now], claim[free_now]
            if len(tries) == 0:
                continue
        winners = queue[head[tries]]
        terrain_material[claim] = material[winners]
        terrain_colour[claim] = colour[winners]
        taken_cells.append(claim)
        if single:
            remaining[winners] = 0
            served = tries
        else:
            remaining[winners] -= 1
            served = tries[remaining[winners] == 0]
            if len(served) == 0:
                continue
        head[served] += 1
        alive[served] = head[served] < ends[served]
        if not alive.any():
            break
        horizon = int(last_open[alive].max())
    if not taken_cells:
        return NO_CELLS
    return taken_cells[0] if len(taken_cells) == 1 else np.concatenate(taken_cells)


def _ordered_square(radius: int) -> np.ndarray:
    """Window indices of a (2r+1)² square, ordered by (distance², -dy, dx)."""
    offsets = _ordered_offsets(radius, disc=False)
    side = 2 * radius + 1
    return (offsets[:, 1] + radius) * side + offsets[:, 0] + radius


class SearchWork:
    """Cells the vector :func:`nearest_free` has looked at since ``reset`` (a
    deterministic work counter for tests and benchmarks)."""

    def __init__(self) -> None:
        self.cells = 0

    def reset(self) -> None:
        self.cells = 0


WORK = SearchWork()
UNBURY_RADII = (3, 8, 32)
_UNBURY_ORDER = tuple(_ordered_square(r) for r in UNBURY_RADII)


_UNBURY_RADII_ARRAY = np.array(UNBURY_RADII, dtype=np.int64)
# The tiers' square orders end to end (a flat array the compiled twin can read).
_UNBURY_ORDER_FLAT = np.concatenate(_UNBURY_ORDER).astype(np.int64)
_UNBURY_ORDER_START = np.cumsum([0] + [len(order) for order in _UNBURY_ORDER]).astype(np.int64)
NO_CELLS = np.zeros(0, dtype=np.int64)


@leaf
def _is_fresh_scalar(fresh: np.ndarray, cell: int) -> bool:
    """Binary search of a sorted int64 array (a plain loop)."""
    lo, hi = 0, len(fresh)
    while lo < hi:
        mid = (lo + hi) // 2
        if fresh[mid] < cell:
            lo = mid + 1
        else:
            hi = mid
    return lo < len(fresh) and fresh[lo] == cell


@leaf
def _can_step_scalar(material: np.ndarray, loose: np.ndarray, width: int, height: int, x: int, y: int,
                     fresh: np.ndarray) -> bool:
    """Whether any 4-neighbour of ``(x, y)`` is in the search region and air, loose or fresh."""
    for direction in range(4):
        cx, cy = neighbour(x, y, direction)
        if cx < 0 or cx >= width or cy < -height or cy >= height:
            continue
        if cy < 0 or material[cx + cy * width] == 0 or loose[cx + cy * width] != 0 \
                or _is_fresh_scalar(fresh, cx + cy * width):
            return True
    return False


def nearest_free_scalar(terrain: Terrain, x: int, y: int, fresh: np.ndarray | None = None
                        ) -> tuple[bool, int, int]:
    """Where a buried moving pixel at cell ``(x, y)`` goes: ``(found, cell_x, cell_y)``.

    The search is local and in tiers, squares of radius 3, 8 and 32 around the cell,
    each clipped to the world plus its sky (``0 <= x < width``, ``-height <= y < height``;
    the sky is air); the first tier that holds a target decides.

    * With ``fresh`` (a sorted int64 array of the cells that just turned from air to
      solid: what a deposit, a paint or a topple put where there was air) the pixel
      walks out through air, fresh cells and loose cells (``Terrain.loose``: deposited
      matter, a pile it is in) only, 4-connected, from its own cell, without leaving
      the square: the target is an air cell the walk reaches in the fewest moves, ties
      broken by (distance², lower, left).  Other solid (painted, generated, metal) is
      never crossed, and the way over a wall is as long as it is, so a pixel never
      goes behind a wall it was not behind.
    * ``fresh=None`` means the pixel has no air it came from (spawned inside solid,
      terrain loaded over it, a ray that starts inside solid): the target is the
      square's air cell nearest by (distance², lower, left), walls or not.

    ``found`` is False when no tier holds a target: the caller keeps the pixel waiting.
    (:func:`nearest_free_cell` on the terrain's arrays.)
    """
    found, cell_x, cell_y = nearest_free_cell(terrain.material, terrain.loose, terrain.width,
                                              terrain.height, int(x), int(y),
                                              NO_CELLS if fresh is None else fresh, fresh is not None)
    return bool(found), int(cell_x), int(cell_y)


def nearest_free_cell(material: np.ndarray, loose: np.ndarray, width: int, height: int, x: int, y: int,
                      fresh: np.ndarray, walls: bool) -> tuple[bool, int, int]:
    """:func:`nearest_free_scalar` on the flat material and loose arrays (the twin the
    compiled path runs); ``walls=False`` is ``fresh=None`` (``fresh`` is then ignored)."""
    if walls and not _can_step_scalar(material, loose, width, height, x, y, fresh):
        return False, x, y  # walled in on all four sides: no tier can reach anything
    for tier in range(len(_UNBURY_RADII_ARRAY)):
        radius = _UNBURY_RADII_ARRAY[tier]
        side = 2 * radius + 1
        if not walls:
            for j in range(_UNBURY_ORDER_START[tier], _UNBURY_ORDER_START[tier + 1]):
                index = _UNBURY_ORDER_FLAT[j]
                wy = index // side
                cx = x + index - wy * side - radius
                cy = y + wy - radius
                if cx < 0 or cx >= width or cy < -height or cy >= height:
                    continue
                if cy < 0 or material[cx + cy * width] == 0:
                    return True, cx, cy
            continue
        # Breadth first, a layer (one more move) at a time.
        reached = np.zeros(side * side, dtype=np.bool_)
        queue = np.empty(side * side, dtype=np.int64)
        centre = radius * side + radius
        reached[centre] = True
        queue[0] = centre
        head = 0
        tail = 1
        while head < tail:
            layer_end = tail
            found = False
            best_d2 = 0
            best_dy = 0
            best_dx = 0
            while head < layer_end:
                here = queue[head]
                head += 1
                wy = here // side
                wx = here - wy * side
                for direction in range(4):
                    nx, ny = neighbour(wx, wy, direction)
                    if nx < 0 or nx >= side or ny < 0 or ny >= side or reached[ny * side + nx]:
                        continue
                    cx = x + nx - radius
                    cy = y + ny - radius
                    if cx < 0 or cx >= width or cy < -height or cy >= height:
                        continue
                    air = cy < 0 or material[cx + cy * width] == 0
                    if not air and loose[cx + cy * width] == 0 \
                            and not _is_fresh_scalar(fresh, cx + cy * width):
                        continue
                    reached[ny * side + nx] = True
                    queue[tail] = ny * side + nx
                    tail += 1
                    if air:
                        dx = nx - radius
                        dy = ny - radius
                        d2 = dx * dx + dy * dy
                        if not found or d2 < best_d2 or (d2 == best_d2 and (
                                -dy < -best_dy or (dy == best_dy and dx < best_dx))):
                            found = True
                            best_d2 = d2
                            best_dy = dy
                            best_dx = dx
            if found:
                return True, x + best_dx, y + best_dy
    return False, x, y


def _fresh_mask(fresh: np.ndarray, cells: np.ndarray) -> np.ndarray:
    if len(fresh) == 0:
        return np.zeros(cells.shape, dtype=bool)
    where = np.minimum(np.searchsorted(fresh, cells), len(fresh) - 1)
    return fresh[where] == cells


# The first unbury tier is the deposit window: its order as bits, and the bits of the
# centre's four neighbours.
assert UNBURY_RADII[0] == DEPOSIT_RADIUS
_FIRST_TIER_BIT = _WINDOW_BIT[_UNBURY_ORDER[0]]
_NEIGHBOUR_BITS = np.uint64(sum(1 << (DEPOSIT_RADIUS * 8 + DEPOSIT_RADIUS + shift) for shift in (1, -1, 8, -8)))
_WINDOW_WEIGHT = np.left_shift(np.uint64(1), _WINDOW_BIT)


def _loose_or_fresh(terrain: Terrain, cells: np.ndarray, fresh: np.ndarray) -> np.ndarray:
    """Whether in-world ``cells`` are loose or fresh (a pixel may walk through them)."""
    out = terrain.loose[cells] != 0
    if len(fresh):
        out |= _fresh_mask(fresh, cells)
    return out


def _first_tier_by_moves(terrain: Terrain, cell_x: np.ndarray, cell_y: np.ndarray, fresh: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The first tier of :func:`nearest_free` with ``fresh``, all pixels at once, each 7×7
    square a uint64 bit mask (``_WINDOW_BIT``): ``(has, best, can_step)``, whether air
    was reached, the row-major window index of the best air cell of the first layer
    that reached any (ties in the tier's order), and whether any of the four
    neighbours is in the region and air, loose or fresh (else no tier can move)."""
    width, height = terrain.width, terrain.height
    r = DEPOSIT_RADIUS
    count = len(cell_x)
    base = cell_x + cell_y * width
    flat = _OFFSET_FLAT.get(width)
    if flat is None:
        flat = _OFFSET_FLAT.setdefault(width, WINDOW_OFFSETS[:, 0] + WINDOW_OFFSETS[:, 1] * width)
    row_major = flat[_DEPOSIT_ORDER_OF_WINDOW]
    if cell_x.min() >= r and cell_x.max() < width - r and cell_y.min() >= r and cell_y.max() < height - r:
        cells = base[None, :] + row_major[:, None]
        air = terrain.material[cells] == 0
        passable = air | _loose_or_fresh(terrain, cells, fresh)
    else:
        x = cell_x[None, :] + _SPAN[:, None]
        y = cell_y[None, :] + _SPAN[:, None]
        x_ok = (x >= 0) & (x < width)
        region = x_ok[_WINDOW_DX_ROW] & ((y >= -height) & (y < height))[_WINDOW_DY_ROW]
        in_world = region & (y >= 0)[_WINDOW_DY_ROW]
        cells = np.where(in_world, base[None, :] + row_major[:, None], 0)
        air = region & (~in_world | (terrain.material[cells] == 0))
        passable = air | (in_world & _loose_or_fresh(terrain, cells, fresh))
    WORK.cells += cells.size
    air_bits = _WINDOW_WEIGHT @ air
    passable_bits = _WINDOW_WEIGHT @ passable
    can_step = (passable_bits & _NEIGHBOUR_BITS) != 0
    has = np.zeros(count, dtype=bool)
    best_bits = np.zeros(count, dtype=np.uint64)
    undecided = can_step.copy()
    reached = np.full(count, _CENTRE_BIT, dtype=np.uint64)
    while undecided.any():
        grown = reached << _ONE
        grown |= reached >> _ONE
        grown |= reached << _SHIFT_ROW
        grown |= reached >> _SHIFT_ROW
        grown &= passable_bits
        grown |= reached
        layer = grown & ~reached
        target = layer & air_bits
        WORK.cells += cells.size
        done = undecided & (target != _NO_BITS)
        best_bits[done] = target[done]
        has |= done
        undecided &= ~done & (layer != _NO_BITS)
        reached = grown
    best = np.zeros(count, dtype=np.int64)
    hit = np.flatnonzero(has)
    if len(hit):
        in_order = ((best_bits[hit, None] >> _FIRST_TIER_BIT[None, :]) & _ONE) != 0
        best[hit] = _UNBURY_ORDER[0][in_order.argmax(axis=1)]
    return has, best, can_step


def _nearest_by_moves(air: np.ndarray, passable: np.ndarray, radius: int, order: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Breadth-first floods of (n, side, side) squares from their centres, all at once:
    per square, whether air was reached and the window index of the best air cell of
    the first layer that reached any (ties in ``order``)."""
    n, side = air.shape[0], air.shape[1]
    has = np.zeros(n, dtype=bool)
    best = np.zeros(n, dtype=np.int64)
    active = np.arange(n)
    reached = np.zeros(air.shape, dtype=bool)
    reached[:, radius, radius] = True
    while len(active):
        grown = reached.copy()
        grown[:, 1:, :] |= reached[:, :-1, :]
        grown[:, :-1, :] |= reached[:, 1:, :]
        grown[:, :, 1:] |= reached[:, :, :-1]
        grown[:, :, :-1] |= reached[:, :, 1:]
        grown &= passable[active]
        grown[:, radius, radius] = True
        layer = grown & ~reached
        WORK.cells += layer.size
        growing = layer.reshape(len(active), -1).any(axis=1)
        target = (layer & air[active]).reshape(len(active), side * side)[:, order]
        done = target.any(axis=1)
        has[active[done]] = True
        best[active[done]] = order[target[done].argmax(axis=1)]
        keep = growing & ~done
        active, reached = active[keep], grown[keep]
    return has, best


def nearest_free(terrain: Terrain, cell_x: np.ndarray, cell_y: np.ndarray,
                 fresh: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vectorised :func:`nearest_free_scalar`: ``(found, cell_x, cell_y)`` arrays.

    Each tier floods all pending pixels' squares at once (a dilation repeated until
    nothing grows), so the cost follows the depth of burial up to the last tier and
    never the size of the world.
    """
    width, height = terrain.width, terrain.height
    cell_x = np.asarray(cell_x, dtype=np.int64)
    cell_y = np.asarray(cell_y, dtype=np.int64)
    found = np.zeros(len(cell_x), dtype=bool)
    out_x, out_y = cell_x.copy(), cell_y.copy()
    pending = np.arange(len(cell_x))
    tiers = zip(UNBURY_RADII, _UNBURY_ORDER)
    if fresh is not None and len(pending):
        # The first tier's 7×7 squares as bit masks (the deposit window's layout).
        has, best, can_step = _first_tier_by_moves(terrain, cell_x, cell_y, fresh)
        hit = np.flatnonzero(has)
        if len(hit):
            found[hit] = True
            out_x[hit] = cell_x[hit] + best[hit] % _SIDE - DEPOSIT_RADIUS
            out_y[hit] = cell_y[hit] + best[hit] // _SIDE - DEPOSIT_RADIUS
        # Walled in on all four sides: no tier can reach anything (a waiting pixel deep
        # inside solid costs one square a step, not three).
        pending = np.flatnonzero(~has & can_step)
        next(tiers)
    for radius, order in tiers:
        if len(pending) == 0:
            break
        side = 2 * radius + 1
        span = np.arange(-radius, radius + 1)
        still_pending = []
        chunk = max(1, _GRID_CELLS // (side * side))
        for begin in range(0, len(pending), chunk):
            rows = pending[begin:begin + chunk]
            x = cell_x[rows, None, None] + span[None, None, :]
            y = cell_y[rows, None, None] + span[None, :, None]
            region = (x >= 0) & (x < width) & (y >= -height) & (y < height)
            WORK.cells += region.size
            in_world = region & (y >= 0)
            cells = np.where(in_world, x + y * width, 0)
            air = region & (~in_world | (terrain.material[cells] == 0))
            if fresh is None:
                target = air.reshape(len(rows), side * side)[:, order]
                has = target.any(axis=1)
                first = order[target.argmax(axis=1)]
            else:
                passable = air | (in_world & ((terrain.loose[cells] != 0) | _fresh_mask(fresh, cells)))
                has, first = _nearest_by_moves(air, passable, radius, order)
            hit = np.flatnonzero(has)
            found[rows[hit]] = True
            out_x[rows[hit]] = cell_x[rows[hit]] + first[hit] % side - radius
            out_y[rows[hit]] = cell_y[rows[hit]] + first[hit] // side - radius
            still_pending.append(rows[~has])
        pending = np.concatenate(still_pending)
    return found, out_x, out_y
