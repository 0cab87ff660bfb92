"""How players walk on terrain: the climb, standing on the feet, and the blast push."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from pixel_terrain.components import Intent, Player, Position, Velocity
from pixel_terrain.demo.__main__ import build_world, demo_plugins, parse_args, spawn_spot
from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.systems.game import (FixedController, ScriptedController, entities_with, game_plugin,
                                        ground_gap, spawn_player)

PLUGINS = [physics_plugin, game_plugin]
#: Where walking right from the demo's seed-0 spawn stopped before players could climb.
OLD_STALL_X = 1503


def the_player(sb: Sandbox) -> tuple[Player, Position, Velocity]:
    (_, (player, position, velocity)), = entities_with(sb, Player, Position, Velocity)
    return player, position, velocity


def surface_rows(sb: Sandbox) -> np.ndarray:
    grid = sb.terrain.material.reshape(sb.terrain.height, sb.terrain.width) != 0
    return grid.argmax(axis=0)


def ramp_world(angle: float, step: int = 1, height: int = 300, mirrored: bool = False) -> Sandbox:
    """Flat ground at row 250 up to x = 100, then a ramp of ``angle`` degrees whose
    surface rises in steps of ``step`` px (1: a smooth raster line; 3: rough steps),
    up to a plateau 100 px higher (``mirrored``: the same, right to left)."""
    base, rise_total, foot = 250, 100, 100
    slope = math.tan(math.radians(angle))
    width = foot + (math.ceil(rise_total / slope) if slope else 0) + 150
    sb = Sandbox(width, height, plugins=PLUGINS)
    for x in range(width):
        rise = 0.0 if x < foot else min(rise_total, (x - foot + 1) * slope)
        rise = math.floor(rise / step) * step
        top = base - int(rise)
        sb.paint_rect(width - 1 - x if mirrored else x, top, 1, height - top, "rock")
    return sb


def walk_right(sb: Sandbox, steps: int, start_x: float = 40.0) -> list[tuple[float, float, float, bool, int | None]]:
    """Spawn a player on the flat, hold right for ``steps`` steps; per step
    ``(x, y, vy, on_ground, ground gap under the centre)``."""
    spawn_player(sb, start_x, 235, FixedController(Intent(move=1)))
    track = []
    for _ in range(steps):
        sb.step()
        player, position, velocity = the_player(sb)
        track.append((position.x, position.y, velocity.vy, player.on_ground, ground_gap(sb, player, position)))
    return track


# ------------------------------------------------------------------ the climb
def test_walking_right_from_the_demo_spawn_climbs_the_first_hill_without_a_jump():
    """The demo's own seed-0 world and spawn: the player used to stop at the foot of a
    rough ~42 degree slope at x = 1503 until it jumped."""
    sb = build_world(parse_args([]), demo_plugins())
    try:
        rows = surface_rows(sb)
        hilltop = OLD_STALL_X + int(np.argmin(rows[OLD_STALL_X:OLD_STALL_X + 300]))  # the first hill's crest
        assert rows[OLD_STALL_X] - rows[hilltop] > 30                              # a real hill
        x, y = spawn_spot(sb)
        assert x < OLD_STALL_X
        spawn_player(sb, x, y, ScriptedController(lambda step: Intent(move=1, aim_x=x + 1000.0, aim_y=y)))
        player, _, _ = the_player(sb)
        lowest_vy, on_crest = 0.0, False
        for _ in range(240):
            sb.step()
            player, position, velocity = the_player(sb)
            lowest_vy = min(lowest_vy, velocity.vy)
            if abs(position.x - hilltop) < 4:
                on_crest = on_crest or player.on_ground
            if position.x > hilltop + 60:
                break
        assert position.x > hilltop + 60, f"stopped at x = {position.x:.1f} (crest at {hilltop})"
        assert on_crest                              # walked over the top, not flew over it
        assert lowest_vy > -player.jump_speed / 4    # no jump: climbing lifts the box, not its speed
    finally:
        sb.close()


@pytest.mark.parametrize("step", [1, 3])
@pytest.mark.parametrize("angle", [10, 25, 35, 42, 48])
def test_walkable_slopes_climb_to_the_plateau_without_a_jump(angle, step):
    with ramp_world(angle, step) as sb:
        track = walk_right(sb, 360)
    xs = [x for x, *_ in track]
    plateau_x = 100 + 100 / math.tan(math.radians(angle))
    assert max(xs) > plateau_x + 10, f"{angle} deg, {step}-px steps: stopped at {max(xs):.1f}"
    assert min(vy for _, _, vy, _, _ in track) > -100.0   # never jumped


@pytest.mark.parametrize("angle", [60, 70, 80])
def test_slopes_steeper_than_the_limit_stop_the_walk(angle):
    with ramp_world(angle) as sb:
        track = walk_right(sb, 200)
        player, _, _ = the_player(sb)
    highest = min(y for _, y, *_ in track)
    assert player.max_slope == 50.0
    assert highest > 250 - 7.5 - 2 * player.step_up  # at most a step or two up the foot of the slope


def test_the_climb_is_configurable():
    with ramp_world(60) as sb:
        spawn_player(sb, 40, 235, FixedController(Intent(move=1)), player=Player(max_slope=70.0, step_up=6))
        sb.step(300)
        _, position, _ = the_player(sb)
        assert position.x > 100 + 100 / math.tan(math.radians(60)) + 10   # a climber walks up 60 degrees


@pytest.mark.parametrize("field, value, accepted", [("max_slope", 86.0, "0..85"), ("max_slope", -1.0, "0..85"),
                                                    ("max_slope", math.nan, "0..85"), ("step_up", -1, "0..1024"),
                                                    ("foot_width", 16, "1..15"), ("knockback", -1.0, "0..10000"),
                                                    ("knockback_reach", 0.0, "(0, 100]"),
                                                    ("knockback_lift", -0.1, "0..10")])
def test_climb_and_push_fields_are_validated(field, value, accepted):
    with pytest.raises(ValueError, match=rf"Player\.{field} must be .*{re.escape(accepted)}"):
        Player(**{field: value})


# --------------------------------------------------------- standing on the feet
@pytest.mark.parametrize("angle", [0, 10, 20, 30, 40, 45, 50])
@pytest.mark.parametrize("step", [1, 2])
def test_no_corner_perch_on_any_walkable_slope(angle, step):
    """Walking up and standing: the ground under the box's centre is never more than
    2 px below the box (a full box would hang by its corner ~9 px up a 50 degree slope)."""
    with ramp_world(angle, step) as sb:
        track = walk_right(sb, 240)
        # ... and standing still half-way up the ramp.
        spot = 100 + 50 / math.tan(math.radians(angle)) if angle else 200.0
        sb2 = ramp_world(angle, step)
        with sb2:
            spawn_player(sb2, spot, 100, FixedController())
            sb2.step(90)
            player, position, _ = the_player(sb2)
            assert player.on_ground
            standing_gap = ground_gap(sb2, player, position)
    gaps = [gap for *_, on_ground, gap in track if on_ground]
    assert gaps and max(gaps) <= 2, f"{angle} deg: perched {max(gaps)} px above the ground"
    assert standing_gap is not None and standing_gap <= 2


# ------------------------------------------------------------------ the push
def push_world() -> Sandbox:
    sb = Sandbox(1400, 200, plugins=PLUGINS)
    sb.paint_rect(0, 150, 1400, 50, "metal")  # metal: the blast carves nothing, the floor stays
    return sb


def test_knockback_falls_with_distance_and_points_away_from_the_blast():
    radius = 30.0
    gaps = (0.0, 15.0, 30.0, 45.0, 59.0, 61.0)   # reach = 2 * 30 = 60 px from the box
    with push_world() as sb:
        entities = [spawn_player(sb, 100 + 200 * i, 142, FixedController()) for i in range(len(gaps))]
        sb.step(10)
        players = dict((e, c) for e, c in entities_with(sb, Player, Position, Velocity))
        for entity, gap in zip(entities, gaps):
            player, position, _ = players[entity]
            sb.explode(position.x - player.width / 2 - gap, position.y, radius)  # left of each box
        sb.step()
        pushes = []
        for entity, gap in zip(entities, gaps):
            player, position, velocity = players[entity]
            pushes.append(math.hypot(velocity.vx, velocity.vy))
            if gap < 60:
                assert velocity.vx > 0                                   # away from the blast: right ...
                lift = player.knockback_lift
                assert velocity.vy / velocity.vx == pytest.approx(-lift)  # ... and tilted up by the lift
                expected = player.knockback * radius * (1 - gap / (player.knockback_reach * radius))
                assert pushes[-1] == pytest.approx(expected, rel=1e-6)
    assert all(a > b for a, b in zip(pushes, pushes[1:5]))
    assert pushes[5] == 0.0


def test_a_blast_under_a_player_throws_it_up_and_it_lands_again():
    with push_world() as sb:
        spawn_player(sb, 400, 142, FixedController())
        sb.step(10)
        _, position, _ = the_player(sb)
        sb.explode(position.x, position.y + 8, 40.0)
        sb.step()
        player, position, velocity = the_player(sb)
        assert velocity.vy < -300 and not player.on_ground
        sb.step(240)
        player, position, velocity = the_player(sb)
        assert player.on_ground and velocity.vy == 0.0 and abs(position.x - 400) < 1


def test_knockback_is_deterministic():
    def run() -> str:
        with push_world() as sb:
            spawn_player(sb, 380, 142, FixedController())
            spawn_player(sb, 420, 142, FixedController())
            sb.step(5)
            sb.queue_explosion(400, 140, 30.0)
            sb.step(20)
            return sb.state_hash()
    assert run() == run()



@pytest.mark.parametrize("angle", [30, 48])
def test_the_climb_is_the_same_walking_left(angle):
    with ramp_world(angle, 3, mirrored=True) as sb:
        width = sb.terrain.width
        spawn_player(sb, width - 40, 235, FixedController(Intent(move=-1)))
        lowest_vy = 0.0
        for _ in range(360):
            sb.step()
            _, position, velocity = the_player(sb)
            lowest_vy = min(lowest_vy, velocity.vy)
    plateau_x = width - (100 + 100 / math.tan(math.radians(angle)))
    assert position.x < plateau_x - 10 and lowest_vy > -100.0
