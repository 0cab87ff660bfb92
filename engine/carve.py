"""Explosions: carve a disc out of the terrain and launch it as debris (the seed's Steps 5 and 7).

A cell ``(i, j)`` is in the blast when its centre is strictly inside the radius:
``(i + 0.5 - x)² + (j + 0.5 - y)² < r²``.  Each solid cell in the blast draws one
uniform number (in row-major order); it stays when the number is below its
strength -- the cell's own override (``Terrain.cell_strength``) where set, else its
material's -- so strength 1.0 never moves.  The removed cells are grouped
by destruction block (``N×N`` cells aligned to the world grid) *and* material, so
mass is conserved per material; each group becomes one moving pixel of mass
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

import numpy as np

from pixel_terrain.engine.terrain import Terrain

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
                 jitter: float = DEFAULT_JITTER, upward: bool = True) -> Debris:
    """The seed's ``explode`` loop, one cell at a time; same result as :func:`carve`."""
    width = terrain.width
    x0, y0, x1, y1 = _blast_box(terrain, x, y, radius)
    candidates: list[int] = []
    if radius > 0:
        for y_pos in range(y0, y1 + 1):
            for x_pos in range(x0, x1 + 1):
                ddx = x_pos + 0.5 - x
                ddy = y_pos + 0.5 - y
                if ddx * ddx + ddy * ddy < radius * radius and terrain.material[x_pos + y_pos * width]:
                    candidates.append(x_pos + y_pos * width)
    draws = rng.random(len(candidates)).tolist()
    groups: dict[int, list[int]] = {}
    cell_strength = terrain.cell_strength
    for cell, draw in zip(candidates, draws):
        material = int(terrain.material[cell])
        strength = float(strength_column[material])
        if cell_strength is not None:
            own = float(cell_strength[cell])  # a Python float: compared in float64, as numpy does
            if not math.isnan(own):
                strength = own
        if draw < strength:
            continue
        cx, cy = cell % width, cell // width
        key = ((cy // resolution) * (-(-width // resolution)) + cx // resolution) * 256 + material
        groups.setdefault(key, []).append(cell)
    removed_material = {cell: int(terrain.material[cell]) for cells in groups.values() for cell in cells}
    removed_colour = {cell: int(terrain.colour[cell]) for cells in groups.values() for cell in cells}
    for cells in groups.values():
        terrain.write(np.array(cells, dtype=np.int64), 0, 0)
    # Split each (block, material) group into its 4-connected components: debris never
    # joins cells across a surviving wall, and starts from one of its own cells.
    pieces: dict[tuple[int, int], list[int]] = {}
    for key, cells in groups.items():
        members = set(cells)
        seen: set[int] = set()
        for start in cells:  # ascending: each component is found from its first cell
            if start in seen:
                continue
            component = [start]
            seen.add(start)
            stack = [start]
            while stack:
                cell = stack.pop()
                cx = cell % width
                for neighbour, ok in ((cell - 1, cx > 0), (cell + 1, cx < width - 1),
                                      (cell - width, True), (cell + width, True)):
                    if ok and neighbour in members and neighbour not in seen:
                        seen.add(neighbour)
                        component.append(neighbour)
                        stack.append(neighbour)
            pieces[(key, start)] = sorted(component)
    groups = pieces  # type: ignore[assignment]
    keys = sorted(groups)
    count = len(keys)
    jitter_x = rng.uniform(-jitter, jitter, count).tolist()
    jitter_y = rng.uniform(-jitter, jitter, count).tolist()
    random_x = rng.uniform(-1.0, 1.0, count).tolist()
    random_y = rng.uniform(-1.0, 1.0, count).tolist()
    columns: dict[str, list[float | int]] = {k: [] for k in ("x", "y", "vx", "vy", "material",
                                                            "colour", "mass")}
    for g, key in enumerate(keys):
        cells = groups[key]
        mass = len(cells)
        sum_x = sum(c % width for c in cells)
        sum_y = sum(c // width for c in cells)
        dx = (2 * sum_x + mass) / (2 * mass) - x
        dy = (2 * sum_y + mass) / (2 * mass) - y
        dist = math.sqrt(dx * dx + dy * dy)
        if dist == 0.0:
            ux, uy = random_x[g] + jitter_x[g], random_y[g] + jitter_y[g]
        else:
            ux, uy = dx / dist + jitter_x[g], dy / dist + jitter_y[g]
        length = math.sqrt(ux * ux + uy * uy)
        ux, uy = (0.0, -1.0) if length == 0.0 else (ux / length, uy / length)
        if upward:
            uy = -abs(uy) - EJECTA_LIFT
            length = math.sqrt(ux * ux + uy * uy)
            ux, uy = ux / length, uy / length
        speed = debris_speed * (1.0 - (EJECTA_FALLOFF if upward else 1.0) * (dist / radius))
        first = cells[0]
        columns["x"].append(first % width + 0.5)
        columns["y"].append(first // width + 0.5)
        columns["vx"].append(ux * speed)
        columns["vy"].append(uy * speed)
        columns["material"].append(removed_material[first])
        columns["colour"].append(removed_colour[first])
        columns["mass"].append(mass)
    return Debris(x=np.array(columns["x"], dtype=np.float64), y=np.array(columns["y"], dtype=np.float64),
                  vx=np.array(columns["vx"], dtype=np.float64), vy=np.array(columns["vy"], dtype=np.float64),
                  material=np.array(columns["material"], dtype=np.uint8),
                  colour=np.array(columns["colour"], dtype=np.uint32),
                  mass=np.array(columns["mass"], dtype=np.int64))
