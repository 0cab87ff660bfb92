"""deposit / nearest_free (numpy) against deposit_scalar / nearest_free_scalar."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pixel_terrain.engine.kernels import compiled as compiled_module
from pixel_terrain.engine.kernels.deposit import (DEPOSIT_RADIUS, NO_CELLS, UNBURY_RADII, deposit, deposit_scalar,
                                         nearest_free, nearest_free_cell, nearest_free_scalar,
                                         reachable_window_scalar, reachable_windows)
from pixel_terrain.engine.world.materials import AIR, DIRT, METAL, ROCK, SAND
from strategies import deposit_inputs, make_terrain, material_grids, point_arrays, terrains

SETTINGS = settings(deadline=None)


def run_both(terrain, inputs):
    vec_t, sca_t = copy.deepcopy(terrain), copy.deepcopy(terrain)
    left_v = deposit(vec_t, *inputs)
    left_s = deposit_scalar(sca_t, *inputs)
    return vec_t, left_v, sca_t, left_s


def placed_cells(before, after):
    return np.flatnonzero((before.material == AIR) & (after.material != AIR))


# ------------------------------------------------------------ twin agreement
@pytest.mark.slow
@SETTINGS
@given(data=st.data(), terrain=terrains())
def test_deposit_matches_scalar(data, terrain):
    inputs = data.draw(deposit_inputs(terrain))
    vec_t, left_v, sca_t, left_s = run_both(terrain, inputs)
    assert left_v.dtype == np.int64 and left_s.dtype == np.int64
    assert left_v.tolist() == left_s.tolist()
    assert np.array_equal(vec_t.material, sca_t.material)
    assert np.array_equal(vec_t.colour, sca_t.colour)
    assert vec_t.solid_count() == sca_t.solid_count()
    assert np.array_equal(vec_t.solid_count_by_material(), sca_t.solid_count_by_material())
    vec_t.check_consistency()
    sca_t.check_consistency()


@pytest.mark.slow
@SETTINGS
@given(data=st.data(), terrain=terrains())
def test_unit_mass_deposit_matches_scalar(data, terrain):
    """Pixels of mass 1 (sand rain) take the one-claim-per-pixel shortcut of the rounds."""
    cell_x, cell_y, mass, material, colour = data.draw(deposit_inputs(terrain))
    vec_t, left_v, sca_t, left_s = run_both(terrain, (cell_x, cell_y, np.ones_like(mass), material, colour))
    assert left_v.tolist() == left_s.tolist()
    assert np.array_equal(vec_t.material, sca_t.material)
    assert np.array_equal(vec_t.colour, sca_t.colour)
    vec_t.check_consistency()


@pytest.mark.slow
@SETTINGS
@given(data=st.data(), terrain=terrains())
def test_reachable_windows_match_scalar(data, terrain):
    cell_x, cell_y = data.draw(point_arrays(terrain))
    got = reachable_windows(terrain, cell_x, cell_y)
    assert got.shape == (len(cell_x), (2 * DEPOSIT_RADIUS + 1) ** 2) and got.dtype == bool
    for i in range(len(cell_x)):
        want = np.zeros((2 * DEPOSIT_RADIUS + 1) ** 2, dtype=bool)
        reachable_window_scalar(terrain, int(cell_x[i]), int(cell_y[i]), want)
        assert got[i].tolist() == want.tolist()


@pytest.mark.slow
@SETTINGS
@given(data=st.data(), grid=material_grids(min_side=4, modes=("floor", "air")), overhangs=st.integers(0, 6),
       seed=st.integers(0, 2**32 - 1))
def test_windows_over_a_surface_match_scalar(data, grid, overhangs, seed):
    """Sky over a ground line, with a few cells hanging in the air: most windows take the
    open-sky shortcut of the flood, the ones under an overhang flood."""
    rng = np.random.default_rng(seed)
    grid = grid.copy()
    grid.reshape(-1)[rng.integers(0, grid.size, overhangs)] = ROCK
    terrain = make_terrain(grid)
    cell_x, cell_y = data.draw(point_arrays(terrain, max_size=40))
    got = reachable_windows(terrain, cell_x, cell_y)
    for i in range(len(cell_x)):
        want = np.zeros((2 * DEPOSIT_RADIUS + 1) ** 2, dtype=bool)
        reachable_window_scalar(terrain, int(cell_x[i]), int(cell_y[i]), want)
        assert got[i].tolist() == want.tolist()
    ones = np.ones(len(cell_x), dtype=np.int64)
    vec_t, left_v, sca_t, left_s = run_both(terrain, (cell_x, cell_y, ones, np.full(len(cell_x), SAND, np.uint8),
                                                       np.arange(1, len(cell_x) + 1, dtype=np.uint32)))
    assert left_v.tolist() == left_s.tolist()
    assert np.array_equal(vec_t.material, sca_t.material) and np.array_equal(vec_t.colour, sca_t.colour)


@pytest.mark.slow
@SETTINGS
@given(data=st.data(), terrain=terrains())
def test_deposit_conserves_and_stays_local(data, terrain):
    cell_x, cell_y, mass, material, colour = inputs = data.draw(deposit_inputs(terrain))
    before = copy.deepcopy(terrain)
    left = deposit(terrain, *inputs)
    terrain.check_consistency()
    assert ((left >= 0) & (left <= mass)).all()
    gained = terrain.solid_count() - before.solid_count()
    assert gained + int(left.sum()) == int(mass.sum())
    # Only air cells change, each into a solid cell of one of the depositors' materials.
    changed = np.flatnonzero(terrain.material != before.material)
    assert (before.material[changed] == AIR).all()
    assert len(changed) == gained
    # Per material: what was placed is the mass of that material that did not come back.
    for mat in (DIRT, SAND, ROCK, METAL):
        placed = int(np.count_nonzero(terrain.material[changed] == mat))
        sent = int(mass[material == mat].sum()) - int(left[material == mat].sum())
        assert placed == sent
    # Every placed cell is inside some depositor's 7x7 window (and so inside the world).
    px, py = changed % terrain.width, changed // terrain.width
    if len(changed):
        near = (np.abs(px[:, None] - cell_x[None, :]) <= DEPOSIT_RADIUS) \
            & (np.abs(py[:, None] - cell_y[None, :]) <= DEPOSIT_RADIUS) & (mass - left > 0)[None, :]
        assert near.any(axis=1).all()
    # A pixel whose window misses the world keeps all its mass.
    off_world = (cell_x < -DEPOSIT_RADIUS) | (cell_x >= terrain.width + DEPOSIT_RADIUS) \
        | (cell_y < -DEPOSIT_RADIUS) | (cell_y >= terrain.height + DEPOSIT_RADIUS)
    assert (left[off_world] == mass[off_world]).all()


def test_empty_deposit():
    terrain = make_terrain(np.zeros((4, 4), dtype=np.uint8))
    empty_i = np.zeros(0, dtype=np.int64)
    for fn in (deposit, deposit_scalar):
        left = fn(terrain, empty_i, empty_i, empty_i, np.zeros(0, np.uint8), np.zeros(0, np.uint32))
        assert len(left) == 0
    assert terrain.solid_count() == 0


# --------------------------------------------------------------- known cases
def _deposit_both(grid, cell_x, cell_y, mass, material, colour):
    args = (np.asarray(cell_x, np.int64), np.asarray(cell_y, np.int64), np.asarray(mass, np.int64),
            np.asarray(material, np.uint8), np.asarray(colour, np.uint32))
    terrain = make_terrain(grid)
    vec_t, left_v, sca_t, left_s = run_both(terrain, args)
    assert left_v.tolist() == left_s.tolist()
    assert np.array_equal(vec_t.material, sca_t.material) and np.array_equal(vec_t.colour, sca_t.colour)
    vec_t.check_consistency()
    return terrain, vec_t, left_v


def test_two_pixels_into_one_cell():
    grid = np.zeros((20, 20), dtype=np.uint8)
    before, after, left = _deposit_both(grid, [10, 10], [10, 10], [1, 1], [DIRT, SAND], [111, 222])
    assert left.tolist() == [0, 0]
    cells = placed_cells(before, after)
    assert len(cells) == 2
    # The lower-index pixel takes the target; the other takes the next cell of the
    # documented order: distance 1, lower first -> straight below.
    assert after.material[10 + 10 * 20] == DIRT and after.colour[10 + 10 * 20] == 111
    assert after.material[10 + 11 * 20] == SAND and after.colour[10 + 11 * 20] == 222


def test_mass_four_fills_four_cells_in_window():
    grid = np.zeros((20, 20), dtype=np.uint8)
    before, after, left = _deposit_both(grid, [7], [9], [4], [ROCK], [5])
    assert left.tolist() == [0]
    cells = placed_cells(before, after)
    xs, ys = cells % 20, cells // 20
    assert len(cells) == 4
    assert (np.abs(xs - 7) <= 3).all() and (np.abs(ys - 9) <= 3).all()
    # Nearest first, then lower, then left: the cell, below, left, right.
    assert sorted(zip(xs.tolist(), ys.tolist())) == sorted([(7, 9), (7, 10), (6, 9), (8, 9)])
    assert (after.material[cells] == ROCK).all()


def reachable_in_window(terrain, x, y):
    """Independent reference: the in-world air cells of the 7x7 window around (x, y)
    reachable from it through air (cells outside the world are air), 4-connected."""
    if terrain.is_solid(x, y):
        return set()
    seen, stack = {(x, y)}, [(x, y)]
    while stack:
        cx, cy = stack.pop()
        for nx, ny in ((cx + 1, cy), (cx - 1, cy), (cx, cy + 1), (cx, cy - 1)):
            if abs(nx - x) <= 3 and abs(ny - y) <= 3 and (nx, ny) not in seen and not terrain.is_solid(nx, ny):
                seen.add((nx, ny))
                stack.append((nx, ny))
    return {(cx, cy) for cx, cy in seen if 0 <= cx < terrain.width and 0 <= cy < terrain.height}


@SETTINGS
@given(terrain=terrains(min_side=8), seed=st.integers(0, 2**32 - 1), mass=st.integers(1, 9))
def test_heavy_pixel_stays_in_window(terrain, seed, mass):
    """A pixel of mass m fills min(m, reachable) cells, all reachable through air from its
    target within the 7x7 window."""
    rng = np.random.default_rng(seed)
    x, y = int(rng.integers(0, terrain.width)), int(rng.integers(0, terrain.height))
    reachable = reachable_in_window(terrain, x, y)
    free_in_window = len(reachable)
    before = copy.deepcopy(terrain)
    left = deposit(terrain, np.array([x]), np.array([y]), np.array([mass]), np.array([DIRT], np.uint8),
                   np.array([7], np.uint32))
    cells = placed_cells(before, terrain)
    assert len(cells) == min(mass, free_in_window)
    assert int(left[0]) == mass - len(cells)
    assert (np.abs(cells % terrain.width - x) <= 3).all() and (np.abs(cells // terrain.width - y) <= 3).all()
    assert {(int(c % terrain.width), int(c // terrain.width)) for c in cells} <= reachable


def test_target_inside_solid_deposits_nothing():
    """No air path from a solid target: the free cell two to the right is behind solid."""
    grid = np.full((9, 9), DIRT, dtype=np.uint8)
    grid[4, 6] = AIR
    before, after, left = _deposit_both(grid, [4], [4], [3], [SAND], [9])
    assert left.tolist() == [3]
    assert np.array_equal(after.material, before.material)


@pytest.mark.parametrize("thickness", [1, 2])
def test_pile_up_deposit_never_goes_behind_a_thin_wall(thickness):
    """50 pixels sticking at one cell beside a 1-2 px metal wall: the window reaches past
    the wall, but only cells reachable through air are filled (today ~12 % went behind
    a 1-px wall); what finds no room is returned."""
    grid = np.zeros((20, 20), dtype=np.uint8)
    grid[:, 10:10 + thickness] = METAL
    grid[15:, :] = ROCK
    n = 50
    before, after, left = _deposit_both(grid, [9] * n, [14] * n, [1] * n, [SAND] * n, [3] * n)
    cells = placed_cells(before, after)
    assert len(cells) and (cells % 20 < 10).all()  # all on the near side
    assert len(cells) + int(left.sum()) == n


def test_pile_up_on_one_cell():
    grid = np.zeros((30, 30), dtype=np.uint8)
    n = 60
    before, after, left = _deposit_both(grid, [15] * n, [15] * n, [1] * n, [DIRT] * n,
                                        list(range(1, n + 1)))
    # The 7x7 window holds 49 cells; the lowest-index pixels take them.
    assert left.tolist() == [0] * 49 + [1] * (n - 49)
    cells = placed_cells(before, after)
    assert len(cells) == 49
    assert sorted(after.colour[cells].tolist()) == list(range(1, 50))
    assert after.colour[15 + 15 * 30] == 1  # pixel 0 takes the target


def test_nothing_outside_the_world():
    grid = np.zeros((5, 5), dtype=np.uint8)
    # At a corner: only the cells of the window that are inside count.
    before, after, left = _deposit_both(grid, [0], [0], [9], [DIRT], [1])
    assert after.solid_count() == 9 - int(left[0])
    assert int(left[0]) == 0  # the 4x4 quarter of the window inside the world holds 16 >= 9
    before, after, left = _deposit_both(grid, [-1, 7, 2, 2], [2, 2, -4, 9], [9, 9, 9, 9],
                                        [DIRT] * 4, [1] * 4)
    # (-1, 2): window x in -4..2 -> 3 columns x 5 rows = 15 free cells >= 9.
    assert int(left[0]) == 0
    # (7, 2): only the column x=4 is inside -> 5 cells.
    assert int(left[1]) == 4
    # (2, -4) lies 4 above the world: its window misses it; (2, 9) too.
    assert int(left[2]) == 9 and int(left[3]) == 9
    assert after.solid_count() == 36 - int(left.sum())


def test_full_world_returns_everything():
    grid = np.full((6, 6), METAL, dtype=np.uint8)
    before, after, left = _deposit_both(grid, [2, 3, -1], [2, 3, 0], [5, 1, 9], [DIRT] * 3, [1] * 3)
    assert left.tolist() == [5, 1, 9]
    assert np.array_equal(after.material, before.material)


# --------------------------------------------------------------- nearest free
def nearest_free_brute(terrain, x, y, fresh=None):
    """Independent definition of the documented rule (tiers 3, 8, 32; the sky is air):
    ``(found, cx, cy)``.  Without ``fresh`` the square's nearest air cell by (d², lower,
    left); with it, an air cell reached in the fewest 4-connected moves through air,
    loose and fresh cells inside the square, ties by (d², lower, left)."""
    w, h = terrain.width, terrain.height
    fresh_set = None if fresh is None else set(np.asarray(fresh).tolist())

    def in_region(cx, cy):
        return 0 <= cx < w and -h <= cy < h

    def air(cx, cy):
        return cy < 0 or terrain.material[cx + cy * w] == AIR

    def loose(cx, cy):
        return cy >= 0 and terrain.loose[cx + cy * w] != 0

    def key(cx, cy):
        return ((cx - x) ** 2 + (cy - y) ** 2, -(cy - y), cx - x)

    for r in UNBURY_RADII:
        square = [(cx, cy) for cy in range(y - r, y + r + 1) for cx in range(x - r, x + r + 1)
                  if in_region(cx, cy)]
        if fresh_set is None:
            free = [c for c in square if air(*c)]
            if free:
                return (True, *min(free, key=lambda c: key(*c)))
            continue
        seen, layer = {(x, y)}, [(x, y)]
        while layer:
            nxt = []
            for cx, cy in layer:
                for n in ((cx + 1, cy), (cx - 1, cy), (cx, cy + 1), (cx, cy - 1)):
                    if n in seen or abs(n[0] - x) > r or abs(n[1] - y) > r or not in_region(*n):
                        continue
                    if air(*n) or loose(*n) or n[0] + n[1] * w in fresh_set:
                        seen.add(n)
                        nxt.append(n)
            targets = [c for c in nxt if air(*c)]
            if targets:
                return (True, *min(targets, key=lambda c: key(*c)))
            layer = nxt
    return False, x, y


def _nearest_both(terrain, xs, ys, fresh=None):
    found, fx, fy = nearest_free(terrain, xs, ys, fresh)
    vector = list(zip(found.tolist(), fx.tolist(), fy.tolist()))
    scalar = [tuple(int(v) if i else bool(v) for i, v in enumerate(nearest_free_scalar(terrain, int(x), int(y), fresh)))
              for x, y in zip(xs, ys)]
    assert vector == scalar
    if compiled_module.available():  # the third path: the same twin under numba
        kernel = compiled_module.compiled(nearest_free_cell)
        compiled = [(bool(f), int(cx), int(cy)) for f, cx, cy in (
            kernel(terrain.material, terrain.loose, terrain.width, terrain.height, int(x), int(y),
                   NO_CELLS if fresh is None else fresh, fresh is not None) for x, y in zip(xs, ys))]
        assert compiled == scalar
    return vector


@st.composite
def buried_cases(draw, max_side=24):
    terrain = draw(terrains(max_side=max_side))
    w, h = terrain.width, terrain.height
    xs = np.array(draw(st.lists(st.integers(0, w - 1), min_size=1, max_size=6)), dtype=np.int64)
    ys = np.array(draw(st.lists(st.integers(0, h - 1), min_size=len(xs), max_size=len(xs))), dtype=np.int64)
    solid = np.flatnonzero(terrain.material)
    fresh = None
    if draw(st.booleans()) and len(solid):
        fresh = np.unique(np.array(draw(st.lists(st.sampled_from(solid.tolist()), max_size=60)), dtype=np.int64))
    if draw(st.booleans()) and len(solid):  # some cells loose (deposited), as piles are
        loose = np.zeros(w * h, dtype=np.uint8)
        loose[draw(st.lists(st.sampled_from(solid.tolist()), max_size=60))] = 1
        terrain.set_loose(loose)
    return terrain, xs, ys, fresh


@SETTINGS
@given(case=buried_cases())
def test_nearest_free_matches_scalar_and_definition(case):
    terrain, xs, ys, fresh = case
    got = _nearest_both(terrain, xs, ys, fresh)
    for (x, y), answer in zip(zip(xs.tolist(), ys.tolist()), got):
        assert answer == nearest_free_brute(terrain, x, y, fresh)


@pytest.mark.slow
@settings(deadline=None, max_examples=30)
@given(seed=st.integers(0, 2**32 - 1), holes=st.integers(0, 4), side=st.integers(40, 100),
       fill=st.floats(0.0, 1.0))
def test_nearest_free_deeply_buried(seed, holes, side, fill):
    """Mostly solid worlds, part of it fresh: both twins reach the last tier and agree; a
    cell more than 32 from any reachable air is not found (the pixel waits)."""
    rng = np.random.default_rng(seed)
    grid = np.full((side, side), ROCK, dtype=np.uint8)
    hx, hy = rng.integers(0, side, holes), rng.integers(0, side, holes)
    grid[hy, hx] = AIR
    terrain = make_terrain(grid)
    solid = np.flatnonzero(terrain.material)
    fresh = np.sort(solid[rng.random(len(solid)) < fill])
    xs = np.concatenate([rng.integers(0, side, 6), [side // 2]])
    ys = np.concatenate([rng.integers(0, side, 6), [side - 1]])
    for f in (None, fresh):
        got = _nearest_both(terrain, xs, ys, f)
        for (x, y), answer in zip(zip(xs.tolist(), ys.tolist()), got):
            if abs(x - side // 2) + abs(y - side // 2) < 3:  # the brute force is slow: spot checks
                assert answer == nearest_free_brute(terrain, x, y, f)
    assert not _nearest_both(make_terrain(np.full((100, 100), ROCK, np.uint8)), np.array([50]),
                             np.array([60]))[0][0]  # 61 rows from the sky, no air within 32


def test_nearest_free_goes_to_the_sky_over_a_full_world():
    """The sky (up to one world height above it) is air: near the top a pixel in a full
    world goes up, not nowhere."""
    terrain = make_terrain(np.full((7, 5), DIRT, dtype=np.uint8))
    assert _nearest_both(terrain, np.array([2]), np.array([3])) == [(True, 2, -1)]


def test_nearest_free_never_crosses_old_solid():
    """A 10-px metal wall, fresh dirt on its left over a buried pixel: the nearest air by
    distance is behind the wall (11 px), but the pixel walks out through the fresh dirt to
    the left (16 px) -- not over the wall through the sky either, which takes more moves."""
    grid = np.zeros((40, 64), dtype=np.uint8)
    grid[:, 30:40] = METAL
    grid[:, 14:30] = DIRT
    terrain = make_terrain(grid)
    fresh = np.sort(np.flatnonzero(terrain.material == DIRT))
    assert _nearest_both(terrain, np.array([29]), np.array([20]), fresh) == [(True, 13, 20)]
    # Without history the square's nearest air wins, behind the wall.
    assert _nearest_both(terrain, np.array([29]), np.array([20])) == [(True, 40, 20)]


def test_nearest_free_known_ties():
    grid = np.full((9, 9), DIRT, dtype=np.uint8)
    for x, y in [(4, 2), (4, 6), (2, 4), (6, 4)]:  # four cells at distance 2
        grid[y, x] = AIR

    def both(terrain, x, y, fresh=None):
        answer = _nearest_both(terrain, np.array([x]), np.array([y]), fresh)[0]
        assert answer == nearest_free_brute(terrain, x, y, fresh)
        return answer[1:]

    all_fresh = np.sort(np.flatnonzero(make_terrain(grid).material))
    for fresh in (None, all_fresh):
        terrain = make_terrain(grid)
        # Lower wins the tie: (4, 6).
        assert both(terrain, 4, 4, fresh) == (4, 6)
    grid[6, 4] = DIRT
    for fresh in (None, np.sort(np.flatnonzero(make_terrain(grid).material))):
        terrain = make_terrain(grid)
        # Then, at equal height, left wins: (2, 4) over (6, 4).
        assert both(terrain, 4, 4, fresh) == (2, 4)
        # An air cell is its own nearest (without history).
    assert both(make_terrain(grid), 2, 4) == (2, 4)


def test_nearest_free_empty_input():
    terrain = make_terrain(np.zeros((3, 3), dtype=np.uint8))
    found, x, y = nearest_free(terrain, np.zeros(0, np.int64), np.zeros(0, np.int64))
    assert len(found) == len(x) == len(y) == 0


def test_no_whole_world_scan_is_left():
    """A buried pixel costs a bounded local search: the whole-world scan is gone."""
    from pixel_terrain.engine.kernels import deposit as module
    assert not hasattr(module, "nearest_free_cell_global")


@pytest.mark.parametrize("kernel", [deposit, deposit_scalar])
def test_deposit_then_consistent_counts(kernel):
    rng = np.random.default_rng(3)
    grid = np.where(rng.random((30, 30)) < 0.5, DIRT, AIR).astype(np.uint8)
    terrain = make_terrain(grid)
    n = 40
    kernel(terrain, rng.integers(-5, 35, n), rng.integers(-5, 35, n), rng.integers(1, 10, n),
           rng.choice([DIRT, SAND, ROCK, METAL], n).astype(np.uint8), rng.integers(1, 2**32, n).astype(np.uint32))
    terrain.check_consistency()
    assert terrain.solid_count() == int(np.count_nonzero(terrain.material))
    counts = np.bincount(terrain.material, minlength=256)
    counts[0] = 0
    assert np.array_equal(terrain.solid_count_by_material(), counts)


@pytest.mark.slow
def test_nearest_free_many_points_chunked():
    """Hundreds of points that need the widest tier, with and without fresh cells: the
    candidate grid is chunked and both twins agree."""
    from unittest import mock

    from pixel_terrain.engine.kernels import deposit as module
    side = 130
    c = side // 2
    grid = np.full((side, side), ROCK, dtype=np.uint8)
    grid[c, c] = AIR
    grid[c - 30, c + 31] = AIR
    terrain = make_terrain(grid)
    rng = np.random.default_rng(11)
    angle = rng.uniform(0, 2 * np.pi, 300)
    dist = rng.uniform(9, 30, 300)
    xs = np.round(c + dist * np.cos(angle)).astype(np.int64)
    ys = np.round(c + dist * np.sin(angle)).astype(np.int64)
    fresh = np.sort(np.flatnonzero(terrain.material))
    with mock.patch.object(module, "_GRID_CELLS", 5000):
        for f in (None, fresh):
            got = _nearest_both(terrain, xs, ys, f)
            assert all(found for found, _, _ in got)


def test_deposit_many_pixels_matches_scalar():
    rng = np.random.default_rng(8)
    grid = np.where(rng.random((40, 40)) < 0.6, SAND, AIR).astype(np.uint8)
    terrain = make_terrain(grid)
    n = 400
    args = (rng.integers(-5, 45, n), rng.integers(-5, 45, n), rng.integers(1, 10, n),
            rng.choice([DIRT, SAND, ROCK, METAL], n).astype(np.uint8),
            rng.integers(1, 2**32, n).astype(np.uint32))
    vec_t, left_v, sca_t, left_s = run_both(terrain, args)
    assert left_v.tolist() == left_s.tolist()
    assert np.array_equal(vec_t.material, sca_t.material) and np.array_equal(vec_t.colour, sca_t.colour)
    assert vec_t.solid_count() - terrain.solid_count() + int(left_v.sum()) == int(args[2].sum())
    vec_t.check_consistency()
