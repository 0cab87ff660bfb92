"""The core physics systems: integrate, raycast collision, stick or bounce, explosions.

Each system is a plain function over the Sandbox with its phase and access declared
beside it.  Each runs its phase through ``sandbox.kernels`` (``engine.kernels.paths``,
the kernel path chosen once): numpy over all pixels at once (``"vector"``), or the
scalar twins one pixel at a time (``"scalar"``, the reference; ``"compiled"``, the
same code under numba).  All consume the random generator identically and give
bit-identical states.

Rules this module owns (see also ``engine.kernels.deposit`` and ``engine.kernels.carve``):

* integration is exact for constant gravity (``integrator="exact"``, the default):
  ``p += v*dt + g*dt²/2`` then ``v += g*dt``; ``"euler"`` is the seed's semi-implicit
  Euler, ``v += g*dt`` then ``p += v*dt``;
* the ray runs from the cell of the previous position to the cell of the new one;
* a hit's *contact point* is the centre of the last empty cell clamped into the span
  of the step's move, and its *contact speed* the speed there by energy,
  ``sqrt(max(0, |v|² − 2·g·(y_end − y_contact)))``;
* a hit whose contact speed is below its stickiness threshold deposits its mass at
  the last empty cell; a faster one bounces, by ``sb.contact``:
  ``"impact"`` (the default, with the exact integrator): the step's parabola, run
  back from the step's end, met solid ``σ`` before the end, at the face the hit cell
  shares with the last empty cell (on a diagonal step: the second face it crossed, or
  the first if the side cell beyond it is solid); there its velocity is reflected
  about the surface normal at the hit cell and scaled by its bounciness, and it flies
  the remaining ``σ`` on its new parabola.
  When the parabola did not enter the cell within the step, or the walk from the
  last empty cell to where that rest ends meets solid, the cell rule decides; a rest
  that ends outside the world has escaped.  ``"cell"`` (the seed's timing, and every
  Euler step): it is put at the contact point, its velocity reflected about the
  normal, rescaled to the contact speed and scaled by its bounciness, the rest of the
  step dropped.  A degenerate normal is replaced by the reverse of the velocity.  So
  a bounce never adds energy at any ``dt`` (the impact rule keeps it exactly, to
  rounding);
* the threshold and the bounciness of a hit are, first found wins: the hit cell's
  per-cell override (``Terrain.cell_stickiness`` / ``cell_bounciness``), the hit
  cell's material's ``surface_stickiness`` / ``surface_bounciness``, the moving
  pixel's material's ``stickiness`` / ``bounciness`` (NaN / None = not set);
* a pixel whose ray starts inside solid (a waiting pixel, or terrain appeared under
  it) moves to the nearest air cell reachable from its cell through air and loose
  cells, else waits at rest;
* *parking*: a waiting pixel (one whose search found no cell) is parked, and searches
  again only once terrain within the search's reach of its cell (``UNBURY_REACH``
  cells, rounded out to whole settle chunks: ``Terrain.near_change_stamp``) has been
  written since it parked; until then it waits at rest without searching.  A search
  reads nothing beyond that reach, so on unchanged terrain it would fail again:
  parking changes no result, only the cost (a search with ``fresh=None``, which may
  cross walls, still searches parked pixels too); a parked pixel no write woke does
  nothing in a step, so the scalar path runs its twins over the other rows only
  (``ScalarKernels.passes_parked``; the same state);
* a pixel that ends a step left of, right of or below the world, or more than one
  world height above it, has escaped;
* at the end of the respond phase no moving pixel is inside solid: any that a
  deposit buried is moved to the nearest free cell;
* with ``settle=True`` (the default) deposited sand and dirt flow: a loose cell over
  a shaft of air becomes a moving pixel and falls under gravity, and heaps topple to
  their angle of repose at ``settle_rate`` passes per simulated second (a cell moves
  at most one row down a pass: that many px/s), over the dirty chunks (rules in
  ``engine.kernels.settle``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, overload

import numpy as np

from pixel_terrain.engine.kernels.columns import (ContactRule, DepositWindow, FlightColumns, HitColumns,
                                                  MotionColumns, ParkingGrid, PixelColumns, SurfaceRules,
                                                  TerrainGrid)
from pixel_terrain.engine.kernels.compiled import leaf, parallel_twin, prange, twin
from pixel_terrain.engine.kernels.deposit import (_WINDOW_INDEX, NO_CELLS, UNBURY_RADII, WINDOW_OFFSETS, deposit,
                                                  deposit_cells, may_deposit_into, nearest_free, nearest_free_cell)
from pixel_terrain.engine.kernels.normals import normal_scalar, normals
from pixel_terrain.engine.ecs.events import EXPLOSION
from pixel_terrain.engine.kernels.raycast import RayHits, hit_columns, raycast_first_hit, raycast_first_hit_scalar
from pixel_terrain.engine.ecs.schedule import DETONATION, EXPLOSION_REACTIONS, MOVEMENT, Phase, system
from pixel_terrain.engine.kernels.settle import FALL_DEPTH, settle_passes  # noqa: F401  (FALL_DEPTH: its old home)
from pixel_terrain.engine.kernels.support import drop_unsupported
from pixel_terrain.engine.world.terrain import BLOCK_SHIFT, SETTLE_CHUNK, WAKE_REACH, Terrain
from pixel_terrain.engine.world.edits import check_blast_memory

if TYPE_CHECKING:
    from pixel_terrain.engine.sandbox import Sandbox


# A pixel whose ray starts inside solid has no known way out but through air.
NO_FRESH = np.zeros(0, dtype=np.int64)


_NO_OVERRIDES = np.zeros(0, dtype=np.float32)


def _overrides(array: np.ndarray | None) -> np.ndarray:
    """A per-cell override array for the twins: empty when the world has none."""
    return _NO_OVERRIDES if array is None else array


def terrain_grid(terrain: Terrain) -> TerrainGrid:
    """The terrain's cell arrays as the twins take them (writable: they record what they write)."""
    cells = terrain.kernel_arrays()
    return TerrainGrid(material=cells.material, colour=cells.colour, loose=cells.loose,
                       width=terrain.width, height=terrain.height)


# ------------------------------------------------------------------- parking
# How far from its cell a search for a free cell reads the terrain (its last tier's
# square): a change beyond it cannot change what the search finds.
UNBURY_REACH = max(UNBURY_RADII)
assert UNBURY_REACH <= WAKE_REACH  # the terrain's near stamps cover every cell a search reads


def parking_grid(terrain: Terrain) -> ParkingGrid:
    """The terrain's near-change stamps as the twins take them (see "parking" above)."""
    return ParkingGrid(near_stamp=terrain.near_change_stamp, chunks_wide=terrain.chunks_wide,
                       chunk=SETTLE_CHUNK, revision=terrain.revision)


@leaf
def woken_scalar(parking: ParkingGrid, cell_x: int, cell_y: int, parked_at: int) -> bool:
    """Whether a pixel parked at ``parked_at`` (a revision plus one) at cell ``(cell_x,
    cell_y)`` is woken: terrain within ``WAKE_REACH`` of its chunk was written since."""
    return bool(parking.near_stamp[(cell_y // parking.chunk) * parking.chunks_wide + cell_x // parking.chunk]
                >= parked_at)


def woken(terrain: Terrain, cell_x: np.ndarray, cell_y: np.ndarray, parked_at: np.ndarray) -> np.ndarray:
    """Vectorised :func:`woken_scalar`: per pixel, whether terrain near it changed since it parked."""
    chunks = (cell_y // SETTLE_CHUNK) * terrain.chunks_wide + cell_x // SETTLE_CHUNK
    return terrain.near_change_stamp[chunks] >= parked_at


# ------------------------------------------------------------------ integrate
@parallel_twin
def integrate_scalar(now: FlightColumns, out: MotionColumns, gravity: float, dt: float,
                     exact: bool, fall: float) -> None:
    """One step under gravity, one pixel at a time: exact for constant gravity
    (``fall = g*dt²/2``) or the seed's semi-implicit Euler (see :func:`integrate`).

    Reads ``now`` and writes the moved pixel to ``out.x, .y, .vx, .vy`` and the old
    position to ``out.prev_x, .prev_y``; an ``out`` array may be its ``now`` array (in
    place), or a fresh buffer (out of place: a step's undo snapshot then needs no copy)."""
    for i in prange(len(now.x)):  # each pixel alone: any thread count gives the same columns
        _integrate_pixel(now, out, gravity, dt, exact, fall, i)


@leaf
def _integrate_pixel(now: FlightColumns, out: MotionColumns, gravity: float, dt: float,
                     exact: bool, fall: float, i: int) -> None:
    """Pixel ``i`` of :func:`integrate_scalar`: reads entry ``i`` of ``now``, writes entry ``i`` of ``out``.

    (A helper rather than the loop body: numba's parallel loop lost the writes to
    output arrays unpacked from the column tuples before the loop.)"""
    px = now.x[i]
    py = now.y[i]
    pvx = now.vx[i]
    pvy = now.vy[i]
    out.prev_x[i] = px
    out.prev_y[i] = py
    out.vx[i] = pvx
    if exact:
        out.x[i] = px + pvx * dt
        out.y[i] = py + (pvy * dt + fall)
        out.vy[i] = pvy + gravity * dt
    else:
        pvy = pvy + gravity * dt
        out.vy[i] = pvy
        out.x[i] = px + pvx * dt
        out.y[i] = py + pvy * dt


@system(phase=Phase.INTEGRATE, reads=("clock", "gravity"), writes=("pixels",), in_sets=(MOVEMENT,))
def integrate(sb: Sandbox) -> None:
    """Move every moving pixel one step under gravity (``sb.integrator``).

    ``"exact"`` is the closed form for constant gravity, ``p += v*dt + g*dt²/2`` then
    ``v += g*dt``: a pixel follows its parabola with no error at any ``dt``.  ``"euler"``
    is the seed's semi-implicit Euler, ``v += g*dt`` then ``p += v*dt``.
    """
    pixels = sb.pixels
    if len(pixels) == 0:
        return
    dt, gravity = sb.dt, sb.gravity
    exact = sb.integrator == "exact"
    fall = 0.5 * gravity * dt * dt  # one Python float, the same in both twins
    sb.kernels.integrate(pixels, gravity, dt, exact, fall)


# -------------------------------------------------------------------- collide
@system(phase=Phase.COLLIDE, reads=("pixels", "terrain"), writes=("contacts",))
def raycast_collide(sb: Sandbox) -> None:
    """Raycast of every pixel from its previous cell to its current cell (``sb.traversal``)."""
    pixels, terrain = sb.pixels, sb.terrain
    if len(pixels) == 0:
        sb.contacts = None
        return
    sb.contacts = sb.kernels.raycast(terrain, pixels, sb.traversal == "corner-safe")


# -------------------------------------------------------------------- respond
@overload
def escaped(sb: Sandbox, x: np.ndarray, y: np.ndarray) -> np.ndarray: ...
@overload
def escaped(sb: Sandbox, x: float, y: float) -> bool: ...
def escaped(sb: Sandbox, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray | bool:
    """The escape rule for anything that flies (pixels, bullets): left of, right of or
    below the world, or more than one world height above it.  Arrays or scalars."""
    width, height = sb.terrain.width, sb.terrain.height
    return (x < 0) | (x >= width) | (y >= height) | (y < -height)


@system(phase=Phase.RESPOND, reads=("contacts", "materials"),
        writes=("pixels", "terrain", "ledger"))
def stick_or_bounce(sb: Sandbox) -> None:
    """Stick slow hits into the terrain, bounce fast ones, drop escapees, unbury the rest."""
    pixels, contacts = sb.pixels, sb.contacts
    if len(pixels) == 0 or contacts is None:
        return
    fresh = sb.kernels.respond(sb, contacts)
    sb.contacts = None
    if len(fresh):
        # Only a deposit can have buried a pixel: every ray that ended in the air
        # ended in an air cell, and bounces land on the air cell before the hit.
        # The deposited cells were air: a buried pixel may pass back through them.
        unbury(sb, fresh=np.sort(fresh))


def respond_vector(sb: Sandbox, contacts: RayHits) -> np.ndarray:
    """The numpy body of the respond phase; returns the terrain cells deposits wrote."""
    written: list[np.ndarray] = []
    _respond_vector(sb, contacts, written)
    return np.concatenate(written) if written else NO_CELLS


def _respond_vector(sb: Sandbox, contacts: RayHits, written: list[np.ndarray]) -> None:
    pixels, terrain = sb.pixels, sb.terrain
    hit_rows = np.flatnonzero(contacts.hit)
    # Escapes: only a ray that hit nothing can have left the world (a hit's pixel is
    # put back at or before its hit).  Read-only views: nothing is written yet.
    left_world = escaped(sb, pixels.x, pixels.y)
    if len(hit_rows):
        left_world[hit_rows] = False
    gone: np.ndarray | None = left_world if left_world.any() else None
    if gone is not None:
        sb.ledger.escaped += int(pixels.mass[gone].sum())
    at_start = contacts.step[hit_rows] == 0
    inside = hit_rows[at_start] if at_start.any() else NO_FRESH
    if pixels.parked.any():
        # Every pixel whose ray did not start inside solid is out of waiting.
        out = np.ones(len(pixels), dtype=bool)
        out[inside] = False
        pixels.column("parked")[out] = 0
    if len(hit_rows) == 0:
        if gone is not None:
            pixels.keep(~gone)
        return
    hits = hit_rows[~at_start] if len(inside) else hit_rows
    stickers = NO_FRESH
    if len(hits):
        stickers, flown_out = _stick_or_bounce_hits(sb, contacts, hits)
        if len(flown_out):  # the rest of a bounce's step flew it out of the world
            sb.ledger.escaped += int(pixels.mass[flown_out].sum())
            if gone is None:
                gone = np.zeros(len(pixels), dtype=bool)
            gone[flown_out] = True
    if len(inside):
        inside = inside[_searching(sb, inside, contacts.hit_x[inside], contacts.hit_y[inside])]
    if len(inside):
        found, cell_x, cell_y = nearest_free(terrain, contacts.hit_x[inside], contacts.hit_y[inside], NO_FRESH)
        _park(sb, inside, found)
        _move_to_cells(sb, inside, found, cell_x, cell_y)
    if len(stickers):
        left = deposit(terrain, contacts.prev_x[stickers], contacts.prev_y[stickers],
                       pixels.mass[stickers], pixels.material[stickers], pixels.colour[stickers], written)
        placed = left == 0
        if not placed.all():
            waiting = ~placed
            _keep_in_flight(sb, stickers[waiting], left[waiting])
        if placed.any():
            if gone is None:
                gone = np.zeros(len(pixels), dtype=bool)
            gone[stickers[placed]] = True
    if gone is not None:
        pixels.keep(~gone)


def _stick_or_bounce_hits(sb: Sandbox, contacts: RayHits, hits: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bounce the fast ones of the pixels ``hits`` (rays that hit after their start cell,
    ascending) in place; returns the slow ones, which stick, and the bounced ones the
    rest of their step flew out of the world (both ascending)."""
    if not sb.bounce_enabled:  # a scene without the "bounce" effect sticks every hit
        return hits, NO_FRESH
    pixels, terrain, materials = sb.pixels, sb.terrain, sb.materials
    material = pixels.material  # read only: no copy-on-write copy
    hvx, hvy = pixels.vx[hits], pixels.vy[hits]
    speed = np.sqrt(hvx * hvx + hvy * hvy)
    # The surface rules: per-cell override, else the hit material's surface value,
    # else the moving pixel's own (NaN = not set; float32 overrides widen exactly).
    hit_cells = contacts.hit_x[hits] + contacts.hit_y[hits] * terrain.width
    hit_material = terrain.material[hit_cells]
    # Where the pixel meets the surface and how fast it goes there (see _contact_point).
    place_x, place_y, contact = _contact_point(
        contacts.prev_x[hits], contacts.prev_y[hits], pixels.prev_x[hits], pixels.prev_y[hits],
        pixels.x[hits], pixels.y[hits], speed, sb.gravity)
    hit_pixel_material = material[hits]
    threshold = _prefer(materials.stickiness_column[hit_pixel_material],
                        materials.surface_stickiness_column[hit_material])
    if terrain.cell_stickiness is not None:
        threshold = _prefer(threshold, terrain.cell_stickiness[hit_cells])
    stick_hit = contact < threshold
    if stick_hit.all():
        return hits, NO_FRESH
    bounce_hit = ~stick_hit
    bounces = hits[bounce_hit]
    nx, ny, degenerate = normals(terrain.material, terrain.width, terrain.height,
                                 contacts.hit_x[bounces], contacts.hit_y[bounces], sb.normal_radius,
                                 sb.normal_window)
    bvx, bvy, bspeed = hvx[bounce_hit], hvy[bounce_hit], speed[bounce_hit]
    window_nx, window_ny = nx, ny
    reverse = degenerate & (bspeed > 0)
    safe = np.where(reverse, bspeed, 1.0)
    nx = np.where(reverse, -bvx / safe, nx)
    ny = np.where(reverse, -bvy / safe, ny)
    dot = bvx * nx + bvy * ny
    approaching = dot < 0
    rvx = np.where(approaching, bvx - 2.0 * dot * nx, bvx)
    rvy = np.where(approaching, bvy - 2.0 * dot * ny, bvy)
    bounciness = _prefer(materials.bounciness_column[hit_pixel_material[bounce_hit]],
                         materials.surface_bounciness_column[hit_material[bounce_hit]])
    if terrain.cell_bounciness is not None:
        bounciness = _prefer(bounciness, terrain.cell_bounciness[hit_cells[bounce_hit]])
    # The reflected velocity keeps the speed the pixel has at the contact point.
    scale = np.where(bspeed > 0, contact[bounce_hit] / np.where(bspeed > 0, bspeed, 1.0), 0.0)
    factor = scale * bounciness
    new_vx, new_vy = rvx * factor, rvy * factor
    new_x, new_y = place_x[bounce_hit], place_y[bounce_hit]
    flown_out = NO_FRESH
    rule = contact_rule(sb)
    if rule.impact:
        done, end_x, end_y, end_vx, end_vy = impact_bounces(
            contacts.prev_x[bounces], contacts.prev_y[bounces], contacts.hit_x[bounces], contacts.hit_y[bounces],
            pixels.x[bounces], pixels.y[bounces], bvx, bvy, window_nx, window_ny, degenerate, bounciness,
            sb.gravity, rule.dt, terrain, rule.corner_safe)
        new_x, new_y = np.where(done, end_x, new_x), np.where(done, end_y, new_y)
        new_vx, new_vy = np.where(done, end_vx, new_vx), np.where(done, end_vy, new_vy)
        out = done & escaped(sb, new_x, new_y)
        if out.any():
            flown_out = bounces[out]
    pixels.column("vx")[bounces] = new_vx
    pixels.column("vy")[bounces] = new_vy
    pixels.column("x")[bounces] = new_x
    pixels.column("y")[bounces] = new_y
    return hits[stick_hit], flown_out


def _contact_point(cell_x: np.ndarray, cell_y: np.ndarray, x0: np.ndarray, y0: np.ndarray,
                   x1: np.ndarray, y1: np.ndarray, speed: np.ndarray,
                   gravity: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where a hit pixel is put back and its speed there: ``(x, y, contact_speed)``.

    The point is the centre of the last air cell ``(cell_x, cell_y)`` clamped, per axis,
    into the span the step covered (``x0..x1``, ``y0..y1``), so it is in that cell and
    never higher than the pixel actually was.  The speed there follows from energy:
    ``s² = |v1|² − 2·g·(y1 − y)`` (floored at 0), so a bounce never gains the height
    it is moved back up (the seed kept the end-of-step speed at the cell centre and
    gained energy with every bounce: 4.9× at dt = 1 s).
    """
    place_x = np.minimum(np.maximum(cell_x + 0.5, np.minimum(x0, x1)), np.maximum(x0, x1))
    place_y = np.minimum(np.maximum(cell_y + 0.5, np.minimum(y0, y1)), np.maximum(y0, y1))
    contact2 = np.maximum(speed * speed - 2.0 * gravity * (y1 - place_y), 0.0)
    return place_x, place_y, np.sqrt(contact2)


def _contact_point_scalar(cell_x: int, cell_y: int, x0: float, y0: float, x1: float, y1: float,
                          speed: float, gravity: float) -> tuple[float, float, float]:
    """Scalar twin of :func:`_contact_point` (the same float operations in the same order)."""
    low, high = (x0, x1) if x0 <= x1 else (x1, x0)
    place_x = cell_x + 0.5
    place_x = low if place_x < low else place_x
    place_x = high if place_x > high else place_x
    low, high = (y0, y1) if y0 <= y1 else (y1, y0)
    place_y = cell_y + 0.5
    place_y = low if place_y < low else place_y
    place_y = high if place_y > high else place_y
    contact2 = speed * speed - 2.0 * gravity * (y1 - place_y)
    contact2 = 0.0 if contact2 < 0.0 else contact2
    return place_x, place_y, math.sqrt(contact2)


def _entry_root_scalar(a: float, b: float, c: float) -> float:
    """The root of ``a·σ² + b·σ + c`` at which it rises (``2aσ + b = +√disc``), computed
    without cancellation; -1.0 when there is none.  ``σ`` is time back from the step's
    end and the polynomial is positive on the air side of a face, so this root is the
    moment the path crosses into the solid side."""
    disc = b * b - 4.0 * a * c
    if disc < 0.0:
        return -1.0
    root = math.sqrt(disc)
    if b > 0.0:
        return 2.0 * c / (-b - root)
    if a != 0.0:
        return (-b + root) / (2.0 * a)
    return -1.0


def _entry_roots(a: np.ndarray | float, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Vectorised :func:`_entry_root_scalar` (the same operations on the chosen branch)."""
    disc = b * b - 4.0 * a * c
    with np.errstate(invalid="ignore", divide="ignore"):
        root = np.sqrt(np.maximum(disc, 0.0))
        rising = 2.0 * c / (-b - root)
        falling = (-b + root) / (2.0 * np.where(np.equal(a, 0.0), 1.0, a))
    out = np.where(b > 0.0, rising, np.where(np.equal(a, 0.0), -1.0, falling))
    return np.where(disc < 0.0, -1.0, out)


def _impact_scalar(before_x: int, before_y: int, hit_x: int, hit_y: int, x1: float, y1: float,
                   vx1: float, vy1: float, gravity: float, dt: float, material: np.ndarray, width: int,
                   height: int) -> float:
    """Time before the step's end at which the step's parabola met solid: ``σ`` in
    ``0..dt``, or -1.0 when it did not within the step (see :func:`impact_bounce_scalar`)."""
    dx = hit_x - before_x
    dy = hit_y - before_y
    across = -1.0
    down = -1.0
    if dx != 0:
        face = hit_x if dx > 0 else hit_x + 1
        # the path back in time is x1 - vx1·σ: its side of the face x = face, air side positive
        across = _entry_root_scalar(0.0, dx * vx1, dx * (face - x1))
        if not (0.0 <= across <= dt):
            return -1.0
        if dy == 0:
            return across
    face = hit_y if dy > 0 else hit_y + 1
    # y1 - vy1·σ + g·σ²/2 against the face y = face
    down = _entry_root_scalar(-0.5 * gravity * dy, dy * vy1, dy * (face - y1))
    if not (0.0 <= down <= dt):
        return -1.0
    if dx == 0:
        return down
    # A diagonal step: the path leaves the air cell through the face it crosses first (the
    # larger σ) into a side cell, and enters the hit cell through the other face, unless
    # that side cell is solid (the walk steps past it): then it met solid there.
    x_first = across > down
    side_x = hit_x if x_first else before_x
    side_y = before_y if x_first else hit_y
    if 0 <= side_x < width and 0 <= side_y < height and material[side_x + side_y * width] != 0:
        return across if x_first else down
    return down if x_first else across


@leaf
def impact_bounce_scalar(before_x: int, before_y: int, hit_x: int, hit_y: int, x1: float, y1: float,
                         vx1: float, vy1: float, nx: float, ny: float, degenerate: bool, bounce: float,
                         gravity: float, dt: float, material: np.ndarray, width: int, height: int,
                         corner_safe: bool) -> tuple[bool, float, float, float, float]:
    """The time-of-impact bounce of a pixel that ended its exact step at ``(x1, y1)``
    with velocity ``(vx1, vy1)`` and hit cell ``(hit_x, hit_y)`` after the air cell
    ``(before_x, before_y)``: ``(done, x, y, vx, vy)``.

    The step's parabola, run back from its end, met solid ``σ`` before the step's end:
    where it crossed the face the hit cell shares with the air cell; on a diagonal step
    where it crossed the second of the two faces, or the first when the side cell it
    crossed into is solid (the walk stepped past it).  There the velocity is reflected
    about the normal ``(nx, ny)`` (a degenerate one: the reverse of the velocity there) and
    scaled by ``bounce``, and the pixel flies the remaining ``σ`` on its new parabola.
    ``done`` is False (nothing is decided: the cell rule applies) when the parabola does
    not meet solid within the step, or when the walk from the air cell to where the
    rest of the step ends meets solid."""
    back = _impact_scalar(before_x, before_y, hit_x, hit_y, x1, y1, vx1, vy1, gravity, dt, material, width,
                          height)
    if back < 0.0:
        return False, x1, y1, vx1, vy1
    fall = 0.5 * gravity * back * back
    contact_x = x1 - vx1 * back
    contact_y = y1 - vy1 * back + fall
    cvx = vx1
    cvy = vy1 - gravity * back
    if degenerate:
        speed = math.sqrt(cvx * cvx + cvy * cvy)
        if speed > 0:
            nx = -cvx / speed
            ny = -cvy / speed
    dot = cvx * nx + cvy * ny
    if dot < 0:
        cvx = cvx - 2.0 * dot * nx
        cvy = cvy - 2.0 * dot * ny
    cvx = cvx * bounce
    cvy = cvy * bounce
    end_x = contact_x + cvx * back
    end_y = contact_y + cvy * back + fall
    if raycast_first_hit_scalar(material, width, height, before_x, before_y, int(math.floor(end_x)),
                                int(math.floor(end_y)), corner_safe) is not None:
        return False, x1, y1, vx1, vy1
    return True, end_x, end_y, cvx, cvy + gravity * back


def impact_bounces(before_x: np.ndarray, before_y: np.ndarray, hit_x: np.ndarray, hit_y: np.ndarray,
                   x1: np.ndarray, y1: np.ndarray, vx1: np.ndarray, vy1: np.ndarray, nx: np.ndarray,
                   ny: np.ndarray, degenerate: np.ndarray, bounce: np.ndarray, gravity: float, dt: float,
                   terrain: Terrain, corner_safe: bool
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Vectorised :func:`impact_bounce_scalar` (the same operations, per pixel):
    ``(done, x, y, vx, vy)``; where ``done`` is False the other columns mean nothing."""
    dx, dy = hit_x - before_x, hit_y - before_y
    along_x, along_y = dx != 0, dy != 0
    face_x = np.where(dx > 0, hit_x, hit_x + 1)
    across = _entry_roots(0.0, dx * vx1, dx * (face_x - x1))
    ok = ~along_x | ((across >= 0.0) & (across <= dt))
    face_y = np.where(dy > 0, hit_y, hit_y + 1)
    down = _entry_roots(-0.5 * gravity * dy, dy * vy1, dy * (face_y - y1))
    ok &= ~along_y | ((down >= 0.0) & (down <= dt))
    # diagonal steps: the second face crossed, or the first if the side cell it leads to is solid
    x_first = across > down
    side_x, side_y = np.where(x_first, hit_x, before_x), np.where(x_first, before_y, hit_y)
    side_in = (side_x >= 0) & (side_x < terrain.width) & (side_y >= 0) & (side_y < terrain.height)
    side_solid = np.zeros(len(x1), dtype=bool)
    diagonal = np.flatnonzero(along_x & along_y & side_in)
    side_solid[diagonal] = terrain.material[side_x[diagonal] + side_y[diagonal] * terrain.width] != 0
    back = np.where(x_first == side_solid, across, down)
    back = np.where(along_x & along_y, back, np.where(along_x, across, down))
    ok &= (back >= 0.0) & (back <= dt)
    with np.errstate(invalid="ignore", over="ignore"):
        fall = 0.5 * gravity * back * back
        contact_x = x1 - vx1 * back
        contact_y = y1 - vy1 * back + fall
        cvx = vx1
        cvy = vy1 - gravity * back
        speed = np.sqrt(cvx * cvx + cvy * cvy)
        reverse = degenerate & (speed > 0)
        safe = np.where(reverse, speed, 1.0)
        nx = np.where(reverse, -cvx / safe, nx)
        ny = np.where(reverse, -cvy / safe, ny)
        dot = cvx * nx + cvy * ny
        approaching = dot < 0
        cvx = np.where(approaching, cvx - 2.0 * dot * nx, cvx)
        cvy = np.where(approaching, cvy - 2.0 * dot * ny, cvy)
        cvx = cvx * bounce
        cvy = cvy * bounce
        end_x = contact_x + cvx * back
        end_y = contact_y + cvy * back + fall
    rows = np.flatnonzero(ok)
    if len(rows):
        hits = raycast_first_hit(terrain.material, terrain.width, terrain.height, before_x[rows], before_y[rows],
                                 np.floor(end_x[rows]).astype(np.int64), np.floor(end_y[rows]).astype(np.int64),
                                 occupancy=terrain, corner_safe=corner_safe)
        ok[rows[hits.hit]] = False
    return ok, end_x, end_y, cvx, cvy + gravity * back


def _prefer(base: np.ndarray, override: np.ndarray) -> np.ndarray:
    """``override`` where it is set (not NaN), else ``base`` (float64)."""
    return np.where(np.isnan(override), base, override)


def _prefer_scalar(base: float, override: float) -> float:
    """Scalar twin of :func:`_prefer` (Python floats: compared and multiplied in float64)."""
    return base if math.isnan(override) else override


def _searching(sb: Sandbox, rows: np.ndarray, cell_x: np.ndarray, cell_y: np.ndarray) -> np.ndarray:
    """Which of the buried pixels ``rows`` (at cells ``cell_x, cell_y``) search (a mask):
    the unparked and the woken.  The others wait at rest where they are, as a failed
    search leaves them (:func:`_move_to_cells`)."""
    parked_at = sb.pixels.parked[rows]
    asleep = parked_at != 0
    if not asleep.any():
        return ~asleep
    sleeping = np.flatnonzero(asleep)
    asleep[sleeping] = ~woken(sb.terrain, cell_x[sleeping], cell_y[sleeping], parked_at[sleeping])
    if not asleep.any():
        return ~asleep
    waiting = rows[asleep]
    pixels = sb.pixels
    pixels.column("x")[waiting] = pixels.prev_x[waiting]
    pixels.column("y")[waiting] = pixels.prev_y[waiting]
    pixels.column("vx")[waiting] = 0.0
    pixels.column("vy")[waiting] = 0.0
    return ~asleep


def _park(sb: Sandbox, rows: np.ndarray, found: np.ndarray) -> None:
    """After a search for pixels ``rows``: park those it found no cell for, unpark the rest."""
    if found.all() and not sb.pixels.parked[rows].any():
        return
    sb.pixels.column("parked")[rows] = np.where(found, 0, sb.terrain.revision + 1)


def _keep_in_flight(sb: Sandbox, rows: np.ndarray, mass: np.ndarray) -> None:
    """Mass a pile-up had no room for: its move is undone and it waits at rest where the
    step began, so it drops onto the pile next step (unbury frees it if buried).  Its
    velocity is cleared: a waiting pixel must not gather speed and bounce off the pile."""
    pixels = sb.pixels
    pixels.column("mass")[rows] = mass
    pixels.column("x")[rows] = pixels.prev_x[rows]
    pixels.column("y")[rows] = pixels.prev_y[rows]
    pixels.column("vx")[rows] = 0.0
    pixels.column("vy")[rows] = 0.0


def contact_rule(sb: Sandbox) -> ContactRule:
    """The sandbox's bounce timing as the twins take it: the time of impact needs the
    exact integrator's parabola (an Euler step has none: it keeps the cell rule)."""
    return ContactRule(impact=sb.contact == "impact" and sb.integrator == "exact", dt=sb.dt,
                       corner_safe=sb.traversal == "corner-safe")


def respond_twin(sb: Sandbox, contacts: RayHits, passes_asleep: bool = False) -> np.ndarray:
    """The twin body of the respond phase (:func:`respond_scalar` as ``sb.kernels`` runs
    twins); returns the terrain cells deposits wrote.

    With ``passes_asleep``, the pixels the twin would only put back to wait (parked, not
    woken, their ray starting inside solid: see "parking" in the module docstring) are
    put back here in numpy, as the twin would, and the twin runs over the other rows."""
    rows = _awake_rows(sb, contacts) if passes_asleep else None
    hits = contacts if rows is None else contacts.subset(rows)
    hit = np.asarray(hits.hit, dtype=bool)  # deposits land in the windows of cells before hits
    may_write = may_deposit_into(sb.terrain, np.asarray(hits.prev_x)[hit], np.asarray(hits.prev_y)[hit])
    return respond_twin_within(sb, hits, may_write, rows)


def _awake_rows(sb: Sandbox, contacts: RayHits) -> np.ndarray | None:
    """The rows :func:`respond_scalar` must see (None: all of them); the asleep others
    it would put back to wait at rest where the step began are put back (see :func:`respond_twin`)."""
    pixels = sb.pixels
    parked = pixels.parked
    asleep = (parked != 0) & contacts.hit & (contacts.step == 0)
    if not asleep.any():
        return None
    rows = np.flatnonzero(asleep)
    rows = rows[~woken(sb.terrain, contacts.hit_x[rows], contacts.hit_y[rows], parked[rows])]
    if len(rows) == 0:
        return None
    pixels.column("x")[rows] = pixels.prev_x[rows]
    pixels.column("y")[rows] = pixels.prev_y[rows]
    pixels.column("vx")[rows] = 0.0
    pixels.column("vy")[rows] = 0.0
    awake = np.ones(len(pixels), dtype=bool)
    awake[rows] = False
    return np.flatnonzero(awake)


def respond_twin_within(sb: Sandbox, contacts: RayHits, may_write: np.ndarray | None,
                        rows: np.ndarray | None = None) -> np.ndarray:
    """:func:`respond_twin` given ``may_write``, a superset of the cells it may write, all
    of them air (for ``Terrain.kernel_writes``; None outside a transaction); returns the
    cells written.  ``rows`` (ascending; None: all) are the pixel rows ``contacts`` are
    the rays of: the twin runs over those rows alone, the others keep their state."""
    pixels, terrain, materials = sb.pixels, sb.terrain, sb.materials
    names = ("x", "y", "prev_x", "prev_y", "vx", "vy", "parked")
    if rows is None:
        part = {name: pixels.column(name) for name in names}
        material, mass, colour = pixels.material, pixels.mass, pixels.colour
    else:
        part = {name: pixels.column(name)[rows] for name in names}
        material, mass, colour = pixels.material[rows], pixels.mass[rows], pixels.colour[rows]
    keep = np.ones(len(part["x"]), dtype=bool)
    columns = PixelColumns(x=part["x"], y=part["y"], prev_x=part["prev_x"], prev_y=part["prev_y"], vx=part["vx"],
                           vy=part["vy"], material=material, mass=mass, colour=colour, parked=part["parked"])
    surface = SurfaceRules(stickiness=materials.stickiness_column,
                           surface_stickiness=materials.surface_stickiness_column,
                           bounciness=materials.bounciness_column,
                           surface_bounciness=materials.surface_bounciness_column,
                           cell_stickiness=_overrides(terrain.cell_stickiness),
                           cell_bounciness=_overrides(terrain.cell_bounciness))
    # Deposits land on air only: the cells are undone by writing air back, nothing is copied first.
    with terrain.kernel_writes(may_write, air=True):  # (written, then recorded, uninterrupted; undone if it raises)
        escaped_mass, destroyed, written, waiting_rows, waiting_mass = sb.kernels.run(respond_scalar)(
            columns, hit_columns(contacts), terrain_grid(terrain), surface, sb.bounce_enabled, sb.normal_radius,
            sb.normal_window, sb.gravity, DepositWindow(offsets=WINDOW_OFFSETS, offset_index=_WINDOW_INDEX),
            NO_FRESH, keep, parking_grid(terrain), contact_rule(sb))
        terrain.record_written(written, 0, loose=True)
    if rows is not None:  # the twin's rows back into the columns
        for name in names:
            pixels.column(name)[rows] = part[name]
        waiting_rows = rows[waiting_rows]
        kept = np.ones(len(pixels), dtype=bool)
        kept[rows] = keep
        keep = kept
    if len(waiting_rows):
        pixels.column("mass")[waiting_rows] = waiting_mass
    sb.ledger.escaped += int(escaped_mass)
    sb.ledger.destroyed += int(destroyed)
    if not keep.all():
        pixels.keep(keep, sb.kernels.compact)
    return written


@twin
def respond_scalar(pixels: PixelColumns, hits: HitColumns, terrain: TerrainGrid, surface: SurfaceRules,
                   bounce_enabled: bool, normal_radius: int, normal_window: str, gravity: float,
                   window: DepositWindow, no_fresh: np.ndarray, keep: np.ndarray,
                   parking: ParkingGrid, rule: ContactRule) -> tuple[int, int, np.ndarray, np.ndarray, np.ndarray]:
    """Stick or bounce every pixel, one at a time (the rules in the module docstring).

    Writes the position and velocity columns and the terrain arrays in place (it only
    reads ``material``, ``mass`` and ``colour``; ``parked`` it parks and unparks pixels
    in, see "parking" in the module docstring) and clears ``keep`` for pixels that
    left; returns ``(escaped mass, destroyed mass, terrain cells written, rows waiting
    with mass left over, that mass)``.  Empty override arrays mean the world has none.
    ``parking`` holds the terrain's change stamps.
    """
    x, y, prev_x, prev_y, vx, vy = pixels.x, pixels.y, pixels.prev_x, pixels.prev_y, pixels.vx, pixels.vy
    material, mass, colour, parked = pixels.material, pixels.mass, pixels.colour, pixels.parked
    hit, step, hit_x, hit_y = hits.hit, hits.step, hits.hit_x, hits.hit_y
    before_x, before_y = hits.prev_x, hits.prev_y
    terrain_material, terrain_colour, terrain_loose = terrain.material, terrain.colour, terrain.loose
    width, height = terrain.width, terrain.height
    stickiness, surface_stickiness = surface.stickiness, surface.surface_stickiness
    bounciness, surface_bounciness = surface.bounciness, surface.surface_bounciness
    cell_stickiness, cell_bounciness = surface.cell_stickiness, surface.cell_bounciness
    count = len(x)
    escaped_mass = 0
    destroyed = 0
    stickers = np.empty(count, dtype=np.int64)
    sticking = 0
    for i in range(count):
        if parked[i] != 0 and (not hit[i] or step[i] != 0):
            parked[i] = 0  # its ray starts in air: it is out of waiting
        if not hit[i]:
            if x[i] < 0 or x[i] >= width or y[i] >= height or y[i] < -height:
                escaped_mass += mass[i]
                keep[i] = False
            continue
        if step[i] == 0:
            # The ray started inside solid: out through air and loose cells, same velocity, or wait.
            if parked[i] != 0 and not woken_scalar(parking, hit_x[i], hit_y[i], parked[i]):
                _move_to_cell_scalar(pixels, i, False, 0, 0)  # parked: it would find nothing
                continue
            found, free_x, free_y = nearest_free_cell(terrain_material, terrain_loose, width, height,
                                                      hit_x[i], hit_y[i], no_fresh, True)
            parked[i] = 0 if found else parking.revision + 1
            _move_to_cell_scalar(pixels, i, found, free_x, free_y)
            continue
        pvx = vx[i]
        pvy = vy[i]
        speed = math.sqrt(pvx * pvx + pvy * pvy)
        cell = hit_x[i] + hit_y[i] * width
        hit_material = terrain_material[cell]
        threshold = _prefer_scalar(stickiness[material[i]], surface_stickiness[hit_material])
        if len(cell_stickiness) > 0:
            threshold = _prefer_scalar(threshold, float(cell_stickiness[cell]))  # float32 widened
        place_x, place_y, contact = _contact_point_scalar(before_x[i], before_y[i], prev_x[i], prev_y[i],
                                                          x[i], y[i], speed, gravity)
        if contact < threshold or not bounce_enabled:
            stickers[sticking] = i
            sticking += 1
            keep[i] = False
            continue
        nx, ny, degenerate = normal_scalar(terrain_material, width, height, hit_x[i], hit_y[i],
                                           normal_radius, normal_window)
        bounce = _prefer_scalar(bounciness[material[i]], surface_bounciness[hit_material])
        if len(cell_bounciness) > 0:
            bounce = _prefer_scalar(bounce, float(cell_bounciness[cell]))
        if rule.impact:
            done, end_x, end_y, end_vx, end_vy = impact_bounce_scalar(
                before_x[i], before_y[i], hit_x[i], hit_y[i], x[i], y[i], pvx, pvy, nx, ny, degenerate, bounce,
                gravity, rule.dt, terrain_material, width, height, rule.corner_safe)
            if done:
                x[i] = end_x
                y[i] = end_y
                vx[i] = end_vx
                vy[i] = end_vy
                if end_x < 0 or end_x >= width or end_y >= height or end_y < -height:
                    escaped_mass += mass[i]  # the rest of the step flew it out of the world
                    keep[i] = False
                continue
        if degenerate and speed > 0:
            nx = -pvx / speed
            ny = -pvy / speed
        dot = pvx * nx + pvy * ny
        if dot < 0:
            pvx = pvx - 2.0 * dot * nx
            pvy = pvy - 2.0 * dot * ny
        # The reflected velocity keeps the speed the pixel has at the contact point.
        factor = (contact / speed if speed > 0 else 0.0) * bounce
        vx[i] = pvx * factor
        vy[i] = pvy * factor
        x[i] = place_x
        y[i] = place_y
    # Deposits last, in pixel order: every bounce and unburial above saw the old terrain.
    cell_x = np.empty(sticking, dtype=np.int64)
    cell_y = np.empty(sticking, dtype=np.int64)
    stick_mass = np.empty(sticking, dtype=np.int64)
    stick_material = np.empty(sticking, dtype=np.uint8)
    stick_colour = np.empty(sticking, dtype=np.uint32)
    for k in range(sticking):
        i = stickers[k]
        cell_x[k] = before_x[i]
        cell_y[k] = before_y[i]
        stick_mass[k] = mass[i]
        stick_material[k] = material[i]
        stick_colour[k] = colour[i]
    left, written = deposit_cells(terrain_material, terrain_colour, width, height, cell_x, cell_y,
                                  stick_mass, stick_material, stick_colour, window.offsets, window.offset_index)
    waiting = 0
    for k in range(sticking):
        if left[k] > 0:
            waiting += 1
    waiting_rows = np.empty(waiting, dtype=np.int64)
    waiting_mass = np.empty(waiting, dtype=np.int64)
    waiting = 0
    for k in range(sticking):
        if left[k] > 0:
            # No room in the window: wait at rest where the step began (see _keep_in_flight).
            i = stickers[k]
            keep[i] = True
            waiting_rows[waiting] = i
            waiting_mass[waiting] = left[k]
            waiting += 1
            x[i] = prev_x[i]
            y[i] = prev_y[i]
            vx[i] = 0.0
            vy[i] = 0.0
    return escaped_mass, destroyed, written, waiting_rows, waiting_mass


def _move_to_cells(sb: Sandbox, rows: np.ndarray, found: np.ndarray, cell_x: np.ndarray,
                   cell_y: np.ndarray) -> None:
    """Put pixels ``rows`` at the centres of their found cells (previous position too).

    A pixel whose search found no cell waits: it stays at its previous position at
    rest (inside solid) and is searched for again next step; its mass stays in flight.
    """
    pixels = sb.pixels
    x, y, prev_x, prev_y = (pixels.column(name) for name in ("x", "y", "prev_x", "prev_y"))
    if found.all():
        placed_x, placed_y = cell_x + 0.5, cell_y + 0.5
        x[rows] = prev_x[rows] = placed_x
        y[rows] = prev_y[rows] = placed_y
        return
    placed, waiting = rows[found], rows[~found]
    x[placed] = prev_x[placed] = cell_x[found] + 0.5
    y[placed] = prev_y[placed] = cell_y[found] + 0.5
    x[waiting] = prev_x[waiting]
    y[waiting] = prev_y[waiting]
    pixels.column("vx")[waiting] = 0.0
    pixels.column("vy")[waiting] = 0.0


@leaf
def _move_to_cell_scalar(motion: MotionColumns | PixelColumns, i: int, found: bool, cell_x: int,
                         cell_y: int) -> None:
    """Twin of :func:`_move_to_cells` for pixel ``i``: to the centre of its found cell
    (previous position too), else waiting at rest at its previous position."""
    x, y, prev_x, prev_y, vx, vy = motion.x, motion.y, motion.prev_x, motion.prev_y, motion.vx, motion.vy
    if not found:
        x[i] = prev_x[i]
        y[i] = prev_y[i]
        vx[i] = 0.0
        vy[i] = 0.0
        return
    x[i] = prev_x[i] = cell_x + 0.5
    y[i] = prev_y[i] = cell_y + 0.5


def unbury(sb: Sandbox, first: int = 0, fresh: np.ndarray | None = None) -> None:
    """Move every moving pixel from index ``first`` on that sits inside solid to the nearest
    free cell it can reach (``engine.kernels.deposit.nearest_free``), keeping its velocity.

    ``fresh`` is the sorted int64 array of flat cells that just turned from air to solid
    (a paint, a deposit): a buried pixel may pass through them but never through solid
    that was there before.  ``None`` means no such history (a spawn inside solid, a
    loaded terrain): the nearest free cell of the bounded search, walls or not.
    Facade calls that change terrain under pixels pass ``first=0``; calls that add pixels
    pass the first new one, since pixels mid-step may sit inside solid until the respond
    phase resolves them.  A pixel the bounded search cannot free (buried deep, or sealed
    in a pocket a deposit filled) waits at rest where it is; each step its ray starts
    inside solid and it leaves as soon as air is reachable from its cell through air and
    loose cells (``NO_FRESH``), so it never crosses a wall to get out."""
    if len(sb.pixels) <= first:
        return
    sb.kernels.unbury(sb, first, fresh)


def unbury_twin(sb: Sandbox, first: int, fresh: np.ndarray | None) -> None:
    """The twin body of :func:`unbury` (:func:`unbury_scalar` as ``sb.kernels`` runs twins)."""
    pixels, terrain, kernels = sb.pixels, sb.terrain, sb.kernels
    motion = MotionColumns(x=pixels.column("x"), y=pixels.column("y"), prev_x=pixels.column("prev_x"),
                           prev_y=pixels.column("prev_y"), vx=pixels.column("vx"), vy=pixels.column("vy"))
    # With a broad phase (the compiled path) pixels above all solid and pixels in
    # all-air 8×8 blocks are skipped without reading the terrain.
    kernels.run(unbury_scalar)(motion, first, terrain_grid(terrain), NO_CELLS if fresh is None else fresh,
                               fresh is not None, kernels.block_solid_counts(terrain), terrain.blocks_wide,
                               kernels.first_solid_row(terrain), parking_grid(terrain), pixels.column("parked"))


def unbury_vector(sb: Sandbox, first: int, fresh: np.ndarray | None) -> None:
    """The numpy body of :func:`unbury`."""
    pixels, terrain = sb.pixels, sb.terrain
    cx = np.floor(pixels.x[first:]).astype(np.int64)
    cy = np.floor(pixels.y[first:]).astype(np.int64)
    solid = terrain.are_solid(cx, cy)
    if pixels.parked[first:].any():
        pixels.column("parked")[first:][~solid] = 0  # terrain under them was cleared: out of waiting
    buried = np.flatnonzero(solid)
    if len(buried) == 0:
        return
    rows = buried + first
    # A waiting pixel stays where it is: its previous position is its position.
    pixels.column("prev_x")[rows] = pixels.x[rows]
    pixels.column("prev_y")[rows] = pixels.y[rows]
    cx, cy = cx[buried], cy[buried]
    if fresh is not None:  # (a search that may cross walls is not one a parked pixel failed)
        searching = _searching(sb, rows, cx, cy)
        if not searching.all():
            rows, cx, cy = rows[searching], cx[searching], cy[searching]
        if len(rows) == 0:
            return
    found, cell_x, cell_y = nearest_free(terrain, cx, cy, fresh)
    _park(sb, rows, found)
    _move_to_cells(sb, rows, found, cell_x, cell_y)


@leaf
def _in_solid_scalar(x: float, y: float, material: np.ndarray, width: int, height: int, skip_air_blocks: bool,
                     block_solid: np.ndarray, blocks_wide: int, top_row: int) -> bool:
    """Whether position ``(x, y)`` is inside a solid cell (the broad phase first, as in :func:`unbury_scalar`)."""
    if y < top_row:
        return False
    cell_x = int(math.floor(x))
    cell_y = int(math.floor(y))
    if not (0 <= cell_x < width and 0 <= cell_y < height):
        return False
    if skip_air_blocks and block_solid[(cell_y >> BLOCK_SHIFT) * blocks_wide + (cell_x >> BLOCK_SHIFT)] == 0:
        return False
    return bool(material[cell_x + cell_y * width] != 0)


@twin
def unbury_scalar(motion: MotionColumns, first: int, terrain: TerrainGrid, fresh: np.ndarray, walls: bool,
                  block_solid: np.ndarray, blocks_wide: int, top_row: int, parking: ParkingGrid,
                  parked: np.ndarray) -> None:
    """:func:`unbury` one pixel at a time: each pixel from ``first`` on whose cell is solid
    searches with :func:`~engine.kernels.deposit.nearest_free_cell` (``walls=False`` is
    ``fresh=None``) and moves there or waits at rest.  Moving a pixel changes no terrain,
    so each pixel's test sees the terrain the first one saw.

    ``top_row`` (a row no solid lies above, :meth:`~engine.world.terrain.Terrain.first_solid_row`;
    0 = not used) and ``block_solid`` (the terrain's per-block solid counts,
    ``blocks_wide`` a row; empty = not used) let a pixel above all solid, or in an 8×8
    block without solid, skip the terrain read: the same answer, for less.  A parked
    pixel (``parked``, see "parking" in the module docstring) that ``parking`` does not
    wake waits without searching, unless ``walls`` is False; every search parks or
    unparks the pixel it was for."""
    x, y, prev_x, prev_y = motion.x, motion.y, motion.prev_x, motion.prev_y
    terrain_material, terrain_loose, width, height = terrain.material, terrain.loose, terrain.width, terrain.height
    skip_air_blocks = len(block_solid) > 0
    # Moving a pixel changes no terrain, so a search from a cell finds the same cell for
    # every pixel buried in it: each cell is searched once (a deposit in a dense stream
    # buries a dozen pixels a cell, and each search walks the fresh cells).
    searched = {-1: (False, 0, 0)}  # flat cell -> (found, free_x, free_y); -1: no cell (sets the types)
    for i in range(first, len(x)):
        if not _in_solid_scalar(x[i], y[i], terrain_material, width, height, skip_air_blocks, block_solid,
                                blocks_wide, top_row):
            if parked[i] != 0:
                parked[i] = 0  # terrain under it was cleared: it is out of waiting
            continue
        cell_x = int(math.floor(x[i]))
        cell_y = int(math.floor(y[i]))
        prev_x[i] = x[i]
        prev_y[i] = y[i]
        if walls and parked[i] != 0 and not woken_scalar(parking, cell_x, cell_y, parked[i]):
            _move_to_cell_scalar(motion, i, False, 0, 0)  # parked: it would find nothing
            continue
        cell = cell_x + cell_y * width
        if cell in searched:
            found, free_x, free_y = searched[cell]
        else:
            found, free_x, free_y = nearest_free_cell(terrain_material, terrain_loose, width, height,
                                                      cell_x, cell_y, fresh, walls)
            searched[cell] = (found, free_x, free_y)
        parked[i] = 0 if found else parking.revision + 1
        _move_to_cell_scalar(motion, i, found, free_x, free_y)


# -------------------------------------------------------------------- explode
@system(phase=Phase.EXPLODE, reads=("materials",), writes=("explosions", "terrain", "pixels", "rng"),
        emits=(EXPLOSION,), in_sets=(DETONATION,))
def detonate(sb: Sandbox) -> None:
    """Carve every queued explosion and launch its debris (blasts queued meanwhile wait a step)."""
    queue = sb.resource("explosions")
    pending = list(queue)
    queue.clear()
    for x, y, radius, debris_speed in pending:
        blast(sb, x, y, radius, debris_speed)


def blast(sb: Sandbox, x: float, y: float, radius: float, debris_speed: float) -> int:
    """Carve one explosion now and emit its explosion event; returns the moving pixels it
    added: its debris, and the cells that fell for want of support.

    The one path every blast takes (``Sandbox.explode``, the queue, chain reactions).
    """
    check_blast_memory(sb.terrain, x, y, radius)  # refused before anything is carved
    debris = sb.kernels.carve(sb.terrain, sb.materials.strength_column, x, y, radius,
                              sb.destruction_resolution, sb.rng, debris_speed, upward=sb.debris == "ejecta",
                              hardness=sb.crater == "hardness", gravity=sb.gravity)
    first = len(sb.pixels)
    sb.pixels.add(debris.x, debris.y, debris.vx, debris.vy, debris.material, debris.colour, debris.mass)
    fell = drop_unsupported(sb, x, y, radius) if len(debris) else 0  # (engine.kernels.support)
    if first:
        # A pixel waiting inside solid that the blast opened up leaves at once.
        unbury(sb, 0, NO_FRESH)
    carved: dict[str, int] = {}
    centroids: dict[str, list[float]] = {}
    if len(debris):
        mass = np.asarray(debris.mass, dtype=np.int64)
        material = np.asarray(debris.material)
        for material_id in np.unique(material).tolist():
            rows = material == material_id
            cells = int(mass[rows].sum())
            name = sb.materials[int(material_id)].name
            carved[name] = cells
            centroids[name] = [float((np.asarray(debris.x)[rows] * mass[rows]).sum() / cells),
                               float((np.asarray(debris.y)[rows] * mass[rows]).sum() / cells)]
    sb.events.emit(EXPLOSION, {"x": float(x), "y": float(y), "radius": float(radius),
                               "debris_speed": float(debris_speed), "debris": len(debris),
                               "carved": carved, "centroids": centroids})
    return len(debris) + fell


# -------------------------------------------------------------------- settle
# In no set; after DETONATION and EXPLOSION_REACTIONS: reactions see the terrain as
# the blasts left it (not yet settled), then one pass settles every chunk dirtied.
@system(phase=Phase.EXPLODE, reads=("materials",), writes=("terrain", "pixels", "ledger"),
        after=(DETONATION, EXPLOSION_REACTIONS))
def settle(sb: Sandbox) -> None:
    """This step's settle passes (``settle_passes``), each over the chunks the last one
    left dirty; stops early once none is dirty.  The kernel path runs them
    (``Kernels.settle_step``: on the compiled path one call for all of them); the cells
    that lost their support become moving pixels here, once a step."""
    terrain = sb.terrain
    if not terrain.track_settle or not terrain.settle_dirty:
        return
    first, count = settle_passes(sb.clock.steps, sb.clock.dt, sb.settle_rate)
    done = sb.kernels.settle_step(terrain, sb.materials, first, count)
    if len(done.fallen):
        # A fallen cell leaves the terrain as a pixel at rest in its own cell and falls under gravity.
        y, x = np.divmod(done.fallen, terrain.width)
        rest = np.zeros(len(x))
        sb.pixels.add(x + 0.5, y + 0.5, rest, rest, done.fallen_material, done.fallen_colour, 1)
    if done.passes and len(sb.pixels):
        # A pixel in flight may sit in a cell the passes filled: it leaves through the
        # cells they filled (air a moment ago) and air, never through older solid.
        fresh = np.unique(done.filled)
        unbury(sb, fresh=fresh[terrain.material[fresh] != 0])


PHYSICS_SYSTEMS = (integrate, raycast_collide, stick_or_bounce, detonate, settle)


def physics_plugin(sb: Sandbox) -> None:
    """Register the core physics systems."""
    for fn in PHYSICS_SYSTEMS:
        sb.add_system(fn)
