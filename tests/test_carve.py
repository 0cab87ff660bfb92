"""carve (numpy) against carve_scalar (the seed's explode loop), plus invariants: the
hardness crater, the seed's chance rule, the ejecta curtain and the radial launch."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pixel_terrain.engine.kernels.carve import Debris, carve, carve_scalar
from pixel_terrain.engine.world.materials import AIR, DIRT, METAL, ROCK, SAND, MaterialTable
from strategies import explosions, make_terrain, seeds, terrains

SETTINGS = settings(deadline=None)
STRENGTH = MaterialTable().strength_column
COLUMNS = ("x", "y", "vx", "vy", "material", "colour", "mass")
DTYPES = dict(x=np.float64, y=np.float64, vx=np.float64, vy=np.float64, material=np.uint8,
              colour=np.uint32, mass=np.int64)


def run(kernel, terrain, seed, strength=STRENGTH, **kw):
    terrain = copy.deepcopy(terrain)
    rng = np.random.default_rng(seed)
    debris = kernel(terrain, strength, rng=rng, **kw)
    return terrain, debris, rng


def with_rubble(terrain, seed):
    """``terrain`` with about a third of its solid cells marked loose (deposited rubble)."""
    if seed is None:
        return terrain
    terrain = copy.deepcopy(terrain)
    solid = np.flatnonzero(terrain.material != AIR)
    chosen = solid[np.random.default_rng(seed).random(len(solid)) < 0.35]
    terrain.write(chosen, terrain.material[chosen], terrain.colour[chosen], loose=True)
    return terrain


def surface_normal(terrain, x, y, radius):
    """Independent reference: the unit vector opposite the mean offset of the solid cells
    whose centre is inside the blast, or None when that offset is under r / 8 (buried)."""
    cells = np.flatnonzero(in_blast(terrain.width, terrain.height, x, y, radius).reshape(-1)
                           & (terrain.material != AIR))
    if len(cells) == 0:
        return None
    mx = float(np.mean(cells % terrain.width + 0.5)) - x
    my = float(np.mean(cells // terrain.width + 0.5)) - y
    length = math.hypot(mx, my)
    if length < radius / 8 + 1e-9:
        return None
    return -mx / length, -my / length


def in_blast(width, height, x, y, radius):
    """Independent reference: cells whose centre is strictly inside the radius."""
    out = np.zeros((height, width), dtype=bool)
    for j in range(height):
        for i in range(width):
            dx, dy = i + 0.5 - x, j + 0.5 - y
            out[j, i] = dx * dx + dy * dy < radius * radius
    return out


# ------------------------------------------------------------ twin agreement
@SETTINGS
@given(data=st.data(), terrain=terrains(), seed=seeds(), rubble=st.none() | st.integers(0, 2**32 - 1))
def test_vector_matches_scalar(data, terrain, seed, rubble):
    terrain = with_rubble(terrain, rubble)
    kw = data.draw(explosions(terrain))
    vec_t, vec_d, vec_rng = run(carve, terrain, seed, **kw)
    sca_t, sca_d, sca_rng = run(carve_scalar, terrain, seed, **kw)
    assert isinstance(vec_d, Debris) and isinstance(sca_d, Debris)
    assert len(vec_d) == len(sca_d)
    for name in COLUMNS:
        v, s = getattr(vec_d, name), getattr(sca_d, name)
        assert v.dtype == DTYPES[name] and s.dtype == DTYPES[name], name
        assert v.shape == s.shape == (len(vec_d),), name
        assert v.tobytes() == s.tobytes(), name  # bit for bit (also -0.0 vs 0.0)
    assert np.array_equal(vec_t.material, sca_t.material)
    assert np.array_equal(vec_t.colour, sca_t.colour)
    assert vec_rng.bit_generator.state == sca_rng.bit_generator.state
    # Both consumed the same stream: the next draws agree too.
    assert vec_rng.random() == sca_rng.random()
    vec_t.check_consistency()
    sca_t.check_consistency()


# ---------------------------------------------------------------- invariants
@pytest.mark.slow
@SETTINGS
@given(data=st.data(), terrain=terrains(), seed=seeds(), scalar=st.booleans(),
       rubble=st.none() | st.integers(0, 2**32 - 1))
def test_invariants(data, terrain, seed, scalar, rubble):
    terrain = with_rubble(terrain, rubble)
    kw = data.draw(explosions(terrain))
    kernel = carve_scalar if scalar else carve
    after, debris, _ = run(kernel, terrain, seed, **kw)
    after.check_consistency()
    before_m, after_m = terrain.material, after.material
    removed = (before_m != AIR) & (after_m == AIR)
    # Only removals happen, and only inside the blast.
    assert (after_m[after_m != before_m] == AIR).all()
    blast = in_blast(terrain.width, terrain.height, kw["x"], kw["y"], kw["radius"]).reshape(-1)
    assert not (removed & ~blast).any()
    # Mass is conserved, in total and per material.
    assert int(debris.mass.sum()) == int(removed.sum()) == terrain.solid_count() - after.solid_count()
    for mat in (DIRT, SAND, ROCK, METAL):
        assert int(debris.mass[debris.material == mat].sum()) == int((removed & (before_m == mat)).sum())
    # Metal is indestructible.
    assert not (removed & (before_m == METAL)).any()
    # Soft materials (strength 0) and rubble (loose, not metal) in the blast are all removed.
    soft = blast & ((before_m == DIRT) | (before_m == SAND) | ((terrain.loose != 0) & (before_m != METAL)))
    assert removed[soft].all()
    if kw["hardness"]:
        # A clean crater: exactly the cells whose blast intensity 1 - (d/r)^2 exceeds
        # their strength (rock 0.6) are gone.
        w = terrain.width
        cells = np.arange(terrain.width * terrain.height)
        ddx, ddy = cells % w + 0.5 - kw["x"], cells // w + 0.5 - kw["y"]
        intact_rock = (before_m == ROCK) & (terrain.loose == 0)
        radius = kw["radius"]
        inside = ddx * ddx + ddy * ddy < radius * radius * (1.0 - STRENGTH[ROCK])
        assert np.array_equal(removed[intact_rock], (blast & inside)[intact_rock])
    res = kw["resolution"]
    assert ((debris.mass >= 1) & (debris.mass <= res * res)).all()
    assert (debris.material != AIR).all()
    # Every debris pixel starts at the centre of an air cell inside the world, one that it came from.
    cx, cy = np.floor(debris.x).astype(np.int64), np.floor(debris.y).astype(np.int64)
    assert (debris.x == cx + 0.5).all() and (debris.y == cy + 0.5).all()
    assert ((cx >= 0) & (cx < terrain.width) & (cy >= 0) & (cy < terrain.height)).all()
    cells = cx + cy * terrain.width
    assert (after_m[cells] == AIR).all()
    assert removed[cells].all()
    assert (before_m[cells] == debris.material).all()
    assert (terrain.colour[cells] == debris.colour).all()
    # One debris per 4-connected piece of the removed cells of one (destruction block, material).
    w = terrain.width
    removed_cells = set(np.flatnonzero(removed).tolist())

    def group(c):
        return (c // w) // res, (c % w) // res, int(before_m[c])

    pieces = 0
    seen: set[int] = set()
    for start in sorted(removed_cells):
        if start in seen:
            continue
        pieces += 1
        seen.add(start)
        stack = [start]
        while stack:
            c = stack.pop()
            for n, ok in ((c - 1, c % w > 0), (c + 1, c % w < w - 1), (c - w, True), (c + w, True)):
                if ok and n in removed_cells and n not in seen and group(n) == group(c):
                    seen.add(n)
                    stack.append(n)
    assert pieces == len(debris)
    # Speeds: finite; without gravity no faster than debris_speed (with it, ejecta are
    # lifted against gravity).
    speed = np.hypot(debris.vx, debris.vy)
    assert np.isfinite(debris.vx).all() and np.isfinite(debris.vy).all()
    if kw["gravity"] == 0.0:
        assert (speed <= kw["debris_speed"] * (1 + 1e-12)).all()
        normal = surface_normal(terrain, kw["x"], kw["y"], kw["radius"]) if len(debris) else None
        if kw["upward"] and normal is not None and kw["jitter"] <= 0.15:
            # Ejecta leave through the surface: their velocity has a positive share along
            # its normal (the curtain is at most 71.6 degrees off it, the jitter 12.2).
            assert (debris.vx * normal[0] + debris.vy * normal[1] > 0).all()


@SETTINGS
@given(terrain=terrains(), seed=seeds(), x=st.floats(-10, 50), y=st.floats(-10, 50),
       resolution=st.integers(1, 4), upward=st.booleans())
def test_radius_zero_removes_nothing(terrain, seed, x, y, resolution, upward):
    for kernel in (carve, carve_scalar):
        after, debris, rng = run(kernel, terrain, seed, x=x, y=y, radius=0.0,
                                 resolution=resolution, upward=upward)
        assert len(debris) == 0
        assert np.array_equal(after.material, terrain.material)
        assert np.array_equal(after.colour, terrain.colour)


@pytest.mark.slow
@SETTINGS
@given(data=st.data(), terrain=terrains(), seed=seeds())
def test_resolution_one_gives_one_debris_per_cell(data, terrain, seed):
    kw = data.draw(explosions(terrain))
    kw["resolution"] = 1
    for kernel in (carve, carve_scalar):
        after, debris, _ = run(kernel, terrain, seed, **kw)
        removed = np.flatnonzero((terrain.material != AIR) & (after.material == AIR))
        assert (debris.mass == 1).all()
        cells = (np.floor(debris.x) + np.floor(debris.y) * terrain.width).astype(np.int64)
        assert sorted(cells.tolist()) == removed.tolist()
        assert (debris.material == terrain.material[cells]).all()
        assert (debris.colour == terrain.colour[cells]).all()


# --------------------------------------------------------------- known cases
def test_small_blast_exact_cells():
    grid = np.full((10, 10), DIRT, dtype=np.uint8)
    terrain = make_terrain(grid)
    for kernel in (carve, carve_scalar):
        # Radius 1 at a cell corner: the four cells around it (centres at distance 0.707).
        after, debris, _ = run(kernel, terrain, 0, x=5.0, y=5.0, radius=1.0, resolution=1)
        gone = np.argwhere(after.material_grid() == AIR)
        assert sorted(map(tuple, gone.tolist())) == [(4, 4), (4, 5), (5, 4), (5, 5)]
        assert len(debris) == 4
        # Radius 1 at a cell centre: only that cell (neighbour centres are at exactly 1,
        # and the inequality is strict).
        after, debris, _ = run(kernel, terrain, 0, x=2.5, y=7.5, radius=1.0, resolution=3)
        assert np.argwhere(after.material_grid() == AIR).tolist() == [[7, 2]]
        assert debris.mass.tolist() == [1]


def test_resolution_groups_blocks():
    grid = np.full((8, 8), SAND, dtype=np.uint8)
    terrain = make_terrain(grid)
    for kernel in (carve, carve_scalar):
        after, debris, _ = run(kernel, terrain, 1, x=4.0, y=4.0, radius=100.0, resolution=4)
        assert after.solid_count() == 0
        assert sorted(debris.mass.tolist()) == [16, 16, 16, 16]
        # Each group starts at its first (row-major) cell: the block's top-left.
        assert sorted(zip(debris.x.tolist(), debris.y.tolist())) == \
            [(0.5, 0.5), (0.5, 4.5), (4.5, 0.5), (4.5, 4.5)]


def test_materials_split_groups():
    grid = np.zeros((4, 4), dtype=np.uint8)
    grid[:, :2] = DIRT
    grid[:, 2:] = SAND
    grid[0, 0] = METAL
    terrain = make_terrain(grid)
    for kernel in (carve, carve_scalar):
        after, debris, _ = run(kernel, terrain, 2, x=2.0, y=2.0, radius=50.0, resolution=4)
        assert after.material_grid().tolist() == [[METAL, 0, 0, 0]] + [[0] * 4] * 3
        assert sorted(zip(debris.material.tolist(), debris.mass.tolist())) == [(DIRT, 7), (SAND, 8)]


def test_hardness_carves_a_clean_disc_of_radius_r_sqrt_of_one_minus_strength():
    """Rock (0.6) in a radius-20 blast loses every cell within 20 * sqrt(0.4) = 12.65 of
    the centre and nothing else: no survivors inside, no holes outside."""
    grid = np.full((40, 40), ROCK, dtype=np.uint8)
    terrain = make_terrain(grid)
    for kernel in (carve, carve_scalar):
        after, debris, _ = run(kernel, terrain, 3, x=20.0, y=20.0, radius=20.0, resolution=1)
        j, i = np.mgrid[0:40, 0:40]
        d = np.hypot(i + 0.5 - 20.0, j + 0.5 - 20.0)
        gone = after.material_grid() == AIR
        assert np.array_equal(gone, d < 20.0 * math.sqrt(0.4))
        assert int(debris.mass.sum()) == int(gone.sum())
        # The same mass the chance rule removes on average: (1 - s) pi r^2.
        assert gone.sum() == pytest.approx(0.4 * math.pi * 20.0 ** 2, rel=0.03)


def test_a_cells_own_strength_beats_its_materials_and_rubble_has_none():
    grid = np.full((30, 30), ROCK, dtype=np.uint8)
    grid[:, 20:] = METAL
    terrain = make_terrain(grid)
    strength = np.full(900, np.nan)
    strength[15 * 30 + 15] = 1.0   # a rock cell at the centre that cannot break
    strength[15 * 30 + 5] = 0.0    # a rock cell far out that breaks like dirt
    terrain.set_property_overrides(strength=strength)
    rubble = np.array([4 * 30 + 15, 15 * 30 + 22])  # loose rock at d = 11, loose metal at d = 7
    terrain.write(rubble, terrain.material[rubble], terrain.colour[rubble], loose=True)
    for kernel in (carve, carve_scalar):
        after, _, _ = run(kernel, terrain, 0, x=15.5, y=15.5, radius=12.0, resolution=1)
        grid_after = after.material_grid()
        assert grid_after[15, 15] == ROCK          # own strength 1.0
        assert grid_after[15, 5] == AIR            # own strength 0 at d = 10 > 12 * sqrt(0.4)
        assert grid_after[15, 4] == ROCK           # its neighbour is plain rock at d = 11
        assert grid_after[4, 15] == AIR            # loose rock is rubble: carved at d = 11
        assert grid_after[15, 22] == METAL         # loose metal is still indestructible
        assert (grid_after[:, 20:] == METAL).all()


def test_the_seed_chance_rule_is_a_probability():
    """crater="chance": rock (strength 0.6) survives a blast about 60 % of the time; the draw decides."""
    grid = np.full((40, 40), ROCK, dtype=np.uint8)
    terrain = make_terrain(grid)
    after, debris, _ = run(carve, terrain, 12345, x=20.0, y=20.0, radius=100.0, resolution=1,
                           hardness=False)
    kept = after.solid_count() / 1600
    assert 0.5 < kept < 0.7
    # The same cells are removed as the draws say, in row-major order.
    draws = np.random.default_rng(12345).random(1600)
    assert np.array_equal(after.material == AIR, draws >= 0.6)


def test_speed_and_direction_radial():
    """upward=False, no jitter: debris flies straight away from the centre at
    debris_speed * (1 - d / r)."""
    grid = np.full((21, 21), DIRT, dtype=np.uint8)
    terrain = make_terrain(grid)
    for kernel in (carve, carve_scalar):
        _, debris, _ = run(kernel, terrain, 5, x=10.5, y=10.5, radius=6.0, resolution=1,
                           upward=False, jitter=0.0, debris_speed=100.0)
        dx, dy = debris.x - 10.5, debris.y - 10.5
        d = np.hypot(dx, dy)
        speed = np.hypot(debris.vx, debris.vy)
        np.testing.assert_allclose(speed, 100.0 * (1 - d / 6.0), rtol=1e-12, atol=1e-12)
        away = d > 0
        np.testing.assert_allclose(debris.vx[away] * dy[away], debris.vy[away] * dx[away], atol=1e-9)
        assert (debris.vx[away] * dx[away] + debris.vy[away] * dy[away] > 0).all()
        # The centre cell gets a random unit direction at full speed.
        centre = ~away
        assert centre.sum() == 1 and speed[centre][0] == pytest.approx(100.0)


def elevation(debris):
    """Launch angle above the horizontal, in degrees (y grows down)."""
    return np.degrees(np.arctan2(-debris.vy, np.abs(debris.vx)))


def test_ejecta_on_flat_ground_open_as_a_curtain_near_45_degrees():
    grid = np.zeros((60, 100), dtype=np.uint8)
    grid[30:] = DIRT
    terrain = make_terrain(grid)
    for kernel in (carve, carve_scalar):
        _, plain, _ = run(kernel, terrain, 9, x=50.0, y=30.0, radius=20.0, resolution=1, jitter=0.0)
        # Each half leaves on its own side (no crossing streams).
        left, right = plain.x < 50.0, plain.x > 50.0
        assert (plain.vx[left] < 0).all() and (plain.vx[right] > 0).all()
        _, debris, _ = run(kernel, terrain, 9, x=50.0, y=30.0, radius=20.0, resolution=1, upward=True)
        assert len(debris) > 600
        up = elevation(debris)
        assert (debris.vy < 0).all()
        assert up.min() > 33.0  # 45 degrees less the jitter
        # At most half within 30 degrees of vertical; the median near 45-60.
        assert np.mean(up > 60.0) < 0.5
        assert 42.0 < np.median(up) < 62.0
        # Inner material is faster.
        d = np.hypot(debris.x - 50.0, debris.y - 30.0)
        speed = np.hypot(debris.vx, debris.vy)
        assert np.corrcoef(d, speed)[0, 1] < -0.9


def test_a_blast_under_a_ceiling_throws_ejecta_down_and_one_at_a_wall_sideways():
    ceiling = np.zeros((60, 60), dtype=np.uint8)
    ceiling[:20] = ROCK
    wall = np.zeros((60, 60), dtype=np.uint8)
    wall[:, 40:] = DIRT
    for grid, x, y, check in ((ceiling, 30.0, 20.0, lambda d: (d.vy > 0).all()),
                              (wall, 40.0, 30.0, lambda d: (d.vx < 0).all())):
        for kernel in (carve, carve_scalar):
            _, debris, _ = run(kernel, make_terrain(grid), 4, x=x, y=y, radius=10.0, resolution=1)
            assert len(debris) > 50 and check(debris)


def test_a_buried_blast_throws_its_debris_radially():
    grid = np.full((40, 40), DIRT, dtype=np.uint8)
    terrain = make_terrain(grid)
    for kernel in (carve, carve_scalar):
        _, debris, _ = run(kernel, terrain, 9, x=20.0, y=20.0, radius=8.0, resolution=1, upward=True,
                           jitter=0.0, gravity=980.0)
        dx, dy = debris.x - 20.0, debris.y - 20.0
        # Straight away from the centre (no lift: a buried blast has no way out to aim at).
        np.testing.assert_allclose(debris.vx * dy, debris.vy * dx, atol=1e-9)
        assert (debris.vx * dx + debris.vy * dy > 0).all()


def test_ejecta_are_lifted_against_gravity_by_the_time_they_take_to_cross_the_crater():
    grid = np.zeros((60, 100), dtype=np.uint8)
    grid[30:] = DIRT
    terrain = make_terrain(grid)
    _, still, _ = run(carve, terrain, 9, x=50.0, y=30.0, radius=20.0, resolution=1, gravity=0.0)
    _, lifted, _ = run(carve, terrain, 9, x=50.0, y=30.0, radius=20.0, resolution=1, gravity=980.0)
    speed = np.hypot(still.vx, still.vy)
    reach = np.hypot(still.x - 50.0, still.y - 30.0).max() + 1.0  # first cells: within one cell of the centroid
    assert np.array_equal(lifted.vx, still.vx)
    lift = still.vy - lifted.vy
    assert (lift > 0).all()
    np.testing.assert_allclose(lift * speed, 980.0 * reach / 2, rtol=0.05)


@pytest.mark.parametrize("centre", [(-30.0, 5.0), (5.0, -30.0), (100.0, 100.0), (-0.5, -0.5)])
def test_blast_outside_the_world(centre):
    grid = np.full((10, 10), DIRT, dtype=np.uint8)
    terrain = make_terrain(grid)
    expected = int(in_blast(10, 10, *centre, 3.0).sum())
    for kernel in (carve, carve_scalar):
        after, debris, _ = run(kernel, terrain, 0, x=centre[0], y=centre[1], radius=3.0, resolution=2)
        assert 100 - after.solid_count() == expected == int(debris.mass.sum())


@pytest.mark.parametrize("resolution", [1, 2, 3, 4])
@pytest.mark.parametrize("upward", [True, False])
@pytest.mark.parametrize("hardness", [True, False])
def test_vector_matches_scalar_fixed_scenarios(resolution, upward, hardness):
    """A deterministic sweep (partial blocks at crater edges, mixed materials, off-grid centres)."""
    rng = np.random.default_rng(resolution * 10 + upward)
    grid = rng.choice(np.array([AIR, DIRT, SAND, ROCK, METAL], dtype=np.uint8), (37, 41),
                      p=[0.2, 0.3, 0.2, 0.2, 0.1])
    terrain = make_terrain(grid)
    for k in range(12):
        kw = dict(x=float(rng.uniform(-5, 46)), y=float(rng.uniform(-5, 42)),
                  radius=float(rng.uniform(0.5, 25)), resolution=resolution, upward=upward, hardness=hardness,
                  gravity=980.0 * (k % 2))
        vec_t, vec_d, vec_rng = run(carve, terrain, k, **kw)
        sca_t, sca_d, sca_rng = run(carve_scalar, terrain, k, **kw)
        for name in COLUMNS:
            assert getattr(vec_d, name).tobytes() == getattr(sca_d, name).tobytes(), (k, name)
        assert np.array_equal(vec_t.material, sca_t.material)
        assert vec_rng.bit_generator.state == sca_rng.bit_generator.state
        terrain = vec_t  # the next blast hits the cratered terrain
