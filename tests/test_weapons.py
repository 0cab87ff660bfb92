"""The projectile toolkit (systems/projectiles.py) and the shipped weapons built on it.

Each on-hit behaviour is data on a bullet's components and is tested through the
facade: explode, bounce (listed materials, restitution, a limit), penetrate, fuse,
split; then the shipped weapons, all of them together, and saves with bullets in flight.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import esper
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pixel_terrain.components import (EVERY_MATERIAL, Bouncing, Bullet, Fuse, Intent, Penetrating,
                                      Position, Splitting, Velocity, Weapon)
from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.engine.ecs.schedule import BULLET_COLLISION, Phase, build_schedule, system
from pixel_terrain.systems.game import (FixedController, ScriptedController, active_weapon, entities_with, fire_bullet,
                                        game_plugin, register_weapon, spawn_player)
from pixel_terrain.systems.projectiles import bullet_bounces, bullet_hits
from helpers import assert_continue_alike
from pixel_terrain.systems.weapons import (ALL_WEAPON_PLUGINS, bouncer, cluster_bomb, grenade, penetrator, rifle,
                                           shotgun)


def armed(*weapons, **options) -> Sandbox:
    options.setdefault("gravity", 0.0)
    options.setdefault("destruction_resolution", 1)
    return Sandbox(options.pop("width", 300), options.pop("height", 160),
                   plugins=[physics_plugin, game_plugin, *weapons], **options)


def step_until_hits(sb: Sandbox, count: int, limit: int = 120) -> int:
    """Step until ``count`` bursts are recorded; returns the steps taken."""
    for k in range(limit):
        sb.step()
        assert sb.census().balanced
        if len(bullet_hits(sb)) >= count:
            return k + 1
    raise AssertionError(f"only {len(bullet_hits(sb))} of {count} bursts in {limit} steps")


def shoot(sb: Sandbox, x: float, y: float, vx: float, vy: float, radius: float, *traits: object) -> int:
    with sb.world():
        return fire_bullet(sb, x, y, vx, vy, radius, traits=traits)


def bullet_state(sb: Sandbox, entity: int) -> tuple[Position, Velocity]:
    with sb.world():
        return esper.component_for_entity(entity, Position), esper.component_for_entity(entity, Velocity)


def alive(sb: Sandbox, entity: int) -> bool:
    with sb.world():
        return esper.entity_exists(entity)


# ------------------------------------------------------------------ explode
def test_a_plain_bullet_bursts_in_the_first_solid_cell_with_its_blast_radius():
    with armed(width=200) as sb:
        sb.paint_rect(100, 0, 100, 160, "dirt")
        shoot(sb, 20.5, 80.5, 2000.0, 0.0, 12.0)
        step_until_hits(sb, 1)
        assert bullet_hits(sb) == [(100, 80)]
        grid = sb.terrain.material_grid()
        assert (grid[80, 100:111] == 0).all()      # carved 12 px deep around the hit
        assert (grid[80, 114:] != 0).all()
        assert not entities_with(sb, Bullet)


def test_a_bullet_without_a_blast_bursts_without_carving():
    with armed(width=200) as sb:
        sb.paint_rect(100, 0, 100, 160, "dirt")
        shoot(sb, 20.5, 80.5, 2000.0, 0.0, 0.0)
        step_until_hits(sb, 1)
        assert bullet_hits(sb) == [(100, 80)] and sb.terrain.solid_count() == 100 * 160
        assert not entities_with(sb, Bullet)


# ------------------------------------------------------------------- bounce
def test_bounce_keeps_the_restitution_of_the_speed_and_reflects_about_the_normal():
    with armed(width=200, height=200) as sb:
        sb.paint_rect(0, 150, 200, 50, "metal")
        bullet = shoot(sb, 100.5, 100.5, 0.0, 1200.0, 5.0, Bouncing(bounces=None, off=("metal",), restitution=0.5))
        while not bullet_bounces(sb):
            sb.step()
        position, velocity = bullet_state(sb, bullet)
        assert velocity.vx == pytest.approx(0.0, abs=1e-9) and velocity.vy == pytest.approx(-600.0)
        assert math.floor(position.y) == 149  # put back on the air cell above the floor
        assert bullet_hits(sb) == []


def test_bounce_only_off_the_listed_materials():
    with armed(width=300, height=100) as sb:
        sb.paint_rect(0, 0, 10, 100, "rock")      # listed
        sb.paint_rect(290, 0, 10, 100, "metal")   # listed
        sb.paint_rect(0, 0, 300, 10, "dirt")      # not listed: a ceiling
        shoot(sb, 150.5, 50.5, 2000.0, 0.0, 4.0, Bouncing(bounces=3, off=("metal", "rock")))
        shoot(sb, 150.5, 50.5, 0.0, -2000.0, 4.0, Bouncing(bounces=3, off=("metal", "rock")))
        walls = sb.terrain.material_grid().copy()  # the last burst carves the rock it bounced off
        step_until_hits(sb, 2, limit=200)
        hit_materials = [int(walls[y, x]) for x, y in bullet_bounces(sb)]
        assert sorted(set(hit_materials)) == sorted({sb.materials.resolve("metal"), sb.materials.resolve("rock")})
        # The one going up burst at once on the dirt; the other used its 3 bounces and
        # burst against a wall on the fourth hit.
        assert len(bullet_bounces(sb)) == 3
        assert bullet_hits(sb)[0][1] == 9 and bullet_hits(sb)[1][0] in (9, 290)


def test_every_material_with_the_wildcard():
    with armed(width=200, height=200) as sb:
        sb.paint_rect(0, 150, 200, 50, "dirt")
        sb.paint_rect(0, 0, 200, 10, "sand")
        shoot(sb, 100.5, 100.5, 0.0, 1200.0, 5.0, Bouncing(bounces=1, off=(EVERY_MATERIAL,)))
        step_until_hits(sb, 1)
        # Off the dirt floor (any material bounces), then its one bounce is spent.
        assert bullet_bounces(sb) == [(100, 150)] and bullet_hits(sb) == [(100, 9)]


def test_bouncing_bullet_reflects_off_metal_and_explodes_on_dirt():
    with armed(bouncer, width=300, height=200) as sb:
        sb.paint_rect(0, 150, 300, 50, "metal")   # a metal floor
        sb.paint_rect(250, 0, 50, 150, "dirt")    # a dirt wall to the right
        shoot(sb, 50.5, 50.5, 1000.0, 1000.0, 6.0, Bouncing(bounces=3))
        step_until_hits(sb, 1)
        assert len(bullet_bounces(sb)) == 1
        bx, by = bullet_bounces(sb)[0]
        assert sb.terrain.material_grid()[by, bx] == sb.materials.resolve("metal")
        (hx, hy), = bullet_hits(sb)
        assert hx == 250 and hy < 150  # went up again after the floor, then hit the wall
        assert sb.census().balanced


def test_bouncing_bullet_explodes_on_metal_after_its_last_bounce():
    with armed(bouncer, width=200, height=200) as sb:
        sb.paint_rect(0, 0, 10, 200, "metal")
        sb.paint_rect(190, 0, 10, 200, "metal")
        shoot(sb, 100.5, 100.5, 3000.0, 0.0, 5.0, Bouncing(bounces=4))
        step_until_hits(sb, 1, limit=300)
        assert len(bullet_bounces(sb)) == 4
        (hx, _), = bullet_hits(sb)
        assert hx in (9, 190)
        assert sb.terrain.solid_count() == 20 * 200  # metal is indestructible


def test_a_bouncer_buried_by_terrain_pops_out_instead_of_bursting():
    with armed(width=100, height=100) as sb:
        bullet = shoot(sb, 50.5, 50.5, 0.0, 0.0, 5.0, Bouncing(bounces=None, off=(EVERY_MATERIAL,)))
        sb.paint_rect(40, 40, 20, 20, "dirt")
        sb.step()
        assert alive(sb, bullet) and bullet_hits(sb) == []
        position, _ = bullet_state(sb, bullet)
        assert not sb.terrain.is_solid(math.floor(position.x), math.floor(position.y))


# ---------------------------------------------------------------- penetrate
def test_penetrating_bullet_explodes_n_pixels_deep():
    with armed(penetrator, width=400) as sb:
        sb.paint_rect(100, 0, 200, 160, "dirt")
        shoot(sb, 20.5, 80.5, 2000.0, 0.0, 4.0, Penetrating(depth=25))
        step_until_hits(sb, 1)
        assert bullet_hits(sb) == [(100 + 25, 80)]
        assert sb.census().balanced


def test_penetration_is_spent_across_steps_and_gaps():
    with armed(penetrator, width=400) as sb:
        sb.paint_rect(100, 0, 10, 160, "dirt")    # 10 px, then air, then more dirt
        sb.paint_rect(200, 0, 100, 160, "dirt")
        shoot(sb, 20.5, 80.5, 900.0, 0.0, 4.0, Penetrating(depth=25))
        step_until_hits(sb, 1)
        assert bullet_hits(sb) == [(200 + 15, 80)]


def test_penetration_leaves_the_terrain_it_passes_untouched():
    with armed(width=400) as sb:
        sb.paint_rect(100, 0, 30, 160, "rock")
        before = sb.terrain.material.copy()
        shoot(sb, 20.5, 80.5, 3000.0, 0.0, 0.0, Penetrating(depth=100))
        sb.step(10)
        assert (sb.terrain.material == before).all()
        assert bullet_hits(sb) == [] and not entities_with(sb, Bullet)  # through, and out of the world


def test_a_penetrator_that_also_bounces_bores_first():
    with armed(width=300, height=100) as sb:
        sb.paint_rect(100, 0, 5, 100, "dirt")
        sb.paint_rect(200, 0, 100, 100, "metal")
        bullet = shoot(sb, 20.5, 50.5, 1000.0, 0.0, 4.0, Penetrating(depth=5), Bouncing(bounces=1))
        for _ in range(30):
            sb.step()
            if bullet_bounces(sb):
                break
        assert bullet_bounces(sb) == [(200, 50)] and alive(sb, bullet)
        assert bullet_state(sb, bullet)[1].vx < 0


# --------------------------------------------------------------------- fuse
def test_a_fuse_bursts_the_bullet_where_it_is():
    with armed(width=300) as sb:
        bullet = shoot(sb, 20.5, 80.5, 60.0, 0.0, 8.0, Fuse(seconds=0.5))
        sb.step(29)
        assert alive(sb, bullet) and bullet_hits(sb) == []
        sb.step(1)  # 30 steps of 1/60 s
        assert not alive(sb, bullet)
        assert bullet_hits(sb) == [(math.floor(20.5 + 60.0 * 0.5), 80)]


def test_a_fused_bullet_still_bursts_on_a_hit_it_does_not_bounce_off():
    with armed(width=200) as sb:
        sb.paint_rect(100, 0, 100, 160, "dirt")
        shoot(sb, 20.5, 80.5, 2000.0, 0.0, 4.0, Fuse(seconds=10.0))
        step_until_hits(sb, 1, limit=10)
        assert bullet_hits(sb) == [(100, 80)]


# -------------------------------------------------------------------- split
def test_splitting_throws_bomblets_that_each_burst():
    with armed(width=300, height=200, gravity=980.0) as sb:
        sb.paint_rect(0, 150, 300, 50, "dirt")
        shoot(sb, 150.5, 100.5, 0.0, 800.0, 6.0, Splitting(parts=4, speed=300.0, radius=3.0, fan=2.0))
        step_until_hits(sb, 1)
        bomblets = entities_with(sb, Bullet, Velocity)
        assert len(bomblets) == 4
        speeds = [math.hypot(v.vx, v.vy) for _, (_, v) in bomblets]
        assert all(b.radius == 3.0 for _, (b, _) in bomblets)
        assert all(v.vy < 0 for _, (_, v) in bomblets)    # thrown upward in a fan
        assert len({round(v.vx, 6) for _, (_, v) in bomblets}) == 4
        assert max(speeds) < 300.0 + 1e-6
        step_until_hits(sb, 5, limit=200)
        assert not entities_with(sb, Bullet)


# ------------------------------------------------------------- the weapons
def test_grenade_bounces_and_bursts_after_its_two_second_fuse():
    with armed(grenade, width=400, height=200, gravity=980.0) as sb:
        sb.paint_rect(0, 150, 400, 50, "dirt")
        sb.paint_rect(300, 0, 100, 150, "rock")
        spawn_player(sb, 60, 140, FixedController(Intent(aim_x=200, aim_y=60, fire=True)))
        sb.step()
        (first, _), = entities_with(sb, Bullet)
        steps = 1
        while alive(sb, first):
            sb.step()
            steps += 1
            assert sb.census().balanced
        assert steps == round(grenade.FUSE * 60)
        assert len(bullet_bounces(sb)) >= 2           # off dirt and off rock alike
        assert {int(sb.terrain.material_grid()[y, x]) for x, y in bullet_bounces(sb)} >= \
            {sb.materials.resolve("dirt")}
        assert len(bullet_hits(sb)) == 1              # no burst before the fuse
        assert sb.census().destroyed > 0 or len(sb.pixels) > 0


def test_cluster_bomb_bursts_into_six_bomblets_that_each_explode():
    with armed(cluster_bomb, width=400, height=200, gravity=980.0, seed=2) as sb:
        sb.paint_rect(0, 150, 400, 50, "dirt")
        spawn_player(sb, 60, 140, ScriptedController(lambda step: Intent(aim_x=200, aim_y=150, fire=step == 0)))
        step_until_hits(sb, 1)
        bomblets = entities_with(sb, Bullet)
        assert len(bomblets) == cluster_bomb.BOMBLETS == 6
        assert all(b.radius == cluster_bomb.BOMBLET_RADIUS for _, (b,) in bomblets)
        step_until_hits(sb, 1 + 6, limit=300)
        assert len(bullet_hits(sb)) == 7 and not entities_with(sb, Bullet)
        assert (sb.terrain.material_grid()[150] == 0).sum() >= 6   # craters along the ground


def test_shotgun_blast_makes_several_craters():
    with armed(shotgun, width=400, seed=5) as sb:
        sb.paint_rect(360, 0, 40, 160, "dirt")
        spawn_player(sb, 20, 80, FixedController(Intent(aim_x=360, aim_y=80, fire=True)))
        sb.step(1)
        assert len(entities_with(sb, Bullet)) == shotgun.PELLETS
        step_until_hits(sb, shotgun.PELLETS)
        hits = bullet_hits(sb)[:shotgun.PELLETS]
        rows = sorted(y for _, y in hits)
        radius = shotgun.make()[0].radius
        separate = [rows[0]]
        for y in rows[1:]:
            if y - separate[-1] > 2 * radius:
                separate.append(y)
        assert len(separate) >= 2, f"pellets landed at rows {rows}: one crater only"
        for x, y in hits:  # every pellet carved where it hit
            assert not sb.terrain.is_solid(x, y)
        assert sb.census().balanced


def test_shotgun_magazine_and_reload():
    with armed(shotgun, width=400, height=400) as sb:
        player = spawn_player(sb, 200, 380, FixedController(Intent(aim_x=200, aim_y=-5000, fire=True)))
        shots = []
        for step in range(150):  # 2.5 s of the trigger held
            before = len(entities_with(sb, Bullet))
            sb.step()
            if len(entities_with(sb, Bullet)) > before:
                shots.append(step)
        weapon = active_weapon(sb, player)
        assert weapon.name == "shotgun"
        # Shells at t = 0 and 0.6 s, then a 1.5 s reload: the third shot comes at 2.1 s.
        assert shots[:3] == [0, 36, 126]


def test_the_shipped_weapons_are_data_only():
    everything = [physics_plugin, game_plugin]
    with Sandbox(64, 64, plugins=everything) as bare, Sandbox(64, 64, plugins=[*everything,
                                                                                *ALL_WEAPON_PLUGINS]) as armed_sb:
        assert armed_sb.systems == bare.systems  # no weapon brings a system of its own


def test_weapon_switching_cycles_through_every_shipped_weapon():
    with armed(*ALL_WEAPON_PLUGINS) as sb:
        player = spawn_player(sb, 100, 100, ScriptedController(lambda step: Intent(switch=1)))
        names = [active_weapon(sb, player).name]
        for _ in range(len(ALL_WEAPON_PLUGINS)):
            sb.step()
            names.append(active_weapon(sb, player).name)
    assert names == ["rifle", "shotgun", "penetrator", "bouncer", "grenade", "cluster bomb", "rifle"]


def test_the_demo_player_cycles_through_grenade_and_cluster_bomb():
    from pixel_terrain.demo.__main__ import demo_plugins

    with Sandbox(200, 120, gravity=0.0, plugins=demo_plugins()) as sb:
        player = spawn_player(sb, 100, 60, ScriptedController(lambda step: Intent(switch=1)))
        names = []
        for _ in range(len(ALL_WEAPON_PLUGINS)):
            sb.step()
            names.append(active_weapon(sb, player).name)
    assert "grenade" in names and "cluster bomb" in names


def test_only_the_weapon_in_hand_fires():
    with armed(rifle, shotgun, width=400, height=400) as sb:
        spawn_player(sb, 200, 380, FixedController(Intent(aim_x=200, aim_y=-5000, fire=True)))
        sb.step()
        assert len(entities_with(sb, Bullet)) == 1  # the rifle, not the shotgun's pellets


@pytest.mark.parametrize("trait, field", [
    (Bouncing(off=("unobtainium",)), "Bouncing.off"),
    (Bouncing(off=()), "Bouncing.off"),
    (Bouncing(restitution=1.5), "Bouncing.restitution"),
    (Bouncing(bounces=-1), "Bouncing.bounces"),
    (Penetrating(depth=-1), "Penetrating.depth"),
    (Fuse(seconds=math.nan), "Fuse.seconds"),
    (Splitting(parts=10_000), "Splitting.parts"),
    (Splitting(speed=-1.0), "Splitting.speed"),
])
def test_bad_trait_data_is_refused_and_registers_nothing(trait, field):
    with armed() as sb:
        with pytest.raises(ValueError, match=field.replace(".", r"\.")):
            register_weapon(sb, "broken", lambda: [Weapon(name="broken"), trait])
        register_weapon(sb, "broken", lambda: [Weapon(name="broken")])  # the name is still free


# -------------------------------------------- everything together, and saves
def test_all_shipped_plugins_build_an_unambiguous_schedule():
    with armed(*ALL_WEAPON_PLUGINS) as sb:
        order = build_schedule(sb._specs)  # rebuilt from the registered specs: raises on ambiguity
        assert [s.name for s in order] == list(sb.systems)
        # Blasts are carved, then push the players (a reaction), then the terrain settles.
        assert [s.name for s in order][-3:] == ["detonate", "knock_back_players", "settle"]


def test_the_schedule_of_every_shipped_plugin_together_is_unambiguous():
    from pixel_terrain.systems.materials import ALL_MATERIAL_PLUGINS

    everything = [physics_plugin, game_plugin, *ALL_WEAPON_PLUGINS, *ALL_MATERIAL_PLUGINS]
    orders = []
    for plugins in (everything, [physics_plugin, game_plugin, *reversed(ALL_WEAPON_PLUGINS),
                                 *ALL_MATERIAL_PLUGINS]):
        with Sandbox(64, 64, plugins=plugins) as sb:
            orders.append(sb.systems)
            assert [s.name for s in build_schedule(sb._specs)] == list(sb.systems)
    assert orders[0] == orders[1]


def test_every_shipped_weapon_fires_in_one_sandbox_and_the_ledger_balances():
    def script(step: int) -> Intent:
        return Intent(aim_x=300, aim_y=60 + step % 40, fire=True, switch=1 if step % 25 == 24 else 0)

    with armed(*ALL_WEAPON_PLUGINS, width=400, height=200, gravity=980.0, seed=3) as sb:
        sb.paint_rect(0, 150, 400, 50, "dirt")
        sb.paint_rect(320, 0, 20, 150, "metal")
        player = spawn_player(sb, 40, 140, ScriptedController(script))
        fired = set()
        for _ in range(6 * 25):
            fired.add(active_weapon(sb, player).name)
            sb.step()
            assert sb.census().balanced
        assert len(fired) == 6 and len(bullet_hits(sb)) > 6


def fill_the_air(sb: Sandbox) -> None:
    """Bullets of every kind in flight, mid-wall, mid-fuse and mid-bounce."""
    sb.paint_rect(0, 150, 400, 50, "dirt")
    sb.paint_rect(200, 60, 40, 90, "metal")
    shoot(sb, 20.5, 100.5, 300.0, 0.0, 6.0, Penetrating(depth=200))
    shoot(sb, 30.5, 40.5, 250.0, 300.0, 8.0, Bouncing(bounces=None, off=(EVERY_MATERIAL,), restitution=0.6),
          Fuse(seconds=1.2))
    shoot(sb, 60.5, 30.5, 150.0, -200.0, 10.0, Splitting(parts=6, speed=400.0, radius=4.0))
    shoot(sb, 100.5, 20.5, 600.0, 400.0, 5.0, Bouncing(bounces=3))


@pytest.mark.slow
def test_a_save_with_bullets_in_flight_continues_identically(tmp_path):
    with armed(*ALL_WEAPON_PLUGINS, width=400, height=200, gravity=980.0, seed=4) as sb:
        fill_the_air(sb)
        sb.step(20)
        assert len(entities_with(sb, Bullet)) >= 3
        path = tmp_path / "flight.save"
        sb.save(path)
        with Sandbox.load(path) as copy:
            assert_continue_alike(sb, copy, 150)
            assert bullet_hits(copy) == bullet_hits(sb) and len(bullet_hits(sb)) > 6


def test_the_scalar_kernels_fly_bullets_identically():
    hashes = []
    for kernels in ("vector", "scalar"):
        with armed(*ALL_WEAPON_PLUGINS, width=400, height=200, gravity=980.0, seed=4, kernels=kernels) as sb:
            fill_the_air(sb)
            sb.step(80)
            hashes.append((sb.state_hash(), list(bullet_hits(sb))))
    assert hashes[0] == hashes[1]


# ---------------------------------------------------- plugins from outside the repo
def test_a_data_only_weapon_from_outside_composes_with_every_shipped_weapon():
    def mortar(sandbox) -> None:  # a fused, bouncing cluster bomb: only data
        register_weapon(sandbox, "mortar", lambda: [
            Weapon(name="mortar", fire_interval=2.0, muzzle_speed=600.0, radius=20.0),
            Bouncing(bounces=2, off=(EVERY_MATERIAL,), restitution=0.7), Fuse(seconds=1.0),
            Splitting(parts=3, speed=300.0, radius=6.0)])

    with armed(*ALL_WEAPON_PLUGINS, mortar, width=600, height=200, gravity=980.0) as sb:
        sb.paint_rect(0, 150, 600, 50, "dirt")
        player = spawn_player(sb, 40, 140, FixedController(Intent(aim_x=200, aim_y=80, fire=True, switch=0)))
        with sb.world():
            from pixel_terrain.components import Arsenal
            esper.component_for_entity(player, Arsenal).active = len(ALL_WEAPON_PLUGINS)
        assert active_weapon(sb, player).name == "mortar"
        sb.step()
        step_until_hits(sb, 1, limit=120)
        assert len(entities_with(sb, Bullet)) >= 3     # the bomblets (and maybe the next mortar)


@dataclass(slots=True)
class Sticky:
    """Bullet trait of a test-only weapon whose plugin does the collision itself: the
    bullet stops dead in the first solid cell and stays there."""

    bullet_trait = True
    stuck: bool = False


@system(phase=Phase.COLLIDE, reads=("terrain", "bullets"), writes=("sticky_bullets",), in_sets=(BULLET_COLLISION,))
def stick_bullets(sb) -> None:
    for _, (trait, position, velocity) in esper.get_components(Sticky, Position, Velocity):
        if sb.terrain.is_solid(math.floor(position.x), math.floor(position.y)):
            trait.stuck = True
            velocity.vx = velocity.vy = 0.0


def sticky_plugin(sandbox) -> None:
    sandbox.register_component(Sticky, access="sticky_bullets")
    register_weapon(sandbox, "sticky", lambda: [Weapon(name="sticky", muzzle_speed=600.0), Sticky()],
                    takes_over_collision=(Sticky,))
    sandbox.add_system(stick_bullets)


def test_a_plugin_may_take_its_bullets_collision_over():
    with armed(sticky_plugin, *ALL_WEAPON_PLUGINS, width=300) as sb:
        sb.paint_rect(200, 0, 100, 160, "dirt")
        player = spawn_player(sb, 40, 80, FixedController(Intent(aim_x=300, aim_y=80, fire=True)))
        assert active_weapon(sb, player).name == "sticky"
        # Ordered against the toolkit through the chained set alone (it reads what collide_bullets writes).
        assert sb.systems.index("collide_bullets") < sb.systems.index("stick_bullets")
        sb.step(40)
        stuck = [t for _, (t, _) in entities_with(sb, Sticky, Bullet)]
        assert stuck and stuck[0].stuck and bullet_hits(sb) == []


def test_two_lambda_plugins_both_apply():
    calls = []
    with Sandbox(8, 8, plugins=[physics_plugin, lambda sb: calls.append(1), lambda sb: calls.append(2)]):
        pass
    assert calls == [1, 2]


# ----------------------------------------------------------------- properties
@pytest.mark.slow
@settings(max_examples=40, deadline=None)
@given(depth=st.integers(0, 30), speed=st.floats(200.0, 4000.0), angle=st.floats(-0.6, 0.6),
       walls=st.lists(st.tuples(st.integers(40, 280), st.integers(1, 12)), min_size=1, max_size=4))
def test_a_penetrator_bursts_in_the_solid_cell_after_depth_along_its_path(depth, speed, angle, walls):
    """Reference: the cells of each step's ray (bresenham_points, the seed's walk), the
    start cell of every step after the first dropped; the burst is solid cell ``depth``.
    (The corner-safe walk, the default, adds side cells to the path, not another rule.)"""
    from pixel_terrain.engine.kernels.raycast import bresenham_points

    with armed(width=320, height=160, traversal="bresenham") as sb:  # the reference walk
        for x, w in walls:
            sb.paint_rect(x, 0, w, 160, "rock")   # rock: strength 1, nothing carved by others
        grid = sb.terrain.material_grid().copy()
        bullet = shoot(sb, 10.5, 80.5, speed * math.cos(angle), speed * math.sin(angle), 0.0,
                       Penetrating(depth=depth))
        solid_cells: list[tuple[int, int]] = []
        first = True
        while alive(sb, bullet):
            position, velocity = bullet_state(sb, bullet)
            start = (math.floor(position.x), math.floor(position.y))
            # No gravity: where move_bullets puts it, by the same float operations.
            end = (math.floor(position.x + velocity.vx * sb.dt), math.floor(position.y + velocity.vy * sb.dt))
            _, _, xs, ys = bresenham_points(np.array([start[0]]), np.array([start[1]]),
                                            np.array([end[0]]), np.array([end[1]]))
            cells = list(zip(xs.tolist(), ys.tolist()))[0 if first else 1:]
            first = False
            solid_cells += [(x, y) for x, y in cells if 0 <= x < 320 and 0 <= y < 160 and grid[y, x]]
            sb.step()
        if len(solid_cells) > depth:
            assert bullet_hits(sb) == [solid_cells[depth]]
        else:
            assert bullet_hits(sb) == []  # bored through everything and left the world
        assert (sb.terrain.material_grid() == grid).all()


@pytest.mark.slow
@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**16), vx=st.floats(-3000, 3000), vy=st.floats(-3000, 3000),
       restitution=st.floats(0.0, 1.0))
def test_a_bullet_bouncing_off_everything_never_rests_inside_solid(seed, vx, vy, restitution):
    with Sandbox.generated(160, 100, seed=seed, gravity=980.0,
                           plugins=[physics_plugin, game_plugin]) as sb:
        free = np.flatnonzero(sb.terrain.material == 0)
        start = int(free[seed % len(free)])
        bullet = shoot(sb, start % 160 + 0.5, start // 160 + 0.5, vx, vy, 0.0,
                       Bouncing(bounces=None, off=(EVERY_MATERIAL,), restitution=restitution))
        for _ in range(60):
            sb.step()
            if not alive(sb, bullet):
                break  # left the world
            position, velocity = bullet_state(sb, bullet)
            assert math.isfinite(velocity.vx) and math.isfinite(velocity.vy)
            assert not sb.terrain.is_solid(math.floor(position.x), math.floor(position.y))
        assert bullet_hits(sb) == []


def test_a_collision_plugin_applied_before_the_game_layer_still_composes():
    with Sandbox(64, 64, plugins=[physics_plugin, sticky_plugin, game_plugin, *ALL_WEAPON_PLUGINS]) as sb:
        assert {"stick_bullets", "collide_bullets"} <= set(sb.systems)


@pytest.mark.parametrize("traversal", ["corner-safe", "bresenham"])
def test_bullets_walk_the_sandboxs_ray_traversal(traversal):
    """A 1-px 45° line stops a bullet under the corner-safe walk; the seed's walk slips
    between its corners, as moving pixels do."""
    with armed(width=160, height=160, traversal=traversal) as sb:
        for x in range(0, 102):
            sb.paint_rect(x, 101 - x, 1, 1, "metal")
        shoot(sb, 20.5, 20.5, 600.0, 600.0, 0.0)
        sb.step(20)
        if traversal == "corner-safe":
            (hx, hy), = bullet_hits(sb)
            assert hx + hy == 101
        else:
            assert bullet_hits(sb) == []
