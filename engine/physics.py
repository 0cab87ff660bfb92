"""The core physics systems: integrate, raycast collision, stick or bounce, explosions.

Each system is a plain function over the Sandbox with its phase and access declared
beside it.  Every system has two bodies chosen by ``sandbox.kernels``: ``"vector"``
(numpy over all pixels at once) and ``"scalar"`` (the seed's algorithm one pixel at
a time, the reference the tests and benchmarks compare against).  Both consume the
random generator identically and give bit-identical states.

Rules this module owns (see also ``engine.deposit`` and ``engine.carve``):

* integration is semi-implicit Euler: ``v += g*dt`` then ``p += v*dt``;
* the ray runs from the cell of the previous position to the cell of the new one;
* a hit slower than its stickiness threshold deposits its mass at the last empty
  cell; a faster one is put at that cell, reflected about the surface normal at the
  hit cell and scaled by its bounciness (a degenerate normal is replaced by the
  reverse of the velocity);
* the threshold and the bounciness of a hit are, first found wins: the hit cell's
  per-cell override (``Terrain.cell_stickiness`` / ``cell_bounciness``), the hit
  cell's material's ``surface_stickiness`` / ``surface_bounciness``, the moving
  pixel's material's ``stickiness`` / ``bounciness`` (NaN / None = not set);
* a pixel whose ray starts inside solid (a waiting pixel, or terrain appeared under
  it) moves to the nearest air cell reachable from its cell through air alone, else
  waits at rest;
* a pixel that ends a step left of, right of or below the world, or more than one
  world height above it, has escaped;
* at the end of the respond phase no moving pixel is inside solid: any that a
  deposit buried is moved to the nearest free cell.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from pixel_terrain.engine.carve import carve, carve_scalar
from pixel_terrain.engine.deposit import deposit, deposit_scalar, nearest_free, nearest_free_scalar
from pixel_terrain.engine.normals import normal_scalar, normals
from pixel_terrain.engine.raycast import RayHits, raycast_first_hit, raycast_first_hit_scalar
from pixel_terrain.engine.schedule import Phase, system

if TYPE_CHECKING:
    from pixel_terrain.engine.sandbox import Sandbox


# A pixel whose ray starts inside solid has no known way out but through air.
NO_FRESH = np.zeros(0, dtype=np.int64)


# ------------------------------------------------------------------ integrate
@system(phase=Phase.INTEGRATE, reads=("clock", "gravity"), writes=("pixels",))
def integrate(sb: Sandbox) -> None:
    """Semi-implicit Euler step of every moving pixel under gravity."""
    pixels = sb.pixels
    if len(pixels) == 0:
        return
    dt, gravity = sb.dt, sb.gravity
    if sb.kernels == "vector":
        # Every column written here is rewritten whole, from the old values into
        # fresh buffers: a step's undo snapshot (engine.transaction) then costs no copy.
        x, y, vx, old_vy = pixels.x, pixels.y, pixels.vx, pixels.vy
        np.copyto(pixels.fresh_column("prev_x"), x)
        np.copyto(pixels.fresh_column("prev_y"), y)
        vy = np.add(old_vy, gravity * dt, out=pixels.fresh_column("vy"))
        np.add(x, vx * dt, out=pixels.fresh_column("x"))
        np.add(y, vy * dt, out=pixels.fresh_column("y"))
        return
    x, y = pixels.column("x"), pixels.column("y")
    vx, vy = pixels.column("vx"), pixels.column("vy")
    pixels.column("prev_x")[:] = x
    pixels.column("prev_y")[:] = y
    for i in range(len(pixels)):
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
    threshold = _prefer(materials.stickiness_column[material[hits]],
                        materials.surface_stickiness_column[hit_material])
    if terrain.cell_stickiness is not None:
        threshold = _prefer(threshold, terrain.cell_stickiness[hit_cells])
    # A scene without the "bounce" effect sticks every hit.
    stick_hit = (speed[hits] < threshold) | (not sb.bounce_enabled)
    sticks = np.zeros(len(pixels), dtype=bool)
    sticks[hits[stick_hit]] = True
    bounce_hit = ~stick_hit
    bounces = hits[bounce_hit]
    if len(bounces):
        nx, ny, degenerate = normals(terrain.material, terrain.width, terrain.height,
                                     contacts.hit_x[bounces], contacts.hit_y[bounces], sb.normal_radius)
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
        vx[bounces] = rvx * bounciness
        vy[bounces] = rvy * bounciness
        x[bounces] = contacts.prev_x[bounces] + 0.5
        y[bounces] = contacts.prev_y[bounces] + 0.5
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
        if speed < threshold or not sb.bounce_enabled:
            stickers.append(i)
            keep[i] = False
            continue
        nx, ny, degenerate = normal_scalar(terrain.material, width, height, int(contacts.hit_x[i]),
                                           int(contacts.hit_y[i]), sb.normal_radius)
        if degenerate and speed > 0:
            nx, ny = -pvx / speed, -pvy / speed
        dot = pvx * nx + pvy * ny
        if dot < 0:
            pvx, pvy = pvx - 2.0 * dot * nx, pvy - 2.0 * dot * ny
        bounciness = _prefer_scalar(float(materials.bounciness_column[material[i]]),
                                    float(materials.surface_bounciness_column[hit_material]))
        if terrain.cell_bounciness is not None:
            bounciness = _prefer_scalar(bounciness, float(terrain.cell_bounciness[cell]))
        vx[i] = pvx * bounciness
        vy[i] = pvy * bounciness
        x[i] = int(contacts.prev_x[i]) + 0.5
        y[i] = int(contacts.prev_y[i]) + 0.5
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
    inside solid and it leaves as soon as air is reachable from its cell through air
    alone (``NO_FRESH``), so it never crosses solid to get out."""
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
@system(phase=Phase.EXPLODE, reads=("materials",), writes=("explosions", "terrain", "pixels", "rng"))
def detonate(sb: Sandbox) -> None:
    """Carve every queued explosion and launch its debris."""
    while sb.explosions:
        x, y, radius, debris_speed = sb.explosions.pop(0)
        blast(sb, x, y, radius, debris_speed)


def blast(sb: Sandbox, x: float, y: float, radius: float, debris_speed: float) -> int:
    """Carve one explosion now; returns the number of debris pixels launched."""
    kernel = carve if sb.kernels == "vector" else carve_scalar
    debris = kernel(sb.terrain, sb.materials.strength_column, x, y, radius,
                    sb.destruction_resolution, sb.rng, debris_speed, upward=sb.debris == "ejecta")
    first = len(sb.pixels)
    sb.pixels.add(debris.x, debris.y, debris.vx, debris.vy, debris.material, debris.colour, debris.mass)
    if first:
        # A pixel waiting inside solid that the blast opened up leaves at once.
        unbury(sb, 0, NO_FRESH)
    return len(debris)


PHYSICS_SYSTEMS = (integrate, raycast_collide, stick_or_bounce, detonate)


def physics_plugin(sb: Sandbox) -> None:
    """Register the core physics systems."""
    for fn in PHYSICS_SYSTEMS:
        sb.add_system(fn)
