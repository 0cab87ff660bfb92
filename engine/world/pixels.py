"""The dynamic-pixel store: every moving pixel as one row of struct-of-arrays columns.

The seed keeps dynamic pixels as objects in a list (O(n) removal, garbage for the
collector); its Step 7 recommends arrays of primitives.  This store owns numpy
columns with pooled capacity that grows geometrically, so adding and removing
pixels reallocates rarely and never creates a Python object per pixel.

Columns (length ``len(store)`` through the read-only views): ``x``, ``y`` (float64
position, px), ``prev_x``, ``prev_y`` (position at the start of the step),
``vx``, ``vy`` (px/s), ``material`` (uint8), ``colour`` (uint32 B,G,R,A), ``mass``
(int64: the number of terrain pixels this moving pixel stands for).

One more column, ``parked`` (int64), is a cache rather than state: 0 for a pixel
that is not waiting, else one more than the terrain revision at which it was found
waiting inside solid with no way out (see "parking" in ``engine.physics``).  It
changes no result -- a parked pixel is one whose search would fail again -- so it is
neither saved nor hashed (:meth:`PixelStore.snapshot` leaves it out; a loaded pixel
starts unparked and parks again at its first search), but it is compacted, grown and
rolled back with the other columns, so an undone step undoes its parking too.

Removal is a stable compaction, so pixel order -- which decides who wins a
contested cell -- is the order of creation.

Transactions (:meth:`PixelStore.begin` / :meth:`commit` / :meth:`rollback`) let a
step be undone without copying the store up front: a column is copied into a spare
buffer the first time it is handed out writable (copy-on-write), a column that is
about to be overwritten whole (:meth:`PixelStore.fresh_column`) or compacted
(:meth:`PixelStore.keep`) is written into the spare buffer with no copy at all, and
appended rows need nothing saved.  The untouched original is the snapshot; after a
commit it becomes the spare buffer for the next step, so a step allocates nothing.
The price is memory: once stepped, the store holds up to two buffers per column.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import DTypeLike

from pixel_terrain.engine.kernels.columns import PixelColumns
from pixel_terrain.engine.kernels.compiled import twin

_COLUMNS: dict[str, DTypeLike] = {
    "x": np.float64, "y": np.float64, "prev_x": np.float64, "prev_y": np.float64,
    "vx": np.float64, "vy": np.float64, "material": np.uint8, "colour": np.uint32, "mass": np.int64,
}
# Derived columns (see the module docstring): kept with the rows, never saved or hashed.
_CACHE_COLUMNS: dict[str, DTypeLike] = {"parked": np.int64}
_ALL_COLUMNS = {**_COLUMNS, **_CACHE_COLUMNS}
_INITIAL_CAPACITY = 1024


class PixelStore:
    """Moving pixels as numpy columns; see the module docstring."""

    columns = tuple(_COLUMNS)

    def __init__(self, capacity: int = _INITIAL_CAPACITY) -> None:
        self._count = 0
        # Transaction state: the row count at begin() (None = no transaction), the
        # original array of every column changed since, and reusable spare buffers.
        self._tx_count: int | None = None
        self._saved: dict[str, np.ndarray] = {}
        self._spare: dict[str, np.ndarray] = {}
        self._data: dict[str, np.ndarray] = {}
        for name, dtype in _ALL_COLUMNS.items():
            self._allocate(name, max(capacity, 1), dtype)

    def _allocate(self, name: str, capacity: int, dtype: DTypeLike) -> np.ndarray:
        """One allocation per column holding the column and its spare buffer side by side.

        A separate spare, allocated mid-step among a step's temporaries, can make the C
        allocator hand their memory back to the system and fault it in again every step
        (measured: 10,000 page faults a step at 400,000 pixels); one block per column
        allocates exactly when and as often as a store without spares would.
        """
        block = np.zeros(2 * capacity, dtype=dtype)
        self._data[name], self._spare[name] = block[:capacity], block[capacity:]
        return self._data[name]

    def __len__(self) -> int:
        return self._count

    @property
    def capacity(self) -> int:
        """Rows allocated for moving pixels (grows as needed)."""
        return min(len(column) for column in self._data.values())

    def _view(self, name: str) -> np.ndarray:
        view = self._data[name][:self._count].view()
        view.flags.writeable = False
        return view

    # Read-only views for users; systems write through `column`.
    x = property(lambda self: self._view("x"))
    y = property(lambda self: self._view("y"))
    prev_x = property(lambda self: self._view("prev_x"))
    prev_y = property(lambda self: self._view("prev_y"))
    vx = property(lambda self: self._view("vx"))
    vy = property(lambda self: self._view("vy"))
    material = property(lambda self: self._view("material"))
    colour = property(lambda self: self._view("colour"))
    mass = property(lambda self: self._view("mass"))
    parked = property(lambda self: self._view("parked"))

    def column(self, name: str) -> np.ndarray:
        """Writable view of one column (for systems).

        Inside a transaction the column is first copied aside (once), so a view
        taken before a :meth:`keep` or an :meth:`add` that grows the store must not
        be written after it.
        """
        if self._tx_count is not None and name not in self._saved:
            self._swap(name, copy=True)
        return self._data[name][:self._count]

    def fresh_column(self, name: str) -> np.ndarray:
        """Writable view of one column whose every row the caller will overwrite.

        Outside a transaction this is :meth:`column`; inside one it is a spare buffer
        (old values undefined), which saves the copy-on-write copy.
        """
        if self._tx_count is not None and name not in self._saved:
            self._swap(name, copy=False)
        return self._data[name][:self._count]

    def _swap(self, name: str, *, copy: bool) -> None:
        """Set the original array of ``name`` aside and continue in a spare buffer."""
        original = self._data[name]
        spare = self._spare.pop(name, None)
        if spare is None or len(spare) < len(original):
            spare = np.zeros(len(original), dtype=original.dtype)
        if copy:
            spare[:self._count] = original[:self._count]
        self._saved[name] = original
        self._data[name] = spare

    # ------------------------------------------------------------ transactions
    @property
    def in_transaction(self) -> bool:
        """True while a step's checkpoint is open."""
        return self._tx_count is not None

    def begin(self) -> None:
        """Start remembering the store as it is now (see the module docstring)."""
        if self._tx_count is not None:
            raise RuntimeError("the pixel store is already in a transaction (a step inside a step?)")
        self._tx_count = self._count
        self._saved.clear()

    def commit(self) -> None:
        """Keep every change since :meth:`begin`; the originals become spare buffers."""
        for name, original in self._saved.items():
            if len(original) >= len(self._data[name]):  # not one the store has outgrown
                self._spare[name] = original
        self._saved.clear()
        self._tx_count = None

    def rollback(self) -> None:
        """Put the store back exactly as it was at :meth:`begin`."""
        if self._tx_count is None:
            return
        # (Allocates nothing, so an undo cannot run out of memory here.  A restored
        # original may be shorter than the columns that grew since begin(): columns may
        # differ in length, and the next growth evens them out.)
        for name, original in self._saved.items():
            self._spare[name] = self._data[name]
            self._data[name] = original
        self._saved.clear()
        self._count = self._tx_count
        self._tx_count = None

    def total_mass(self) -> int:
        """Terrain pixels the moving pixels carry (the census's ``dynamic``)."""
        return int(self._data["mass"][:self._count].sum())

    def _reserve(self, needed: int) -> None:
        if needed <= self.capacity:
            return
        capacity = max(len(column) for column in self._data.values())
        while capacity < needed:
            capacity *= 2
        for name, column in self._data.items():
            if len(column) >= capacity:
                continue
            # Rows up to the count are copied; an unsaved column's rows are unchanged
            # since begin(), so the grown copy is as good a snapshot as the original.
            self._allocate(name, capacity, column.dtype)[:self._count] = column[:self._count]

    def add(self, x: np.ndarray, y: np.ndarray, vx: np.ndarray, vy: np.ndarray,
            material: np.ndarray | int, colour: np.ndarray | int, mass: np.ndarray | int = 1) -> None:
        """Append pixels (previous position = position).  Callers validate values."""
        x = np.asarray(x, dtype=np.float64).reshape(-1)
        count = len(x)
        if count == 0:
            return
        if self._tx_count is not None and self._count < self._tx_count:
            # Rows below the transaction's start count are about to be overwritten.
            for name in self._data:
                if name not in self._saved:
                    self._swap(name, copy=True)
        self._reserve(self._count + count)
        end = self._count + count
        values = {"x": x, "y": y, "prev_x": x, "prev_y": y, "vx": vx, "vy": vy,
                  "material": material, "colour": colour, "mass": mass, "parked": 0}
        for name, value in values.items():
            self._data[name][self._count:end] = value
        self._count = end

    def keep(self, mask: np.ndarray, compact: Callable[..., int] | None = None) -> None:
        """Keep only the pixels where ``mask`` is True, in their order.

        ``compact`` is :func:`compact_scalar` or its compiled version, to compact all
        columns in one pass; by default numpy compacts them one at a time.
        """
        mask = np.asarray(mask, dtype=bool)
        if compact is not None:
            # One pass over all columns: a column not yet set aside in this transaction
            # is compacted from its original into the spare buffer (no copy), the
            # others in place.
            sources = {}
            for name in _ALL_COLUMNS:
                sources[name] = self._data[name][:self._count]
                if self._tx_count is not None and name not in self._saved:
                    self._swap(name, copy=False)
            targets = {name: self._data[name][:self._count] for name in _ALL_COLUMNS}
            self._count = int(compact(mask, PixelColumns(**sources), PixelColumns(**targets)))
            return
        kept = int(mask.sum())
        if kept == self._count:
            return
        for name in self._data:
            rows = self._data[name][:self._count]
            if self._tx_count is not None and name not in self._saved:
                # Compact into the spare buffer: the original stays the snapshot.
                self._swap(name, copy=False)
            self._data[name][:kept] = rows[mask]  # (boolean indexing beats np.compress here)
        self._count = kept

    def clear(self) -> None:
        """Remove every moving pixel."""
        self._count = 0

    def snapshot(self) -> dict[str, np.ndarray]:
        """Copies of all state columns (for hashing and saving; not the ``parked`` cache)."""
        return {name: self._data[name][:self._count].copy() for name in _COLUMNS}


@twin
def compact_scalar(keep: np.ndarray, source: PixelColumns, out: PixelColumns) -> int:
    """Copy the rows of ``source`` where ``keep`` is True to the front of the ``out``
    columns, in order; returns how many were kept.  An ``out`` column may be its
    ``source`` column (in place: a kept row only moves down)."""
    x, y, prev_x, prev_y, vx, vy = source.x, source.y, source.prev_x, source.prev_y, source.vx, source.vy
    material, colour, mass, parked = source.material, source.colour, source.mass, source.parked
    out_x, out_y, out_prev_x, out_prev_y = out.x, out.y, out.prev_x, out.prev_y
    out_vx, out_vy, out_material, out_colour, out_mass = out.vx, out.vy, out.material, out.colour, out.mass
    out_parked = out.parked
    kept = 0
    for i in range(len(keep)):
        if keep[i]:
            out_x[kept] = x[i]
            out_y[kept] = y[i]
            out_prev_x[kept] = prev_x[i]
            out_prev_y[kept] = prev_y[i]
            out_vx[kept] = vx[i]
            out_vy[kept] = vy[i]
            out_material[kept] = material[i]
            out_colour[kept] = colour[i]
            out_mass[kept] = mass[i]
            out_parked[kept] = parked[i]
            kept += 1
    return kept


@twin
def splat_scalar(x: np.ndarray, y: np.ndarray, colour: np.ndarray, mass: np.ndarray, left: int, top: int,
                 view_width: int, view_height: int, opaque: int, overlay: np.ndarray,
                 bounds: np.ndarray) -> int:
    """Draw moving pixels into a flat ``(view_height * view_width)`` uint32 overlay whose
    top-left is world cell ``(left, top)``: each pixel's cell with its colour ``| opaque``,
    then, for pixels of mass > 1, the cells right, below and right-below (as 2×2), each
    pass in pixel order, later writes winning.  Returns how many cells were written and
    puts the lowest and highest flat cell written in ``bounds[0]``, ``bounds[1]`` (2
    int64 entries; untouched when nothing is written), so the caller clears and blits
    one band of rows instead of keeping a list of up to ``4 * len(x)`` cells."""
    count = 0
    lowest = view_width * view_height
    highest = -1
    big = False
    for k in range(4):
        if k > 0 and not big:
            break  # no 2×2 pixel: the other passes would draw nothing
        dx = 1 if k == 1 or k == 3 else 0
        dy = 1 if k >= 2 else 0
        for i in range(len(x)):
            if k == 0:
                big = big or mass[i] > 1
            elif mass[i] <= 1:
                continue
            px = int(math.floor(x[i])) - left + dx
            py = int(math.floor(y[i])) - top + dy
            if 0 <= px < view_width and 0 <= py < view_height:
                cell = py * view_width + px
                overlay[cell] = colour[i] | opaque
                if cell < lowest:
                    lowest = cell
                if cell > highest:
                    highest = cell
                count += 1
    if count > 0:
        bounds[0] = lowest
        bounds[1] = highest
    return count
