"""normals (numpy) against normal_scalar (the seed's loop), plus known geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pixel_terrain.engine.world.materials import DIRT, METAL, ROCK
from pixel_terrain.engine.kernels.normals import (DEFAULT_NORMAL_RADIUS, FALLBACK_NORMAL, MAX_NORMAL_RADIUS,
                                                  normal_scalar, normals)
from strategies import make_terrain, point_arrays, terrains

SETTINGS = settings(deadline=None)


def bits(a) -> bytes:
    return np.asarray(a, dtype=np.float64).tobytes()


def window_sum(terrain, x, y, r, window="square"):
    """Independent reference: the reversed sum of solid offsets, with numpy slicing
    (``"round"``: only the offsets within r + 0.5 of the centre)."""
    pad = r
    grid = np.zeros((terrain.height + 2 * pad + 2 * 60, terrain.width + 2 * pad + 2 * 60), dtype=bool)
    off = pad + 60
    grid[off:off + terrain.height, off:off + terrain.width] = terrain.material_grid() != 0
    win = grid[off + y - r:off + y + r + 1, off + x - r:off + x + r + 1]
    oy, ox = np.mgrid[-r:r + 1, -r:r + 1]
    if window == "round":
        win = win & (np.hypot(ox, oy) <= r + 0.5)
    return -int((win * ox).sum()), -int((win * oy).sum())


# ------------------------------------------------------------ twin agreement
@pytest.mark.slow
@SETTINGS
@given(data=st.data(), terrain=terrains(), radius=st.integers(1, 6), window=st.sampled_from(["round", "square"]))
def test_vector_matches_scalar(data, terrain, radius, window):
    """Both windows: the vectorised normals equal the scalar loop bit for bit."""
    xs, ys = data.draw(point_arrays(terrain, max_size=20))
    nx, ny, degenerate = normals(terrain.material, terrain.width, terrain.height, xs, ys, radius, window)
    assert nx.dtype == np.float64 and ny.dtype == np.float64 and degenerate.dtype == bool
    assert nx.shape == ny.shape == degenerate.shape == xs.shape
    for i in range(len(xs)):
        snx, sny, sdeg = normal_scalar(terrain.material, terrain.width, terrain.height,
                                       int(xs[i]), int(ys[i]), radius, window)
        assert bits(nx[i]) == bits(snx) and bits(ny[i]) == bits(sny), (xs[i], ys[i])
        assert bool(degenerate[i]) is sdeg


@pytest.mark.slow
@SETTINGS
@given(data=st.data(), terrain=terrains(), radius=st.integers(1, 6), window=st.sampled_from(["round", "square"]))
def test_finite_unit_or_fallback(data, terrain, radius, window):
    xs, ys = data.draw(point_arrays(terrain, min_size=1, max_size=20))
    nx, ny, degenerate = normals(terrain.material, terrain.width, terrain.height, xs, ys, radius, window)
    assert np.isfinite(nx).all() and np.isfinite(ny).all()
    for i in range(len(xs)):
        sx, sy = window_sum(terrain, int(xs[i]), int(ys[i]), radius, window)
        if sx == 0 and sy == 0:
            assert degenerate[i]
            assert (nx[i], ny[i]) == FALLBACK_NORMAL
        else:
            assert not degenerate[i]
            assert math.hypot(nx[i], ny[i]) == pytest.approx(1.0, abs=1e-12)
            # Points the same way as the reversed sum of solid offsets.
            length = math.hypot(sx, sy)
            assert nx[i] == pytest.approx(sx / length, abs=1e-12)
            assert ny[i] == pytest.approx(sy / length, abs=1e-12)


def test_empty_points():
    terrain = make_terrain(np.ones((3, 3), dtype=np.uint8))
    nx, ny, deg = normals(terrain.material, 3, 3, np.zeros(0, np.int64), np.zeros(0, np.int64))
    assert len(nx) == len(ny) == len(deg) == 0


# --------------------------------------------------------------- known cases
def _both(terrain, x, y, r):
    nx, ny, deg = normals(terrain.material, terrain.width, terrain.height, np.array([x]), np.array([y]), r)
    scalar = normal_scalar(terrain.material, terrain.width, terrain.height, x, y, r)
    assert (float(nx[0]), float(ny[0]), bool(deg[0])) == scalar
    return scalar


@pytest.mark.parametrize("radius", range(1, 7))
def test_flat_floor_points_up(radius):
    grid = np.zeros((30, 30), dtype=np.uint8)
    grid[16:, :] = DIRT  # floor starts one row below the point
    terrain = make_terrain(grid)
    assert _both(terrain, 15, 15, radius) == (0.0, -1.0, False)
    # A point in the top row of the floor sees the same.
    assert _both(terrain, 12, 16, radius) == (0.0, -1.0, False)


@pytest.mark.parametrize("radius", range(1, 7))
def test_wall_to_the_right_points_left(radius):
    grid = np.zeros((30, 30), dtype=np.uint8)
    grid[:, 16:] = ROCK
    terrain = make_terrain(grid)
    assert _both(terrain, 15, 14, radius) == (-1.0, 0.0, False)


@pytest.mark.parametrize("radius", range(1, 7))
def test_ceiling_and_left_wall(radius):
    grid = np.zeros((30, 30), dtype=np.uint8)
    grid[:10, :] = METAL
    terrain = make_terrain(grid)
    assert _both(terrain, 15, 10, radius) == (0.0, 1.0, False)
    grid = np.zeros((30, 30), dtype=np.uint8)
    grid[:, :10] = DIRT
    terrain = make_terrain(grid)
    assert _both(terrain, 10, 15, radius) == (1.0, 0.0, False)


def test_corner_is_diagonal():
    grid = np.zeros((30, 30), dtype=np.uint8)
    grid[16:, :] = DIRT
    grid[:, 16:] = DIRT
    terrain = make_terrain(grid)
    nx, ny, deg = _both(terrain, 15, 15, 3)
    assert not deg
    assert nx == pytest.approx(-math.sqrt(0.5)) and ny == pytest.approx(-math.sqrt(0.5))


@pytest.mark.parametrize("radius", range(1, 7))
def test_degenerate_windows(radius):
    fallback = (FALLBACK_NORMAL[0], FALLBACK_NORMAL[1], True)
    assert FALLBACK_NORMAL == (0.0, -1.0)
    size = 2 * radius + 9
    c = size // 2
    # All solid (window inside the world).
    assert _both(make_terrain(np.full((size, size), DIRT, dtype=np.uint8)), c, c, radius) == fallback
    # All air, inside and far outside the world.
    air = make_terrain(np.zeros((size, size), dtype=np.uint8))
    assert _both(air, c, c, radius) == fallback
    assert _both(air, -50, 70, radius) == fallback
    # An isolated pixel at the point.
    grid = np.zeros((size, size), dtype=np.uint8)
    grid[c, c] = ROCK
    assert _both(make_terrain(grid), c, c, radius) == fallback
    # A checkerboard, centred on either colour.
    yy, xx = np.mgrid[0:size, 0:size]
    board = np.where((xx + yy) % 2 == 0, DIRT, 0).astype(np.uint8)
    terrain = make_terrain(board)
    assert _both(terrain, c, c, radius) == fallback
    assert _both(terrain, c + 1, c, radius) == fallback
    # A symmetric ring (a hollow box around the point).
    ring = np.zeros((size, size), dtype=np.uint8)
    ring[c - radius:c + radius + 1, c - radius:c + radius + 1] = DIRT
    ring[c - radius + 1:c + radius, c - radius + 1:c + radius] = 0
    assert _both(make_terrain(ring), c, c, radius) == fallback


def test_world_edge_counts_as_air():
    """A solid world seen from its edge: the outside is air, so the normal points out."""
    terrain = make_terrain(np.full((20, 20), DIRT, dtype=np.uint8))
    assert _both(terrain, 10, 0, 3) == (0.0, -1.0, False)   # top edge: up
    assert _both(terrain, 0, 10, 3) == (-1.0, 0.0, False)   # left edge: left
    assert _both(terrain, 19, 10, 3) == (1.0, 0.0, False)   # right edge: right
    assert _both(terrain, 10, 19, 3) == (0.0, 1.0, False)   # bottom edge: down
    assert _both(terrain, 10, -2, 3) == (0.0, -1.0, False)  # above the world


# ------------------------------------------------------------------ wrappers
@SETTINGS
@given(data=st.data(), terrain=terrains(max_side=20), radius=st.integers(1, 6))
def test_terrain_wrappers(data, terrain, radius):
    xs, ys = data.draw(point_arrays(terrain, min_size=1, max_size=10))
    wx, wy = terrain.normals(xs, ys, radius)
    nx, ny, _ = normals(terrain.material, terrain.width, terrain.height, xs, ys, radius)
    assert bits(wx) == bits(nx) and bits(wy) == bits(ny)
    dx, dy = terrain.normals(xs, ys)
    ex, ey, _ = normals(terrain.material, terrain.width, terrain.height, xs, ys, DEFAULT_NORMAL_RADIUS)
    assert bits(dx) == bits(ex) and bits(dy) == bits(ey)
    for i in range(len(xs)):
        one = terrain.normal(int(xs[i]), int(ys[i]), radius)
        assert isinstance(one, tuple) and len(one) == 2
        assert one == normal_scalar(terrain.material, terrain.width, terrain.height,
                                    int(xs[i]), int(ys[i]), radius)[:2]
        assert terrain.normal(xs[i], ys[i]) == normal_scalar(
            terrain.material, terrain.width, terrain.height, int(xs[i]), int(ys[i]))[:2]


def test_max_radius_accepted():
    terrain = make_terrain(np.zeros((5, 5), dtype=np.uint8))
    assert terrain.normal(2, 2, MAX_NORMAL_RADIUS) == FALLBACK_NORMAL
    terrain.normals(np.array([2]), np.array([2]), np.int64(MAX_NORMAL_RADIUS))


@pytest.mark.parametrize("radius", [0, -1, MAX_NORMAL_RADIUS + 1, True, False, 2.0, 3.5, "3", None])
def test_bad_radius(radius):
    terrain = make_terrain(np.zeros((5, 5), dtype=np.uint8))
    with pytest.raises(ValueError, match="radius"):
        terrain.normal(2, 2, radius)
    with pytest.raises(ValueError, match="radius"):
        terrain.normals(np.array([2]), np.array([2]), radius)
