"""Structural support: terrain a blast leaves without enough support falls (the rule in
engine/kernels/support.py and docs/rules/craters.md), the same on every kernel path."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.kernels.compiled import compiled
from pixel_terrain.engine.kernels.support import collapse_cells, collapse_cells_scalar, tipping_velocities
from pixel_terrain.engine.world.materials import MAX_BEARING, Material, MaterialTable, UNLIMITED_BEARING, pack_bgra
from strategies import ALL_IDS, KERNELS, NO_NUMBA


def sandbox_with_ground(kernels: str = "auto", **options) -> Sandbox:
    sb = Sandbox(200, 120, seed=2, kernels=kernels, **options)
    sb.paint_rect(0, 100, 200, 20, "dirt")
    return sb


def test_an_island_cut_free_falls_and_lands_as_rubble():
    with sandbox_with_ground() as sb:
        sb.paint_rect(80, 40, 40, 12, "rock")   # a slab hung from a thin stem
        sb.paint_rect(98, 52, 4, 48, "rock")
        before = sb.census()
        sb.explode(100.0, 70.0, 8.0)             # cuts the stem: the slab and the stem's top float
        slab = sb.terrain.material_grid()[40:52, 80:120]
        assert (slab == 0).all()                 # the slab left the terrain at once ...
        falling = sb.pixels.material[:len(sb.pixels)]
        assert (falling == 3).sum() >= 480 and sb.census().balanced
        after = sb.census()                      # ... as moving pixels: nothing lost
        assert after.static + after.dynamic == before.static + before.dynamic
        sb.step(90)
        assert len(sb.pixels) == 0 and sb.census().balanced
        grid = sb.terrain.material_grid()
        loose = sb.terrain.loose.reshape(sb.terrain.shape) != 0
        assert ((grid == 3) & loose)[:100].sum() >= 480  # landed on the ground, loose


def test_an_anchored_block_stays():
    """A piece that holds a cell of unlimited bearing (metal) is anchored: it stays."""
    with sandbox_with_ground() as sb:
        sb.paint_rect(80, 40, 40, 12, "rock")
        sb.paint_rect(118, 40, 2, 2, "metal")
        sb.paint_rect(98, 52, 4, 48, "rock")
        sb.explode(100.0, 70.0, 8.0)
        assert (sb.terrain.material_grid()[40:52, 80:118] == 3).all()


def test_a_tower_bitten_stands_and_one_shot_through_at_its_neck_falls_above_it():
    with Sandbox(60, 300, seed=1) as sb:
        sb.paint_rect(0, 290, 60, 10, "dirt")
        sb.paint_rect(20, 10, 20, 280, "rock")   # 5,600 cells (clear of the world's top: not held by it)
        sb.explode(20.0, 250.0, 12.0)            # a bite of radius 7.6 out of its face: it holds
        assert (sb.terrain.material_grid()[10:240, 20:40] == 3).all()
        sb.explode(20.0, 250.0, 28.0)            # crater radius 17.7: a 2-cell neck at row 250
        grid = sb.terrain.material_grid()
        # ~4,500 cells above two cells of rock (bearing 2000 each): everything above falls,
        # the stump below the neck stands.
        assert (grid[:240, 20:40] == 0).all() and (grid[270:290, 20:40] == 3).all()
        assert sb.census().balanced


def test_a_cell_made_indestructible_by_its_own_strength_is_an_anchor():
    """A per-cell strength of 1 (a property mask's indestructible cell) holds what hangs on it."""
    with sandbox_with_ground() as sb:
        sb.paint_rect(80, 40, 40, 12, "rock")
        sb.paint_rect(98, 52, 4, 48, "rock")
        sb.terrain.override_cells(np.array([40 * 200 + 80]), strength=1.0)
        sb.explode(100.0, 70.0, 8.0)
        assert (sb.terrain.material_grid()[40:52, 80:120] == 3).all()


def test_a_blast_far_from_a_floating_island_leaves_it():
    """Only what the blast touched is tested: a painted island elsewhere stays."""
    with sandbox_with_ground() as sb:
        sb.paint_rect(10, 10, 10, 10, "rock")
        sb.explode(150.0, 100.0, 10.0)
        assert (sb.terrain.material_grid()[10:20, 10:20] == 3).all()


def test_an_arch_keeps_its_halves_and_drops_what_hangs_free():
    """A blast through an arch's crown: each half stands on its leg (its load is within
    the leg's bearing); a block under the crown, hung from it, falls."""
    with Sandbox(200, 120, seed=4) as sb:
        sb.paint_rect(0, 110, 200, 10, "dirt")
        sb.paint_rect(40, 40, 20, 70, "rock")
        sb.paint_rect(140, 40, 20, 70, "rock")
        sb.paint_rect(40, 30, 120, 10, "rock")      # the crown
        sb.paint_rect(98, 40, 4, 20, "rock")        # a stone hanging under it
        sb.explode(100.0, 35.0, 9.0)
        grid = sb.terrain.material_grid()
        assert (grid[40:110, 40:60] == 3).all() and (grid[40:110, 140:160] == 3).all()
        assert (grid[30:40, 40:80] == 3).all() and (grid[30:40, 120:160] == 3).all()
        assert (grid[42:60, 98:102] == 0).all() and sb.census().balanced


def test_ordinary_ground_does_not_collapse():
    """Blasts into wide dirt hills take their crater and nothing else."""
    with Sandbox(800, 300, seed=7) as sb:
        for x in range(800):
            top = 150 + int(40 * np.sin(x / 60.0))
            sb.paint_rect(x, top, 1, 300 - top, "dirt")
        before = sb.terrain.material_grid().copy()
        blasts = ((100.0, 160.0, 30.0), (300.0, 190.0, 30.0), (500.0, 150.0, 30.0), (700.0, 120.0, 30.0))
        for x, y, radius in blasts:
            sb.explode(x, y, radius)
        assert sb.census().balanced
        changed_y, changed_x = np.nonzero(before != sb.terrain.material_grid())
        in_a_disc = np.zeros(len(changed_x), dtype=bool)
        for x, y, radius in blasts:
            in_a_disc |= (changed_x + 0.5 - x) ** 2 + (changed_y + 0.5 - y) ** 2 < radius ** 2
        assert len(changed_x) > 0 and in_a_disc.all()   # only the craters changed
        n = len(sb.pixels)
        assert ((sb.pixels.vx[:n] != 0) | (sb.pixels.vy[:n] != 0)).all()   # no pixel fell at rest


@pytest.mark.parametrize("bad", [0, -5, MAX_BEARING + 1, 2.5, True, "hard", float("nan")])
def test_a_bad_bearing_is_a_value_error_naming_it(bad):
    with pytest.raises(ValueError, match=r"bearing must be None .* 1 <= bearing <= "):
        Material(9, "clay", (pack_bgra(1, 2, 3),), bearing=bad)


def test_a_plugin_material_sets_its_bearing_and_it_is_saved_and_hashed(tmp_path):
    with sandbox_with_ground() as sb:
        soft = sb.materials.add("clay", (pack_bgra(150, 90, 60),), bearing=3)
        assert sb.materials.bearing_column[soft.id] == 3
        assert sb.materials.bearing_column[sb.materials.resolve("metal")] == UNLIMITED_BEARING
        sb.paint_rect(90, 60, 20, 40, "clay")
        hashed = sb.state_hash()
        path = tmp_path / "clay.save"
        sb.save(path)
        with Sandbox.load(path) as back:
            assert back.materials["clay"].bearing == 3 and back.state_hash() == hashed
    with sandbox_with_ground() as other:
        other.materials.add("clay", (pack_bgra(150, 90, 60),), bearing=4)
        other.paint_rect(90, 60, 20, 40, "clay")
        assert other.state_hash() != hashed


def test_soft_material_on_a_narrow_neck_gives_way_where_rock_holds():
    """The same shape: a clay block of bearing 3 on a 5-cell neck falls, rock stays."""
    table = MaterialTable()
    clay = table.add("clay", (pack_bgra(150, 90, 60),), bearing=3)
    for material, falls in ((clay.id, True), (3, False)):
        with Sandbox(100, 80, seed=1, materials=MaterialTable(list(table))) as sb:
            sb.paint_rect(0, 70, 100, 10, "dirt")
            sb.paint_rect(40, 40, 20, 20, material)   # 400 cells on ...
            sb.paint_rect(40, 60, 20, 10, material)   # ... a foot the blast narrows
            sb.explode(40.0, 65.0, 8.0)
            sb.explode(60.0, 65.0, 8.0)
            top = sb.terrain.material_grid()[40:50, 45:55]
            assert (top == 0).all() == falls


def test_every_kernel_path_collapses_alike():
    def run(kernels: str) -> str:
        with Sandbox(160, 100, seed=11, kernels=kernels) as sb:
            sb.paint_rect(0, 90, 160, 10, "dirt")
            sb.paint_rect(20, 30, 30, 60, "rock")
            sb.paint_rect(70, 20, 50, 8, "rock")
            sb.paint_rect(92, 28, 6, 62, "sand")
            sb.paint_rect(130, 40, 6, 50, "metal")
            sb.paint_rect(120, 40, 10, 4, "rock")
            for x, y, r in ((20.0, 80.0, 14.0), (95.0, 60.0, 6.0), (130.0, 46.0, 5.0), (40.0, 84.0, 12.0)):
                sb.explode(x, y, r)
            sb.step(60)
            assert sb.census().balanced
            return sb.state_hash()
    hashes = {kernels: run(kernels) for kernels in KERNELS}
    assert len(set(hashes.values())) == 1, hashes


# ------------------------------------------------------------ the twins agree
BEARINGS = MaterialTable().bearing_column
NO_OVERRIDES = np.zeros(0, dtype=np.float32)


@st.composite
def collapse_cases(draw):
    height = draw(st.integers(1, 24))
    width = draw(st.integers(1, 24))
    grid = draw(hnp.arrays(np.uint8, (height, width), elements=st.sampled_from(ALL_IDS)))
    bx0 = draw(st.integers(0, width - 1))
    by0 = draw(st.integers(0, height - 1))
    bx1 = draw(st.integers(bx0, width - 1))
    by1 = draw(st.integers(by0, height - 1))
    reach = draw(st.integers(0, 30))
    bearing = BEARINGS.copy()
    bearing[1:4] = draw(st.lists(st.integers(1, 6), min_size=3, max_size=3))
    overrides = NO_OVERRIDES
    if draw(st.booleans()):
        overrides = draw(hnp.arrays(np.float32, width * height,
                                    elements=st.sampled_from([np.nan, np.nan, 0.5, 1.0]))).astype(np.float32)
    return grid.reshape(-1), width, height, bearing, overrides, bx0, by0, bx1, by1, reach


@settings(max_examples=300, deadline=None)
@given(collapse_cases())
def test_the_numpy_collapse_is_the_twin(case):
    for found, twin_found in zip(collapse_cells(*case), collapse_cells_scalar(*case), strict=True):
        assert np.array_equal(found, twin_found)


@NO_NUMBA
@settings(max_examples=150, deadline=None)
@given(collapse_cases())
def test_the_compiled_collapse_is_the_twin(case):
    for found, twin_found in zip(compiled(collapse_cells_scalar)(*case), collapse_cells_scalar(*case), strict=True):
        assert np.array_equal(found, twin_found)


def test_the_collapse_output_is_exactly_the_pieces_that_give_way():
    """By hand: a 3-cell island (no base) falls; a 2-cell piece on a cell of bearing 1 falls;
    on a cell of bearing 2 it holds; one touching the window's edge holds."""
    bearing = BEARINGS.copy()
    bearing[1] = 1
    bearing[3] = 2
    grid = np.zeros((6, 9), dtype=np.uint8)
    grid[1, 1:4] = 3                 # island
    grid[2:4, 5] = 3                 # two cells ...
    grid[4, 5] = 1                   # ... on dirt (bearing 1)
    grid[5, :] = 3
    cells, piece, pieces = collapse_cells_scalar(grid.reshape(-1), 9, 6, bearing, NO_OVERRIDES, 1, 0, 6, 5, 40)
    expected = sorted([1 * 9 + 1, 1 * 9 + 2, 1 * 9 + 3, 2 * 9 + 5, 3 * 9 + 5])
    assert cells.tolist() == expected
    # The island gives way at the section under it (row 2, no base); the pair at row 4 (its
    # base the dirt cell x = 5); sums of x and y are of their cells.
    assert pieces.tolist() == [[2, 3, 6, 3, -1, -1], [4, 2, 10, 5, 5, 5]]
    assert piece.tolist() == [0, 0, 0, 1, 1]
    grid[4, 5] = 3                   # rock under it: 2 cells on bearing 2 hold
    cells, _, _ = collapse_cells_scalar(grid.reshape(-1), 9, 6, bearing, NO_OVERRIDES, 1, 0, 6, 5, 40)
    assert cells.tolist() == expected[:3]
    grid[1, 0] = 3                   # the island reaches the world's edge: held
    cells, _, _ = collapse_cells_scalar(grid.reshape(-1), 9, 6, bearing, NO_OVERRIDES, 1, 0, 6, 5, 40)
    assert cells.tolist() == []
    assert dataclasses.replace(MaterialTable()["metal"]).bearing is None


def test_a_piece_whose_centre_is_beyond_its_base_tips_over_that_side():
    # Centre of mass x = 3.0 (cells 0..5), base only under x = 5: tips left about (5, 10).
    piece = np.array([[10, 6, 15, 54, 5, 5]])
    vx, vy = tipping_velocities(np.array([0.5, 5.5]), np.array([9.5, 9.5]), piece[[0, 0]], 980.0)
    arm = np.hypot(3.0 - 5.0, 9.5 - 10.0)
    omega = np.sqrt(980.0 / arm)
    assert vx == pytest.approx([omega * -0.5, omega * -0.5]) and vy == pytest.approx([omega * 4.5, -omega * 0.5])
    centred = np.array([[10, 6, 15, 54, 2, 4]])   # the centre over its base: drops at rest
    assert not np.any(tipping_velocities(np.array([0.5]), np.array([9.5]), centred, 980.0))
    island = np.array([[10, 6, 15, 54, -1, -1]])
    assert not np.any(tipping_velocities(np.array([0.5]), np.array([9.5]), island, 980.0))
