"""Raycasts between a pixel's previous and current cell (the seed's Step 3, made wall-safe).

The walk is the seed's Bresenham line, scanned from start to end, with two changes
that both twins make identically:

* **Clipping.**  Only the part of the line inside the world box is walked: cells
  outside the world are air, so nothing can be hit there, and a straight line
  enters the box once.  The first and last in-world steps come in closed form from
  the walk's own arithmetic (after ``k`` steps along the major axis the minor axis
  has stepped ``(den // 2 + k * numadd) // den`` times), so a ray's cost follows its
  in-world length, never its full length (a pixel at 10^6 px/s costs one world).
* **Corner safety** (``corner_safe=True``, the default; ``Sandbox(traversal=
  "corner-safe")``).  The seed's 8-connected walk steps diagonally between two
  solid cells that touch only at a corner, so a 1-px 45° line leaks.  A diagonal
  step whose two side cells are both solid is a hit: the hit cell is the side cell
  reached by the major-axis move, the previous cell is the air cell before the step.
  The walk then never leaves the 4-connected air region it starts in.
  ``corner_safe=False`` (``traversal="bresenham"``) is the seed's walk.

Two twins that must agree exactly on every input:

* :func:`raycast_first_hit_scalar` is the seed's ``rayCast`` loop, one ray at a
  time in plain Python (plain ints, numba-compatible), started at the first
  in-world step;
* :func:`raycast_first_hit` does many rays at once with numpy: every in-world
  point of every ray is computed at once and the first event per ray found with
  one reduction.  Rays whose clipped bounding box holds no solid cell (asked of
  the terrain's coarse occupancy) are skipped: they cannot hit anything.

A hit reports the first solid cell and the cell scanned just before it (the start
cell itself when the start is solid, ``step == 0``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from pixel_terrain.engine.kernels.columns import HitColumns, RayColumns
from pixel_terrain.engine.kernels.compiled import leaf, parallel_twin, prange
from pixel_terrain.engine.world.terrain import box_has_solid

# Points generated at once; long rays are processed in batches below this size
# so a pixel at 10^6 px/s cannot allocate gigabytes.
_MAX_POINTS_PER_BATCH = 1 << 20


class Occupancy(Protocol):
    def first_solid_row(self) -> int: ...

    def any_solid_in_boxes(self, x0: np.ndarray, y0: np.ndarray, x1: np.ndarray,
                           y1: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True, slots=True)
class RayHits:
    """Result of a batch of raycasts; every array has one entry per ray.

    ``hit`` is bool; where it is False the other columns are -1.
    ``step`` is the index of the hit point along the ray (0 = the start cell).
    """

    hit: np.ndarray
    step: np.ndarray
    hit_x: np.ndarray
    hit_y: np.ndarray
    prev_x: np.ndarray
    prev_y: np.ndarray

    def subset(self, rows: np.ndarray) -> RayHits:
        """The rays ``rows`` (copies)."""
        return RayHits(self.hit[rows], self.step[rows], self.hit_x[rows], self.hit_y[rows], self.prev_x[rows],
                       self.prev_y[rows])


def clip_steps_scalar(major_start: int, major_step: int, major_size: int, minor_start: int,
                      minor_step: int, minor_size: int, den: int, numadd: int) -> tuple[int, int]:
    """First and last step ``k`` in ``0..den`` whose point lies inside the world box.

    The point after ``k`` steps is ``major_start + major_step * k`` on the major axis
    and ``minor_start + minor_step * m(k)`` on the minor one, ``m(k) = (den // 2 +
    k * numadd) // den`` (non-decreasing), so each axis allows one interval of ``k``.
    Returns ``first > last`` when the ray never enters the world.
    """
    if major_step > 0:
        first, last = -major_start, major_size - 1 - major_start
    else:
        first, last = major_start - major_size + 1, major_start
    # The minor axis: m(k) must lie in lo..hi.
    if minor_step > 0:
        lo, hi = -minor_start, minor_size - 1 - minor_start
    else:
        lo, hi = minor_start - minor_size + 1, minor_start
    half = den // 2
    if numadd == 0:
        if lo > 0 or hi < 0:
            return 1, 0
    else:
        if lo > 0:
            # smallest k with half + k*numadd >= lo*den
            need = -((half - lo * den) // numadd)
            if need > first:
                first = need
        # largest k with half + k*numadd < (hi+1)*den
        top = ((hi + 1) * den - half - 1) // numadd
        if top < last:
            last = top
    if first < 0:
        first = 0
    if last > den:
        last = den
    return first, last


@leaf
def raycast_first_hit_scalar(material: np.ndarray, width: int, height: int,
                             start_x: int, start_y: int, last_x: int, last_y: int,
                             corner_safe: bool = True) -> tuple[int, int, int, int, int] | None:
    """The seed's ``rayCast``: ``(step, hit_x, hit_y, prev_x, prev_y)`` or None.

    ``material`` is the flat terrain material array (0 = air), index ``x + y*width``.
    ``corner_safe`` makes a diagonal step between two solid side cells a hit (see the
    module docstring); False is the seed's 8-connected walk.
    """
    deltax = abs(last_x - start_x)
    deltay = abs(last_y - start_y)
    sign_x = 1 if last_x >= start_x else -1
    sign_y = 1 if last_y >= start_y else -1
    xinc1 = xinc2 = sign_x
    yinc1 = yinc2 = sign_y
    if deltax >= deltay:
        xinc1 = 0
        yinc2 = 0
        den = deltax
        numadd = deltay
        first, last = clip_steps_scalar(start_x, sign_x, width, start_y, sign_y, height, den, numadd)
    else:
        xinc2 = 0
        yinc1 = 0
        den = deltay
        numadd = deltax
        first, last = clip_steps_scalar(start_y, sign_y, height, start_x, sign_x, width, den, numadd)
    if first > last:
        return None
    # Jump to the first in-world step: the loop's state after `first` iterations.
    total = den // 2 + first * numadd
    minor = total // den if den > 0 else 0
    num = total - minor * den
    if deltax >= deltay:
        x = start_x + sign_x * first
        y = start_y + sign_y * minor
    else:
        x = start_x + sign_x * minor
        y = start_y + sign_y * first
    if first == 0:
        prev_x = start_x
        prev_y = start_y
    else:
        back = (den // 2 + (first - 1) * numadd) // den
        if deltax >= deltay:
            prev_x = start_x + sign_x * (first - 1)
            prev_y = start_y + sign_y * back
        else:
            prev_x = start_x + sign_x * back
            prev_y = start_y + sign_y * (first - 1)
    for curpixel in range(first, last + 1):
        # Both ends of a step past `first` are in the world, and so are its side cells.
        if corner_safe and curpixel > first and x != prev_x and y != prev_y \
                and material[x + prev_y * width] != 0 and material[prev_x + y * width] != 0:
            if deltax >= deltay:
                return curpixel, x, prev_y, prev_x, prev_y
            return curpixel, prev_x, y, prev_x, prev_y
        if 0 <= x < width and 0 <= y < height and material[x + y * width] != 0:
            return curpixel, x, y, prev_x, prev_y
        prev_x = x
        prev_y = y
        num += numadd
        if num >= den:
            num -= den
            x += xinc1
            y += yinc1
        x += xinc2
        y += yinc2
    return None


@parallel_twin
def raycast_pixels_scalar(material: np.ndarray, width: int, height: int, rays: RayColumns, corner_safe: bool,
                          occupancy: np.ndarray, top_row: int, out: HitColumns) -> None:
    """Batch twin: :func:`raycast_first_hit_scalar` from the cell of ``(from_x, from_y)``
    to the cell of ``(to_x, to_y)`` (float64 positions) for every ray, written into
    the :class:`RayHits` columns ``out.hit`` ... ``out.prev_y`` (every entry is written: a
    ray that hits nothing gets False and -1, so the columns may start uninitialised).

    ``occupancy`` is the terrain's :meth:`~Terrain.occupancy_table`, to skip rays whose
    bounding box (which holds the walk and its side cells) touches no solid block, as
    the numpy twin does, and ``top_row`` (a row no solid lies above,
    :meth:`~engine.world.terrain.Terrain.first_solid_row`) skips rays that stay above it
    before anything else; an empty ``(0, 0)`` table walks every ray, as the seed does
    (the scalar reference).  Either way the result is the same.
    """
    for i in prange(len(rays.from_x)):  # each ray alone: any thread count gives the same columns
        _raycast_pixel(material, width, height, rays, corner_safe, occupancy, top_row, out, i)


@leaf
def _raycast_pixel(material: np.ndarray, width: int, height: int, rays: RayColumns, corner_safe: bool,
                   occupancy: np.ndarray, top_row: int, out: HitColumns, i: int) -> None:
    """Ray ``i`` of :func:`raycast_pixels_scalar`: reads the terrain and entry ``i`` of
    ``rays``, writes entry ``i`` of ``out``.  (A helper rather than the loop body, as the
    integrator's pixel is: numba's parallel loop lost the writes to output arrays taken
    out of the column tuples before the loop; a leaf, so the call costs no reference counts.)"""
    broad_phase = occupancy.shape[0] > 0
    found = None
    if not (broad_phase and rays.from_y[i] < top_row and rays.to_y[i] < top_row):
        start_x = int(math.floor(rays.from_x[i]))
        start_y = int(math.floor(rays.from_y[i]))
        last_x = int(math.floor(rays.to_x[i]))
        last_y = int(math.floor(rays.to_y[i]))
        if not broad_phase or box_has_solid(occupancy, width, height, min(start_x, last_x),
                                            min(start_y, last_y), max(start_x, last_x),
                                            max(start_y, last_y)):
            found = raycast_first_hit_scalar(material, width, height, start_x, start_y, last_x,
                                             last_y, corner_safe)
    if found is None:
        out.hit[i] = False
        out.step[i] = -1
        out.hit_x[i] = -1
        out.hit_y[i] = -1
        out.prev_x[i] = -1
        out.prev_y[i] = -1
    else:
        k, cell_x, cell_y, before_x, before_y = found
        out.hit[i] = True
        out.step[i] = k
        out.hit_x[i] = cell_x
        out.hit_y[i] = cell_y
        out.prev_x[i] = before_x
        out.prev_y[i] = before_y


NO_BROAD_PHASE = np.zeros((0, 0), dtype=np.int64)


def hit_columns(hits: RayHits) -> HitColumns:
    """The columns of ``hits`` as the twins take them."""
    return HitColumns(hit=hits.hit, step=hits.step, hit_x=hits.hit_x, hit_y=hits.hit_y,
                      prev_x=hits.prev_x, prev_y=hits.prev_y)


def unfilled_hits(count: int) -> RayHits:
    """A :class:`RayHits` of ``count`` rays with uninitialised columns (for a twin that
    writes every entry)."""
    return RayHits(hit=np.empty(count, dtype=bool), step=np.empty(count, dtype=np.int64),
                   hit_x=np.empty(count, dtype=np.int64), hit_y=np.empty(count, dtype=np.int64),
                   prev_x=np.empty(count, dtype=np.int64), prev_y=np.empty(count, dtype=np.int64))


def empty_hits(count: int) -> RayHits:
    """A :class:`RayHits` of ``count`` rays that hit nothing (to be filled in)."""
    # The five int columns are the rows of one block: one allocation, not five.
    step, hit_x, hit_y, prev_x, prev_y = np.full((5, count), -1, dtype=np.int64)
    return RayHits(hit=np.zeros(count, dtype=bool), step=step, hit_x=hit_x, hit_y=hit_y, prev_x=prev_x,
                   prev_y=prev_y)


def ray_lengths(start_x: np.ndarray, start_y: np.ndarray, last_x: np.ndarray,
                last_y: np.ndarray) -> np.ndarray:
    """Points each ray scans: ``max(|dx|, |dy|) + 1`` (int64)."""
    return np.maximum(np.abs(last_x - start_x), np.abs(last_y - start_y)) + 1


def bresenham_points(start_x: np.ndarray, start_y: np.ndarray, last_x: np.ndarray,
                     last_y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every point of every ray, in scan order: ``(ray, step, x, y)`` int64 arrays."""
    start_x = np.asarray(start_x, dtype=np.int64)
    start_y = np.asarray(start_y, dtype=np.int64)
    last_x = np.asarray(last_x, dtype=np.int64)
    last_y = np.asarray(last_y, dtype=np.int64)
    delta_x = last_x - start_x
    delta_y = last_y - start_y
    abs_x = np.abs(delta_x)
    abs_y = np.abs(delta_y)
    step_x = np.where(delta_x >= 0, 1, -1)
    step_y = np.where(delta_y >= 0, 1, -1)
    x_major = abs_x >= abs_y
    den = np.where(x_major, abs_x, abs_y)
    numadd = np.where(x_major, abs_y, abs_x)
    lengths = den + 1
    total = int(lengths.sum())
    ray = np.repeat(np.arange(len(start_x), dtype=np.int64), lengths)
    first_point = np.cumsum(lengths) - lengths
    step = np.arange(total, dtype=np.int64) - np.repeat(first_point, lengths)
    den_r = den[ray]
    # Minor-axis steps taken after `step` iterations of the seed's loop.
    minor = (den_r // 2 + step * numadd[ray]) // np.maximum(den_r, 1)
    major_is_x = x_major[ray]
    x = start_x[ray] + step_x[ray] * np.where(major_is_x, step, minor)
    y = start_y[ray] + step_y[ray] * np.where(major_is_x, minor, step)
    return ray, step, x, y


class RayWork:
    """Points the vector twin has generated since ``reset`` (a deterministic work counter)."""

    def __init__(self) -> None:
        self.points = 0

    def reset(self) -> None:
        self.points = 0


WORK = RayWork()


@dataclass(frozen=True, slots=True)
class _Walk:
    """Per-ray constants of the seed's walk (int64 arrays, one entry per ray)."""

    start_x: np.ndarray
    start_y: np.ndarray
    sign_x: np.ndarray
    sign_y: np.ndarray
    x_major: np.ndarray
    den: np.ndarray
    numadd: np.ndarray

    def point(self, rows: np.ndarray, k: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(x, y, minor)`` after ``k`` steps of rays ``rows``."""
        den = self.den[rows]
        minor = (den // 2 + k * self.numadd[rows]) // np.maximum(den, 1)
        major_is_x = self.x_major[rows]
        x = self.start_x[rows] + self.sign_x[rows] * np.where(major_is_x, k, minor)
        y = self.start_y[rows] + self.sign_y[rows] * np.where(major_is_x, minor, k)
        return x, y, minor


def _walk(start_x: np.ndarray, start_y: np.ndarray, last_x: np.ndarray, last_y: np.ndarray) -> _Walk:
    abs_x = np.abs(last_x - start_x)
    abs_y = np.abs(last_y - start_y)
    x_major = abs_x >= abs_y
    return _Walk(start_x=start_x, start_y=start_y, sign_x=np.where(last_x >= start_x, 1, -1),
                 sign_y=np.where(last_y >= start_y, 1, -1), x_major=x_major,
                 den=np.where(x_major, abs_x, abs_y), numadd=np.where(x_major, abs_y, abs_x))


def clip_steps(walk: _Walk, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised :func:`clip_steps_scalar`: first and last in-world step of every ray."""
    xm = walk.x_major
    major_start = np.where(xm, walk.start_x, walk.start_y)
    major_step = np.where(xm, walk.sign_x, walk.sign_y)
    major_size = np.where(xm, width, height)
    minor_start = np.where(xm, walk.start_y, walk.start_x)
    minor_step = np.where(xm, walk.sign_y, walk.sign_x)
    minor_size = np.where(xm, height, width)
    first = np.where(major_step > 0, -major_start, major_start - major_size + 1)
    last = np.where(major_step > 0, major_size - 1 - major_start, major_start)
    lo = np.where(minor_step > 0, -minor_start, minor_start - minor_size + 1)
    hi = np.where(minor_step > 0, minor_size - 1 - minor_start, minor_start)
    den, numadd = walk.den, walk.numadd
    half = den // 2
    flat = numadd == 0
    safe = np.where(flat, 1, numadd)
    need = np.where(lo > 0, -((half - lo * den) // safe), first)
    top = ((hi + 1) * den - half - 1) // safe
    first = np.where(flat, first, np.maximum(first, need))
    last = np.where(flat, last, np.minimum(last, top))
    never = flat & ((lo > 0) | (hi < 0))
    first = np.maximum(first, 0)
    last = np.where(never, -1, np.minimum(last, den))
    return first, last


def clipped_lengths(width: int, height: int, start_x: np.ndarray, start_y: np.ndarray,
                    last_x: np.ndarray, last_y: np.ndarray) -> np.ndarray:
    """Points each ray's walk visits inside the world (0 when it never enters)."""
    arrays = [np.asarray(a, dtype=np.int64) for a in (start_x, start_y, last_x, last_y)]
    first, last = clip_steps(_walk(*arrays), width, height)
    return np.maximum(last - first + 1, 0)


# Hits found by the walks, compact: (rays, step, hit_x, hit_y, prev_x, prev_y), int64
# arrays of one entry per ray that hit, ``rays`` indexing the rays walked (ascending).
_Found = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def _first_hits(material: np.ndarray, width: int, walk: _Walk, first: np.ndarray,
                last: np.ndarray, corner_safe: bool, rows: np.ndarray) -> _Found | None:
    lengths = last[rows] - first[rows] + 1
    total = int(lengths.sum())
    WORK.points += total
    local = np.repeat(np.arange(len(rows), dtype=np.int64), lengths)
    ray = rows[local]
    begin = np.cumsum(lengths) - lengths
    k = first[ray] + np.arange(total, dtype=np.int64) - np.repeat(begin, lengths)
    x, y, minor = walk.point(ray, k)
    # Every point from `first` to `last` is inside the world.
    event = material[x + y * width] != 0
    hit_x, hit_y = x, y
    if corner_safe and total > 1:
        # A step k > first starts at the point before it in this array (of its ray):
        # the diagonal ones are those where the minor axis moves.
        diagonal = minor[1:] != minor[:-1]
        diagonal &= local[1:] == local[:-1]
        after = np.flatnonzero(diagonal)
        before = after
        after = after + 1
        major_is_x = walk.x_major[ray[after]]
        # Side cells: the major-axis move first, then the minor-axis one.
        side_x = np.where(major_is_x, x[after], x[before])
        side_y = np.where(major_is_x, y[before], y[after])
        other_x = np.where(major_is_x, x[before], x[after])
        other_y = np.where(major_is_x, y[after], y[before])
        pinched = (material[side_x + side_y * width] != 0) & (material[other_x + other_y * width] != 0)
        blocked = after[pinched]
        event[blocked] = True
        hit_x, hit_y = x.copy(), y.copy()
        hit_x[blocked] = side_x[pinched]
        hit_y[blocked] = side_y[pinched]
    points = event.nonzero()[0]
    if len(points) == 0:
        return None
    # Points are in ray order then scan order, so the first event of a ray is the
    # first occurrence of its ray id among the event points.
    event_rays = ray[points]
    opens = np.empty(len(points), dtype=bool)
    opens[0] = True
    np.not_equal(event_rays[1:], event_rays[:-1], out=opens[1:])
    point = points[opens]
    hit_rays = event_rays[opens]
    step = k[point]
    # The cell before a hit is the point before it in this array, unless the hit is its
    # ray's first point: then the start cell itself (step 0), or the point before the
    # walk entered the world (clipped rays).
    ray_first = first[hit_rays]
    earlier = np.where(step > ray_first, point - 1, point)
    prev_x, prev_y = x[earlier], y[earlier]
    entered = np.flatnonzero((step == ray_first) & (ray_first > 0))
    if len(entered):
        prev_x[entered], prev_y[entered], _ = walk.point(hit_rays[entered], step[entered] - 1)
    return hit_rays, step, hit_x[point], hit_y[point], prev_x, prev_y


def raycast_first_hit(material: np.ndarray, width: int, height: int,
                      start_x: np.ndarray, start_y: np.ndarray, last_x: np.ndarray,
                      last_y: np.ndarray, occupancy: Occupancy | None = None,
                      corner_safe: bool = True) -> RayHits:
    """Vectorised twin of :func:`raycast_first_hit_scalar` for many rays (int arrays)."""
    start_x = np.asarray(start_x, dtype=np.int64)
    start_y = np.asarray(start_y, dtype=np.int64)
    last_x = np.asarray(last_x, dtype=np.int64)
    last_y = np.asarray(last_y, dtype=np.int64)
    out = empty_hits(len(start_x))
    found = first_hits(material, width, height, start_x, start_y, last_x, last_y, occupancy, corner_safe)
    if found is not None:
        fill_hits(out, found)
    return out


def fill_hits(out: RayHits, found: _Found, rows: np.ndarray | None = None) -> None:
    """Write compact hits into ``out`` (at ``rows[rays]`` when the rays were a subset)."""
    rays = found[0] if rows is None else rows[found[0]]
    out.hit[rays] = True
    for column, values in zip((out.step, out.hit_x, out.hit_y, out.prev_x, out.prev_y), found[1:]):
        column[rays] = values


def first_hits(material: np.ndarray, width: int, height: int, start_x: np.ndarray, start_y: np.ndarray,
               last_x: np.ndarray, last_y: np.ndarray, occupancy: Occupancy | None = None,
               corner_safe: bool = True) -> _Found | None:
    """:func:`raycast_first_hit` for int64 arrays, the rays that hit only (None: none did)."""
    count = len(start_x)
    if count == 0:
        return None
    if occupancy is None:
        return _cast(material, width, height, start_x, start_y, last_x, last_y, None, corner_safe)
    # A first broad phase on each ray's whole box, which holds its clipped walk and side
    # cells: the rays in open air (usually most) stop here, before any walk arithmetic.
    # Boxes wholly above the topmost block row holding solid need no look at all.
    bottom = np.maximum(start_y, last_y)
    low = (bottom >= occupancy.first_solid_row()).nonzero()[0]
    if len(low) == 0:
        return None
    if len(low) < count:
        sx, sy, lx, ly, bottom = start_x[low], start_y[low], last_x[low], last_y[low], bottom[low]
    else:
        sx, sy, lx, ly = start_x, start_y, last_x, last_y
    near = low[occupancy.any_solid_in_boxes(np.minimum(sx, lx), np.minimum(sy, ly), np.maximum(sx, lx), bottom)]
    if len(near) == count:
        return _cast(material, width, height, start_x, start_y, last_x, last_y, occupancy, corner_safe)
    if len(near) == 0:
        return None
    found = _cast(material, width, height, start_x[near], start_y[near], last_x[near], last_y[near],
                  occupancy, corner_safe)
    if found is None:
        return None
    return (near[found[0]],) + found[1:]


def _all_inside(width: int, height: int, start_x: np.ndarray, start_y: np.ndarray, last_x: np.ndarray,
                last_y: np.ndarray) -> bool:
    """Whether both ends of every ray (so every point of its walk) lie in the world."""
    return len(start_x) == 0 or (
        min(int(start_x.min()), int(last_x.min())) >= 0 and max(int(start_x.max()), int(last_x.max())) < width
        and min(int(start_y.min()), int(last_y.min())) >= 0
        and max(int(start_y.max()), int(last_y.max())) < height)


def _cast(material: np.ndarray, width: int, height: int, start_x: np.ndarray, start_y: np.ndarray,
          last_x: np.ndarray, last_y: np.ndarray, occupancy: Occupancy | None, corner_safe: bool
          ) -> _Found | None:
    """The clipped walks of every ray (with the broad phase on clipped boxes): its hits."""
    walk = _walk(start_x, start_y, last_x, last_y)
    if _all_inside(width, height, start_x, start_y, last_x, last_y):
        # Every ray lies in the world: no walk is clipped, and the clipped boxes are the
        # whole boxes the caller's broad phase has already asked about.
        first, last = np.zeros(len(start_x), dtype=np.int64), walk.den
        candidates = np.arange(len(start_x))
        unclipped = True
    else:
        unclipped = False
        first, last = clip_steps(walk, width, height)
        candidates = np.flatnonzero(first <= last)
    if occupancy is not None and len(candidates) and not unclipped:
        # Broad phase: the clipped walk (and its side cells) lies inside the bounding
        # box of its first and last in-world points.
        x0, y0, _ = walk.point(candidates, first[candidates])
        x1, y1, _ = walk.point(candidates, last[candidates])
        candidates = candidates[occupancy.any_solid_in_boxes(
            np.minimum(x0, x1), np.minimum(y0, y1), np.maximum(x0, x1), np.maximum(y0, y1))]
    if len(candidates) == 0:
        return None
    lengths = last[candidates] - first[candidates] + 1
    total = int(lengths.sum())
    if total <= _MAX_POINTS_PER_BATCH:
        batches = [candidates]
    else:
        # Cut the candidate list where the running point count crosses each batch size;
        # a single ray longer than a batch still goes alone.
        cut = np.searchsorted(np.cumsum(lengths), np.arange(_MAX_POINTS_PER_BATCH, total,
                                                            _MAX_POINTS_PER_BATCH), side="right")
        batches = [b for b in np.split(candidates, np.unique(cut)) if len(b)]
    found = [hits for hits in (_first_hits(material, width, walk, first, last, corner_safe, rows)
                               for rows in batches) if hits is not None]
    if len(found) <= 1:
        return found[0] if found else None
    return tuple(np.concatenate(parts) for parts in zip(*found))  # type: ignore[return-value]
