"""A step's settle passes in one call (``settle_step_scalar``, plain and compiled) equal
the passes run one at a time (``settle_pass_by_pass``): the same terrain, counts,
dirty chunks, stamps, fallen cells and undo, for any loose heap, dirty chunks and
repose (the water plugin's among them)."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pixel_terrain.engine.kernels.compiled import available, compiled
from pixel_terrain.engine.kernels.settle import (SettledStep, settle_moves, settle_moves_scalar, settle_pass_by_pass,
                                                 settle_step, settle_step_vector)
from pixel_terrain.engine.world import terrain as terrain_module
from pixel_terrain.engine.world.materials import DIRT, METAL, ROCK, SAND, Material, MaterialTable
from pixel_terrain.engine.world.terrain import Terrain, account_written_scalar
from pixel_terrain.systems.materials import water

PROBE = 7
WATER = 8
REPOSES = [None, 7.0, 10.0, 27.0, 30.0, 45.0, 63.5, 80.0]


def _materials(reposes: list[float | None]) -> MaterialTable:
    """The default table with dirt, sand and a probe material at ``reposes``, and water as its plugin adds it."""
    base = {m.id: m for m in MaterialTable()}
    for ident, angle in zip((DIRT, SAND, PROBE), reposes):
        old = base.get(ident)
        base[ident] = Material(ident, old.name if old else "probe", old.palette if old else (1,), repose=angle)
    table = MaterialTable(base.values())
    table.register(Material(WATER, water.NAME, water.PALETTE, **water.PROPERTIES))
    return table


@st.composite
def loose_terrains(draw):
    """A terrain with heaps of loose cells over air (so some cells fall), noise, dirty chunks,
    maybe per-cell overrides and a watched material."""
    width = draw(st.integers(1, 96))
    height = draw(st.integers(1, 80))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    kinds = np.array([DIRT, SAND, ROCK, METAL, PROBE, WATER], dtype=np.uint8)
    material = rng.choice(kinds, width * height).astype(np.uint8)
    air = draw(st.floats(0.0, 1.0))
    grid = material.reshape(height, width)
    if draw(st.booleans()):  # heaps: solid from a random top per column, floating runs above it
        tops = rng.integers(0, height + 1, width)
        grid[np.arange(height)[:, None] < tops[None, :]] = 0
        floating = rng.random((height, width)) < air / 4
        grid[floating] = rng.choice(kinds, int(floating.sum()))
    else:
        grid[rng.random((height, width)) < air] = 0
    terrain = Terrain(width, height)
    flat = np.arange(width * height, dtype=np.int64)
    colour = rng.integers(1, 2**32, width * height, dtype=np.uint32)
    terrain.write(flat, material, colour)
    terrain.set_loose((rng.random(width * height) < draw(st.floats(0.0, 1.0))) & (material != 0))
    if draw(st.booleans()):
        terrain.cell_stickiness = np.where(rng.random(width * height) < 0.5, np.nan,
                                           rng.random(width * height)).astype(np.float32)
    if draw(st.booleans()):
        terrain.cells_of(SAND)  # watched from now on: the index follows every write
    terrain.track_settle = True
    terrain.settle_dirty.clear()
    total = terrain.chunks_wide * terrain.chunks_high
    if draw(st.booleans()):
        terrain.settle_dirty.update(np.arange(total))
    else:
        terrain.settle_dirty.update(sorted(draw(st.sets(st.integers(0, total - 1), max_size=total))))
    return terrain


def _books(terrain: Terrain) -> dict[str, object]:
    """Everything a settle step may change, as plain values."""
    return {"material": terrain.material.tobytes(), "colour": terrain.colour.tobytes(),
            "loose": terrain.loose.tobytes(), "dirty": terrain.settle_dirty.ids().tolist(),
            "by material": terrain.solid_count_by_material().tolist(), "blocks": terrain.block_solid_counts().tolist(),
            "occupancy": terrain.occupancy_table().tolist(), "loose per chunk": terrain.loose_per_chunk.tolist(),
            "loose total": terrain._loose_total, "tiles": terrain.dirty_tiles.tolist(),
            "revision": terrain.revision, "work": terrain.settle_work,
            "overrides": {name: a.tobytes() for name, a in terrain.property_overrides().items()},
            "sand cells": terrain.cells_of(SAND).tolist() if terrain._cell_index else None}


def _stamps(terrain: Terrain) -> tuple[list[int], list[int]]:
    return terrain.change_stamp.tolist(), terrain.near_change_stamp.tolist()


def _same_step(a: SettledStep, b: SettledStep) -> None:
    assert a.passes == b.passes
    for name in ("fallen", "fallen_material", "fallen_colour", "filled"):
        assert getattr(a, name).tolist() == getattr(b, name).tolist(), name


def _vector_moves(terrain, materials, chunks, number):
    return settle_moves(terrain.material, terrain.loose, terrain.width, terrain.height, chunks, terrain.chunks_wide,
                        materials.repose_drop_column, materials.repose_reach_column, number)


def _scalar_moves(terrain, materials, chunks, number):
    scratch = np.zeros(terrain.width * terrain.height, dtype=np.uint8)
    return settle_moves_scalar(terrain.material, terrain.loose, terrain.width, terrain.height, chunks,
                               terrain.chunks_wide, materials.repose_drop_column, materials.repose_reach_column,
                               number, scratch)


RUNS = [("plain", lambda twin: twin)] + ([("compiled", compiled)] if available() else [])


@settings(deadline=None, max_examples=60)
@given(terrain=loose_terrains(), reposes=st.lists(st.sampled_from(REPOSES), min_size=3, max_size=3),
       first_pass=st.integers(0, 10**6), pass_count=st.integers(0, 60),
       big_write=st.sampled_from([1 << 16, 0, 3, 40]), moves=st.sampled_from([_vector_moves, _scalar_moves]))
def test_one_call_equals_pass_by_pass(terrain, reposes, first_pass, pass_count, big_write, moves):
    materials = _materials(reposes)
    original = _books(terrain)
    saved = terrain_module._SETTLE_GRID_WRITE
    terrain_module._SETTLE_GRID_WRITE = big_write  # small: passes mark chunks on the chunk grid, as big writes do
    try:
        # The reference: a pass at a time, each write accounted by the plain-loop accounting
        # (the compiled path's), and by numpy's (the numpy path's: stamps by bounding box).
        exact = copy.deepcopy(terrain)
        exact.accounting = account_written_scalar
        expected = settle_pass_by_pass(exact, materials, first_pass, pass_count, moves)
        by_numpy = copy.deepcopy(terrain)
        _same_step(settle_pass_by_pass(by_numpy, materials, first_pass, pass_count, moves), expected)
        assert _books(by_numpy) == _books(exact)
        # The numpy path's step (candidates kept from pass to pass), inside an undo.
        vector = copy.deepcopy(terrain)
        vector.begin()
        _same_step(settle_step_vector(vector, materials, first_pass, pass_count), expected)
        assert _books(vector) == _books(exact)
        assert vector.settle_candidates is None or not vector.settle_candidates.any()
        vector.rollback()
        assert _books(vector)["material"] == original["material"]
        for name, run in RUNS:
            one_call = copy.deepcopy(terrain)
            one_call.begin()
            done = settle_step(one_call, materials, first_pass, pass_count, run=run)
            _same_step(done, expected)
            assert _books(one_call) == _books(exact), name
            if big_write == 1 << 16:  # (a big write stamps by bounding box in the reference)
                assert _stamps(one_call) == _stamps(exact), name
            assert not one_call.settle_scratch.any() and not one_call.settle_touched.any()
            assert not one_call.settle_candidates.any()
            one_call.rollback()  # the undo puts every cell and count back
            after = _books(one_call)
            for key in ("material", "colour", "loose", "dirty", "by material", "blocks", "occupancy",
                        "loose per chunk", "loose total", "overrides", "sand cells"):
                assert after[key] == original[key], (name, key)
            if one_call._cell_index:
                one_call._cell_index.check(one_call.material)
    finally:
        terrain_module._SETTLE_GRID_WRITE = saved
    # Every fallen cell left the terrain; the cells are conserved per material.
    before = np.bincount(np.frombuffer(original["material"], dtype=np.uint8), minlength=256)
    after = np.bincount(exact.material, minlength=256) + np.bincount(expected.fallen_material, minlength=256)
    assert before[1:].tolist() == after[1:].tolist()
    assert (exact.material[expected.fallen] == 0).all() or expected.passes > 1  # (a later pass may refill one)


@pytest.mark.parametrize("name, run", RUNS)
def test_a_column_over_a_shaft_falls_as_pixels_from_the_bottom(name, run):
    """A loose sand column over a 10-cell shaft: its bottom cell has lost its support and
    leaves the terrain in the first pass; every cell is either still terrain or fell."""
    terrain = Terrain(16, 32)
    column = np.arange(6) * 16 + 5
    terrain.write(column, SAND, 1)
    terrain.write(np.arange(16) + 16 * 16, ROCK, 2)  # a floor at row 16
    terrain.set_loose(terrain.material == SAND)
    terrain.track_settle = True
    terrain.settle_dirty.update(range(terrain.chunks_wide * terrain.chunks_high))
    done = settle_step(terrain, _materials([None, 30.0, None]), 0, 50, run=run)
    assert done.passes >= 1 and done.fallen[0] == column[-1]
    assert (done.fallen_material == SAND).all() and (done.fallen_colour == 1).all()
    assert terrain.solid_count_by_material()[SAND] + len(done.fallen) == len(column)
    assert terrain.solid_count_by_material()[ROCK] == 16


@pytest.mark.parametrize("name, run", RUNS)
def test_an_error_after_the_passes_wrote_is_undone_exactly(name, run, monkeypatch):
    """An error between the one call's writes and their journal (here: in
    ``record_accounted``) leaves the cells as they were for the undo, which recounts the books."""
    terrain = Terrain(48, 40)
    terrain.write(np.arange(48) + 39 * 48, ROCK, 2)
    heap = (np.arange(10, 30)[:, None] * 48 + np.arange(20, 28)[None, :]).reshape(-1)  # over a 9-row shaft
    terrain.write(heap, SAND, 5)
    terrain.set_loose(terrain.material == SAND)
    terrain.track_settle = True
    terrain.settle_dirty.update(range(terrain.chunks_wide * terrain.chunks_high))
    before = _books(terrain)
    terrain.begin()

    def fail(*args: object, **kwargs: object) -> None:
        raise RuntimeError("injected")

    monkeypatch.setattr(Terrain, "record_accounted", fail)
    with pytest.raises(RuntimeError, match="injected"):
        settle_step(terrain, _materials([None, 30.0, None]), 0, 50, run=run)
    monkeypatch.undo()
    terrain.rollback()
    after = _books(terrain)
    for key in ("material", "colour", "loose", "dirty", "by material", "blocks", "occupancy", "loose per chunk",
                "loose total"):
        assert after[key] == before[key], key
    assert not terrain.settle_scratch.any() and not terrain.settle_touched.any()
    assert not terrain.settle_candidates.any()
