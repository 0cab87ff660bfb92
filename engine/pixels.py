"""The dynamic-pixel store: every moving pixel as one row of struct-of-arrays columns.

The seed keeps dynamic pixels as objects in a list (O(n) removal, garbage for the
collector); its Step 7 recommends arrays of primitives.  This store owns numpy
columns with pooled capacity that grows geometrically, so adding and removing
pixels reallocates rarely and never creates a Python object per pixel.

Columns (length ``len(store)`` through the read-only views): ``x``, ``y`` (float64
position, px), ``prev_x``, ``prev_y`` (position at the start of the step),
``vx``, ``vy`` (px/s), ``material`` (uint8), ``colour`` (uint32 B,G,R,A), ``mass``
(int64: the number of terrain pixels this moving pixel stands for).

Removal is a stable compaction, so pixel order -- which decides who wins a
contested cell -- is the order of creation.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from pixel_terrain.engine.compiled import twin

_COLUMNS: dict[str, type] = {
    "x": np.float64, "y": np.float64, "prev_x": np.float64, "prev_y": np.float64,
    "vx": np.float64, "vy": np.float64, "material": np.uint8, "colour": np.uint32, "mass": np.int64,
}
_INITIAL_CAPACITY = 1024


class PixelStore:
    """Moving pixels as numpy columns; see the module docstring."""

    columns = tuple(_COLUMNS)

    def __init__(self, capacity: int = _INITIAL_CAPACITY) -> None:
        self._count = 0
        self._data = {name: np.zeros(max(capacity, 1), dtype=dtype) for name, dtype in _COLUMNS.items()}

    def __len__(self) -> int:
        return self._count

    @property
    def capacity(self) -> int:
        return len(self._data["x"])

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

    def column(self, name: str) -> np.ndarray:
        """Writable view of one column (for systems)."""
        return self._data[name][:self._count]

    def total_mass(self) -> int:
        return int(self._data["mass"][:self._count].sum())

    def _reserve(self, needed: int) -> None:
        if needed <= self.capacity:
            return
        capacity = self.capacity
        while capacity < needed:
            capacity *= 2
        for name, column in self._data.items():
            grown = np.zeros(capacity, dtype=column.dtype)
            grown[:self._count] = column[:self._count]
            self._data[name] = grown

    def add(self, x: np.ndarray, y: np.ndarray, vx: np.ndarray, vy: np.ndarray,
            material: np.ndarray | int, colour: np.ndarray | int, mass: np.ndarray | int = 1) -> None:
        """Append pixels (previous position = position).  Callers validate values."""
        x = np.asarray(x, dtype=np.float64).reshape(-1)
        count = len(x)
        if count == 0:
            return
        self._reserve(self._count + count)
        end = self._count + count
        values = {"x": x, "y": y, "prev_x": x, "prev_y": y, "vx": vx, "vy": vy,
                  "material": material, "colour": colour, "mass": mass}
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
            self._count = int(compact(mask, *(self._data[name][:self._count] for name in _COLUMNS)))
            return
        kept = int(mask.sum())
        if kept == self._count:
            return
        for column in self._data.values():
            column[:kept] = column[:self._count][mask]
        self._count = kept

    def clear(self) -> None:
        self._count = 0

    def snapshot(self) -> dict[str, np.ndarray]:
        """Copies of all columns (for hashing and saving)."""
        return {name: column[:self._count].copy() for name, column in self._data.items()}


@twin
def compact_scalar(keep: np.ndarray, x: np.ndarray, y: np.ndarray, prev_x: np.ndarray,
                   prev_y: np.ndarray, vx: np.ndarray, vy: np.ndarray, material: np.ndarray,
                   colour: np.ndarray, mass: np.ndarray) -> int:
    """Move the rows where ``keep`` is True to the front of every column, in order; returns
    how many were kept (the columns in :data:`PixelStore.columns` order)."""
    kept = 0
    for i in range(len(keep)):
        if keep[i]:
            if kept != i:
                x[kept] = x[i]
                y[kept] = y[i]
                prev_x[kept] = prev_x[i]
                prev_y[kept] = prev_y[i]
                vx[kept] = vx[i]
                vy[kept] = vy[i]
                material[kept] = material[i]
                colour[kept] = colour[i]
                mass[kept] = mass[i]
            kept += 1
    return kept


@twin
def splat_scalar(x: np.ndarray, y: np.ndarray, colour: np.ndarray, mass: np.ndarray, left: int, top: int,
                 view_width: int, view_height: int, opaque: int, overlay: np.ndarray,
                 written: np.ndarray) -> int:
    """Draw moving pixels into a flat ``(view_height * view_width)`` uint32 overlay whose
    top-left is world cell ``(left, top)``: each pixel's cell with its colour ``| opaque``,
    then, for pixels of mass > 1, the cells right, below and right-below (as 2×2), each
    pass in pixel order, later writes winning.  ``written`` (at least ``4 * len(x)``
    long) receives the flat cells written, in order; returns how many."""
    count = 0
    for k in range(4):
        dx = 1 if k == 1 or k == 3 else 0
        dy = 1 if k >= 2 else 0
        for i in range(len(x)):
            if k > 0 and mass[i] <= 1:
                continue
            px = int(math.floor(x[i])) - left + dx
            py = int(math.floor(y[i])) - top + dy
            if 0 <= px < view_width and 0 <= py < view_height:
                cell = py * view_width + px
                overlay[cell] = colour[i] | opaque
                written[count] = cell
                count += 1
    return count
