"""Per-cell property overrides: the property-mask PNG, the rules that use it, resets, errors.

Encoding under test (documented in engine.io.imagemap.decode_property_mask): alpha 0 =
no override; R = surface stickiness R*10 px/s (255 = infinite); G = surface
bounciness G/255; B = strength B/255.  Expected values are written out by hand.
"""

from __future__ import annotations

import copy
import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pixel_terrain.engine import Sandbox, Terrain
from pixel_terrain.engine.kernels.carve import carve, carve_scalar
from pixel_terrain.engine.io.imagemap import decode_property_mask
from pixel_terrain.engine.world.materials import DIRT, METAL, MaterialTable
from pixel_terrain.engine.io.imagemap import write_png
from strategies import KERNEL_PARAMS, explosions, seeds, terrains
from pixel_terrain.systems.materials import glue, rubber
from pixel_terrain.engine.physics import physics_plugin
from helpers import ledger_balances

PLUGINS = [physics_plugin, rubber, glue]
NAMES = ("cell_stickiness", "cell_bounciness", "cell_strength")


def mask(width: int, height: int, cells: dict[tuple[int, int], tuple[int, int, int]]) -> np.ndarray:
    """An RGBA property mask: alpha 0 everywhere except ``cells`` -> (R, G, B)."""
    rgba = np.zeros((height, width, 4), dtype=np.uint8)
    for (x, y), rgb in cells.items():
        rgba[y, x] = (*rgb, 255)
    return rgba


def overrides_of(sb: Sandbox, x: int, y: int) -> tuple[float, float, float]:
    cell = x + y * sb.terrain.width
    return tuple(float(np.nan if getattr(sb.terrain, n) is None else getattr(sb.terrain, n)[cell])
                 for n in NAMES)


# ------------------------------------------------------------------ decoding
def test_decode_follows_the_documented_encoding():
    rgba = np.array([[[0, 0, 0, 255], [254, 255, 255, 1], [255, 51, 128, 255], [7, 9, 9, 0]]],
                    dtype=np.uint8)
    stickiness, bounciness, strength = decode_property_mask(rgba)
    assert all(a.dtype == np.float32 and a.shape == (4,) for a in (stickiness, bounciness, strength))
    assert stickiness[:3].tolist() == [0.0, 2540.0, math.inf]
    assert bounciness[:3].tolist() == [0.0, 1.0, np.float32(51 / 255)]
    assert strength[:3].tolist() == [0.0, 1.0, np.float32(128 / 255)]
    assert np.isnan([stickiness[3], bounciness[3], strength[3]]).all()  # alpha 0: no override


def test_load_property_mask_sets_solid_cells_and_drops_air_ones(tmp_path):
    path = tmp_path / "props.png"
    with Sandbox(6, 4) as sb:
        sb.paint_rect(0, 2, 6, 2, "dirt")
        write_png(path, mask(6, 4, {(1, 2): (30, 255, 0), (2, 3): (255, 0, 255), (4, 0): (10, 10, 10)}))
        assert sb.load_property_mask(str(path)) == 2  # (4, 0) is air: dropped
        assert overrides_of(sb, 1, 2) == (300.0, 1.0, 0.0)
        assert overrides_of(sb, 2, 3) == (math.inf, 0.0, 1.0)
        assert np.isnan(overrides_of(sb, 4, 0)).all() and np.isnan(overrides_of(sb, 0, 2)).all()
        sb.terrain.check_consistency()
        # Loading again replaces every override (alpha 0 everywhere: none left, nothing allocated).
        write_png(path, mask(6, 4, {}))
        assert sb.load_property_mask(str(path)) == 0
        assert sb.terrain.property_overrides() == {}


def test_a_mask_without_alpha_overrides_every_solid_pixel(tmp_path):
    path = tmp_path / "rgb.png"
    write_png(path, np.full((4, 5, 3), (20, 0, 255), dtype=np.uint8))
    with Sandbox(5, 4) as sb:
        sb.paint_rect(0, 1, 5, 3, "dirt")
        assert sb.load_property_mask(path) == 15
        assert np.nanmax(sb.terrain.cell_stickiness) == 200.0
        assert np.count_nonzero(~np.isnan(sb.terrain.cell_strength)) == 15


# ------------------------------------------------------------ the rules use it
@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
def test_strength_one_cells_survive_a_blast_that_takes_their_neighbours(kernels, tmp_path):
    path = tmp_path / "strong.png"
    pattern = {(x, y): (0, 0, 255) for y in range(30) for x in range(30) if (x + 2 * y) % 5 == 0}
    write_png(path, mask(30, 30, pattern))
    with Sandbox(30, 30, kernels=kernels, destruction_resolution=1) as sb:
        sb.paint_rect(0, 10, 30, 20, "dirt")  # dirt: strength 0, all of it goes unless overridden
        sb.load_property_mask(path)
        sb.explode(15.0, 20.0, 8.0)
        grid = sb.terrain.material_grid()
        ys, xs = np.mgrid[0:30, 0:30]
        blast = (xs + 0.5 - 15.0) ** 2 + (ys + 0.5 - 20.0) ** 2 < 64.0
        strong = (xs + 2 * ys) % 5 == 0
        solid_before = ys >= 10
        assert (grid[blast & strong & solid_before] == DIRT).all()
        assert (grid[blast & ~strong & solid_before] == 0).all()
        assert (grid[~blast & solid_before] == DIRT).all()
        assert ledger_balances(sb)


@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
def test_a_strength_override_can_make_metal_destructible(kernels, tmp_path):
    path = tmp_path / "weak.png"
    write_png(path, mask(20, 20, {(x, y): (0, 0, 0) for y in range(20) for x in range(10)}))
    with Sandbox(20, 20, kernels=kernels) as sb:
        sb.paint_rect(0, 0, 20, 20, "metal")
        sb.load_property_mask(path)
        sb.explode(10.0, 10.0, 6.0)
        grid = sb.terrain.material_grid()
        assert (grid[:, 10:] == METAL).all()  # metal as usual
        assert (grid[6:14, 5:10] == 0).any() and (grid[:, :10] != METAL).sum() > 20


def glue_spot_world(kernels: str, tmp_path, rgb=(255, 0, 0), contact: str = "cell") -> Sandbox:
    """64x32, no gravity, a dirt wall at x = 40..47 whose face cell (40, 16) has ``rgb``.
    The seed's bounce timing by default: the rest of a 5000 px/s step would fly a bounced
    pixel out of this world (the surface rules chosen are the same under both timings)."""
    sb = Sandbox(64, 32, gravity=0.0, kernels=kernels, plugins=PLUGINS, contact=contact)
    sb.paint_rect(40, 0, 8, 32, "dirt")
    path = tmp_path / "spot.png"
    write_png(path, mask(64, 32, {(40, 16): rgb}))
    sb.load_property_mask(path)
    return sb


@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
def test_a_glue_valued_cell_in_a_dirt_wall_catches_a_fast_pixel(kernels, tmp_path):
    with glue_spot_world(kernels, tmp_path) as sb:
        sb.spray(10.5, 16.5, 5000.0, 0.0, 1, "dirt")  # straight at the glue cell
        sb.spray(10.5, 10.5, 5000.0, 0.0, 1, "dirt")  # at plain dirt
        sb.step()
        assert len(sb.pixels) == 1 and sb.pixels.y[0] == 10.5
        assert sb.pixels.vx[0] == -5000.0 * 0.85  # the other bounced as dirt does
        assert sb.terrain.material[39 + 16 * 64] == DIRT  # the caught one is static
        assert ledger_balances(sb)


@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
@pytest.mark.parametrize("green, factor", [(255, 1.0), (0, 0.0), (51, float(np.float32(51 / 255)))])
def test_a_bounciness_override_scales_the_bounce(kernels, green, factor, tmp_path):
    for contact in ("cell", "impact"):
        with glue_spot_world(kernels, tmp_path, rgb=(0, green, 0), contact=contact) as sb:  # R 0: never sticks
            sb.spray(10.5, 16.5, 1000.0, 0.0, 1, "dirt")  # would stick on dirt (< 1500 px/s)
            sb.step(2)
            assert len(sb.pixels) == 1
            assert sb.pixels.vx[0] == -1000.0 * factor and sb.pixels.y[0] == 16.5
            # impact: the face at x = 40 is 3.83 px short of the step's end, flown back at the
            # reflected speed (at factor 0 the pixel would rest on the face: the cell rule places it)
            rest = 10.5 + 2 * 1000.0 / 60 - 40.0
            expected = 40.0 - rest * factor if contact == "impact" and factor > 0 else 39.5
            assert sb.pixels.x[0] == pytest.approx(expected, abs=1e-9)


@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
def test_per_cell_beats_the_materials_surface_rule(kernels, tmp_path):
    """A glue wall whose face cell says 'stickiness 0, bounciness 1': the pixel bounces."""
    with Sandbox(64, 32, gravity=0.0, kernels=kernels, plugins=PLUGINS, contact="cell") as sb:  # (see glue_spot_world)
        sb.paint_rect(40, 0, 8, 32, "glue")
        write_png(tmp_path / "p.png", mask(64, 32, {(40, 16): (0, 255, 0)}))
        sb.load_property_mask(tmp_path / "p.png")
        sb.spray(10.5, 16.5, 5000.0, 0.0, 1, "sand")
        sb.spray(10.5, 12.5, 5000.0, 0.0, 1, "sand")
        sb.step()
        assert len(sb.pixels) == 1 and sb.pixels.y[0] == 16.5 and sb.pixels.vx[0] == -5000.0


# ---------------------------------------------------------------- resets
def test_write_resets_exactly_the_written_cells():
    terrain = Terrain.from_material_grid(np.full((4, 4), DIRT, dtype=np.uint8), MaterialTable())
    assert terrain.override_cells(np.arange(16), stickiness=5.0, bounciness=0.5, strength=1.0) == 16
    terrain.write(np.array([1, 6]), DIRT, 0xFF000000)  # same material: still reset
    terrain.write(np.array([11]), 0, 0)
    for name in NAMES:
        array = getattr(terrain, name)
        assert np.isnan(array[[1, 6, 11]]).all()
        assert not np.isnan(np.delete(array, [1, 6, 11])).any()
    terrain.check_consistency()


@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
def test_paint_and_explode_reset_overrides_but_survivors_keep_theirs(kernels, tmp_path):
    path = tmp_path / "all.png"
    write_png(path, np.full((20, 20, 4), (255, 100, 0, 255), dtype=np.uint8))  # glue-like, strength 0
    with Sandbox(20, 20, kernels=kernels) as sb:
        sb.paint_rect(0, 0, 20, 20, "dirt")
        sb.paint_rect(0, 10, 20, 10, "metal")
        sb.load_property_mask(path)
        sb.terrain.override_cells(np.arange(200, 400), strength=1.0)  # the metal half: survives
        sb.paint_rect(0, 0, 5, 5, "rock")
        assert np.isnan(overrides_of(sb, 2, 2)).all() and overrides_of(sb, 7, 2)[0] == math.inf
        before = sb.terrain.material.copy()
        sb.explode(10.0, 10.0, 5.0)
        carved = np.flatnonzero((before != 0) & (sb.terrain.material == 0))
        survivors = np.flatnonzero((sb.terrain.material != 0) & (np.arange(400) >= 200))
        assert len(carved) > 20 and (carved < 200).all()
        for name in NAMES:
            assert np.isnan(getattr(sb.terrain, name)[carved]).all(), name
        assert (sb.terrain.cell_strength[survivors] == 1.0).all()
        assert (sb.terrain.cell_stickiness[survivors] == math.inf).all()
        sb.terrain.check_consistency()


@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
def test_a_carved_and_redeposited_glue_cell_is_plain_dirt_again(kernels, tmp_path):
    """Before: the floor's glue-valued cell catches a 5000 px/s pixel.  After that cell is
    blasted out and its own debris settles back into the hole, the same shot bounces."""
    def world() -> Sandbox:
        sb = Sandbox(32, 64, kernels=kernels, destruction_resolution=1, plugins=PLUGINS)
        sb.paint_rect(0, 40, 32, 24, "dirt")
        write_png(tmp_path / "floor.png", mask(32, 64, {(16, 40): (255, 0, 0)}))
        sb.load_property_mask(tmp_path / "floor.png")
        return sb

    with world() as sb:
        sb.spray(16.5, 5.5, 0.0, 5000.0, 1, "sand")
        sb.step()
        assert len(sb.pixels) == 0 and sb.terrain.material[16 + 39 * 32] != 0
    with world() as sb:
        sb.explode(16.5, 40.5, 0.6, debris_speed=0.0)  # just that cell; its debris falls back
        assert sb.terrain.material[16 + 40 * 32] == 0 and len(sb.pixels) == 1
        for _ in range(30):
            sb.step()
        assert len(sb.pixels) == 0 and sb.terrain.material[16 + 40 * 32] == DIRT
        assert np.isnan(overrides_of(sb, 16, 40)).all()
        sb.spray(16.5, 5.5, 0.0, 5000.0, 1, "sand")
        sb.step()
        assert len(sb.pixels) == 1 and sb.pixels.vy[0] < 0  # bounced off plain dirt
        assert ledger_balances(sb)


def test_a_world_without_overrides_never_allocates_them():
    with Sandbox.generated(64, 48, seed=2, plugins=PLUGINS) as sb:
        sb.explode(30, 30, 10)
        sb.spray(10, 5, 900, 0, 50, "glue", spread=0.5)
        sb.paint_rect(0, 0, 10, 10, "rubber")
        sb.step(40)
        assert sb.terrain.property_overrides() == {}
        assert all(getattr(sb.terrain, name) is None for name in NAMES)


def test_overrides_are_part_of_the_state_hash(tmp_path):
    with Sandbox(16, 16) as a, Sandbox(16, 16) as b:
        for sb in (a, b):
            sb.paint_rect(0, 8, 16, 8, "dirt")
        assert a.state_hash() == b.state_hash()
        write_png(tmp_path / "one.png", mask(16, 16, {(3, 9): (0, 0, 255)}))
        a.load_property_mask(tmp_path / "one.png")
        assert a.state_hash() != b.state_hash()
        b.load_property_mask(tmp_path / "one.png")
        assert a.state_hash() == b.state_hash()
        b.terrain.override_cells(3 + 9 * 16, strength=0.5)
        assert a.state_hash() != b.state_hash()


# ---------------------------------------------------------- Sandbox.from_png
def test_from_png_with_properties(tmp_path):
    terrain = np.zeros((32, 64, 4), dtype=np.uint8)
    terrain[:, 40:48] = (120, 80, 40, 255)
    write_png(tmp_path / "t.png", terrain)
    write_png(tmp_path / "p.png", mask(64, 32, {(40, 16): (255, 0, 0), (2, 2): (255, 0, 0)}))
    with Sandbox.from_png(str(tmp_path / "t.png"), properties=str(tmp_path / "p.png"), gravity=0.0) as sb:
        assert overrides_of(sb, 40, 16)[0] == math.inf
        assert np.isnan(overrides_of(sb, 2, 2)).all()  # air in the terrain image
        sb.spray(10.5, 16.5, 5000.0, 0.0, 1, "dirt")
        sb.step()
        assert len(sb.pixels) == 0


# ------------------------------------------------------------------ bad masks
def bad_files(tmp_path) -> dict[str, tuple[object, str]]:
    write_png(tmp_path / "small.png", mask(10, 10, {(1, 1): (1, 1, 1)}))
    (tmp_path / "text.png").write_text("not an image at all")
    good = tmp_path / "good.png"
    write_png(good, mask(20, 16, {}))
    (tmp_path / "truncated.png").write_bytes(good.read_bytes()[:30])
    return {"wrong size": (tmp_path / "small.png", r"10x10.*20x16"),
            "not a PNG": (tmp_path / "text.png", "PNG"),
            "truncated": (tmp_path / "truncated.png", "PNG")}


@pytest.mark.parametrize("case", ["wrong size", "not a PNG", "truncated"])
def test_bad_masks_raise_naming_the_argument_and_change_nothing(case, tmp_path):
    path, message = bad_files(tmp_path)[case]
    with Sandbox(20, 16, plugins=PLUGINS) as sb:
        sb.paint_rect(0, 8, 20, 8, "dirt")
        sb.terrain.override_cells(np.arange(160, 200), stickiness=math.inf, strength=1.0)
        sb.spray(5, 2, 100, 0, 10, "glue")
        before = sb.state_hash()
        saved = {name: copy.copy(getattr(sb.terrain, name)) for name in NAMES}
        with pytest.raises(ValueError, match=r"^path") as error:
            sb.load_property_mask(path)
        assert re.search(message, str(error.value)), str(error.value)
        assert sb.state_hash() == before
        for name, value in saved.items():
            now = getattr(sb.terrain, name)
            assert (now is None and value is None) or now.tobytes() == value.tobytes()
        sb.step(3)  # and it still runs


def test_a_missing_mask_raises_oserror_and_changes_nothing(tmp_path):
    with Sandbox(20, 16) as sb:
        sb.paint_rect(0, 8, 20, 8, "dirt")
        before = sb.state_hash()
        with pytest.raises(OSError):
            sb.load_property_mask(tmp_path / "nope.png")
        assert sb.state_hash() == before


@pytest.mark.parametrize("case", ["wrong size", "not a PNG", "truncated"])
def test_from_png_with_a_bad_properties_mask_raises_and_leaks_no_world(case, tmp_path):
    path, message = bad_files(tmp_path)[case]
    write_png(tmp_path / "t.png", np.full((16, 20, 4), 255, dtype=np.uint8))
    with pytest.raises(ValueError, match=r"^properties"):
        Sandbox.from_png(str(tmp_path / "t.png"), properties=str(path))
    # (the autouse fixture fails the test if an esper world was left behind)


@pytest.mark.parametrize("kwargs, argument", [
    (dict(stickiness=-1.0), "stickiness"), (dict(bounciness=1.5), "bounciness"),
    (dict(strength=-0.1), "strength"), (dict(bounciness=math.inf), "bounciness"),
    (dict(stickiness="x"), "stickiness"),
])
def test_programmatic_overrides_are_validated(kwargs, argument):
    terrain = Terrain.from_material_grid(np.full((3, 3), DIRT, dtype=np.uint8), MaterialTable())
    with pytest.raises(ValueError, match=argument):
        terrain.override_cells([0, 1], **kwargs)
    with pytest.raises(ValueError, match=argument):
        terrain.set_property_overrides(**{k: np.full(9, v) if not isinstance(v, str) else v
                                          for k, v in kwargs.items()})
    with pytest.raises(ValueError, match="flat_index"):
        terrain.override_cells([9], strength=0.5)
    assert terrain.property_overrides() == {}


# ------------------------------------------------------ carve twins with overrides
@pytest.mark.slow
@settings(deadline=None)
@given(data=st.data(), terrain=terrains(), seed=seeds(), override_seed=st.integers(0, 2**32 - 1))
def test_carve_twins_agree_with_per_cell_strength(data, terrain, seed, override_seed):
    rng = np.random.default_rng(override_seed)
    size = terrain.width * terrain.height
    strength = np.where(rng.random(size) < 0.6, rng.choice([0.0, 1.0, 0.5, 128 / 255], size), np.nan)
    terrain.set_property_overrides(strength=strength)
    kw = data.draw(explosions(terrain))
    column = MaterialTable().strength_column
    results = []
    for kernel in (carve, carve_scalar):
        copy_ = copy.deepcopy(terrain)
        generator = np.random.default_rng(seed)
        debris = kernel(copy_, column, rng=generator, **kw)
        results.append((copy_, debris, generator))
    (vt, vd, vr), (st_, sd, sr) = results
    for name in ("x", "y", "vx", "vy", "material", "colour", "mass"):
        assert getattr(vd, name).tobytes() == getattr(sd, name).tobytes(), name
    assert np.array_equal(vt.material, st_.material)
    assert vr.bit_generator.state == sr.bit_generator.state
    if vt.cell_strength is not None:
        assert vt.cell_strength.tobytes() == st_.cell_strength.tobytes()
        # Cells overridden to strength 1.0 are still there; to 0.0 are gone if in the blast.
        kept = terrain.cell_strength == 1.0
        assert (vt.material[kept] == terrain.material[kept]).all()
    vt.check_consistency()


# --------------------------------------- float32 overrides are compared in float64
@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
def test_a_speed_just_below_a_per_cell_threshold_sticks(kernels, tmp_path):
    """The override is float32 (60.0 exactly); the speed 60 - 1e-9 must be compared in
    float64 by both twins (in float32 it would round to 60.0 and bounce)."""
    speed = 60.0 - 1e-9
    assert np.float32(speed) == np.float32(60.0) and math.sqrt(speed * speed) == speed
    for vx, sticks in ((speed, True), (60.0, False)):
        with glue_spot_world(kernels, tmp_path, rgb=(6, 255, 0)) as sb:  # R 6: 60 px/s
            sb.spray(38.5, 16.5, vx, 0.0, 1, "dirt")
            sb.step(3)  # 1 px per step: it reaches the wall in the second
            if sticks:
                assert len(sb.pixels) == 0 and sb.terrain.material[39 + 16 * 64] == DIRT
            else:
                assert len(sb.pixels) == 1 and sb.pixels.vx[0] == -60.0


@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
def test_a_draw_just_below_a_per_cell_strength_keeps_the_cell(kernels):
    """The seed's chance rule (``crater="chance"``): find a seed whose first draw d rounds
    *up* to float32 s; with strength s the cell must stay (d < s in float64), though
    float32(d) < s is False."""
    for seed in range(200):
        d = np.random.default_rng(seed).random()
        s = np.float32(d)
        if float(s) > d:
            break
    with Sandbox(8, 8, seed=seed, kernels=kernels, crater="chance") as sb:
        sb.paint_rect(0, 0, 8, 8, "dirt")
        sb.terrain.override_cells(3 + 3 * 8, strength=float(s))
        assert sb.explode(3.5, 3.5, 0.6) == 0  # one candidate cell, one draw: it stays
        assert sb.terrain.material[3 + 3 * 8] == DIRT
