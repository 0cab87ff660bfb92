"""Explosions: carve a disc out of the terrain and launch it as debris (the seed's Steps 5 and 7).

A cell ``(i, j)`` is in the blast when its centre is strictly inside the radius:
``(i + 0.5 - x)² + (j + 0.5 - y)² < r²``.  Each solid cell in the blast draws one
uniform number (in row-major order); it stays when the number is below its
strength -- the cell's own override (``Terrain.cell_strength``) where set, else its
material's -- so strength 1.0 never moves.  The removed cells are grouped
by destruction block (``N×N`` cells aligned to the world grid) *and* material, so
mass is conserved per material, and each such group is split into its 4-connected
pieces (debris never joins cells across a surviving wall); groups are ordered by
(block, material, first cell), and each becomes one moving pixel of mass
``count``, placed at the centre of its first removed cell (always air now), with
the colour of that cell, moving away from the blast centre at
``debris_speed * (1 - d / r)`` where ``d`` is the distance of the group's centroid.
Directions are jittered by adding a random vector of up to ``jitter`` to the unit
direction; a group at the very centre gets a random direction.

With ``upward=True`` (the Sandbox default, ``debris="ejecta"``) a direction that points
down is mirrored up, every direction is tilted up by ``EJECTA_LIFT`` (then
normalised again) and the speed falls only to ``1 - EJECTA_FALLOFF`` of the
maximum at the rim: ejecta leave the crater and rain down around it.  The seed's
purely radial directions (``upward=False``) drive the lower half of the debris
straight back into the crater floor, where -- now that no pixel may be lost -- it
refills the crater it came from.

Only +, -, *, / and sqrt are used on floats, which IEEE 754 rounds exactly, so the
scalar twin (:func:`carve_scalar`, the seed's ``explode`` loop) and the numpy one
(:func:`carve`) agree bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any
from collections.abc import Callable

import numpy as np

from pixel_terrain.engine.kernels.compiled import twin
from pixel_terrain.engine.world.terrain import Terrain

DEFAULT_DEBRIS_SPEED = 800.0
DEFAULT_JITTER = 0.15
EJECTA_LIFT = 1.5
EJECTA_FALLOFF = 0.6
SCAN_CELLS = 1 << 20  # cells of the blast's box examined at once (bounds the scan's memory)


@dataclass(frozen=True, slots=True)
class Debris:
    """Moving pixels made by an explosion, one entry per (block, material) group."""

    x: np.ndarray
    y: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    material: np.ndarray
    colour: np.ndarray
    mass: np.ndarray

    def __len__(self) -> int:
        return len(self.x)


def _blast_box(terrain: Terrain, x: float, y: float, radius: float) -> tuple[int, int, int, int]:
    x0 = max(math.floor(x - radius), 0)
    y0 = max(math.floor(y - radius), 0)
    x1 = min(math.ceil(x + radius), terrain.width - 1)
    y1 = min(math.ceil(y + radius), terrain.height - 1)
    return x0, y0, x1, y1


def _unit_directions(dx: np.ndarray, dy: np.ndarray, dist: np.ndarray, jitter_x: np.ndarray,
                     jitter_y: np.ndarray, random_x: np.ndarray, random_y: np.ndarray,
                     upward: bool) -> tuple[np.ndarray, np.ndarray]:
    at_centre = dist == 0.0
    safe = np.where(at_centre, 1.0, dist)
    ux = np.where(at_centre, random_x, dx / safe) + jitter_x
    uy = np.where(at_centre, random_y, dy / safe) + jitter_y
    length = np.sqrt(ux * ux + uy * uy)
    degenerate = length == 0.0
    length = np.where(degenerate, 1.0, length)
    ux = np.where(degenerate, 0.0, ux / length)
    uy = np.where(degenerate, -1.0, uy / length)
    if upward:
        uy = -np.abs(uy) - EJECTA_LIFT
        length = np.sqrt(ux * ux + uy * uy)
        ux, uy = ux / length, uy / length
    return ux, uy


def _component_labels(removed: np.ndarray, key: np.ndarray, rx: np.ndarray, width: int) -> np.ndarray:
    """For removed cells (ascending flat indices), the first cell of the 4-connected
    component each belongs to among the removed cells of its own block and material."""
    label = removed.copy()
    n = len(removed)
    if n == 0:
        return label
    neighbours = []
    for offset, valid in ((-1, rx > 0), (1, rx < width - 1), (-width, None), (width, None)):
        target = removed + offset
        where = np.minimum(np.searchsorted(removed, target), n - 1)
        same = (removed[where] == target) & (key[where] == key)
        if valid is not None:
            same &= valid
        neighbours.append((np.flatnonzero(same), where[same]))
    while True:
        # Label propagation: a block holds at most 64 cells, so this ends within 64 rounds.
        before = label.copy()
        for rows, other in neighbours:
            np.minimum.at(label, rows, label[other])
        if np.array_equal(label, before):
            return label


def carve(terrain: Terrain, strength_column: np.ndarray, x: float, y: float, radius: float,
          resolution: int, rng: np.random.Generator, debris_speed: float = DEFAULT_DEBRIS_SPEED,
          jitter: float = DEFAULT_JITTER, upward: bool = True) -> Debris:
    """Remove the blast's cells from ``terrain`` and return the debris (numpy twin)."""
    x0, y0, x1, y1 = _blast_box(terrain, x, y, radius)
    if radius > 0 and x0 <= x1 and y0 <= y1:
        # Scan the box a band of rows at a time (row-major order, as the scalar twin):
        # temporaries stay bounded however big the box; only the candidates, the
        # solid cells in the blast, grow with the blast.
        columns = np.arange(x0, x1 + 1, dtype=np.int64)
        ddx = columns + 0.5 - x
        band = max(1, SCAN_CELLS // len(columns))
        found = []
        for top in range(y0, y1 + 1, band):
            rows = np.arange(top, min(top + band, y1 + 1), dtype=np.int64)
            ddy = rows + 0.5 - y
            flat = (rows * terrain.width)[:, None] + columns[None, :]
            in_blast = (ddx[None, :] * ddx[None, :] + (ddy * ddy)[:, None] < radius * radius) \
                & (terrain.material[flat] != 0)
            found.append(flat[in_blast])
        candidates = np.concatenate(found)
    else:
        candidates = np.zeros(0, dtype=np.int64)
    draws = rng.random(len(candidates))
    strength = strength_column[terrain.material[candidates]]
    if terrain.cell_strength is not None:
        own = terrain.cell_strength[candidates]
        strength = np.where(np.isnan(own), strength, own)  # float64: own converts exactly
    stays = draws < strength
    removed = candidates[~stays]
    material = terrain.material[removed]
    colour = terrain.colour[removed]
    terrain.write(removed, 0, 0)

    rx = removed % terrain.width
    ry = removed // terrain.width
    blocks_wide = -(-terrain.width // resolution)
    key = ((ry // resolution) * blocks_wide + rx // resolution) * 256 + material
    label = _component_labels(removed, key, rx, terrain.width)
    # Groups in (block, material, first cell) order; a group's label is its first cell.
    _, key_rank = np.unique(key, return_inverse=True)
    _, label_rank = np.unique(label, return_inverse=True)
    _, first, inverse, count = np.unique(key_rank.reshape(-1) * max(len(removed), 1) + label_rank.reshape(-1),
                                         return_index=True, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    groups = len(count)
    jitter_x = rng.uniform(-jitter, jitter, groups)
    jitter_y = rng.uniform(-jitter, jitter, groups)
    random_x = rng.uniform(-1.0, 1.0, groups)
    random_y = rng.uniform(-1.0, 1.0, groups)
    # Integer sums keep the centroid exact: centre = (2*sum + count) / (2*count).
    sum_x = np.zeros(groups, dtype=np.int64)
    sum_y = np.zeros(groups, dtype=np.int64)
    np.add.at(sum_x, inverse, rx)
    np.add.at(sum_y, inverse, ry)
    centroid_x = (2 * sum_x + count) / (2 * count)
    centroid_y = (2 * sum_y + count) / (2 * count)
    dx = centroid_x - x
    dy = centroid_y - y
    dist = np.sqrt(dx * dx + dy * dy)
    ux, uy = _unit_directions(dx, dy, dist, jitter_x, jitter_y, random_x, random_y, upward)
    falloff = EJECTA_FALLOFF if upward else 1.0
    speed = debris_speed * (1.0 - falloff * (dist / radius)) if groups else np.zeros(0)
    first_cell = removed[first]
    return Debris(x=(first_cell % terrain.width) + 0.5, y=(first_cell // terrain.width) + 0.5,
                  vx=ux * speed, vy=uy * speed, material=material[first], colour=colour[first],
                  mass=count.astype(np.int64))


def carve_scalar(terrain: Terrain, strength_column: np.ndarray, x: float, y: float, radius: float,
                 resolution: int, rng: np.random.Generator, debris_speed: float = DEFAULT_DEBRIS_SPEED,
                 jitter: float = DEFAULT_JITTER, upward: bool = True,
                 kernel_of: Callable[[Callable[..., Any]], Callable[..., Any]] | None = None) -> Debris:
    """The seed's ``explode`` loop, one cell at a time; same result as :func:`carve`.

    The loops are the twins :func:`blast_cells_scalar`, :func:`remove_cells_scalar` and
    :func:`debris_motion_scalar`; the random numbers are drawn between them, as
    :func:`carve` draws them.  ``kernel_of`` maps each twin to the function that runs
    it (the compiled path passes ``engine.kernels.compiled.compiled``); by default they run as
    plain Python.
    """
    run = kernel_of if kernel_of is not None else (lambda fn: fn)
    width = terrain.width
    x0, y0, x1, y1 = _blast_box(terrain, x, y, radius)
    candidates = run(blast_cells_scalar)(terrain.material, width, x0, y0, x1, y1, x, y, radius)
    draws = rng.random(len(candidates))
    cell_strength = terrain.cell_strength
    (removed, removed_material, removed_colour, first_cell, group_material, group_colour, count,
     sum_x, sum_y) = run(remove_cells_scalar)(terrain.material, terrain.colour, width, candidates, draws,
                                       strength_column, _NO_STRENGTH if cell_strength is None
                                       else cell_strength, resolution)
    terrain.record_written(removed, removed_material, old_colour=removed_colour)
    groups = len(count)
    jitter_x = rng.uniform(-jitter, jitter, groups)
    jitter_y = rng.uniform(-jitter, jitter, groups)
    random_x = rng.uniform(-1.0, 1.0, groups)
    random_y = rng.uniform(-1.0, 1.0, groups)
    vx, vy = run(debris_motion_scalar)(count, sum_x, sum_y, x, y, radius, debris_speed, jitter_x,
                                       jitter_y, random_x, random_y, upward)
    return Debris(x=(first_cell % width) + 0.5, y=(first_cell // width) + 0.5, vx=vx, vy=vy,
                  material=group_material, colour=group_colour, mass=count)


_NO_STRENGTH = np.zeros(0, dtype=np.float32)


@twin
def blast_cells_scalar(material: np.ndarray, width: int, x0: int, y0: int, x1: int, y1: int,
                       x: float, y: float, radius: float) -> np.ndarray:
    """Flat indices of the solid cells whose centre is strictly inside the blast (row-major)."""
    found = np.empty(max(x1 - x0 + 1, 0) * max(y1 - y0 + 1, 0), dtype=np.int64)
    count = 0
    if radius > 0:
        for y_pos in range(y0, y1 + 1):
            for x_pos in range(x0, x1 + 1):
                ddx = x_pos + 0.5 - x
                ddy = y_pos + 0.5 - y
                if ddx * ddx + ddy * ddy < radius * radius and material[x_pos + y_pos * width] != 0:
                    found[count] = x_pos + y_pos * width
                    count += 1
    return found[:count]


def _find_sorted(values: np.ndarray, n: int, value: int) -> int:
    """Index of ``value`` in the ascending ``values[:n]``, or -1 (a plain binary search)."""
    lo = 0
    hi = n
    while lo < hi:
        mid = (lo + hi) // 2
        if values[mid] < value:
            lo = mid + 1
        else:
            hi = mid
    return lo if lo < n and values[lo] == value else -1


def _root(parent: np.ndarray, k: int) -> int:
    """Union-find root of ``k`` (with path halving)."""
    while parent[k] != k:
        parent[k] = parent[parent[k]]
        k = parent[k]
    return k


@twin
def remove_cells_scalar(material: np.ndarray, colour: np.ndarray, width: int, candidates: np.ndarray,
                        draws: np.ndarray, strength_column: np.ndarray, cell_strength: np.ndarray,
                        resolution: int) -> tuple[np.ndarray, ...]:
    """Remove each candidate whose draw is not below its strength (air written in place)
    and group the removed cells by (destruction block, material) and 4-connected piece,
    groups in (key, first cell) order.

    Returns ``(removed, removed_material, removed_colour, first_cell, material, colour,
    count, sum_x, sum_y)``: the removed cells and what they held, then per group its first removed
    cell (in row-major order), that cell's material and colour, its cell count and the
    sums of its cells' x and y.  An empty ``cell_strength`` means no per-cell overrides.
    """
    blocks_wide = -(-width // resolution)
    total = len(candidates)
    removed = np.empty(total, dtype=np.int64)
    removed_material = np.empty(total, dtype=np.uint8)
    removed_colour = np.empty(total, dtype=np.uint32)
    keys = np.empty(total, dtype=np.int64)
    n = 0
    for k in range(total):
        cell = candidates[k]
        kind = material[cell]
        strength = strength_column[kind]
        if len(cell_strength) > 0:
            own = float(cell_strength[cell])  # float32 widened: compared in float64, as numpy does
            if not math.isnan(own):
                strength = own
        if draws[k] < strength:
            continue
        cx = cell % width
        cy = cell // width
        removed[n] = cell
        removed_material[n] = kind
        removed_colour[n] = colour[cell]
        keys[n] = ((cy // resolution) * blocks_wide + cx // resolution) * 256 + kind
        n += 1
    for k in range(n):
        material[removed[k]] = 0
        colour[removed[k]] = 0
    # Split each (block, material) group into its 4-connected pieces: union-find over
    # the removed cells (ascending), each root the piece's first cell.
    parent = np.arange(n)
    for k in range(n):
        cell = removed[k]
        for step in range(2):
            if step == 0:
                if cell % width == width - 1:
                    continue
                neighbour = cell + 1
            else:
                neighbour = cell + width
            j = _find_sorted(removed, n, neighbour)
            if j < 0 or keys[j] != keys[k]:
                continue
            a = _root(parent, k)
            b = _root(parent, j)
            if a != b:
                if a < b:
                    parent[b] = a
                else:
                    parent[a] = b
    label = np.empty(n, dtype=np.int64)
    for k in range(n):
        label[k] = _root(parent, k)
    # Pieces in (key, first cell) order, cells in ascending order within a piece: two
    # stable sorts (label indices grow with the cell, as the removed cells do).
    by_label = np.argsort(label, kind="mergesort")
    order = by_label[np.argsort(keys[:n][by_label], kind="mergesort")]
    groups = 0
    for k in range(n):
        if k == 0 or label[order[k]] != label[order[k - 1]]:
            groups += 1
    first_cell = np.empty(groups, dtype=np.int64)
    group_material = np.empty(groups, dtype=np.uint8)
    group_colour = np.empty(groups, dtype=np.uint32)
    count = np.zeros(groups, dtype=np.int64)
    sum_x = np.zeros(groups, dtype=np.int64)
    sum_y = np.zeros(groups, dtype=np.int64)
    g = -1
    for k in range(n):
        j = order[k]
        if k == 0 or label[j] != label[order[k - 1]]:
            g += 1
            first_cell[g] = removed[j]
            group_material[g] = removed_material[j]
            group_colour[g] = removed_colour[j]
        count[g] += 1
        sum_x[g] += removed[j] % width
        sum_y[g] += removed[j] // width
    return (removed[:n], removed_material[:n], removed_colour[:n], first_cell, group_material, group_colour, count,
            sum_x, sum_y)


@twin
def debris_motion_scalar(count: np.ndarray, sum_x: np.ndarray, sum_y: np.ndarray, x: float, y: float,
                         radius: float, debris_speed: float, jitter_x: np.ndarray,
                         jitter_y: np.ndarray, random_x: np.ndarray, random_y: np.ndarray,
                         upward: bool) -> tuple[np.ndarray, np.ndarray]:
    """Each group's velocity, one group at a time (the rule in the module docstring)."""
    groups = len(count)
    vx = np.empty(groups, dtype=np.float64)
    vy = np.empty(groups, dtype=np.float64)
    for g in range(groups):
        mass = count[g]
        # Integer sums keep the centroid exact: centre = (2*sum + count) / (2*count).
        dx = (2 * sum_x[g] + mass) / (2 * mass) - x
        dy = (2 * sum_y[g] + mass) / (2 * mass) - y
        dist = math.sqrt(dx * dx + dy * dy)
        if dist == 0.0:
            ux = random_x[g] + jitter_x[g]
            uy = random_y[g] + jitter_y[g]
        else:
            ux = dx / dist + jitter_x[g]
            uy = dy / dist + jitter_y[g]
        length = math.sqrt(ux * ux + uy * uy)
        if length == 0.0:
            ux = 0.0
            uy = -1.0
        else:
            ux = ux / length
            uy = uy / length
        if upward:
            uy = -abs(uy) - EJECTA_LIFT
            length = math.sqrt(ux * ux + uy * uy)
            ux = ux / length
            uy = uy / length
        speed = debris_speed * (1.0 - (EJECTA_FALLOFF if upward else 1.0) * (dist / radius))
        vx[g] = ux * speed
        vy[g] = uy * speed
    return vx, vy
