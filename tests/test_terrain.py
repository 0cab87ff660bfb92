"""Terrain: exact derived counts under writes, occupancy queries, validation, PNG loading."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pixel_terrain.engine.io.imagemap import default_mask_colours
from pixel_terrain.engine.world.materials import AIR, DIRT, METAL, ROCK, SAND, MaterialTable
from pixel_terrain.engine.io.imagemap import write_png
from pixel_terrain.engine.kernels.compiled import compiled
from pixel_terrain.engine.world.terrain import (MAX_WORLD_CELLS, MAX_WORLD_SIDE, OCCUPANCY_BLOCK, TILE_SIZE, Terrain,
                                        ChunkSet, account_written_scalar, check_size,
                                        summed_area_rows_scalar)
from strategies import ALL_IDS, NO_NUMBA, coords, make_terrain, material_grids, terrains

SETTINGS = settings(deadline=None)


def expected_counts(material: np.ndarray) -> np.ndarray:
    counts = np.bincount(material, minlength=256).astype(np.int64)
    counts[0] = 0
    return counts


def assert_counts_exact(terrain: Terrain) -> None:
    assert terrain.solid_count() == int(np.count_nonzero(terrain.material))
    assert np.array_equal(terrain.solid_count_by_material(), expected_counts(terrain.material))
    assert (terrain.colour[terrain.material == AIR] == 0).all()
    terrain.check_consistency()


# -------------------------------------------------------------------- writes
@st.composite
def write_batches(draw, terrain: Terrain, max_batches: int = 8):
    size = terrain.width * terrain.height
    batches = []
    for _ in range(draw(st.integers(1, max_batches))):
        cells = draw(st.lists(st.integers(0, size - 1), unique=True, max_size=min(size, 60)))
        flat = np.array(cells, dtype=np.int64)
        if draw(st.booleans()):
            material = draw(st.sampled_from(ALL_IDS))
        else:
            material = np.array(draw(st.lists(st.sampled_from(ALL_IDS), min_size=len(cells),
                                              max_size=len(cells))), dtype=np.uint8)
        if draw(st.booleans()):
            colour = draw(st.integers(0, 2**32 - 1))
        else:
            colour = np.array(draw(st.lists(st.integers(0, 2**32 - 1), min_size=len(cells),
                                            max_size=len(cells))), dtype=np.uint32)
        batches.append((flat, material, colour))
    return batches


@pytest.mark.slow
@SETTINGS
@given(data=st.data(), terrain=terrains())
def test_writes_keep_counts_exact(data, terrain):
    assert_counts_exact(terrain)
    batches = data.draw(write_batches(terrain))
    shadow_m = terrain.material.copy()
    shadow_c = terrain.colour.copy()
    for flat, material, colour in batches:
        before_rev = terrain.revision
        changed = not np.array_equal(shadow_m[flat], np.broadcast_to(material, flat.shape))
        terrain.write(flat, material, colour)
        shadow_m[flat] = material
        shadow_c[flat] = np.where(np.broadcast_to(material, flat.shape) != 0, colour, 0)
        assert np.array_equal(terrain.material, shadow_m)
        assert np.array_equal(terrain.colour, shadow_c)
        assert_counts_exact(terrain)
        if changed:
            assert terrain.revision > before_rev


@SETTINGS
@given(data=st.data(), grid=material_grids(min_side=1, max_side=40))
def test_writes_mark_dirty_tiles(data, grid):
    # Scale the grid up so the world spans several 64x64 tiles.
    big = np.kron(grid, np.ones((4, 4), dtype=np.uint8))
    terrain = make_terrain(big)
    assert terrain.dirty_tiles.all()  # loading marks everything
    terrain.dirty_tiles[:] = False
    size = terrain.width * terrain.height
    cells = np.array(data.draw(st.lists(st.integers(0, size - 1), unique=True, max_size=30)),
                     dtype=np.int64)
    terrain.write(cells, DIRT, 0xFF00FF00)
    expected = np.zeros_like(terrain.dirty_tiles)
    expected[(cells // terrain.width) // TILE_SIZE, (cells % terrain.width) // TILE_SIZE] = True
    assert terrain.dirty_tiles.shape == (-(-terrain.height // TILE_SIZE), -(-terrain.width // TILE_SIZE))
    assert (terrain.dirty_tiles[expected]).all()
    assert not (terrain.dirty_tiles[~expected]).any()
    assert_counts_exact(terrain)


def test_write_empty_and_air_colour():
    terrain = make_terrain(np.zeros((3, 3), dtype=np.uint8))
    rev = terrain.revision
    terrain.write(np.zeros(0, dtype=np.int64), DIRT, 5)
    assert terrain.revision == rev and terrain.solid_count() == 0
    terrain.write(np.array([0, 4]), np.array([AIR, SAND], dtype=np.uint8), np.array([77, 88], np.uint32))
    assert terrain.colour.tolist() == [0, 0, 0, 0, 88, 0, 0, 0, 0]
    assert terrain.solid_count() == 1
    assert terrain.solid_count_by_material()[SAND] == 1
    terrain.write(np.array([4]), ROCK, 1)  # solid -> other solid: total stays, per material moves
    assert terrain.solid_count() == 1
    assert terrain.solid_count_by_material()[SAND] == 0
    assert terrain.solid_count_by_material()[ROCK] == 1
    assert_counts_exact(terrain)


# ----------------------------------------------------------------- occupancy
def brute_any_solid(terrain, x0, y0, x1, y1) -> bool:
    grid = terrain.material_grid()
    xa, xb = max(x0, 0), min(x1, terrain.width - 1)
    ya, yb = max(y0, 0), min(y1, terrain.height - 1)
    if xa > xb or ya > yb:
        return False
    return bool(grid[ya:yb + 1, xa:xb + 1].any())


@st.composite
def boxes(draw, terrain: Terrain, max_size: int = 30):
    out = []
    for _ in range(draw(st.integers(1, max_size))):
        xa, xb = draw(coords(terrain.width)), draw(coords(terrain.width))
        ya, yb = draw(coords(terrain.height)), draw(coords(terrain.height))
        out.append((min(xa, xb), min(ya, yb), max(xa, xb), max(ya, yb)))
    return np.array(out, dtype=np.int64).reshape(-1, 4).T


@pytest.mark.slow
@SETTINGS
@given(data=st.data(), terrain=terrains())
def test_any_solid_in_boxes_never_misses(data, terrain):
    """What the raycast broad phase relies on: a box holding a solid cell says so,
    and a box that misses the world (or a world that is all air) says no."""
    x0, y0, x1, y1 = data.draw(boxes(terrain))
    got = terrain.any_solid_in_boxes(x0, y0, x1, y1)
    for i, b in enumerate(zip(x0.tolist(), y0.tolist(), x1.tolist(), y1.tolist())):
        if brute_any_solid(terrain, *b):
            assert got[i], b
        outside = b[2] < 0 or b[0] >= terrain.width or b[3] < 0 or b[1] >= terrain.height
        if outside or terrain.solid_count() == 0:
            assert not got[i], b


@pytest.mark.slow
@SETTINGS
@given(data=st.data(), terrain=terrains())
def test_any_solid_in_boxes_block_semantics(data, terrain):
    """The answer is exact at the documented 8x8 block granularity."""
    x0, y0, x1, y1 = data.draw(boxes(terrain))
    got = terrain.any_solid_in_boxes(x0, y0, x1, y1)
    b = OCCUPANCY_BLOCK
    for i, (a, c, d, e) in enumerate(zip(x0.tolist(), y0.tolist(), x1.tolist(), y1.tolist())):
        if d < 0 or a >= terrain.width or e < 0 or c >= terrain.height:
            assert not got[i]
            continue
        xa, xb = max(a, 0) // b * b, (min(d, terrain.width - 1) // b + 1) * b - 1
        ya, yb = max(c, 0) // b * b, (min(e, terrain.height - 1) // b + 1) * b - 1
        assert got[i] == brute_any_solid(terrain, xa, ya, xb, yb)


@pytest.mark.slow
@SETTINGS
@given(data=st.data(), terrain=terrains())
def test_occupancy_follows_writes(data, terrain):
    """After writes (that make the summed-area table stale) answers still never miss."""
    for flat, material, colour in data.draw(write_batches(terrain, max_batches=3)):
        terrain.write(flat, material, colour)
        x0, y0, x1, y1 = data.draw(boxes(terrain, max_size=10))
        got = terrain.any_solid_in_boxes(x0, y0, x1, y1)
        for i, box in enumerate(zip(x0.tolist(), y0.tolist(), x1.tolist(), y1.tolist())):
            if brute_any_solid(terrain, *box):
                assert got[i]
        if terrain.solid_count() == 0:
            assert not got.any()


# ------------------------------------------------------------------- queries
@SETTINGS
@given(data=st.data(), terrain=terrains(max_side=20))
def test_is_solid_and_are_solid(data, terrain):
    pts = data.draw(st.lists(st.tuples(coords(terrain.width, 50), coords(terrain.height, 50)),
                             max_size=30))
    xs = np.array([p[0] for p in pts], dtype=np.int64)
    ys = np.array([p[1] for p in pts], dtype=np.int64)
    grid = terrain.material_grid()
    expected = [0 <= x < terrain.width and 0 <= y < terrain.height and grid[y, x] != 0 for x, y in pts]
    assert [terrain.is_solid(x, y) for x, y in pts] == expected
    assert terrain.are_solid(xs, ys).tolist() == expected
    ids = [int(grid[y, x]) if 0 <= x < terrain.width and 0 <= y < terrain.height else 0 for x, y in pts]
    assert terrain.material_at(xs, ys).tolist() == ids


def test_out_of_bounds_is_air():
    terrain = make_terrain(np.full((3, 4), METAL, dtype=np.uint8))
    for x, y in [(-1, 0), (0, -1), (4, 0), (0, 3), (-100, -100), (10**9, 10**9), (4, 3)]:
        assert terrain.is_solid(x, y) is False
    xs = np.array([-1, 0, 4, 3, 2])
    ys = np.array([0, -1, 0, 3, 1])
    assert terrain.are_solid(xs, ys).tolist() == [False, False, False, False, True]


def test_material_grid_is_read_only():
    terrain = make_terrain(np.zeros((2, 3), dtype=np.uint8))
    assert terrain.material_grid().shape == (2, 3) == terrain.shape
    with pytest.raises(ValueError):
        terrain.material_grid()[0, 0] = DIRT


# ---------------------------------------------------------------- validation
@pytest.mark.parametrize("bad", [0, -1, -64, True, False, 1.0, 2.5, "8", None,
                                 MAX_WORLD_SIDE + 1, 10**12, np.float64(8.0)])
def test_check_size_rejects(bad):
    with pytest.raises(ValueError, match="width"):
        check_size(bad, 10)
    with pytest.raises(ValueError, match="height"):
        check_size(10, bad)
    with pytest.raises(ValueError, match="width"):
        Terrain(bad, 10)
    with pytest.raises(ValueError, match="height"):
        Terrain(10, bad)


@pytest.mark.parametrize("good", [1, 7, MAX_WORLD_SIDE, np.int64(5), np.uint16(3)])
def test_check_size_accepts(good):
    assert check_size(good, 1) == (int(good), 1)
    assert check_size(1, good) == (1, int(good))
    assert type(check_size(good, 1)[0]) is int


def test_check_size_refuses_worlds_above_the_documented_cell_limit_up_front():
    """32768² used to be accepted and fail later with MemoryError; the limit is 2^26 cells."""
    assert check_size(8192, 8192) == (8192, 8192)
    assert check_size(MAX_WORLD_SIDE, MAX_WORLD_CELLS // MAX_WORLD_SIDE) == (32768, 2048)
    for width, height in ((8193, 8192), (MAX_WORLD_SIDE, MAX_WORLD_SIDE), (MAX_WORLD_SIDE, 2049)):
        with pytest.raises(ValueError, match="width \\* height must be at most 67,108,864 cells"):
            Terrain(width, height)


def test_load_arrays_validates_shapes():
    terrain = Terrain(5, 3)
    good_m = np.zeros((3, 5), dtype=np.uint8)
    good_c = np.zeros((3, 5), dtype=np.uint32)
    for bad in (np.zeros((5, 3)), np.zeros(15), np.zeros((3, 5, 1)), np.zeros((3, 4))):
        with pytest.raises(ValueError, match="material"):
            terrain.load_arrays(bad, good_c)
        with pytest.raises(ValueError, match="colour"):
            terrain.load_arrays(good_m, bad)
    material = good_m.copy()
    material[1, 2] = ROCK
    material[0, 0] = DIRT
    colour = np.full((3, 5), 1234, dtype=np.uint32)
    terrain.load_arrays(material, colour)
    assert terrain.solid_count() == 2
    assert terrain.colour_grid()[1, 2] == 1234 and terrain.colour_grid()[0, 1] == 0
    assert_counts_exact(terrain)


def test_from_material_grid_validates():
    with pytest.raises(ValueError, match="2-D"):
        Terrain.from_material_grid(np.zeros(5, dtype=np.uint8), MaterialTable())
    with pytest.raises(ValueError, match="unknown"):
        Terrain.from_material_grid(np.full((2, 2), 99, dtype=np.uint8), MaterialTable())


@pytest.mark.slow
@SETTINGS
@given(grid=material_grids())
def test_from_material_grid_palette_colours(grid):
    table = MaterialTable()
    terrain = make_terrain(grid)
    assert terrain.material_grid().tolist() == grid.tolist()
    colours = terrain.colour_grid()
    for mat in table:
        where = grid == mat.id
        if mat.id == AIR:
            assert (colours[where] == 0).all()
        else:
            assert np.isin(colours[where], np.array(mat.palette, dtype=np.uint32)).all()
    assert_counts_exact(terrain)


# ----------------------------------------------------------------------- PNG
def pack(r, g, b) -> np.ndarray:
    """B,G,R,A packed uint32 with alpha 255, computed here independently."""
    return (np.asarray(b, np.uint32) | (np.asarray(g, np.uint32) << 8) | (np.asarray(r, np.uint32) << 16)
            | np.uint32(0xFF000000))


def first_palette_rgb(material) -> tuple[int, int, int]:
    c = material.palette[0]
    return (c >> 16) & 255, (c >> 8) & 255, c & 255


def test_from_png_rgba_alpha_decides(tmp_path):
    rng = np.random.default_rng(4)
    rgba = rng.integers(0, 256, (9, 13, 4), dtype=np.uint8)
    rgba[..., 3][rng.random((9, 13)) < 0.4] = 0
    rgba[0, 0] = (0, 0, 0, 1)       # black but barely opaque: solid
    rgba[0, 1] = (255, 255, 255, 0)  # white but transparent: air
    path = tmp_path / "rgba.png"
    write_png(path, rgba)
    terrain = Terrain.from_png(path, MaterialTable())
    solid = rgba[..., 3] > 0
    assert terrain.shape == (9, 13)
    assert terrain.material_grid().tolist() == np.where(solid, DIRT, AIR).tolist()
    expected_colour = np.where(solid, pack(rgba[..., 0], rgba[..., 1], rgba[..., 2]), 0)
    assert np.array_equal(terrain.colour_grid(), expected_colour)
    assert "alpha" in terrain.source and str(path) in terrain.source
    assert_counts_exact(terrain)
    # The material argument, by name or id.
    assert (Terrain.from_png(path, MaterialTable(), material="sand").material_grid()[solid] == SAND).all()
    assert (Terrain.from_png(path, MaterialTable(), material=ROCK).material_grid()[solid] == ROCK).all()
    with pytest.raises(ValueError, match="material"):
        Terrain.from_png(path, MaterialTable(), material="air")
    with pytest.raises(ValueError, match="material"):
        Terrain.from_png(path, MaterialTable(), material="cheese")


def test_from_png_rgb_key_colour(tmp_path):
    rng = np.random.default_rng(5)
    rgb = rng.integers(0, 256, (7, 11, 3), dtype=np.uint8)
    rgb[rng.random((7, 11)) < 0.3] = (0, 0, 0)
    rgb[rng.random((7, 11)) < 0.2] = (255, 0, 255)
    rgb[3, 3] = (0, 0, 1)  # nearly black is not the key
    path = tmp_path / "rgb.png"
    write_png(path, rgb)
    # Default: black is air.
    terrain = Terrain.from_png(path, MaterialTable())
    solid = ~(rgb == 0).all(axis=-1)
    assert terrain.material_grid().tolist() == np.where(solid, DIRT, AIR).tolist()
    assert np.array_equal(terrain.colour_grid(), np.where(solid, pack(*np.moveaxis(rgb, -1, 0)), 0))
    assert "key colour" in terrain.source and "0,0,0" in terrain.source
    assert_counts_exact(terrain)
    # A custom key: magenta is air, black is solid.
    terrain = Terrain.from_png(path, MaterialTable(), air_colour=(255, 0, 255))
    solid = ~(rgb == np.array([255, 0, 255], dtype=np.uint8)).all(axis=-1)
    assert terrain.material_grid().tolist() == np.where(solid, DIRT, AIR).tolist()
    assert "255,0,255" in terrain.source
    assert_counts_exact(terrain)
    for bad in [(256, 0, 0), (1, 2), "red", (-1, 0, 0)]:
        with pytest.raises(ValueError, match="air_colour"):
            Terrain.from_png(path, MaterialTable(), air_colour=bad)


def test_from_png_material_mask(tmp_path):
    table = MaterialTable()
    colours = default_mask_colours(table)
    # Each material's first palette colour names it; black is air.
    assert colours[(0, 0, 0)] == AIR
    for mat in table:
        if mat.id != AIR:
            assert colours[first_palette_rgb(mat)] == mat.id
    rng = np.random.default_rng(6)
    h, w = 10, 12
    ids = rng.choice([DIRT, SAND, ROCK, METAL], (h, w))
    solid = rng.random((h, w)) < 0.7
    mask = np.zeros((h, w, 3), dtype=np.uint8)
    for mid in (DIRT, SAND, ROCK, METAL):
        mask[(ids == mid) & solid] = first_palette_rgb(table[mid])
    image = rng.integers(0, 256, (h, w, 4), dtype=np.uint8)
    image[..., 3] = np.where(solid, 255, 0)
    write_png(tmp_path / "img.png", image)
    write_png(tmp_path / "mask.png", mask)
    terrain = Terrain.from_png(tmp_path / "img.png", table, mask=tmp_path / "mask.png")
    assert terrain.material_grid().tolist() == np.where(solid, ids, AIR).tolist()
    # Colours still come from the terrain image, not the mask.
    expected_colour = np.where(solid, pack(image[..., 0], image[..., 1], image[..., 2]), 0)
    assert np.array_equal(terrain.colour_grid(), expected_colour)
    assert "alpha" in terrain.source
    assert_counts_exact(terrain)
    for mid in (DIRT, SAND, ROCK, METAL):
        assert terrain.solid_count_by_material()[mid] == int(((ids == mid) & solid).sum())
    # A custom mapping by name.
    custom = np.zeros((h, w, 3), dtype=np.uint8)
    custom[solid] = (10, 20, 30)
    write_png(tmp_path / "custom.png", custom)
    terrain = Terrain.from_png(tmp_path / "img.png", table, mask=tmp_path / "custom.png",
                               mask_colours={(10, 20, 30): "metal", (0, 0, 0): "air"})
    assert terrain.material_grid().tolist() == np.where(solid, METAL, AIR).tolist()


def test_from_png_mask_wrong_size(tmp_path):
    write_png(tmp_path / "img.png", np.full((4, 5, 4), 255, dtype=np.uint8))
    write_png(tmp_path / "mask.png", np.zeros((5, 4, 3), dtype=np.uint8))
    with pytest.raises(ValueError, match="mask"):
        Terrain.from_png(tmp_path / "img.png", MaterialTable(), mask=tmp_path / "mask.png")


def test_from_png_unknown_mask_colour(tmp_path):
    table = MaterialTable()
    write_png(tmp_path / "img.png", np.full((4, 5, 4), 255, dtype=np.uint8))
    mask = np.zeros((4, 5, 3), dtype=np.uint8)
    mask[...] = first_palette_rgb(table[DIRT])
    mask[2, 3] = (1, 2, 3)
    write_png(tmp_path / "mask.png", mask)
    with pytest.raises(ValueError, match="mask") as info:
        Terrain.from_png(tmp_path / "img.png", table, mask=tmp_path / "mask.png")
    assert "(1, 2, 3)" in str(info.value)


# ------------------------------------------- write accounting and broad phase twins
def _derived(terrain: Terrain) -> dict[str, object]:
    return {"material": terrain.material.copy(), "colour": terrain.colour.copy(),
            "loose": terrain.loose.copy(), "loose_per_chunk": terrain.loose_per_chunk.copy(),
            "loose_total": terrain._loose_total, "blocks": terrain._block_solid.copy(),
            "by_material": terrain.solid_count_by_material(), "tiles": terrain.dirty_tiles.copy(),
            "settle": set(terrain.settle_dirty), "revision": terrain.revision,
            "table": terrain.occupancy_table().copy()}


@pytest.mark.slow
@SETTINGS
@pytest.mark.parametrize("accounting", ["scalar", pytest.param("compiled", marks=NO_NUMBA)])
@given(data=st.data(), grid=material_grids(min_side=1, max_side=40))
def test_write_accounting_twin_agrees_with_numpy(accounting, data, grid):
    """The compiled path's one-loop write bookkeeping (``account_written_scalar``, and
    ``summed_area_rows_scalar`` rebuilding the occupancy table from the first changed
    block row) leaves every derived count, mark, table and dirty set exactly as the numpy
    bookkeeping does, for writes and kernel-reported writes, loose or not, one value or
    one per cell."""
    numpy_side, twin_side = make_terrain(grid), make_terrain(grid)
    if accounting == "scalar":
        twin_side.accounting, twin_side.summed_area_rows = account_written_scalar, summed_area_rows_scalar
    else:
        twin_side.accounting = compiled(account_written_scalar)
        twin_side.summed_area_rows = compiled(summed_area_rows_scalar)
    for terrain in (numpy_side, twin_side):
        terrain.track_settle = True
    for flat, material, colour in data.draw(write_batches(numpy_side, max_batches=5)):
        loose = data.draw(st.one_of(st.booleans(), st.lists(st.booleans(), min_size=len(flat),
                                                             max_size=len(flat)).map(np.array)))
        reported = data.draw(st.booleans())
        one_old = data.draw(st.booleans())
        for terrain in (numpy_side, twin_side):
            if reported:  # a kernel wrote the cells; the terrain is told what they held
                old_material = terrain.material[flat].copy()
                if one_old and len(flat) and (old_material == old_material[0]).all():
                    old_material = int(old_material[0])  # one value for all, as deposits report air
                old_colour = terrain.colour[flat].copy()
                terrain.material[flat] = material
                terrain.colour[flat] = np.where(terrain.material[flat] != 0, colour, 0)
                terrain.record_written(flat, old_material, loose=loose, old_colour=old_colour)
            else:
                terrain.write(flat, material, colour, loose=loose)
        a, b = _derived(numpy_side), _derived(twin_side)
        full = numpy_side._summed_area.copy()
        np.cumsum(np.cumsum(numpy_side._block_solid.reshape(numpy_side.blocks_high, numpy_side.blocks_wide),
                            axis=0), axis=1, out=full[1:, 1:])
        assert np.array_equal(a["table"], full)  # the partial rebuild is the whole one
        for key in a:
            assert np.array_equal(a[key], b[key]) if isinstance(a[key], np.ndarray) else a[key] == b[key], key
        twin_side.check_consistency()


@pytest.mark.slow
@SETTINGS
@given(data=st.data(), terrain=terrains())
def test_first_solid_row_has_no_solid_above_it(data, terrain):
    """What the compiled broad phases skip on: no solid cell lies above
    ``first_solid_row()``, which is the top of the 8-row band holding the topmost solid
    cell (``height`` for an all-air world), and stays so after writes."""
    for flat, material, colour in [(np.zeros(0, dtype=np.int64), 0, 0)] + data.draw(write_batches(terrain, 3)):
        terrain.write(flat, material, colour)
        rows = np.flatnonzero(terrain.material_grid().any(axis=1))
        top = terrain.first_solid_row()
        if len(rows) == 0:
            assert top == terrain.height
        else:
            assert top == rows[0] // OCCUPANCY_BLOCK * OCCUPANCY_BLOCK


@SETTINGS
@given(ops=st.lists(st.tuples(st.sampled_from(["add", "update", "discard", "clear", "begin", "commit", "rollback"]),
                              st.lists(st.integers(0, 29), max_size=6)), max_size=30))
def test_chunk_set_is_a_set_with_undo(ops):
    """The dirty settle chunks behave as a Python set of ids (ascending iteration), and a
    rollback restores them as they were at begin()."""
    chunks, shadow, saved = ChunkSet(30), set(), None
    for op, ids in ops:
        if op == "add" and ids:
            chunks.add(ids[0])
            shadow.add(ids[0])
        elif op == "update":
            chunks.update(ids if len(ids) % 2 else np.array(ids, dtype=np.int64))
            shadow.update(ids)
        elif op == "discard" and ids:
            chunks.discard(ids[0])
            shadow.discard(ids[0])
        elif op == "clear":
            chunks.clear()
            shadow.clear()
        elif op == "begin":
            chunks.begin()
            saved = set(shadow)
        elif op == "commit":
            chunks.commit()
            saved = None
        elif op == "rollback":
            chunks.rollback()
            if saved is not None:
                shadow = saved
            saved = None
        assert list(chunks) == sorted(shadow) and len(chunks) == len(shadow) and bool(chunks) == bool(shadow)
        assert chunks.ids().tolist() == sorted(shadow) and all(i in chunks for i in shadow)


def test_chunk_set_refuses_ids_outside_the_world():
    chunks = ChunkSet(4)
    for bad in ([4], [-1], [1.5]):
        with pytest.raises(ValueError, match="settle chunk ids must be ints in 0..3"):
            chunks.update(bad)
    assert not chunks
