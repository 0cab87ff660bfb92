"""Cells of one material, kept by the terrain's write bookkeeping (``Terrain.cells_of``).

A per-step material (acid eating what it touches, say) must find its own cells each
step; a scan of the world costs every cell of it.  A :class:`CellIndex` keeps, for each
material someone asked for and only those, the flat indices of its cells: the first
question scans the world once, and from then on every write the terrain accounts
(:meth:`engine.world.terrain.Terrain.write`, ``record_written``, the fill fast path,
whole-terrain loads and undo) updates it at a cost proportional to the cells written,
on every kernel path alike (it runs beside the numpy and the compiled accounting, not
inside either).  Asking costs the material's cells.

Each watched material has a list of members with holes (-1: a cell that left) and one
shared ``slot`` array gives each indexed cell its place in its material's list (a cell
has one material, so one slot each); a list is compacted when its holes outnumber its
cells, so its length stays within about twice the material's cells.
"""

from __future__ import annotations

import numpy as np

_MIN_HOLES = 4096  # holes a list may hold before compaction is worth its pass


class _Members:
    __slots__ = ("cells", "used", "live")

    def __init__(self, cells: np.ndarray) -> None:
        self.cells = cells
        self.used = len(cells)
        self.live = len(cells)


class CellIndex:
    """The watched materials' cells of one terrain (see the module docstring)."""

    def __init__(self, size: int) -> None:
        self.size = size
        self.slot: np.ndarray | None = None   # allocated when the first material is watched
        self.lists: dict[int, _Members] = {}

    def __bool__(self) -> bool:
        return bool(self.lists)

    def _watch(self, material_id: int, material: np.ndarray) -> _Members:
        if self.slot is None:
            dtype = np.int32 if 2 * self.size + 2 * _MIN_HOLES < (1 << 31) else np.int64
            self.slot = np.full(self.size, -1, dtype=dtype)
        cells = np.flatnonzero(material == material_id).astype(np.int64)
        self.slot[cells] = np.arange(len(cells), dtype=self.slot.dtype)
        members = self.lists[material_id] = _Members(cells)
        return members

    def cells(self, material_id: int, material: np.ndarray) -> np.ndarray:
        """The flat indices of ``material_id``'s cells, ascending (watched from now on)."""
        members = self.lists.get(material_id)
        if members is None:
            members = self._watch(material_id, material)
        self._compact(members, force=members.used > members.live)
        return np.sort(members.cells[:members.used])

    def _compact(self, members: _Members, force: bool = False) -> None:
        holes = members.used - members.live
        if not force and holes <= max(members.live, _MIN_HOLES):
            return
        assert self.slot is not None
        kept = members.cells[:members.used]
        kept = kept[kept >= 0].copy()
        self.slot[kept] = np.arange(len(kept), dtype=self.slot.dtype)
        members.cells, members.used, members.live = kept, len(kept), len(kept)

    def written(self, flat_index: np.ndarray, old_material: np.ndarray | int, material: np.ndarray) -> None:
        """Cells ``flat_index`` (unique) changed from ``old_material`` (one per cell, or
        one for all) to what ``material`` now holds."""
        if not self.lists:
            return
        assert self.slot is not None
        new = material[flat_index]
        old = np.asarray(old_material, dtype=np.uint8)
        # Every cell leaves its old list before any enters a new one: the slot array is
        # shared, so a cell moving between two watched materials must be taken out of the
        # first list before its slot names a place in the second.
        for material_id, members in self.lists.items():
            is_new, was = new == material_id, old == material_id
            leaving = flat_index[was & ~is_new] if old.ndim else (flat_index[~is_new] if was else flat_index[:0])
            if len(leaving):
                places = self.slot[leaving]
                places = places[places >= 0]
                members.cells[places] = -1
                self.slot[leaving] = -1
                members.live -= len(places)
        for material_id, members in self.lists.items():
            is_new, was = new == material_id, old == material_id
            entering = flat_index[is_new & ~was] if old.ndim else (flat_index[is_new] if not was else flat_index[:0])
            if len(entering):
                end = members.used + len(entering)
                if end > len(members.cells):
                    grown = np.full(max(end, 2 * len(members.cells), 64), -1, dtype=np.int64)
                    grown[:members.used] = members.cells[:members.used]
                    members.cells = grown
                members.cells[members.used:end] = entering
                self.slot[entering] = np.arange(members.used, end, dtype=self.slot.dtype)
                members.used, members.live = end, members.live + len(entering)
            self._compact(members)

    def rebuild(self, material: np.ndarray) -> None:
        """After a whole-terrain change: scan again for every watched material."""
        if not self.lists:
            return
        assert self.slot is not None
        self.slot[:] = -1
        for material_id in list(self.lists):
            self._watch(material_id, material)

    def check(self, material: np.ndarray) -> None:
        """AssertionError if a watched list disagrees with a scan (for tests)."""
        for material_id, members in self.lists.items():
            kept = members.cells[:members.used]
            kept = np.sort(kept[kept >= 0])
            assert len(kept) == members.live, f"cell index of material {material_id}: live count drifted"
            assert np.array_equal(kept, np.flatnonzero(material == material_id)), \
                f"cell index of material {material_id} drifted"
