"""Explosions: carve a crater out of the terrain and launch it as ejecta (the seed's Steps 5 and 7).

A cell ``(i, j)`` is in the blast when its centre is strictly inside the radius:
``(i + 0.5 - x)² + (j + 0.5 - y)² < r²``.

**Crater (hardness).**  The blast's intensity at distance ``d`` is ``1 - (d / r)²``
(1 at the centre, 0 at the radius); a solid cell is carved when the intensity at its
centre exceeds its strength, i.e. when ``d² < r² (1 - strength)``.  A material of
strength ``s`` thus loses a clean disc of radius ``r √(1 - s)``, whose area
``(1 - s) π r²`` is what the seed's chance rule removed on average: the same mass,
as a crater instead of a sponge.  Strength 0 (dirt, sand) carves the whole blast,
strength 1 (metal) never moves.  A cell's strength is its own override
(``Terrain.cell_strength``) where set; else its material's, except that rubble --
a loose cell, deposited debris -- has no cohesion and counts as 0 unless its
material is indestructible (strength 1).  ``hardness=False`` keeps the seed's rule:
each solid cell in the blast draws one uniform number (row-major order) and stays
when it is below its strength (a porous crater its own debris refills).

The removed cells are grouped by destruction block (``N×N`` cells aligned to the
world grid) *and* material, so mass is conserved per material, and each such group
is split into its 4-connected pieces (debris never joins cells across a surviving
wall); groups are ordered by (block, material, first cell), and each becomes one
moving pixel of mass ``count``, placed at the centre of its first removed cell
(always air now), with the colour of that cell.  ``d`` below is the distance of the
group's centroid from the blast centre, ``reach`` the largest ``d`` plus one cell.

**Ejecta** (``upward=True``, the Sandbox default ``debris="ejecta"``).  The surface
at the blast is read from the blast's own disc before carving: ``n`` is the unit
vector opposite the mean offset of the solid cells in the disc (the terrain normal
of :mod:`engine.kernels.normals` taken over the blast radius: up on flat ground,
sideways at a wall's face, diagonal at a corner, out of a tunnel's end), ``t`` the
tangent ``(-n_y, n_x)`` and ``spread`` the disc's air over its solid (1 on flat
ground, less in a hollow, more on a peak; at most ``CURTAIN_MAX_SPREAD``).  A group at
``along`` (its offset along ``t``) and ``depth`` (below the surface line through the
centre, along ``-n``) leaves on its own side (``sign(along)``; a random side when 0)
in the direction ``side·spread·run·t + rise·n``, with ``run = max((1 -
CURTAIN_MARGIN)·reach - |along|, CURTAIN_MIN_RUN·reach)`` (its distance to a rim drawn
a little inside the crater) and ``rise = max(run, CURTAIN_CLEARANCE·depth)``: on flat
ground 45° from the surface -- the ejecta curtain -- steepened just enough for a deep
cell's path to meet the surface short of the rim instead of hitting the crater wall;
narrower in a hollow, wider on a peak.
Its speed is ``debris_speed·(1 - EJECTA_FALLOFF·d / r)``: inner material is fastest
and flies farthest; rim material is slowest and still lands outside the crater.
The vertical velocity then gains ``-gravity·(reach / speed) / 2``: lifted against
gravity over the time it takes to cross the crater, the path (not only its launch
line) clears the rim.  A blast whose solid lies all around it (the mean offset is
under ``BURIED_FRACTION·r``, or there is no solid) is *buried*: it has no surface to
open through, and its debris leaves radially (no lift).

**Radial** (``upward=False``, the seed's launch): away from the centre at
``debris_speed·(1 - d / r)``; a group at the very centre gets a random direction.
Either way the direction is jittered by adding a random vector of up to ``jitter``
to the unit direction (then normalised again).

Random numbers come from the blast's ``rng`` in a fixed order: the seed rule's
per-cell draws (only with ``hardness=False``), then per group ``jitter_x``,
``jitter_y``, ``random_x``, ``random_y``.  Only +, -, *, /, sqrt, comparisons and
integer sums are used on numbers, which IEEE 754 rounds exactly, so the scalar twin
(:func:`carve_scalar`, the seed's ``explode`` loop) and the numpy one
(:func:`carve`) agree bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any
from collections.abc import Callable

import numpy as np

from pixel_terrain.engine.kernels.compiled import leaf, twin
from pixel_terrain.engine.world.terrain import Terrain

DEFAULT_DEBRIS_SPEED = 800.0
DEFAULT_JITTER = 0.15
EJECTA_FALLOFF = 0.45     # speed at the blast radius is 1 - this of the centre's
CURTAIN_MIN_RUN = 0.02    # a rim cell's run is at least this part of the reach (keeps it above 0)
CURTAIN_MARGIN = 0.1      # paths aim inside a rim drawn this part of the reach within the crater
CURTAIN_CLEARANCE = 1.4   # rise over depth: a deep cell's path meets the surface 1/1.4 of the way to that rim
BURIED_FRACTION = 0.125   # mean solid offset below this part of r: the blast has no open side
CURTAIN_MAX_SPREAD = 3.0  # air over solid in the disc caps here (a curtain at most 71.6° off the normal)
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


def surface_from_sums(count: int, disc: int, sum_x: int, sum_y: int, x: float, y: float,
                      radius: float) -> tuple[float, float, float, bool]:
    """``(n_x, n_y, spread, buried)`` of a blast from the count and the integer coordinate
    sums of the solid cells in its disc and the number of its cells in the world: ``n``
    opposite their mean offset, or ``(0, -1)`` and buried when that offset is under
    ``BURIED_FRACTION * radius`` (or there is no solid); ``spread`` is air over solid in
    the disc, at most ``CURTAIN_MAX_SPREAD``."""
    if count == 0:
        return 0.0, -1.0, 0.0, True
    # Integer sums keep the mean exact: centre = (2*sum + count) / (2*count).
    mean_x = (2 * sum_x + count) / (2 * count) - x
    mean_y = (2 * sum_y + count) / (2 * count) - y
    length = math.sqrt(mean_x * mean_x + mean_y * mean_y)
    spread = (disc - count) / count
    if spread > CURTAIN_MAX_SPREAD:
        spread = CURTAIN_MAX_SPREAD
    if length == 0.0 or length < BURIED_FRACTION * radius:
        return 0.0, -1.0, spread, True
    return -mean_x / length, -mean_y / length, spread, False


def blast_surface(candidates: np.ndarray, disc: int, width: int, x: float, y: float,
                  radius: float) -> tuple[float, float, float, bool]:
    """Numpy twin of :func:`blast_surface_scalar`."""
    return surface_from_sums(len(candidates), disc, int((candidates % width).sum()),
                             int((candidates // width).sum()), x, y, radius)


def crater_reach(dist: np.ndarray) -> float:
    """The farthest group's distance from the blast centre, plus one cell."""
    return (float(dist.max()) if len(dist) else 0.0) + 1.0


def _directions(dx: np.ndarray, dy: np.ndarray, dist: np.ndarray, jitter_x: np.ndarray,
                jitter_y: np.ndarray, random_x: np.ndarray, random_y: np.ndarray, upward: bool,
                nx: float, ny: float, spread: float, buried: bool) -> tuple[np.ndarray, np.ndarray]:
    if upward and not buried:
        # The ejecta curtain (module docstring); run > 0 and t is normal to n, so the
        # length is at least run > 0.
        reach = crater_reach(dist)
        tx = -ny
        ty = nx
        along = dx * tx + dy * ty
        depth = -(dx * nx + dy * ny)
        side = np.where(along > 0.0, 1.0, np.where(along < 0.0, -1.0, np.where(random_x < 0.0, -1.0, 1.0)))
        run = reach * (1.0 - CURTAIN_MARGIN) - np.abs(along)
        least = CURTAIN_MIN_RUN * reach
        run = np.where(run > least, run, least)
        steep = CURTAIN_CLEARANCE * depth
        rise = np.where(steep > run, steep, run)
        ux = side * spread * run * tx + rise * nx
        uy = side * spread * run * ty + rise * ny
        length = np.sqrt(ux * ux + uy * uy)
        ux = ux / length + jitter_x
        uy = uy / length + jitter_y
    else:
        at_centre = dist == 0.0
        safe = np.where(at_centre, 1.0, dist)
        ux = np.where(at_centre, random_x, dx / safe) + jitter_x
        uy = np.where(at_centre, random_y, dy / safe) + jitter_y
    length = np.sqrt(ux * ux + uy * uy)
    degenerate = length == 0.0
    length = np.where(degenerate, 1.0, length)
    ux = np.where(degenerate, 0.0, ux / length)
    uy = np.where(degenerate, -1.0, uy / length)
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
          jitter: float = DEFAULT_JITTER, upward: bool = True, hardness: bool = True,
          gravity: float = 0.0) -> Debris:
    """Remove the blast's crater from ``terrain`` and return the debris (numpy twin)."""
    x0, y0, x1, y1 = _blast_box(terrain, x, y, radius)
    if radius > 0 and x0 <= x1 and y0 <= y1:
        # Scan the box a band of rows at a time (row-major order, as the scalar twin):
        # temporaries stay bounded however big the box; only the candidates, the
        # solid cells in the blast, grow with the blast.
        columns = np.arange(x0, x1 + 1, dtype=np.int64)
        ddx = columns + 0.5 - x
        band = max(1, SCAN_CELLS // len(columns))
        found = []
        disc = 0
        for top in range(y0, y1 + 1, band):
            rows = np.arange(top, min(top + band, y1 + 1), dtype=np.int64)
            ddy = rows + 0.5 - y
            flat = (rows * terrain.width)[:, None] + columns[None, :]
            in_disc = ddx[None, :] * ddx[None, :] + (ddy * ddy)[:, None] < radius * radius
            disc += int(np.count_nonzero(in_disc))
            found.append(flat[in_disc & (terrain.material[flat] != 0)])
        candidates = np.concatenate(found)
    else:
        candidates = np.zeros(0, dtype=np.int64)
        disc = 0
    nx, ny, spread, buried = blast_surface(candidates, disc, terrain.width, x, y, radius)
    strength = strength_column[terrain.material[candidates]]
    # Rubble (deposited, loose cells) has no cohesion; only the indestructible stays so.
    strength = np.where((terrain.loose[candidates] != 0) & (strength < 1.0), 0.0, strength)
    if terrain.cell_strength is not None:
        own = terrain.cell_strength[candidates]
        strength = np.where(np.isnan(own), strength, own)  # float64: own converts exactly
    if hardness:
        ddx = candidates % terrain.width + 0.5 - x
        ddy = candidates // terrain.width + 0.5 - y
        stays = ~(ddx * ddx + ddy * ddy < radius * radius * (1.0 - strength))
    else:
        stays = rng.random(len(candidates)) < strength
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
    ux, uy = _directions(dx, dy, dist, jitter_x, jitter_y, random_x, random_y, upward, nx, ny, spread, buried)
    falloff = EJECTA_FALLOFF if upward else 1.0
    speed = debris_speed * (1.0 - falloff * (dist / radius)) if groups else np.zeros(0)
    vy = uy * speed
    if upward and not buried and gravity != 0.0:
        # Lifted against gravity over the time it takes to cross the crater.
        moving = speed > 0.0
        vy = np.where(moving, vy - gravity * (crater_reach(dist) / np.where(moving, speed, 1.0)) * 0.5, vy)
    first_cell = removed[first]
    return Debris(x=(first_cell % terrain.width) + 0.5, y=(first_cell // terrain.width) + 0.5,
                  vx=ux * speed, vy=vy, material=material[first], colour=colour[first],
                  mass=count.astype(np.int64))


def carve_scalar(terrain: Terrain, strength_column: np.ndarray, x: float, y: float, radius: float,
                 resolution: int, rng: np.random.Generator, debris_speed: float = DEFAULT_DEBRIS_SPEED,
                 jitter: float = DEFAULT_JITTER, upward: bool = True, hardness: bool = True,
                 gravity: float = 0.0,
                 kernel_of: Callable[[Callable[..., Any]], Callable[..., Any]] | None = None) -> Debris:
    """The seed's ``explode`` loop, one cell at a time; same result as :func:`carve`.

    The loops are the twins :func:`blast_cells_scalar`, :func:`blast_surface_scalar`,
    :func:`remove_cells_scalar` and :func:`debris_motion_scalar`; the random numbers are drawn between them, as
    :func:`carve` draws them.  ``kernel_of`` maps each twin to the function that runs
    it (the compiled path passes ``engine.kernels.compiled.compiled``); by default they run as
    plain Python.
    """
    run = kernel_of if kernel_of is not None else (lambda fn: fn)
    width = terrain.width
    x0, y0, x1, y1 = _blast_box(terrain, x, y, radius)
    candidates, disc = run(blast_cells_scalar)(terrain.material, width, x0, y0, x1, y1, x, y, radius)
    nx, ny, spread, buried = run(blast_surface_scalar)(candidates, disc, width, x, y, radius)
    draws = _NO_DRAWS if hardness else rng.random(len(candidates))
    cell_strength = terrain.cell_strength
    with terrain.kernel_writes(candidates) as grid:  # (written, then recorded, uninterrupted; undone if it raises)
        (removed, removed_material, removed_colour, first_cell, group_material, group_colour, count,
         sum_x, sum_y) = run(remove_cells_scalar)(grid.material, grid.colour, grid.loose, width, candidates,
                                           draws, strength_column, _NO_STRENGTH if cell_strength is None
                                           else cell_strength, resolution, x, y, radius, hardness)
        terrain.record_written(removed, removed_material, old_colour=removed_colour)
    groups = len(count)
    jitter_x = rng.uniform(-jitter, jitter, groups)
    jitter_y = rng.uniform(-jitter, jitter, groups)
    random_x = rng.uniform(-1.0, 1.0, groups)
    random_y = rng.uniform(-1.0, 1.0, groups)
    vx, vy = run(debris_motion_scalar)(count, sum_x, sum_y, x, y, radius, debris_speed, jitter_x,
                                       jitter_y, random_x, random_y, upward, nx, ny, spread, buried,
                                       gravity)
    return Debris(x=(first_cell % width) + 0.5, y=(first_cell // width) + 0.5, vx=vx, vy=vy,
                  material=group_material, colour=group_colour, mass=count)


_NO_STRENGTH = np.zeros(0, dtype=np.float32)
_NO_DRAWS = np.zeros(0, dtype=np.float64)


@twin
def blast_cells_scalar(material: np.ndarray, width: int, x0: int, y0: int, x1: int, y1: int,
                       x: float, y: float, radius: float) -> tuple[np.ndarray, int]:
    """Flat indices of the solid cells whose centre is strictly inside the blast
    (row-major), and the number of the world's cells inside it, solid or not."""
    found = np.empty(max(x1 - x0 + 1, 0) * max(y1 - y0 + 1, 0), dtype=np.int64)
    count = 0
    disc = 0
    if radius > 0:
        for y_pos in range(y0, y1 + 1):
            for x_pos in range(x0, x1 + 1):
                ddx = x_pos + 0.5 - x
                ddy = y_pos + 0.5 - y
                if ddx * ddx + ddy * ddy < radius * radius:
                    disc += 1
                    if material[x_pos + y_pos * width] != 0:
                        found[count] = x_pos + y_pos * width
                        count += 1
    return found[:count], disc


@twin
def blast_surface_scalar(candidates: np.ndarray, disc: int, width: int, x: float, y: float,
                         radius: float) -> tuple[float, float, float, bool]:
    """``(n_x, n_y, spread, buried)``: the surface at the blast, from its disc's solid cells."""
    sum_x = 0
    sum_y = 0
    for k in range(len(candidates)):
        sum_x += candidates[k] % width
        sum_y += candidates[k] // width
    return surface_from_sums(len(candidates), disc, sum_x, sum_y, x, y, radius)


@leaf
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


@leaf
def _root(parent: np.ndarray, k: int) -> int:
    """Union-find root of ``k`` (with path halving)."""
    while parent[k] != k:
        parent[k] = parent[parent[k]]
        k = parent[k]
    return k


@twin
def remove_cells_scalar(material: np.ndarray, colour: np.ndarray, loose: np.ndarray, width: int,
                        candidates: np.ndarray,
                        draws: np.ndarray, strength_column: np.ndarray, cell_strength: np.ndarray,
                        resolution: int, x: float, y: float, radius: float,
                        hardness: bool) -> tuple[np.ndarray, ...]:
    """Remove each candidate the blast carves (air written in place): with ``hardness``
    each whose squared distance is below ``radius² (1 - strength)``, else each whose draw
    is not below its strength; then group the removed cells by (destruction block, material) and 4-connected piece,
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
        if loose[cell] != 0 and strength < 1.0:
            strength = 0.0
        if len(cell_strength) > 0:
            own = float(cell_strength[cell])  # float32 widened: compared in float64, as numpy does
            if not math.isnan(own):
                strength = own
        cx = cell % width
        cy = cell // width
        if hardness:
            ddx = cx + 0.5 - x
            ddy = cy + 0.5 - y
            if not ddx * ddx + ddy * ddy < radius * radius * (1.0 - strength):
                continue
        elif draws[k] < strength:
            continue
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
                         upward: bool, nx: float, ny: float, spread: float, buried: bool,
                         gravity: float) -> tuple[np.ndarray, np.ndarray]:
    """Each group's velocity, one group at a time (the rule in the module docstring)."""
    groups = len(count)
    vx = np.empty(groups, dtype=np.float64)
    vy = np.empty(groups, dtype=np.float64)
    dxs = np.empty(groups, dtype=np.float64)
    dys = np.empty(groups, dtype=np.float64)
    dists = np.empty(groups, dtype=np.float64)
    reach = 0.0
    for g in range(groups):
        mass = count[g]
        # Integer sums keep the centroid exact: centre = (2*sum + count) / (2*count).
        dx = (2 * sum_x[g] + mass) / (2 * mass) - x
        dy = (2 * sum_y[g] + mass) / (2 * mass) - y
        dist = math.sqrt(dx * dx + dy * dy)
        dxs[g] = dx
        dys[g] = dy
        dists[g] = dist
        if dist > reach:
            reach = dist
    reach = reach + 1.0
    curtain = upward and not buried
    tx = -ny
    ty = nx
    for g in range(groups):
        dx = dxs[g]
        dy = dys[g]
        dist = dists[g]
        if curtain:
            along = dx * tx + dy * ty
            depth = -(dx * nx + dy * ny)
            if along > 0.0:
                side = 1.0
            elif along < 0.0:
                side = -1.0
            elif random_x[g] < 0.0:
                side = -1.0
            else:
                side = 1.0
            run = reach * (1.0 - CURTAIN_MARGIN) - abs(along)
            least = CURTAIN_MIN_RUN * reach
            if not run > least:
                run = least
            rise = CURTAIN_CLEARANCE * depth
            if not rise > run:
                rise = run
            ux = side * spread * run * tx + rise * nx
            uy = side * spread * run * ty + rise * ny
            length = math.sqrt(ux * ux + uy * uy)
            ux = ux / length + jitter_x[g]
            uy = uy / length + jitter_y[g]
        elif dist == 0.0:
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
        speed = debris_speed * (1.0 - (EJECTA_FALLOFF if upward else 1.0) * (dist / radius))
        vx[g] = ux * speed
        vy[g] = uy * speed
        if curtain and gravity != 0.0 and speed > 0.0:
            # Lifted against gravity over the time it takes to cross the crater.
            vy[g] = vy[g] - gravity * (reach / speed) * 0.5
    return vx, vy
