"""Shared hypothesis strategies for the kernel twin tests.

Terrains are small (1..40 a side) so the scalar twins stay fast; their material
grids range from all air to all solid, with ids drawn from AIR..METAL.  Points and
ray end points deliberately reach outside the world (``-10 .. side + 10``).
"""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import pytest

from pixel_terrain.engine.kernels.compiled import available as compiled_available
from pixel_terrain.engine.world.materials import AIR, DIRT, METAL, ROCK, SAND, MaterialTable
from pixel_terrain.engine.world.terrain import Terrain

# The kernel paths every twin test runs: "compiled" needs numba (the 'fast' extra,
# which the 'test' extra pulls in); without it the compiled case is skipped, saying so.
NO_NUMBA = pytest.mark.skipif(not compiled_available(), reason="numba is not installed (the 'fast' extra)")
KERNELS = ("vector", "scalar") + (("compiled",) if compiled_available() else ())
KERNEL_PARAMS = ["vector", "scalar", pytest.param("compiled", marks=NO_NUMBA)]
# The same, with the scalar path (pure Python, the slowest) left out of the fast loop
# (`pytest -m "not slow"`) where a test costs seconds on it.
KERNEL_PARAMS_SCALAR_SLOW = ["vector", pytest.param("scalar", marks=pytest.mark.slow),
                             pytest.param("compiled", marks=NO_NUMBA)]

SOLID_IDS = (DIRT, SAND, ROCK, METAL)
ALL_IDS = (AIR,) + SOLID_IDS
MAX_SIDE = 40
MARGIN = 10  # how far outside the world points may lie

MATERIALS = MaterialTable()


def make_terrain(grid: np.ndarray) -> Terrain:
    """A terrain from a (height, width) material grid, textured by the default table."""
    return Terrain.from_material_grid(np.asarray(grid, dtype=np.uint8), MaterialTable())


def _seeded_grid(width: int, height: int, mode: str, density: float, seed: int,
                 weights: tuple[float, ...]) -> np.ndarray:
    rng = np.random.default_rng(seed)
    p = np.asarray(weights, dtype=np.float64)
    p = p / p.sum()
    ids = rng.choice(np.asarray(SOLID_IDS, dtype=np.uint8), size=(height, width), p=p)
    if mode == "air":
        solid = np.zeros((height, width), dtype=bool)
    elif mode == "solid":
        solid = np.ones((height, width), dtype=bool)
    elif mode == "noise":
        solid = rng.random((height, width)) < density
    elif mode == "floor":
        # A ground line per column (a random walk), solid below it.
        top = np.clip(np.cumsum(rng.integers(-2, 3, width)) + int(height * (1 - density)), 0, height)
        solid = np.arange(height)[:, None] >= top[None, :]
    else:  # "caves": mostly solid with a few holes
        solid = rng.random((height, width)) >= density * 0.3
    return np.where(solid, ids, AIR).astype(np.uint8)


@st.composite
def material_grids(draw, min_side: int = 1, max_side: int = MAX_SIDE,
                   modes: tuple[str, ...] = ("noise", "floor", "caves", "cells", "solid", "air")
                   ) -> np.ndarray:
    """(height, width) uint8 grids of ids in AIR..METAL, of varied density."""
    width = draw(st.integers(min_side, max_side), label="width")
    height = draw(st.integers(min_side, max_side), label="height")
    mode = draw(st.sampled_from(modes), label="mode")
    if mode == "cells" and width * height <= 144:
        # Small grids drawn cell by cell, so hypothesis can shrink them.
        return draw(hnp.arrays(np.uint8, (height, width), elements=st.sampled_from(ALL_IDS)))
    if mode == "cells":
        mode = "noise"
    density = draw(st.sampled_from([0.5, 0.3, 0.7, 0.95, 0.05]) | st.floats(0.0, 1.0), label="density")
    weights = draw(st.tuples(*[st.sampled_from([1.0, 0.0, 3.0])] * 4), label="weights")
    if not any(weights):
        weights = (1.0, 1.0, 1.0, 1.0)
    seed = draw(st.integers(0, 2**32 - 1), label="seed")
    return _seeded_grid(width, height, mode, density, seed, weights)


def terrains(**kwargs) -> st.SearchStrategy[Terrain]:
    """Terrains built with ``Terrain.from_material_grid`` from :func:`material_grids`."""
    return material_grids(**kwargs).map(make_terrain)


def coords(size: int, margin: int = MARGIN) -> st.SearchStrategy[int]:
    """One coordinate for a world side of ``size``: mostly inside, sometimes outside."""
    return st.one_of(st.integers(0, size - 1), st.integers(-margin, size - 1 + margin))


def points(terrain: Terrain, margin: int = MARGIN) -> st.SearchStrategy[tuple[int, int]]:
    return st.tuples(coords(terrain.width, margin), coords(terrain.height, margin))


def point_arrays(terrain: Terrain, min_size: int = 0, max_size: int = 30,
                 margin: int = MARGIN) -> st.SearchStrategy[tuple[np.ndarray, np.ndarray]]:
    """(xs, ys) int64 arrays of points for ``terrain`` (may lie outside the world)."""
    return st.lists(points(terrain, margin), min_size=min_size, max_size=max_size).map(
        lambda pts: (np.array([p[0] for p in pts], dtype=np.int64),
                     np.array([p[1] for p in pts], dtype=np.int64)))


@st.composite
def rays(draw, terrain: Terrain, min_size: int = 0, max_size: int = 30, margin: int = MARGIN):
    """(start_x, start_y, last_x, last_y) int64 arrays: rays in and around ``terrain``.

    Mixes arbitrary end points with short hops (what a moving pixel does in one step)
    and axis-aligned / diagonal rays, which exercise the ties of Bresenham's rule.
    """
    count = draw(st.integers(min_size, max_size))
    out = []
    for _ in range(count):
        sx, sy = draw(points(terrain, margin))
        kind = draw(st.sampled_from(["any", "hop", "axis", "diagonal"]))
        if kind == "any":
            ex, ey = draw(points(terrain, margin))
        elif kind == "hop":
            ex, ey = sx + draw(st.integers(-3, 3)), sy + draw(st.integers(-3, 3))
        elif kind == "axis":
            d = draw(st.integers(-(terrain.width + margin), terrain.width + margin))
            ex, ey = (sx + d, sy) if draw(st.booleans()) else (sx, sy + d)
        else:
            d = draw(st.integers(-(terrain.width + margin), terrain.width + margin))
            ex, ey = sx + d, sy + (d if draw(st.booleans()) else -d)
        out.append((sx, sy, ex, ey))
    cols = np.array(out, dtype=np.int64).reshape(-1, 4)
    return cols[:, 0].copy(), cols[:, 1].copy(), cols[:, 2].copy(), cols[:, 3].copy()


@st.composite
def explosions(draw, terrain: Terrain, margin: int = MARGIN) -> dict:
    """Keyword arguments for ``carve``/``carve_scalar`` (less terrain, table and rng)."""
    def centre(size: int) -> st.SearchStrategy[float]:
        return st.one_of(
            st.floats(0, size, allow_nan=False, allow_infinity=False),      # inside the world
            st.integers(-margin, size + margin).map(float),                 # cell corners
            st.integers(-margin, size + margin).map(lambda v: v + 0.5),     # cell centres
            st.floats(-margin, size + margin, allow_nan=False, allow_infinity=False))
    radius = draw(st.one_of(st.floats(0.5, 15.0, allow_nan=False), st.integers(1, 60),
                            st.floats(0.0, 60.0, allow_nan=False),
                            st.sampled_from([0, 0.0, 0.5, 1.0, 1.5, 2.0, 60.0])))
    return dict(x=draw(centre(terrain.width)), y=draw(centre(terrain.height)), radius=radius,
                resolution=draw(st.integers(1, 4)), upward=draw(st.booleans()),
                debris_speed=draw(st.sampled_from([800.0, 1.0, 123.456])),
                jitter=draw(st.sampled_from([0.15, 0.0, 0.5])), hardness=draw(st.booleans()),
                gravity=draw(st.sampled_from([0.0, 980.0, -300.0, 12.5])))


@st.composite
def deposit_inputs(draw, terrain: Terrain, max_pixels: int = 25, margin: int = MARGIN):
    """(cell_x, cell_y, mass, material, colour) arrays for ``deposit``.

    Cells lie in and around the world; some pixels share a cell (pile-ups).
    """
    count = draw(st.integers(0, max_pixels))
    hub = draw(points(terrain, margin))
    cells = draw(st.lists(st.one_of(points(terrain, margin), st.just(hub)),
                          min_size=count, max_size=count))
    cell_x = np.array([c[0] for c in cells], dtype=np.int64)
    cell_y = np.array([c[1] for c in cells], dtype=np.int64)
    mass = np.array(draw(st.lists(st.integers(1, 9), min_size=count, max_size=count)), dtype=np.int64)
    material = np.array(draw(st.lists(st.sampled_from(SOLID_IDS), min_size=count, max_size=count)),
                        dtype=np.uint8)
    colour = np.array(draw(st.lists(st.integers(1, 2**32 - 1), min_size=count, max_size=count)),
                      dtype=np.uint32)
    return cell_x, cell_y, mass, material, colour


def seeds() -> st.SearchStrategy[int]:
    return st.integers(0, 2**63 - 1)


def buried_but_not_waiting(sb) -> list[tuple[int, int]]:
    """Moving pixels inside solid that are not *waiting*: a pixel may sit inside solid
    only at rest and with no air reachable from its cell through air within the unbury
    search (engine.kernels.deposit.nearest_free with no fresh cells)."""
    from pixel_terrain.engine.kernels.deposit import nearest_free

    pixels = sb.pixels
    if len(pixels) == 0:
        return []
    cx = np.floor(pixels.x).astype(np.int64)
    cy = np.floor(pixels.y).astype(np.int64)
    buried = np.flatnonzero(sb.terrain.are_solid(cx, cy))
    if len(buried) == 0:
        return []
    at_rest = (np.asarray(pixels.vx)[buried] == 0) & (np.asarray(pixels.vy)[buried] == 0)
    findable, _, _ = nearest_free(sb.terrain, cx[buried], cy[buried], np.zeros(0, dtype=np.int64))
    bad = buried[~at_rest | findable]
    return list(zip(cx[bad].tolist(), cy[bad].tolist()))
