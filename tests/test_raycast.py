"""raycast_first_hit (numpy) against raycast_first_hit_scalar (the seed's loop), and
bresenham_points against a scalar point enumerator written here from the seed loop."""

from __future__ import annotations

from unittest import mock

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pixel_terrain.engine.kernels import raycast
from pixel_terrain.engine.world.materials import DIRT, ROCK, SAND
from pixel_terrain.engine.kernels.raycast import (bresenham_points, ray_lengths, raycast_first_hit,
                                                  raycast_first_hit_scalar)
from strategies import make_terrain, rays, terrains

SETTINGS = settings(deadline=None)


def seed_points(sx: int, sy: int, ex: int, ey: int) -> list[tuple[int, int]]:
    """Every point the seed's rayCast loop visits, in order (its loop, minus the test)."""
    deltax, deltay = abs(ex - sx), abs(ey - sy)
    x, y = sx, sy
    xinc1 = xinc2 = 1 if ex >= sx else -1
    yinc1 = yinc2 = 1 if ey >= sy else -1
    if deltax >= deltay:
        xinc1 = yinc2 = 0
        den, num, numadd, numpixels = deltax, deltax // 2, deltay, deltax
    else:
        xinc2 = yinc1 = 0
        den, num, numadd, numpixels = deltay, deltay // 2, deltax, deltay
    out = []
    for _ in range(numpixels + 1):
        out.append((x, y))
        num += numadd
        if num >= den:
            num -= den
            x += xinc1
            y += yinc1
        x += xinc2
        y += yinc2
    return out


def first_hit_by_points(terrain, sx, sy, ex, ey):
    """Independent reference: walk the enumerated points, first solid one wins."""
    pts = seed_points(sx, sy, ex, ey)
    for k, (x, y) in enumerate(pts):
        if terrain.is_solid(x, y):
            px, py = pts[k - 1] if k else (x, y)
            return k, x, y, px, py
    return None


def first_hit_corner_safe(terrain, sx, sy, ex, ey):
    """Independent reference for the corner-safe walk: the seed's points, and a diagonal
    step whose two side cells are both solid is a hit on the major-axis side cell."""
    pts = seed_points(sx, sy, ex, ey)
    x_major = abs(ex - sx) >= abs(ey - sy)
    for k, (x, y) in enumerate(pts):
        if k:
            px, py = pts[k - 1]
            if x != px and y != py and terrain.is_solid(x, py) and terrain.is_solid(px, y):
                return (k, x, py, px, py) if x_major else (k, px, y, px, py)
        if terrain.is_solid(x, y):
            px, py = pts[k - 1] if k else (x, y)
            return k, x, y, px, py
    return None


def assert_same_as_scalar(terrain, sx, sy, ex, ey, hits, corner_safe=True):
    for i in range(len(sx)):
        expected = raycast_first_hit_scalar(terrain.material, terrain.width, terrain.height,
                                            int(sx[i]), int(sy[i]), int(ex[i]), int(ey[i]), corner_safe)
        ray = (int(sx[i]), int(sy[i]), int(ex[i]), int(ey[i]))
        if expected is None:
            assert not hits.hit[i], ray
            assert (hits.step[i], hits.hit_x[i], hits.hit_y[i], hits.prev_x[i], hits.prev_y[i]) \
                == (-1, -1, -1, -1, -1), ray
        else:
            assert hits.hit[i], ray
            got = (int(hits.step[i]), int(hits.hit_x[i]), int(hits.hit_y[i]),
                   int(hits.prev_x[i]), int(hits.prev_y[i]))
            assert got == expected, ray


# ------------------------------------------------------------ twin agreement
@pytest.mark.slow
@SETTINGS
@given(data=st.data(), terrain=terrains(), use_occupancy=st.booleans(), corner_safe=st.booleans())
def test_vector_matches_scalar(data, terrain, use_occupancy, corner_safe):
    sx, sy, ex, ey = data.draw(rays(terrain))
    hits = raycast_first_hit(terrain.material, terrain.width, terrain.height, sx, sy, ex, ey,
                             occupancy=terrain if use_occupancy else None, corner_safe=corner_safe)
    assert len(hits.hit) == len(sx)
    assert hits.hit.dtype == bool
    assert_same_as_scalar(terrain, sx, sy, ex, ey, hits, corner_safe)


@pytest.mark.slow
@SETTINGS
@given(data=st.data(), terrain=terrains(), use_occupancy=st.booleans(), corner_safe=st.booleans())
def test_vector_matches_scalar_on_rays_inside_the_world(data, terrain, use_occupancy, corner_safe):
    """Rays with both ends in the world skip the clip (and the second broad phase)."""
    sx, sy, ex, ey = data.draw(rays(terrain, margin=0))
    inside = (ex >= 0) & (ex < terrain.width) & (ey >= 0) & (ey < terrain.height)
    sx, sy, ex, ey = sx[inside], sy[inside], ex[inside], ey[inside]
    hits = raycast_first_hit(terrain.material, terrain.width, terrain.height, sx, sy, ex, ey,
                             occupancy=terrain if use_occupancy else None, corner_safe=corner_safe)
    assert_same_as_scalar(terrain, sx, sy, ex, ey, hits, corner_safe)


@pytest.mark.slow
@SETTINGS
@given(data=st.data(), terrain=terrains(max_side=20))
def test_scalar_matches_point_walk(data, terrain):
    """The scalar twin is the first solid point of the seed's point sequence
    (``corner_safe=False``), or that plus the corner rule (the default)."""
    sx, sy, ex, ey = data.draw(rays(terrain, max_size=10))
    for i in range(len(sx)):
        args = (int(sx[i]), int(sy[i]), int(ex[i]), int(ey[i]))
        assert raycast_first_hit_scalar(terrain.material, terrain.width, terrain.height, *args,
                                        corner_safe=False) == first_hit_by_points(terrain, *args)
        assert raycast_first_hit_scalar(terrain.material, terrain.width, terrain.height, *args) \
            == first_hit_corner_safe(terrain, *args)


@SETTINGS
@given(sx=st.integers(-3000, 3000), sy=st.integers(-3000, 3000), ex=st.integers(-3000, 3000),
       ey=st.integers(-3000, 3000))
def test_clipped_lengths_count_the_in_world_points(sx, sy, ex, ey):
    """The closed-form clip equals counting the seed's points inside the world."""
    inside = sum(1 for x, y in seed_points(sx, sy, ex, ey) if 0 <= x < 13 and 0 <= y < 7)
    assert raycast.clipped_lengths(13, 7, np.array([sx]), np.array([sy]), np.array([ex]),
                                   np.array([ey])).tolist() == [inside]


@pytest.mark.slow
@SETTINGS
@given(data=st.data(), terrain=terrains(max_side=20), batch=st.integers(1, 40),
       use_occupancy=st.booleans())
def test_small_batches_still_agree(data, terrain, batch, use_occupancy):
    """Force the batching path with tiny batches: results must not change."""
    sx, sy, ex, ey = data.draw(rays(terrain, min_size=1))
    with mock.patch.object(raycast, "_MAX_POINTS_PER_BATCH", batch):
        hits = raycast_first_hit(terrain.material, terrain.width, terrain.height, sx, sy, ex, ey,
                                 occupancy=terrain if use_occupancy else None)
    assert_same_as_scalar(terrain, sx, sy, ex, ey, hits)
    with mock.patch.object(raycast, "_MAX_POINTS_PER_BATCH", batch):
        hits = raycast_first_hit(terrain.material, terrain.width, terrain.height, sx, sy, ex, ey,
                                 occupancy=terrain if use_occupancy else None, corner_safe=False)
    assert_same_as_scalar(terrain, sx, sy, ex, ey, hits, corner_safe=False)


def test_no_rays():
    terrain = make_terrain(np.ones((3, 3), dtype=np.uint8))
    empty = np.zeros(0, dtype=np.int64)
    for occupancy in (None, terrain):
        hits = raycast_first_hit(terrain.material, 3, 3, empty, empty, empty, empty, occupancy)
        assert len(hits.hit) == 0 and len(hits.step) == 0


# ---------------------------------------------------------- bresenham points
@SETTINGS
@given(st.lists(st.tuples(*[st.integers(-60, 60)] * 4), max_size=20))
def test_bresenham_points_reproduce_seed_loop(ray_list):
    cols = np.array(ray_list, dtype=np.int64).reshape(-1, 4)
    sx, sy, ex, ey = cols.T
    ray, step, x, y = bresenham_points(sx, sy, ex, ey)
    for arr in (ray, step, x, y):
        assert arr.dtype == np.int64
    expected = [(i, k, px, py) for i, r in enumerate(ray_list)
                for k, (px, py) in enumerate(seed_points(*r))]
    got = list(zip(ray.tolist(), step.tolist(), x.tolist(), y.tolist()))
    assert got == expected
    lengths = ray_lengths(sx, sy, ex, ey)
    assert lengths.tolist() == [max(abs(r[2] - r[0]), abs(r[3] - r[1])) + 1 for r in ray_list]


@SETTINGS
@given(st.tuples(*[st.integers(-1000, 1000)] * 4))
def test_bresenham_line_shape(r):
    sx, sy, ex, ey = r
    ray, step, x, y = bresenham_points(np.array([sx]), np.array([sy]), np.array([ex]), np.array([ey]))
    n = max(abs(ex - sx), abs(ey - sy)) + 1
    assert len(x) == n
    assert (ray == 0).all() and step.tolist() == list(range(n))
    assert (x[0], y[0]) == (sx, sy)
    assert (x[-1], y[-1]) == (ex, ey)
    dx, dy = np.diff(x), np.diff(y)
    # 8-connected, one step along the major axis each point, monotone on both axes.
    assert (np.maximum(np.abs(dx), np.abs(dy)) == 1).all()
    if abs(ex - sx) >= abs(ey - sy):
        assert (np.abs(dx) == 1).all()
    else:
        assert (np.abs(dy) == 1).all()
    assert (dx * np.sign(ex - sx) >= 0).all() and (dy * np.sign(ey - sy) >= 0).all()
    # Every point lies within half a cell (along the minor axis) of the true line.
    if n > 1:
        den = max(abs(ex - sx), abs(ey - sy))
        t = step / den
        assert (np.abs(x - (sx + t * (ex - sx))) <= 0.5 + 1e-9).all()
        assert (np.abs(y - (sy + t * (ey - sy))) <= 0.5 + 1e-9).all()


def test_bresenham_single_point():
    ray, step, x, y = bresenham_points(np.array([5]), np.array([-7]), np.array([5]), np.array([-7]))
    assert ray.tolist() == [0] and step.tolist() == [0] and x.tolist() == [5] and y.tolist() == [-7]


# --------------------------------------------------------------- known cases
def _cast(terrain, sx, sy, ex, ey, occupancy):
    hits = raycast_first_hit(terrain.material, terrain.width, terrain.height, np.array([sx]),
                             np.array([sy]), np.array([ex]), np.array([ey]),
                             occupancy=terrain if occupancy else None)
    if not hits.hit[0]:
        return None
    return (int(hits.step[0]), int(hits.hit_x[0]), int(hits.hit_y[0]),
            int(hits.prev_x[0]), int(hits.prev_y[0]))


def _both(terrain, sx, sy, ex, ey):
    scalar = raycast_first_hit_scalar(terrain.material, terrain.width, terrain.height, sx, sy, ex, ey)
    assert scalar == first_hit_corner_safe(terrain, sx, sy, ex, ey)
    results = {scalar, _cast(terrain, sx, sy, ex, ey, False), _cast(terrain, sx, sy, ex, ey, True)}
    assert len(results) == 1, results
    return scalar


@pytest.mark.parametrize("end", [(4, 4), (0, 0), (9, 2), (-5, 11), (30, -30)])
def test_start_inside_solid(end):
    grid = np.zeros((10, 10), dtype=np.uint8)
    grid[4, 4] = DIRT
    terrain = make_terrain(grid)
    assert _both(terrain, 4, 4, *end) == (0, 4, 4, 4, 4)


def test_scan_order_is_start_to_end():
    grid = np.zeros((5, 12), dtype=np.uint8)
    grid[2, 3] = DIRT
    grid[2, 7] = ROCK
    terrain = make_terrain(grid)
    # Left to right: the cell at x=3 is nearer the start.
    assert _both(terrain, 0, 2, 11, 2) == (3, 3, 2, 2, 2)
    # Right to left: the cell at x=7 is nearer the start.
    assert _both(terrain, 11, 2, 0, 2) == (4, 7, 2, 8, 2)
    # Vertical and diagonal rays through a column / diagonal of two cells.
    grid = np.zeros((12, 12), dtype=np.uint8)
    grid[3, 5] = grid[8, 5] = DIRT
    grid[2, 2] = grid[9, 9] = SAND
    terrain = make_terrain(grid)
    assert _both(terrain, 5, 0, 5, 11) == (3, 5, 3, 5, 2)
    assert _both(terrain, 5, 11, 5, 0) == (3, 5, 8, 5, 9)
    assert _both(terrain, 0, 0, 11, 11) == (2, 2, 2, 1, 1)
    assert _both(terrain, 11, 11, 0, 0) == (2, 9, 9, 10, 10)



def test_ray_missing_everything():
    grid = np.zeros((6, 6), dtype=np.uint8)
    grid[5, :] = DIRT
    terrain = make_terrain(grid)
    assert _both(terrain, 0, 0, 5, 4) is None
    assert _both(terrain, 0, 4, 5, 4) is None


def test_outside_the_world_is_air():
    terrain = make_terrain(np.full((4, 4), DIRT, dtype=np.uint8))
    # Entirely outside, on every side, even "through" where the world would continue.
    for ray in [(-10, -10, -1, 20), (4, 0, 40, 3), (-5, -1, 10, -1), (0, 4, 3, 50), (-3, 2, 2, -3)]:
        assert _both(terrain, *ray) is None, ray
    # Entering from outside: the first cell inside is the hit, the one before is outside.
    assert _both(terrain, -6, 1, 10, 1) == (6, 0, 1, -1, 1)
    assert _both(terrain, 2, 20, 2, -20) == (17, 2, 3, 2, 4)


def test_air_world_never_hits():
    terrain = make_terrain(np.zeros((5, 7), dtype=np.uint8))
    rng = np.random.default_rng(1)
    sx, sy, ex, ey = (rng.integers(-20, 20, 200) for _ in range(4))
    for occupancy in (None, terrain):
        hits = raycast_first_hit(terrain.material, 7, 5, sx, sy, ex, ey, occupancy)
        assert not hits.hit.any()
        assert (hits.step == -1).all()


# ----------------------------------------------------------------- long rays
def test_long_rays_cost_their_in_world_length_and_agree():
    """Rays of 600k points in a 4x4 world: more than 2^20 points in all, but the walk is
    clipped to the world, so only the few in-world points are generated."""
    grid = np.zeros((4, 4), dtype=np.uint8)
    grid[1, 1] = DIRT
    grid[3, 0] = ROCK
    terrain = make_terrain(grid)
    long = 600_000
    # (start, end); scalar answers are cheap for rays that hit early.
    ray_list = [
        (1, 1, long, 3),            # starts inside solid: step 0
        (0, 1, long, 1),            # hits (1, 1) at step 1
        (0, 3, -long, 3),           # starts on the rock
        (-long, 1, 3, 1),           # from far left, hits (1, 1) at the very end region
        (2, 0, 2 + long, 0),        # misses: leaves the world at once
        (3, 3, 3, 3 + long),        # misses, vertical
    ]
    cols = np.array(ray_list, dtype=np.int64)
    sx, sy, ex, ey = cols.T
    assert int(ray_lengths(sx, sy, ex, ey).sum()) > raycast._MAX_POINTS_PER_BATCH
    raycast.WORK.reset()
    plain = raycast_first_hit(terrain.material, 4, 4, sx, sy, ex, ey)
    assert raycast.WORK.points <= int(raycast.clipped_lengths(4, 4, sx, sy, ex, ey).sum()) <= 4 * len(ray_list)
    occupied = raycast_first_hit(terrain.material, 4, 4, sx, sy, ex, ey, occupancy=terrain)
    # Expectations by hand: the hits are near the ends of the rays.
    expected = [
        (0, 1, 1, 1, 1),
        (1, 1, 1, 0, 1),
        (0, 0, 3, 0, 3),
        (long + 1, 1, 1, 0, 1),
        None,
        None,
    ]
    for hits in (plain, occupied):
        got = [None if not hits.hit[i] else (int(hits.step[i]), int(hits.hit_x[i]), int(hits.hit_y[i]),
                                             int(hits.prev_x[i]), int(hits.prev_y[i]))
               for i in range(len(ray_list))]
        assert got == expected
    # And the scalar twin agrees on all of them (it is clipped too).
    for i in range(len(ray_list)):
        assert raycast_first_hit_scalar(terrain.material, 4, 4, *map(int, cols[i])) == expected[i]


def test_many_rays_are_batched_and_agree():
    """More in-world points than one batch holds: several batches, same answers."""
    rng = np.random.default_rng(5)
    grid = (rng.random((40, 50)) < 0.02).astype(np.uint8) * DIRT
    terrain = make_terrain(grid)
    sx, sy, ex, ey = (rng.integers(-20, 70, 400) for _ in range(4))
    calls = []
    real = raycast._first_hits

    def spy(material, width, walk, first, last, corner_safe, rows):
        calls.append(len(rows))
        return real(material, width, walk, first, last, corner_safe, rows)

    with mock.patch.object(raycast, "_MAX_POINTS_PER_BATCH", 500), mock.patch.object(raycast, "_first_hits", spy):
        hits = raycast_first_hit(terrain.material, 50, 40, sx, sy, ex, ey)
    assert len(calls) > 1
    assert_same_as_scalar(terrain, sx, sy, ex, ey, hits)


def test_long_ray_scalar_agreement_far_hit():
    """One long ray from far outside the world: a hit at step ~300k, found after walking
    only the in-world part."""
    grid = np.zeros((4, 4), dtype=np.uint8)
    grid[2, 3] = DIRT
    terrain = make_terrain(grid)
    sx, sy, ex, ey = -300_000, 2, 3, 2
    expected = raycast_first_hit_scalar(terrain.material, 4, 4, sx, sy, ex, ey)
    assert expected == (300_003, 3, 2, 2, 2)
    with mock.patch.object(raycast, "_MAX_POINTS_PER_BATCH", 1 << 16):
        hits = raycast_first_hit(terrain.material, 4, 4, np.array([sx, 0]), np.array([sy, 0]),
                                 np.array([ex, 0]), np.array([ey, 3]))
    assert (int(hits.step[0]), int(hits.hit_x[0]), int(hits.hit_y[0]), int(hits.prev_x[0]),
            int(hits.prev_y[0])) == expected
    assert not hits.hit[1]
