"""deposit / nearest_free (numpy) against deposit_scalar / nearest_free_scalar."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pixel_terrain.engine.deposit import DEPOSIT_RADIUS, deposit, deposit_scalar, nearest_free, nearest_free_scalar
from pixel_terrain.engine.materials import AIR, DIRT, METAL, ROCK, SAND
from strategies import deposit_inputs, make_terrain, point_arrays, terrains

SETTINGS = settings(deadline=None)


def run_both(terrain, inputs):
    vec_t, sca_t = copy.deepcopy(terrain), copy.deepcopy(terrain)
    left_v = deposit(vec_t, *inputs)
    left_s = deposit_scalar(sca_t, *inputs)
    return vec_t, left_v, sca_t, left_s


def placed_cells(before, after):
    return np.flatnonzero((before.material == AIR) & (after.material != AIR))


# ------------------------------------------------------------ twin agreement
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


@SETTINGS
@given(terrain=terrains(min_side=8), seed=st.integers(0, 2**32 - 1), mass=st.integers(1, 9))
def test_heavy_pixel_stays_in_window(terrain, seed, mass):
    rng = np.random.default_rng(seed)
    x, y = int(rng.integers(0, terrain.width)), int(rng.integers(0, terrain.height))
    xs, ys = np.mgrid[x - 3:x + 4, y - 3:y + 4]
    inside = (xs >= 0) & (xs < terrain.width) & (ys >= 0) & (ys < terrain.height)
    free_in_window = int(np.count_nonzero(~terrain.are_solid(xs[inside], ys[inside])))
    before = copy.deepcopy(terrain)
    left = deposit(terrain, np.array([x]), np.array([y]), np.array([mass]), np.array([DIRT], np.uint8),
                   np.array([7], np.uint32))
    cells = placed_cells(before, terrain)
    assert len(cells) == min(mass, free_in_window)
    assert int(left[0]) == mass - len(cells)
    assert (np.abs(cells % terrain.width - x) <= 3).all() and (np.abs(cells // terrain.width - y) <= 3).all()


def test_target_inside_solid_goes_to_neighbour():
    grid = np.full((9, 9), DIRT, dtype=np.uint8)
    grid[4, 6] = AIR  # one free cell, two to the right of the target
    before, after, left = _deposit_both(grid, [4], [4], [3], [SAND], [9])
    assert left.tolist() == [2]
    assert after.material[6 + 4 * 9] == SAND
    assert after.solid_count() == 81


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
def nearest_free_brute(terrain, x, y) -> int:
    """Independent definition: nearest air cell by distance, then lower (larger y), then left."""
    best = None
    for cy in range(terrain.height):
        for cx in range(terrain.width):
            if terrain.material[cx + cy * terrain.width] == AIR:
                key = ((cx - x) ** 2 + (cy - y) ** 2, -cy, cx)
                if best is None or key < best[0]:
                    best = (key, cx + cy * terrain.width)
    return -1 if best is None else best[1]


@SETTINGS
@given(data=st.data(), terrain=terrains())
def test_nearest_free_matches_scalar(data, terrain):
    xs, ys = data.draw(point_arrays(terrain, max_size=20))
    found = nearest_free(terrain, xs, ys)
    assert found.dtype == np.int64 and found.shape == xs.shape
    expected = [nearest_free_scalar(terrain, int(x), int(y)) for x, y in zip(xs, ys)]
    assert found.tolist() == expected


@SETTINGS
@given(data=st.data(), terrain=terrains(max_side=16))
def test_nearest_free_scalar_matches_definition(data, terrain):
    xs, ys = data.draw(point_arrays(terrain, max_size=8))
    for x, y in zip(xs.tolist(), ys.tolist()):
        assert nearest_free_scalar(terrain, x, y) == nearest_free_brute(terrain, x, y)


@settings(deadline=None, max_examples=40)
@given(seed=st.integers(0, 2**32 - 1), holes=st.integers(0, 4), side=st.integers(40, 130),
       far=st.integers(0, 80))
def test_nearest_free_deeply_buried(seed, holes, side, far):
    """Mostly solid worlds: the search must reach past its small discs (and outside)."""
    rng = np.random.default_rng(seed)
    grid = np.full((side, side), ROCK, dtype=np.uint8)
    hx, hy = rng.integers(0, side, holes), rng.integers(0, side, holes)
    grid[hy, hx] = AIR
    terrain = make_terrain(grid)
    xs = np.concatenate([rng.integers(0, side, 6), [side // 2, -far, side + far, 0]])
    ys = np.concatenate([rng.integers(0, side, 6), [side // 2, side // 2, -far, side + far]])
    found = nearest_free(terrain, xs, ys)
    expected = [nearest_free_scalar(terrain, int(x), int(y)) for x, y in zip(xs, ys)]
    assert found.tolist() == expected
    if holes == 0:
        assert (found == -1).all()
    else:
        assert (terrain.material[found] == AIR).all()
    terrain.check_consistency()


@settings(deadline=None, max_examples=60)
@given(holes=st.lists(st.tuples(st.integers(-60, 60), st.integers(-60, 60)), min_size=1, max_size=3),
       qx=st.integers(-3, 3), qy=st.integers(-3, 3))
def test_nearest_free_holes_around_a_buried_point(holes, qx, qy):
    """A few holes at chosen offsets from a buried point: some just inside, some just
    outside each search radius, where a square search would pick a corner too early."""
    side = 130
    c = side // 2
    grid = np.full((side, side), ROCK, dtype=np.uint8)
    for dx, dy in holes:
        if (dx, dy) != (qx, qy):
            grid[c + dy, c + dx] = AIR
    terrain = make_terrain(grid)
    x, y = c + qx, c + qy
    expected = nearest_free_brute(terrain, x, y) if terrain.solid_count() < side * side else -1
    assert nearest_free_scalar(terrain, x, y) == expected
    assert nearest_free(terrain, np.array([x]), np.array([y])).tolist() == [expected]


@pytest.mark.parametrize("r", [3, 8, 20, 48])
def test_nearest_free_beats_the_square_corner(r):
    """Free cells at the corner of an r-square (d^2 = 2r^2) and just past its edge
    (d^2 = (r+1)^2 < 2r^2): the one past the edge is nearer."""
    side = 2 * r + 20
    c = side // 2
    grid = np.full((side, side), DIRT, dtype=np.uint8)
    grid[c + r, c + r] = AIR
    grid[c, c + r + 1] = AIR
    terrain = make_terrain(grid)
    expected = (c + r + 1) + c * side
    assert nearest_free_scalar(terrain, c, c) == expected
    assert nearest_free(terrain, np.array([c]), np.array([c])).tolist() == [expected]


def test_nearest_free_full_world():
    terrain = make_terrain(np.full((7, 5), DIRT, dtype=np.uint8))
    xs = np.array([0, 3, -10, 20, 2])
    ys = np.array([0, 3, -10, 20, 6])
    assert nearest_free(terrain, xs, ys).tolist() == [-1] * 5
    assert [nearest_free_scalar(terrain, int(x), int(y)) for x, y in zip(xs, ys)] == [-1] * 5


def test_nearest_free_known_ties():
    grid = np.full((9, 9), DIRT, dtype=np.uint8)
    for x, y in [(4, 2), (4, 6), (2, 4), (6, 4)]:  # four cells at distance 2
        grid[y, x] = AIR

    def both(terrain, x, y):
        vector = nearest_free(terrain, np.array([x]), np.array([y])).tolist()
        assert vector == [nearest_free_scalar(terrain, x, y)] == [nearest_free_brute(terrain, x, y)]
        return vector[0]

    # Lower wins the tie: (4, 6).
    assert both(make_terrain(grid), 4, 4) == 4 + 6 * 9
    grid[6, 4] = DIRT
    terrain = make_terrain(grid)
    # Then, at equal height, left wins: (2, 4) over (6, 4).
    assert both(terrain, 4, 4) == 2 + 4 * 9
    # An air cell is its own nearest.
    assert both(terrain, 2, 4) == 2 + 4 * 9
    # The same ties far away (past the disc searches) and from outside the world.
    grid = np.full((120, 120), ROCK, dtype=np.uint8)
    grid[60, 0] = AIR
    grid[60, 118] = AIR  # (0, 60) and (118, 60) are both 59 from (59, 60)
    terrain = make_terrain(grid)
    assert both(terrain, 59, 60) == 0 + 60 * 120
    grid[119, 59] = AIR  # (59, 119) is 59 away too, and lower: it wins
    terrain = make_terrain(grid)
    assert both(terrain, 59, 60) == 59 + 119 * 120
    assert both(terrain, -5, 60) == 0 + 60 * 120


def test_nearest_free_empty_input():
    terrain = make_terrain(np.zeros((3, 3), dtype=np.uint8))
    assert len(nearest_free(terrain, np.zeros(0, np.int64), np.zeros(0, np.int64))) == 0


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


def test_nearest_free_many_points_chunked():
    """Hundreds of points that need the widest disc: the candidate grid is chunked."""
    side = 130
    c = side // 2
    grid = np.full((side, side), ROCK, dtype=np.uint8)
    grid[c, c] = AIR
    grid[c - 30, c + 33] = AIR
    terrain = make_terrain(grid)
    rng = np.random.default_rng(11)
    angle = rng.uniform(0, 2 * np.pi, 700)
    dist = rng.uniform(21, 47, 700)
    xs = np.round(c + dist * np.cos(angle)).astype(np.int64)
    ys = np.round(c + dist * np.sin(angle)).astype(np.int64)
    xs = np.concatenate([xs, [-40, side + 40]])  # and two that need the whole-world search
    ys = np.concatenate([ys, [c, c]])
    found = nearest_free(terrain, xs, ys)
    expected = [nearest_free_scalar(terrain, int(x), int(y)) for x, y in zip(xs, ys)]
    assert found.tolist() == expected
    d2 = [(int(x) - c) ** 2 + (int(y) - c) ** 2 for x, y in zip(xs, ys)]
    d2b = [(int(x) - c - 33) ** 2 + (int(y) - c + 30) ** 2 for x, y in zip(xs, ys)]
    centre, other = c + c * side, (c + 33) + (c - 30) * side
    assert found.tolist() == [centre if a <= b else other for a, b in zip(d2, d2b)]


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
