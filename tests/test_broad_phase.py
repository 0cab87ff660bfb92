"""The broad phase of the scalar twins, run as plain Python.

The compiled path gives the twins the terrain's broad-phase inputs (the occupancy
table, the first solid row, the per-block solid counts) so they skip what cannot hit;
the scalar path passes the "no broad phase" values and walks everything.  Those
branches would otherwise only ever run under numba: here the pure-Python twin runs with
and without them and must give the same answer, bit for bit.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import pixel_terrain.engine.kernels.raycast as raycast_module
from pixel_terrain.engine.kernels.columns import MotionColumns, RayColumns, TerrainGrid
from pixel_terrain.engine.kernels.deposit import NO_CELLS
from pixel_terrain.engine.kernels.raycast import NO_BROAD_PHASE, hit_columns, raycast_pixels_scalar, unfilled_hits
from pixel_terrain.engine.physics import parking_grid, unbury_scalar
from pixel_terrain.engine.world.materials import ROCK
from pixel_terrain.engine.world.terrain import box_has_solid
from strategies import _seeded_grid as seeded_grid, make_terrain, rays, terrains

SETTINGS = settings(deadline=None, max_examples=60)


def _ray_columns(terrain, data):
    """Float positions in the rays' cells (a pixel's previous and current position)."""
    sx, sy, ex, ey = data.draw(rays(terrain, max_size=25), label="rays")
    fraction = st.floats(0.0, 0.999, allow_nan=False)
    offsets = np.array(data.draw(st.lists(st.tuples(fraction, fraction, fraction, fraction),
                                          min_size=len(sx), max_size=len(sx)), label="offsets"),
                       dtype=np.float64).reshape(-1, 4)
    return sx + offsets[:, 0], sy + offsets[:, 1], ex + offsets[:, 2], ey + offsets[:, 3]


def _cast(terrain, columns, corner_safe, occupancy, top_row):
    hits = unfilled_hits(len(columns[0]))
    raycast_pixels_scalar(terrain.material, terrain.width, terrain.height, RayColumns(*columns), corner_safe,
                          occupancy, top_row, hit_columns(hits))
    return hits


@SETTINGS
@given(terrain=terrains(), corner_safe=st.booleans(), data=st.data())
def test_the_raycast_twin_finds_the_same_hits_with_its_broad_phase(terrain, corner_safe, data):
    columns = _ray_columns(terrain, data)
    walked = _cast(terrain, columns, corner_safe, NO_BROAD_PHASE, 0)
    skipped = _cast(terrain, columns, corner_safe, terrain.occupancy_table(), terrain.first_solid_row())
    for name in ("hit", "step", "hit_x", "hit_y", "prev_x", "prev_y"):
        np.testing.assert_array_equal(getattr(skipped, name), getattr(walked, name), err_msg=name)


def test_the_raycast_broad_phase_walks_only_rays_that_can_hit(monkeypatch):
    """Rays in the air above a floor, and rays in an empty corner, are answered without
    a walk; the ray that reaches the floor is walked and hits it."""
    grid = np.zeros((40, 40), dtype=np.uint8)
    grid[32:, 16:] = ROCK  # a floor on the right, from row 32 (a block row boundary)
    terrain = make_terrain(grid)
    walks = []
    real = raycast_module.raycast_first_hit_scalar

    def counting(*args):
        walks.append(args[3:7])
        return real(*args)

    monkeypatch.setattr(raycast_module, "raycast_first_hit_scalar", counting)
    columns = (np.array([5.5, 20.5, 2.5, 30.5]), np.array([2.5, 10.5, 35.5, 20.5]),
               np.array([9.5, 24.5, 6.5, 30.5]), np.array([8.5, 20.5, 38.5, 36.5]))
    hits = _cast(terrain, columns, True, terrain.occupancy_table(), terrain.first_solid_row())
    assert walks == [(30, 20, 30, 36)]  # the others are above row 32 or in the floorless blocks
    assert hits.hit.tolist() == [False, False, False, True]
    assert (hits.hit_x[3], hits.hit_y[3]) == (30, 32)
    walks.clear()
    again = _cast(terrain, columns, True, NO_BROAD_PHASE, 0)
    assert len(walks) == 4  # the reference walks every ray
    np.testing.assert_array_equal(again.hit, hits.hit)


@SETTINGS
@given(terrain=terrains(), data=st.data())
def test_box_has_solid_is_the_terrains_box_query(terrain, data):
    table = terrain.occupancy_table()
    span_x = st.integers(-10, terrain.width + 10)
    span_y = st.integers(-10, terrain.height + 10)
    for _ in range(20):
        x0, x1 = sorted(data.draw(st.tuples(span_x, span_x)))
        y0, y1 = sorted(data.draw(st.tuples(span_y, span_y)))
        answer = box_has_solid(table, terrain.width, terrain.height, x0, y0, x1, y1)
        query = terrain.any_solid_in_boxes(*(np.array([v], dtype=np.int64) for v in (x0, y0, x1, y1)))
        assert answer == bool(query[0])
        grid = terrain.material.reshape(terrain.height, terrain.width)
        inside = grid[max(y0, 0):max(y1 + 1, 0), max(x0, 0):max(x1 + 1, 0)]
        if inside.any():
            assert answer  # conservative: never False with a solid cell in the box


def _unbury(terrain, motion, first, fresh, walls, block_solid, top_row):
    moved = MotionColumns(*(column.copy() for column in motion))
    grid = TerrainGrid(material=terrain.material, colour=terrain.colour, loose=terrain.loose,
                       width=terrain.width, height=terrain.height)
    unparked = np.zeros(len(motion.x), dtype=np.int64)  # no pixel parked: every buried one searches
    unbury_scalar(moved, first, grid, fresh, walls, block_solid, terrain.blocks_wide, top_row,
                  parking_grid(terrain), unparked)
    return moved


@SETTINGS
@given(terrain=terrains(), data=st.data())
def test_the_unbury_twin_frees_the_same_pixels_with_its_broad_phase(terrain, data):
    count = data.draw(st.integers(0, 30), label="count")
    position = st.tuples(st.floats(-5.0, terrain.width + 5.0, allow_nan=False),
                         st.floats(-5.0, terrain.height + 5.0, allow_nan=False))
    points = np.array(data.draw(st.lists(position, min_size=count, max_size=count), label="points"),
                      dtype=np.float64).reshape(-1, 2)
    velocity = np.arange(count, dtype=np.float64)
    motion = MotionColumns(x=points[:, 0].copy(), y=points[:, 1].copy(), prev_x=points[:, 0] - 1.0,
                           prev_y=points[:, 1] - 1.0, vx=velocity.copy(), vy=-velocity)
    first = data.draw(st.integers(0, count), label="first")
    walls = data.draw(st.booleans(), label="walls")
    if walls:
        solid = np.flatnonzero(terrain.material)
        fresh = np.unique(data.draw(st.lists(st.sampled_from(solid.tolist()), max_size=10), label="fresh")
                          ).astype(np.int64) if len(solid) else NO_CELLS
    else:
        fresh = NO_CELLS
    reference = _unbury(terrain, motion, first, fresh, walls, NO_CELLS, 0)
    skipping = _unbury(terrain, motion, first, fresh, walls, terrain.block_solid_counts(),
                       terrain.first_solid_row())
    for name, got, want in zip(MotionColumns._fields, skipping, reference):
        np.testing.assert_array_equal(got, want, err_msg=name)


@pytest.mark.parametrize("mode", ["noise", "floor", "caves", "solid"])
@pytest.mark.parametrize("walls", [False, True])
def test_the_unbury_broad_phase_agrees_on_a_crowded_world(mode, walls):
    """Hundreds of pixels spread over a 64×48 world, many inside solid (the property
    test above draws few pixels; this one puts some in every block)."""
    rng = np.random.default_rng(11)
    terrain = make_terrain(seeded_grid(64, 48, mode, 0.5, 7, (1.0, 1.0, 1.0, 1.0)))
    count = 600
    x = rng.uniform(-2.0, 66.0, count)
    y = rng.uniform(-2.0, 50.0, count)
    motion = MotionColumns(x=x, y=y, prev_x=x - 0.5, prev_y=y - 0.5, vx=rng.normal(0, 50, count),
                           vy=rng.normal(0, 50, count))
    solid = np.flatnonzero(terrain.material)
    fresh = np.unique(rng.choice(solid, 40)).astype(np.int64) if walls and len(solid) else NO_CELLS
    reference = _unbury(terrain, motion, 0, fresh, walls, NO_CELLS, 0)
    skipping = _unbury(terrain, motion, 0, fresh, walls, terrain.block_solid_counts(), terrain.first_solid_row())
    assert not np.array_equal(reference.x, x)  # some pixels were buried and moved
    for name, got, want in zip(MotionColumns._fields, skipping, reference):
        np.testing.assert_array_equal(got, want, err_msg=name)
