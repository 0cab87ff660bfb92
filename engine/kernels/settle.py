"""Granular flow: loose static pixels fall under gravity and topple to their repose in px/s.

The seed sticks a pixel where it lands, so a pour grows a one-pixel whisker tower.
Falling-sand games let loose material flow instead; here only *loose* cells move
(``Terrain.loose``: cells a deposit wrote, of a material with a ``repose``), and only
in the 16×16 chunks the terrain marked dirty (``Terrain.settle_dirty``), so an idle
world costs nothing at any size.

**Time.**  Settling runs in *passes* at a fixed rate in simulated time, the
sandbox's ``settle_rate`` (passes per second, default :data:`DEFAULT_SETTLE_RATE`),
not once per step: step ``n`` runs the passes numbered ``floor(n·dt·rate)`` up to
``floor((n + 1)·dt·rate)`` (:func:`settle_passes`), so loose matter flows at the same
speed in px/s whatever ``dt`` is (the terrain after a second is the same at dt 1/30
and 1/240 when no pixel is in flight).  A pass moves a cell at most one row down, so
``settle_rate`` is the speed in px/s at which a heap topples down its slope.

**One pass**, by this rule (both twins):

* The dirty chunks are visited in ascending id, the cells of a chunk from its bottom
  row up, left to right; every decision reads the terrain as it was at the start of
  the pass.
* A loose cell with air below wants the cell below.
* Else it tries its two sides, first ``s = +1`` if ``x + y + pass`` is even, else
  ``s = -1``: for ``j = 1 .. reach`` the cells ``(x + s·j, y)`` must be air (the path;
  a solid one ends that side), and if ``(x + s·j, y + 1 .. y + drop)`` are all air it
  wants ``(x + s·j, y + 1)``.  ``drop`` and ``reach`` are the material's quantised
  repose (``Material.repose_steps``): a heap's columns end up differing by at most
  ``drop`` cells, or by one cell per ``reach`` columns.
* When several cells want one target, the first in visiting order takes it and the
  others stay this pass.
* Out of the world is solid here: nothing settles out of it.

**Falling** (part of each pass on every kernel path; the pixels are made by ``engine.physics.settle``): a
cell that wants the cell below, with ``FALL_DEPTH`` (4) air cells or more below it at
the start of the pass, has lost its support.  It leaves the terrain as a moving
pixel at rest in its own cell, so it falls under gravity (exactly, as every pixel
does) and the deposit rules put it back, loose, where it lands; Cortex Command and
Noita dislodge terrain the same way.  A floating run peels into pixels from the
bottom up within the step, so it falls as a block.  Any other move writes the source
as air and the target as the source's material and colour, loose
(:meth:`Terrain.write`, which keeps the counts exact and marks the chunks near both
dirty for the next pass).  Every pixel is kept: a fallen cell's mass moves from the
terrain's count to the moving pixels', so the ledger is unchanged.

:func:`settle_moves_scalar` is the plain-loop twin of :func:`settle_moves` (and,
compiled, the ``kernels="compiled"`` path).  A material plugin changes the flow of
its material through its ``repose`` alone (``systems.materials.water`` spreads up to
eight cells sideways a pass), so its rule runs on every kernel path.

**A step's passes** (about 50 at dt 1/60).  :func:`settle_pass_by_pass` is the
reference: per pass, take the dirty chunks, find the moves, find the falls, and
write them with :meth:`Terrain.write`.  :func:`settle_step_scalar` does the same in
one twin call over the arrays -- the rule (:func:`settle_pass_scalar`), the dirty
chunks, the falls, the writes and their bookkeeping
(:func:`~engine.world.terrain.account_written_scalar`, one revision a pass) -- and
leaves the undo journal, the per-cell overrides and the cell index to
:meth:`Terrain.record_accounted`, once a step; compiled it is the compiled path's
(one compiled call a step, :func:`settle_step`), and a fused compiled step can call
it as it is.  The numpy path runs :func:`settle_step_vector`, which keeps each pass's
candidate cells for the next.  All three give the same terrain, counts, dirty chunks
and fallen cells (``tests/test_settle_step.py``); the fallen cells become moving
pixels once a step, in pass order (``engine.physics.settle``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from pixel_terrain.engine.kernels.columns import TerrainBooks, TerrainGrid
from pixel_terrain.engine.kernels.compiled import twin
from pixel_terrain.engine.limits import MAX_SETTLE_RATE, finite
from pixel_terrain.engine.world import terrain as terrain_module
from pixel_terrain.engine.world.materials import MAX_REPOSE_STEPS, MaterialTable
from pixel_terrain.engine.world.terrain import SETTLE_CHUNK, Terrain, account_written_scalar


#: Settle passes per simulated second: a heap topples at up to this many px/s.  Fast
#: enough that a freed 265-px sand column is at rest (1.3 s)
#: within twice the time a grain takes to fall its height under the default gravity
#: (0.74 s); see ``docs/rules/granular-flow.md``.
DEFAULT_SETTLE_RATE = 3000.0


def check_settle_rate(rate: object) -> float:
    """``rate`` (settle passes per second) as a float in ``(0, MAX_SETTLE_RATE]``, else ``ValueError``."""
    number = finite("settle_rate", rate)
    if not 0.0 < number <= MAX_SETTLE_RATE:
        raise ValueError(f"settle_rate must be settle passes per second in (0, {MAX_SETTLE_RATE:g}], got {rate!r}")
    return number


def settle_passes(steps: int, dt: float, rate: float) -> tuple[int, int]:
    """``(first, count)``: the numbers of the settle passes step ``steps`` runs.

    Pass ``p`` belongs to the step during which simulated time reaches ``p / rate``;
    a whole count of passes (a rate that is a multiple of ``1 / dt``) is exact despite
    float rounding."""
    first = math.floor(steps * dt * rate + 1e-9)
    return first, math.floor((steps + 1) * dt * rate + 1e-9) - first


def _chunk_order(size: int) -> tuple[np.ndarray, np.ndarray]:
    """Offsets of a chunk's cells in visiting order: bottom row first, left to right."""
    oy, ox = np.mgrid[size - 1:-1:-1, 0:size]
    return ox.reshape(-1).astype(np.int64), oy.reshape(-1).astype(np.int64)


_ORDER_X, _ORDER_Y = _chunk_order(SETTLE_CHUNK)


@twin
def settle_moves_scalar(material: np.ndarray, loose: np.ndarray, width: int, height: int,
                        chunks: np.ndarray, chunks_wide: int, drop: np.ndarray, reach: np.ndarray,
                        pass_number: int, claimed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The settle rule as plain loops: ``(sources, targets)`` flat cell indices.

    ``claimed`` is a zeroed uint8 scratch array of one entry per cell; it is zero
    again on return.  Plain loops over numpy arrays and ints, so numba can compile it."""
    capacity = len(chunks) * SETTLE_CHUNK * SETTLE_CHUNK
    sources = np.empty(capacity, dtype=np.int64)
    targets = np.empty(capacity, dtype=np.int64)
    count = settle_pass_scalar(material, loose, width, height, chunks, chunks_wide, drop, reach, pass_number,
                               claimed, sources, targets)
    return sources[:count], targets[:count]


def settle_pass_scalar(material: np.ndarray, loose: np.ndarray, width: int, height: int,
                       chunks: np.ndarray, chunks_wide: int, drop: np.ndarray, reach: np.ndarray,
                       pass_number: int, claimed: np.ndarray, sources: np.ndarray, targets: np.ndarray) -> int:
    """One pass (the body of :func:`settle_moves_scalar`): the loose cells of ``chunks``
    in visiting order, through the rule (:func:`settle_cells_scalar`); its moves written
    into ``sources`` and ``targets`` (room for every cell of ``chunks``; ``sources``
    holds the cells first); returns how many."""
    size = SETTLE_CHUNK
    n = 0
    for c in range(len(chunks)):
        base_x = (int(chunks[c]) % chunks_wide) * size
        base_y = (int(chunks[c]) // chunks_wide) * size
        for oy in range(size - 1, -1, -1):
            y = base_y + oy
            if y >= height:
                continue
            for ox in range(size):
                x = base_x + ox
                if x >= width:
                    break
                if loose[x + y * width] != 0:
                    sources[n] = x + y * width
                    n += 1
    return settle_cells_scalar(material, width, height, sources, n, drop, reach, pass_number, claimed, sources,
                               targets)


def settle_cells_scalar(material: np.ndarray, width: int, height: int, cells: np.ndarray, n: int,
                        drop: np.ndarray, reach: np.ndarray, pass_number: int, claimed: np.ndarray,
                        sources: np.ndarray, targets: np.ndarray) -> int:
    """The rule over the loose cells ``cells[:n]`` in visiting order: each cell's
    wanted cell, the first in order taking it; the moves written into ``sources`` and
    ``targets`` (``sources`` may be ``cells``: a move is written at or before its
    cell's place); returns how many."""
    count = 0
    for i in range(n):
        cell = cells[i]
        y = cell // width
        x = cell - y * width
        k = int(drop[material[cell]])
        if k == 0:
            continue
        target = -1
        if y + 1 < height and material[cell + width] == 0:
            target = cell + width
        else:
            first = 1 if (x + y + pass_number) % 2 == 0 else -1
            for side in range(2):
                s = first if side == 0 else -first
                for j in range(1, int(reach[material[cell]]) + 1):
                    tx = x + s * j
                    if tx < 0 or tx >= width or material[tx + y * width] != 0:
                        break
                    free = True
                    for d in range(1, k + 1):
                        if y + d >= height or material[tx + (y + d) * width] != 0:
                            free = False
                            break
                    if free:
                        target = tx + (y + 1) * width
                        break
                if target >= 0:
                    break
        if target >= 0 and claimed[target] == 0:
            claimed[target] = 1
            sources[count] = cell
            targets[count] = target
            count += 1
    for i in range(count):
        claimed[targets[i]] = 0
    return count


def _may_move_scalar(material: np.ndarray, width: int, cell: int) -> bool:
    """:func:`_may_move` for one cell: air below, or beside as flat neighbours."""
    last = len(material) - 1
    if cell + width <= last and material[cell + width] == 0:
        return True
    return material[max(cell - 1, 0)] == 0 or material[min(cell + 1, last)] == 0


def settle_moves(material: np.ndarray, loose: np.ndarray, width: int, height: int,
                 chunks: np.ndarray, chunks_wide: int, drop: np.ndarray, reach: np.ndarray,
                 pass_number: int) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised :func:`settle_moves_scalar` (no scratch needed): ``(sources, targets)``."""
    return _moves_of(material, width, height, _candidates(material, loose, width, height, chunks, chunks_wide),
                     drop, reach, pass_number)


def _candidates(material: np.ndarray, loose: np.ndarray, width: int, height: int, chunks: np.ndarray,
                chunks_wide: int) -> np.ndarray:
    """The cells of ``chunks`` in visiting order that may move: loose, with air below or
    beside (:func:`_may_move`)."""
    chunks = np.asarray(chunks, dtype=np.int64)
    base_x = (chunks % chunks_wide) * SETTLE_CHUNK
    base_y = (chunks // chunks_wide) * SETTLE_CHUNK
    cells = (base_x + base_y * width)[:, None] + _order_flat(width)[None, :]
    edge = (base_x + SETTLE_CHUNK > width) | (base_y + SETTLE_CHUNK > height)
    if edge.any():  # chunks on the right or bottom edge are cut by the world
        inside = np.ones(cells.shape, dtype=bool)
        inside[edge] = (_ORDER_X[None, :] < (width - base_x[edge])[:, None]) \
            & (_ORDER_Y[None, :] < (height - base_y[edge])[:, None])
        cell = cells[inside]
    else:
        cell = cells.reshape(-1)
    cell = cell[loose[cell] != 0]
    return cell[_may_move(material, width, cell)]


def _may_move(material: np.ndarray, width: int, cell: np.ndarray) -> np.ndarray:
    """Per (loose) cell, whether it has air below or beside: only those can move (every
    side move's path starts there).  The flat neighbours left and right are a superset
    of the side cells (the row's ends see the next row's): the exact rule refuses what it must."""
    last = len(material) - 1
    return ((cell + width <= last) & (material[np.minimum(cell + width, last)] == 0)) \
        | (material[np.maximum(cell - 1, 0)] == 0) | (material[np.minimum(cell + 1, last)] == 0)


def _moves_of(material: np.ndarray, width: int, height: int, cell: np.ndarray, drop: np.ndarray,
              reach: np.ndarray, pass_number: int) -> tuple[np.ndarray, np.ndarray]:
    """The moves of candidate cells ``cell`` (in visiting order, as :func:`_candidates`
    gives them): the rest of :func:`settle_moves`."""
    last = len(material) - 1
    fall = (cell + width <= last) & (material[np.minimum(cell + width, last)] == 0)
    kind = material[cell]
    k = drop[kind]
    settling = k > 0
    if not settling.all():
        cell, fall, kind, k = cell[settling], fall[settling], kind[settling], k[settling]
    target = np.where(fall, cell + width, -1)
    sides = np.flatnonzero(~fall)
    if len(sides):
        target[sides] = _side_targets(material, width, height, cell[sides], k[sides],
                                      reach[kind[sides]], pass_number)
    wants = np.flatnonzero(target >= 0)
    if len(wants) == 0:
        return _NO_MOVES, _NO_MOVES
    # Candidates are in visiting order: a target's first occurrence is its winner.
    wanted = target[wants]
    order = np.argsort(wanted, kind="stable")
    repeat = wanted[order[1:]] == wanted[order[:-1]]
    if repeat.any():
        keep = np.ones(len(wants), dtype=bool)
        keep[order[1:][repeat]] = False
        wants = wants[keep]
    return cell[wants], target[wants]


_NO_MOVES = np.zeros(0, dtype=np.int64)
_ORDER_BY_WIDTH: dict[int, np.ndarray] = {}


def _order_flat(width: int) -> np.ndarray:
    """Flat offsets of a chunk's cells in visiting order, for a world ``width`` wide (cached)."""
    order = _ORDER_BY_WIDTH.get(width)
    if order is None:
        order = _ORDER_BY_WIDTH.setdefault(width, _ORDER_X + _ORDER_Y * width)
    return order


def _side_targets(material: np.ndarray, width: int, height: int, cell: np.ndarray, k: np.ndarray,
                  reach: np.ndarray, pass_number: int) -> np.ndarray:
    """The side move of each cell that cannot fall (flat target, -1 for none): both sides
    and every ``j`` and ``d`` at once, then the scan order of the rule (the first side
    first, the nearest ``j`` first, a side's path ending at its first solid cell)."""
    y, x = np.divmod(cell, width)
    max_reach = min(int(reach.max()), MAX_REPOSE_STEPS)
    if max_reach == 0:
        return np.full(len(cell), -1, dtype=np.int64)
    # (n, 2·reach), in scan order: side s = +1 first when x + y + pass_number is even, else -1,
    # for j = 1..reach, then the other side.
    odd = ((x + y + pass_number) & 1).astype(bool)
    shift = np.where(odd[:, None], -_SIDE_SHIFTS[max_reach], _SIDE_SHIFTS[max_reach])
    tx = x[:, None] + shift
    in_row = tx.view(np.uint64) < width  # 0 <= tx < width
    column = np.where(in_row, cell[:, None] + shift, 0)  # the path cell (tx, y)
    path = in_row & (material[column] == 0)
    # A side's path ends at its first solid cell, and at the material's reach.
    path = np.logical_and.accumulate(path.reshape(len(cell), 2, max_reach), axis=2).reshape(len(cell), -1)
    path &= _SIDE_STEPS[max_reach][None, :] <= reach[:, None]
    good = path
    max_drop, min_drop = int(k.max()), int(k.min())
    below_in_world = int(y.max()) + max_drop < height
    for d in range(1, max_drop + 1):
        if below_in_world:
            open_below = material[np.where(path, column + d * width, 0)] == 0
        else:
            in_world = (y + d < height)[:, None]
            open_below = material[np.where(path & in_world, column + d * width, 0)] == 0
            open_below &= in_world
        if d > min_drop:
            open_below |= (d > k)[:, None]
        good = good & open_below
    nearest = good.argmax(axis=1)
    spot = np.take_along_axis(column, nearest[:, None], axis=1)[:, 0] + width
    return np.where(good.any(axis=1), spot, -1)


# Per reach r: the j of each of the 2·r side cells, and their column shifts +1..+r, -1..-r
# (times the first side's sign: scan order).
_SIDE_STEPS = {r: np.tile(np.arange(1, r + 1, dtype=np.int64), 2) for r in range(1, MAX_REPOSE_STEPS + 1)}
_SIDE_SHIFTS = {r: np.concatenate((np.arange(1, r + 1), -np.arange(1, r + 1))).astype(np.int64)
                for r in range(1, MAX_REPOSE_STEPS + 1)}


# ------------------------------------------------------------- a step's passes
#: A loose cell with at least this many air cells below it falls as a moving pixel
#: (under gravity); a shorter drop is a cell move of the settle pass.
FALL_DEPTH = 4


class SettledStep(NamedTuple):
    """What a step's settle passes did beyond the terrain (which they wrote and accounted).

    ``passes`` is how many passes visited a chunk; ``fallen`` the cells that lost their
    support and left the terrain (in pass order, then visiting order), with their
    ``fallen_material`` and ``fallen_colour``, to become moving pixels at rest in their
    cells; ``filled`` the cells the passes filled (in order; a cell may repeat, and a
    later pass may have emptied it again)."""

    passes: int
    fallen: np.ndarray
    fallen_material: np.ndarray
    fallen_colour: np.ndarray
    filled: np.ndarray


#: What :func:`settle_step_scalar` returns (see there).
StepArrays = tuple[int, int, int, int, int, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                   np.ndarray, np.ndarray]


def _room(buffer: np.ndarray, used: int, more: int) -> np.ndarray:
    """``buffer``, or a copy of its first ``used`` entries with room for ``more`` after them."""
    if used + more <= len(buffer):
        return buffer
    grown = np.empty(max(2 * len(buffer), used + more), dtype=buffer.dtype)
    grown[:used] = buffer[:used]
    return grown


@twin
def settle_step_scalar(terrain: TerrainGrid, books: TerrainBooks, drop: np.ndarray, reach: np.ndarray,
                       first_pass: int, pass_count: int, revision: int, big_write: int, claimed: np.ndarray,
                       touched_mark: np.ndarray, candidate: np.ndarray) -> StepArrays:
    """A step's settle passes ``first_pass .. first_pass + pass_count - 1`` in one call:
    what :func:`settle_pass_by_pass` does with :func:`settle_moves_scalar`, with the
    dirty chunks, the falls and the writes kept in arrays.

    Each pass takes the dirty chunks (``books.settle_mask``, ascending) and clears
    them, keeps those with loose cells (none: the step ends), runs the rule
    (:func:`settle_cells_scalar`, as :func:`settle_pass_scalar` does) over their
    candidate cells in visiting order, finds the cells that fall (``FALL_DEPTH``), writes the
    moves into ``terrain`` and accounts that write as :meth:`Terrain.write` does
    (:func:`~engine.world.terrain.account_written_scalar` at revision ``revision`` plus
    the writes so far; above ``big_write`` cells (``_SETTLE_GRID_WRITE``) it marks the
    chunks on the chunk grid, as a big write does).  A pass that finds no chunk to dirty ends the step.

    The candidates are the cells that may move (loose, air below or beside:
    :func:`_may_move_scalar`; the others the rule refuses): found once per chunk a
    step, when the chunk is first dirty, and after each write asked again of the
    written cells and their neighbours above, left and right, whose answer it may
    change (``candidate`` marks them: bit 0).  So a pass costs its candidates, not
    every cell of its chunks.

    ``claimed``, ``touched_mark`` and ``candidate`` are zeroed uint8 scratch arrays of
    one entry per cell, zero again on return.  Returns ``(passes, writes, chunks visited, first
    changed block row, loose total change, written cells, their material, colour and
    loose mark before the first write, fallen cells, their material and colour, filled
    cells)``: what :meth:`Terrain.record_accounted` and :class:`SettledStep` take."""
    material, colour, loose, width, height = terrain.material, terrain.colour, terrain.loose, terrain.width, \
        terrain.height
    mask, loose_per_chunk, chunks_wide, chunks_high = books.settle_mask, books.loose_per_chunk, books.chunks_wide, \
        books.chunks_high
    size = SETTLE_CHUNK
    last = width * height - 1
    chunks = np.empty(len(mask), dtype=np.int64)
    sources = np.empty(0, dtype=np.int64)
    targets = np.empty(0, dtype=np.int64)
    falls = np.empty(0, dtype=np.bool_)
    moved = np.empty(0, dtype=np.int64)
    moved_old = np.empty(0, dtype=np.uint8)
    moved_loose = np.empty(0, dtype=np.bool_)
    touched = np.empty(256, dtype=np.int64)
    touched_material = np.empty(256, dtype=np.uint8)
    touched_colour = np.empty(256, dtype=np.uint32)
    touched_loose = np.empty(256, dtype=np.uint8)
    fallen = np.empty(64, dtype=np.int64)
    fallen_material = np.empty(64, dtype=np.uint8)
    fallen_colour = np.empty(64, dtype=np.uint32)
    filled = np.empty(256, dtype=np.int64)
    n_touched = n_fallen = n_filled = 0
    passes = writes = work = loose_delta = 0
    first_row = len(books.block_solid) // books.blocks_wide
    low, high = 0, len(mask) - 1  # the chunk ids that may be dirty
    known = np.zeros(len(mask), dtype=np.uint8)  # chunks whose candidates are kept
    this_pass = np.zeros(len(mask), dtype=np.uint8)  # the chunks the pass visits
    listed = np.empty(1024, dtype=np.int64)  # every candidate (and some that no longer are)
    n_listed = 0
    keys = np.empty(0, dtype=np.int64)
    for number in range(first_pass, first_pass + pass_count):
        dirty = False
        n = 0
        for c in range(low, high + 1):
            if mask[c] != 0:
                dirty = True
                mask[c] = 0
                if loose_per_chunk[c] > 0:  # nothing can move in a chunk without loose cells
                    chunks[n] = c
                    n += 1
        if not dirty or n == 0:
            break
        work += n
        passes += 1
        if len(sources) < n * size * size:
            sources = np.empty(n * size * size, dtype=np.int64)
            targets = np.empty(n * size * size, dtype=np.int64)
            falls = np.empty(n * size * size, dtype=np.bool_)
            moved = np.empty(2 * n * size * size, dtype=np.int64)
            moved_old = np.empty(2 * n * size * size, dtype=np.uint8)
            moved_loose = np.empty(2 * n * size * size, dtype=np.bool_)
        for i in range(n):
            c = chunks[i]
            this_pass[c] = 1
            if known[c] == 0:  # first dirty this step: its candidates, from a look at every cell
                known[c] = 1
                listed = _room(listed, n_listed, size * size)
                base_x = (c % chunks_wide) * size
                base_y = (c // chunks_wide) * size
                for y in range(base_y, min(base_y + size, height)):
                    for x in range(base_x, min(base_x + size, width)):
                        cell = x + y * width
                        if loose[cell] != 0 and _may_move_scalar(material, width, cell):
                            candidate[cell] = 1
                            listed[n_listed] = cell
                            n_listed += 1
        # The pass's candidates in visiting order (a key a cell: chunk, row from the
        # bottom, column), and the list kept to the live candidates, each once (bit 1).
        if len(keys) < n_listed:
            keys = np.empty(2 * n_listed, dtype=np.int64)
        m = 0
        kept = 0
        for i in range(n_listed):
            cell = listed[i]
            if candidate[cell] != 1:
                continue
            candidate[cell] = 3
            listed[kept] = cell
            kept += 1
            x = cell % width
            y = cell // width
            c = (y // size) * chunks_wide + x // size
            if this_pass[c] != 0:
                keys[m] = (c * size + size - 1 - y % size) * size + x % size
                m += 1
        n_listed = kept
        for i in range(n_listed):
            candidate[listed[i]] = 1
        for i in range(n):
            this_pass[chunks[i]] = 0
        order = np.sort(keys[:m])
        for i in range(m):
            c = order[i] // (size * size)
            y = (c // chunks_wide) * size + size - 1 - (order[i] // size) % size
            sources[i] = y * width + (c % chunks_wide) * size + order[i] % size
        count = settle_cells_scalar(material, width, height, sources, m, drop, reach, number, claimed, sources,
                                    targets)
        if count == 0:
            low, high = 0, -1  # the mask is clear: the next pass ends the step
            continue
        # The falls, and what every written cell held, read before this pass writes.
        n_moved = 0
        lands = 0
        touched = _room(touched, n_touched, 2 * count)
        touched_material = _room(touched_material, n_touched, 2 * count)
        touched_colour = _room(touched_colour, n_touched, 2 * count)
        touched_loose = _room(touched_loose, n_touched, 2 * count)
        for i in range(count):
            source, target = sources[i], targets[i]
            fall = target == source + width
            if fall:
                for depth in range(1, FALL_DEPTH):
                    below = target + depth * width
                    if below > last or material[below] != 0:
                        fall = False
                        break
            falls[i] = fall
            if not fall:
                lands += 1
            moved[n_moved] = source
            moved_old[n_moved] = material[source]
            moved_loose[n_moved] = False
            n_moved += 1
        for i in range(count):
            if not falls[i]:
                moved[n_moved] = targets[i]
                moved_old[n_moved] = 0
                moved_loose[n_moved] = True
                n_moved += 1
        for i in range(n_moved):
            cell = moved[i]
            if touched_mark[cell] == 0:
                touched_mark[cell] = 1
                touched[n_touched] = cell
                touched_material[n_touched] = material[cell]
                touched_colour[n_touched] = colour[cell]
                touched_loose[n_touched] = loose[cell]
                n_touched += 1
        fallen = _room(fallen, n_fallen, count - lands)
        fallen_material = _room(fallen_material, n_fallen, count - lands)
        fallen_colour = _room(fallen_colour, n_fallen, count - lands)
        filled = _room(filled, n_filled, lands)
        low_y, high_y = height, 0
        for i in range(count):
            source, target = sources[i], targets[i]
            if falls[i]:
                fallen[n_fallen] = source
                fallen_material[n_fallen] = material[source]
                fallen_colour[n_fallen] = colour[source]
                n_fallen += 1
            else:
                material[target] = material[source]
                colour[target] = colour[source]
                filled[n_filled] = target
                n_filled += 1
                high_y = max(high_y, target // width)
            material[source] = 0
            colour[source] = 0
            low_y = min(low_y, source // width)
            high_y = max(high_y, source // width)
        writes += 1
        grid = n_moved > big_write
        row, delta, _ = account_written_scalar(moved[:n_moved], moved_old[:n_moved], moved_loose[:n_moved], material,
                                               width, height, books.solid_by_material, books.block_solid,
                                               books.blocks_wide, loose, loose_per_chunk, chunks_wide,
                                               books.dirty_tiles, books.tiles_wide, not grid, mask,
                                               books.change_stamp, books.near_change_stamp, chunks_high,
                                               revision + writes)
        first_row = min(first_row, row)
        loose_delta += delta
        # The cells whose answer the write may change: the written ones, and those whose
        # cell below, left or right was written (flat neighbours, as _may_move_scalar reads).
        listed = _room(listed, n_listed, 4 * n_moved)
        for i in range(n_moved):
            for asked in (moved[i], moved[i] - width, moved[i] - 1, moved[i] + 1):
                if asked < 0 or asked > last:
                    continue
                if known[((asked // width) // size) * chunks_wide + (asked % width) // size] == 0:
                    continue
                now = loose[asked] != 0 and _may_move_scalar(material, width, asked)
                if now and candidate[asked] == 0:
                    listed[n_listed] = asked
                    n_listed += 1
                candidate[asked] = 1 if now else 0
        if grid:  # a big write marks the chunks it touched and their neighbours (Terrain.mark_settle)
            for i in range(n_moved):
                chunk_x = (moved[i] % width) // size
                chunk_y = (moved[i] // width) // size
                for near_y in range(max(chunk_y - 1, 0), min(chunk_y + 1, chunks_high - 1) + 1):
                    for near_x in range(max(chunk_x - 1, 0), min(chunk_x + 1, chunks_wide - 1) + 1):
                        mask[near_y * chunks_wide + near_x] = 1
        # Every chunk this write marked lies within a chunk row of the rows it wrote.
        low = max(low_y // size - 1, 0) * chunks_wide
        high = (min(high_y // size + 1, chunks_high - 1) + 1) * chunks_wide - 1
    for i in range(n_touched):
        touched_mark[touched[i]] = 0
    for i in range(n_listed):
        candidate[listed[i]] = 0
    return (passes, writes, work, first_row, loose_delta, touched[:n_touched], touched_material[:n_touched],
            touched_colour[:n_touched], touched_loose[:n_touched], fallen[:n_fallen], fallen_material[:n_fallen],
            fallen_colour[:n_fallen], filled[:n_filled])


def settle_step(terrain: Terrain, materials: MaterialTable, first_pass: int, pass_count: int,
                run: Callable[[Callable[..., Any]], Callable[..., Any]] = lambda twin: twin) -> SettledStep:
    """A step's settle passes through :func:`settle_step_scalar` (as ``run`` runs a twin:
    plain, or compiled), then the rest of the write bookkeeping
    (:meth:`Terrain.record_accounted`); the same result as :func:`settle_pass_by_pass`."""
    size = terrain.width * terrain.height
    if terrain.settle_scratch is None:
        terrain.settle_scratch = np.zeros(size, dtype=np.uint8)
    if terrain.settle_touched is None:
        terrain.settle_touched = np.zeros(size, dtype=np.uint8)
    if terrain.settle_candidates is None:
        terrain.settle_candidates = np.zeros(size, dtype=np.uint8)
    cells = terrain.kernel_arrays()
    grid = TerrainGrid(material=cells.material, colour=cells.colour, loose=cells.loose, width=terrain.width,
                       height=terrain.height)
    with terrain.kernel_writes():  # (an error in here leaves the books to be recounted by the undo)
        (passes, writes, work, first_row, loose_delta, touched, touched_material, touched_colour, touched_loose,
         fallen, fallen_material, fallen_colour, filled) = run(settle_step_scalar)(
            grid, terrain.books(), materials.repose_drop_column, materials.repose_reach_column, int(first_pass),
            int(pass_count), int(terrain.revision), int(terrain_module._SETTLE_GRID_WRITE), terrain.settle_scratch,
            terrain.settle_touched, terrain.settle_candidates)
        try:
            terrain.record_accounted(touched, touched_material, touched_colour, touched_loose, writes, first_row,
                                     loose_delta)
        except BaseException:
            # Not journaled (or not wholly): the cells go back as they were, so an undo
            # finds them so (a journaled entry puts back the same values).
            cells.material[touched], cells.colour[touched], cells.loose[touched] = \
                touched_material, touched_colour, touched_loose
            raise
    terrain.settle_work += int(work)
    return SettledStep(int(passes), fallen, fallen_material, fallen_colour, filled)


MovesOfPass = Callable[[Terrain, MaterialTable, np.ndarray, int], tuple[np.ndarray, np.ndarray]]


def settle_pass_by_pass(terrain: Terrain, materials: MaterialTable, first_pass: int, pass_count: int,
                        moves: MovesOfPass) -> SettledStep:
    """A step's settle passes one at a time: ``moves`` (a kernel path's ``settle``) finds
    each pass's moves, :meth:`Terrain.write` applies them.  Stops once no chunk is dirty,
    or none of the dirty ones has a loose cell."""
    passes = 0
    fallen: list[np.ndarray] = []
    fallen_material: list[np.ndarray] = []
    fallen_colour: list[np.ndarray] = []
    filled: list[np.ndarray] = []
    for number in range(first_pass, first_pass + pass_count):
        if not terrain.settle_dirty:
            break
        chunks = terrain.settle_dirty.ids()
        terrain.settle_dirty.clear()
        chunks = chunks[terrain.loose_per_chunk[chunks] > 0]  # nothing can move in a chunk without loose cells
        if len(chunks) == 0:
            break
        passes += 1
        terrain.settle_work += len(chunks)
        sources, targets = moves(terrain, materials, chunks, number)
        if len(sources) == 0:
            continue
        ids = terrain.material[sources]
        colours = terrain.colour[sources]
        # A cell that would fall into a shaft of FALL_DEPTH air cells or more (at the start
        # of the pass; out of the world is solid) has lost its support.
        falls = targets == sources + terrain.width
        if falls.any():
            last = len(terrain.material) - 1
            for depth in range(1, FALL_DEPTH):
                below = targets + depth * terrain.width
                falls &= (below <= last) & (terrain.material[np.minimum(below, last)] == 0)
            fallen.append(sources[falls])
            fallen_material.append(ids[falls])
            fallen_colour.append(colours[falls])
            lands = ~falls
            targets, land_ids, land_colours = targets[lands], ids[lands], colours[lands]
        else:
            land_ids, land_colours = ids, colours
        terrain.write(np.concatenate((sources, targets)), np.concatenate((np.zeros_like(ids), land_ids)),
                      np.concatenate((np.zeros_like(colours), land_colours)),
                      loose=np.concatenate((np.zeros(len(sources), dtype=bool), np.ones(len(targets), dtype=bool))))
        filled.append(targets)
    return SettledStep(passes, _joined(fallen, np.int64), _joined(fallen_material, np.uint8),
                       _joined(fallen_colour, np.uint32), _joined(filled, np.int64))


def _joined(parts: list[np.ndarray], dtype: type) -> np.ndarray:
    return np.concatenate(parts).astype(dtype, copy=False) if parts else np.zeros(0, dtype=dtype)


def settle_step_vector(terrain: Terrain, materials: MaterialTable, first_pass: int, pass_count: int) -> SettledStep:
    """:func:`settle_pass_by_pass` with :func:`settle_moves`, for less: the cells that may
    move (loose, air below or beside: :func:`_may_move`) are found once per chunk a
    step, when the chunk is first dirty, and after each pass only the written cells and
    their neighbours above, left and right (whose answer the write may change) are
    asked again.  Each pass then takes the candidates of its dirty chunks in visiting
    order: the very cells :func:`settle_moves` would find, so the same moves."""
    width, height, chunks_wide = terrain.width, terrain.height, terrain.chunks_wide
    size = width * height
    if terrain.settle_candidates is None:
        terrain.settle_candidates = np.zeros(size, dtype=np.uint8)
    candidate = terrain.settle_candidates  # 1 on this step's candidate cells; zero again on return
    known = np.zeros(terrain.chunks_wide * terrain.chunks_high, dtype=bool)  # chunks whose candidates are kept
    listed = _NO_MOVES  # every candidate cell (and some that no longer are)
    drop, reach = materials.repose_drop_column, materials.repose_reach_column
    passes = 0
    fallen: list[np.ndarray] = []
    fallen_material: list[np.ndarray] = []
    fallen_colour: list[np.ndarray] = []
    filled: list[np.ndarray] = []
    try:
        for number in range(first_pass, first_pass + pass_count):
            if not terrain.settle_dirty:
                break
            chunks = terrain.settle_dirty.ids()
            terrain.settle_dirty.clear()
            chunks = chunks[terrain.loose_per_chunk[chunks] > 0]  # nothing can move in a chunk without loose cells
            if len(chunks) == 0:
                break
            passes += 1
            terrain.settle_work += len(chunks)
            material, loose = terrain.material, terrain.loose
            new = chunks[~known[chunks]]
            if len(new):
                found = _candidates(material, loose, width, height, new, chunks_wide)
                candidate[found] = 1
                listed = np.concatenate((listed, found))
                known[new] = True
            listed = listed[candidate[listed] != 0]
            # This pass's candidates: those in its dirty chunks, in visiting order (one
            # key a cell: chunk, then row from the bottom, then column), once each.
            y, x = np.divmod(listed, width)
            chunk = (y // SETTLE_CHUNK) * chunks_wide + x // SETTLE_CHUNK
            dirty = np.zeros(len(known), dtype=bool)
            dirty[chunks] = True
            inside = dirty[chunk]
            key = (chunk[inside] * SETTLE_CHUNK + (SETTLE_CHUNK - 1 - y[inside] % SETTLE_CHUNK)) * SETTLE_CHUNK \
                + x[inside] % SETTLE_CHUNK
            order = np.argsort(key, kind="stable")
            cell = listed[inside][order]
            if len(cell) > 1:
                once = np.ones(len(cell), dtype=bool)
                once[1:] = key[order][1:] != key[order][:-1]
                cell = cell[once]
            sources, targets = _moves_of(material, width, height, cell, drop, reach, number)
            if len(sources) == 0:
                continue
            ids = material[sources]
            colours = terrain.colour[sources]
            falls = targets == sources + width
            if falls.any():
                for depth in range(1, FALL_DEPTH):
                    below = targets + depth * width
                    falls &= (below < size) & (material[np.minimum(below, size - 1)] == 0)
                fallen.append(sources[falls])
                fallen_material.append(ids[falls])
                fallen_colour.append(colours[falls])
                lands = ~falls
                targets, land_ids, land_colours = targets[lands], ids[lands], colours[lands]
            else:
                land_ids, land_colours = ids, colours
            written = np.concatenate((sources, targets))
            terrain.write(written, np.concatenate((np.zeros_like(ids), land_ids)),
                          np.concatenate((np.zeros_like(colours), land_colours)),
                          loose=np.concatenate((np.zeros(len(sources), dtype=bool),
                                                np.ones(len(targets), dtype=bool))))
            filled.append(targets)
            # The cells whose answer the write may change: the written ones, and those
            # whose cell below, left or right was written (flat neighbours, as _may_move reads).
            asked = np.concatenate((written, written - width, written - 1, written + 1))
            asked = asked[(asked >= 0) & (asked < size)]
            ay, ax = np.divmod(asked, width)
            asked = asked[known[(ay // SETTLE_CHUNK) * chunks_wide + ax // SETTLE_CHUNK]]
            now = (terrain.loose[asked] != 0) & _may_move(terrain.material, width, asked)
            listed = np.concatenate((listed, asked[now & (candidate[asked] == 0)]))
            candidate[asked] = now
    finally:
        candidate[listed] = 0
    return SettledStep(passes, _joined(fallen, np.int64), _joined(fallen_material, np.uint8),
                       _joined(fallen_colour, np.uint32), _joined(filled, np.int64))
