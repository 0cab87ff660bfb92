"""carve (numpy) against carve_scalar (the seed's explode loop), plus invariants."""

from __future__ import annotations

import copy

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
@given(data=st.data(), terrain=terrains(), seed=seeds())
def test_vector_matches_scalar(data, terrain, seed):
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
@given(data=st.data(), terrain=terrains(), seed=seeds(), scalar=st.booleans())
def test_invariants(data, terrain, seed, scalar):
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
    # Soft materials (strength 0) in the blast are all removed.
    soft = blast & ((before_m == DIRT) | (before_m == SAND))
    assert removed[soft].all()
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
    # Speeds: finite, no faster than debris_speed.
    speed = np.hypot(debris.vx, debris.vy)
    assert np.isfinite(debris.vx).all() and np.isfinite(debris.vy).all()
    assert (speed <= kw["debris_speed"] * (1 + 1e-12)).all()
    if kw["upward"]:
        assert (debris.vy <= 0).all()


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


def test_strength_is_a_probability():
    """Rock (strength 0.6) survives a blast about 60 % of the time; the draw decides."""
    grid = np.full((40, 40), ROCK, dtype=np.uint8)
    terrain = make_terrain(grid)
    after, debris, _ = run(carve, terrain, 12345, x=20.0, y=20.0, radius=100.0, resolution=1)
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


def test_upward_ejecta_point_up():
    grid = np.full((30, 30), DIRT, dtype=np.uint8)
    terrain = make_terrain(grid)
    for kernel in (carve, carve_scalar):
        _, debris, _ = run(kernel, terrain, 9, x=15.0, y=15.0, radius=8.0, resolution=2, upward=True)
        assert len(debris) > 0
        moving = np.hypot(debris.vx, debris.vy) > 0
        assert (debris.vy[moving] < 0).all()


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
def test_vector_matches_scalar_fixed_scenarios(resolution, upward):
    """A deterministic sweep (partial blocks at crater edges, mixed materials, off-grid centres)."""
    rng = np.random.default_rng(resolution * 10 + upward)
    grid = rng.choice(np.array([AIR, DIRT, SAND, ROCK, METAL], dtype=np.uint8), (37, 41),
                      p=[0.2, 0.3, 0.2, 0.2, 0.1])
    terrain = make_terrain(grid)
    for k in range(12):
        kw = dict(x=float(rng.uniform(-5, 46)), y=float(rng.uniform(-5, 42)),
                  radius=float(rng.uniform(0.5, 25)), resolution=resolution, upward=upward)
        vec_t, vec_d, vec_rng = run(carve, terrain, k, **kw)
        sca_t, sca_d, sca_rng = run(carve_scalar, terrain, k, **kw)
        for name in COLUMNS:
            assert getattr(vec_d, name).tobytes() == getattr(sca_d, name).tobytes(), (k, name)
        assert np.array_equal(vec_t.material, sca_t.material)
        assert vec_rng.bit_generator.state == sca_rng.bit_generator.state
        terrain = vec_t  # the next blast hits the cratered terrain
