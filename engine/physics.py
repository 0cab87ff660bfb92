"""The core physics systems: integrate, raycast collision, stick or bounce, explosions.

Each system is a plain function over the Sandbox with its phase and access declared
beside it.  Every system has two bodies chosen by ``sandbox.kernels``: ``"vector"``
(numpy over all pixels at once) and ``"scalar"`` (the seed's algorithm one pixel at
a time, the reference the tests and benchmarks compare against).  Both consume the
random generator identically and give bit-identical states.

Rules this module owns (see also ``engine.deposit`` and ``engine.carve``):

* integration is exact for constant gravity (``integrator="exact"``, the default):
  ``p += v*dt + g*dt²/2`` then ``v += g*dt``; ``"euler"`` is the seed's semi-implicit
  Euler, ``v += g*dt`` then ``p += v*dt``;
* the ray runs from the cell of the previous position to the cell of the new one;
* a hit's *contact point* is the centre of the last empty cell clamped into the span
  of the step's move, and its *contact speed* the speed there by energy,
  ``sqrt(max(0, |v|² − 2·g·(y_end − y_contact)))``;
* a hit whose contact speed is below its stickiness threshold deposits its mass at
  the last empty cell; a faster one is put at the contact point, its velocity
  reflected about the surface normal at the hit cell, rescaled to the contact speed
  and scaled by its bounciness (a degenerate normal is replaced by the reverse of
  the velocity), so a bounce never adds energy at any ``dt``;
* the threshold and the bounciness of a hit are, first found wins: the hit cell's
  per-cell override (``Terrain.cell_stickiness`` / ``cell_bounciness``), the hit
  cell's material's ``surface_stickiness`` / ``surface_bounciness``, the moving
  pixel's material's ``stickiness`` / ``bounciness`` (NaN / None = not set);
* a pixel whose ray starts inside solid (a waiting pixel, or terrain appeared under
  it) moves to the nearest air cell reachable from its cell through air and loose
  cells, else waits at rest;
* a pixel that ends a step left of, right of or below the world, or more than one
  world height above it, has escaped;
* at the end of the respond phase no moving pixel is inside solid: any that a
  deposit buried is moved to the nearest free cell;
* with ``settle=True`` (the default) deposited sand and dirt topple to their angle of
  repose, one pass per step over the dirty chunks (rules in ``engine.settle``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from pixel_terrain.engine.carve import carve, carve_scalar
from pixel_terrain.engine.deposit import deposit, deposit_scalar, nearest_free, nearest_free_scalar
from pixel_terrain.engine.normals import normal_scalar, normals
from pixel_terrain.engine.raycast import RayHits, raycast_first_hit, raycast_first_hit_scalar
from pixel_terrain.engine.events import EXPLOSION
from pixel_terrain.engine.schedule import DETONATION, EXPLOSION_REACTIONS, MOVEMENT, Phase, system
from pixel_terrain.engine.settle import settle_pass

if TYPE_CHECKING:
    from pixel_terrain.engine.sandbox import Sandbox


# A pixel whose ray starts inside solid has no known way out but through air.
NO_FRESH = np.zeros(0, dtype=np.int64)


# ------------------------------------------------------------------ integrate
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
    if sb.kernels == "vector":
        # Every column written here is rewritten whole, from the old values into
        # fresh buffers: a step's undo snapshot (engine.transaction) then costs no copy.
        x, y, vx, old_vy = pixels.x, pixels.y, pixels.vx, pixels.vy
        np.copyto(pixels.fresh_column("prev_x"), x)
        np.copyto(pixels.fresh_column("prev_y"), y)
        if exact:
            np.add(x, vx * dt, out=pixels.fresh_column("x"))
            np.add(y, old_vy * dt + fall, out=pixels.fresh_column("y"))
            np.add(old_vy, gravity * dt, out=pixels.fresh_column("vy"))
            return
        vy = np.add(old_vy, gravity * dt, out=pixels.fresh_column("vy"))
        np.add(x, vx * dt, out=pixels.fresh_column("x"))
        np.add(y, vy * dt, out=pixels.fresh_column("y"))
        return
    x, y = pixels.column("x"), pixels.column("y")
    vx, vy = pixels.column("vx"), pixels.column("vy")
    pixels.column("prev_x")[:] = x
    pixels.column("prev_y")[:] = y
    for i in range(len(pixels)):
        if exact:
            x[i] = float(x[i]) + float(vx[i]) * dt
            y[i] = float(y[i]) + (float(vy[i]) * dt + fall)
            vy[i] = float(vy[i]) + gravity * dt
        else:
            vy[i] = float(vy[i]) + gravity * dt
            x[i] = float(x[i]) + float(vx[i]) * dt
            y[i] = float(y[i]) + float(vy[i]) * dt


# -------------------------------------------------------------------- collide
@system(phase=Phase.COLLIDE, reads=("pixels", "terrain"), writes=("contacts",))
def raycast_collide(sb: Sandbox) -> None:
    """Raycast of every pixel from its previous cell to its current cell (``sb.traversal``)."""
    pixels, terrain = sb.pixels, sb.terrain
    if len(pixels) == 0:
        sb.contacts = None
        return
    x0 = np.floor(pixels.prev_x).astype(np.int64)
    y0 = np.floor(pixels.prev_y).astype(np.int64)
    x1 = np.floor(pixels.x).astype(np.int64)
    y1 = np.floor(pixels.y).astype(np.int64)
    corner_safe = sb.traversal == "corner-safe"
    if sb.kernels == "vector":
        sb.contacts = raycast_first_hit(terrain.material, terrain.width, terrain.height,
                                        x0, y0, x1, y1, occupancy=terrain, corner_safe=corner_safe)
        return
    count = len(pixels)
    hits = RayHits(hit=np.zeros(count, dtype=bool), step=np.full(count, -1, dtype=np.int64),
                   hit_x=np.full(count, -1, dtype=np.int64), hit_y=np.full(count, -1, dtype=np.int64),
                   prev_x=np.full(count, -1, dtype=np.int64), prev_y=np.full(count, -1, dtype=np.int64))
    for i in range(count):
        found = raycast_first_hit_scalar(terrain.material, terrain.width, terrain.height,
                                         int(x0[i]), int(y0[i]), int(x1[i]), int(y1[i]), corner_safe)
        if found is not None:
            hits.hit[i] = True
            hits.step[i], hits.hit_x[i], hits.hit_y[i], hits.prev_x[i], hits.prev_y[i] = found
    sb.contacts = hits


# -------------------------------------------------------------------- respond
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
    written: list[np.ndarray] = []
    if sb.kernels == "vector":
        _respond_vector(sb, contacts, written)
    else:
        _respond_scalar(sb, contacts, written)
    sb.contacts = None
    if written:
        # Only a deposit can have buried a pixel: every ray that ended in the air
        # ended in an air cell, and bounces land on the air cell before the hit.
        # The deposited cells were air: a buried pixel may pass back through them.
        unbury(sb, fresh=np.sort(np.concatenate(written)))


def _respond_vector(sb: Sandbox, contacts: RayHits, written: list[np.ndarray]) -> None:
    pixels, terrain, materials = sb.pixels, sb.terrain, sb.materials
    x, y = pixels.column("x"), pixels.column("y")
    vx, vy = pixels.column("vx"), pixels.column("vy")
    material = pixels.material  # read only: no copy-on-write copy
    speed = np.sqrt(vx * vx + vy * vy)
    started_inside = contacts.hit & (contacts.step == 0)
    hits = np.flatnonzero(contacts.hit & (contacts.step > 0))
    # The surface rules: per-cell override, else the hit material's surface value,
    # else the moving pixel's own (NaN = not set; float32 overrides widen exactly).
    hit_cells = contacts.hit_x[hits] + contacts.hit_y[hits] * terrain.width
    hit_material = terrain.material[hit_cells]
    # Where the pixel meets the surface and how fast it goes there (see _contact_point).
    place_x, place_y, contact = _contact_point(
        contacts.prev_x[hits], contacts.prev_y[hits], pixels.prev_x[hits], pixels.prev_y[hits],
        x[hits], y[hits], speed[hits], sb.gravity)
    threshold = _prefer(materials.stickiness_column[material[hits]],
                        materials.surface_stickiness_column[hit_material])
    if terrain.cell_stickiness is not None:
        threshold = _prefer(threshold, terrain.cell_stickiness[hit_cells])
    # A scene without the "bounce" effect sticks every hit.
    stick_hit = (contact < threshold) | (not sb.bounce_enabled)
    sticks = np.zeros(len(pixels), dtype=bool)
    sticks[hits[stick_hit]] = True
    bounce_hit = ~stick_hit
    bounces = hits[bounce_hit]
    if len(bounces):
        nx, ny, degenerate = normals(terrain.material, terrain.width, terrain.height,
                                     contacts.hit_x[bounces], contacts.hit_y[bounces], sb.normal_radius,
                                     sb.normal_window)
        bvx, bvy, bspeed = vx[bounces], vy[bounces], speed[bounces]
        reverse = degenerate & (bspeed > 0)
        safe = np.where(reverse, bspeed, 1.0)
        nx = np.where(reverse, -bvx / safe, nx)
        ny = np.where(reverse, -bvy / safe, ny)
        dot = bvx * nx + bvy * ny
        approaching = dot < 0
        rvx = np.where(approaching, bvx - 2.0 * dot * nx, bvx)
        rvy = np.where(approaching, bvy - 2.0 * dot * ny, bvy)
        bounciness = _prefer(materials.bounciness_column[material[bounces]],
                             materials.surface_bounciness_column[hit_material[bounce_hit]])
        if terrain.cell_bounciness is not None:
            bounciness = _prefer(bounciness, terrain.cell_bounciness[hit_cells[bounce_hit]])
        # The reflected velocity keeps the speed the pixel has at the contact point.
        scale = np.where(bspeed > 0, contact[bounce_hit] / np.where(bspeed > 0, bspeed, 1.0), 0.0)
        factor = scale * bounciness
        vx[bounces] = rvx * factor
        vy[bounces] = rvy * factor
        x[bounces] = place_x[bounce_hit]
        y[bounces] = place_y[bounce_hit]
    gone = np.zeros(len(pixels), dtype=bool)
    inside = np.flatnonzero(started_inside)
    if len(inside):
        _move_to_cells(sb, inside, *nearest_free(terrain, contacts.hit_x[inside], contacts.hit_y[inside],
                                                 NO_FRESH))
    left_world = ~contacts.hit & escaped(sb, x, y)
    sb.ledger.escaped += int(pixels.mass[left_world].sum())
    gone |= left_world
    stickers = np.flatnonzero(sticks)
    if len(stickers):
        left = deposit(terrain, contacts.prev_x[stickers], contacts.prev_y[stickers],
                       pixels.mass[stickers], material[stickers], pixels.colour[stickers], written)
        gone[stickers[left == 0]] = True
        _keep_in_flight(sb, stickers[left > 0], left[left > 0])
    if gone.any():
        pixels.keep(~gone)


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


def _prefer(base: np.ndarray, override: np.ndarray) -> np.ndarray:
    """``override`` where it is set (not NaN), else ``base`` (float64)."""
    return np.where(np.isnan(override), base, override)


def _prefer_scalar(base: float, override: float) -> float:
    """Scalar twin of :func:`_prefer` (Python floats: compared and multiplied in float64)."""
    return base if math.isnan(override) else override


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


def _respond_scalar(sb: Sandbox, contacts: RayHits, written: list[np.ndarray]) -> None:
    pixels, terrain, materials = sb.pixels, sb.terrain, sb.materials
    x, y = pixels.column("x"), pixels.column("y")
    vx, vy = pixels.column("vx"), pixels.column("vy")
    material, mass, colour = pixels.column("material"), pixels.column("mass"), pixels.column("colour")
    width, height = terrain.width, terrain.height
    keep = np.ones(len(pixels), dtype=bool)
    stickers: list[int] = []
    escaped_mass = 0
    for i in range(len(pixels)):
        if not contacts.hit[i]:
            if x[i] < 0 or x[i] >= width or y[i] >= height or y[i] < -height:
                escaped_mass += int(mass[i])
                keep[i] = False
            continue
        if contacts.step[i] == 0:
            found, cx, cy = nearest_free_scalar(terrain, int(contacts.hit_x[i]), int(contacts.hit_y[i]),
                                                NO_FRESH)
            _move_to_cell_scalar(sb, i, found, cx, cy)
            continue
        pvx, pvy = float(vx[i]), float(vy[i])
        speed = math.sqrt(pvx * pvx + pvy * pvy)
        cell = int(contacts.hit_x[i]) + int(contacts.hit_y[i]) * width
        hit_material = int(terrain.material[cell])
        threshold = _prefer_scalar(float(materials.stickiness_column[material[i]]),
                                   float(materials.surface_stickiness_column[hit_material]))
        if terrain.cell_stickiness is not None:
            threshold = _prefer_scalar(threshold, float(terrain.cell_stickiness[cell]))
        place_x, place_y, contact = _contact_point_scalar(
            int(contacts.prev_x[i]), int(contacts.prev_y[i]), float(pixels.prev_x[i]),
            float(pixels.prev_y[i]), float(x[i]), float(y[i]), speed, sb.gravity)
        if contact < threshold or not sb.bounce_enabled:
            stickers.append(i)
            keep[i] = False
            continue
        nx, ny, degenerate = normal_scalar(terrain.material, width, height, int(contacts.hit_x[i]),
                                           int(contacts.hit_y[i]), sb.normal_radius, sb.normal_window)
        if degenerate and speed > 0:
            nx, ny = -pvx / speed, -pvy / speed
        dot = pvx * nx + pvy * ny
        if dot < 0:
            pvx, pvy = pvx - 2.0 * dot * nx, pvy - 2.0 * dot * ny
        bounciness = _prefer_scalar(float(materials.bounciness_column[material[i]]),
                                    float(materials.surface_bounciness_column[hit_material]))
        if terrain.cell_bounciness is not None:
            bounciness = _prefer_scalar(bounciness, float(terrain.cell_bounciness[cell]))
        factor = (contact / speed if speed > 0 else 0.0) * bounciness
        vx[i] = pvx * factor
        vy[i] = pvy * factor
        x[i] = place_x
        y[i] = place_y
    sb.ledger.escaped += escaped_mass
    if stickers:
        index = np.array(stickers, dtype=np.int64)
        left = deposit_scalar(terrain, contacts.prev_x[index], contacts.prev_y[index],
                              mass[index], material[index], colour[index], written)
        for i, mass_left in zip(stickers, left.tolist()):
            if mass_left:
                keep[i] = True
                _keep_in_flight(sb, np.array([i]), np.array([mass_left]))
    if not keep.all():
        pixels.keep(keep)


def _move_to_cells(sb: Sandbox, rows: np.ndarray, found: np.ndarray, cell_x: np.ndarray,
                   cell_y: np.ndarray) -> None:
    """Put pixels ``rows`` at the centres of their found cells (previous position too).

    A pixel whose search found no cell waits: it stays at its previous position at
    rest (inside solid) and is searched for again next step; its mass stays in flight.
    """
    pixels = sb.pixels
    placed, waiting = rows[found], rows[~found]
    for name, value in (("x", cell_x[found] + 0.5), ("y", cell_y[found] + 0.5)):
        pixels.column(name)[placed] = value
        pixels.column("prev_" + name)[placed] = value
    for name in ("x", "y"):
        pixels.column(name)[waiting] = pixels.column("prev_" + name)[waiting]
    pixels.column("vx")[waiting] = 0.0
    pixels.column("vy")[waiting] = 0.0


def _move_to_cell_scalar(sb: Sandbox, i: int, found: bool, cell_x: int, cell_y: int) -> None:
    pixels = sb.pixels
    if not found:
        pixels.column("x")[i] = pixels.prev_x[i]
        pixels.column("y")[i] = pixels.prev_y[i]
        pixels.column("vx")[i] = 0.0
        pixels.column("vy")[i] = 0.0
        return
    for name, value in (("x", cell_x + 0.5), ("y", cell_y + 0.5)):
        pixels.column(name)[i] = value
        pixels.column("prev_" + name)[i] = value


def unbury(sb: Sandbox, first: int = 0, fresh: np.ndarray | None = None) -> None:
    """Move every moving pixel from index ``first`` on that sits inside solid to the nearest
    free cell it can reach (``engine.deposit.nearest_free``), keeping its velocity.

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
    pixels, terrain = sb.pixels, sb.terrain
    if len(pixels) <= first:
        return
    cx = np.floor(pixels.x[first:]).astype(np.int64)
    cy = np.floor(pixels.y[first:]).astype(np.int64)
    buried = np.flatnonzero(terrain.are_solid(cx, cy))
    if len(buried) == 0:
        return
    rows = buried + first
    # A waiting pixel stays where it is: its previous position is its position.
    pixels.column("prev_x")[rows] = pixels.x[rows]
    pixels.column("prev_y")[rows] = pixels.y[rows]
    if sb.kernels == "vector":
        _move_to_cells(sb, rows, *nearest_free(terrain, cx[buried], cy[buried], fresh))
        return
    for row, i in zip(rows.tolist(), buried.tolist()):
        _move_to_cell_scalar(sb, row, *nearest_free_scalar(terrain, int(cx[i]), int(cy[i]), fresh))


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
    """Carve one explosion now and emit its explosion event; returns debris pixels launched.

    The one path every blast takes (``Sandbox.explode``, the queue, chain reactions).
    """
    kernel = carve if sb.kernels == "vector" else carve_scalar
    debris = kernel(sb.terrain, sb.materials.strength_column, x, y, radius,
                    sb.destruction_resolution, sb.rng, debris_speed, upward=sb.debris == "ejecta")
    first = len(sb.pixels)
    sb.pixels.add(debris.x, debris.y, debris.vx, debris.vy, debris.material, debris.colour, debris.mass)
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
    return len(debris)


# -------------------------------------------------------------------- settle
# In the detonation set (after detonate): reactions to explosions, which run after that
# set, see the terrain settled.
@system(phase=Phase.EXPLODE, reads=("materials",), writes=("terrain", "pixels", "ledger"),
        after=(DETONATION, EXPLOSION_REACTIONS))
def settle(sb: Sandbox) -> None:
    """One settling pass over the dirty chunks (nothing when none is dirty)."""
    terrain = sb.terrain
    if not terrain.track_settle or not terrain.settle_dirty:
        return
    chunks = np.array(sorted(terrain.settle_dirty), dtype=np.int64)
    terrain.settle_dirty.clear()
    chunks = chunks[terrain.loose_per_chunk[chunks] > 0]  # nothing can move in a chunk without loose cells
    if len(chunks) == 0:
        return
    sources, targets = settle_pass(sb, terrain, chunks)
    if len(sources) == 0:
        return
    ids = terrain.material[sources]
    colours = terrain.colour[sources]
    none = np.zeros(len(sources), dtype=bool)
    terrain.write(np.concatenate((sources, targets)), np.concatenate((np.zeros_like(ids), ids)),
                  np.concatenate((np.zeros_like(colours), colours)),
                  loose=np.concatenate((none, ~none)))
    # A pixel in flight may sit in a cell that just filled: it leaves through the
    # topple targets (air a moment ago) and air, never through older solid.
    unbury(sb, fresh=np.unique(targets))


PHYSICS_SYSTEMS = (integrate, raycast_collide, stick_or_bounce, detonate, settle)


def physics_plugin(sb: Sandbox) -> None:
    """Register the core physics systems."""
    for fn in PHYSICS_SYSTEMS:
        sb.add_system(fn)
