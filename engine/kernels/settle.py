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

**Falling** (``engine.physics.settle``, the same code after every kernel path): a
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
"""

from __future__ import annotations

import math

import numpy as np

from pixel_terrain.engine.kernels.compiled import twin
from pixel_terrain.engine.limits import MAX_SETTLE_RATE, finite
from pixel_terrain.engine.world.materials import MAX_REPOSE_STEPS
from pixel_terrain.engine.world.terrain import SETTLE_CHUNK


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
    size = SETTLE_CHUNK
    capacity = len(chunks) * size * size
    sources = np.empty(capacity, dtype=np.int64)
    targets = np.empty(capacity, dtype=np.int64)
    count = 0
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
                cell = x + y * width
                if loose[cell] == 0:
                    continue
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
    return sources[:count], targets[:count]


def settle_moves(material: np.ndarray, loose: np.ndarray, width: int, height: int,
                 chunks: np.ndarray, chunks_wide: int, drop: np.ndarray, reach: np.ndarray,
                 pass_number: int) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised :func:`settle_moves_scalar` (no scratch needed): ``(sources, targets)``."""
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
    # Only cells with air below or beside can move (every side move's path starts
    # there).  The flat neighbours left and right are a superset of the side cells (the
    # row's ends see the next row's): the exact rule below refuses what it must.
    last = len(material) - 1
    fall = (cell + width <= last) & (material[np.minimum(cell + width, last)] == 0)
    near_air = fall | (material[np.maximum(cell - 1, 0)] == 0) | (material[np.minimum(cell + 1, last)] == 0)
    cell, fall = cell[near_air], fall[near_air]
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
