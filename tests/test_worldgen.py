"""Tests for engine.world.worldgen: determinism, layout invariants, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pixel_terrain.engine.world.worldgen import (
    AIR,
    DIRT,
    METAL,
    ROCK,
    SAND,
    WorldParams,
    cave_skin,
    floor_rows,
    generate_world,
    value_noise,
)

IDS = {AIR, DIRT, SAND, ROCK, METAL}
W, H = 1536, 512  # the reference world size (same as the preview)


@pytest.fixture(scope="module")
def world() -> np.ndarray:
    return generate_world(W, H, seed=0)


# --------------------------------------------------------------------------
# helpers: observable structure of a world
# --------------------------------------------------------------------------


def first_solid_row(world: np.ndarray) -> np.ndarray:
    """Per column, the row of the topmost non-air cell (height if none)."""
    solid = world != AIR
    return np.where(solid.any(axis=0), solid.argmax(axis=0), world.shape[0])


def underground_air(world: np.ndarray) -> np.ndarray:
    """Air cells with a solid cell somewhere above them in their column."""
    solid = world != AIR
    below_ground = np.maximum.accumulate(solid, axis=0)
    return below_ground & ~solid


def rectangles(mask: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Decompose ``mask`` into (y0, x0, h, w) rectangles, asserting it is a set
    of solid, pairwise non-touching (even diagonally) rectangles."""
    padded = np.pad(mask, 1)
    # A top-left corner: set, with neither left nor upper neighbour set.
    corners = mask & ~padded[1:-1, :-2] & ~padded[:-2, 1:-1]
    boxes = []
    for y0, x0 in zip(*np.nonzero(corners)):
        w = int(np.argmin(np.append(mask[y0, x0:], False)))
        h = int(np.argmin(np.append(mask[y0:, x0], False)))
        assert mask[y0 : y0 + h, x0 : x0 + w].all(), "slab is not a filled rectangle"
        ring = padded[y0 : y0 + h + 2, x0 : x0 + w + 2].copy()
        ring[1:-1, 1:-1] = False
        assert not ring.any(), "slab touches another slab"
        boxes.append((int(y0), int(x0), h, w))
    covered = np.zeros_like(mask)
    for y0, x0, h, w in boxes:
        covered[y0 : y0 + h, x0 : x0 + w] = True
    assert (covered == mask).all(), "metal is not a union of rectangles"
    return boxes


def check_invariants(world: np.ndarray, width: int, height: int, params: WorldParams) -> None:
    """Everything generate_world guarantees for every size, seed and params."""
    assert world.shape == (height, width)
    assert world.dtype == np.uint8
    assert set(np.unique(world).tolist()) <= IDS
    # Solid floor band: nothing opens through the bottom.
    assert (world[height - floor_rows(height) :] == ROCK).all()
    # Caves never break the surface: below each column's first solid cell
    # the next cave_skin - 1 cells are solid too (as far as the world goes).
    top = first_solid_row(world)
    for k in range(1, cave_skin(height)):
        rows = top + k
        ok = rows < height
        assert (world[rows[ok], np.nonzero(ok)[0]] != AIR).all()
    if params.cave_density == 0:
        assert not underground_air(world).any()
    metal = world == METAL
    if params.metal_slabs == 0:
        assert not metal.any()
    else:
        assert len(rectangles(metal)) <= params.metal_slabs


# --------------------------------------------------------------------------
# determinism
# --------------------------------------------------------------------------


def test_same_inputs_same_world(world: np.ndarray) -> None:
    assert np.array_equal(world, generate_world(W, H, seed=0))
    params = WorldParams(cave_density=0.4, metal_slabs=7)
    assert np.array_equal(generate_world(300, 200, 9, params), generate_world(300, 200, 9, params))


def test_different_seeds_differ() -> None:
    worlds = [generate_world(256, 128, seed) for seed in range(5)]
    for i in range(len(worlds)):
        for j in range(i + 1, len(worlds)):
            assert not np.array_equal(worlds[i], worlds[j])


def test_does_not_touch_global_rng() -> None:
    np.random.seed(123)
    before = np.random.random()
    np.random.seed(123)
    generate_world(128, 64, 1)
    assert np.random.random() == before


def test_metal_slabs_only_replace_cells() -> None:
    """Features use independent streams: slabs don't reshuffle the rest."""
    without = generate_world(W, H, 4, WorldParams(metal_slabs=0))
    with_slabs = generate_world(W, H, 4, WorldParams(metal_slabs=6))
    keep = with_slabs != METAL
    assert np.array_equal(with_slabs[keep], without[keep])


# --------------------------------------------------------------------------
# layout
# --------------------------------------------------------------------------


def test_shape_dtype_ids(world: np.ndarray) -> None:
    check_invariants(world, W, H, WorldParams())
    # A real world uses every material.
    assert set(np.unique(world).tolist()) == IDS


def test_sky_on_top_solid_at_bottom(world: np.ndarray) -> None:
    assert (world[0] == AIR).mean() >= 0.99
    assert (world[-1] != AIR).all()
    assert (world[-1] == ROCK).all()


def test_surface_within_hill_range(world: np.ndarray) -> None:
    p = WorldParams()
    top = first_solid_row(world)
    lo = (p.surface - p.hill_amplitude) * H
    hi = (p.surface + p.hill_amplitude) * H
    assert top.min() >= math.floor(lo) and top.max() <= math.ceil(hi)
    # Hills, not a flat plain: peaks and valleys use most of the range.
    assert top.max() - top.min() >= 0.8 * (hi - lo)


def test_flat_when_no_hills() -> None:
    top = first_solid_row(generate_world(512, 256, 3, WorldParams(hill_amplitude=0.0)))
    assert top.max() - top.min() <= 1


def test_layers_top_to_bottom(world: np.ndarray) -> None:
    """Dirt sits near the surface, rock deeper down."""
    rows = np.arange(H)[:, None]
    depth = rows - first_solid_row(world)[None, :]
    mean_depth = {m: float(depth[world == m].mean()) for m in (DIRT, SAND, ROCK)}
    assert mean_depth[DIRT] < mean_depth[ROCK]
    assert mean_depth[SAND] < mean_depth[ROCK]
    # Near the surface it is (almost) all dirt or sand, deep down mostly rock.
    shallow = (depth >= 0) & (depth < 20)
    assert np.isin(world[shallow], (DIRT, SAND)).mean() > 0.95
    deep = rows >= H - 40
    assert (world[deep & (world != AIR)] == ROCK).mean() > 0.95


@pytest.mark.parametrize("density", [0.05, 0.18, 0.4, 0.6])
def test_cave_density_is_fraction_of_underground(density: float) -> None:
    """Guarantee: with cave_density > 0 there are caves, and (in a world big
    enough to hold them) about cave_density of the cells below the surface
    are air."""
    world = generate_world(W, H, 2, WorldParams(cave_density=density))
    solid = world != AIR
    below_ground = np.maximum.accumulate(solid, axis=0)
    air = underground_air(world)
    assert air.any()
    assert air.sum() / below_ground.sum() == pytest.approx(density, abs=0.02)


def test_no_caves_when_density_zero() -> None:
    """Guarantee: cave_density == 0 means no air anywhere below the surface."""
    for seed in range(3):
        world = generate_world(W, H, seed, WorldParams(cave_density=0.0))
        assert not underground_air(world).any()


def test_caves_stay_inside_world(world: np.ndarray) -> None:
    air = underground_air(world)
    floor = floor_rows(H)
    assert not air[H - floor :].any()
    # Caves fade out before the floor band, leaving a thick solid bottom.
    assert not air[H - 2 * floor :].any()


def test_sand_pockets() -> None:
    none = generate_world(512, 256, 1, WorldParams(sand_pockets=0.0))
    assert not (none == SAND).any()
    some = generate_world(W, H, 1, WorldParams(sand_pockets=0.2))
    soil = np.isin(some, (DIRT, SAND)).sum()
    assert (some == SAND).sum() / soil == pytest.approx(0.2, abs=0.05)
    every = generate_world(512, 256, 1, WorldParams(sand_pockets=1.0))
    assert not (every == DIRT).any() and (every == SAND).any()


@pytest.mark.parametrize("count", [1, 3, 10])
def test_metal_slabs_present(count: int) -> None:
    world = generate_world(W, H, 5, WorldParams(metal_slabs=count))
    boxes = rectangles(world == METAL)
    assert len(boxes) == count
    top = first_solid_row(world)
    for y0, x0, h, w in boxes:
        assert 40 <= w <= 120 and 4 <= h <= 8
        # Buried: below the surface in every column it spans, above the floor.
        assert y0 >= top[x0 : x0 + w].max() + cave_skin(H)
        assert y0 + h <= H - floor_rows(H)


def test_no_metal_when_zero() -> None:
    for seed in range(3):
        assert not (generate_world(W, H, seed, WorldParams(metal_slabs=0)) == METAL).any()


def test_huge_slab_count_is_capped() -> None:
    world = generate_world(200, 100, 0, WorldParams(metal_slabs=10**9))
    assert 0 < len(rectangles(world == METAL)) < 10**9


@pytest.mark.parametrize("size", [(1, 1), (3, 2), (2, 3), (7, 500), (500, 7), (1, 300), (300, 1)])
def test_tiny_and_thin_worlds(size: tuple[int, int]) -> None:
    width, height = size
    for params in (WorldParams(), WorldParams(cave_density=0.0, metal_slabs=0)):
        check_invariants(generate_world(width, height, 0, params), width, height, params)


@pytest.mark.parametrize("size", [(1, 200_000), (200_000, 1), (50_000, 20), (20, 50_000)])
def test_extreme_aspect_ratios_stay_cheap(size: tuple[int, int]) -> None:
    """The rotated noise lattice wraps instead of growing with the long side
    squared (which once needed gigabytes for a 1 x 1e6 world)."""
    width, height = size
    check_invariants(generate_world(width, height, 3), width, height, WorldParams())


def test_huge_scales_keep_the_layers() -> None:
    params = WorldParams(cave_scale=1e6, hill_wavelength=1e6)
    world = generate_world(600, 300, 1, params)
    check_invariants(world, 600, 300, params)
    assert (world == DIRT).any() and (world == ROCK).any()


@settings(deadline=None, max_examples=60)
@given(
    width=st.integers(1, 40),
    height=st.integers(1, 40),
    seed=st.integers(0, 2**63),
    params=st.builds(
        WorldParams,
        surface=st.floats(0.0, 1.0),
        hill_amplitude=st.floats(0.0, 1.0),
        hill_wavelength=st.floats(0.5, 5000.0),
        cave_density=st.floats(0.0, 0.6),
        cave_scale=st.floats(0.5, 500.0),
        rock_depth=st.floats(0.0, 1.0),
        sand_pockets=st.floats(0.0, 1.0),
        metal_slabs=st.integers(0, 20),
    ),
)
def test_small_worlds_property(width: int, height: int, seed: int, params: WorldParams) -> None:
    world = generate_world(width, height, seed, params)
    check_invariants(world, width, height, params)
    assert np.array_equal(world, generate_world(width, height, seed, params))


# --------------------------------------------------------------------------
# value_noise
# --------------------------------------------------------------------------


def test_value_noise_range_and_determinism() -> None:
    a = value_noise(300, 200, 40.0, np.random.default_rng(7), octaves=4)
    b = value_noise(300, 200, 40.0, np.random.default_rng(7), octaves=4)
    assert a.shape == (200, 300) and a.dtype == np.float64
    assert np.array_equal(a, b)
    assert a.min() >= 0.0 and a.max() <= 1.0
    assert a.std() > 0.05  # not flat
    c = value_noise(300, 200, 40.0, np.random.default_rng(8), octaves=4)
    assert not np.array_equal(a, c)


def test_value_noise_is_smooth_at_its_scale() -> None:
    n = value_noise(400, 400, 100.0, np.random.default_rng(0), octaves=1)
    # Neighbouring pixels differ by far less than the value range.
    assert np.abs(np.diff(n, axis=1)).max() < 0.1
    assert np.abs(np.diff(n, axis=0)).max() < 0.1


@pytest.mark.parametrize("size", [(1, 1), (1, 50), (50, 1)])
def test_value_noise_tiny(size: tuple[int, int]) -> None:
    n = value_noise(*size, 0.3, np.random.default_rng(0))
    assert n.shape == (size[1], size[0]) and ((n >= 0) & (n <= 1)).all()


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(width=0), "width"),
        (dict(width=True), "width"),
        (dict(height=-3), "height"),
        (dict(height=2.0), "height"),
        (dict(scale=0.0), "scale"),
        (dict(scale=math.nan), "scale"),
        (dict(octaves=0), "octaves"),
        (dict(rng=42), "rng"),
    ],
)
def test_value_noise_rejects_bad_input(kwargs: dict, name: str) -> None:
    args = dict(width=10, height=10, scale=5.0, rng=np.random.default_rng(0), octaves=2)
    args.update(kwargs)
    with pytest.raises(ValueError, match=name):
        value_noise(**args)


# --------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "args, name",
    [
        ((0, 10), "width"),
        ((-5, 10), "width"),
        ((10.0, 10), "width"),
        ((True, 10), "width"),
        (("10", 10), "width"),
        ((10, 0), "height"),
        ((10, 2.5), "height"),
        ((10, False), "height"),
        ((10, None), "height"),
        ((10, 10, -1), "seed"),
        ((10, 10, 1.5), "seed"),
        ((10, 10, True), "seed"),
        ((10, 10, "0"), "seed"),
        ((10, 10, 0, {"cave_density": 0.1}), "params"),
    ],
)
def test_generate_world_rejects_bad_input(args: tuple, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        generate_world(*args)


@pytest.mark.parametrize(
    "field, value",
    [
        ("surface", -0.01),
        ("surface", 1.01),
        ("surface", math.nan),
        ("surface", "0.5"),
        ("hill_amplitude", -0.1),
        ("hill_amplitude", 1.5),
        ("hill_wavelength", 0.0),
        ("hill_wavelength", -10.0),
        ("hill_wavelength", math.inf),
        ("cave_density", -0.01),
        ("cave_density", 0.61),
        ("cave_density", True),
        ("cave_scale", 0.0),
        ("cave_scale", math.nan),
        ("rock_depth", -0.1),
        ("rock_depth", 1.1),
        ("sand_pockets", -0.1),
        ("sand_pockets", 1.1),
        ("metal_slabs", -1),
        ("metal_slabs", 2.0),
        ("metal_slabs", True),
    ],
)
def test_world_params_rejects_bad_values(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=field) as info:
        WorldParams(**{field: value})
    # The message states the accepted range, not just the name.
    assert any(token in str(info.value) for token in ("..", ">", "int"))


def test_world_params_accepts_range_edges() -> None:
    WorldParams(surface=0, hill_amplitude=0, cave_density=0.6, rock_depth=1, sand_pockets=1, metal_slabs=0)
    WorldParams(surface=1.0, cave_density=0, hill_wavelength=1e-3, cave_scale=1e6, metal_slabs=np.int64(2))
    with pytest.raises(AttributeError):
        WorldParams().surface = 0.5  # type: ignore[misc]
