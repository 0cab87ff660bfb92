"""The hard cases stay numerically stable: a catalogue of the inputs most likely to break
a pixel simulation, each a named test.

After every call of every case :func:`assert_sane` checks the four things that must
always hold: the ledger balances (counted afresh from the arrays as well as by
``census().balanced``), every pixel column is finite, no moving pixel is inside a solid
cell (``terrain.are_solid`` on the floor of its position) and the terrain's derived
counts are consistent (``terrain.check_consistency()``).  Where a case can run on both
kernels it does, and the state hashes must agree after every step; several cases also
save and load half way and check that the copy has the same ``state_hash`` and
continues identically.

Hypothesis draws the ranges (``deadline=None``); the number of examples follows the
active profile ("dev" by default, ``--hypothesis-profile=thorough`` for many more), the
expensive cases running a fraction of it (see :func:`examples`).
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
from collections.abc import Callable, Iterator

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from strategies import KERNEL_PARAMS, KERNELS

from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.kernels.normals import FALLBACK_NORMAL, MAX_NORMAL_RADIUS, normal_scalar, normals
from pixel_terrain.engine.kernels.raycast import raycast_first_hit, raycast_first_hit_scalar
from pixel_terrain.engine.ecs.schedule import Phase, system
from pixel_terrain.engine.world.terrain import MAX_WORLD_SIDE
from pixel_terrain.systems.materials import rubber
from pixel_terrain.engine.physics import physics_plugin
from helpers import assert_sane
from strategies import make_terrain


def examples(divisor: int) -> settings:
    """Settings for an expensive case: ``1/divisor`` of the active profile's examples
    (at least 5), so the thorough profile still runs many more than the default."""
    return settings(deadline=None, max_examples=max(5, settings.default.max_examples // divisor),
                    suppress_health_check=[HealthCheck.too_slow])


CHEAP = settings(deadline=None, suppress_health_check=[HealthCheck.too_slow])


# ---------------------------------------------------------------- the checks
def run(sb: Sandbox, steps: int) -> list[str]:
    """Step ``steps`` times, checking after each; the state hash after each step."""
    hashes = []
    for _ in range(steps):
        sb.step()
        assert_sane(sb)
        hashes.append(sb.state_hash())
    return hashes


def stepping(sb: Sandbox, steps: int) -> Iterator[str]:
    """Like :func:`run`, lazily: yields after each step, so callers can check each one."""
    for _ in range(steps):
        sb.step()
        assert_sane(sb)
        yield sb.state_hash()


def assert_kernels_agree(scenario: Callable[[str], Iterator[str]]) -> None:
    """Run ``scenario(kernels)`` (a generator of state hashes) on every kernel path in lockstep."""
    runs = [scenario(kernels) for kernels in KERNELS]
    try:
        for k, hashes in enumerate(zip(*runs, strict=True)):
            assert len(set(hashes)) == 1, f"kernel paths {KERNELS} diverged at checkpoint {k}: {hashes}"
    finally:  # close every sandbox even when one side failed
        for run_ in runs:
            run_.close()


def assert_round_trip(sb: Sandbox, steps: int = 5, plugins=()) -> None:
    """Save ``sb`` mid-case and load it: same hash, and both continue identically."""
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, "mid-case.save")
        sb.save(path)
        with Sandbox.load(path, plugins=[_counting_plugin, *plugins]) as copy:
            assert copy.state_hash() == sb.state_hash()
            assert copy.census() == sb.census()
            for k in range(steps):
                sb.step()
                copy.step()
                assert_sane(copy)
                assert copy.state_hash() == sb.state_hash(), f"loaded copy diverged after {k + 1} steps"


def grid(sb: Sandbox) -> np.ndarray:
    return np.asarray(sb.terrain.material_grid())


def below(value: float) -> float:
    """The largest float below ``value`` (a position just inside the cell before it)."""
    return float(np.nextafter(value, -math.inf))


# ---------------------------------------------------------- grazing a wall
@pytest.mark.slow
@CHEAP
@given(gap=st.floats(0.0, 1.0), angle=st.floats(0.0, 0.05), speed=st.floats(0.0, 1e5),
       upward=st.booleans(), gravity=st.sampled_from([0.0, 980.0]), material=st.sampled_from(["dirt", "metal"]))
@example(gap=0.0, angle=0.0, speed=5000.0, upward=False, gravity=0.0, material="dirt")
@example(gap=1.0, angle=1e-9, speed=1e5, upward=False, gravity=0.0, material="metal")
@example(gap=1e-12, angle=0.05, speed=1501.0, upward=True, gravity=980.0, material="dirt")
def test_grazing_along_a_vertical_wall(gap, angle, speed, upward, gravity, material):
    """Pixels sliding down (or up) 0-1 px beside a wall face at x = 40, leaning into it by a
    tiny angle: they stick to it, bounce off it or slide past, never enter it or cross it."""
    x = max(40.0 - gap, 0.0)
    x = below(40.0) if x >= 40.0 else x  # gap 0: the last position left of the face
    vx, vy = speed * math.sin(angle), speed * math.cos(angle) * (-1 if upward else 1)
    y = 62.5 if upward else 1.5

    def scenario(kernels):
        with Sandbox(64, 64, gravity=gravity, kernels=kernels) as sb:
            sb.paint_rect(40, 0, 4, 64, material)
            sb.spray(x, y, vx, vy, 3, "dirt")
            assert_sane(sb)
            for digest in stepping(sb, 12):
                # Above the world (y < 0) is open air, so only pixels in the world must be
                # left of the face; nothing is deposited behind the wall (rows 0-2 could be
                # reached over its top, which none of these flights has time to do).
                in_world = np.asarray(sb.pixels.y) >= 0
                assert (np.asarray(sb.pixels.x)[in_world] < 40).all()
                assert not grid(sb)[3:, 44:].any()
                yield digest

    assert_kernels_agree(scenario)


@pytest.mark.slow
@CHEAP
@given(gap=st.floats(0.0, 1.0), angle=st.floats(0.0, 0.05), speed=st.floats(0.0, 1e5),
       leftward=st.booleans(), gravity=st.sampled_from([0.0, 980.0]), material=st.sampled_from(["dirt", "metal"]))
@example(gap=0.0, angle=0.0, speed=5000.0, leftward=False, gravity=0.0, material="dirt")
@example(gap=1.0, angle=1e-9, speed=1e5, leftward=True, gravity=0.0, material="metal")
def test_grazing_along_a_horizontal_wall(gap, angle, speed, leftward, gravity, material):
    """Pixels skimming 0-1 px above a floor whose top is y = 40, dipping into it by a tiny
    angle: they stay above it, never below its top row."""
    y = max(40.0 - gap, 0.0)
    y = below(40.0) if y >= 40.0 else y
    vx, vy = speed * math.cos(angle) * (-1 if leftward else 1), speed * math.sin(angle)
    x = 62.5 if leftward else 1.5

    def scenario(kernels):
        with Sandbox(64, 64, gravity=gravity, kernels=kernels) as sb:
            sb.paint_rect(0, 40, 64, 4, material)
            sb.spray(x, y, vx, vy, 3, "sand")
            assert_sane(sb)
            for digest in stepping(sb, 12):
                assert (np.asarray(sb.pixels.y) < 40).all()
                assert not grid(sb)[44:, :].any()
                yield digest

    assert_kernels_agree(scenario)


# ------------------------------------------------------ corners and gaps
@pytest.mark.slow
@CHEAP
@given(x0=st.floats(1.0, 18.0), y0=st.floats(1.0, 18.0), scale=st.floats(0.5, 600.0),
       corner=st.sampled_from(["top-left", "top-right", "bottom-left", "bottom-right"]),
       material=st.sampled_from(["dirt", "metal"]), gravity=st.sampled_from([0.0, 980.0]))
@example(x0=10.5, y0=10.5, scale=120.0, corner="top-left", material="metal", gravity=0.0)
@example(x0=10.0, y0=10.0, scale=1.0, corner="top-left", material="dirt", gravity=0.0)
def test_hits_exactly_on_a_corner(x0, y0, scale, corner, material, gravity):
    """A pixel aimed at the exact corner point of a 10x10 block at (20..30, 20..30): it
    sticks or bounces off the corner cell, never ends inside the block."""
    # Mirror the approach so that every corner of the block is aimed at.
    flip_x, flip_y = corner.endswith("right"), corner.startswith("bottom")
    start_x = 50.0 - x0 if flip_x else x0
    start_y = 50.0 - y0 if flip_y else y0
    target_x = 30.0 if flip_x else 20.0
    target_y = 30.0 if flip_y else 20.0
    vx, vy = (target_x - start_x) * scale, (target_y - start_y) * scale

    def scenario(kernels):
        with Sandbox(50, 50, gravity=gravity, kernels=kernels) as sb:
            sb.paint_rect(20, 20, 10, 10, material)
            sb.spray(start_x, start_y, vx, vy, 2, "dirt")
            assert_sane(sb)
            yield from stepping(sb, 10)

    assert_kernels_agree(scenario)


@pytest.mark.parametrize("contact", ["impact", "cell"])
@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
def test_a_45_degree_corner_hit_bounces_straight_back(kernels, contact):
    """On the corner cell of a block the normal is the diagonal, so a 45° pixel fast
    enough to bounce comes straight back (×0.85): from the corner point, the rest of
    the step flown back along the diagonal (``contact="impact"``), or from the air cell
    before the corner (``"cell"``).  Which 45° paths reach the corner cell: the
    corner-diagonal rule in tests/test_bounce_timing.py."""
    with Sandbox(50, 50, gravity=0.0, kernels=kernels, contact=contact) as sb:
        sb.paint_rect(20, 20, 10, 10, "metal")
        sb.spray(10.5, 10.5, 1200.0, 1200.0, 1, "dirt")  # 1697 px/s > dirt's 1500: bounces
        sb.step()
        assert_sane(sb)
        x, y = float(sb.pixels.x[0]), float(sb.pixels.y[0])
        assert x == y  # the symmetric case stays exactly symmetric
        # impact: the corner after 9.5 of the step's 20 px, then 10.5/20 of a step back at 0.85
        assert x == (pytest.approx(20.0 - 10.5 * 0.85, abs=1e-9) if contact == "impact" else 19.5)
        vx, vy = float(sb.pixels.vx[0]), float(sb.pixels.vy[0])
        assert vx == vy
        assert vx == pytest.approx(-1200.0 * 0.85, rel=1e-12)


def test_bresenham_passes_the_diagonal_gap_between_two_diagonal_pixels():
    """Solids at (10, 10) and (11, 11) touch only at a corner.  The seed's Bresenham line
    (``traversal="bresenham"``) is 8-connected: on an exact 45° ray along the other
    diagonal it steps from (10, 11) straight to (11, 10), so a pixel passes *between*
    them without a hit.  Both kernels agree on this (it is the algorithm, not a kernel
    difference), and the main diagonal into (10, 10) is a hit.  The default corner-safe
    walk stops at the pinch (see test_corner_safe_walk_stops_at_the_diagonal_gap)."""
    with Sandbox(32, 32, gravity=0.0, traversal="bresenham") as sb:
        sb.paint_rect(10, 10, 1, 1, "metal")
        sb.paint_rect(11, 11, 1, 1, "metal")
        material, w, h = sb.terrain.material, 32, 32
        through = [(8, 13, 13, 8), (13, 8, 8, 13), (9, 12, 12, 9), (10, 11, 11, 10)]
        into = [((8, 8, 13, 13), (2, 10, 10, 9, 9)), ((13, 13, 8, 8), (2, 11, 11, 12, 12))]
        for ray in through:
            assert raycast_first_hit_scalar(material, w, h, *ray, corner_safe=False) is None, ray
        for ray, expected in into:
            assert raycast_first_hit_scalar(material, w, h, *ray, corner_safe=False) == expected, ray
        rays = [ray for ray in through] + [ray for ray, _ in into]
        hits = raycast_first_hit(material, w, h, *(np.array(c) for c in zip(*rays)), occupancy=sb.terrain,
                                 corner_safe=False)
        assert hits.hit.tolist() == [False] * len(through) + [True] * len(into)
        assert list(zip(hits.step[-2:], hits.hit_x[-2:], hits.hit_y[-2:], hits.prev_x[-2:],
                        hits.prev_y[-2:])) == [expected for _, expected in into]

    def scenario(kernels):
        with Sandbox(32, 32, gravity=0.0, kernels=kernels, traversal="bresenham") as sb:
            sb.paint_rect(10, 10, 1, 1, "metal")
            sb.paint_rect(11, 11, 1, 1, "metal")
            sb.spray(8.5, 13.5, 600.0, -600.0, 1, "dirt")  # 10 px per step through the gap
            for digest in stepping(sb, 4):
                assert sb.census().static == 2  # no hit: nothing stuck
                yield digest
            assert sb.census().escaped == 1  # it flew on, out of the world

    assert_kernels_agree(scenario)


def test_corner_safe_walk_stops_at_the_diagonal_gap():
    """The default walk: a diagonal step between (10, 11) and (11, 10) whose side cells
    (10, 10) and (11, 11) are both solid is a hit on the side cell of the major-axis move
    (x first on a 45° ray), the previous cell being the air cell before the step; a
    pixel flying at the gap sticks or bounces on the near side instead of leaking."""
    with Sandbox(32, 32, gravity=0.0) as sb:
        sb.paint_rect(10, 10, 1, 1, "metal")
        sb.paint_rect(11, 11, 1, 1, "metal")
        material, w, h = sb.terrain.material, 32, 32
        expected = {(8, 13, 13, 8): (3, 11, 11, 10, 11), (13, 8, 8, 13): (3, 10, 10, 11, 10),
                    (10, 11, 11, 10): (1, 11, 11, 10, 11)}
        for ray, hit in expected.items():
            assert raycast_first_hit_scalar(material, w, h, *ray) == hit, ray
        rays = list(expected)
        hits = raycast_first_hit(material, w, h, *(np.array(c) for c in zip(*rays)), occupancy=sb.terrain)
        assert list(zip(hits.step.tolist(), hits.hit_x.tolist(), hits.hit_y.tolist(), hits.prev_x.tolist(),
                        hits.prev_y.tolist())) == list(expected.values())

    def scenario(kernels):
        with Sandbox(32, 32, gravity=0.0, kernels=kernels) as sb:
            sb.paint_rect(10, 10, 1, 1, "metal")
            sb.paint_rect(11, 11, 1, 1, "metal")
            sb.spray(8.5, 13.5, 600.0, -600.0, 1, "dirt")
            for digest in stepping(sb, 4):
                assert sb.census().escaped == 0
                assert (sb.pixels.x < 11).all() and (sb.pixels.y > 10).all()  # the near side
                yield digest

    assert_kernels_agree(scenario)


@CHEAP
@given(start=st.tuples(st.integers(0, 21), st.integers(0, 21)), length=st.integers(1, 12),
       direction=st.sampled_from([(1, -1), (-1, 1), (1, 1), (-1, -1), (2, -1), (1, -2)]),
       corner_safe=st.booleans())
def test_rays_near_a_diagonal_gap_agree_between_kernels(start, length, direction, corner_safe):
    """Every short ray around the two diagonal pixels: numpy raycast == the seed's loop."""
    with Sandbox(22, 22, gravity=0.0) as sb:
        sb.paint_rect(10, 10, 1, 1, "metal")
        sb.paint_rect(11, 11, 1, 1, "metal")
        end = (start[0] + direction[0] * length, start[1] + direction[1] * length)
        expected = raycast_first_hit_scalar(sb.terrain.material, 22, 22, *start, *end, corner_safe=corner_safe)
        hits = raycast_first_hit(sb.terrain.material, 22, 22, np.array([start[0]]), np.array([start[1]]),
                                 np.array([end[0]]), np.array([end[1]]), occupancy=sb.terrain,
                                 corner_safe=corner_safe)
        if expected is None:
            assert not hits.hit[0]
        else:
            assert hits.hit[0]
            assert (int(hits.step[0]), int(hits.hit_x[0]), int(hits.hit_y[0]), int(hits.prev_x[0]),
                    int(hits.prev_y[0])) == expected


# ------------------------------------------------- speeds up to 10^6 px/s
SPEEDS = st.one_of(st.just(0.0), st.floats(0.0, 1e6), st.floats(0.0, 1e-300),
                   st.sampled_from([5e-324, 1e-310, 1e6, below(1e6), 1500.0, below(1500.0)]))
DIRECTIONS = {"right": (1, 0), "left": (-1, 0), "down": (0, 1), "up": (0, -1)}


def _wall_scenario(kernels: str, speed: float, direction: str, material: str, wall: str,
                   gravity: float, steps: int = 4) -> Iterator[str]:
    """A 1-px wall through the middle of a 96x96 world (column 48 or row 48) and one
    pixel 20 px before it moving straight at it; yields the hash after every step."""
    dx, dy = DIRECTIONS[direction]
    with Sandbox(96, 96, gravity=gravity, kernels=kernels) as sb:
        if dx:
            sb.paint_rect(48, 0, 1, 96, wall)
        else:
            sb.paint_rect(0, 48, 96, 1, wall)
        x = 48.5 - 20 * dx if dx else 30.5
        y = 48.5 - 20 * dy if dy else 30.5
        sb.spray(x, y, speed * dx, speed * dy, 1, material)
        assert_sane(sb)
        for _ in range(steps):
            sb.step()
            assert_sane(sb)
            terrain = grid(sb)
            p = sb.pixels
            # The near side of the wall is where the pixel started; the far side stays empty.
            if dx > 0:
                assert (p.x < 48).all() and not terrain[:, 49:].any()
            elif dx < 0:
                assert (p.x >= 49).all() and not terrain[:, :48].any()
            elif dy > 0:
                assert (p.y < 48).all() and not terrain[49:, :].any()
            else:
                assert (p.y >= 49).all() and not terrain[:48, :].any()
            yield sb.state_hash()


@pytest.mark.slow
@examples(2)
@given(speed=SPEEDS, direction=st.sampled_from(sorted(DIRECTIONS)),
       material=st.sampled_from(["dirt", "sand", "rock", "metal"]), wall=st.sampled_from(["dirt", "metal"]),
       gravity=st.sampled_from([0.0, 980.0]))
@example(speed=1e6, direction="right", material="metal", wall="dirt", gravity=0.0)
@example(speed=1e6, direction="down", material="dirt", wall="metal", gravity=980.0)
@example(speed=5e-324, direction="left", material="dirt", wall="dirt", gravity=0.0)
@example(speed=0.0, direction="up", material="sand", wall="dirt", gravity=980.0)
def test_no_speed_from_0_to_1e6_tunnels_through_a_one_pixel_wall(speed, direction, material, wall, gravity):
    """Any speed from 0 (and subnormal) to 10^6 px/s -- 16,667 px per step -- at a 1-px
    wall: the pixel stays on its side (it sticks, bounces back or has not arrived yet),
    nothing is deposited behind the wall, and both kernels give the same hashes."""
    assert_kernels_agree(lambda kernels: _wall_scenario(kernels, speed, direction, material, wall, gravity))


def test_a_1e6_speed_hit_round_trips_through_a_save():
    with Sandbox(96, 96, gravity=980.0) as sb:
        sb.paint_rect(48, 0, 1, 96, "metal")
        sb.spray(28.5, 30.5, 1e6, 0.0, 5, "metal", spread=2.0)  # up to 3e6 px/s, every direction
        sb.spray(68.5, 30.5, -1e6, 0.0, 5, "dirt", spread=0.1)
        assert_sane(sb)
        sb.step()
        assert_sane(sb)
        assert_round_trip(sb, steps=5)


# ------------------------------------------------------------------ dt
@pytest.mark.slow
@examples(2)
@given(dt=st.floats(1e-5, 1 / 15), seed=st.integers(0, 2**32))
@example(dt=1e-5, seed=0)
@example(dt=1 / 15, seed=0)
def test_any_dt_from_1e_5_to_one_fifteenth_of_a_second(dt, seed):
    """Sprays, a blast mid-run and an ``advance`` of a few steps' worth of time, at any
    fixed dt between 10 µs and 1/15 s: sane after every step, kernels agree."""

    def scenario(kernels):
        with Sandbox(48, 32, dt=dt, seed=seed, kernels=kernels) as sb:
            sb.paint_rect(0, 20, 48, 12, "dirt")
            sb.paint_rect(30, 8, 2, 12, "metal")
            sb.spray(10.5, 5.5, 900.0, -100.0, 30, "sand", spread=0.5)
            sb.spray(40.5, 5.5, -3000.0, 300.0, 15, "dirt", spread=1.0)
            assert_sane(sb)
            yield from stepping(sb, 3)
            sb.explode(20.0, 21.0, 6.0)
            assert_sane(sb)
            yield sb.state_hash()
            yield from stepping(sb, 3)
            assert sb.advance(dt * 3.5) == 3
            assert 0 <= sb.clock.leftover < dt
            assert_sane(sb)
            yield sb.state_hash()

    assert_kernels_agree(scenario)


def test_extreme_dt_round_trips_through_a_save():
    for dt in (1e-5, 1 / 15):
        with Sandbox(48, 32, dt=dt, seed=4) as sb:
            sb.paint_rect(0, 20, 48, 12, "dirt")
            sb.spray(10.5, 5.5, 900.0, -100.0, 30, "sand", spread=0.5)
            sb.explode(20.0, 21.0, 6.0)
            sb.step(2)
            sb.advance(dt * 0.75)  # leftover time in the clock
            assert_round_trip(sb, steps=4)


# ------------------------------------------------------ advance and time
def _counting_plugin(sb: Sandbox) -> None:
    sb.add_resource("systems_run", [0], hashed=False)

    @system(phase=Phase.RENDER, reads=(), writes=("systems_run",))
    def count_steps(sandbox):
        sandbox.resource("systems_run")[0] += 1

    sb.add_system(count_steps)


@pytest.mark.parametrize("seconds", [1e6, 1e300])
@pytest.mark.parametrize("cap", [1, 8, 50])
@pytest.mark.parametrize("dt", [1e-5, 1 / 60, 1 / 15])
def test_advance_with_huge_elapsed_time_is_capped(seconds, cap, dt):
    """A frame that took 10^6 s or 10^300 s runs exactly ``max_steps_per_advance`` steps
    (no spiral of death: the work done is that of ``cap`` steps, counted by a system,
    whatever the elapsed time), drops the rest into ``clock.dropped_seconds`` and keeps
    less than one step of leftover."""
    with Sandbox(32, 32, dt=dt, max_steps_per_advance=cap, plugins=[physics_plugin, _counting_plugin]) as sb:
        sb.paint_rect(0, 24, 32, 8, "dirt")
        sb.spray(16.5, 4.5, 300.0, 0.0, 20, "sand", spread=0.5)
        assert sb.advance(seconds) == cap
        assert sb.resource("systems_run")[0] == cap == sb.clock.steps
        clock = sb.clock
        assert 0.0 <= clock.leftover < dt
        assert math.isfinite(clock.dropped_seconds)
        assert clock.dropped_seconds == pytest.approx(seconds - cap * dt - clock.leftover, rel=1e-9)
        assert_sane(sb)
        # The next ordinary frame is ordinary again: one step, or two with the leftover.
        leftover = clock.leftover
        ran = sb.advance(dt)
        assert ran == (2 if leftover + dt >= 2 * dt - 1e-9 * dt else 1)
        assert sb.resource("systems_run")[0] == cap + ran and 0.0 <= clock.leftover < dt
        assert_sane(sb)
        assert_round_trip(sb, steps=3)


@pytest.mark.parametrize("seconds", [math.inf, -math.inf, math.nan, -1.0, -5e-324, "1.0", None, True])
def test_advance_rejects_non_finite_or_negative_time_and_changes_nothing(seconds):
    with Sandbox(32, 32) as sb:
        sb.spray(16.5, 4.5, 300.0, 0.0, 5, "sand")
        sb.advance(0.01)
        before = sb.state_hash()
        with pytest.raises(ValueError, match="seconds"):
            sb.advance(seconds)
        assert sb.state_hash() == before
        assert_sane(sb)


@pytest.mark.parametrize("seconds, dt", [(1e300, 1e-5), (1e306, 1 / 60), (1e307, 1 / 60),
                                         (sys.float_info.max, 1 / 15), (1e304, 1e-5)])
def test_advance_with_any_finite_elapsed_time_is_capped(seconds, dt):
    """Every finite elapsed time >= 0 is valid input: up to the largest float, ``advance``
    runs the capped number of steps -- also where ``seconds / dt`` overflows to inf (which
    once raised ``OverflowError``)."""
    with Sandbox(16, 16, dt=dt) as sb:
        before = sb.state_hash()
        try:
            ran = sb.advance(seconds)
        finally:
            assert_sane(sb)
        assert ran == sb.clock.max_steps
        assert sb.state_hash() != before
        assert 0.0 <= sb.clock.leftover < dt and math.isfinite(sb.clock.dropped_seconds)


@pytest.mark.parametrize("call", ["advance", "explode", "spray", "queue_explosion"])
def test_an_int_beyond_float_range_is_a_value_error(call):
    """A Python int too large for a float is bad input like any other: ``ValueError``
    (it once escaped the checks as ``OverflowError``), and nothing changes."""
    huge = 10**400
    with Sandbox(16, 16) as sb:
        before = sb.state_hash()
        with pytest.raises(ValueError):
            {"advance": lambda: sb.advance(huge), "explode": lambda: sb.explode(huge, 4.0, 2.0),
             "spray": lambda: sb.spray(4.0, 4.0, huge, 0.0, 1, "dirt"),
             "queue_explosion": lambda: sb.queue_explosion(4.0, 4.0, huge)}[call]()
        assert sb.state_hash() == before


# ------------------------------------------------- explosions at the edges
W_EDGE, H_EDGE = 48, 32
ANCHORS = [(fx, fy) for fx in (0.0, 0.5, 1.0) for fy in (0.0, 0.5, 1.0) if (fx, fy) != (0.5, 0.5)]


def _disc_cells(width: int, height: int, x: float, y: float, radius: float) -> np.ndarray:
    """(height, width) mask of the cells whose centre is strictly inside the blast."""
    ys, xs = np.mgrid[0:height, 0:width]
    dx, dy = xs + 0.5 - x, ys + 0.5 - y
    return dx * dx + dy * dy < radius * radius


@pytest.mark.slow
@examples(2)
@given(anchor=st.sampled_from(ANCHORS), outside=st.floats(0.0, 2.0),
       radius=st.one_of(st.sampled_from([0.0, 5e-324, 0.5, 1.0, 60.0, 1e6]), st.floats(0.0, 80.0)),
       resolution=st.integers(1, 4), debris=st.sampled_from(["ejecta", "radial"]), seed=st.integers(0, 2**32))
@example(anchor=(0.0, 0.0), outside=0.0, radius=10.0, resolution=2, debris="ejecta", seed=0)
@example(anchor=(1.0, 1.0), outside=2.0, radius=10.0, resolution=2, debris="ejecta", seed=0)
@example(anchor=(1.0, 0.0), outside=0.999, radius=17.0, resolution=3, debris="radial", seed=0)
@example(anchor=(0.5, 1.0), outside=0.0, radius=1e6, resolution=1, debris="radial", seed=0)
def test_explosions_on_and_beyond_every_edge_and_corner(anchor, outside, radius, resolution, debris, seed):
    """A blast centred on a world corner or edge midpoint, or outside it by up to 2× its
    radius (radius 0 and larger than the world included): it removes exactly the solid
    cells whose centre is strictly inside the disc (dirt: strength 0) and none of the
    metal, the debris carries their mass, and the flight that follows stays sane."""
    fx, fy = anchor
    out_x = -1.0 if fx == 0.0 else 1.0 if fx == 1.0 else 0.0
    out_y = -1.0 if fy == 0.0 else 1.0 if fy == 1.0 else 0.0
    x = fx * W_EDGE + out_x * outside * radius
    y = fy * H_EDGE + out_y * outside * radius
    metal = np.zeros((H_EDGE, W_EDGE), dtype=bool)
    metal[10:14, 20:28] = True

    def scenario(kernels):
        with Sandbox(W_EDGE, H_EDGE, seed=seed, destruction_resolution=resolution, debris=debris,
                     kernels=kernels) as sb:
            sb.paint_rect(0, 0, W_EDGE, H_EDGE, "dirt")
            sb.paint_rect(20, 10, 8, 4, "metal")
            before = grid(sb).copy()
            launched = sb.explode(x, y, radius)
            assert_sane(sb)
            expected = _disc_cells(W_EDGE, H_EDGE, x, y, radius) & ~metal
            after = grid(sb)
            assert ((before != 0) & (after == 0)).tolist() == expected.tolist()
            assert (after[metal] != 0).all()
            assert sb.census().dynamic == int(expected.sum())
            assert launched == len(sb.pixels) and (launched == 0) == (not expected.any())
            yield sb.state_hash()
            yield from stepping(sb, 6)

    assert_kernels_agree(scenario)


@pytest.mark.parametrize("radius", [0.0, 1e-300])
def test_a_radius_0_blast_changes_no_cell(radius):
    with Sandbox(W_EDGE, H_EDGE) as sb:
        sb.paint_rect(0, 0, W_EDGE, H_EDGE, "dirt")
        before = grid(sb).copy()
        for anchor in ANCHORS + [(0.5, 0.5)]:
            assert sb.explode(anchor[0] * W_EDGE, anchor[1] * H_EDGE, radius) == 0
            sb.queue_explosion(anchor[0] * W_EDGE + 0.5, anchor[1] * H_EDGE + 0.5, radius)
        sb.step()
        assert_sane(sb)
        assert (grid(sb) == before).all() and len(sb.pixels) == 0


def test_a_blast_larger_than_the_world_takes_everything_but_metal_and_round_trips():
    with Sandbox(W_EDGE, H_EDGE, seed=9) as sb:
        sb.paint_rect(0, 16, W_EDGE, 16, "dirt")
        sb.paint_rect(0, 8, W_EDGE, 4, "rock")
        sb.paint_rect(20, 0, 4, H_EDGE, "metal")
        rock = int((grid(sb) == 3).sum())
        sb.explode(W_EDGE / 2, H_EDGE / 2, 1e6)
        assert_sane(sb)
        terrain = grid(sb)
        assert (terrain[:, 20:24] == 4).all()          # metal: strength 1.0
        assert not (terrain == 1).any()                # dirt: strength 0
        assert rock > 0 and not (terrain == 3).any()   # rock: strength 0.6, crater radius 0.63e6
        run(sb, 5)
        assert_round_trip(sb, steps=10)


# ---------------------------------------------------- spawned inside solid
def _expected_nearest_free(terrain: np.ndarray, cx: int, cy: int) -> tuple[int, int] | None:
    """Brute force of the documented rule for a pixel with no history: the nearest air
    cell (then lower, then left) in the first of the squares of radius 3, 8, 32 that
    holds one; the sky (up to one world height above) is air."""
    height, width = terrain.shape
    for r in (3, 8, 32):
        best = None
        for y in range(cy - r, cy + r + 1):
            for x in range(cx - r, cx + r + 1):
                if 0 <= x < width and -height <= y < height and (y < 0 or terrain[y, x] == 0):
                    key = ((x - cx) ** 2 + (y - cy) ** 2, -y, x)
                    if best is None or key < best[0]:
                        best = (key, (x, y))
        if best is not None:
            return best[1]
    return None


@pytest.mark.slow
@CHEAP
@given(rect=st.tuples(st.integers(0, 30), st.integers(0, 20), st.integers(1, 40), st.integers(1, 30)),
       where=st.tuples(st.floats(0.0, 1.0, exclude_max=True), st.floats(0.0, 1.0, exclude_max=True)),
       count=st.integers(1, 40), spread=st.floats(0.0, 2.0), speed=st.floats(0.0, 3000.0),
       kernels=st.sampled_from(KERNELS))
@example(rect=(0, 0, 40, 30), where=(0.5, 0.5), count=5, spread=0.0, speed=0.0, kernels="vector")
def test_pixels_sprayed_into_a_filled_region_end_outside_solid(rect, where, count, spread, speed, kernels):
    """Spraying inside a painted rectangle (up to the whole world): every pixel is moved
    at once to the nearest free cell of the bounded search (by the documented rule; the
    sky counts as air), keeping its velocity.  Nothing is destroyed."""
    width, height = 40, 30
    rx, ry, rw, rh = rect
    with Sandbox(width, height, kernels=kernels) as sb:
        sb.paint_rect(rx, ry, rw, rh, "rock")
        x0, x1 = rx, min(rx + rw, width)
        y0, y1 = ry, min(ry + rh, height)
        x = min(x0 + where[0] * (x1 - x0), below(x1))
        y = min(y0 + where[1] * (y1 - y0), below(y1))
        terrain = grid(sb).copy()
        destroyed = sb.ledger.destroyed
        sb.spray(x, y, speed, -speed, count, "sand", spread=spread)
        assert_sane(sb)
        assert sb.ledger.destroyed == destroyed and len(sb.pixels) == count
        target = _expected_nearest_free(terrain, math.floor(x), math.floor(y))
        assert target is not None  # every cell of a 40x30 world is within 32 of the sky
        assert np.asarray(sb.pixels.x).tolist() == [target[0] + 0.5] * count
        assert np.asarray(sb.pixels.y).tolist() == [target[1] + 0.5] * count
        run(sb, 5)


@pytest.mark.slow
@CHEAP
@given(seed=st.integers(0, 2**32), paints=st.lists(
    st.tuples(st.integers(-5, 40), st.integers(-5, 30), st.integers(1, 45), st.integers(1, 35),
              st.sampled_from(["dirt", "rock", "metal", "sand"])), min_size=1, max_size=4),
    kernels=st.sampled_from(KERNELS))
@example(seed=0, paints=[(-5, -5, 45, 35, "metal")], kernels="vector")
def test_painting_over_moving_pixels_pushes_them_out(seed, paints, kernels):
    """Paint rectangles (up to the whole world) over pixels in flight: after every paint
    no moving pixel is inside solid (unless waiting: at rest with no free cell within the
    search) and no mass is lost -- a pixel under a world-sized paint is pushed up through
    it into the sky."""
    with Sandbox(40, 30, seed=seed, kernels=kernels) as sb:
        sb.paint_rect(0, 24, 40, 6, "dirt")
        sb.spray(20.5, 10.5, 0.0, -200.0, 60, "sand", spread=2.0)
        sb.step(2)
        for x, y, w, h, material in paints:
            moving, destroyed = sb.census().dynamic, sb.ledger.destroyed
            sb.paint_rect(x, y, w, h, material)
            assert_sane(sb)
            assert sb.census().dynamic == moving and sb.ledger.destroyed == destroyed
            run(sb, 2)


# ------------------------------------------------------------ 1-px well
WELL_W, WELL_H, SHAFT = 17, 256, 8


def _well(kernels: str = "vector", seed: int = 0) -> Sandbox:
    """Rock everywhere but a 1-px shaft at x = 8 from the top down to a rock floor at the
    bottom row (255 cells deep)."""
    sb = Sandbox(WELL_W, WELL_H, seed=seed, kernels=kernels)
    sb.paint_rect(0, 0, WELL_W, WELL_H, "rock")
    sb.paint_rect(SHAFT, 0, 1, WELL_H - 1, "air")
    return sb


def _shaft_fill(sb: Sandbox) -> np.ndarray:
    return grid(sb)[:WELL_H - 1, SHAFT] != 0


@pytest.mark.slow
@pytest.mark.parametrize("material, vy, batches", [("sand", 100.0, 1), ("sand", 0.0, 10), ("dirt", 0.0, 10),
                                                    ("dirt", 400.0, 20), ("sand", 1000.0, 10),
                                                    ("metal", 300.0, 20), ("sand", 1500.0, 4),
                                                    ("rock", 200.0, 10)])
def test_pixels_poured_into_a_one_pixel_well_fill_it_from_the_bottom(material, vy, batches):
    """200 pixels poured straight into a 1-px shaft: all 200 end static in the shaft, as
    one unbroken column standing on the floor; none is lost, none is ever inside solid;
    both kernels agree step by step."""

    def scenario(kernels):
        with _well(kernels) as sb:
            static = sb.census().static
            for _ in range(batches):
                sb.spray(SHAFT + 0.5, 0.5, 0.0, vy, 200 // batches, material)
                assert_sane(sb)
                yield from stepping(sb, 3)
            # The last of them wait in line (4 fit in a deposit window of the shaft per
            # two steps): metal at 300 px/s takes ~430 steps after the pour.
            for _ in range(800):
                if not len(sb.pixels):
                    break
                yield from stepping(sb, 1)
            census = sb.census()
            assert len(sb.pixels) == 0
            assert census.static == static + 200 and census.escaped == 0
            assert _shaft_fill(sb).tolist() == [False] * (WELL_H - 1 - 200) + [True] * 200

    assert_kernels_agree(scenario)


def test_a_single_200_pixel_dump_into_a_well_is_all_accounted_for():
    """All 200 dirt pixels at once from rest.  The pile takes about four per step (the 1-px
    shaft leaves four free cells in the 7×7 deposit window); the rest wait, their moves
    undone, for ~50 steps.  Every pixel is accounted for: what is not in the (bottom-up,
    unbroken) column escaped -- nothing does now that a waiting pixel waits at rest --
    and nothing was destroyed."""
    with _well() as sb:
        static, destroyed = sb.census().static, sb.ledger.destroyed
        sb.spray(SHAFT + 0.5, 0.5, 0.0, 0.0, 200, "dirt")
        for _ in range(400):
            if not len(sb.pixels):
                break
            sb.step()
            assert_sane(sb)
        census = sb.census()
        filled = int(_shaft_fill(sb).sum())
        assert census.static - static == filled and filled + census.escaped == 200
        assert census.destroyed == destroyed and filled == 200
        assert _shaft_fill(sb).tolist() == [False] * (WELL_H - 1 - filled) + [True] * filled


@pytest.mark.parametrize("material, count", [("dirt", 200), ("dirt", 250), ("rock", 200)])
def test_pixels_waiting_on_a_full_pile_land_on_it(material, count):
    """docs/rules/physics.md: mass a pile-up has no room for "is not dropped: its move is undone and
    it lands on top of the pile next step".  Poured at once into a 1-px well, every pixel
    lands in the well.  (Waiting pixels used to keep the speed gravity gave them every step
    they waited, so the last ones outgrew their stickiness and bounced out: 4 of 200 dirt
    pixels, 48 of 200 rock.)"""
    with _well() as sb:
        sb.spray(SHAFT + 0.5, 0.5, 0.0, 0.0, count, material)
        fastest = 0.0
        for _ in range(400):
            if not len(sb.pixels):
                break
            sb.step()
            assert_sane(sb)
            fastest = max(fastest, float(np.abs(sb.pixels.vy).max(initial=0.0)))
        assert sb.census().escaped == 0, f"{sb.census().escaped} escaped; waiting pixels reached {fastest:.0f} px/s"
        assert int(_shaft_fill(sb).sum()) == count


def test_a_half_poured_well_round_trips_through_a_save():
    with _well(seed=3) as sb:
        sb.spray(SHAFT + 0.5, 0.5, 0.0, 100.0, 100, "sand")
        run(sb, 50)
        assert len(sb.pixels) > 0
        assert_round_trip(sb, steps=30)


# ----------------------------------------------------------- coming to rest
REST_CASES = [("dirt", "dirt"), ("metal", "metal"), ("metal", "dirt"), ("rubber", "dirt"),
              ("rubber", "rubber"), ("dirt", "rubber"), ("metal", "rubber")]
REST_BOUND = 1500  # steps; the slowest measured (a rubber pixel on rubber, from 200 px) rests in 668
# (689 with contact="cell")


@pytest.mark.parametrize("height", [0.0, 0.5, 3.0, 40.0, 200.0])
@pytest.mark.parametrize("floor, pixel", REST_CASES)
def test_a_pixel_dropped_on_flat_ground_comes_to_rest(floor, pixel, height):
    """A pixel let go ``height`` px above a flat floor (0: resting on it) -- on dirt, on
    metal and on rubber (which bounces ×0.9 down to 200 px/s) -- sticks within
    ``REST_BOUND`` steps, in its own column right on top of the floor, and then nothing
    moves any more: no endless micro-bounce."""
    with Sandbox(48, 300, plugins=[physics_plugin, rubber]) as sb:
        sb.paint_rect(0, 290, 48, 10, floor)
        sb.spray(20.5, 289.5 - height, 0.0, 0.0, 1, pixel)
        for _steps in range(1, REST_BOUND + 1):
            sb.step()
            if not len(sb.pixels):
                break
        assert_sane(sb)
        assert len(sb.pixels) == 0, f"still bouncing after {REST_BOUND} steps"
        assert grid(sb)[289, 20] != 0 and int(np.count_nonzero(grid(sb)[:290])) == 1
        settled, census = grid(sb).copy(), sb.census()
        sb.step(60)
        assert_sane(sb)
        assert len(sb.pixels) == 0 and (grid(sb) == settled).all() and sb.census() == census
        assert census.static == 48 * 10 + 1


def test_a_rubber_bounce_round_trips_through_a_save_and_agrees_between_kernels():
    def scenario(kernels):
        with Sandbox(48, 300, kernels=kernels, plugins=[physics_plugin, rubber]) as sb:
            sb.paint_rect(0, 290, 48, 10, "rubber")
            sb.spray(20.5, 249.5, 0.0, 0.0, 1, "rubber")
            yield from stepping(sb, 40)
            if kernels == "vector":
                assert len(sb.pixels) == 1  # mid-bounce
                assert_round_trip(sb, steps=40)

    assert_kernels_agree(scenario)


# ---------------------------------------------------------------- normals
def _patterns(side: int) -> dict[str, np.ndarray]:
    ys, xs = np.mgrid[0:side, 0:side]
    isolated = np.zeros((side, side), dtype=np.uint8)
    isolated[side // 2, side // 2] = 4
    return {"all air": np.zeros((side, side), dtype=np.uint8), "all solid": np.ones((side, side), dtype=np.uint8),
            "checkerboard": ((xs + ys) % 2 == 0).astype(np.uint8),
            "other checkerboard": ((xs + ys) % 2 == 1).astype(np.uint8) * 3, "isolated pixel": isolated}


def _assert_unit(nx: np.ndarray, ny: np.ndarray, degenerate: np.ndarray) -> None:
    assert np.isfinite(nx).all() and np.isfinite(ny).all()
    assert np.abs(np.hypot(nx, ny) - 1.0).max() <= 4e-16
    assert (nx[degenerate] == FALLBACK_NORMAL[0]).all() and (ny[degenerate] == FALLBACK_NORMAL[1]).all()


@pytest.mark.parametrize("radius", [1, 2, 3, 7, MAX_NORMAL_RADIUS])
@pytest.mark.parametrize("pattern", ["all air", "all solid", "checkerboard", "other checkerboard", "isolated pixel"])
def test_normals_of_degenerate_windows_fall_back_to_up(pattern, radius):
    """Uniform windows (all air, all solid), checkerboards (the window is point-symmetric)
    and an isolated pixel (its own offset is 0) have a zero offset sum: the normal is
    exactly the fallback (0, -1) and flagged degenerate, never NaN.  Everywhere else on
    such worlds (windows cut by the world edge) it is finite and of unit length."""
    side = 2 * MAX_NORMAL_RADIUS + 9
    terrain = make_terrain(_patterns(side)[pattern])
    span = np.arange(-3, side + 3)
    xs, ys = (a.reshape(-1) for a in np.meshgrid(span, span))
    nx, ny, degenerate = normals(terrain.material, side, side, xs, ys, radius)
    _assert_unit(nx, ny, degenerate)
    interior = (xs >= radius) & (xs < side - radius) & (ys >= radius) & (ys < side - radius)
    if pattern == "isolated pixel":
        centre = (xs == side // 2) & (ys == side // 2)
        assert degenerate[centre].all()
        assert terrain.normal(side // 2, side // 2, radius) == FALLBACK_NORMAL
        # Beside it (inside the round default window) the normal points away from it.
        near = interior & ~centre & ((xs - side // 2) ** 2 + (ys - side // 2) ** 2 <= radius * radius + radius)
        assert not degenerate[near].any()
        _, _, square_degenerate = normals(terrain.material, side, side, xs, ys, radius, "square")
        near_square = interior & ~centre & (np.abs(xs - side // 2) <= radius) & (np.abs(ys - side // 2) <= radius)
        assert not square_degenerate[near_square].any()
    else:
        assert degenerate[interior].all()
        for x, y in [(radius, radius), (side // 2, side // 2), (side - radius - 1, side - radius - 1)]:
            assert terrain.normal(x, y, radius) == FALLBACK_NORMAL
    for i in range(0, len(xs), 11):  # the scalar twin says the same
        assert normal_scalar(terrain.material, side, side, int(xs[i]), int(ys[i]), radius) == \
            (nx[i], ny[i], bool(degenerate[i]))


@pytest.mark.slow
@CHEAP
@given(data=st.data(), side=st.integers(1, 24), radius=st.integers(1, MAX_NORMAL_RADIUS),
       density=st.floats(0.0, 1.0))
def test_normals_are_finite_unit_vectors_on_any_terrain(data, side, radius, density):
    seed = data.draw(st.integers(0, 2**32))
    rng = np.random.default_rng(seed)
    terrain = make_terrain((rng.random((side, side)) < density).astype(np.uint8))
    span = np.arange(-2, side + 2)
    xs, ys = (a.reshape(-1) for a in np.meshgrid(span, span))
    nx, ny, degenerate = normals(terrain.material, side, side, xs, ys, radius)
    _assert_unit(nx, ny, degenerate)
    vx, vy = terrain.normals(xs, ys, radius)
    assert (vx == nx).all() and (vy == ny).all()


# ------------------------------------------------------- the largest world
def _exact_flight(sb: Sandbox, axis: str, start: float) -> None:
    """A pixel at 128 px/s, dt = 1/64 s, no gravity: exactly 2 px per step, so after k
    steps it is at start + 2k to the last bit, at coordinates around 32,700."""
    for k in range(1, 11):
        sb.step()
        assert_sane(sb)
        assert float(getattr(sb.pixels, axis)[0]) == start + 2.0 * k


def _widest(kernels: str) -> Iterator[str]:
    width = MAX_WORLD_SIDE
    with Sandbox(width, 8, dt=1 / 64, gravity=0.0, kernels=kernels) as sb:
        sb.paint_rect(width - 2, 0, 2, 8, "dirt")
        sb.paint_rect(0, 7, width, 1, "dirt")
        sb.spray(32700.5, 3.5, 128.0, 0.0, 1, "dirt")
        _exact_flight(sb, "x", 32700.5)
        yield from stepping(sb, 30)
        assert len(sb.pixels) == 0 and grid(sb)[3, width - 3] == 1  # stuck at x = 32765
        before = grid(sb).copy()
        launched = sb.explode(32760.25, 4.0, 6.0)
        assert_sane(sb)
        disc = _disc_cells(width, 8, 32760.25, 4.0, 6.0)
        assert ((before != 0) & (grid(sb) == 0)).tolist() == (disc & (before != 0)).tolist()
        x = np.asarray(sb.pixels.x)
        assert launched > 0 and (x - np.floor(x) == 0.5).all() and (x > 32750).all()
        yield sb.state_hash()
        yield from stepping(sb, 5)
        sb.spray(32767.5, 0.5, -1e6, 0.0, 3, "sand", spread=0.01)  # across the whole world at once
        assert_sane(sb)
        yield sb.state_hash()
        assert_round_trip(sb, steps=20)
        yield sb.state_hash()


@pytest.mark.slow
def test_the_widest_world_keeps_positions_exact():
    """A 32768×8 world (the largest side): a pixel flying at x ≈ 32,700 moves exactly,
    sticks at the exact cell before a wall at the far edge, a blast at x ≈ 32,760 carves
    exactly its disc, its debris starts at exact cell centres; it all stays sane, the
    kernels agree and it round-trips through a save."""
    assert MAX_WORLD_SIDE == 32768
    assert_kernels_agree(_widest)


def _tallest(kernels: str) -> Iterator[str]:
    height = MAX_WORLD_SIDE
    with Sandbox(8, height, dt=1 / 64, gravity=0.0, kernels=kernels) as sb:
        sb.paint_rect(0, height - 2, 8, 2, "dirt")
        sb.spray(3.5, 32700.5, 0.0, 128.0, 1, "dirt")
        _exact_flight(sb, "y", 32700.5)
        yield from stepping(sb, 30)
        assert len(sb.pixels) == 0 and grid(sb)[height - 3, 3] == 1
        sb.explode(4.0, float(height), 5.0)
        assert_sane(sb)
        yield sb.state_hash()
        yield from stepping(sb, 5)
        sb.spray(3.5, 0.5, 0.0, 1e6, 3, "sand", spread=0.5)  # top to bottom in one step
        assert_sane(sb)
        yield from stepping(sb, 3)
        assert_round_trip(sb, steps=5)
        yield sb.state_hash()


@pytest.mark.slow
def test_the_tallest_world_keeps_positions_exact():
    """An 8×32768 world: a pixel falling at y ≈ 32,700 moves exactly and lands on the
    exact cell above the floor; a blast on the bottom edge and a top-to-bottom 10^6 px/s
    spray stay sane; the kernels agree; it round-trips through a save."""
    assert_kernels_agree(_tallest)


def test_a_world_one_larger_than_the_largest_is_refused():
    for size in [(MAX_WORLD_SIDE + 1, 8), (8, MAX_WORLD_SIDE + 1)]:
        with pytest.raises(ValueError, match="32768"):
            Sandbox(*size)


# ------------------------------------------- scalar == vector on the worst
@pytest.mark.slow
@examples(2)
@given(shots=st.lists(st.tuples(
    st.sampled_from(["corner", "gap", "wall"]), st.floats(0.5, 1e6), st.floats(-0.01, 0.01),
    st.sampled_from(["dirt", "sand", "metal", "rock"])), min_size=1, max_size=4),
    gravity=st.sampled_from([0.0, 980.0]), spread=st.sampled_from([0.0, 0.001, 2.0]),
    seed=st.integers(0, 2**32))
@example(shots=[("corner", 1e6, 0.0, "metal"), ("gap", 1e6, 0.0, "dirt")], gravity=0.0, spread=0.0, seed=0)
def test_scalar_equals_vector_on_corner_hits_and_huge_speeds(shots, gravity, spread, seed):
    """Pixels fired at block corners, through a diagonal gap and at a 1-px wall, at up to
    10^6 px/s (×3 with spread): the scalar reference and the numpy kernels give the same
    state hash after every step."""
    targets = {"corner": ((4.5, 4.5), (20.0, 20.0)), "gap": ((36.5, 14.5), (40.5, 10.5)),
               "wall": ((4.5, 50.5), (48.0, 50.5))}

    def scenario(kernels):
        with Sandbox(64, 64, seed=seed, gravity=gravity, kernels=kernels) as sb:
            sb.paint_rect(20, 20, 10, 10, "metal")
            sb.paint_rect(38, 11, 1, 1, "rock")
            sb.paint_rect(39, 12, 1, 1, "rock")
            sb.paint_rect(48, 40, 1, 24, "dirt")
            for kind, speed, tilt, material in shots:
                (x, y), (tx, ty) = targets[kind]
                dx, dy = tx - x, ty - y
                length = math.hypot(dx, dy)
                vx, vy = speed * (dx / length + tilt), speed * (dy / length - tilt)
                scale = min(1.0, 1e6 / max(abs(vx), abs(vy), 1e-300))
                sb.spray(x, y, vx * scale, vy * scale, 3, material, spread=spread)
            assert_sane(sb)
            yield sb.state_hash()
            yield from stepping(sb, 6)

    assert_kernels_agree(scenario)
