"""The terrain: the one shared image of static pixels (the seed's Step 1).

Owns two flat arrays indexed ``x + y * width``: ``material`` (uint8, 0 = air,
anything else solid) and ``colour`` (uint32 packed B,G,R,A, ready to copy into a
pygame surface).  Every write goes through :meth:`Terrain.write` (or, for cells a kernel
wrote itself, :meth:`Terrain.record_written`), which keeps these derived things
exact and cheap to ask:

* the solid-pixel count, total and per material (so the ledger never scans the world);
* a coarse occupancy grid of 8×8 blocks with a summed-area table, which answers
  "is anything solid in this box?" in O(1) per box (the raycast's broad phase);
* dirty 64×64 tiles, for renderers that re-upload only what changed;
* when settling is on (``track_settle``), a set of dirty 16×16 *settle chunks*
  (``settle_dirty``, flat chunk ids): every write marks the chunks of the cells it
  changed and of the cells within ``SETTLE_MARGIN`` beside and above them (those whose
  next move may depend on them), and ``engine.kernels.settle`` visits only those.

On the compiled kernel path the bookkeeping after a write is one compiled loop
(:func:`account_written_scalar`, the twin of the numpy accounting in
:meth:`Terrain._account_written`) and the summed-area table is rebuilt only from the
first block row a write changed (:func:`summed_area_rows_scalar`); the Sandbox sets
``Terrain.accounting`` and ``Terrain.summed_area_rows`` to them.

``loose`` (uint8 per cell) marks static pixels that may settle: a deposit writes its
cells loose, any other write (paint, carve, load) not; it is never set on air.

Optional per-cell property overrides (the seed's Step 1 mask approach, for physics
numbers): ``cell_stickiness``, ``cell_bounciness`` and ``cell_strength`` are ``None``
until something sets them, then flat float32 arrays where NaN means "use the
material's value".  They belong to static pixels: they are NaN on every air cell,
and :meth:`Terrain.write` resets every written cell to NaN (a carved, painted or
newly deposited pixel has its material's defaults).  :meth:`Terrain.load_property_mask`
loads them from a PNG (see :func:`engine.io.imagemap.read_property_mask`).
"""

from __future__ import annotations

import contextlib
import functools
import math
import os
from collections.abc import MutableSet
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any, NamedTuple, TypeVar

import numpy as np
from numpy.typing import ArrayLike

from pixel_terrain.engine.ecs.transaction import interrupts_held
from pixel_terrain.engine.kernels.compiled import leaf, twin
from pixel_terrain.engine.limits import MAX_CELL_COORDINATE, MAX_WORLD_CELLS, MAX_WORLD_SIDE, integer, is_int
from pixel_terrain.engine.world.materials import AIR, MaterialTable
from pixel_terrain.engine.world.cell_index import CellIndex
from pixel_terrain.engine.kernels.normals import (DEFAULT_NORMAL_RADIUS, DEFAULT_NORMAL_WINDOW, check_radius,
                                          check_window, normal_scalar, normals)

OCCUPANCY_BLOCK = 8
BLOCK_SHIFT = 3  # log2(OCCUPANCY_BLOCK)
TILE_SIZE = 64
SETTLE_CHUNK = 16
SETTLE_MARGIN = 8  # >= MAX_REPOSE_STEPS: how far a settling cell looks beside and below it
# How far from a waiting pixel's cell a terrain change wakes it, in cells: the reach of
# the unburial search (engine.kernels.deposit.UNBURY_RADII), a whole number of chunks.
WAKE_REACH = 32
WAKE_CHUNKS = WAKE_REACH // SETTLE_CHUNK
assert WAKE_CHUNKS * SETTLE_CHUNK == WAKE_REACH
assert 2 * SETTLE_MARGIN + 1 <= SETTLE_CHUNK + 1  # see mark_settle
_SETTLE_GRID_WRITE = 1 << 16  # writes of more cells mark settle chunks on a grid
OVERRIDE_NAMES = ("cell_stickiness", "cell_bounciness", "cell_strength")
OVERRIDE_DTYPE = np.float32
WRITE_CELLS = 1 << 20  # cells a bulk write handles at once (bounds its temporaries)


@leaf
def box_has_solid(table: np.ndarray, width: int, height: int, x0: int, y0: int, x1: int,
                  y1: int) -> bool:
    """Scalar twin of :meth:`Terrain.any_solid_in_boxes` for one inclusive box, asked of
    an :meth:`Terrain.occupancy_table` (conservative; False for a box outside the world)."""
    if x1 < 0 or x0 >= width or y1 < 0 or y0 >= height:
        return False
    bx0 = max(x0, 0) >> BLOCK_SHIFT
    by0 = max(y0, 0) >> BLOCK_SHIFT
    bx1 = min(x1, width - 1) >> BLOCK_SHIFT
    by1 = min(y1, height - 1) >> BLOCK_SHIFT
    return table[by1 + 1, bx1 + 1] - table[by0, bx1 + 1] - table[by1 + 1, bx0] + table[by0, bx0] > 0


@twin
def summed_area_rows_scalar(block_solid: np.ndarray, blocks_wide: int, table: np.ndarray, first: int) -> None:
    """Twin of the occupancy table rebuild (:meth:`Terrain.occupancy_table`) from block row
    ``first`` on: ``table[r + 1, c + 1]`` = solid cells of blocks in rows ``<= r`` and
    columns ``<= c``, built on row ``first`` of the table (rows above are unchanged)."""
    rows = len(block_solid) // blocks_wide
    for r in range(first, rows):
        running = 0
        base = r * blocks_wide
        for c in range(blocks_wide):
            running += block_solid[base + c]
            table[r + 1, c + 1] = table[r, c + 1] + running


@twin
def account_written_scalar(flat_index: np.ndarray, old_material: np.ndarray, new_loose: np.ndarray,
                           material: np.ndarray, width: int, height: int, solid_by_material: np.ndarray,
                           block_solid: np.ndarray, blocks_wide: int, loose: np.ndarray,
                           loose_per_chunk: np.ndarray, chunks_wide: int, dirty_tiles: np.ndarray,
                           tiles_wide: int, settle: bool, settle_mask: np.ndarray, change_stamp: np.ndarray,
                           near_change_stamp: np.ndarray, chunks_high: int, revision: int) -> tuple[int, int, int]:
    """Twin of the bookkeeping :meth:`Terrain.write` does after cells changed, one cell at
    a time: per-material solid counts, per-block solid counts, loose marks and their
    per-chunk counts, dirty tiles, the chunks' change stamps (set to ``revision``: the
    written chunk's ``change_stamp``, and ``near_change_stamp`` of every chunk within
    ``WAKE_CHUNKS`` of it, ``chunks_high`` rows) and (``settle``) the settle chunks to wake.

    ``flat_index`` are unique cells already holding their new ``material``;
    ``old_material`` and ``new_loose`` hold one value per cell, or one for all.  The
    chunks to wake are set in ``settle_mask`` (one byte per chunk: the
    :class:`ChunkSet`'s mask).  Returns ``(first block row whose solid count changed,
    or ``len(block_solid) // blocks_wide`` if none; change of the loose total; chunks
    newly marked)``.
    """
    right = width - 1
    bottom = height - 1
    one_old = len(old_material) == 1
    one_loose = len(new_loose) == 1
    first_row = len(block_solid) // blocks_wide
    loose_delta = 0
    marked = 0
    for k in range(len(flat_index)):
        cell = flat_index[k]
        old = int(old_material[0]) if one_old else int(old_material[k])
        new = int(material[cell])
        solid_by_material[old] -= 1
        solid_by_material[new] += 1
        x = cell % width
        y = cell // width
        delta = (1 if new != 0 else 0) - (1 if old != 0 else 0)
        if delta != 0:
            block_solid[(y >> BLOCK_SHIFT) * blocks_wide + (x >> BLOCK_SHIFT)] += delta
            if y >> BLOCK_SHIFT < first_row:
                first_row = y >> BLOCK_SHIFT
        flag = new_loose[0] if one_loose else new_loose[k]
        mark = 1 if flag and new != 0 else 0
        moved = mark - int(loose[cell])
        if moved != 0:
            loose_per_chunk[(y // SETTLE_CHUNK) * chunks_wide + x // SETTLE_CHUNK] += moved
            loose_delta += moved
            loose[cell] = mark
        dirty_tiles[(y // TILE_SIZE) * tiles_wide + x // TILE_SIZE] = True
        chunk_x = x // SETTLE_CHUNK
        chunk_y = y // SETTLE_CHUNK
        if change_stamp[chunk_y * chunks_wide + chunk_x] != revision:  # once per chunk and write
            change_stamp[chunk_y * chunks_wide + chunk_x] = revision
            for near_y in range(max(chunk_y - WAKE_CHUNKS, 0), min(chunk_y + WAKE_CHUNKS, chunks_high - 1) + 1):
                for near_x in range(max(chunk_x - WAKE_CHUNKS, 0), min(chunk_x + WAKE_CHUNKS, chunks_wide - 1) + 1):
                    near_change_stamp[near_y * chunks_wide + near_x] = revision
        if settle:
            # The chunks of the box SETTLE_MARGIN left, right and above, one below (see mark_settle).
            x0 = max(x - SETTLE_MARGIN, 0) // SETTLE_CHUNK
            x1 = min(x + SETTLE_MARGIN, right) // SETTLE_CHUNK
            y0 = max(y - SETTLE_MARGIN, 0) // SETTLE_CHUNK * chunks_wide
            y1 = min(y + 1, bottom) // SETTLE_CHUNK * chunks_wide
            for chunk in (y0 + x0, y0 + x1, y1 + x0, y1 + x1):
                if settle_mask[chunk] == 0:
                    settle_mask[chunk] = 1
                    marked += 1
    return first_row, loose_delta, marked


def check_size(width: object, height: object) -> tuple[int, int]:
    """``(width, height)`` as ints; ``ValueError`` outside 1..32768 a side or 2^26 cells."""
    sides = integer("width", width, 1, MAX_WORLD_SIDE), integer("height", height, 1, MAX_WORLD_SIDE)
    if sides[0] * sides[1] > MAX_WORLD_CELLS:
        raise ValueError(f"width * height must be at most {MAX_WORLD_CELLS:,} cells (e.g. 8192x8192), "
                         f"got {width}x{height} = {sides[0] * sides[1]:,}")
    return sides


def check_cell(name: str, value: object) -> int:
    """A cell coordinate: an int (or an integral float, numpy scalars too) within ±2^40."""
    if is_int(value):
        number = int(value)
    elif isinstance(value, (float, np.floating)) and math.isfinite(value) and float(value).is_integer():
        number = int(value)
    else:
        raise ValueError(f"{name} must be an integer cell coordinate, got {value!r}")
    if abs(number) > MAX_CELL_COORDINATE:
        raise ValueError(f"{name} must be a cell coordinate in -2**40..2**40, got {value!r}")
    return number


def check_cells(name: str, values: object, *, bounded: bool = True) -> np.ndarray:
    """Cell coordinates as an int64 array (ints or integral floats; within ±2^40 if ``bounded``)."""
    array = np.asarray(values)
    if array.dtype.kind in "iu":
        # Unbounded int64 (the physics' own calls) skips the scan: cells outside the
        # world are air and never indexed.  Other int types may not fit int64.
        if (bounded or array.dtype.kind == "u") and array.size \
                and (array.min() < -MAX_CELL_COORDINATE or array.max() > MAX_CELL_COORDINATE):
            raise ValueError(f"{name} must be cell coordinates in -2**40..2**40")
        return array.astype(np.int64, copy=False)
    if array.dtype.kind != "f":
        raise ValueError(f"{name} must be integer cell coordinates, got {array.dtype} values")
    bad = ~np.isfinite(array) | (np.floor(array) != array) | (np.abs(array) > MAX_CELL_COORDINATE)
    if bad.any():
        raise ValueError(f"{name} must be integer cell coordinates in -2**40..2**40, got e.g. {array[bad][0]!r}")
    return array.astype(np.int64)


class ChunkSet(MutableSet[int]):
    """The dirty settle chunks: a set of flat chunk ids kept as one byte per chunk.

    A set as far as callers go (``in``, iteration in ascending order, ``len``, ``add``,
    ``update``, ``clear``, comparisons), and a mask (:attr:`mask`) the bookkeeping
    marks directly, with no Python int per chunk.  Inside a transaction
    (:meth:`begin`) the mask is copied on its first change only, so a step that wakes
    nothing copies nothing.
    """

    __slots__ = ("mask", "_maybe_any", "_journaling", "_saved")

    def __init__(self, size: int) -> None:
        self.mask = np.zeros(size, dtype=np.uint8)
        self._maybe_any = False  # False: certainly empty (an idle step asks for free)
        self._journaling = False
        self._saved: np.ndarray | None = None

    # transactions
    def begin(self) -> None:
        self._journaling, self._saved = True, None

    def commit(self) -> None:
        self._journaling, self._saved = False, None

    def rollback(self) -> None:
        if self._saved is not None:
            self.mask[:] = self._saved
            self._maybe_any = True
        self.commit()

    def will_change(self) -> None:
        """Call before marking :attr:`mask` directly."""
        if self._journaling and self._saved is None:
            self._saved = self.mask.copy()
        self._maybe_any = True

    # the set protocol
    def ids(self) -> np.ndarray:
        """The chunk ids, ascending (int64)."""
        return np.flatnonzero(self.mask) if self._maybe_any else np.zeros(0, dtype=np.int64)

    def __contains__(self, chunk: object) -> bool:
        return isinstance(chunk, (int, np.integer)) and 0 <= int(chunk) < len(self.mask) \
            and bool(self.mask[int(chunk)])

    def __iter__(self) -> Iterator[int]:
        return iter(self.ids().tolist())

    def __len__(self) -> int:
        return int(np.count_nonzero(self.mask)) if self._maybe_any else 0

    def __bool__(self) -> bool:
        if self._maybe_any and not self.mask.any():
            self._maybe_any = False
        return self._maybe_any

    def __repr__(self) -> str:
        return f"ChunkSet({self.ids().tolist()})"

    def _checked(self, chunks: Iterable[int] | np.ndarray) -> np.ndarray:
        ids = np.asarray(list(chunks) if not isinstance(chunks, np.ndarray) else chunks).reshape(-1)
        if ids.size and (ids.dtype.kind not in "iu" or ids.min() < 0 or ids.max() >= len(self.mask)):
            raise ValueError(f"settle chunk ids must be ints in 0..{len(self.mask) - 1}")
        return ids.astype(np.int64, copy=False)

    def add(self, chunk: int) -> None:
        self.update(np.array([chunk]))

    def discard(self, chunk: int) -> None:
        if chunk in self:
            self.will_change()
            self.mask[int(chunk)] = 0

    def update(self, chunks: Iterable[int] | np.ndarray) -> None:
        """Add every id of ``chunks`` (any iterable of ints, or an int array)."""
        ids = self._checked(chunks)
        if ids.size:
            self.will_change()
            self.mask[ids] = 1

    def clear(self) -> None:
        if self._maybe_any:
            self.will_change()
            self.mask[:] = 0
            self._maybe_any = False


def _cells_or_one(values: np.ndarray | int | bool, dtype: type) -> np.ndarray:
    """A contiguous 1-D array of per-cell values, or of one value for all cells (a scalar
    gives a shared one-value array): the shape :func:`account_written_scalar` takes."""
    if isinstance(values, (bool, int, np.integer, np.bool_)):
        key = (dtype, int(values))
        one = _ONE_VALUE.get(key)
        if one is None:
            one = _ONE_VALUE[key] = np.full(1, values, dtype=dtype)  # never written: shared
        return one
    return np.ascontiguousarray(values, dtype=dtype)  # (a 0-d array becomes one value)


_ONE_VALUE: dict[tuple[type, int], np.ndarray] = {}


class KernelArrays(NamedTuple):
    """The terrain's three cell arrays (flat, ``x + y * width``)."""

    material: np.ndarray
    colour: np.ndarray
    loose: np.ndarray


#: A journaled cell write: the cells and their old material, colour, overrides, loose marks.
_CellUndo = tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray], np.ndarray]


class _RectUndo(NamedTuple):
    """A journaled paint of the box ``[x0, x1) × [y0, y1)``: the cells of it that were
    solid and their old values (every other cell of the box was air)."""

    box: tuple[int, int, int, int]
    cells: np.ndarray
    material: np.ndarray
    colour: np.ndarray
    overrides: dict[str, np.ndarray]
    loose: np.ndarray


#: Cells the books are recounted in at once after an undo that ran out of memory
#: (bounds its temporaries well inside ``engine.ecs.transaction.RESERVE_BYTES``).
RECOUNT_CELLS = 1 << 18

_Method = TypeVar("_Method", bound=Callable[..., Any])


def _uninterrupted(method: _Method) -> _Method:
    """Run ``method`` with Ctrl-C held: a cell write and its bookkeeping (counts, journal,
    loose marks) happen together or not at all, so an undo never replays onto half-kept books."""
    @functools.wraps(method)
    def held(self: "Terrain", *args: Any, **kwargs: Any) -> Any:
        with interrupts_held():
            try:
                return method(self, *args, **kwargs)
            except BaseException:
                self._books_suspect = True  # counts may be half updated: an undo recounts them
                raise
    return held  # type: ignore[return-value]


def _read_only(array: np.ndarray) -> np.ndarray:
    view = array.view()
    view.flags.writeable = False
    return view


class Terrain:
    """Static pixels of the world; see the module docstring."""

    def __init__(self, width: int, height: int) -> None:
        self.width, self.height = check_size(width, height)
        size = self.width * self.height
        self._material = np.zeros(size, dtype=np.uint8)
        self._colour = np.zeros(size, dtype=np.uint32)
        self._solid_by_material = np.zeros(256, dtype=np.int64)
        self.blocks_wide = -(-self.width // OCCUPANCY_BLOCK)
        self.blocks_high = -(-self.height // OCCUPANCY_BLOCK)
        self._block_solid = np.zeros(self.blocks_wide * self.blocks_high, dtype=np.int64)
        self._summed_area = np.zeros((self.blocks_high + 1, self.blocks_wide + 1), dtype=np.int64)
        self._summed_area_from = self.blocks_high  # first block row the table is stale from
        self.tiles_wide = -(-self.width // TILE_SIZE)
        self.tiles_high = -(-self.height // TILE_SIZE)
        self.dirty_tiles = np.zeros((self.tiles_high, self.tiles_wide), dtype=bool)
        self.revision = 0  # bumped by every write (a cheap 'terrain may have changed' flag)
        self._loose = np.zeros(size, dtype=np.uint8)
        self.track_settle = False  # the Sandbox turns it on when settling is enabled
        self.chunks_wide = -(-self.width // SETTLE_CHUNK)
        self.chunks_high = -(-self.height // SETTLE_CHUNK)
        self.settle_dirty = ChunkSet(self.chunks_wide * self.chunks_high)
        self.loose_per_chunk = np.zeros(self.chunks_wide * self.chunks_high, dtype=np.int64)
        # The revision of the last write that touched each settle chunk (a cell's
        # material or loose mark), and of the last one within WAKE_CHUNKS chunks of it:
        # a waiting pixel parks until the near stamp of its chunk is newer than its
        # parking (see engine.physics, "parking").  Never restored by a rollback (its
        # rewrites stamp again): a stamp is at least as new as the last change, which
        # is all parking needs.
        self.change_stamp = np.zeros(self.chunks_wide * self.chunks_high, dtype=np.int64)
        self.near_change_stamp = np.zeros(self.chunks_wide * self.chunks_high, dtype=np.int64)
        self._loose_total = 0
        self.settle_work = 0  # settle chunks visited, ever (a work counter for tests and benchmarks)
        self.settle_scratch: np.ndarray | None = None  # the scalar twin's claim marks, allocated on use
        # How writes are accounted: None = numpy; the Sandbox's compiled path sets the
        # compiled account_written_scalar (same results, without numpy's per-call cost).
        self.accounting: Callable[..., tuple[int, int, int]] | None = None
        self.summed_area_rows: Callable[..., None] | None = None  # likewise, for the occupancy table
        self.source = "blank"  # where the pixels came from (for messages)
        # Per-cell overrides, allocated on first use (NaN = the material's value):
        # surface stickiness / bounciness for pixels that hit the cell, and strength.
        self.cell_stickiness: np.ndarray | None = None
        self.cell_bounciness: np.ndarray | None = None
        self.cell_strength: np.ndarray | None = None
        # Undo journal of a running transaction (None = none): see begin().
        self._journal: list[_CellUndo | _RectUndo] | None = None
        self._journal_whole: tuple[np.ndarray, np.ndarray, dict[str, np.ndarray | None], np.ndarray] | None = None
        self._journal_overrides: dict[str, np.ndarray | None] = {}
        self._cell_index = CellIndex(size)  # cells of the materials cells_of was asked for
        self._views = KernelArrays(*(_read_only(a) for a in (self._material, self._colour, self._loose)))
        self._books_suspect = False  # a write raised midway: the next rollback recounts

    # ------------------------------------------------------------ the arrays
    # Read-only views for callers: a direct write would slip past the counts, the undo
    # journal, the ledger and the broad phase, so it raises.  Writes go through
    # write()/fill_rect()/load_arrays()/set_loose(), or a kernel writes the arrays of
    # kernel_arrays() in place and reports what it wrote with record_written().
    @property
    def material(self) -> np.ndarray:
        """Material id per cell (flat, uint8, 0 = air); read-only."""
        return self._views.material

    @property
    def colour(self) -> np.ndarray:
        """Packed B,G,R,A colour per cell (flat, uint32, 0 on air); read-only."""
        return self._views.colour

    @property
    def loose(self) -> np.ndarray:
        """1 on deposited cells that may still settle (flat, uint8); read-only."""
        return self._views.loose

    def __getstate__(self) -> dict[str, object]:  # copies and pickles: the views follow their arrays
        state = dict(self.__dict__)
        del state["_views"]
        return state

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__dict__.update(state)
        self._views = KernelArrays(*(_read_only(a) for a in (self._material, self._colour, self._loose)))

    @property
    def in_transaction(self) -> bool:
        """True between :meth:`begin` and :meth:`commit`/:meth:`rollback`."""
        return self._journal is not None

    @contextlib.contextmanager
    def kernel_writes(self, may_write: np.ndarray | None = None, *, air: bool = False) -> Iterator[KernelArrays]:
        """:meth:`kernel_arrays` for a block that writes cells in place and then records
        them: a Ctrl-C is held until the block ends, so it never lands between a write
        and its record (which the undo would miss).

        ``may_write`` (flat cells, a superset of those the block may write): inside a
        transaction their values are kept first, so that if the block raises before it
        records its writes the cells are put back as they were (journal before write).
        With ``air``, the caller vouches that every cell of ``may_write`` is air now
        (material, colour and loose mark all 0): nothing is copied, and a failed block
        writes air back into them.
        """
        with interrupts_held():
            saved: tuple[np.ndarray, Any, Any, Any] | None = None
            journal = self._journal
            if may_write is not None and journal is not None:
                cells = np.asarray(may_write, dtype=np.int64).reshape(-1)
                if air:
                    saved = (cells, np.uint8(0), np.uint32(0), np.uint8(0))  # what air is: nothing to copy
                else:
                    saved = (cells, self._material[cells], self._colour[cells], self._loose[cells])  # (copies)
            mark = len(journal) if journal is not None else 0
            try:
                yield self.kernel_arrays()
            except BaseException:
                self._books_suspect = True
                if saved is not None and journal is not None and self._journal is journal and len(journal) == mark:
                    cells, material, colour, loose = saved  # nothing recorded yet: put the cells back
                    self._material[cells], self._colour[cells], self._loose[cells] = material, colour, loose
                raise

    def kernel_arrays(self) -> KernelArrays:
        """The writable ``material``, ``colour`` and ``loose`` arrays, for kernels that
        write cells in place; the caller must then :meth:`record_written` every cell it
        wrote (before anything else reads the counts), so the journal and counts hold."""
        return KernelArrays(self._material, self._colour, self._loose)

    # ------------------------------------------------------------ transactions
    def begin(self) -> None:
        """Start journaling writes so that :meth:`rollback` can undo them.

        The journal holds the old values of the cells each :meth:`write` touches
        (memory proportional to what changes, nothing copied up front); an operation
        on the whole terrain (:meth:`load_arrays`, replacing the overrides) copies
        the terrain once, on first use.
        """
        self._journal = []
        self._journal_whole = None
        self._journal_overrides = {name: getattr(self, name) for name in OVERRIDE_NAMES}
        self.settle_dirty.begin()

    def commit(self) -> None:
        """Keep every write since :meth:`begin` and stop journaling."""
        self._journal = None
        self._journal_whole = None
        self._journal_overrides = {}
        self.settle_dirty.commit()

    def rollback(self) -> None:
        """Undo every write since :meth:`begin` (counts, occupancy and overrides too).

        Out of memory while replaying the journal with its bookkeeping, it puts the
        journaled values back in place (which allocates nothing), lets the journal go
        and recounts the books a band of :data:`RECOUNT_CELLS` at a time: an undo never
        stops half done."""
        journal, whole = self._journal, self._journal_whole
        if journal is None:
            return
        self._journal = None
        try:
            self._replay(journal, whole)
            self._restore_override_arrays()
            if self._books_suspect:  # a write raised midway: the cells are back, recount their books
                self._recount_books()
        except MemoryError:
            self._put_back(journal, whole)
            del journal, whole
            self._journal_whole = None
            self._restore_override_arrays()
            self._recount_books()
        self._books_suspect = False
        if self.settle_scratch is not None:  # a settle pass that raised may have left claim marks
            self.settle_scratch[:] = 0
        self.settle_dirty.rollback()
        self.commit()

    def _restore_override_arrays(self) -> None:
        """Rebind the override arrays held at :meth:`begin` (their values copied back in
        place: callers may hold them).  Allocates nothing; may run twice."""
        for name, original in self._journal_overrides.items():
            current = getattr(self, name)
            if original is not None and current is not None and current is not original:
                original[:] = current  # keep the array object callers may hold
            setattr(self, name, original)

    def _replay(self, journal: list[_CellUndo | _RectUndo],
                whole: tuple[np.ndarray, np.ndarray, dict[str, np.ndarray | None], np.ndarray] | None) -> None:
        """Undo the journal through the bookkeeping writes (the books stay exact as they go)."""
        if whole is not None:
            # The terrain as it was at the first whole-terrain operation...
            material, colour, overrides, loose = whole
            self._material[:] = material
            self._colour[:] = colour
            for name, array in overrides.items():
                setattr(self, name, array)
            self._rebuild_counts()
            self.set_loose(loose)
        # ... then the writes journaled before it, undone newest first.
        for entry in reversed(journal):
            if isinstance(entry, _RectUndo):
                x0, y0, x1, y1 = entry.box
                self._fill_band(x0, y0, x1, y1, AIR, None)
            flat_index, material, colour, cell_overrides, loose = (
                (entry.cells, entry.material, entry.colour, entry.overrides, entry.loose)
                if isinstance(entry, _RectUndo) else entry)
            self.write(flat_index, material, colour, loose=loose != 0)
            for name, values in cell_overrides.items():
                array = getattr(self, name)
                if array is not None:
                    array[flat_index] = values

    def _put_back(self, journal: list[_CellUndo | _RectUndo],
                  whole: tuple[np.ndarray, np.ndarray, dict[str, np.ndarray | None], np.ndarray] | None) -> None:
        """The cell values of :meth:`_replay`, written in place with no bookkeeping (and no
        allocation: each journaled array goes back where it came from).  Whatever part
        of a replay ran before, the cells end as they were at :meth:`begin`."""
        if whole is not None:
            material, colour, overrides, loose = whole
            self._material[:] = material
            self._colour[:] = colour
            self._loose[:] = loose
            for name, array in overrides.items():
                setattr(self, name, array)
        grids = (self._material.reshape(self.height, self.width), self._colour.reshape(self.height, self.width),
                 self._loose.reshape(self.height, self.width))
        for entry in reversed(journal):
            if isinstance(entry, _RectUndo):
                x0, y0, x1, y1 = entry.box
                for grid in grids:
                    grid[y0:y1, x0:x1] = 0
                for array in self.property_overrides().values():
                    array.reshape(self.height, self.width)[y0:y1, x0:x1] = np.nan
                flat_index, material, colour, cell_overrides, loose = (entry.cells, entry.material, entry.colour,
                                                                  entry.overrides, entry.loose)
            else:
                flat_index, material, colour, cell_overrides, loose = entry
            self._material[flat_index] = material
            self._colour[flat_index] = colour
            self._loose[flat_index] = loose
            for name, values in cell_overrides.items():
                array = getattr(self, name)
                if array is not None:
                    array[flat_index] = values

    def _recount_books(self) -> None:
        """Every count derived from the cell arrays, recounted in bands of
        :data:`RECOUNT_CELLS` (bounded temporaries); the cell index is let go (it is
        scanned again when next asked)."""
        self._solid_by_material[:] = self._material_counts(RECOUNT_CELLS)
        self._block_solid[:] = self._block_counts(RECOUNT_CELLS)
        self._count_loose(RECOUNT_CELLS)
        self._stale_from(0)
        self.dirty_tiles[:] = True
        self.revision += 1
        self.change_stamp[:] = self.near_change_stamp[:] = self.revision
        self._cell_index = CellIndex(self.width * self.height)

    def _journal_everything(self) -> None:
        """Before a whole-terrain operation inside a transaction: copy the terrain once."""
        if self._journal is not None and self._journal_whole is None:
            self._journal_whole = (self.material.copy(), self.colour.copy(),
                                   {name: None if (a := getattr(self, name)) is None else a.copy()
                                    for name in OVERRIDE_NAMES}, self.loose.copy())

    # ---------------------------------------------------------------- queries
    @property
    def shape(self) -> tuple[int, int]:
        """(height, width) of the grid views."""
        return self.height, self.width

    # The queries check their arguments like the facade (``ValueError`` naming them):
    # cell coordinates are ints or integral floats (numpy scalars too) within ±2^40.
    def in_bounds(self, x: int, y: int) -> bool:
        """Whether cell ``(x, y)`` lies inside the world."""
        x, y = check_cell("x", x), check_cell("y", y)
        return 0 <= x < self.width and 0 <= y < self.height

    def is_solid(self, x: int, y: int) -> bool:
        """Whether cell ``(x, y)`` is solid; outside the world is air."""
        x, y = check_cell("x", x), check_cell("y", y)
        return 0 <= x < self.width and 0 <= y < self.height and bool(self.material[x + y * self.width])

    def are_solid(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """Vectorised :meth:`is_solid` for arrays of cells."""
        xs = check_cells("xs", xs, bounded=False)
        ys = check_cells("ys", ys, bounded=False)
        if xs.shape != ys.shape:
            raise ValueError(f"xs and ys must have one shape, got {xs.shape} and {ys.shape}")
        # Viewed unsigned, a negative coordinate is huge: one comparison per axis.
        inside = xs.view(np.uint64) < self.width
        inside &= ys.view(np.uint64) < self.height
        flat = ys * self.width
        flat += xs
        flat[~inside] = 0
        solid = self.material[flat] != 0
        solid &= inside
        return solid

    def material_at(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """Material ids at arrays of cells (air outside the world)."""
        xs = check_cells("xs", xs, bounded=False)
        ys = check_cells("ys", ys, bounded=False)
        if xs.shape != ys.shape:
            raise ValueError(f"xs and ys must have one shape, got {xs.shape} and {ys.shape}")
        inside = (xs >= 0) & (xs < self.width) & (ys >= 0) & (ys < self.height)
        out = np.zeros(xs.shape, dtype=np.uint8)
        out[inside] = self.material[xs[inside] + ys[inside] * self.width]
        return out

    def solid_count(self) -> int:
        """Solid (non-air) cells in the whole terrain, kept exact by every write."""
        return int(self._solid_by_material[1:].sum())

    def cells_of(self, material: int) -> np.ndarray:
        """Flat indices (``x + y * width``, ascending, a fresh array) of the cells holding
        solid ``material`` (an id 1..255).  The first call scans the world; from then on the
        write bookkeeping keeps that material's cells, so a call costs its cells, not the
        world's (``engine.world.cell_index``)."""
        material = integer("material", material, 1, 255)
        return self._cell_index.cells(material, self.material)

    def solid_count_by_material(self) -> np.ndarray:
        """Solid cells per material id (length 256, index 0 unused)."""
        out = self._solid_by_material.copy()
        out[0] = 0
        return out

    def normal(self, x: int, y: int, radius: int = DEFAULT_NORMAL_RADIUS,
               window: str = DEFAULT_NORMAL_WINDOW) -> tuple[float, float]:
        """Surface normal at ``(x, y)`` (unit, finite; ``(0, -1)`` when degenerate)."""
        x, y = check_cell("x", x), check_cell("y", y)
        nx, ny, _ = normal_scalar(self.material, self.width, self.height, x, y, check_radius(radius),
                                  check_window(window))
        return nx, ny

    def normals(self, xs: np.ndarray, ys: np.ndarray, radius: int = DEFAULT_NORMAL_RADIUS,
                window: str = DEFAULT_NORMAL_WINDOW) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised :meth:`normal` for 1-D arrays of cells: ``(nx, ny)`` float64 arrays."""
        xs, ys = check_cells("xs", xs), check_cells("ys", ys)
        if xs.ndim != 1 or xs.shape != ys.shape:
            raise ValueError(f"xs and ys must be 1-D arrays of one length, got shapes {xs.shape} and {ys.shape}")
        nx, ny, _ = normals(self.material, self.width, self.height, xs, ys, check_radius(radius),
                            check_window(window))
        return nx, ny

    def material_grid(self) -> np.ndarray:
        """(height, width) read-only view of the material ids."""
        view = self.material.reshape(self.height, self.width).view()
        view.flags.writeable = False
        return view

    def colour_grid(self) -> np.ndarray:
        """The colours as a (height, width) uint32 view (packed B,G,R,A)."""
        view = self.colour.reshape(self.height, self.width).view()
        view.flags.writeable = False
        return view

    # ---------------------------------------------------------- occupancy
    def occupancy_table(self) -> np.ndarray:
        """The summed-area table of solid cells per 8×8 block (int64, ``(blocks_high + 1,
        blocks_wide + 1)``, zero first row and column), brought up to date; read-only use."""
        first = self._summed_area_from
        if first < self.blocks_high:
            if self.summed_area_rows is not None:
                self.summed_area_rows(self._block_solid, self.blocks_wide, self._summed_area, first)
            else:
                # Rows above `first` are unchanged: build on the table's row `first`.
                grid = self._block_solid.reshape(self.blocks_high, self.blocks_wide)[first:]
                np.cumsum(np.cumsum(grid, axis=0), axis=1, out=self._summed_area[first + 1:, 1:])
                self._summed_area[first + 1:, 1:] += self._summed_area[first, 1:]
            self._summed_area_from = self.blocks_high
        return self._summed_area

    def _stale_from(self, block_row: int) -> None:
        """The occupancy table is stale from block row ``block_row`` on."""
        if block_row < self._summed_area_from:
            self._summed_area_from = block_row

    def first_solid_row(self) -> int:
        """A row no solid cell lies above: the top row of the first 8×8 block row holding
        solid (``height`` when the world is all air).  From the occupancy table, O(log)."""
        per_row = self.occupancy_table()[1:, -1]  # solid cells in block rows 0..r, cumulative
        return min(int(np.searchsorted(per_row, 1)) * OCCUPANCY_BLOCK, self.height)

    def block_solid_counts(self) -> np.ndarray:
        """Solid cells per 8×8 block, flat (``blocks_wide`` a row, int64), exact after every
        write; read-only use."""
        return self._block_solid

    def any_solid_in_boxes(self, x0: np.ndarray, y0: np.ndarray, x1: np.ndarray,
                           y1: np.ndarray) -> np.ndarray:
        """For inclusive cell boxes, whether any 8×8 block the box touches holds a solid cell.

        Conservative, as a broad phase must be: never False when a cell in the box is
        solid, possibly True when the only solid cells share a block with the box.
        Boxes entirely outside the world are False (outside is air).
        """
        self.occupancy_table()
        # Clamp into the world, then to block coordinates (8 = 1 << 3).
        bx0 = np.maximum(x0, 0) >> BLOCK_SHIFT
        by0 = np.maximum(y0, 0) >> BLOCK_SHIFT
        bx1 = np.minimum(x1, self.width - 1) >> BLOCK_SHIFT
        by1 = np.minimum(y1, self.height - 1) >> BLOCK_SHIFT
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
    @_uninterrupted
    def write(self, flat_index: np.ndarray, material: np.ndarray | int,
              colour: np.ndarray | int, loose: np.ndarray | bool = False) -> None:
        """Set cells (unique flat indices) to ``material``/``colour``; keeps counts exact.

        ``loose`` (one flag, or one per cell) marks the solid ones as free to settle."""
        flat_index = np.asarray(flat_index, dtype=np.int64)
        if flat_index.size == 0:
            return
        old_material = self.material[flat_index]
        if self._journal is not None and self._journal_whole is None:
            self._journal.append((flat_index.copy(), old_material, self.colour[flat_index],
                                  {name: array[flat_index] for name, array in self.property_overrides().items()},
                                  self.loose[flat_index]))
        if np.ndim(material) == 0:  # one material (no broadcast copies): its colour, or 0 for air
            self._material[flat_index] = material
            self._colour[flat_index] = colour if int(material) != 0 else 0
        else:
            new_material = np.asarray(material, dtype=np.uint8)
            self._material[flat_index] = new_material
            self._colour[flat_index] = np.where(new_material != 0, colour, 0)
        self._account_written(flat_index, old_material, loose)

    @_uninterrupted
    def record_written(self, flat_index: np.ndarray, old_material: np.ndarray | int,
                       loose: np.ndarray | bool = False, old_colour: np.ndarray | int = 0) -> None:
        """Account for cells a kernel has already written into ``material``/``colour``.

        ``old_material`` and ``old_colour`` are what the cells held before (a scalar for
        all, or one per cell; colour 0 by default: a kernel that writes air cells only
        need not pass it); ``loose`` as in :meth:`write`.  Inside a transaction the old
        values are journaled, as :meth:`write` journals them.  Keeps the counts,
        occupancy, overrides, loose flags, dirty tiles, settle chunks and revision exact,
        as :meth:`write` does.  Kernels must write colour 0 to air.
        """
        flat_index = np.asarray(flat_index, dtype=np.int64)
        if flat_index.size == 0:
            return
        if self._journal is not None and self._journal_whole is None:
            # The overrides and loose marks are still the old ones: only this call resets
            # them.  (One value for all cells is kept as it is: write() takes either.)
            self._journal.append((flat_index.copy(), np.array(old_material, dtype=np.uint8),
                                  np.array(old_colour, dtype=np.uint32),
                                  {name: array[flat_index] for name, array in self.property_overrides().items()},
                                  self.loose[flat_index]))
        self._account_written(flat_index, old_material, loose)

    def _account_written(self, flat_index: np.ndarray, old_material: np.ndarray | int,
                         loose: np.ndarray | bool) -> None:
        """Counts, occupancy, overrides, loose marks, dirty tiles, settle chunks, revision."""
        # A written cell has its material's defaults (costs nothing without overrides).
        if self.cell_stickiness is not None:
            self.cell_stickiness[flat_index] = np.nan
        if self.cell_bounciness is not None:
            self.cell_bounciness[flat_index] = np.nan
        if self.cell_strength is not None:
            self.cell_strength[flat_index] = np.nan
        self.revision += 1
        if self._cell_index:
            self._cell_index.written(flat_index, old_material, self.material)
        if self.accounting is not None and len(flat_index) <= _SETTLE_GRID_WRITE:
            self._account_compiled(flat_index, old_material, loose)
            return
        new_material = self.material[flat_index]
        new_solid = new_material != 0
        self._solid_by_material += np.bincount(new_material, minlength=256)
        if np.ndim(old_material) == 0:  # one old value for all (a kernel's record of air it filled)
            old = int(old_material)
            self._solid_by_material[old] -= len(flat_index)
            changed = new_solid if old == 0 else ~new_solid
        else:
            old_material = np.asarray(old_material, dtype=np.uint8)
            self._solid_by_material -= np.bincount(old_material, minlength=256)
            changed = new_solid != (old_material != 0)
        ys, xs = np.divmod(flat_index, self.width)
        if changed.any():
            rows = ys[changed]
            blocks = (rows >> BLOCK_SHIFT) * self.blocks_wide + (xs[changed] >> BLOCK_SHIFT)
            np.add.at(self._block_solid, blocks, np.where(new_solid[changed], 1, -1))
            self._stale_from(int(rows.min()) >> BLOCK_SHIFT)
        if loose is not False or self._any_loose():  # else there is no loose mark to set or clear
            if np.ndim(loose):
                new_loose = new_solid & np.asarray(loose, dtype=bool)
            else:
                new_loose = new_solid if loose else np.zeros_like(new_solid)
            moved = new_loose != (self.loose[flat_index] != 0)
            if moved.any():
                chunk = (ys[moved] // SETTLE_CHUNK) * self.chunks_wide + xs[moved] // SETTLE_CHUNK
                step = np.where(new_loose[moved], 1, -1)
                np.add.at(self.loose_per_chunk, chunk, step)
                self._loose_total += int(step.sum())
            self._loose[flat_index] = new_loose
        self.dirty_tiles[ys // TILE_SIZE, xs // TILE_SIZE] = True
        self._stamp_chunks(np.unique((ys // SETTLE_CHUNK) * self.chunks_wide + xs // SETTLE_CHUNK))
        if self.track_settle:
            self.mark_settle(xs, ys)

    def _account_compiled(self, flat_index: np.ndarray, old_material: np.ndarray | int,
                          loose: np.ndarray | bool) -> None:
        """:meth:`_account_written` through ``self.accounting`` (one compiled loop)."""
        assert self.accounting is not None
        if self.track_settle:
            self.settle_dirty.will_change()
        dirty_tiles = self.dirty_tiles.reshape(-1)  # a view: the kernel marks tiles in place
        assert dirty_tiles.base is self.dirty_tiles, "dirty_tiles must be C-contiguous"
        first_row, loose_delta, _ = self.accounting(
            flat_index, _cells_or_one(old_material, np.uint8), _cells_or_one(loose, np.bool_), self._material,
            self.width, self.height, self._solid_by_material, self._block_solid, self.blocks_wide, self._loose,
            self.loose_per_chunk, self.chunks_wide, dirty_tiles, self.tiles_wide,
            self.track_settle, self.settle_dirty.mask, self.change_stamp, self.near_change_stamp, self.chunks_high,
            self.revision)
        self._stale_from(first_row)
        self._loose_total += int(loose_delta)

    def _stamp_chunks(self, chunks: np.ndarray) -> None:
        """Stamp the (unique) written ``chunks`` and those within ``WAKE_CHUNKS`` of them with the revision."""
        self.change_stamp[chunks] = self.revision
        if len(chunks) > 64:  # a big write: by its bounding box (a superset, for less)
            chunk_y, chunk_x = np.divmod(chunks, self.chunks_wide)
            self._stamp_box(int(chunk_x.min()), int(chunk_y.min()), int(chunk_x.max()), int(chunk_y.max()),
                            written=False)
            return
        span = np.arange(-WAKE_CHUNKS, WAKE_CHUNKS + 1, dtype=np.int64)
        chunk_y, chunk_x = np.divmod(chunks, self.chunks_wide)
        near_x = np.minimum(np.maximum(chunk_x[:, None] + span[None, :], 0), self.chunks_wide - 1)
        near_y = np.minimum(np.maximum(chunk_y[:, None] + span[None, :], 0), self.chunks_high - 1)
        self.near_change_stamp[near_y[:, :, None] * self.chunks_wide + near_x[:, None, :]] = self.revision

    def _stamp_box(self, cx0: int, cy0: int, cx1: int, cy1: int, written: bool = True) -> None:
        """Stamp the chunks ``cx0..cx1 × cy0..cy1`` (if ``written``) and those within
        ``WAKE_CHUNKS`` of them with the revision."""
        if written:
            self.change_stamp.reshape(self.chunks_high, self.chunks_wide)[cy0:cy1 + 1, cx0:cx1 + 1] = self.revision
        self.near_change_stamp.reshape(self.chunks_high, self.chunks_wide)[
            max(cy0 - WAKE_CHUNKS, 0):cy1 + WAKE_CHUNKS + 1,
            max(cx0 - WAKE_CHUNKS, 0):cx1 + WAKE_CHUNKS + 1] = self.revision

    def _any_loose(self) -> bool:
        return self._loose_total > 0

    @_uninterrupted
    def set_loose(self, loose: np.ndarray) -> None:
        """Replace the loose marks (flat, one per cell; dropped on air) and their chunk counts."""
        self._loose[:] = (np.asarray(loose) != 0) & (self.material != 0)
        self._count_loose()
        self.revision += 1
        self.change_stamp[:] = self.near_change_stamp[:] = self.revision  # any loose mark may have changed

    def _count_loose(self, band: int = WRITE_CELLS) -> None:
        """Recount the loose marks per chunk and in all (a band of chunk rows at a time)."""
        per_chunk = self.loose_per_chunk.reshape(self.chunks_high, self.chunks_wide)
        grid = self.loose.reshape(self.height, self.width)
        rows = self._band_rows(band)
        for top in range(0, self.height, rows):
            cells = grid[top:top + rows]
            high = -(-len(cells) // SETTLE_CHUNK)
            padded = np.zeros((high * SETTLE_CHUNK, self.chunks_wide * SETTLE_CHUNK), dtype=np.uint8)
            padded[:len(cells), :self.width] = cells
            first = top // SETTLE_CHUNK
            per_chunk[first:first + high] = padded.reshape(high, SETTLE_CHUNK, self.chunks_wide,
                                                           SETTLE_CHUNK).sum(axis=(1, 3), dtype=np.int64)
        self._loose_total = int(self.loose_per_chunk.sum())

    def _mark_settle_box(self, x0: int, y0: int, x1: int, y1: int) -> None:
        """:meth:`mark_settle` for every cell of the box ``[x0, x1) × [y0, y1)``."""
        cx0 = max(x0 - SETTLE_MARGIN, 0) // SETTLE_CHUNK
        cx1 = min(x1 - 1 + SETTLE_MARGIN, self.width - 1) // SETTLE_CHUNK
        cy0 = max(y0 - SETTLE_MARGIN, 0) // SETTLE_CHUNK
        cy1 = min(y1, self.height - 1) // SETTLE_CHUNK
        rows = np.arange(cy0, cy1 + 1, dtype=np.int64)[:, None] * self.chunks_wide
        self.settle_dirty.update((rows + np.arange(cx0, cx1 + 1, dtype=np.int64)[None, :]).reshape(-1))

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
            self.settle_dirty.update(np.flatnonzero(near[1:-1, 1:-1]))
            return
        right, bottom = self.width - 1, self.height - 1
        # (np.minimum/np.maximum: np.clip costs several times more on small arrays.)
        x0 = np.maximum(xs - SETTLE_MARGIN, 0) // SETTLE_CHUNK
        x1 = np.minimum(xs + SETTLE_MARGIN, right) // SETTLE_CHUNK
        y0 = np.maximum(ys - SETTLE_MARGIN, 0) // SETTLE_CHUNK * self.chunks_wide
        y1 = np.minimum(ys + 1, bottom) // SETTLE_CHUNK * self.chunks_wide
        # Marked in the mask as they come (no np.unique; the ids are in range by construction).
        chunks = self.settle_dirty
        chunks.will_change()
        for row in (y0, y1):
            chunks.mask[row + x0] = 1
            chunks.mask[row + x1] = 1

    @_uninterrupted
    def fill_rect(self, x0: int, y0: int, x1: int, y1: int, material_id: int,
                  materials: MaterialTable) -> int:
        """Set cells ``x0 <= x < x1``, ``y0 <= y < y1`` (inside the world) to ``material_id``,
        textured from ``materials``; returns how many of them were solid before.

        Works on slices a band of rows at a time, so memory stays bounded however
        big the rectangle (a whole 8192² world paints in well under 1 GB).  The
        result is exactly that of :meth:`write` on the same cells.  Inside a
        transaction the rectangle's solid cells are journaled, every band of them
        before any cell is painted (its air cells need nothing kept): an undo costs
        memory for what was solid only, and running out while journaling paints nothing.
        """
        band = max(1, WRITE_CELLS // max(x1 - x0, 1))
        if self._journal is not None and self._journal_whole is None:
            self._journal.extend([self._rect_undo(x0, top, x1, min(top + band, y1)) for top in range(y0, y1, band)])
        return sum(self._fill_band(x0, top, x1, min(top + band, y1), material_id, materials)
                   for top in range(y0, y1, band))

    def _rect_undo(self, x0: int, y0: int, x1: int, y1: int) -> _RectUndo:
        """The journal entry of a paint of the box: its solid cells and their values."""
        inside = np.flatnonzero(self._material.reshape(self.height, self.width)[y0:y1, x0:x1])
        rows, columns = np.divmod(inside, x1 - x0)
        cells = (rows + y0) * self.width + (columns + x0)
        return _RectUndo((x0, y0, x1, y1), cells, self._material[cells], self._colour[cells],
                         {name: array[cells] for name, array in self.property_overrides().items()},
                         self._loose[cells])

    def _fill_band(self, x0: int, top: int, x1: int, bottom: int, material_id: int,
                   materials: MaterialTable | None) -> int:
        """:meth:`fill_rect` of one band of rows, in place (``materials`` unused for air)."""
        material_grid = self._material.reshape(self.height, self.width)
        colour_grid = self._colour.reshape(self.height, self.width)
        cells = material_grid[top:bottom, x0:x1]
        flat = ((np.arange(top, bottom, dtype=np.int64) * self.width)[:, None]
                + np.arange(x0, x1, dtype=np.int64)[None, :]).reshape(-1)
        old_cells = cells.reshape(-1).copy() if self._cell_index else None
        before = np.bincount(cells.reshape(-1), minlength=256)
        was_solid = int(len(flat) - before[0])
        self._solid_by_material -= before
        self._solid_by_material[material_id] += len(flat)
        cells[...] = material_id
        if material_id == AIR:
            colour_grid[top:bottom, x0:x1] = 0
        else:
            assert materials is not None
            ids = np.full(flat.shape, material_id, dtype=np.uint8)
            colour_grid[top:bottom, x0:x1] = materials.colour_by_position(ids, flat).reshape(cells.shape)
        for array in self.property_overrides().values():
            array.reshape(self.height, self.width)[top:bottom, x0:x1] = np.nan
        if old_cells is not None:
            self._cell_index.written(flat, old_cells, self.material)
        self._recount_blocks(x0, top, x1, bottom)
        if self._loose_total:  # painted cells are not loose
            loose = self._loose.reshape(self.height, self.width)[top:bottom, x0:x1]
            if loose.any():
                loose[...] = 0
                self._count_loose()  # (the box's chunks are stamped below)
        if self.track_settle:
            self._mark_settle_box(x0, top, x1, bottom)
        self.dirty_tiles[top // TILE_SIZE:(bottom - 1) // TILE_SIZE + 1,
                         x0 // TILE_SIZE:(x1 - 1) // TILE_SIZE + 1] = True
        self.revision += 1
        self._stamp_box(x0 // SETTLE_CHUNK, top // SETTLE_CHUNK, (x1 - 1) // SETTLE_CHUNK,
                        (bottom - 1) // SETTLE_CHUNK)
        return was_solid

    def _recount_blocks(self, x0: int, y0: int, x1: int, y1: int) -> None:
        """Recount the 8×8 occupancy blocks the cell box ``[x0, x1) × [y0, y1)`` touches."""
        bx0, by0 = x0 // OCCUPANCY_BLOCK, y0 // OCCUPANCY_BLOCK
        bx1, by1 = -(-x1 // OCCUPANCY_BLOCK), -(-y1 // OCCUPANCY_BLOCK)
        cells = self.material.reshape(self.height, self.width)[by0 * OCCUPANCY_BLOCK:by1 * OCCUPANCY_BLOCK,
                                                               bx0 * OCCUPANCY_BLOCK:bx1 * OCCUPANCY_BLOCK]
        padded = np.zeros(((by1 - by0) * OCCUPANCY_BLOCK, (bx1 - bx0) * OCCUPANCY_BLOCK), dtype=bool)
        padded[:cells.shape[0], :cells.shape[1]] = cells != 0
        counts = padded.reshape(by1 - by0, OCCUPANCY_BLOCK, bx1 - bx0, OCCUPANCY_BLOCK).sum(axis=(1, 3),
                                                                                           dtype=np.int64)
        self._block_solid.reshape(self.blocks_high, self.blocks_wide)[by0:by1, bx0:bx1] = counts
        self._stale_from(by0)  # block rows above the box are unchanged

    @_uninterrupted
    def load_arrays(self, material: np.ndarray, colour: np.ndarray) -> None:
        """Replace the whole terrain with (height, width) arrays of ids and colours."""
        material = np.asarray(material)
        colour = np.asarray(colour)
        if material.shape != self.shape:
            raise ValueError(f"material must have shape {self.shape} (height, width), got {material.shape}")
        if colour.shape != self.shape:
            raise ValueError(f"colour must have shape {self.shape} (height, width), got {colour.shape}")
        self._journal_everything()
        self._material[:] = material.reshape(-1)
        self._colour[:] = np.where(self.material != 0, colour.reshape(-1).astype(np.uint32), 0)
        self.clear_property_overrides()  # every cell was written
        self._loose[:] = 0  # loaded pixels stand as drawn; only deposits settle
        self.loose_per_chunk[:] = 0
        self._loose_total = 0
        self.settle_dirty.clear()
        self._rebuild_counts()

    # ------------------------------------------------- per-cell overrides
    def property_overrides(self) -> dict[str, np.ndarray]:
        """The allocated override arrays by name (empty when the world has none)."""
        return {name: array for name in OVERRIDE_NAMES if (array := getattr(self, name)) is not None}

    @_uninterrupted
    def clear_property_overrides(self) -> None:
        """Drop every per-cell override (all cells use their material's values)."""
        self._journal_everything()
        self.cell_stickiness = self.cell_bounciness = self.cell_strength = None

    def _check_override(self, name: str, values: ArrayLike, shape: tuple[int, ...]) -> np.ndarray:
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

    @_uninterrupted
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
        checked: dict[str, np.ndarray | None] = {}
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
        self._journal_everything()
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

    @_uninterrupted
    def override_cells(self, flat_index: np.ndarray | int, *, stickiness: ArrayLike | None = None,
                       bounciness: ArrayLike | None = None, strength: ArrayLike | None = None) -> int:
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
        self._journal_everything()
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

        See :func:`engine.io.imagemap.read_property_mask` for the encoding.  Raises
        ``ValueError`` naming ``argument`` (terrain unchanged) if the file is not a PNG
        or its size differs; returns the number of solid cells with overrides.
        """
        from pixel_terrain.engine.io.imagemap import read_property_mask
        stickiness, bounciness, strength = read_property_mask(path, self.width, self.height, argument)
        return self.set_property_overrides(stickiness, bounciness, strength)

    def _material_counts(self, band: int = WRITE_CELLS) -> np.ndarray:
        """Cells per material id (bincount in bands: it widens to intp, 8 bytes a cell)."""
        counts = np.zeros(256, dtype=np.int64)
        for start in range(0, len(self.material), band):
            counts += np.bincount(self.material[start:start + band], minlength=256)
        return counts

    def _band_rows(self, cells: int) -> int:
        """Rows of a band of about ``cells`` cells: a multiple of the settle chunk (and so
        of the occupancy block)."""
        return max(SETTLE_CHUNK, cells // self.width // SETTLE_CHUNK * SETTLE_CHUNK)

    def _block_counts(self, band: int = WRITE_CELLS) -> np.ndarray:
        """Solid cells per 8×8 block, a band of rows at a time from a bool (not int64) padded grid."""
        counts = np.zeros((self.blocks_high, self.blocks_wide), dtype=np.int64)
        grid = self.material.reshape(self.height, self.width)
        rows = self._band_rows(band)
        for top in range(0, self.height, rows):
            cells = grid[top:top + rows]
            high = -(-len(cells) // OCCUPANCY_BLOCK)
            padded = np.zeros((high * OCCUPANCY_BLOCK, self.blocks_wide * OCCUPANCY_BLOCK), dtype=bool)
            np.not_equal(cells, 0, out=padded[:len(cells), :self.width])
            first = top // OCCUPANCY_BLOCK
            counts[first:first + high] = padded.reshape(high, OCCUPANCY_BLOCK, self.blocks_wide,
                                                        OCCUPANCY_BLOCK).sum(axis=(1, 3), dtype=np.int64)
        return counts.reshape(-1)

    def _rebuild_counts(self) -> None:
        self._solid_by_material = self._material_counts()
        self._block_solid = self._block_counts()
        self._stale_from(0)
        self.dirty_tiles[:] = True
        self.revision += 1
        self.change_stamp[:] = self.near_change_stamp[:] = self.revision
        self._cell_index.rebuild(self.material)

    def check_consistency(self) -> None:
        """Raise AssertionError if a derived count disagrees with the arrays (for tests)."""
        counts = self._material_counts()
        assert (counts[1:] == self._solid_by_material[1:]).all(), "per-material solid counts drifted"
        assert (self._block_counts() == self._block_solid).all(), "occupancy blocks drifted"
        assert (self.colour[self.material == 0] == 0).all(), "air cells must have colour 0"
        assert not self.loose[self.material == 0].any(), "an air cell is marked loose"
        padded = np.zeros((self.chunks_high * SETTLE_CHUNK, self.chunks_wide * SETTLE_CHUNK), dtype=np.int64)
        padded[:self.height, :self.width] = self.loose.reshape(self.height, self.width)
        assert (padded.reshape(self.chunks_high, SETTLE_CHUNK, self.chunks_wide, SETTLE_CHUNK).sum(
            axis=(1, 3)).reshape(-1) == self.loose_per_chunk).all(), "loose counts per chunk drifted"
        assert self._loose_total == int(np.count_nonzero(self.loose)), "loose total drifted"
        self._cell_index.check(self.material)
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
                 mask_colours: dict[tuple[int, int, int], int | str] | None = None,
                 air_tolerance: int = 0) -> "Terrain":
        """Load terrain from a PNG: non-transparent pixels are solid (the seed's rule).

        Images without alpha use ``air_colour`` (an RGB key, black by default) as air;
        ``air_tolerance`` (0..254) also makes air of pixels whose every channel is
        within it of the key (with alpha: pixels whose alpha is at most it).
        ``mask`` is an optional image of the same size whose colours name materials
        (``mask_colours`` maps RGB to a material; by default each material's first
        palette colour, and black is air); without a mask every solid pixel is
        ``material``.
        """
        from pixel_terrain.engine.io.imagemap import load_terrain_png
        return load_terrain_png(cls, path, materials, mask=mask, material=material,
                                air_colour=air_colour, mask_colours=mask_colours, air_tolerance=air_tolerance)
