"""The kernel path, chosen once: :class:`Kernels` and the three paths it can be.

Every rule is written once, as a scalar twin (the ``*_scalar`` functions); a Sandbox
runs them on one of three paths, all bit-identical:

* ``"scalar"`` -- the twins as plain Python, with no broad phase (the reference: every
  ray walked, every pixel's cell read);
* ``"compiled"`` -- the same twins compiled with numba (``engine.kernels.compiled``),
  with the broad phase the numpy path uses (the occupancy table, the first solid row,
  the per-block solid counts), compiled pixel compaction, terrain accounting and splat;
* ``"vector"`` -- the numpy fallbacks, held to the twins by tests.

:func:`kernels_for` resolves the Sandbox option (``"auto"``: compiled when numba
imports, else vector) to one :class:`Kernels` object, ``sandbox.kernels``; the systems
call its per-phase operations (``integrate``, ``raycast``, ``respond``, ``unbury``,
``carve``, ``settle``, ``collapse``; ``compact``, ``account``, ``splat``) and its broad-phase inputs
without ever asking which path it is.  ``kernels.name`` is the path's name, the string
a save records.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from pixel_terrain.engine.kernels.carve import Debris, carve, carve_scalar
from pixel_terrain.engine.kernels.columns import FlightColumns, MotionColumns, RayColumns
from pixel_terrain.engine.kernels.compiled import available, compiled, compiled_for
from pixel_terrain.engine.kernels.deposit import NO_CELLS
from pixel_terrain.engine.kernels.raycast import (NO_BROAD_PHASE, RayHits, empty_hits, fill_hits, first_hits,
                                                  hit_columns, raycast_pixels_scalar, unfilled_hits)
from pixel_terrain.engine.kernels.settle import (SettledStep, settle_moves, settle_moves_scalar, settle_pass_by_pass,
                                                settle_step, settle_step_vector)
from pixel_terrain.engine.kernels.support import SUPPORT_REACH, collapse_cells, collapse_cells_scalar
from pixel_terrain.engine.physics import (integrate_scalar, respond_twin, respond_vector, unbury_twin,
                                          unbury_vector)
from pixel_terrain.engine.world.pixels import compact_scalar, splat_scalar
from pixel_terrain.engine.world.terrain import Terrain, account_written_scalar, summed_area_rows_scalar

if TYPE_CHECKING:
    from pixel_terrain.engine.sandbox import Sandbox
    from pixel_terrain.engine.world.materials import MaterialTable
    from pixel_terrain.engine.world.pixels import PixelStore

KERNELS = ("auto", "compiled", "vector", "scalar")

Twin = Callable[..., Any]


def resolve_kernels(kernels: object) -> str:
    """The kernel path a Sandbox runs for ``kernels``: ``"auto"`` is ``"compiled"`` when
    numba is importable, else ``"vector"``; ``"compiled"`` without numba raises."""
    if kernels not in KERNELS:
        raise ValueError(f"kernels must be one of {KERNELS}, got {kernels!r}")
    if kernels == "auto":
        return "compiled" if available() else "vector"
    if kernels == "compiled" and not available():
        raise ValueError("kernels='compiled' needs numba (install the 'fast' extra); "
                         "use kernels='auto' to fall back to 'vector' without it")
    return str(kernels)


def loadable_kernels(saved: object) -> object:
    """The ``kernels`` option a save made with ``saved`` loads with: the paths agree bit for
    bit, so a save made with numba loads without it (``"compiled"`` becomes ``"auto"``)."""
    return "auto" if saved == "compiled" else saved


def kernels_for(kernels: object) -> Kernels:
    """The :class:`Kernels` of the Sandbox option ``kernels`` (see :func:`resolve_kernels`)."""
    return _PATHS[resolve_kernels(kernels)]()


class Kernels:
    """One kernel path: the operations each phase runs, picked once per Sandbox.

    Subclasses are the three paths; the systems only call these methods.
    """

    name: ClassVar[str]
    #: Whether :meth:`settle_step` runs a step's passes one :meth:`settle` call and one
    #: terrain write at a time (``engine.kernels.settle.settle_pass_by_pass``) rather than
    #: the path's own way: the same result, kept for benchmarks that compare the two.
    per_pass_settle = False
    fuses: bool = False
    """Whether a step runs the core motion systems fused when the schedule lets it
    (``engine.fusion``): the same state either way; settable per Sandbox (``sb.kernels.fuses``)."""

    @property
    def compact(self) -> Callable[..., int] | None:
        """How :meth:`PixelStore.keep` compacts: one compiled pass, or ``None`` (numpy, a column at a time)."""
        return None

    @property
    def splat(self) -> Callable[..., int] | None:
        """The renderer's one-pass pixel splat (:func:`engine.world.pixels.splat_scalar`
        compiled), or ``None``: the renderer draws with numpy."""
        return None

    @property
    def upload_tiles(self) -> Callable[..., int] | None:
        """The renderer's dirty-tile upload (:func:`engine.kernels.tiles.upload_tiles_scalar`
        compiled), or ``None``: the renderer uploads with numpy."""
        return None

    def __repr__(self) -> str:
        return f"<Kernels {self.name!r}>"

    # ------------------------------------------------------------ broad phase
    def occupancy_table(self, terrain: Terrain) -> np.ndarray:
        """The occupancy table the twin raycast skips empty boxes with (empty: no broad phase)."""
        return NO_BROAD_PHASE

    def first_solid_row(self, terrain: Terrain) -> int:
        """A row no solid lies above, for the twins to skip what is above it (0: no broad phase)."""
        return 0

    def block_solid_counts(self, terrain: Terrain) -> np.ndarray:
        """The per-block solid counts the twin unbury skips all-air blocks with (empty: none)."""
        return NO_CELLS

    # ----------------------------------------------------------------- phases
    def run(self, twin: Twin, rows: int = 0) -> Twin:
        """The function that runs the scalar twin ``twin`` on this path (over ``rows`` rows:
        the compiled path runs a parallel twin on every core over enough of them)."""
        raise NotImplementedError(f"the {self.name!r} path runs no twins")

    def account(self, terrain: Terrain) -> None:
        """Give ``terrain`` this path's write accounting (default: its numpy one)."""

    def integrate(self, pixels: PixelStore, gravity: float, dt: float, exact: bool, fall: float) -> None:
        """Move every pixel one step (``engine.physics.integrate_scalar``'s rule)."""
        raise NotImplementedError

    def raycast(self, terrain: Terrain, pixels: PixelStore, corner_safe: bool) -> RayHits:
        """Every pixel's ray from its previous cell to its current cell."""
        raise NotImplementedError

    def respond(self, sb: Sandbox, contacts: RayHits) -> np.ndarray:
        """Stick or bounce every hit (``engine.physics.respond_scalar``'s rule); returns
        the terrain cells deposits wrote."""
        raise NotImplementedError

    def unbury(self, sb: Sandbox, first: int, fresh: np.ndarray | None) -> None:
        """Free every pixel from ``first`` on that sits inside solid (``engine.physics.unbury``)."""
        raise NotImplementedError

    def carve(self, terrain: Terrain, strength_column: np.ndarray, x: float, y: float, radius: float,
              resolution: int, rng: np.random.Generator, debris_speed: float, upward: bool,
              hardness: bool = True, gravity: float = 0.0) -> Debris:
        """Carve one blast (``engine.kernels.carve``); returns its debris."""
        raise NotImplementedError

    def settle(self, terrain: Terrain, materials: MaterialTable, chunks: np.ndarray,
               pass_number: int) -> tuple[np.ndarray, np.ndarray]:
        """The moves ``(sources, targets)`` of settle pass ``pass_number`` over ``chunks``
        (``engine.kernels.settle``)."""
        raise NotImplementedError

    def settle_step(self, terrain: Terrain, materials: MaterialTable, first_pass: int,
                    pass_count: int) -> SettledStep:
        """A step's settle passes ``first_pass ..`` (at most ``pass_count``), written into
        ``terrain``: on the numpy path with the candidates kept from pass to pass
        (``settle_step_vector``), on the others in one twin call (``settle_step_scalar``);
        with :attr:`per_pass_settle`, one :meth:`settle` call and one terrain write a pass."""
        return settle_pass_by_pass(terrain, materials, first_pass, pass_count, self.settle)

    def collapse(self, terrain: Terrain, materials: MaterialTable,
                 box: tuple[int, int, int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(cells, piece, pieces)`` of every piece that gives way after a blast over the
        cell box ``box`` = ``(x0, y0, x1, y1)`` (``engine.kernels.support.collapse_cells_scalar``)."""
        return self.run(collapse_cells_scalar)(terrain.material, terrain.width, terrain.height,
                                               materials.bearing_column, _strength_overrides(terrain), *box,
                                               SUPPORT_REACH)


class VectorKernels(Kernels):
    """The numpy path: every phase over all pixels at once."""

    name = "vector"

    def integrate(self, pixels: PixelStore, gravity: float, dt: float, exact: bool, fall: float) -> None:
        # Every column written here is rewritten whole, from the old values into
        # fresh buffers: a step's undo snapshot (engine.ecs.transaction) then costs no copy.
        x, y, vx, vy = pixels.x, pixels.y, pixels.vx, pixels.vy
        np.copyto(pixels.fresh_column("prev_x"), x)
        np.copyto(pixels.fresh_column("prev_y"), y)
        integrate_into(x, y, vx, vy, gravity, dt, exact, fall,
                       pixels.fresh_column("x"), pixels.fresh_column("y"), pixels.fresh_column("vy"))

    def raycast(self, terrain: Terrain, pixels: PixelStore, corner_safe: bool) -> RayHits:
        # A ray whose lower end lies above every solid cell hits nothing: those rays (in
        # a rain, most of them) are told apart on the float positions, before any cell.
        low = (np.maximum(pixels.prev_y, pixels.y) >= terrain.first_solid_row()).nonzero()[0]
        contacts = empty_hits(len(pixels))
        if len(low):
            every = len(low) == len(pixels)
            start_x, start_y, last_x, last_y = (np.floor(column if every else column[low]).astype(np.int64)
                                                for column in (pixels.prev_x, pixels.prev_y, pixels.x, pixels.y))
            found = first_hits(terrain.material, terrain.width, terrain.height, start_x, start_y, last_x, last_y,
                               occupancy=terrain, corner_safe=corner_safe)
            if found is not None:
                fill_hits(contacts, found, None if every else low)
        return contacts

    def respond(self, sb: Sandbox, contacts: RayHits) -> np.ndarray:
        return respond_vector(sb, contacts)

    def unbury(self, sb: Sandbox, first: int, fresh: np.ndarray | None) -> None:
        unbury_vector(sb, first, fresh)

    def carve(self, terrain: Terrain, strength_column: np.ndarray, x: float, y: float, radius: float,
              resolution: int, rng: np.random.Generator, debris_speed: float, upward: bool,
              hardness: bool = True, gravity: float = 0.0) -> Debris:
        return carve(terrain, strength_column, x, y, radius, resolution, rng, debris_speed, upward=upward,
                     hardness=hardness, gravity=gravity)

    def settle(self, terrain: Terrain, materials: MaterialTable, chunks: np.ndarray,
               pass_number: int) -> tuple[np.ndarray, np.ndarray]:
        return settle_moves(terrain.material, terrain.loose, terrain.width, terrain.height, chunks,
                            terrain.chunks_wide, materials.repose_drop_column,
                            materials.repose_reach_column, pass_number)

    def settle_step(self, terrain: Terrain, materials: MaterialTable, first_pass: int,
                    pass_count: int) -> SettledStep:
        if self.per_pass_settle:
            return super().settle_step(terrain, materials, first_pass, pass_count)
        return settle_step_vector(terrain, materials, first_pass, pass_count)

    def collapse(self, terrain: Terrain, materials: MaterialTable,
                 box: tuple[int, int, int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return collapse_cells(terrain.material, terrain.width, terrain.height, materials.bearing_column,
                              _strength_overrides(terrain), *box, SUPPORT_REACH)


class ScalarKernels(Kernels):
    """The reference path: the scalar twins as plain Python, no broad phase."""

    name = "scalar"

    def run(self, twin: Twin, rows: int = 0) -> Twin:
        return twin

    #: Whether the per-phase operations pass the twins over parked pixels' rows only when
    #: they must (see :meth:`integrate`, :meth:`raycast`, :meth:`respond`): on the
    #: reference path a thousand waiting pixels would otherwise cost a thousand Python
    #: iterations of each phase a step, all to leave them where they are.
    passes_parked: ClassVar[bool] = True

    def integrate(self, pixels: PixelStore, gravity: float, dt: float, exact: bool, fall: float) -> None:
        # The reference runs in place.
        now = FlightColumns(x=pixels.column("x"), y=pixels.column("y"), vx=pixels.column("vx"),
                            vy=pixels.column("vy"))
        out = MotionColumns(x=now.x, y=now.y, prev_x=pixels.fresh_column("prev_x"),
                            prev_y=pixels.fresh_column("prev_y"), vx=now.vx, vy=now.vy)
        parked = pixels.parked != 0 if self.passes_parked else None
        if parked is None or not parked.any():
            self.run(integrate_scalar)(now, out, gravity, dt, exact, fall)
            return
        # The parked rows (at rest inside solid) move by numpy's integrator, the same
        # arithmetic as the twin's (held bit for bit by the kernel agreement tests); the twin runs over the others.
        awake = np.flatnonzero(~parked)
        moving = FlightColumns(x=now.x[awake], y=now.y[awake], vx=now.vx[awake], vy=now.vy[awake])
        moved = MotionColumns(x=moving.x, y=moving.y, prev_x=np.empty(len(awake)), prev_y=np.empty(len(awake)),
                              vx=moving.vx, vy=moving.vy)
        self.run(integrate_scalar)(moving, moved, gravity, dt, exact, fall)
        rows = np.flatnonzero(parked)
        x, y, vx, vy = now.x[rows], now.y[rows], now.vx[rows], now.vy[rows]
        out.prev_x[rows] = x
        out.prev_y[rows] = y
        new_x, new_y, new_vy = np.empty(len(rows)), np.empty(len(rows)), np.empty(len(rows))
        integrate_into(x, y, vx, vy, gravity, dt, exact, fall, new_x, new_y, new_vy)
        out.x[rows], out.y[rows], out.vy[rows] = new_x, new_y, new_vy
        for column, values in zip(out, moved):
            column[awake] = values

    def raycast(self, terrain: Terrain, pixels: PixelStore, corner_safe: bool) -> RayHits:
        hits = unfilled_hits(len(pixels))
        rays = RayColumns(from_x=pixels.column("prev_x"), from_y=pixels.column("prev_y"),
                          to_x=pixels.column("x"), to_y=pixels.column("y"))
        inside = _parked_inside(terrain, pixels) if self.passes_parked else None
        if inside is None:
            self.run(raycast_pixels_scalar, len(pixels))(terrain.material, terrain.width, terrain.height, rays,
                                                         corner_safe, self.occupancy_table(terrain),
                                                         self.first_solid_row(terrain), hit_columns(hits))
            return hits
        # A ray that starts in a solid cell hits it at step 0, its cell before being
        # that cell too (raycast_first_hit_scalar): the twin walks only the others.
        rows, cell_x, cell_y = inside
        walked = np.ones(len(pixels), dtype=bool)
        walked[rows] = False
        others = np.flatnonzero(walked)
        part = unfilled_hits(len(others))
        self.run(raycast_pixels_scalar, len(others))(
            terrain.material, terrain.width, terrain.height,
            RayColumns(from_x=rays.from_x[others], from_y=rays.from_y[others], to_x=rays.to_x[others],
                       to_y=rays.to_y[others]),
            corner_safe, self.occupancy_table(terrain), self.first_solid_row(terrain), hit_columns(part))
        for column, values in zip(hit_columns(hits), hit_columns(part)):
            column[others] = values
        hits.hit[rows] = True
        hits.step[rows] = 0
        hits.hit_x[rows] = hits.prev_x[rows] = cell_x
        hits.hit_y[rows] = hits.prev_y[rows] = cell_y
        return hits

    def respond(self, sb: Sandbox, contacts: RayHits) -> np.ndarray:
        return respond_twin(sb, contacts, self.passes_parked)

    def unbury(self, sb: Sandbox, first: int, fresh: np.ndarray | None) -> None:
        unbury_twin(sb, first, fresh)

    def carve(self, terrain: Terrain, strength_column: np.ndarray, x: float, y: float, radius: float,
              resolution: int, rng: np.random.Generator, debris_speed: float, upward: bool,
              hardness: bool = True, gravity: float = 0.0) -> Debris:
        return carve_scalar(terrain, strength_column, x, y, radius, resolution, rng, debris_speed,
                            upward=upward, hardness=hardness, gravity=gravity, kernel_of=self.run)

    def settle(self, terrain: Terrain, materials: MaterialTable, chunks: np.ndarray,
               pass_number: int) -> tuple[np.ndarray, np.ndarray]:
        if terrain.settle_scratch is None:
            terrain.settle_scratch = np.zeros(terrain.width * terrain.height, dtype=np.uint8)
        return self.run(settle_moves_scalar)(terrain.material, terrain.loose, terrain.width, terrain.height,
                                             chunks, terrain.chunks_wide, materials.repose_drop_column,
                                             materials.repose_reach_column, pass_number, terrain.settle_scratch)

    def settle_step(self, terrain: Terrain, materials: MaterialTable, first_pass: int,
                    pass_count: int) -> SettledStep:
        if self.per_pass_settle:
            return super().settle_step(terrain, materials, first_pass, pass_count)
        return settle_step(terrain, materials, first_pass, pass_count, run=self.run)


class CompiledKernels(ScalarKernels):
    """The scalar twins compiled with numba, with the numpy path's broad phase."""

    name = "compiled"
    fuses = True
    passes_parked = False  # compiled, a parked pixel's pass costs less than picking the rows out

    @property
    def compact(self) -> Callable[..., int]:
        return compiled(compact_scalar)

    @property
    def splat(self) -> Callable[..., int]:
        return compiled(splat_scalar)

    @property
    def upload_tiles(self) -> Callable[..., int]:
        from pixel_terrain.engine.kernels.tiles import upload_tiles_scalar
        return compiled(upload_tiles_scalar)

    def run(self, twin: Twin, rows: int = 0) -> Twin:
        # Over enough rows, a parallel twin's build that runs on every core.
        return compiled_for(twin, rows)

    def occupancy_table(self, terrain: Terrain) -> np.ndarray:
        return terrain.occupancy_table()

    def first_solid_row(self, terrain: Terrain) -> int:
        return terrain.first_solid_row()

    def block_solid_counts(self, terrain: Terrain) -> np.ndarray:
        return terrain.block_solid_counts()

    def account(self, terrain: Terrain) -> None:
        terrain.accounting = compiled(account_written_scalar)
        terrain.summed_area_rows = compiled(summed_area_rows_scalar)

    def integrate(self, pixels: PixelStore, gravity: float, dt: float, exact: bool, fall: float) -> None:
        # Read the columns as they are, write every row into fresh buffers (as the vector
        # path does): no copy-on-write copies.
        now = FlightColumns(x=pixels.x, y=pixels.y, vx=pixels.vx, vy=pixels.vy)  # before fresh_column swaps them
        out = MotionColumns(x=pixels.fresh_column("x"), y=pixels.fresh_column("y"),
                            prev_x=pixels.fresh_column("prev_x"), prev_y=pixels.fresh_column("prev_y"),
                            vx=pixels.fresh_column("vx"), vy=pixels.fresh_column("vy"))
        self.run(integrate_scalar, len(pixels))(now, out, gravity, dt, exact, fall)


_NO_OVERRIDES = np.zeros(0, dtype=np.float32)


def integrate_into(x: np.ndarray, y: np.ndarray, vx: np.ndarray, vy: np.ndarray, gravity: float, dt: float,
                   exact: bool, fall: float, out_x: np.ndarray, out_y: np.ndarray, out_vy: np.ndarray) -> None:
    """The numpy integrator: ``integrate_scalar``'s arithmetic, in the same order (held
    to it bit for bit by the kernel agreement tests), over whole columns into ``out_*``
    (which must not be the inputs; ``vx`` is unchanged)."""
    if exact:
        np.add(x, vx * dt, out=out_x)
        np.add(y, vy * dt + fall, out=out_y)
        np.add(vy, gravity * dt, out=out_vy)
        return
    new_vy = np.add(vy, gravity * dt, out=out_vy)
    np.add(x, vx * dt, out=out_x)
    np.add(y, new_vy * dt, out=out_y)


def _parked_inside(terrain: Terrain, pixels: PixelStore) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The parked pixels whose ray starts in a solid cell of the world, with that cell
    (``rows, cell_x, cell_y``), or None when there are none."""
    rows = np.flatnonzero(pixels.parked)
    if len(rows) == 0:
        return None
    from_x, from_y = pixels.prev_x[rows], pixels.prev_y[rows]
    in_world = (from_x >= 0) & (from_x < terrain.width) & (from_y >= 0) & (from_y < terrain.height)
    rows, from_x, from_y = rows[in_world], from_x[in_world], from_y[in_world]
    cell_x, cell_y = np.floor(from_x).astype(np.int64), np.floor(from_y).astype(np.int64)
    solid = terrain.material[cell_x + cell_y * terrain.width] != 0
    if not solid.any():
        return None
    return rows[solid], cell_x[solid], cell_y[solid]


def _strength_overrides(terrain: Terrain) -> np.ndarray:
    """The terrain's per-cell strength overrides for the twins (empty when it has none)."""
    return _NO_OVERRIDES if terrain.cell_strength is None else terrain.cell_strength


_PATHS: dict[str, type[Kernels]] = {"vector": VectorKernels, "scalar": ScalarKernels,
                                    "compiled": CompiledKernels}
