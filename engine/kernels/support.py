"""Structural support: terrain a blast leaves without enough support falls.

A carve removes cells; what it leaves may hang in the air (an island cut free, a
ledge whose root was blown away) or stand on a neck too thin for the load above it
(a tower whose foot was shot through).  Noita and Cortex Command drop such terrain;
this rule says exactly which, from each material's ``bearing``
(``engine.world.materials``): the load, in cells of terrain, one cell of it carries.

**The rule** (both twins), run after every blast over a *window*: the blast's box
(its inclusive cell box, ``Terrain``'s cells whose centre may lie inside the radius)
grown by ``SUPPORT_REACH`` cells on every side and cut to the world.  For every row
``y`` of the window from the blast box's top row on (``y`` above the window's top
row), the *section* at ``y``:

* the *pieces above* it are the 4-connected components of the solid cells of the
  window's rows above ``y`` (loose cells too: rubble passes load on);
* a piece's *base* is the cells of row ``y`` under one of its cells in row ``y - 1``;
  its *capacity* the sum of their materials' ``bearing`` (unlimited for an *anchor* --
  a cell of a material with ``bearing=None``, or one made indestructible by its own
  strength override of 1 (``Terrain.cell_strength``) -- and for every cell of the
  window's bottom row: the world's floor, or terrain the window does not see);
* a piece *gives way* when it has a cell in the blast box grown by one cell (it is
  what the blast touched), it reaches no edge of the window (the world's edges
  included: what reaches beyond is held by what the rule does not see), it holds no
  anchor (metal, an indestructible cell), and its
  cell count exceeds its capacity.  An island (no base) of any finite material gives
  way; a tower shot through at its foot gives way once the load per cell of its
  neck exceeds the rock's bearing.

The cells of every piece that gives way, in any section, leave the terrain
(``engine.physics``, after the carve): each becomes a moving pixel of mass 1 at rest
at its cell's centre, with its material and colour, so the piece falls under gravity
as a block and lands as loose rubble where the deposit rules put it (and the rubble
then flows to its material's repose).  The terrain's count goes to the moving
pixels': the ledger is unchanged.

**Cost.**  The window is at most ``(2·(SUPPORT_REACH + r) + 1)²`` cells, read once
(a union-find over each row's runs of solid cells, top row first), whatever the
world's size; nothing runs without a blast, nor after a blast that carved nothing.
Its memory is a few words per run of solid cells, and two per cell of the window
only when something falls.
Sections are tested only from the blast's top row down: a section above it neither
lost cells nor bears a changed piece.

:func:`collapse_cells_scalar` is the plain-loop twin (and, compiled, the
``kernels="compiled"`` path); :func:`collapse_cells` is the numpy fallback (rows as
runs of solid cells), held to it by hypothesis tests.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from pixel_terrain.engine.kernels.compiled import twin
from pixel_terrain.engine.world.materials import UNLIMITED_BEARING as UNLIMITED

if TYPE_CHECKING:
    from pixel_terrain.engine.sandbox import Sandbox

#: How far beyond a blast's box the rule looks, in cells: a piece that reaches
#: farther is held.  Bounds the work of one blast whatever the world's size.
SUPPORT_REACH = 256

_OPEN, _TOUCHED, _ANCHORED = 1, 2, 4


def support_window(width: int, height: int, bx0: int, by0: int, bx1: int, by1: int,
                   reach: int) -> tuple[int, int, int, int]:
    """The window ``(x0, y0, x1, y1)`` (inclusive) the rule reads for a blast box."""
    return max(bx0 - reach, 0), max(by0 - reach, 0), min(bx1 + reach, width - 1), min(by1 + reach, height - 1)


def _find(parent: np.ndarray, k: int) -> int:
    """Union-find root of ``k`` (with path halving)."""
    while parent[k] != k:
        parent[k] = parent[parent[k]]
        k = parent[k]
    return k


def _endless(bearing: np.ndarray, cell_strength: np.ndarray, kind: int, cell: int) -> bool:
    """Whether solid ``cell`` of material ``kind`` carries any load: its material's bearing
    is unlimited, or it is indestructible by its own strength override (1 or more)."""
    if bearing[kind] == UNLIMITED:
        return True
    return len(cell_strength) > 0 and cell_strength[cell] >= 1.0


def _union(parent: np.ndarray, sums: np.ndarray, flags: np.ndarray, a: int, b: int) -> None:
    """Join the pieces of ``a`` and ``b`` (the lower index roots them), adding their
    ``sums`` rows (cell count, sum of x, sum of y) and joining their flags."""
    ra = _find(parent, a)
    rb = _find(parent, b)
    if ra == rb:
        return
    if rb < ra:
        ra, rb = rb, ra
    parent[rb] = ra
    for k in range(3):
        sums[ra, k] += sums[rb, k]
    flags[ra] |= flags[rb]


@twin
def collapse_cells_scalar(material: np.ndarray, width: int, height: int, bearing: np.ndarray,
                          cell_strength: np.ndarray, bx0: int, by0: int, bx1: int, by1: int,
                          reach: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every piece that gives way after a blast whose box is ``(bx0, by0)..(bx1, by1)``
    (the rule in the module docstring), as plain loops (a union-find over the runs of
    solid cells of each row, top row first): ``(cells, piece, pieces)``.

    ``cells`` are the flat cells that fall (ascending), ``piece`` the index of the piece
    each belongs to (the lowest section's, where pieces nest) and ``pieces`` one row
    per piece that gave way, in (section row, first cell in the row above it) order:
    ``(section row, cell count, sum of x, sum of y, first and last x of its base (-1, -1:
    none))``.  ``bearing`` is the per-material column of loads (``UNLIMITED``: no limit);
    ``cell_strength`` the terrain's per-cell strength overrides (empty: none), a cell of
    strength 1 or more being an anchor too."""
    wx0, wy0, wx1, wy1 = support_window(width, height, bx0, by0, bx1, by1, reach)
    ww = wx1 - wx0 + 1
    wh = wy1 - wy0 + 1
    if ww <= 0 or wh <= 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros((0, 6), dtype=np.int64)
    cells = ww * wh
    # Per run of solid cells in a row (counted first): every entry is written when its
    # run is found, and a root's capacity when its row's stamp is set, so only the
    # stamps are cleared -- what a blast costs is two passes over its window's cells and
    # a union-find over its runs.
    most = 1
    for y in range(wy0, wy1 + 1):
        for wx in range(ww):
            if material[wx + wx0 + y * width] != 0 and (wx == 0 or material[wx - 1 + wx0 + y * width] == 0):
                most += 1
    run_start = np.empty(most, dtype=np.int64)   # window x of its first cell
    run_end = np.empty(most, dtype=np.int64)     # window x after its last cell
    parent = np.empty(most, dtype=np.int64)
    sums = np.empty((most, 3), dtype=np.int64)   # per root: cell count, sum of x, sum of y
    flags = np.empty(most, dtype=np.uint8)
    capacity = np.empty(most, dtype=np.int64)
    unlimited = np.empty(most, dtype=np.uint8)
    base_first = np.empty(most, dtype=np.int64)
    base_last = np.empty(most, dtype=np.int64)
    stamp = np.zeros(most, dtype=np.int64)
    fail_cell = np.empty(most, dtype=np.int64)
    pieces = np.empty((most, 6), dtype=np.int64)
    failures = 0
    first_section = max(by0, wy0 + 1)
    runs = 0
    prev_first = 0   # while row y joins: row y - 1's runs are prev_first .. row_first - 1
    row_first = 0
    for y in range(wy0, wy1 + 1):
        r = y - wy0
        if y >= first_section:
            floor = y == wy1
            # Each piece with a run in row y - 1 (runs row_first ..): its capacity over row y ...
            for k in range(row_first, runs):
                root = _find(parent, k)
                if stamp[root] != 2 * y + 1:
                    stamp[root] = 2 * y + 1
                    capacity[root] = 0
                    unlimited[root] = 0
                    base_first[root] = -1
                    base_last[root] = -1
                for wx in range(run_start[k], run_end[k]):
                    below = material[wx + wx0 + y * width]
                    if below != 0:
                        if base_first[root] < 0:
                            base_first[root] = wx + wx0
                        base_last[root] = wx + wx0
                        if floor or _endless(bearing, cell_strength, below, wx + wx0 + y * width):
                            unlimited[root] = 1
                        else:
                            capacity[root] += bearing[below]
            # ... then whether it gives way (each piece once, at its first run in the row).
            for k in range(row_first, runs):
                root = _find(parent, k)
                if stamp[root] != 2 * y + 1:
                    continue
                stamp[root] = 2 * y + 2
                if flags[root] & _TOUCHED and not flags[root] & (_OPEN | _ANCHORED) and unlimited[root] == 0 \
                        and sums[root, 0] > capacity[root]:
                    fail_cell[failures] = run_start[k] + (r - 1) * ww
                    pieces[failures, 0] = y
                    pieces[failures, 1] = sums[root, 0]
                    pieces[failures, 2] = sums[root, 1]
                    pieces[failures, 3] = sums[root, 2]
                    pieces[failures, 4] = base_first[root]
                    pieces[failures, 5] = base_last[root]
                    failures += 1
        # Row y's runs join the pieces.
        prev_first = row_first
        row_first = runs
        touched_row = by0 - 1 <= y <= by1 + 1
        j = prev_first
        wx = 0
        while wx < ww:
            if material[wx + wx0 + y * width] == 0:
                wx += 1
                continue
            s = wx
            f = 0
            while wx < ww and material[wx + wx0 + y * width] != 0:
                if _endless(bearing, cell_strength, material[wx + wx0 + y * width], wx + wx0 + y * width):
                    f |= _ANCHORED
                wx += 1
            k = runs
            runs += 1
            run_start[k] = s
            run_end[k] = wx
            parent[k] = k
            sums[k, 0] = wx - s
            sums[k, 1] = (wx - s) * wx0 + (s + wx - 1) * (wx - s) // 2
            sums[k, 2] = (wx - s) * y
            if s == 0 or wx == ww or r == 0:
                f |= _OPEN
            if touched_row and s + wx0 <= bx1 + 1 and wx - 1 + wx0 >= bx0 - 1:
                f |= _TOUCHED
            flags[k] = f
            # Join the runs of row y - 1 that share a column with it.
            while j < row_first and run_end[j] <= s:
                j += 1
            i = j
            while i < row_first and run_start[i] < wx:
                _union(parent, sums, flags, k, i)
                i += 1
    # Mark the pieces that gave way: a flood over rows above each failed section,
    # lowest section first (its piece holds those above it it is joined to).
    if failures == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros((0, 6), dtype=np.int64)
    falls = np.zeros(cells, dtype=np.int64)   # 1 + the piece a cell falls with
    stack = np.empty(cells, dtype=np.int64)
    total = 0
    for f_index in range(failures - 1, -1, -1):
        start = fail_cell[f_index]
        if falls[start] != 0:
            continue
        rows = pieces[f_index, 0] - wy0  # window rows 0 .. rows - 1
        falls[start] = f_index + 1
        total += 1
        top = 0
        stack[top] = start
        top += 1
        while top > 0:
            top -= 1
            i = stack[top]
            ix = i % ww
            iy = i // ww
            for step in range(4):
                jx = ix
                jy = iy
                if step == 0:
                    jx = ix - 1
                elif step == 1:
                    jx = ix + 1
                elif step == 2:
                    jy = iy - 1
                else:
                    jy = iy + 1
                if jx < 0 or jx >= ww or jy < 0 or jy >= rows:
                    continue
                j = jx + jy * ww
                if falls[j] != 0 or material[(jx + wx0) + (jy + wy0) * width] == 0:
                    continue
                falls[j] = f_index + 1
                total += 1
                stack[top] = j
                top += 1
    out = np.empty(total, dtype=np.int64)
    owner = np.empty(total, dtype=np.int64)
    n = 0
    for i in range(cells):
        if falls[i] != 0:
            out[n] = (i % ww + wx0) + (i // ww + wy0) * width
            owner[n] = falls[i] - 1
            n += 1
    return out, owner, pieces[:failures].copy()


def collapse_cells(material: np.ndarray, width: int, height: int, bearing: np.ndarray,
                   cell_strength: np.ndarray, bx0: int, by0: int, bx1: int, by1: int,
                   reach: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The numpy fallback of :func:`collapse_cells_scalar` (the same three arrays): the
    window's runs of solid cells, their loads, flags and links between rows all at once;
    then the union-find over runs, row by row, on plain lists."""
    wx0, wy0, wx1, wy1 = support_window(width, height, bx0, by0, bx1, by1, reach)
    if wx1 < wx0 or wy1 < wy0:
        return _NO_CELLS, _NO_CELLS, _NO_PIECES
    rows_in, ww = wy1 - wy0 + 1, wx1 - wx0 + 1
    flat = material.reshape(height, width)[wy0:wy1 + 1, wx0:wx1 + 1].reshape(-1)
    cell = np.flatnonzero(flat)                   # the window's solid cells, row-major
    load = bearing[flat[cell]]
    endless = load == UNLIMITED
    if len(cell_strength):
        row_of, column_of = np.divmod(cell, wx1 - wx0 + 1)
        endless |= cell_strength[(column_of + wx0) + (row_of + wy0) * width] >= 1.0
    load_sum = np.concatenate(([0], np.cumsum(np.where(endless, 0, load))))
    endless_sum = np.concatenate(([0], np.cumsum(endless, dtype=np.int64)))
    # Every run, in row-major order (where a solid cell does not follow the one before
    # it in its row): its row, first column and the column after it.
    begins = np.ones(len(cell), dtype=bool)
    begins[1:] = (cell[1:] != cell[:-1] + 1) | (cell[1:] % ww == 0)
    first_at = np.flatnonzero(begins)
    after_at = np.append(first_at[1:], len(cell))
    runs = len(first_at)
    row, start = np.divmod(cell[first_at], ww)
    length = after_at - first_at
    end = start + length
    row_first = np.searchsorted(row, np.arange(rows_in + 1)).tolist()
    flags = np.where((start == 0) | (end == ww) | (row == 0), _OPEN, 0)
    touched = (row + wy0 >= by0 - 1) & (row + wy0 <= by1 + 1) & (start + wx0 <= bx1 + 1) & (end - 1 + wx0 >= bx0 - 1)
    flags |= np.where(touched, _TOUCHED, 0)
    flags |= np.where(endless_sum[after_at] - endless_sum[first_at] > 0, _ANCHORED, 0)
    # What a run bears on the row under it (for the section there): the bearing summed
    # over the solid cells under its columns, whether any of them is unlimited (or in
    # the window's bottom row), and the first and last of them.
    lo_cell = np.searchsorted(cell, (row + 1) * ww + start)
    hi_cell = np.searchsorted(cell, (row + 1) * ww + end)
    solid_under = hi_cell - lo_cell
    capacity_under = load_sum[hi_cell] - load_sum[lo_cell]
    unlimited_under = (endless_sum[hi_cell] - endless_sum[lo_cell] > 0) | ((row + 1 == rows_in - 1) & (solid_under > 0))
    last_cell = len(cell) - 1
    base_first = np.where(solid_under > 0, cell[np.minimum(lo_cell, last_cell)] % ww + wx0, -1)
    base_last = np.where(solid_under > 0, cell[np.maximum(hi_cell - 1, 0)] % ww + wx0, -1)
    # Links: the runs of row r - 1 sharing a column with each run of row r.
    stride = ww + 1
    lo = np.searchsorted(row * stride + end, (row - 1) * stride + start, side="right")
    hi = np.searchsorted(row * stride + start, (row - 1) * stride + end, side="left")
    lo_list, hi_list = lo.tolist(), hi.tolist()
    parent = list(range(runs))
    count = length.tolist()
    sum_x = (length * wx0 + (start + end - 1) * length // 2).tolist()
    sum_y = (length * (row + wy0)).tolist()
    flag = flags.tolist()
    cap_list, solid_under_list, endless_list = capacity_under.tolist(), solid_under.tolist(), unlimited_under.tolist()
    first_list, last_list = base_first.tolist(), base_last.tolist()

    def find(k: int) -> int:
        while parent[k] != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k

    failures: list[tuple[int, list[int]]] = []   # (first run in the row above, piece row)
    first_section = max(by0, wy0 + 1)
    for r in range(rows_in):
        y = r + wy0
        if y >= first_section:
            capacity: dict[int, int] = {}
            unlimited: dict[int, bool] = {}
            base: dict[int, list[int]] = {}
            first_run: dict[int, int] = {}   # per piece, its first run in row y - 1
            for k in range(row_first[r - 1], row_first[r]):
                root = find(k)
                if root not in capacity:
                    capacity[root] = 0
                    unlimited[root] = False
                    base[root] = [-1, -1]
                    first_run[root] = k
                capacity[root] += cap_list[k]
                unlimited[root] = unlimited[root] or endless_list[k]
                if solid_under_list[k] > 0:
                    if base[root][0] < 0:
                        base[root][0] = first_list[k]
                    base[root][1] = last_list[k]
            for root, run in first_run.items():
                f = flag[root]
                if f & _TOUCHED and not f & (_OPEN | _ANCHORED) and not unlimited[root] \
                        and count[root] > capacity[root]:
                    failures.append((run, [y, count[root], sum_x[root], sum_y[root], *base[root]]))
        # Row y's runs join the pieces of row y - 1 they share a column with.
        for k in range(row_first[r], row_first[r + 1]):
            for j in range(lo_list[k], hi_list[k]):
                a, b = find(k), find(j)
                if a != b:
                    if b < a:
                        a, b = b, a
                    parent[b] = a
                    count[a] += count[b]
                    sum_x[a] += sum_x[b]
                    sum_y[a] += sum_y[b]
                    flag[a] |= flag[b]
    if not failures:
        return _NO_CELLS, _NO_CELLS, _NO_PIECES
    # The runs of each piece that gave way: over the links among the rows above its
    # section, lowest section first (its piece holds those above it it is joined to).
    neighbours: list[list[int]] = [[] for _ in range(runs)]
    for k in range(runs):
        for j in range(lo_list[k], hi_list[k]):
            neighbours[k].append(j)
            neighbours[j].append(k)
    run_row = row.tolist()
    owner = np.full(runs, -1, dtype=np.int64)
    for index in range(len(failures) - 1, -1, -1):
        first, piece = failures[index]
        if owner[first] >= 0:
            continue
        rows = piece[0] - wy0
        owner[first] = index
        pending = [first]
        while pending:
            k = pending.pop()
            for j in neighbours[k]:
                if owner[j] < 0 and run_row[j] < rows:
                    owner[j] = index
                    pending.append(j)
    out = np.full((rows_in, ww), -1, dtype=np.int64)
    for k in np.flatnonzero(owner >= 0).tolist():
        out[run_row[k], int(start[k]):int(end[k])] = owner[k]
    rows_at, cols_at = np.nonzero(out >= 0)
    cells = ((cols_at + wx0) + (rows_at + wy0) * width).astype(np.int64)
    pieces = np.array([piece for _, piece in failures], dtype=np.int64).reshape(-1, 6)
    return cells, out[rows_at, cols_at], pieces


_NO_CELLS = np.zeros(0, dtype=np.int64)
_NO_PIECES = np.zeros((0, 6), dtype=np.int64)


def blast_box(width: int, height: int, x: float, y: float, radius: float) -> tuple[int, int, int, int]:
    """The inclusive cell box of a blast of ``radius`` at ``(x, y)``, cut to the world
    (the box ``engine.kernels.carve`` scans)."""
    return (max(math.floor(x - radius), 0), max(math.floor(y - radius), 0),
            min(math.ceil(x + radius), width - 1), min(math.ceil(y + radius), height - 1))


def drop_unsupported(sb: Sandbox, x: float, y: float, radius: float) -> int:
    """After a blast at ``(x, y)`` carved: every piece that gives way (the rule above)
    leaves the terrain as moving pixels in its cells, at rest or tipping over
    (:func:`tipping_velocities`); returns how many cells fell."""
    terrain = sb.terrain
    box = blast_box(terrain.width, terrain.height, x, y, radius)
    if box[0] > box[2] or box[1] > box[3]:
        return 0
    cells, piece, pieces = sb.kernels.collapse(terrain, sb.materials, box)
    if len(cells) == 0:
        return 0
    kinds = terrain.material[cells]
    colours = terrain.colour[cells]
    terrain.write(cells, 0, 0)
    row, column = np.divmod(cells, terrain.width)
    vx, vy = tipping_velocities(column + 0.5, row + 0.5, pieces[piece], sb.gravity)
    sb.pixels.add(column + 0.5, row + 0.5, vx, vy, kinds, colours, 1)
    return len(cells)


def tipping_velocities(x: np.ndarray, y: np.ndarray, piece: np.ndarray,
                       gravity: float) -> tuple[np.ndarray, np.ndarray]:
    """The velocity of each falling cell at ``(x, y)`` (its centre), from the row of
    ``pieces`` (see :func:`collapse_cells_scalar`) of the piece it falls with.

    A piece whose centre of mass lies over its base (or that has no base: an island)
    drops at rest.  One whose centre of mass lies beyond its base's last cell on one
    side *tips over* that side: it turns about the base's outer corner ``P`` (on the
    section row), each cell moving as a rigid body turning at ``ω = √(g / L)`` (``L``
    the distance from ``P`` to the centre of mass: the rate at which a body of that
    size topples), so a tower shot through at one side of its foot falls over that
    side instead of onto its own stump.  No gravity (``g <= 0``): at rest."""
    count = piece[:, 1].astype(np.float64)
    centre_x = (2 * piece[:, 2] + piece[:, 1]) / (2 * count)
    centre_y = (2 * piece[:, 3] + piece[:, 1]) / (2 * count)
    first, last = piece[:, 4], piece[:, 5]
    has_base = first >= 0
    left = has_base & (centre_x < first)
    right = has_base & (centre_x > last + 1)
    pivot_x = np.where(left, first, last + 1).astype(np.float64)
    pivot_y = piece[:, 0].astype(np.float64)
    arm = np.hypot(centre_x - pivot_x, centre_y - pivot_y)
    tips = (left | right) & (gravity > 0.0)
    omega = np.where(tips, np.sqrt(max(gravity, 0.0) / np.where(tips, arm, 1.0)), 0.0)
    turn = np.where(left, omega, -omega)    # left: the top goes to -x
    dx, dy = x - pivot_x, y - pivot_y
    return turn * dy, -turn * dx
