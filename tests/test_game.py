"""The game layer: player box collision, weapons, bullets and the spray."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pixel_terrain.components import Bullet, Intent, Player, Position, Sprayer, Velocity, Weapon
from pixel_terrain.engine import Sandbox
from pixel_terrain.systems.game import (FixedController, ScriptedController, box_blocked, entities_with, fire_bullet,
                                        footprint,
                          game_plugin, player_box, spawn_player)
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.systems.projectiles import bullet_hits

PLUGINS = [physics_plugin, game_plugin]


def the_player(sb: Sandbox) -> tuple[Player, Position, Velocity]:
    (_, (player, position, velocity)), = entities_with(sb, Player, Position, Velocity)
    return player, position, velocity


def box_overlaps_solid(sb: Sandbox, player: Player, position: Position) -> bool:
    """Whether any cell of the player's collision footprint is solid."""
    left, top, w, h = player_box(player, position)
    ys, xs = np.mgrid[top:top + h, left:left + w]
    shape = footprint(player)
    return bool(sb.terrain.are_solid(xs[shape], ys[shape]).any())


def test_player_lands_on_flat_ground_and_rests_on_it():
    with Sandbox(120, 80, plugins=PLUGINS) as sb:
        sb.paint_rect(0, 60, 120, 20, "dirt")
        spawn_player(sb, 60, 20, FixedController())
        for _ in range(120):
            sb.step()
            player, position, _ = the_player(sb)
            assert not box_overlaps_solid(sb, player, position)
        player, position, velocity = the_player(sb)
        left, top, w, h = player_box(player, position)
        assert top + h == 60  # the box's bottom row sits right above the ground
        assert player.on_ground and velocity.vy == 0.0


def test_player_walks_up_a_step_up_ledge_but_not_a_cliff():
    with Sandbox(200, 80, plugins=PLUGINS) as sb:
        sb.paint_rect(0, 60, 200, 20, "dirt")
        sb.paint_rect(80, 56, 120, 4, "dirt")    # a 4-px ledge (the default step_up) at x = 80
        sb.paint_rect(140, 36, 60, 20, "dirt")   # then a 20-px cliff at x = 140
        spawn_player(sb, 40, 40, FixedController(Intent(move=1)))
        for _ in range(240):
            sb.step()
        player, position, _ = the_player(sb)
        left, top, w, h = player_box(player, position)
        assert player.step_up == 4
        assert 120 < position.x < 140                       # up the ledge, stopped at the cliff
        assert box_blocked(sb, player, left + 1, top - player.step_up)  # which no climb passes
        assert top + h == 56 and player.on_ground           # standing on the ledge it climbed


@settings(max_examples=30, deadline=None)
@given(speed=st.floats(min_value=0.0, max_value=1e6), floor_y=st.integers(min_value=30, max_value=70))
def test_player_never_falls_through_a_one_pixel_floor(speed, floor_y):
    with Sandbox(40, 100, plugins=PLUGINS) as sb:
        sb.paint_rect(0, floor_y, 40, 1, "dirt")
        spawn_player(sb, 20, 10, FixedController())
        _, _, velocity = the_player(sb)
        velocity.vy = speed
        for _ in range(3):
            sb.step()
            player, position, _ = the_player(sb)
            assert not box_overlaps_solid(sb, player, position)
            assert player_box(player, position)[1] + player.height <= floor_y


def test_player_spawned_inside_terrain_is_pushed_out():
    with Sandbox(100, 100, plugins=PLUGINS) as sb:
        sb.paint_rect(0, 40, 100, 60, "dirt")
        spawn_player(sb, 50, 45, FixedController())
        player, position, _ = the_player(sb)
        assert not box_overlaps_solid(sb, player, position)
        # Terrain painted onto a standing player pushes it out again on the next step.
        sb.paint_rect(40, 20, 20, 20, "rock")
        sb.step()
        player, position, _ = the_player(sb)
        assert not box_overlaps_solid(sb, player, position)


def test_world_edges_are_walls_for_players():
    with Sandbox(60, 60, plugins=PLUGINS) as sb:
        sb.paint_rect(0, 50, 60, 10, "dirt")
        spawn_player(sb, 30, 40, FixedController(Intent(move=-1)))
        sb.step(200)
        player, position, _ = the_player(sb)
        assert player_box(player, position)[0] == 0
        assert not box_blocked(sb, player, *player_box(player, position)[:2])


def first_solid_on_line(sb: Sandbox, x0: float, y0: float, x1: float, y1: float) -> tuple[int, int]:
    for t in np.linspace(0, 1, 4000):
        x, y = math.floor(x0 + (x1 - x0) * t), math.floor(y0 + (y1 - y0) * t)
        if sb.terrain.is_solid(x, y):
            return x, y
    raise AssertionError("no solid on the line")


def test_bullet_explodes_where_it_hits_and_the_ledger_balances():
    with Sandbox(200, 120, seed=3, gravity=0.0, destruction_resolution=1, plugins=PLUGINS) as sb:
        sb.paint_rect(0, 80, 200, 40, "dirt")
        sb.paint_rect(120, 20, 10, 60, "dirt")
        with sb.world():
            fire_bullet(sb, 20.0, 50.5, 2000.0, 0.0, radius=8.0)
        expected = first_solid_on_line(sb, 20, 50.5, 200, 50.5)
        for _ in range(10):
            sb.step()
            assert sb.census().balanced
            if bullet_hits(sb):
                break
        assert bullet_hits(sb) == [expected]
        assert not entities_with(sb, Bullet)
        # The explosion ran in the same step: the hit cell and its neighbours are carved
        # and flying as debris (dirt has strength 0).
        hx, hy = expected
        for x, y in ((hx, hy), (hx + 2, hy), (hx, hy + 3), (hx, hy - 3)):
            assert not sb.terrain.is_solid(x, y)
        assert len(sb.pixels) > 0


def test_bullet_leaving_the_world_is_removed():
    with Sandbox(50, 50, gravity=0.0, plugins=PLUGINS) as sb:
        with sb.world():
            fire_bullet(sb, 25.0, 25.0, -3000.0, 0.0, radius=5.0)
        sb.step(3)
        assert not entities_with(sb, Bullet)
        assert bullet_hits(sb) == []


def test_weapon_fires_at_its_rate_while_held():
    with Sandbox(400, 300, gravity=0.0, dt=1 / 60, plugins=PLUGINS) as sb:
        # Aim up into the open sky so no bullet hits anything during the second.
        spawn_player(sb, 200, 250, FixedController(Intent(aim_x=200, aim_y=-1000, fire=True)),
                     weapon=Weapon(fire_interval=0.15, muzzle_speed=10.0))
        sb.step(60)
        shots = len(entities_with(sb, Bullet))
        # Shots at t = 0, 0.15, ..., 0.90 within one second of 60 steps.
        assert shots == 7


def test_sprayer_emits_bursts_toward_the_aim():
    with Sandbox(400, 300, gravity=0.0, plugins=PLUGINS) as sb:
        spawn_player(sb, 100, 150, FixedController(Intent(aim_x=300, aim_y=150, spray=True,
                                                          spray_material="rock")),
                     sprayer=Sprayer(interval=1 / 60, count=20))
        sb.step(1)
        assert len(sb.pixels) == 20
        assert (sb.pixels.material == sb.materials.resolve("rock")).all()
        assert (sb.pixels.vx > 0).all()
        speeds = np.hypot(sb.pixels.vx, sb.pixels.vy)
        assert speeds.min() >= 1500 * (1 - 0.2) and speeds.max() <= 2500 * 1.2
        assert sb.census().balanced


@pytest.mark.slow
def test_scripted_game_is_deterministic():
    def script(step: int) -> Intent:
        return Intent(move=1 if (step // 40) % 2 == 0 else -1, jump=step % 50 == 0,
                      aim_x=150 + step, aim_y=90, fire=step % 20 == 0, spray=step % 7 == 0)

    def run() -> list[str]:
        with Sandbox.generated(300, 120, seed=9, plugins=PLUGINS) as sb:
            spawn_player(sb, 60, 10, ScriptedController(script))
            hashes = []
            for _ in range(90):
                sb.step()
                hashes.append(sb.state_hash())
            assert sb.census().balanced
            return hashes

    first, second = run(), run()
    assert first == second
    assert len(set(first)) > 1


def test_game_schedule_is_unambiguous_and_ordered():
    with Sandbox(10, 10, plugins=PLUGINS) as sb:
        order = sb.systems
    assert order.index("read_intents") < order.index("integrate")
    assert order.index("move_bullets") < order.index("fire_weapons")
    assert order.index("collide_bullets") < order.index("detonate")


@pytest.mark.parametrize("speed", [0.0, 50.0, 400.0])
def test_player_velocity_stays_finite(speed):
    with Sandbox(80, 80, plugins=PLUGINS) as sb:
        sb.paint_rect(0, 60, 80, 20, "dirt")
        spawn_player(sb, 40, 40, FixedController(Intent(move=1, jump=True)))
        _, _, velocity = the_player(sb)
        velocity.vx = speed
        sb.step(100)
        _, position, velocity = the_player(sb)
        assert all(math.isfinite(v) for v in (position.x, position.y, velocity.vx, velocity.vy))


def test_spraying_mid_step_leaves_other_pixels_to_the_collision_phase():
    # Regression: spray() used to "unbury" every pixel, so a sprayer firing in the
    # integrate phase teleported pixels that had just moved into terrain before the
    # raycast could resolve them (and paid a world-wide search for deep ones).
    with Sandbox(60, 60, plugins=PLUGINS) as sb:
        sb.paint_rect(0, 30, 60, 30, "dirt")
        sb.spray(10, 10, 0, 0, 1, "sand")
        sb.pixels.column("y")[0] = 45.5  # as if integrate had just moved it into the ground
        sb.spray(50, 10, 0, 0, 3, "sand")
        assert sb.pixels.y[0] == 45.5
        assert len(sb.pixels) == 4


def test_weapons_are_entities_held_by_the_player():
    import esper

    from pixel_terrain.components import HeldBy

    with Sandbox(200, 200, gravity=0.0, plugins=PLUGINS) as sb:
        player = spawn_player(sb, 100, 100, FixedController(Intent(aim_x=100, aim_y=-500, fire=True)))
        held = entities_with(sb, Weapon, HeldBy)
        assert len(held) == 1 and held[0][1][1].holder == player
        assert held[0][0] != player
        sb.step()
        assert len(entities_with(sb, Bullet)) == 1
        with sb.world():
            esper.delete_entity(player, immediate=True)
        sb.step(20)  # a weapon whose holder is gone does not fire
        assert len(entities_with(sb, Bullet)) == 0  # the one bullet has left the world
