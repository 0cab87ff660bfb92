"""Tests for the Sandbox facade: validation, ledger, determinism, scalar == vector, lifecycle.

Expectations are derived independently of the code under test: terrain counts come
from numpy over the material grid, trajectories from the documented integration rule,
nearest cells from brute force over the whole world.
"""

from __future__ import annotations

import contextlib

import gc
import math
import re

import esper
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, target
from hypothesis import strategies as st
from strategies import KERNEL_PARAMS, KERNEL_PARAMS_SCALAR_SLOW, KERNELS

from pixel_terrain.engine import METAL, MaterialTable, PixelStore, Sandbox, Terrain
from pixel_terrain.engine.kernels.carve import DEFAULT_DEBRIS_SPEED
from helpers import assert_ledger_balances, assert_pixels_sane, solid_cells

SOLIDS = ("dirt", "sand", "rock", "metal")
NAN, INF = float("nan"), float("inf")

SLOW = settings(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


# ------------------------------------------------------------------ helpers
def clipped_air(sb: Sandbox, x: int, y: int, w: int, h: int) -> tuple[int, int]:
    """(air cells, solid cells) of a rect clipped to the world, by slicing the grid."""
    grid = np.asarray(sb.terrain.material_grid())
    x0, y0 = max(x, 0), max(y, 0)
    x1, y1 = min(x + w, sb.terrain.width), min(y + h, sb.terrain.height)
    if x0 >= x1 or y0 >= y1:
        return 0, 0
    block = grid[y0:y1, x0:x1]
    return int((block == 0).sum()), int((block != 0).sum())


def state_diff(a: Sandbox, b: Sandbox) -> str:
    """Human-readable reason two sandboxes' hashes differ (for failure messages)."""
    out = []
    if not np.array_equal(a.terrain.material, b.terrain.material):
        out.append(f"terrain material differs at {np.flatnonzero(a.terrain.material != b.terrain.material)[:10]}")
    if not np.array_equal(a.terrain.colour, b.terrain.colour):
        out.append("terrain colour differs")
    sa, sb_ = a.pixels.snapshot(), b.pixels.snapshot()
    if len(a.pixels) != len(b.pixels):
        out.append(f"pixel count {len(a.pixels)} != {len(b.pixels)}")
    else:
        for name in sa:
            if not np.array_equal(sa[name], sb_[name]):
                rows = np.flatnonzero(sa[name] != sb_[name])[:5]
                out.append(f"pixels.{name} differs at rows {rows}: {sa[name][rows]} vs {sb_[name][rows]}")
    for field in ("created", "destroyed", "escaped"):
        if getattr(a.ledger, field) != getattr(b.ledger, field):
            out.append(f"ledger.{field} {getattr(a.ledger, field)} != {getattr(b.ledger, field)}")
    if a.rng.bit_generator.state != b.rng.bit_generator.state:
        out.append("rng state differs")
    if a.clock.leftover != b.clock.leftover or a.clock.steps != b.clock.steps:
        out.append("clock differs")
    return "; ".join(out) or "hash differs but no visible field does"


# --------------------------------------------------------------- constructor
@pytest.mark.parametrize("kwargs, argument", [
    ({"width": 0}, "width"), ({"width": -3}, "width"), ({"width": True}, "width"), ({"width": 8.0}, "width"),
    ({"height": 0}, "height"), ({"height": -1}, "height"), ({"height": False}, "height"),
    ({"height": 2.5}, "height"),
    ({"dt": 0}, "dt"), ({"dt": -0.01}, "dt"), ({"dt": NAN}, "dt"), ({"dt": INF}, "dt"), ({"dt": 1.5}, "dt"),
    ({"dt": True}, "dt"),
    ({"destruction_resolution": 0}, "destruction_resolution"),
    ({"destruction_resolution": 9}, "destruction_resolution"),
    ({"destruction_resolution": 2.0}, "destruction_resolution"),
    ({"gravity": NAN}, "gravity"), ({"gravity": INF}, "gravity"), ({"gravity": "980"}, "gravity"),
    ({"seed": -1}, "seed"), ({"seed": 1.0}, "seed"),
    ({"kernels": "gpu"}, "kernels"),
    ({"debris": "confetti"}, "debris"),
    ({"max_steps_per_advance": 0}, "max_steps_per_advance"),
    ({"normal_radius": 0}, "normal.radius"),
])
def test_constructor_rejects_bad_arguments_naming_them(kwargs, argument):
    args = {"width": 16, "height": 16}
    args.update(kwargs)
    width, height = args.pop("width"), args.pop("height")
    worlds = list(esper.list_worlds())
    with pytest.raises(ValueError, match=rf"\b{argument}\b"):
        Sandbox(width, height, **args)
    assert esper.list_worlds() == worlds  # nothing was half-built


def test_constructor_accepts_boundary_values():
    with Sandbox(1, 1, dt=1.0, destruction_resolution=8, seed=0, gravity=-5.0, kernels="scalar") as sb:
        assert (sb.terrain.width, sb.terrain.height, sb.dt) == (1, 1, 1.0)
    with Sandbox(np.int64(3), np.int32(2), destruction_resolution=1) as sb:
        assert sb.terrain.shape == (2, 3)


def test_default_schedule_is_the_physics_pipeline():
    with Sandbox(8, 8) as sb:
        assert sb.systems == ("integrate", "raycast_collide", "stick_or_bounce", "detonate", "settle")


# ----------------------------------------------------------------- painting
def test_paint_rect_counts_created_and_destroyed():
    with Sandbox(20, 10) as sb:
        assert sb.paint_rect(2, 3, 5, 4, "dirt") == 20
        assert sb.ledger.created == 20 and solid_cells(sb) == 20
        # Overlap: only the air cells count.  3 columns x 4 rows overlap the first rect.
        assert sb.paint_rect(4, 3, 6, 4, "rock") == 24 - 12
        assert sb.ledger.created == 32 and solid_cells(sb) == 32
        # Solid over solid changes material but creates nothing.
        assert sb.paint_rect(2, 3, 8, 4, "sand") == 0
        assert (np.asarray(sb.terrain.material_grid())[3:7, 2:10] == 2).all()
        # Clipped to the world: only 3x2 cells are inside.
        assert sb.paint_rect(-5, -5, 8, 7, "metal") == 6
        # Fully outside: nothing.
        assert sb.paint_rect(20, 0, 5, 5, "dirt") == 0
        assert sb.paint_rect(-10, 0, 10, 5, "dirt") == 0
        assert sb.ledger.created == 38
        # Erasing counts destroyed: the 3x4 right part of the sand block plus nothing else.
        assert sb.paint_rect(7, 0, 100, 100, "air") == 12
        assert sb.ledger.destroyed == 12
        assert sb.paint_rect(7, 0, 100, 100, "air") == 0
        assert sb.ledger.destroyed == 12
        assert_ledger_balances(sb)


@given(rects=st.lists(st.tuples(st.integers(-12, 30), st.integers(-12, 22), st.integers(1, 25),
                                st.integers(1, 25), st.sampled_from(SOLIDS + ("air", 0, 1, 3))),
                      min_size=1, max_size=12))
@settings(deadline=None)
def test_paint_rect_returns_the_cells_that_changed_state(rects):
    with Sandbox(24, 16) as sb:
        for x, y, w, h, material in rects:
            air, solid = clipped_air(sb, x, y, w, h)
            created, destroyed = sb.ledger.created, sb.ledger.destroyed
            erasing = material in ("air", 0)
            expected = solid if erasing else air
            assert sb.paint_rect(x, y, w, h, material) == expected
            assert sb.ledger.created - created == (0 if erasing else expected)
            assert sb.ledger.destroyed - destroyed == (expected if erasing else 0)
            air_after, _ = clipped_air(sb, x, y, w, h)
            total = air + solid
            assert air_after == (total if erasing else 0)
            assert_ledger_balances(sb)
            sb.terrain.check_consistency()


# ----------------------------------------------------------------- bad input
def busy_sandbox(**kwargs) -> Sandbox:
    """A sandbox with terrain, pixels in flight, a queued blast and a clock leftover."""
    sb = Sandbox(48, 32, seed=5, **kwargs)
    sb.paint_rect(0, 20, 48, 12, "dirt")
    sb.paint_rect(10, 14, 6, 6, "rock")
    sb.spray(30.5, 5.5, 200.0, -300.0, 12, "sand", spread=0.4)
    sb.explode(24, 20, 4)
    sb.step(2)
    sb.advance(sb.dt * 0.4)
    sb.queue_explosion(5, 22, 3)
    assert len(sb.pixels) > 0 and sb.clock.leftover > 0
    return sb


W_BUSY, H_BUSY = 48, 32

BAD_CALLS = [
    # explode
    (lambda sb: sb.explode(NAN, 10, 3), "x"),
    (lambda sb: sb.explode(INF, 10, 3), "x"),
    (lambda sb: sb.explode(10, -INF, 3), "y"),
    (lambda sb: sb.explode(10, NAN, 3), "y"),
    (lambda sb: sb.explode(10, 10, -1), "radius"),
    (lambda sb: sb.explode(10, 10, NAN), "radius"),
    (lambda sb: sb.explode(10, 10, INF), "radius"),
    (lambda sb: sb.explode(10, 10, "3"), "radius"),
    (lambda sb: sb.explode(10, 10, 3, debris_speed=-1), "debris_speed"),
    (lambda sb: sb.explode(10, 10, 3, debris_speed=NAN), "debris_speed"),
    # queue_explosion
    (lambda sb: sb.queue_explosion(NAN, 10, 3), "x"),
    (lambda sb: sb.queue_explosion(10, INF, 3), "y"),
    (lambda sb: sb.queue_explosion(10, 10, -2), "radius"),
    (lambda sb: sb.queue_explosion(10, 10, 2, debris_speed=-5), "debris_speed"),
    # spray
    (lambda sb: sb.spray(NAN, 5, 0, 0, 1, "dirt"), "x"),
    (lambda sb: sb.spray(INF, 5, 0, 0, 1, "dirt"), "x"),
    (lambda sb: sb.spray(-0.5, 5, 0, 0, 1, "dirt"), "x"),
    (lambda sb: sb.spray(W_BUSY, 5, 0, 0, 1, "dirt"), "x"),
    (lambda sb: sb.spray(5, -1e-9, 0, 0, 1, "dirt"), "y"),
    (lambda sb: sb.spray(5, H_BUSY, 0, 0, 1, "dirt"), "y"),
    (lambda sb: sb.spray(5, NAN, 0, 0, 1, "dirt"), "y"),
    (lambda sb: sb.spray(5, 5, NAN, 0, 1, "dirt"), "vx"),
    (lambda sb: sb.spray(5, 5, -INF, 0, 1, "dirt"), "vx"),
    (lambda sb: sb.spray(5, 5, 0, INF, 1, "dirt"), "vy"),
    (lambda sb: sb.spray(5, 5, 0, NAN, 1, "dirt"), "vy"),
    (lambda sb: sb.spray(5, 5, 0, 0, -1, "dirt"), "count"),
    (lambda sb: sb.spray(5, 5, 0, 0, 2.0, "dirt"), "count"),
    (lambda sb: sb.spray(5, 5, 0, 0, True, "dirt"), "count"),
    (lambda sb: sb.spray(5, 5, 0, 0, 1, "unobtainium"), "material"),
    (lambda sb: sb.spray(5, 5, 0, 0, 1, 99), "material"),
    (lambda sb: sb.spray(5, 5, 0, 0, 1, "air"), "material"),
    (lambda sb: sb.spray(5, 5, 0, 0, 1, 0), "material"),
    (lambda sb: sb.spray(5, 5, 0, 0, 1, None), "material"),
    (lambda sb: sb.spray(5, 5, 10, 0, 1, "dirt", spread=-0.1), "spread"),
    (lambda sb: sb.spray(5, 5, 10, 0, 1, "dirt", spread=NAN), "spread"),
    (lambda sb: sb.spray(5, 5, 10, 0, 1, "dirt", spread=INF), "spread"),
    # paint_rect
    (lambda sb: sb.paint_rect(0, 0, 4, 4, "unobtainium"), "material"),
    (lambda sb: sb.paint_rect(0, 0, 4, 4, 77), "material"),
    (lambda sb: sb.paint_rect(0, 0, 4, 4, True), "material"),
    (lambda sb: sb.paint_rect(0, 0, 0, 4, "dirt"), "w"),
    (lambda sb: sb.paint_rect(0, 0, 4, -1, "dirt"), "h"),
    (lambda sb: sb.paint_rect(0.5, 0, 4, 4, "dirt"), "x"),
    (lambda sb: sb.paint_rect(0, NAN, 4, 4, "dirt"), "y"),
    # step / advance
    (lambda sb: sb.step(-1), "n"),
    (lambda sb: sb.step(1.0), "n"),
    (lambda sb: sb.step(True), "n"),
    (lambda sb: sb.advance(NAN), "seconds"),
    (lambda sb: sb.advance(-1), "seconds"),
    (lambda sb: sb.advance(-1e-9), "seconds"),
    (lambda sb: sb.advance(INF), "seconds"),
    (lambda sb: sb.advance("0.1"), "seconds"),
]


@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
def test_bad_inputs_raise_naming_the_argument_and_change_nothing(kernels):
    with busy_sandbox(kernels=kernels) as sb:
        for call, argument in BAD_CALLS:
            before_hash = sb.state_hash()
            before_census = sb.census()
            before_pixels = sb.pixels.snapshot()
            before_explosions = list(sb.resource("explosions"))
            dropped = sb.clock.dropped_seconds
            with pytest.raises(ValueError) as info:
                call(sb)
            assert re.search(rf"\b{argument}\b", str(info.value)), (argument, str(info.value))
            assert sb.state_hash() == before_hash, f"{argument}: state changed"
            assert sb.census() == before_census
            assert sb.resource("explosions") == before_explosions
            assert sb.clock.dropped_seconds == dropped
            after_pixels = sb.pixels.snapshot()
            assert all(np.array_equal(before_pixels[k], after_pixels[k]) for k in before_pixels)
        # ...and the sandbox still works.
        sb.step(3)
        assert_ledger_balances(sb)


def test_state_hash_notices_small_changes():
    with busy_sandbox() as sb:
        h = sb.state_hash()
        assert sb.state_hash() == h  # pure
        sb.paint_rect(0, 0, 1, 1, "dirt")
        h2 = sb.state_hash()
        assert h2 != h
        sb.queue_explosion(1, 1, 1)
        h3 = sb.state_hash()
        assert h3 != h2
        # Leftover time decides when the next step runs: it is state too.
        assert sb.advance(sb.dt * 0.25) == 0
        assert sb.state_hash() != h3


# ------------------------------------------------------------------- ledger
def run_checked(sb: Sandbox, calls) -> None:
    assert_ledger_balances(sb)
    for call in calls:
        call(sb)
        assert_ledger_balances(sb)
        assert_pixels_sane(sb)
        sb.terrain.check_consistency()


def _steps(n):
    return [lambda sb: sb.step() for _ in range(n)]


SCENARIOS = {
    "rain_on_floor": [lambda sb: sb.paint_rect(0, 40, 64, 8, "dirt"),
                      lambda sb: sb.spray(32, 5, 0, 0, 40, "sand", spread=0.0),
                      lambda sb: sb.spray(10, 10, 400, -200, 25, "dirt", spread=0.5),
                      *_steps(80)],
    "bounce_and_escape": [lambda sb: sb.paint_rect(20, 30, 24, 4, "metal"),
                          lambda sb: sb.spray(32, 2, 0, 2500, 20, "metal", spread=0.3),
                          lambda sb: sb.spray(5, 20, -3000, 0, 10, "dirt"),
                          lambda sb: sb.spray(60, 20, 3000, -100, 10, "rock", spread=1.0),
                          *_steps(60)],
    "explosions": [lambda sb: sb.paint_rect(0, 20, 64, 28, "dirt"),
                   lambda sb: sb.paint_rect(10, 30, 20, 10, "rock"),
                   lambda sb: sb.explode(20, 30, 12),
                   *_steps(10),
                   lambda sb: sb.queue_explosion(45, 25, 8, debris_speed=1500),
                   lambda sb: sb.explode(-5, 47, 20),
                   *_steps(20),
                   lambda sb: sb.explode(32, 47, 30, debris_speed=0),
                   *_steps(60)],
    "erase_and_bury": [lambda sb: sb.paint_rect(0, 30, 64, 18, "sand"),
                       lambda sb: sb.explode(32, 30, 10),
                       lambda sb: sb.step(2),
                       lambda sb: sb.paint_rect(0, 0, 64, 35, "dirt"),  # buries the debris
                       lambda sb: sb.paint_rect(16, 0, 32, 48, "air"),
                       lambda sb: sb.spray(20, 20, 0, 0, 30, "dirt"),
                       *_steps(30)],
    "crush_when_full": [lambda sb: sb.spray(10, 10, 50, 50, 30, "sand", spread=1.0),
                        lambda sb: sb.paint_rect(0, 0, 64, 48, "rock"),  # no free cell anywhere
                        lambda sb: sb.spray(5, 5, 0, 0, 7, "dirt"),
                        lambda sb: sb.explode(32, 24, 6),
                        *_steps(5),
                        lambda sb: sb.paint_rect(0, 0, 64, 48, "metal"),
                        *_steps(20)],
    "advance_and_queue": [lambda sb: sb.paint_rect(0, 36, 64, 12, "dirt"),
                          lambda sb: sb.queue_explosion(32, 36, 9),
                          lambda sb: sb.advance(0.05),
                          lambda sb: sb.advance(1.0),
                          *[lambda sb: sb.advance(0.013) for _ in range(40)]],
}


@pytest.mark.parametrize("kernels", KERNEL_PARAMS_SCALAR_SLOW)
@pytest.mark.parametrize("resolution", [1, 2, 3])
@pytest.mark.parametrize("scenario", sorted(SCENARIOS))
def test_ledger_balances_after_every_call(scenario, resolution, kernels):
    with Sandbox(64, 48, seed=11, destruction_resolution=resolution, kernels=kernels) as sb:
        run_checked(sb, SCENARIOS[scenario])
        if scenario == "crush_when_full":
            assert sb.ledger.destroyed == 0  # pushed into the sky or waiting, never crushed
        if scenario == "bounce_and_escape":
            assert sb.ledger.escaped > 0


def test_spraying_into_a_full_world_goes_to_the_sky():
    """The sky is air: pixels sprayed into a full 8×8 world go just above it."""
    with Sandbox(8, 8) as sb:
        sb.paint_rect(0, 0, 8, 8, "dirt")
        assert sb.spray(3, 3, 0, 0, 5, "sand") == 5
        assert len(sb.pixels) == 5 and (np.asarray(sb.pixels.y) == -0.5).all()
        assert (sb.ledger.created, sb.ledger.destroyed) == (64 + 5, 0)
        assert_ledger_balances(sb)


def test_spraying_deep_inside_solid_waits():
    """Nothing free within the search (40 below the sky in a full world): the pixels wait
    at rest, their mass in flight, nothing destroyed."""
    with Sandbox(64, 64) as sb:
        sb.paint_rect(0, 0, 64, 64, "dirt")
        assert sb.spray(30, 40, 100, 0, 3, "sand") == 3
        assert (np.asarray(sb.pixels.x) == 30.0).all() and (np.asarray(sb.pixels.vx) == 0).all()
        sb.step(2)
        assert len(sb.pixels) == 3 and sb.ledger.destroyed == 0
        assert_ledger_balances(sb)


# --------------------------------------------------------------- pixel views
def test_pixel_views_are_read_only_and_sized():
    with Sandbox(32, 32, gravity=0.0) as sb:
        for n in (0, 3, 10):
            if n:
                sb.spray(5, 5, 1, 1, n - len(sb.pixels), "dirt")
            assert len(sb.pixels) == n
            for name in PixelStore.columns:
                view = getattr(sb.pixels, name)
                assert len(view) == len(sb.pixels), name
                assert not view.flags.writeable, name
                if n:
                    with pytest.raises(ValueError):
                        view[0] = 1
        # A view taken earlier cannot be used to corrupt the store either.
        x = sb.pixels.x
        with pytest.raises(ValueError):
            x += 1.0


# --------------------------------------------------------------- determinism
def scripted_hashes(seed: int, kernels: str = "vector") -> list[str]:
    hashes = []
    with Sandbox(64, 48, seed=seed, kernels=kernels) as sb:
        calls = [lambda: sb.paint_rect(0, 30, 64, 18, "dirt"),
                 lambda: sb.spray(20, 10, 300, -200, 30, "sand", spread=0.8),
                 lambda: sb.explode(40, 32, 9),
                 lambda: sb.queue_explosion(10, 31, 5),
                 *[lambda: sb.step() for _ in range(25)],
                 lambda: sb.advance(0.1)]
        for call in calls:
            call()
            hashes.append(sb.state_hash())
    return hashes


def test_state_hash_is_deterministic():
    first = scripted_hashes(42)
    assert scripted_hashes(42) == first
    assert len(set(first)) > len(first) // 2  # the hash follows the state, it is not constant


def test_different_seeds_diverge_with_spread():
    a = scripted_hashes(1)
    b = scripted_hashes(2)
    assert all(x != y for x, y in zip(a, b))
    with Sandbox(32, 32, seed=1, gravity=0.0) as s1, Sandbox(32, 32, seed=2, gravity=0.0) as s2:
        for sb in (s1, s2):
            sb.spray(16, 16, 100, 0, 20, "dirt", spread=0.5)
        assert not np.array_equal(s1.pixels.vx, s2.pixels.vx)
        # The jitter stays in the documented disc of radius spread * speed.
        for sb in (s1, s2):
            jitter = np.hypot(sb.pixels.vx - 100, sb.pixels.vy)
            assert (jitter <= 0.5 * 100 + 1e-9).all() and jitter.max() > 0


def test_spray_without_spread_is_exact():
    with Sandbox(32, 32, seed=9) as sb:
        sb.spray(4.25, 7.75, 123.5, -45.25, 6, "rock")
        assert (sb.pixels.vx == 123.5).all() and (sb.pixels.vy == -45.25).all()
        assert (sb.pixels.x == 4.25).all() and (sb.pixels.y == 7.75).all()
        assert (sb.pixels.material == 3).all() and (sb.pixels.mass == 1).all()


# ---------------------------------------------------------- scalar == vector
def _apply(sb: Sandbox, action):
    kind, args = action
    if kind == "paint":
        return sb.paint_rect(*args)
    if kind == "spray":
        *rest, spread = args
        return sb.spray(*rest, spread=spread)
    if kind == "explode":
        x, y, r, speed = args
        return sb.explode(x, y, r, debris_speed=speed)
    if kind == "queue":
        x, y, r, speed = args
        return sb.queue_explosion(x, y, r, debris_speed=speed)
    if kind == "advance":
        return sb.advance(args)
    if kind == "explode_at_solid":
        # Blast centred on the k-th solid cell (or its destruction block): the debris
        # group there has its centroid exactly at the centre.
        k, r, speed, block = args
        solid = np.flatnonzero(sb.terrain.material)
        if len(solid) == 0:
            return None
        cell = int(solid[k % len(solid)])
        cx, cy = cell % sb.terrain.width, cell // sb.terrain.width
        n = sb.destruction_resolution if block else 1
        return sb.explode((cx // n) * n + n / 2, (cy // n) * n + n / 2, r, debris_speed=speed)
    raise AssertionError(kind)


@st.composite
def twin_scenarios(draw):
    width = draw(st.integers(8, 64))
    height = draw(st.integers(8, 48))
    options = dict(
        seed=draw(st.integers(0, 2**32 - 1)),
        destruction_resolution=draw(st.integers(1, 3)),
        gravity=draw(st.sampled_from([980.0, 0.0, 2500.0, -400.0])),
        normal_radius=draw(st.integers(1, 5)),
        debris=draw(st.sampled_from(["ejecta", "radial"])),
        dt=draw(st.sampled_from([1 / 60, 1 / 30, 1 / 240])),
    )
    material = st.sampled_from(SOLIDS)
    rect = st.tuples(st.integers(-5, width), st.integers(-5, height), st.integers(1, width),
                     st.integers(1, height))
    setup = [("paint", r + (m,)) for r, m in draw(st.lists(st.tuples(rect, material), min_size=1, max_size=6))]
    speed = st.floats(-3000, 3000, allow_nan=False)
    spray = st.tuples(st.floats(0, width, exclude_max=True), st.floats(0, height, exclude_max=True),
                      speed, speed, st.integers(1, 40), material, st.floats(0, 1.5))
    # Centres on cell centres (integer + 0.5) and cell corners (integers) too: a debris
    # group whose centroid is the blast centre takes the random-direction branch.
    centre = st.one_of(
        st.tuples(st.floats(-8, width + 8), st.floats(-8, height + 8)),
        st.tuples(st.integers(0, width - 1), st.integers(0, height - 1)).map(lambda c: (c[0] + 0.5, c[1] + 0.5)),
        st.tuples(st.integers(0, width), st.integers(0, height)).map(lambda c: (float(c[0]), float(c[1]))))
    blast = st.tuples(centre, st.one_of(st.floats(0, 24), st.integers(0, 24)),
                      st.sampled_from([DEFAULT_DEBRIS_SPEED, 0.0, 200.0, 2500.0])
                      ).map(lambda b: (b[0][0], b[0][1], b[1], b[2]))
    at_solid = st.tuples(st.integers(0, 10**6), st.one_of(st.floats(0.5, 12), st.integers(1, 12)),
                         st.sampled_from([DEFAULT_DEBRIS_SPEED, 2500.0]), st.booleans()
                         ).map(lambda a: ("explode_at_solid", a))
    action = st.one_of(spray.map(lambda a: ("spray", a)), blast.map(lambda a: ("explode", a)),
                       blast.map(lambda a: ("queue", a)),
                       st.tuples(rect, st.sampled_from(SOLIDS + ("air",))).map(lambda a: ("paint", a[0] + (a[1],))),
                       st.floats(0, 0.1).map(lambda s: ("advance", s)),
                       at_solid)
    steps = draw(st.integers(30, 60))
    events = draw(st.lists(st.tuples(st.integers(0, steps - 1), action), min_size=1, max_size=10))
    # Always start with at least one spray so something moves.
    first = draw(spray)
    setup += [("spray", first)] + draw(st.lists(at_solid, max_size=2))
    return width, height, options, setup, sorted(events, key=lambda e: e[0]), steps


@pytest.mark.slow
@given(twin_scenarios())
@SLOW
def test_scalar_vector_and_compiled_kernels_agree_bit_for_bit(scenario):
    """Random scenes: every kernel path (scalar, vector, and compiled when numba is
    installed) gives the same state hash after every call and every step."""
    width, height, options, setup, events, steps = scenario
    with contextlib.ExitStack() as stack:
        vec, *others = [stack.enter_context(Sandbox(width, height, kernels=k, **options)) for k in KERNELS]

        def same(where):
            for other in others:
                assert vec.state_hash() == other.state_hash(), \
                    f"{where}: vector vs {other.kernels.name}: {state_diff(vec, other)}"

        def apply_all(action):
            results = [_apply(sb, action) for sb in (vec, *others)]
            assert all(r == results[0] for r in results), action
            same(action)

        same("start")
        for action in setup:
            apply_all(action)
        peak = 0
        pending = list(events)
        for step in range(steps):
            while pending and pending[0][0] == step:
                _, action = pending.pop(0)
                apply_all(action)
            for sb in (vec, *others):
                sb.step()
            same(f"step {step}")
            peak = max(peak, len(vec.pixels))
        assert_ledger_balances(vec)
        assert_pixels_sane(vec)
        target(float(peak), label="peak moving pixels")


@pytest.mark.slow
def test_scalar_and_vector_agree_on_a_busy_generated_world():
    """A fixed, busy scenario: caves, many blasts, pile-ups, bounces, escapes (every path)."""
    with contextlib.ExitStack() as stack:
        vec, *others = [stack.enter_context(Sandbox.generated(96, 64, seed=3, kernels=k)) for k in KERNELS]
        static0 = solid_cells(vec)
        for sb in (vec, *others):
            sb.explode(48, 30, 14)
            sb.explode(20, 40, 9, debris_speed=2000)
            sb.spray(80, 5, -1500, 300, 60, "sand", spread=0.6)
            sb.spray(10, 3, 2900, 2900, 40, "metal", spread=0.2)
        for other in others:
            assert vec.state_hash() == other.state_hash(), state_diff(vec, other)
        max_pixels = 0
        for step in range(120):
            if step % 30 == 10:
                for sb in (vec, *others):
                    sb.queue_explosion(15 + step // 2, 45, 8)
                    sb.paint_rect(40, 0, 8, 20, "dirt")
            for sb in (vec, *others):
                sb.step()
            for other in others:
                assert vec.state_hash() == other.state_hash(), \
                    f"step {step} ({other.kernels.name}): {state_diff(vec, other)}"
            max_pixels = max(max_pixels, len(vec.pixels))
        assert max_pixels > 50 and vec.ledger.escaped > 0 and solid_cells(vec) != static0


# -------------------------------------------------------------------- clock
@pytest.mark.parametrize("dt", [1 / 60, 0.1, 1 / 7])
def test_advance_carries_leftover(dt):
    with Sandbox(8, 8, dt=dt) as sb:
        counts = [sb.advance(dt / 2) for _ in range(10)]
        assert sum(counts) == 5 and sb.clock.steps == 5
        assert counts == [0, 1] * 5
        assert sb.advance(dt * 1.5) == 1
        assert sb.advance(dt * 0.5) == 1
        assert sb.advance(0) == 0
        assert sb.clock.steps == 7
        assert sb.clock.dropped_seconds == 0


def test_advance_returns_the_steps_it_ran():
    with Sandbox(16, 16, dt=0.25, max_steps_per_advance=100) as sb:
        sb.spray(8, 2, 0, 0, 1, "dirt")
        assert sb.advance(1.0) == 4
        assert sb.clock.steps == 4
        # The pixel fell for 4 steps of semi-implicit Euler at g = 980 (it escaped).
        assert len(sb.pixels) == 0 and sb.ledger.escaped == 1


@pytest.mark.parametrize("seconds", [10.0, 1e6])
def test_advance_caps_steps_per_call_and_records_dropped_time(seconds):
    with Sandbox(8, 8, max_steps_per_advance=5) as sb:
        assert sb.advance(seconds) == 5
        assert sb.clock.steps == 5
        assert 0 <= sb.clock.leftover < sb.dt
        assert sb.clock.dropped_seconds > 0
        # The next small call does not pay the old debt.
        assert sb.advance(0) <= 1
        assert sb.clock.steps <= 6


def test_advance_accounts_for_every_second():
    """Time fed == time stepped + leftover + time dropped, also when the cap bites.

    Regression: FixedClock.plan used to count capped time twice in dropped_seconds.
    """
    with Sandbox(8, 8, max_steps_per_advance=8) as sb:
        fed = 0.0
        for seconds in (10.0, 0.004, 0.5, 0.0, 3.25):
            sb.advance(seconds)
            fed += seconds
            accounted = sb.clock.steps * sb.dt + sb.clock.leftover + sb.clock.dropped_seconds
            assert accounted == pytest.approx(fed, rel=1e-9, abs=1e-9)


@given(dt=st.sampled_from([1 / 60, 0.1, 1 / 7, 0.25]), cap=st.integers(1, 10),
       amounts=st.lists(st.one_of(st.floats(0, 0.3), st.floats(0, 5)), max_size=40))
@settings(deadline=None)
def test_advance_conserves_time(dt, cap, amounts):
    with Sandbox(4, 4, dt=dt, max_steps_per_advance=cap) as sb:
        fed = 0.0
        for seconds in amounts:
            steps, dropped = sb.clock.steps, sb.clock.dropped_seconds
            ran = sb.advance(seconds)
            fed += seconds
            assert ran == sb.clock.steps - steps and 0 <= ran <= cap
            assert 0 <= sb.clock.leftover < dt * (1 + 1e-9)
            if ran < cap:
                assert sb.clock.dropped_seconds == dropped  # only a capped call drops time
            else:
                assert sb.clock.dropped_seconds >= dropped
            accounted = sb.clock.steps * dt + sb.clock.leftover + sb.clock.dropped_seconds
            assert accounted == pytest.approx(fed, rel=1e-9, abs=1e-6)
        if sb.clock.dropped_seconds == 0:
            # Nothing dropped: exactly the whole steps the fed time buys ran.
            assert fed / dt - 1 - 1e-6 < sb.clock.steps <= fed / dt + 1e-6


# ------------------------------------------------------------------ sticking
@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
def test_two_pixels_sticking_into_one_cell_both_become_static(kernels):
    with Sandbox(16, 16, kernels=kernels) as sb:
        sb.paint_rect(0, 12, 16, 4, "dirt")
        static = sb.census().static
        sb.spray(8.5, 5.5, 0, 0, 2, "sand")  # identical pixels: same ray, same target cell
        for _ in range(60):
            sb.step()
            assert_ledger_balances(sb)
        assert len(sb.pixels) == 0
        assert sb.census().static == static + 2
        grid = np.asarray(sb.terrain.material_grid())
        new = np.argwhere(grid[:12] != 0)
        assert len(new) == 2 and (new[:, 0] == 11).all()  # both on top of the floor
        assert grid[11, 8] == 2 and (abs(new[:, 1] - 8) <= 1).all()


@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
@pytest.mark.parametrize("resolution", [2, 3])
def test_heavy_debris_pixel_deposits_its_whole_mass(resolution, kernels):
    m = resolution * resolution
    with Sandbox(24, 24, destruction_resolution=resolution, kernels=kernels) as sb:
        sb.paint_rect(0, 18, 24, 6, "metal")  # floor that explosions cannot touch
        # One destruction block, aligned to the grid, of dirt.
        b0 = 2 * resolution
        sb.paint_rect(b0, b0, resolution, resolution, "dirt")
        static = sb.census().static
        centre = b0 + resolution / 2
        assert sb.explode(centre, centre, resolution, debris_speed=0.0) == 1
        assert len(sb.pixels) == 1 and int(sb.pixels.mass[0]) == m
        assert sb.census().static == static - m and sb.census().dynamic == m
        for _ in range(120):
            sb.step()
            assert_ledger_balances(sb)
            if not len(sb.pixels):
                break
        assert len(sb.pixels) == 0
        assert sb.census().static == static
        grid = np.asarray(sb.terrain.material_grid())
        assert int((grid == 1).sum()) == m  # m dirt pixels, now resting on the floor
        assert (np.argwhere(grid == 1)[:, 0] >= 18 - 3).all()


def _nearest_air_distance2(sb: Sandbox, cx: int, cy: int) -> int:
    grid = np.asarray(sb.terrain.material_grid())
    ys, xs = np.nonzero(grid == 0)
    return int(((xs - cx) ** 2 + (ys - cy) ** 2).min())


@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
def test_pixel_sprayed_inside_solid_moves_to_nearest_free_cell(kernels):
    with Sandbox(32, 32, gravity=0.0, kernels=kernels) as sb:
        sb.paint_rect(6, 6, 12, 9, "rock")
        sb.spray(9.5, 10.5, 30.0, -7.0, 3, "dirt")
        assert len(sb.pixels) == 3
        cx = np.floor(sb.pixels.x).astype(int)
        cy = np.floor(sb.pixels.y).astype(int)
        assert not sb.terrain.are_solid(cx, cy).any()
        for x, y in zip(cx, cy):
            assert (x - 9) ** 2 + (y - 10) ** 2 == _nearest_air_distance2(sb, 9, 10)
        assert (sb.pixels.vx == 30.0).all() and (sb.pixels.vy == -7.0).all()  # velocity kept
        assert_ledger_balances(sb)


@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
def test_painting_over_a_moving_pixel_pushes_it_out(kernels):
    with Sandbox(32, 32, gravity=0.0, kernels=kernels) as sb:
        sb.spray(12.5, 14.5, 0.0, 0.0, 1, "sand")
        sb.paint_rect(5, 5, 20, 14, "dirt")
        (x,), (y,) = sb.pixels.x, sb.pixels.y
        assert not sb.terrain.is_solid(math.floor(x), math.floor(y))
        assert (math.floor(x) - 12) ** 2 + (math.floor(y) - 14) ** 2 == _nearest_air_distance2(sb, 12, 14)
        sb.step(5)
        assert_pixels_sane(sb)
        assert_ledger_balances(sb)


@pytest.mark.slow
@given(seed=st.integers(0, 1000), kernels=st.sampled_from(KERNELS),
       sprays=st.lists(st.tuples(st.floats(0, 40, exclude_max=True), st.floats(0, 30, exclude_max=True),
                                 st.floats(-3000, 3000), st.floats(-3000, 3000), st.integers(1, 30)),
                       min_size=1, max_size=4),
       paints=st.lists(st.tuples(st.integers(-5, 40), st.integers(-5, 30), st.integers(1, 45),
                                 st.integers(1, 35), st.sampled_from(SOLIDS), st.integers(0, 4)),
                       min_size=1, max_size=6))
@settings(deadline=None)
def test_painting_over_moving_pixels_never_leaves_one_inside_solid(seed, kernels, sprays, paints):
    with Sandbox(40, 30, seed=seed, kernels=kernels) as sb:
        sb.paint_rect(0, 24, 40, 6, "dirt")
        for x, y, vx, vy, n in sprays:
            sb.spray(x, y, vx, vy, n, "sand", spread=0.3)
        for x, y, w, h, material, steps in paints:
            sb.step(steps)
            sb.paint_rect(x, y, w, h, material)
            assert_pixels_sane(sb)
            assert_ledger_balances(sb)


@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
@pytest.mark.parametrize("where", ["left", "right", "bottom"])
def test_pixels_leaving_the_world_are_counted_as_escaped(where, kernels):
    W, H = 40, 30
    start = {"left": (1.5, 10.5, -3000.0, 0.0), "right": (W - 1.5, 10.5, 3000.0, 0.0),
             "bottom": (20.5, H - 1.5, 0.0, 3000.0)}[where]
    with Sandbox(W, H, gravity=0.0, kernels=kernels) as sb:
        sb.spray(*start, 7, "dirt", spread=0.1)
        sb.step()
        assert len(sb.pixels) == 0
        assert sb.ledger.escaped == 7
        assert_ledger_balances(sb)


@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
def test_debris_escaping_counts_its_mass(kernels):
    with Sandbox(32, 32, destruction_resolution=2, debris="radial", gravity=0.0, kernels=kernels) as sb:
        sb.paint_rect(0, 0, 4, 32, "dirt")
        sb.explode(-1, 16, 6, debris_speed=3000)  # blast centred off-world: debris flies right...
        launched = sb.census().dynamic
        assert launched > len(sb.pixels) > 0  # heavy pixels
        for _ in range(30):
            sb.step()
            assert_ledger_balances(sb)
        assert sb.ledger.escaped + sb.census().static + sb.census().dynamic == 4 * 32


def _parabola(y: float, vy: float, g: float, dt: float, steps: int) -> list[float]:
    """Heights after each step on the ballistic path (the default exact integrator)."""
    return [y + vy * (k * dt) + 0.5 * g * (k * dt) ** 2 for k in range(1, steps + 1)]


@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
def test_pixel_thrown_up_stays_within_one_world_height_and_comes_back(kernels):
    W, H = 32, 48
    with Sandbox(W, H, kernels=kernels) as sb:
        sb.spray(16.5, 40.5, 0.0, -350.0, 1, "dirt")  # apex ~62 px up: ~22 px above the top
        predicted = _parabola(40.5, -350.0, sb.gravity, sb.dt, 200)
        assert -H < min(predicted) < 0
        seen_above = False
        for k in range(200):
            sb.step()
            if predicted[k] >= H:  # falls out of the bottom
                assert len(sb.pixels) == 0 and sb.ledger.escaped == 1
                break
            assert len(sb.pixels) == 1, f"lost at step {k}, predicted y {predicted[k]}"
            assert sb.pixels.y[0] == pytest.approx(predicted[k])
            seen_above |= sb.pixels.y[0] < 0
        assert seen_above
        assert sb.ledger.escaped == 1


@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
def test_pixel_thrown_higher_than_one_world_height_escapes(kernels):
    W, H = 32, 48
    with Sandbox(W, H, kernels=kernels) as sb:
        sb.spray(16.5, 40.5, 0.0, -700.0, 1, "dirt")  # apex ~250 px up
        predicted = _parabola(40.5, -700.0, sb.gravity, sb.dt, 100)
        crossing = next(k for k, y in enumerate(predicted) if y < -H)
        assert predicted[crossing] < -H - 1 and predicted[crossing - 1] > -H + 1  # not borderline
        sb.step(crossing)
        assert len(sb.pixels) == 1
        sb.step()
        assert len(sb.pixels) == 0 and sb.ledger.escaped == 1
        assert_ledger_balances(sb)


@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
def test_metal_survives_explosions(kernels):
    with Sandbox(48, 48, kernels=kernels) as sb:
        sb.paint_rect(0, 24, 48, 24, "dirt")
        sb.paint_rect(16, 20, 16, 16, "metal")
        before = np.array(sb.terrain.material_grid())
        sb.explode(24, 28, 14)
        after = np.asarray(sb.terrain.material_grid())
        assert (after[before == METAL] == METAL).all()
        # Dirt (strength 0) inside the blast is gone: cell centres strictly inside the radius.
        ys, xs = np.mgrid[0:48, 0:48]
        in_blast = (xs + 0.5 - 24) ** 2 + (ys + 0.5 - 28) ** 2 < 14 ** 2
        assert (after[in_blast & (before == 1)] == 0).all()
        assert (after[~in_blast] == before[~in_blast]).all()
        assert_ledger_balances(sb)
    with Sandbox(32, 32, kernels=kernels) as sb:
        sb.paint_rect(4, 4, 20, 20, "metal")
        h = sb.terrain.material.copy()
        assert sb.explode(14, 14, 30) == 0
        assert np.array_equal(sb.terrain.material, h) and len(sb.pixels) == 0


# ---------------------------------------------------------------- lifecycle
def test_with_block_closes_the_esper_world():
    before = list(esper.list_worlds())
    current = esper.current_world
    with Sandbox(8, 8) as sb:
        assert sb.world_name in esper.list_worlds()
        assert esper.current_world == current  # construction does not switch worlds
        assert not sb.closed
    assert sb.closed
    assert sb.world_name not in esper.list_worlds()
    assert esper.list_worlds() == before


def test_world_context_switches_and_restores():
    outside = esper.current_world
    with Sandbox(8, 8) as sb:
        with sb.world():
            assert esper.current_world == sb.world_name
        assert esper.current_world == outside
        with pytest.raises(KeyError):
            with sb.world():
                raise KeyError("boom")
        assert esper.current_world == outside
    with pytest.raises(RuntimeError):
        with sb.world():
            pass


def test_close_twice_is_fine_and_closed_sandboxes_refuse_to_run():
    sb = Sandbox(8, 8)
    sb.close()
    sb.close()
    assert sb.closed
    with pytest.raises(RuntimeError):
        sb.step()
    with pytest.raises(RuntimeError):
        sb.advance(0.1)


def test_close_from_inside_the_world_restores_a_valid_world():
    with Sandbox(8, 8) as sb:
        esper.switch_world(sb.world_name)
        sb.close()
        assert esper.current_world in esper.list_worlds()
        assert sb.world_name not in esper.list_worlds()


def test_sandboxes_have_separate_esper_worlds():
    from pixel_terrain.engine import Phase, system
    from pixel_terrain.engine.physics import physics_plugin

    @system(phase=Phase.INPUT)
    def spawn(sb):
        esper.create_entity(sb.world_name)

    current = esper.current_world
    with Sandbox(8, 8, plugins=[physics_plugin, lambda s: s.add_system(spawn)]) as a, Sandbox(8, 8) as b:
        a.step(3)
        b.step(3)
        assert esper.current_world == current
        try:
            esper.switch_world(a.world_name)
            in_a = len(esper.get_component(str))
            esper.switch_world(b.world_name)
            in_b = len(esper.get_component(str))
        finally:
            esper.switch_world(current)
        assert (in_a, in_b) == (3, 0)


@pytest.mark.slow
@pytest.mark.parametrize("how", ["close", "drop"])
def test_many_sandboxes_leave_no_worlds_behind(how):
    before = len(esper.list_worlds())
    for i in range(3000):
        if how == "close":
            with Sandbox(4, 4, seed=i) as sb:
                sb.step()
        else:
            sb = Sandbox(4, 4, seed=i)
            sb.step()
            del sb
    gc.collect()
    assert len(esper.list_worlds()) == before


def test_from_terrain_failure_leaves_no_world():
    before = list(esper.list_worlds())
    bad = Terrain(8, 8)
    bad.material[3] = 200  # no such material
    with pytest.raises(ValueError, match="unknown material"):
        Sandbox.from_terrain(bad)
    with pytest.raises(ValueError, match="terrain"):
        Sandbox.from_terrain("not a terrain")
    assert esper.list_worlds() == before


def test_generated_counts_initial_terrain_as_created():
    with Sandbox.generated(96, 48, seed=4) as sb:
        solid = solid_cells(sb)
        assert solid > 0
        assert sb.ledger.created == solid and sb.ledger.destroyed == 0 and sb.ledger.escaped == 0
        assert_ledger_balances(sb)
        sb.explode(48, 24, 10)
        sb.step(30)
        assert_ledger_balances(sb)
    with Sandbox.generated(96, 48, seed=4) as a, Sandbox.generated(96, 48, seed=4, world_seed=5) as b:
        assert not np.array_equal(a.terrain.material, b.terrain.material)


def test_from_terrain_counts_initial_terrain_as_created():
    table = MaterialTable()
    grid = np.zeros((20, 30), dtype=np.uint8)
    grid[12:, :] = 1
    grid[5:9, 3:7] = 3
    grid[0, 29] = 4
    with Sandbox.from_terrain(Terrain.from_material_grid(grid, table), seed=2) as sb:
        assert (sb.terrain.width, sb.terrain.height) == (30, 20)
        assert np.array_equal(np.asarray(sb.terrain.material_grid()), grid)
        assert sb.ledger.created == int(np.count_nonzero(grid))
        assert_ledger_balances(sb)
        # Loading a different terrain counts the difference.
        smaller = grid.copy()
        smaller[12:14, :] = 0
        sb.load_terrain(Terrain.from_material_grid(smaller, table))
        assert sb.ledger.destroyed == 2 * 30
        assert_ledger_balances(sb)


# ------------------------------------------------- huge but finite arguments
@pytest.mark.parametrize("vx, vy, spread", [(1e200, 0.0, 0.0), (0.0, -1e160, 0.0), (3000.0, 0.0, 1e306)])
def test_spray_with_huge_finite_values_rejects_or_stays_finite(vx, vy, spread):
    """Regression: speeds whose square overflows used to give NaN/inf velocities."""
    with Sandbox(32, 32) as sb:
        before = sb.state_hash()
        try:
            sb.spray(5, 5, vx, vy, 3, "dirt", spread=spread)
        except ValueError as error:
            assert re.search(r"\b(vx|vy|spread)\b", str(error))
            assert sb.state_hash() == before
            return
        assert np.isfinite(sb.pixels.vx).all() and np.isfinite(sb.pixels.vy).all()


@pytest.mark.parametrize("x, y, radius, speed", [(1e308, 1.0, 1e308, 800.0), (1.0, -1e308, 1e308, 800.0),
                                                 (16.0, 16.0, 1e300, 800.0), (16.0, 16.0, 5.0, 1e300)])
def test_explode_with_huge_finite_values_rejects_or_works(x, y, radius, speed):
    """Regression: a centre plus radius that overflows used to raise OverflowError."""
    with Sandbox(32, 32) as sb:
        sb.paint_rect(0, 16, 32, 16, "dirt")
        before = sb.state_hash()
        try:
            sb.explode(x, y, radius, debris_speed=speed)
        except ValueError as error:
            assert re.search(r"\b(x|y|radius|debris_speed)\b", str(error))
            assert sb.state_hash() == before
            return
        assert_ledger_balances(sb)
        assert_pixels_sane(sb)
