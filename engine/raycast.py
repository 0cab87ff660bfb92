"""Bresenham raycasts between a pixel's previous and current cell (the seed's Step 3).

Two twins that must agree exactly on every input:

* :func:`raycast_first_hit_scalar` is the seed's ``rayCast`` as written, one ray
  at a time in plain Python, scanning from start to end;
* :func:`raycast_first_hit` does many rays at once with numpy.  It uses the closed
  form of the seed's incremental loop -- after ``k`` steps along the major axis the
  minor axis has stepped ``(den // 2 + k * numadd) // den`` times -- so every point
  of every ray is computed at once and the first solid point per ray is found with
  one reduction.  Rays whose bounding box holds no solid cell (asked of the
  terrain's coarse occupancy) are skipped: they cannot hit anything.

Cells outside the world are air, as in the seed's ``isPixelSolid``.  A hit reports
the first solid cell and the cell scanned just before it (the start cell itself
when the start is solid, ``step == 0``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from pixel_terrain.engine.compiled import twin

# Points generated at once; long rays are processed in batches below this size
# so a pixel at 10^6 px/s cannot allocate gigabytes.
_MAX_POINTS_PER_BATCH = 1 << 20


class Occupancy(Protocol):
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


def raycast_first_hit_scalar(material: np.ndarray, width: int, height: int,
                             start_x: int, start_y: int, last_x: int, last_y: int
                             ) -> tuple[int, int, int, int, int] | None:
    """The seed's ``rayCast``: ``(step, hit_x, hit_y, prev_x, prev_y)`` or None.

    ``material`` is the flat terrain material array (0 = air), index ``x + y*width``.
    """
    found = ray_first_hit(material, width, height, start_x, start_y, last_x, last_y)
    return None if found[0] < 0 else found


def ray_first_hit(material: np.ndarray, width: int, height: int, start_x: int, start_y: int,
                  last_x: int, last_y: int) -> tuple[int, int, int, int, int]:
    """The seed's ``rayCast`` loop as written; ``step == -1`` (and all -1) when nothing is hit.

    (A plain tuple either way, so that the compiled path can run this same code.)
    """
    deltax = abs(last_x - start_x)
    deltay = abs(last_y - start_y)
    x = start_x
    y = start_y
    if last_x >= start_x:
        xinc1 = xinc2 = 1
    else:
        xinc1 = xinc2 = -1
    if last_y >= start_y:
        yinc1 = yinc2 = 1
    else:
        yinc1 = yinc2 = -1
    if deltax >= deltay:
        xinc1 = 0
        yinc2 = 0
        den = deltax
        num = deltax // 2
        numadd = deltay
        numpixels = deltax
    else:
        xinc2 = 0
        yinc1 = 0
        den = deltay
        num = deltay // 2
        numadd = deltax
        numpixels = deltay
    prev_x = start_x
    prev_y = start_y
    for curpixel in range(numpixels + 1):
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
    return -1, -1, -1, -1, -1


@twin
def raycast_pixels_scalar(material: np.ndarray, width: int, height: int, from_x: np.ndarray,
                          from_y: np.ndarray, to_x: np.ndarray, to_y: np.ndarray, hit: np.ndarray,
                          step: np.ndarray, hit_x: np.ndarray, hit_y: np.ndarray,
                          prev_x: np.ndarray, prev_y: np.ndarray) -> None:
    """Batch twin: the seed's ray from the cell of ``(from_x, from_y)`` to the cell of
    ``(to_x, to_y)`` (float64 positions) for every pixel, written into the
    :class:`RayHits` columns ``hit`` ... ``prev_y`` (which start as False / -1)."""
    for i in range(len(from_x)):
        found = ray_first_hit(material, width, height, int(math.floor(from_x[i])),
                              int(math.floor(from_y[i])), int(math.floor(to_x[i])),
                              int(math.floor(to_y[i])))
        if found[0] >= 0:
            hit[i] = True
            step[i] = found[0]
            hit_x[i] = found[1]
            hit_y[i] = found[2]
            prev_x[i] = found[3]
            prev_y[i] = found[4]


def empty_hits(count: int) -> RayHits:
    """A :class:`RayHits` of ``count`` rays that hit nothing (to be filled in)."""
    return RayHits(hit=np.zeros(count, dtype=bool), step=np.full(count, -1, dtype=np.int64),
                   hit_x=np.full(count, -1, dtype=np.int64), hit_y=np.full(count, -1, dtype=np.int64),
                   prev_x=np.full(count, -1, dtype=np.int64), prev_y=np.full(count, -1, dtype=np.int64))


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


def _first_hits(material: np.ndarray, width: int, height: int, start_x: np.ndarray,
                start_y: np.ndarray, last_x: np.ndarray, last_y: np.ndarray,
                out: RayHits, rows: np.ndarray) -> None:
    ray, step, x, y = bresenham_points(start_x, start_y, last_x, last_y)
    inside = (x >= 0) & (x < width) & (y >= 0) & (y < height)
    solid = np.zeros(len(x), dtype=bool)
    solid[inside] = material[x[inside] + y[inside] * width] != 0
    hit_points = np.flatnonzero(solid)
    if len(hit_points) == 0:
        return
    # Points are in ray order then scan order, so the first solid point of a ray
    # is the first occurrence of its ray id among the solid points.
    hit_rays, first = np.unique(ray[hit_points], return_index=True)
    point = hit_points[first]
    k = step[point]
    previous = np.where(k > 0, point - 1, point)
    target = rows[hit_rays]
    out.hit[target] = True
    out.step[target] = k
    out.hit_x[target] = x[point]
    out.hit_y[target] = y[point]
    out.prev_x[target] = x[previous]
    out.prev_y[target] = y[previous]


def raycast_first_hit(material: np.ndarray, width: int, height: int,
                      start_x: np.ndarray, start_y: np.ndarray, last_x: np.ndarray,
                      last_y: np.ndarray, occupancy: Occupancy | None = None) -> RayHits:
    """Vectorised twin of :func:`raycast_first_hit_scalar` for many rays (int arrays)."""
    start_x = np.asarray(start_x, dtype=np.int64)
    start_y = np.asarray(start_y, dtype=np.int64)
    last_x = np.asarray(last_x, dtype=np.int64)
    last_y = np.asarray(last_y, dtype=np.int64)
    count = len(start_x)
    out = empty_hits(count)
    if count == 0:
        return out
    if occupancy is not None:
        # Broad phase: a ray lies inside the bounding box of its end points.
        candidates = np.flatnonzero(occupancy.any_solid_in_boxes(
            np.minimum(start_x, last_x), np.minimum(start_y, last_y),
            np.maximum(start_x, last_x), np.maximum(start_y, last_y)))
    else:
        candidates = np.arange(count)
    if len(candidates) == 0:
        return out
    lengths = ray_lengths(start_x[candidates], start_y[candidates], last_x[candidates], last_y[candidates])
    total = int(lengths.sum())
    if total <= _MAX_POINTS_PER_BATCH:
        batches = [candidates]
    else:
        # Cut the candidate list where the running point count crosses each batch size;
        # a single ray longer than a batch still goes alone.
        cut = np.searchsorted(np.cumsum(lengths), np.arange(_MAX_POINTS_PER_BATCH, total,
                                                            _MAX_POINTS_PER_BATCH), side="right")
        batches = [b for b in np.split(candidates, np.unique(cut)) if len(b)]
    for rows in batches:
        _first_hits(material, width, height, start_x[rows], start_y[rows], last_x[rows],
                    last_y[rows], out, rows)
    return out
