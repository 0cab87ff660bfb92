"""The terrain: the one shared image of static pixels (the seed's Step 1).

Owns two flat arrays indexed ``x + y * width``: ``material`` (uint8, 0 = air,
anything else solid) and ``colour`` (uint32 packed B,G,R,A, ready to copy into a
pygame surface).  Every write goes through :meth:`Terrain.write`, which keeps
three derived things exact and cheap to ask:

* the solid-pixel count, total and per material (so the ledger never scans the world);
* a coarse occupancy grid of 8×8 blocks with a summed-area table, which answers
  "is anything solid in this box?" in O(1) per box (the raycast's broad phase);
* dirty 64×64 tiles, for renderers that re-upload only what changed;
* when settling is on (``track_settle``), a set of dirty 16×16 *settle chunks*
  (``settle_dirty``, flat chunk ids): every write marks the chunks of the cells it
  changed and of the cells within ``SETTLE_MARGIN`` beside and above them (those whose
  next move may depend on them), and ``engine.settle`` visits only those.

``loose`` (uint8 per cell) marks static pixels that may settle: a deposit writes its
cells loose, any other write (paint, carve, load) not; it is never set on air.

Optional per-cell property overrides (the seed's Step 1 mask approach, for physics
numbers): ``cell_stickiness``, ``cell_bounciness`` and ``cell_strength`` are ``None``
until something sets them, then flat float32 arrays where NaN means "use the
material's value".  They belong to static pixels: they are NaN on every air cell,
and :meth:`Terrain.write` resets every written cell to NaN (a carved, painted or
newly deposited pixel has its material's defaults).  :meth:`Terrain.load_property_mask`
loads them from a PNG (see :func:`engine.imagemap.read_property_mask`).
"""

from __future__ import annotations

import os
from typing import Sequence

import numpy as np

from pixel_terrain.engine.materials import AIR, MaterialTable
from pixel_terrain.engine.normals import (DEFAULT_NORMAL_RADIUS, DEFAULT_NORMAL_WINDOW, check_radius,
                                          check_window, normal_scalar, normals)

OCCUPANCY_BLOCK = 8
_BLOCK_SHIFT = 3  # log2(OCCUPANCY_BLOCK)
TILE_SIZE = 64
SETTLE_CHUNK = 16
SETTLE_MARGIN = 8  # >= MAX_REPOSE_STEPS: how far a settling cell looks beside and below it
assert 2 * SETTLE_MARGIN + 1 <= SETTLE_CHUNK + 1  # see mark_settle
_SETTLE_GRID_WRITE = 1 << 16  # writes of more cells mark settle chunks on a grid
OVERRIDE_NAMES = ("cell_stickiness", "cell_bounciness", "cell_strength")
OVERRIDE_DTYPE = np.float32
MAX_WORLD_SIDE = 1 << 15  # coordinates stay exact in float32 pixel maths and int64 indices


def box_has_solid(table: np.ndarray, width: int, height: int, x0: int, y0: int, x1: int,
                  y1: int) -> bool:
    """Scalar twin of :meth:`Terrain.any_solid_in_boxes` for one inclusive box, asked of
    an :meth:`Terrain.occupancy_table` (conservative; False for a box outside the world)."""
    if x1 < 0 or x0 >= width or y1 < 0 or y0 >= height:
        return False
    bx0 = max(x0, 0) >> _BLOCK_SHIFT
    by0 = max(y0, 0) >> _BLOCK_SHIFT
    bx1 = min(x1, width - 1) >> _BLOCK_SHIFT
    by1 = min(y1, height - 1) >> _BLOCK_SHIFT
    return table[by1 + 1, bx1 + 1] - table[by0, bx1 + 1] - table[by1 + 1, bx0] + table[by0, bx0] > 0


def check_size(width: object, height: object) -> tuple[int, int]:
    for name, value in (("width", width), ("height", height)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) \
                or not 1 <= int(value) <= MAX_WORLD_SIDE:
            raise ValueError(f"{name} must be an int in 1..{MAX_WORLD_SIDE}, got {value!r}")
    return int(width), int(height)  # type: ignore[arg-type]


class Terrain:
    """Static pixels of the world; see the module docstring."""

    def __init__(self, width: int, height: int) -> None:
        self.width, self.height = check_size(width, height)
        size = self.width * self.height
        self.material = np.zeros(size, dtype=np.uint8)
        self.colour = np.zeros(size, dtype=np.uint32)
        self._solid_by_material = np.zeros(256, dtype=np.int64)
        self.blocks_wide = -(-self.width // OCCUPANCY_BLOCK)
        self.blocks_high = -(-self.height // OCCUPANCY_BLOCK)
        self._block_solid = np.zeros(self.blocks_wide * self.blocks_high, dtype=np.int64)
        self._summed_area = np.zeros((self.blocks_high + 1, self.blocks_wide + 1), dtype=np.int64)
        self._summed_area_stale = False
        self.tiles_wide = -(-self.width // TILE_SIZE)
        self.tiles_high = -(-self.height // TILE_SIZE)
        self.dirty_tiles = np.zeros((self.tiles_high, self.tiles_wide), dtype=bool)
        self.revision = 0  # bumped by every write (a cheap 'terrain may have changed' flag)
        self.loose = np.zeros(size, dtype=np.uint8)
        self.track_settle = False  # the Sandbox turns it on when settling is enabled
        self.chunks_wide = -(-self.width // SETTLE_CHUNK)
        self.chunks_high = -(-self.height // SETTLE_CHUNK)
        self.settle_dirty: set[int] = set()
        self.loose_per_chunk = np.zeros(self.chunks_wide * self.chunks_high, dtype=np.int64)
        self._loose_total = 0
        self.settle_work = 0  # settle chunks visited, ever (a work counter for tests and benchmarks)
        self.settle_scratch: np.ndarray | None = None  # the scalar twin's claim marks, allocated on use
        self.source = "blank"  # where the pixels came from (for messages)
        # Per-cell overrides, allocated on first use (NaN = the material's value):
        # surface stickiness / bounciness for pixels that hit the cell, and strength.
        self.cell_stickiness: np.ndarray | None = None
        self.cell_bounciness: np.ndarray | None = None
        self.cell_strength: np.ndarray | None = None

    # ---------------------------------------------------------------- queries
    @property
    def shape(self) -> tuple[int, int]:
        return self.height, self.width

    def in_bounds(self, x: int, y: int) -> bool:
        return 0 <= x < self.width and 0 <= y < self.height

    def is_solid(self, x: int, y: int) -> bool:
        """Whether cell ``(x, y)`` is solid; outside the world is air."""
        return self.in_bounds(x, y) and bool(self.material[x + y * self.width])

    def are_solid(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """Vectorised :meth:`is_solid` for int arrays."""
        xs = np.asarray(xs, dtype=np.int64)
        ys = np.asarray(ys, dtype=np.int64)
        inside = (xs >= 0) & (xs < self.width) & (ys >= 0) & (ys < self.height)
        out = np.zeros(xs.shape, dtype=bool)
        out[inside] = self.material[xs[inside] + ys[inside] * self.width] != 0
        return out

    def material_at(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """Material ids at int arrays of cells (air outside the world)."""
        xs = np.asarray(xs, dtype=np.int64)
        ys = np.asarray(ys, dtype=np.int64)
        inside = (xs >= 0) & (xs < self.width) & (ys >= 0) & (ys < self.height)
        out = np.zeros(xs.shape, dtype=np.uint8)
        out[inside] = self.material[xs[inside] + ys[inside] * self.width]
        return out

    def solid_count(self) -> int:
        return int(self._solid_by_material[1:].sum())

    def solid_count_by_material(self) -> np.ndarray:
        """Solid cells per material id (length 256, index 0 unused)."""
        out = self._solid_by_material.copy()
        out[0] = 0
        return out

    def normal(self, x: int, y: int, radius: int = DEFAULT_NORMAL_RADIUS,
               window: str = DEFAULT_NORMAL_WINDOW) -> tuple[float, float]:
        """Surface normal at ``(x, y)`` (unit, finite; ``(0, -1)`` when degenerate)."""
        nx, ny, _ = normal_scalar(self.material, self.width, self.height, int(x), int(y),
                                  check_radius(radius), check_window(window))
        return nx, ny

    def normals(self, xs: np.ndarray, ys: np.ndarray, radius: int = DEFAULT_NORMAL_RADIUS,
                window: str = DEFAULT_NORMAL_WINDOW) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised :meth:`normal`: ``(nx, ny)`` float64 arrays."""
        nx, ny, _ = normals(self.material, self.width, self.height, xs, ys, check_radius(radius),
                            check_window(window))
        return nx, ny

    def material_grid(self) -> np.ndarray:
        """(height, width) read-only view of the material ids."""
        view = self.material.reshape(self.height, self.width).view()
        view.flags.writeable = False
        return view

    def colour_grid(self) -> np.ndarray:
        view = self.colour.reshape(self.height, self.width).view()
        view.flags.writeable = False
        return view

    # ---------------------------------------------------------- occupancy
    def occupancy_table(self) -> np.ndarray:
        """The summed-area table of solid cells per 8×8 block (int64, ``(blocks_high + 1,
        blocks_wide + 1)``, zero first row and column), brought up to date; read-only use."""
        if self._summed_area_stale:
            grid = self._block_solid.reshape(self.blocks_high, self.blocks_wide)
            np.cumsum(np.cumsum(grid, axis=0), axis=1, out=self._summed_area[1:, 1:])
            self._summed_area_stale = False
        return self._summed_area

    def any_solid_in_boxes(self, x0: np.ndarray, y0: np.ndarray, x1: np.ndarray,
                           y1: np.ndarray) -> np.ndarray:
        """For inclusive cell boxes, whether any 8×8 block the box touches holds a solid cell.

        Conservative, as a broad phase must be: never False when a cell in the box is
        solid, possibly True when the only solid cells share a block with the box.
        Boxes entirely outside the world are False (outside is air).
        """
        self.occupancy_table()
        # Clamp into the world, then to block coordinates (8 = 1 << 3).
        bx0 = np.maximum(x0, 0) >> _BLOCK_SHIFT
        by0 = np.maximum(y0, 0) >> _BLOCK_SHIFT
        bx1 = np.minimum(x1, self.width - 1) >> _BLOCK_SHIFT
        by1 = np.minimum(y1, self.height - 1) >> _BLOCK_SHIFT
        np.minimum(bx0, self.blocks_wide - 1, out=bx0)
        np.minimum(by0, self.blocks_high - 1, out=by0)
        np.maximum(bx1, 0, out=bx1)
        np.maximum(by1, 0, out=by1)
        s = self._summed_area.reshape(-1)
        row = self.blocks_wide + 1
        top = by0 * row
        bottom = (by1 + 1) * row
        count = s[bottom + bx1 + 1] - s[top + bx1 + 1] - s[bottom + bx0] + s[top + bx0]
        overlaps = (x1 >= 0) & (x0 < self.width) & (y1 >= 0) & (y0 < self.height)
        return overlaps & (count > 0)

    # ---------------------------------------------------------------- writes
    def write(self, flat_index: np.ndarray, material: np.ndarray | int,
              colour: np.ndarray | int, loose: np.ndarray | bool = False) -> None:
        """Set cells (unique flat indices) to ``material``/``colour``; keeps counts exact.

        ``loose`` (one flag, or one per cell) marks the solid ones as free to settle."""
        flat_index = np.asarray(flat_index, dtype=np.int64)
        if flat_index.size == 0:
            return
        new_material = np.broadcast_to(np.asarray(material, dtype=np.uint8), flat_index.shape)
        new_colour = np.broadcast_to(np.asarray(colour, dtype=np.uint32), flat_index.shape)
        old_material = self.material[flat_index]
        self.material[flat_index] = new_material
        self.colour[flat_index] = np.where(new_material != 0, new_colour, 0)
        self.record_written(flat_index, old_material, loose)

    def record_written(self, flat_index: np.ndarray, old_material: np.ndarray | int,
                       loose: np.ndarray | bool = False) -> None:
        """Account for cells a kernel has already written into ``material``/``colour``.

        ``old_material`` is what the cells held before (a scalar for all, or one per
        cell); ``loose`` as in :meth:`write`.  Keeps the counts, occupancy, overrides,
        loose flags, dirty tiles, settle chunks and revision exact, as :meth:`write` does
        (which calls this).  Kernels must write colour 0 to air.
        """
        flat_index = np.asarray(flat_index, dtype=np.int64)
        if flat_index.size == 0:
            return
        old_material = np.broadcast_to(np.asarray(old_material, dtype=np.uint8), flat_index.shape)
        new_material = self.material[flat_index]
        self._solid_by_material -= np.bincount(old_material, minlength=256)
        self._solid_by_material += np.bincount(new_material, minlength=256)
        delta = (new_material != 0).astype(np.int64) - (old_material != 0)
        changed = delta != 0
        xs = flat_index % self.width
        ys = flat_index // self.width
        if changed.any():
            blocks = (ys[changed] // OCCUPANCY_BLOCK) * self.blocks_wide + xs[changed] // OCCUPANCY_BLOCK
            np.add.at(self._block_solid, blocks, delta[changed])
            self._summed_area_stale = True
        # A written cell has its material's defaults (costs nothing without overrides).
        if self.cell_stickiness is not None:
            self.cell_stickiness[flat_index] = np.nan
        if self.cell_bounciness is not None:
            self.cell_bounciness[flat_index] = np.nan
        if self.cell_strength is not None:
            self.cell_strength[flat_index] = np.nan
        if loose is not False or self._any_loose():  # else there is no loose mark to set or clear
            new_loose = np.broadcast_to(np.asarray(loose, dtype=bool), flat_index.shape) & (new_material != 0)
            loose_delta = new_loose.astype(np.int64) - self.loose[flat_index]
            moved = loose_delta != 0
            if moved.any():
                chunk = (ys[moved] // SETTLE_CHUNK) * self.chunks_wide + xs[moved] // SETTLE_CHUNK
                np.add.at(self.loose_per_chunk, chunk, loose_delta[moved])
                self._loose_total += int(loose_delta[moved].sum())
            self.loose[flat_index] = new_loose
        self.dirty_tiles[ys // TILE_SIZE, xs // TILE_SIZE] = True
        if self.track_settle:
            self.mark_settle(xs, ys)
        self.revision += 1

    def _any_loose(self) -> bool:
        return self._loose_total > 0

    def set_loose(self, loose: np.ndarray) -> None:
        """Replace the loose marks (flat, one per cell; dropped on air) and their chunk counts."""
        self.loose[:] = (np.asarray(loose) != 0) & (self.material != 0)
        padded = np.zeros((self.chunks_high * SETTLE_CHUNK, self.chunks_wide * SETTLE_CHUNK), dtype=np.int64)
        padded[:self.height, :self.width] = self.loose.reshape(self.height, self.width)
        self.loose_per_chunk[:] = padded.reshape(self.chunks_high, SETTLE_CHUNK, self.chunks_wide,
                                                 SETTLE_CHUNK).sum(axis=(1, 3)).reshape(-1)
        self._loose_total = int(self.loose_per_chunk.sum())

    def mark_settle(self, xs: np.ndarray, ys: np.ndarray) -> None:
        """Mark the settle chunks a change at cells ``(xs, ys)`` may wake: the box from
        ``SETTLE_MARGIN`` left, right and above to one below (at most one chunk plus one
        cell on a side, so it touches at most two chunks per axis and its four corners
        name them all)."""
        if len(xs) > _SETTLE_GRID_WRITE:
            # A big write (a paint over much of the world): mark the chunks it touches and
            # their neighbours on a chunk grid (a superset, without 4 copies of the cells).
            grid = np.zeros((self.chunks_high + 2, self.chunks_wide + 2), dtype=bool)
            grid[ys // SETTLE_CHUNK + 1, xs // SETTLE_CHUNK + 1] = True
            near = grid.copy()
            near[1:-1, 1:-1] |= grid[:-2, 1:-1] | grid[2:, 1:-1] | grid[1:-1, :-2] | grid[1:-1, 2:] \
                | grid[:-2, :-2] | grid[:-2, 2:] | grid[2:, :-2] | grid[2:, 2:]
            self.settle_dirty.update(np.flatnonzero(near[1:-1, 1:-1]).tolist())
            return
        right, bottom = self.width - 1, self.height - 1
        # (np.minimum/np.maximum: np.clip costs several times more on small arrays.)
        x0 = np.maximum(xs - SETTLE_MARGIN, 0) // SETTLE_CHUNK
        x1 = np.minimum(xs + SETTLE_MARGIN, right) // SETTLE_CHUNK
        y0 = np.maximum(ys - SETTLE_MARGIN, 0) // SETTLE_CHUNK * self.chunks_wide
        y1 = np.minimum(ys + 1, bottom) // SETTLE_CHUNK * self.chunks_wide
        ids = np.unique(np.concatenate((y0 + x0, y0 + x1, y1 + x0, y1 + x1)))
        self.settle_dirty.update(ids.tolist())

    def load_arrays(self, material: np.ndarray, colour: np.ndarray) -> None:
        """Replace the whole terrain with (height, width) arrays of ids and colours."""
        material = np.asarray(material)
        colour = np.asarray(colour)
        if material.shape != self.shape:
            raise ValueError(f"material must have shape {self.shape} (height, width), got {material.shape}")
        if colour.shape != self.shape:
            raise ValueError(f"colour must have shape {self.shape} (height, width), got {colour.shape}")
        self.material[:] = material.reshape(-1)
        self.colour[:] = np.where(self.material != 0, colour.reshape(-1).astype(np.uint32), 0)
        self.clear_property_overrides()  # every cell was written
        self.loose[:] = 0  # loaded pixels stand as drawn; only deposits settle
        self.loose_per_chunk[:] = 0
        self._loose_total = 0
        self.settle_dirty.clear()
        self._rebuild_counts()

    # ------------------------------------------------- per-cell overrides
    def property_overrides(self) -> dict[str, np.ndarray]:
        """The allocated override arrays by name (empty when the world has none)."""
        return {name: array for name in OVERRIDE_NAMES if (array := getattr(self, name)) is not None}

    def clear_property_overrides(self) -> None:
        """Drop every per-cell override (all cells use their material's values)."""
        self.cell_stickiness = self.cell_bounciness = self.cell_strength = None

    def _check_override(self, name: str, values: object, shape: tuple[int, ...]) -> np.ndarray:
        """``values`` as a float array of ``shape`` (NaN = no override), range-checked like a Material."""
        array = np.asarray(values)
        if array.dtype.kind not in "fiu":
            raise ValueError(f"{name} must be numbers (NaN = no override), got {array.dtype} values")
        if array.dtype.kind != "f":
            array = array.astype(np.float64)
        try:
            array = np.broadcast_to(array, shape)  # float32 input stays float32 (no widened copy)
        except ValueError:
            raise ValueError(f"{name} must be numbers broadcastable to shape {shape}, "
                             f"got {np.shape(values)!r}") from None
        given = array[~np.isnan(array)]
        if name == "stickiness":
            bad = given < 0
            accepted = "a speed >= 0 px/s, inf (everything sticks) or NaN (no override)"
        else:
            bad = ~((given >= 0) & (given <= 1))
            accepted = "in 0..1 or NaN (no override)"
        if bad.any():
            raise ValueError(f"{name} must be {accepted}, got e.g. {given[bad][0]!r}")
        return array

    def set_property_overrides(self, stickiness: np.ndarray | None = None,
                               bounciness: np.ndarray | None = None,
                               strength: np.ndarray | None = None) -> int:
        """Replace all per-cell overrides with flat (or (height, width)) arrays; NaN = none.

        ``None`` for an argument means no overrides of that property.  Values on air
        cells are dropped (overrides belong to static pixels), and a property left with
        no override at all is not allocated.  Validates everything before changing
        anything; returns the number of solid cells with at least one override.
        """
        size = self.width * self.height
        checked = {}
        for name, values in (("stickiness", stickiness), ("bounciness", bounciness),
                             ("strength", strength)):
            if values is None:
                checked[name] = None
                continue
            if np.size(values) not in (1, size) or np.ndim(values) not in (0, 1, 2) \
                    or (np.ndim(values) == 2 and np.shape(values) != self.shape):
                raise ValueError(f"{name} must be a flat array of {size} cells or a {self.shape} "
                                 f"(height, width) array, got shape {np.shape(values)!r}")
            checked[name] = self._check_override(name, np.reshape(values, -1) if np.ndim(values) else values,
                                                 (size,))
        air = self.material == 0
        overridden = np.zeros(size, dtype=bool)
        arrays: dict[str, np.ndarray | None] = {}
        for name, values in checked.items():
            if values is None:
                arrays[name] = None
                continue
            array = values.astype(OVERRIDE_DTYPE)
            array[air] = np.nan
            given = ~np.isnan(array)
            arrays[name] = array if given.any() else None
            overridden |= given
        self.cell_stickiness = arrays["stickiness"]
        self.cell_bounciness = arrays["bounciness"]
        self.cell_strength = arrays["strength"]
        return int(np.count_nonzero(overridden))

    def override_cells(self, flat_index: np.ndarray | int, *, stickiness: object = None,
                       bounciness: object = None, strength: object = None) -> int:
        """Set per-cell overrides of some cells (a value, or one per cell; NaN clears).

        Only solid cells take overrides (air cells in ``flat_index`` are skipped);
        arrays are allocated on first use.  Returns the number of solid cells touched.
        """
        flat_index = np.asarray(flat_index, dtype=np.int64).reshape(-1)
        size = self.width * self.height
        if ((flat_index < 0) | (flat_index >= size)).any():
            raise ValueError(f"flat_index must be cell indices in 0..{size - 1}")
        values = {name: self._check_override(name, v, flat_index.shape)
                  for name, v in (("stickiness", stickiness), ("bounciness", bounciness),
                                  ("strength", strength)) if v is not None}
        solid = self.material[flat_index] != 0
        cells = flat_index[solid]
        for name, given in values.items():
            attribute = "cell_" + name
            array = getattr(self, attribute)
            if array is None:
                array = np.full(size, np.nan, dtype=OVERRIDE_DTYPE)
                setattr(self, attribute, array)
            array[cells] = given[solid]
        return int(len(cells))

    def load_property_mask(self, path: str | os.PathLike[str], argument: str = "path") -> int:
        """Replace the per-cell overrides with those of a property-mask PNG of this size.

        See :func:`engine.imagemap.read_property_mask` for the encoding.  Raises
        ``ValueError`` naming ``argument`` (terrain unchanged) if the file is not a PNG
        or its size differs; returns the number of solid cells with overrides.
        """
        from pixel_terrain.engine.imagemap import read_property_mask
        stickiness, bounciness, strength = read_property_mask(path, self.width, self.height, argument)
        return self.set_property_overrides(stickiness, bounciness, strength)

    def _rebuild_counts(self) -> None:
        self._solid_by_material = np.bincount(self.material, minlength=256).astype(np.int64)
        padded = np.zeros((self.blocks_high * OCCUPANCY_BLOCK, self.blocks_wide * OCCUPANCY_BLOCK),
                          dtype=np.int64)
        padded[:self.height, :self.width] = self.material.reshape(self.height, self.width) != 0
        self._block_solid = padded.reshape(self.blocks_high, OCCUPANCY_BLOCK, self.blocks_wide,
                                           OCCUPANCY_BLOCK).sum(axis=(1, 3)).reshape(-1)
        self._summed_area_stale = True
        self.dirty_tiles[:] = True
        self.revision += 1

    def check_consistency(self) -> None:
        """Raise AssertionError if a derived count disagrees with the arrays (for tests)."""
        counts = np.bincount(self.material, minlength=256)
        assert (counts[1:] == self._solid_by_material[1:]).all(), "per-material solid counts drifted"
        padded = np.zeros((self.blocks_high * OCCUPANCY_BLOCK, self.blocks_wide * OCCUPANCY_BLOCK),
                          dtype=np.int64)
        padded[:self.height, :self.width] = self.material.reshape(self.height, self.width) != 0
        blocks = padded.reshape(self.blocks_high, OCCUPANCY_BLOCK, self.blocks_wide,
                                OCCUPANCY_BLOCK).sum(axis=(1, 3)).reshape(-1)
        assert (blocks == self._block_solid).all(), "occupancy blocks drifted"
        assert (self.colour[self.material == 0] == 0).all(), "air cells must have colour 0"
        assert not self.loose[self.material == 0].any(), "an air cell is marked loose"
        padded = np.zeros((self.chunks_high * SETTLE_CHUNK, self.chunks_wide * SETTLE_CHUNK), dtype=np.int64)
        padded[:self.height, :self.width] = self.loose.reshape(self.height, self.width)
        assert (padded.reshape(self.chunks_high, SETTLE_CHUNK, self.chunks_wide, SETTLE_CHUNK).sum(
            axis=(1, 3)).reshape(-1) == self.loose_per_chunk).all(), "loose counts per chunk drifted"
        assert self._loose_total == int(np.count_nonzero(self.loose)), "loose total drifted"
        for name, array in self.property_overrides().items():
            assert array.shape == self.material.shape, f"{name} has the wrong size"
            assert np.isnan(array[self.material == 0]).all(), f"{name} overrides an air cell"

    # ------------------------------------------------------------ factories
    @classmethod
    def from_material_grid(cls, material: np.ndarray, materials: MaterialTable) -> "Terrain":
        """Terrain from (height, width) material ids, textured from the material palettes."""
        material = np.asarray(material)
        if material.ndim != 2:
            raise ValueError(f"material must be a 2-D (height, width) array, got shape {material.shape}")
        unknown = set(np.unique(material).tolist()) - set(materials.ids().tolist())
        if unknown:
            raise ValueError(f"material holds unknown material ids {sorted(unknown)}; "
                             f"known ids are {materials.ids().tolist()}")
        terrain = cls(material.shape[1], material.shape[0])
        flat = material.astype(np.uint8).reshape(-1)
        colours = materials.colour_by_position(flat, np.arange(flat.size))
        terrain.load_arrays(flat.reshape(material.shape), colours.reshape(material.shape))
        return terrain

    @classmethod
    def from_rgba(cls, rgba: np.ndarray, materials: MaterialTable, *, solid: np.ndarray,
                  material: np.ndarray | int) -> "Terrain":
        """Terrain whose colours are an (h, w, 4) RGBA image, solid where ``solid`` is True."""
        rgba = np.asarray(rgba, dtype=np.uint8)
        if rgba.ndim != 3 or rgba.shape[2] != 4:
            raise ValueError(f"rgba must have shape (height, width, 4), got {rgba.shape}")
        height, width = rgba.shape[:2]
        terrain = cls(width, height)
        ids = np.broadcast_to(np.asarray(material, dtype=np.uint8), (height, width))
        ids = np.where(solid, ids, AIR).astype(np.uint8)
        unknown = set(np.unique(ids).tolist()) - set(materials.ids().tolist())
        if unknown:
            raise ValueError(f"material holds unknown material ids {sorted(unknown)}")
        r, g, b = (rgba[..., i].astype(np.uint32) for i in range(3))
        packed = b | (g << 8) | (r << 16) | (np.uint32(255) << 24)
        terrain.load_arrays(ids, packed)
        return terrain

    @classmethod
    def from_png(cls, path: str | os.PathLike[str], materials: MaterialTable, *,
                 mask: str | os.PathLike[str] | None = None, material: int | str = "dirt",
                 air_colour: Sequence[int] | None = None,
                 mask_colours: dict[tuple[int, int, int], int | str] | None = None) -> "Terrain":
        """Load terrain from a PNG: non-transparent pixels are solid (the seed's rule).

        Images without alpha use ``air_colour`` (an RGB key, black by default) as air.
        ``mask`` is an optional image of the same size whose colours name materials
        (``mask_colours`` maps RGB to a material; by default each material's first
        palette colour, and black is air); without a mask every solid pixel is
        ``material``.
        """
        from pixel_terrain.engine.imagemap import load_terrain_png
        return load_terrain_png(cls, path, materials, mask=mask, material=material,
                                air_colour=air_colour, mask_colours=mask_colours)
