"""Settling: deposited sand and dirt topple to their angle of repose, only in
dirty chunks, ledger-exact, deterministic, with a scalar twin that agrees bit for bit."""

from __future__ import annotations

import os
import tempfile

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.world.materials import DIRT, METAL, ROCK, SAND, Material, MaterialTable
from pixel_terrain.engine.kernels.settle import settle_moves, settle_moves_scalar
from pixel_terrain.engine.world.terrain import SETTLE_CHUNK

from strategies import KERNELS  # every kernel path (compiled when numba is installed)


def heights(sb: Sandbox, material: int | None = None) -> np.ndarray:
    """Per column, the number of cells from the first solid one down to the floor row."""
    grid = sb.terrain.material_grid()
    solid = grid != 0 if material is None else grid == material
    top = np.where(solid.any(axis=0), solid.argmax(axis=0), grid.shape[0])
    return grid.shape[0] - top


def pour(sb: Sandbox, x: float, count: int, material: str, per_step: int = 10, y: float = 2.5) -> None:
    for _ in range(count // per_step):
        sb.spray(x, y, 0.0, 50.0, per_step, material, spread=0.1)
        sb.step()


def settle_down(sb: Sandbox, limit: int = 5000) -> int:
    """Step until nothing moves or waits to settle; returns the steps taken.

    Pixels *waiting* at rest inside solid (sealed in by a deposit: the walls rule lets
    them out only through air) count as settled."""
    for step in range(limit):
        pixels = sb.pixels
        waiting = len(pixels) > 0 and not np.asarray(pixels.vx).any() and not np.asarray(pixels.vy).any() \
            and sb.terrain.are_solid(np.floor(pixels.x).astype(np.int64), np.floor(pixels.y).astype(np.int64)).all()
        if (len(pixels) == 0 or waiting) and not sb.terrain.settle_dirty:
            return step
        sb.step()
    raise AssertionError("still settling after the limit")


# ------------------------------------------------------------ heaps, not whiskers
@pytest.mark.parametrize("material, max_step, over", [("sand", 1, 2), ("dirt", 1, 1)])
def test_a_poured_heap_keeps_its_repose_and_has_no_air_pockets(material, max_step, over):
    """600 pixels poured from one point onto a floor: a heap whose neighbouring columns
    differ by at most the repose allows (sand, 30° held as 27°: one cell per two
    columns; dirt 45°: one cell per column), solid from its surface to the floor, where
    without settling the seed's rule grows a tower a few pixels wide."""
    with Sandbox(160, 160, seed=3) as sb:
        sb.paint_rect(0, 150, 160, 10, "rock")
        pour(sb, 80.5, 600, material)
        settle_down(sb)
        h = heights(sb) - 10
        assert h.sum() == 600 and sb.census().balanced
        assert np.abs(np.diff(h)).max() <= max_step
        # Over `over` columns the surface drops by at most one cell (the quantised repose).
        assert np.abs(h[over:] - h[:-over]).max() <= max_step
        grid = sb.terrain.material_grid()
        for x in np.flatnonzero(h):
            column = grid[150 - h[x]:150, x]
            assert (column != 0).all(), f"air pocket under the heap at x = {x}"
        assert h.max() <= (25 if material == "sand" else 30)
    with Sandbox(160, 160, seed=3, settle=False) as whiskers:
        whiskers.paint_rect(0, 150, 160, 10, "rock")
        pour(whiskers, 80.5, 600, material)
        settle_down(whiskers)
        assert (heights(whiskers) - 10).max() > 3 * h.max()


def test_rock_and_metal_never_move():
    """Rock and metal have no repose: a pile of them stays exactly where it landed."""
    with Sandbox(120, 120, seed=1) as sb:
        sb.paint_rect(0, 110, 120, 10, "rock")
        for material in ("rock", "metal"):
            pour(sb, 40.5 if material == "rock" else 80.5, 200, material)
        while len(sb.pixels):
            sb.step()
        before = sb.terrain.material.copy()
        sb.step(50)
        assert (sb.terrain.material == before).all()
        assert sb.terrain.loose[sb.terrain.material == METAL].any()  # deposited, loose, but no repose


def test_native_terrain_never_settles():
    """Only deposited cells are loose: painted or generated sand and dirt stand as drawn,
    even next to a fresh crater."""
    with Sandbox.generated(256, 160, seed=2) as sb:
        sb.paint_rect(100, 20, 6, 40, "sand")   # a painted sand pillar in the air
        assert not sb.terrain.loose.any()
        native = sb.terrain.material.copy()
        sb.explode(60, 100, 20)
        carved = sb.terrain.material.copy()
        settle_down(sb)
        # Every cell that is not debris is as the blast left it.
        debris = sb.terrain.loose != 0
        assert (sb.terrain.material[~debris & (carved != 0)] == native[~debris & (carved != 0)]).all()
        pillar = sb.terrain.material_grid()[20:60, 100:106]
        assert (pillar == SAND).all()


def test_a_crater_rim_stays_clean():
    """Debris that lands on a crater rim slides off it: after a blast settles, no
    debris column stands more than the repose above its neighbours."""
    with Sandbox.generated(320, 200, seed=5, destruction_resolution=1) as sb:
        sb.explode(160, 90, 28)
        settle_down(sb)
        loose = sb.terrain.loose.reshape(sb.terrain.shape) != 0
        grid = sb.terrain.material_grid()
        for x in range(1, 319):
            ys = np.flatnonzero(loose[:, x])
            if len(ys) == 0:
                continue
            top = ys.min()
            # A loose surface cell has solid under it and no drop beside it steeper than 45°.
            if top + 1 < 200:
                assert grid[top + 1, x] != 0
            for side in (-1, 1):
                if grid[top, x + side] == 0:
                    assert grid[min(top + 1, 199), x + side] != 0 or not loose[top, x]


# ------------------------------------------------------------ exact, idle-free
@pytest.mark.parametrize("kernels", KERNELS)
def test_settling_conserves_mass_per_material_and_goes_idle(kernels):
    """Settling moves static pixels, never makes or loses one: per-material counts stay
    the same over every pass; once settled, the settle work counter stops."""
    with Sandbox(128, 96, seed=4, kernels=kernels) as sb:
        sb.paint_rect(0, 90, 128, 6, "rock")
        for _i in range(30):
            sb.spray(40.5, 2.5, 0.0, 0.0, 8, "sand")
            sb.spray(90.5, 2.5, 0.0, 0.0, 8, "dirt")
            counts = sb.terrain.solid_count_by_material() + _moving_by_material(sb)
            sb.step()
            after = sb.terrain.solid_count_by_material() + _moving_by_material(sb)
            assert (after == counts).all()
            assert sb.census().balanced
        settle_down(sb)
        sb.terrain.check_consistency()
        work = sb.terrain.settle_work
        assert work > 0 and not sb.terrain.settle_dirty
        counts = sb.terrain.solid_count_by_material()
        sb.step(200)
        assert sb.terrain.settle_work == work  # idle: no chunk visited
        assert (sb.terrain.solid_count_by_material() == counts).all()


def _moving_by_material(sb: Sandbox) -> np.ndarray:
    return np.bincount(np.asarray(sb.pixels.material), weights=np.asarray(sb.pixels.mass),
                       minlength=256).astype(np.int64)


@pytest.mark.parametrize("size", [(512, 512), (8192, 8192)])
def test_an_idle_world_does_no_settle_work_at_any_size(size):
    with Sandbox(*size) as sb:
        sb.paint_rect(0, size[1] - 8, size[0], 8, "rock")
        sb.terrain.settle_dirty.clear()  # the paint woke the floor's chunks: let them sleep
        sb.step(20)
        assert sb.terrain.settle_work == 0


def test_only_dirty_chunks_are_visited():
    """A pour in one corner of a large world visits chunks near it only."""
    with Sandbox(2048, 512, seed=1) as sb:
        sb.paint_rect(0, 500, 2048, 12, "rock")
        sb.terrain.settle_dirty.clear()
        pour(sb, 30.5, 300, "sand", y=470.5)
        visited = sb.terrain.settle_work
        settle_down(sb)
        passes = round(30 * sb.dt * sb.settle_rate)
        assert 0 < visited <= 20 * passes  # at most a few chunks per pass, never the world's 1,024


def test_settling_without_gravity_is_off():
    with Sandbox(64, 64, gravity=0.0) as sb:
        sb.spray(10.5, 10.5, 500.0, 0.0, 5, "sand")
        sb.paint_rect(40, 0, 4, 64, "rock")
        sb.step(60)
        assert sb.terrain.settle_work == 0 and not sb.terrain.settle_dirty


# ------------------------------------------------------------ twins, saves
@st.composite
def loose_worlds(draw):
    width = draw(st.integers(1, 80))
    height = draw(st.integers(1, 72))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    material = rng.choice(np.array([0, DIRT, SAND, ROCK, METAL, 7], dtype=np.uint8), width * height,
                          p=[0.45, 0.15, 0.2, 0.1, 0.05, 0.05])
    loose = ((rng.random(width * height) < draw(st.floats(0.0, 1.0))) & (material != 0)).astype(np.uint8)
    chunks_wide = -(-width // SETTLE_CHUNK)
    chunks_high = -(-height // SETTLE_CHUNK)
    total = chunks_wide * chunks_high
    chunks = np.array(sorted(draw(st.sets(st.integers(0, total - 1), min_size=0, max_size=total))),
                      dtype=np.int64)
    return material, loose, width, height, chunks, chunks_wide, draw(st.integers(0, 7))


@settings(deadline=None, max_examples=80)
@given(world=loose_worlds(), repose=st.lists(st.sampled_from([None, 7.0, 10.0, 27.0, 30.0, 45.0, 63.5, 80.0]),
                                             min_size=3, max_size=3))
def test_settle_twins_agree_bit_for_bit(world, repose):
    """The vectorised pass and the plain-loop pass choose the same moves in the same order,
    for any terrain, loose marks, dirty chunks, repose angles and step parity."""
    material, loose, width, height, chunks, chunks_wide, step = world
    base = {m.id: m for m in MaterialTable()}
    for ident, angle in zip((DIRT, SAND, 7), repose):
        old = base.get(ident)
        base[ident] = Material(ident, old.name if old else "probe", old.palette if old else (1,), repose=angle)
    table = MaterialTable(base.values())
    scratch = np.zeros(width * height, dtype=np.uint8)
    vs, vt = settle_moves(material, loose, width, height, chunks, chunks_wide,
                          table.repose_drop_column, table.repose_reach_column, step)
    ss, st_ = settle_moves_scalar(material, loose, width, height, chunks, chunks_wide,
                                  table.repose_drop_column, table.repose_reach_column, step, scratch)
    assert vs.tolist() == ss.tolist() and vt.tolist() == st_.tolist()
    assert not scratch.any()
    # Every move is from a loose settling cell into air, and no target is taken twice.
    assert len(set(vt.tolist())) == len(vt)
    assert (loose[vs] != 0).all() and (material[vt] == 0).all()


@pytest.mark.slow
@settings(deadline=None, max_examples=12)
@given(seed=st.integers(0, 2**16), dt=st.sampled_from([1 / 60, 1 / 30]))
def test_a_settling_sandbox_agrees_across_twins(seed, dt):
    hashes = {}
    for kernels in KERNELS:
        with Sandbox.generated(128, 96, seed=seed, kernels=kernels, dt=dt, destruction_resolution=1) as sb:
            sb.explode(64, 60, 12)
            states = []
            for i in range(40):
                if i < 20:
                    sb.spray(30.5, 3.5, 20.0, 0.0, 4, "sand", spread=0.5)
                sb.step()
                states.append(sb.state_hash())
            hashes[kernels] = states
    assert len(set(map(str, hashes.values()))) == 1, list(hashes)


def test_a_save_mid_settle_continues_identically():
    # One pass a step (at the default rate a landing grain settles within its step).
    with Sandbox(96, 64, seed=9, settle_rate=60.0) as sb, tempfile.TemporaryDirectory() as folder:
        sb.paint_rect(0, 60, 96, 4, "rock")
        pour(sb, 48.5, 120, "sand")
        sb.step(25)
        assert sb.terrain.settle_dirty and sb.terrain.loose.any()
        path = os.path.join(folder, "mid.save")
        sb.save(path)
        with Sandbox.load(path) as again:
            assert again.state_hash() == sb.state_hash() and again.settle_rate == 60.0
            sb.step(60)
            again.step(60)
            assert again.state_hash() == sb.state_hash()


def test_bad_repose_is_refused():
    for bad in (0.0, 90.0, -5.0, 5.0, 6.7, 83.3, 89.0, float("nan"), "steep", True):
        with pytest.raises(ValueError, match="repose"):
            Material(9, "bad", (1,), repose=bad)
    assert Material(9, "ok", (1,), repose=30.0).repose_steps == (1, 2)
    assert Material(9, "ok", (1,), repose=45.0).repose_steps == (1, 1)
    assert Material(9, "ok", (1,), repose=63.5).repose_steps == (2, 1)
    with pytest.raises(ValueError, match="settle"):
        Sandbox(8, 8, settle="yes")


def test_big_writes_mark_a_superset_of_the_chunks_small_writes_mark(monkeypatch):
    """Above _SETTLE_GRID_WRITE cells a write marks chunks on a chunk grid (no copies of
    its cells): never fewer chunks than the exact per-cell marking."""
    import pixel_terrain.engine.world.terrain as terrain_module
    from pixel_terrain.engine.world.terrain import Terrain
    rng = np.random.default_rng(1)
    for _ in range(20):
        w, h = int(rng.integers(1, 300)), int(rng.integers(1, 300))
        flat = rng.choice(w * h, int(rng.integers(1, w * h + 1)), replace=False)
        exact, grid = Terrain(w, h), Terrain(w, h)
        exact.mark_settle(flat % w, flat // w)
        monkeypatch.setattr(terrain_module, "_SETTLE_GRID_WRITE", 0)
        grid.mark_settle(flat % w, flat // w)
        monkeypatch.setattr(terrain_module, "_SETTLE_GRID_WRITE", 1 << 16)
        assert exact.settle_dirty <= grid.settle_dirty
