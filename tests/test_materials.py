"""Materials as plugins: surface rules, rubber and glue, and vector == scalar with them.

Expected velocities are derived by hand from the documented rules (a flat wall's
normal is exact, a reflection off it negates one component, a bounce scales by the
bounciness in effect); expected terrain from the documented deposit rule.
"""

from __future__ import annotations

import contextlib

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from strategies import KERNEL_PARAMS, KERNELS

from pixel_terrain.engine import Material, MaterialTable, Sandbox
from pixel_terrain.engine.kernels.carve import DEFAULT_DEBRIS_SPEED
from pixel_terrain.engine.io.imagemap import decode_property_mask
from pixel_terrain.engine.world.materials import DIRT, SAND, pack_bgra
from pixel_terrain.systems.materials import ALL_MATERIAL_PLUGINS, glue, rubber, tnt
from pixel_terrain.engine.physics import physics_plugin
from helpers import ledger_balances

PLUGINS = [physics_plugin, rubber, glue]
SLOW = settings(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def wall_world(kernels: str, wall: str, **options) -> Sandbox:
    """64x32, no gravity, a wall of ``wall`` at x = 40..47 (its face at x = 40)."""
    sb = Sandbox(64, 32, gravity=0.0, kernels=kernels, plugins=PLUGINS, **options)
    sb.paint_rect(40, 0, 8, 32, wall)
    return sb


# ------------------------------------------------------------------ the data
def test_material_surface_fields_default_to_none_and_columns_to_nan():
    table = MaterialTable()
    for material in table:
        assert material.surface_stickiness is None and material.surface_bounciness is None
    assert np.isnan(table.surface_stickiness_column).all()
    assert np.isnan(table.surface_bounciness_column).all()
    r = table.add(rubber.NAME, rubber.PALETTE, **rubber.PROPERTIES).id
    g = table.add(glue.NAME, glue.PALETTE, **glue.PROPERTIES).id
    assert (r, g) == (5, 6)  # ids are assigned: the lowest free ones
    assert table.surface_stickiness_column[r] == 50.0 and table.surface_bounciness_column[r] == 0.9
    assert table.surface_stickiness_column[g] == math.inf and np.isnan(table.surface_bounciness_column[g])
    assert table.stickiness_column[g] == math.inf
    # Registering another material under a taken id or name is refused, never a replacement.
    with pytest.raises(ValueError, match="rubber"):
        table.register(Material(5, "rubber", (pack_bgra(1, 2, 3),)))
    with pytest.raises(ValueError, match="already"):
        table.add("rubber", (pack_bgra(1, 2, 3),))
    assert table.surface_stickiness_column[r] == 50.0
    # A snapshot restores the table exactly, columns included.
    before = table.snapshot()
    table.add("lava", (pack_bgra(255, 80, 0),), surface_bounciness=0.5)
    table.restore(before)
    assert "lava" not in table and np.isnan(table.surface_bounciness_column[7])


@pytest.mark.parametrize("field, value", [
    ("surface_stickiness", -1.0), ("surface_stickiness", float("nan")), ("surface_stickiness", -math.inf),
    ("surface_stickiness", "fast"), ("surface_stickiness", True),
    ("surface_bounciness", -0.01), ("surface_bounciness", 1.01), ("surface_bounciness", float("nan")),
    ("surface_bounciness", math.inf), ("surface_bounciness", False),
    ("stickiness", float("nan")), ("stickiness", -math.inf), ("stickiness", -5.0),
    ("bounciness", math.inf), ("strength", float("nan")),
])
def test_material_rejects_bad_numbers_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        Material(9, "test", (pack_bgra(9, 9, 9),), **{field: value})


@pytest.mark.parametrize("kwargs", [
    dict(stickiness=math.inf), dict(surface_stickiness=math.inf), dict(surface_stickiness=0.0),
    dict(surface_stickiness=2540), dict(surface_bounciness=0.0), dict(surface_bounciness=1.0),
])
def test_material_accepts_boundary_values(kwargs):
    material = Material(9, "test", (pack_bgra(9, 9, 9),), **kwargs)
    for name, value in kwargs.items():
        assert getattr(material, name) == value


# --------------------------------------------------------------- the plugins
def test_plugins_register_rubber_and_glue_and_leave_the_default_table_alone():
    assert set(ALL_MATERIAL_PLUGINS) == {rubber, glue, tnt}
    with Sandbox(8, 8) as plain:
        assert "rubber" not in plain.materials and "glue" not in plain.materials
        assert [m.name for m in plain.materials] == ["air", "dirt", "sand", "rock", "metal"]
    with Sandbox(8, 8, plugins=[physics_plugin, *ALL_MATERIAL_PLUGINS]) as sb:
        assert sb.materials.resolve("rubber") == 5 and sb.materials.resolve("glue") == 6
        assert sb.materials["rubber"].strength == 0.3
        assert sb.materials["glue"].surface_stickiness == math.inf
        assert sb.systems == ("integrate", "raycast_collide", "stick_or_bounce", "detonate", "react_tnt", "settle")
        before = sb.state_hash()
        sb.use(rubber)  # applying a plugin twice is a no-op
        assert sb.state_hash() == before


def test_sb_use_applies_a_material_module():
    with Sandbox(8, 8) as sb:
        sb.use(glue)
        assert sb.materials.resolve("glue") == 5  # the first free id
        assert "glue" in sb.plugins  # its registry name (the entry point)


def test_installing_over_a_different_material_is_refused_and_changes_nothing():
    with Sandbox(8, 8) as sb:
        sb.materials.add("rubber", (pack_bgra(255, 80, 0),))  # someone else's "rubber"
        before = sb.state_hash()
        with pytest.raises(ValueError, match="rubber"):
            sb.use(rubber)
        assert sb.materials["rubber"].palette == (pack_bgra(255, 80, 0),) and sb.state_hash() == before
        assert "rubber" not in sb.plugins


# ---------------------------------------------------------------- glue
@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
def test_glue_catches_a_pixel_that_bounces_off_dirt(kernels):
    """5000 px/s into a wall: dirt reflects it (x 0.85), glue keeps it at any speed.  (The
    seed's bounce timing: the rest of the step would fly the bounced pixel out of the world.)"""
    with wall_world(kernels, "dirt", contact="cell") as sb:
        sb.spray(10.5, 16.5, 5000.0, 0.0, 1, "dirt")
        sb.step()
        assert len(sb.pixels) == 1
        assert sb.pixels.vx[0] == -5000.0 * 0.85 and sb.pixels.vy[0] == 0.0
        assert (sb.pixels.x[0], sb.pixels.y[0]) == (39.5, 16.5)
        assert ledger_balances(sb)
    with wall_world(kernels, "glue") as sb:
        static = sb.census().static
        sb.spray(10.5, 16.5, 5000.0, 0.0, 1, "dirt")
        sb.step()
        assert len(sb.pixels) == 0
        assert sb.census().static == static + 1
        assert sb.terrain.material[39 + 16 * 64] == DIRT  # deposited in the last empty cell
        assert ledger_balances(sb)


@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
@pytest.mark.parametrize("speed", [1e6, 5000.0, 1600.0])
def test_sprayed_glue_sticks_to_dirt_at_any_speed(kernels, speed):
    with wall_world(kernels, "dirt") as sb:
        sb.spray(10.5, 16.5, speed, 0.0, 1, "glue")
        sb.step(2)  # 1600 px/s needs two steps to reach the wall
        assert len(sb.pixels) == 0
        assert sb.terrain.material[39 + 16 * 64] == sb.materials.resolve("glue")
        assert ledger_balances(sb)


@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
def test_a_surface_rule_beats_the_moving_pixels_own(kernels):
    """Glue pixels stick anywhere without a rule, but rubber's surface rule decides on rubber
    (the seed's bounce timing keeps the bounced pixel in this world)."""
    with wall_world(kernels, "rubber", contact="cell") as sb:
        sb.spray(10.5, 16.5, 5000.0, 0.0, 1, "glue")
        sb.step()
        assert len(sb.pixels) == 1
        assert sb.pixels.vx[0] == -5000.0 * 0.9  # rubber's surface bounciness, not glue's 0.0
    with wall_world(kernels, "glue") as sb:
        # Sand's own stickiness is 2000 px/s and its own bounciness 0.5; glue's surface
        # stickiness replaces the threshold, so 3000 px/s sticks.
        sb.spray(10.5, 16.5, 3000.0, 0.0, 1, "sand")
        sb.step()
        assert len(sb.pixels) == 0 and sb.terrain.material[39 + 16 * 64] == SAND


# --------------------------------------------------------------- rubber
def drop(kernels: str, floor: str, vy: float, steps: int) -> tuple[int, int | None, Sandbox]:
    """Drop a sand pixel onto a floor; returns (bounces, step it came to rest or None, sb)."""
    sb = Sandbox(32, 200, kernels=kernels, plugins=PLUGINS)
    sb.paint_rect(0, 180, 32, 20, floor)
    sb.spray(16.5, 100.5, 0.0, vy, 1, "sand")
    bounces, rest = 0, None
    for step in range(steps):
        before = float(sb.pixels.vy[0])
        sb.step()
        assert ledger_balances(sb), step
        if len(sb.pixels) == 0:
            rest = step
            break
        if before > 0 > sb.pixels.vy[0]:
            bounces += 1
    return bounces, rest, sb


@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
def test_a_slow_pixel_that_sticks_on_dirt_bounces_on_rubber_and_comes_to_rest(kernels):
    # It hits at about 710 px/s: below sand's 2000 px/s (sticks on dirt), above rubber's 50.
    bounces, rest, sb = drop(kernels, "dirt", 600.0, 200)
    with sb:
        assert bounces == 0 and rest is not None
        assert sb.terrain.material[16 + 179 * 32] == SAND
    bounces, rest, sb = drop(kernels, "rubber", 600.0, 1500)
    with sb:
        # Each bounce keeps 90 % and gains nothing: from ~710 px/s to below 50 px/s takes
        # log(50/710)/log(0.9) = 25 bounces.
        assert 22 <= bounces <= 28, bounces
        assert rest is not None, "the pixel never came to rest on rubber"
        assert sb.ledger.escaped == 0
        assert sb.terrain.material[16 + 179 * 32] == SAND  # on top of the floor, in its column


def test_the_first_rubber_bounce_follows_the_cell_rule_exactly():
    with Sandbox(32, 200, plugins=PLUGINS, contact="cell") as sb:
        sb.paint_rect(0, 180, 32, 20, "rubber")
        sb.spray(16.5, 170.5, 0.0, 1200.0, 1, "sand")
        sb.step()
        # The step ends at y1 (exact gravity) inside the floor with speed v1 = 1200 + g*dt;
        # the pixel is put back at the centre of the last empty cell (179.5, inside the
        # span it covered) with the speed it has there by energy, reflected about the
        # floor's normal (0, -1) and scaled by rubber's surface bounciness.
        dt = 1 / 60
        y1 = 170.5 + (1200.0 * dt + 0.5 * 980.0 * dt * dt)
        v1 = 1200.0 + 980.0 * dt
        contact = math.sqrt(v1 * v1 - 2.0 * 980.0 * (y1 - 179.5))
        assert sb.pixels.vy[0] == -v1 * ((contact / v1) * 0.9) and sb.pixels.vx[0] == 0.0
        assert contact < v1 and 0.5 * contact ** 2 - 980.0 * 179.5 == pytest.approx(0.5 * v1 ** 2 - 980.0 * y1)
        assert (sb.pixels.x[0], sb.pixels.y[0]) == (16.5, 179.5)


def test_the_first_rubber_bounce_follows_the_impact_rule_exactly():
    """The step's parabola crosses the floor's face y = 180 at t*; there the velocity
    g·t* + 1200 is reflected about (0, -1), scaled by rubber's 0.9, and flown for the rest."""
    with Sandbox(32, 200, plugins=PLUGINS) as sb:
        sb.paint_rect(0, 180, 32, 20, "rubber")
        sb.spray(16.5, 170.5, 0.0, 1200.0, 1, "sand")
        sb.step()
        dt, g = 1 / 60, 980.0
        t_hit = (-1200.0 + math.sqrt(1200.0 ** 2 + 2 * g * 9.5)) / g
        up = -(1200.0 + g * t_hit) * 0.9
        rest = dt - t_hit
        assert sb.pixels.vx[0] == 0.0 and sb.pixels.vy[0] == pytest.approx(up + g * rest, rel=1e-12)
        assert sb.pixels.y[0] == pytest.approx(180.0 + up * rest + 0.5 * g * rest * rest, abs=1e-9)


@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
def test_a_pixel_on_a_two_pixel_rubber_bar_comes_to_rest(kernels):
    """The bar's normal at (16, 40) is (1, 0): a pixel falling onto it is not
    'approaching' and keeps its direction, so it re-hits every step; each hit puts it
    back at its contact point with its contact speed x0.9, so it loses speed every
    step (the seed's rule gained g*dt per step and hovered at g*dt/(1-b) = 163 px/s)
    and soon sticks."""
    # settle=False: settled, the sand would topple off the 2-px bar (what is tested
    # here is that it comes to rest on it).
    with Sandbox(32, 64, kernels=kernels, plugins=PLUGINS, settle=False) as sb:
        sb.paint_rect(15, 40, 2, 1, "rubber")
        assert sb.terrain.normal(16, 40) == (1.0, 0.0)
        sb.spray(16.5, 2.5, 0.0, 0.0, 1, "sand")  # hits the bar at about 270 px/s
        for step in range(60):  # noqa: B007  (step is read after the loop)
            sb.step()
            if len(sb.pixels) == 0:
                break
        assert len(sb.pixels) == 0, f"still hovering at {sb.pixels.y[0]}, {sb.pixels.vy[0]} px/s"
        assert sb.terrain.material[16 + 39 * 32] == SAND and step > 14  # it did hover a while


@pytest.mark.parametrize("seed", [0, 1])
def test_everything_comes_to_rest_on_bumpy_rubber(seed):
    """Bumps, floating 1-2 px bars (whose normals can face away) and walls, all rubber:
    every pixel comes to rest within a bounded number of steps (none escapes: the
    highest bounce stays below the top of the walls)."""
    rng = np.random.default_rng(seed)
    with Sandbox(96, 400, seed=seed, plugins=PLUGINS) as sb:
        top = 370 + np.clip(np.cumsum(rng.integers(-2, 3, 96)), -20, 15)
        for x in range(96):
            sb.paint_rect(x, int(top[x]), 1, 400, "rubber")
        for _ in range(10):
            sb.paint_rect(int(rng.integers(4, 90)), int(rng.integers(310, 350)), int(rng.integers(1, 3)),
                          1, "rubber")
        sb.paint_rect(0, 0, 3, 400, "rubber")
        sb.paint_rect(93, 0, 3, 400, "rubber")
        for _ in range(120):
            sb.spray(float(rng.uniform(4, 92)), float(rng.uniform(290, 320)), float(rng.uniform(-600, 600)),
                     float(rng.uniform(-300, 600)), 1, "sand")
        for _step in range(2000):
            sb.step()
            if len(sb.pixels) == 0:
                break
        assert len(sb.pixels) == 0, f"{len(sb.pixels)} pixels still bouncing after 2000 steps"
        assert ledger_balances(sb) and sb.ledger.escaped == 0
        assert np.count_nonzero(sb.terrain.material == SAND) == 120


# --------------------------------------------------- vector == scalar, hypothesis
MATERIAL_NAMES = ("dirt", "sand", "rock", "metal", "rubber", "glue")


def random_overrides(seed: int, width: int, height: int, density: float):
    """Overrides as a property mask would give them, with thresholds near real speeds."""
    rng = np.random.default_rng(seed)
    rgba = np.zeros((height, width, 4), dtype=np.uint8)
    rgba[..., 0] = rng.choice(np.array([0, 1, 20, 60, 150, 254, 255], dtype=np.uint8), (height, width))
    rgba[..., 1] = rng.integers(0, 256, (height, width))
    rgba[..., 2] = rng.choice(np.array([0, 128, 200, 255], dtype=np.uint8), (height, width))
    rgba[..., 3] = np.where(rng.random((height, width)) < density, 255, 0)
    return decode_property_mask(rgba)


@st.composite
def scenarios(draw):
    width = draw(st.integers(8, 40))
    height = draw(st.integers(8, 32))
    options = dict(
        seed=draw(st.integers(0, 2**32 - 1)),
        destruction_resolution=draw(st.integers(1, 3)),
        gravity=draw(st.sampled_from([980.0, 0.0, 2500.0])),
        normal_radius=draw(st.integers(1, 4)),
        debris=draw(st.sampled_from(["ejecta", "radial"])),
        dt=draw(st.sampled_from([1 / 60, 1 / 30])),
    )
    material = st.sampled_from(MATERIAL_NAMES)
    rect = st.tuples(st.integers(-3, width), st.integers(-3, height), st.integers(1, width),
                     st.integers(1, height))
    paint = st.tuples(rect, st.sampled_from(MATERIAL_NAMES + ("air",))).map(lambda a: ("paint", a[0] + (a[1],)))
    speed = st.one_of(st.floats(-6000, 6000, allow_nan=False), st.sampled_from([0.0, 200.0, -199.99, 5000.0]))
    spray = st.tuples(st.floats(0, width, exclude_max=True), st.floats(0, height, exclude_max=True),
                      speed, speed, st.integers(1, 30), material, st.floats(0, 1.0)).map(lambda a: ("spray", a))
    blast = st.tuples(st.floats(-4, width + 4), st.floats(-4, height + 4), st.floats(0, 14),
                      st.sampled_from([DEFAULT_DEBRIS_SPEED, 0.0, 3000.0])).map(lambda a: ("explode", a))
    overrides = st.tuples(st.integers(0, 2**32 - 1), st.sampled_from([0.2, 0.7, 1.0])).map(
        lambda a: ("overrides", a))
    cells = st.tuples(st.lists(st.integers(0, width * height - 1), min_size=1, max_size=8),
                      st.sampled_from([0.0, 60.0, math.inf, float("nan")]), st.floats(0, 1),
                      st.sampled_from([1.0, 0.0])).map(lambda a: ("cells", a))
    setup = draw(st.lists(paint, min_size=1, max_size=5))
    setup += [draw(overrides)] if draw(st.booleans()) else []
    setup += [draw(spray)]
    steps = draw(st.integers(20, 40))
    events = draw(st.lists(st.tuples(st.integers(0, steps - 1),
                                     st.one_of(spray, blast, paint, overrides, cells)), max_size=6))
    return width, height, options, setup, sorted(events, key=lambda e: e[0]), steps


def apply(sb: Sandbox, action) -> object:
    kind, args = action
    if kind == "paint":
        return sb.paint_rect(*args)
    if kind == "spray":
        *rest, spread = args
        return sb.spray(*rest, spread=spread)
    if kind == "explode":
        x, y, r, speed = args
        return sb.explode(x, y, r, debris_speed=speed)
    if kind == "overrides":
        seed, density = args
        return sb.terrain.set_property_overrides(*random_overrides(seed, sb.terrain.width, sb.terrain.height,
                                                                   density))
    if kind == "cells":
        flat, stickiness, bounciness, strength = args
        return sb.terrain.override_cells(flat, stickiness=stickiness, bounciness=bounciness, strength=strength)
    raise AssertionError(kind)


@pytest.mark.slow
@given(scenarios())
@SLOW
def test_vector_and_scalar_agree_with_rubber_glue_and_overrides(scenario):
    width, height, options, setup, events, steps = scenario
    with contextlib.ExitStack() as stack:
        vec, *others = [stack.enter_context(Sandbox(width, height, kernels=k, plugins=PLUGINS, **options))
                        for k in KERNELS]
        every = (vec, *others)

        def apply_all(action):
            results = [apply(sb, action) for sb in every]
            assert all(r == results[0] for r in results), action
            assert len({sb.state_hash() for sb in every}) == 1, action

        for action in setup:
            apply_all(action)
        pending = list(events)
        for step in range(steps):
            while pending and pending[0][0] == step:
                _, action = pending.pop(0)
                apply_all(action)
            for sb in every:
                sb.step()
            assert len({sb.state_hash() for sb in every}) == 1, f"step {step}"
            assert all(ledger_balances(sb) for sb in every), f"ledger at step {step}"
        for other in others:
            for name, override in vec.terrain.property_overrides().items():
                assert override.tobytes() == getattr(other.terrain, name).tobytes(), name
            other.terrain.check_consistency()
        vec.terrain.check_consistency()
