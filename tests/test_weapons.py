"""The shipped weapons (systems/weapons/) and a weapon plugin defined right here."""

from __future__ import annotations

import math
from dataclasses import dataclass

import esper

from pixel_terrain.components import Bouncing, Bullet, Intent, Penetrating, Position, Weapon
from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.schedule import Phase, system
from pixel_terrain.systems.game import (FixedController, active_weapon, entities_with, fire_bullet, game_plugin,
                          register_weapon, spawn_player)
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.systems.weapons import ALL_WEAPON_PLUGINS, bouncer, penetrator, rifle, shotgun


def armed(*weapons, **options) -> Sandbox:
    options.setdefault("gravity", 0.0)
    options.setdefault("destruction_resolution", 1)
    return Sandbox(options.pop("width", 300), options.pop("height", 160),
                   plugins=[physics_plugin, game_plugin, *weapons], **options)


def step_until_hits(sb: Sandbox, count: int, limit: int = 120) -> None:
    for _ in range(limit):
        sb.step()
        assert sb.census().balanced
        if len(sb.bullet_hits) >= count:
            return


def test_shotgun_blast_makes_several_craters():
    with armed(shotgun, width=400, seed=5) as sb:
        sb.paint_rect(360, 0, 40, 160, "dirt")
        spawn_player(sb, 20, 80, FixedController(Intent(aim_x=360, aim_y=80, fire=True)))
        sb.step(1)
        assert len(entities_with(sb, Bullet)) == shotgun.PELLETS
        step_until_hits(sb, shotgun.PELLETS)
        assert len(sb.bullet_hits) == shotgun.PELLETS
        rows = sorted(y for _, y in sb.bullet_hits)
        radius = shotgun.make()[0].radius
        separate = [rows[0]]
        for y in rows[1:]:
            if y - separate[-1] > 2 * radius:
                separate.append(y)
        assert len(separate) >= 2, f"pellets landed at rows {rows}: one crater only"
        for x, y in sb.bullet_hits:  # every pellet carved where it hit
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


def test_penetrating_bullet_explodes_n_pixels_deep():
    with armed(penetrator, width=400) as sb:
        sb.paint_rect(100, 0, 200, 160, "dirt")
        with sb.world():
            bullet = fire_bullet(sb, 20.5, 80.5, 2000.0, 0.0, radius=4.0)
            esper.add_component(bullet, Penetrating(depth=25))
        step_until_hits(sb, 1)
        assert sb.bullet_hits == [(100 + 25, 80)]
        assert sb.census().balanced


def test_penetration_is_spent_across_steps_and_gaps():
    with armed(penetrator, width=400) as sb:
        sb.paint_rect(100, 0, 10, 160, "dirt")    # 10 px, then air, then more dirt
        sb.paint_rect(200, 0, 100, 160, "dirt")
        with sb.world():
            bullet = fire_bullet(sb, 20.5, 80.5, 900.0, 0.0, radius=4.0)
            esper.add_component(bullet, Penetrating(depth=25))
        step_until_hits(sb, 1)
        assert sb.bullet_hits == [(200 + 15, 80)]


def test_bouncing_bullet_reflects_off_metal_and_explodes_on_dirt():
    with armed(bouncer, width=300, height=200) as sb:
        sb.paint_rect(0, 150, 300, 50, "metal")   # a metal floor
        sb.paint_rect(250, 0, 50, 150, "dirt")    # a dirt wall to the right
        with sb.world():
            bullet = fire_bullet(sb, 50.5, 50.5, 1000.0, 1000.0, radius=6.0)
            esper.add_component(bullet, Bouncing(bounces=3))
        step_until_hits(sb, 1)
        assert len(sb.bullet_bounces) == 1
        bx, by = sb.bullet_bounces[0]
        assert sb.terrain.material_grid()[by, bx] == sb.materials.resolve("metal")
        (hx, hy), = sb.bullet_hits
        assert hx == 250 and hy < 150  # went up again after the floor, then hit the wall
        assert sb.census().balanced


def test_bouncing_bullet_explodes_on_metal_after_its_last_bounce():
    with armed(bouncer, width=200, height=200) as sb:
        sb.paint_rect(0, 0, 10, 200, "metal")
        sb.paint_rect(190, 0, 10, 200, "metal")
        with sb.world():
            bullet = fire_bullet(sb, 100.5, 100.5, 3000.0, 0.0, radius=5.0)
            esper.add_component(bullet, Bouncing(bounces=4))
        step_until_hits(sb, 1, limit=300)
        assert len(sb.bullet_bounces) == 4
        (hx, _), = sb.bullet_hits
        assert hx in (9, 190)
        assert sb.terrain.solid_count() == 20 * 200  # metal is indestructible


def test_weapon_switching_cycles_through_every_shipped_weapon():
    names = []

    def switch_each_step(step: int) -> Intent:
        return Intent(switch=1)

    from pixel_terrain.systems.game import ScriptedController
    with armed(*ALL_WEAPON_PLUGINS) as sb:
        player = spawn_player(sb, 100, 100, ScriptedController(switch_each_step))
        names.append(active_weapon(sb, player).name)
        for _ in range(len(ALL_WEAPON_PLUGINS)):
            sb.step()
            names.append(active_weapon(sb, player).name)
    assert names == ["rifle", "shotgun", "penetrator", "bouncer", "rifle"]


def test_only_the_weapon_in_hand_fires():
    with armed(rifle, shotgun, width=400, height=400) as sb:
        spawn_player(sb, 200, 380, FixedController(Intent(aim_x=200, aim_y=-5000, fire=True)))
        sb.step()
        assert len(entities_with(sb, Bullet)) == 1  # the rifle, not the shotgun's pellets


# ---------------------------------------------------- a plugin from outside the repo
@dataclass(slots=True)
class Splitting:
    """Bullet trait of a test-only weapon: on its first hit it splits into ``parts``."""

    bullet_trait = True
    parts: int = 3


@system(phase=Phase.COLLIDE, reads=("terrain",), writes=("splitting_bullets", "explosions"),
        after=("collide_bullets",))
def collide_splitting(sb) -> None:
    for entity, (bullet, trait, position) in esper.get_components(Bullet, Splitting, Position):
        x, y = math.floor(position.x), math.floor(position.y)
        if sb.terrain.is_solid(x, y):
            for k in range(trait.parts):
                sb.explosions.append((x + 0.5, y + 0.5 - 10 * k, bullet.radius, bullet.debris_speed))
                sb.bullet_hits.append((x, y - 10 * k))
            esper.delete_entity(entity, immediate=True)


def splitter_plugin(sandbox) -> None:
    register_weapon(sandbox, "splitter",
                    lambda: [Weapon(name="splitter", radius=5.0, muzzle_speed=600.0), Splitting(parts=3)],
                    takes_over_collision=(Splitting,))
    sandbox.add_system(collide_splitting)


def test_a_weapon_plugin_defined_outside_the_engine_works_like_the_shipped_ones():
    with armed(splitter_plugin, width=300) as sb:
        assert "collide_splitting" in sb.systems and "Splitting" in sb.components
        sb.paint_rect(200, 0, 100, 160, "dirt")
        player = spawn_player(sb, 40, 80, FixedController(Intent(aim_x=300, aim_y=80, fire=True)))
        assert active_weapon(sb, player).name == "splitter"
        step_until_hits(sb, 3)
        assert len(sb.bullet_hits) == 3 and len({y for _, y in sb.bullet_hits}) == 3
        assert sb.census().balanced


def test_all_shipped_plugins_build_an_unambiguous_schedule():
    from pixel_terrain.engine.schedule import build_schedule
    with armed(*ALL_WEAPON_PLUGINS) as sb:
        order = build_schedule(sb._specs)  # rebuilt from the registered specs: raises on ambiguity
        assert [s.name for s in order] == list(sb.systems)
        assert [s.name for s in order][-2:] == ["detonate", "settle"]


def test_the_schedule_of_every_shipped_plugin_together_is_unambiguous():
    from pixel_terrain.engine.schedule import build_schedule
    from pixel_terrain.systems.materials import ALL_MATERIAL_PLUGINS

    everything = [physics_plugin, game_plugin, *ALL_WEAPON_PLUGINS, *ALL_MATERIAL_PLUGINS]
    orders = []
    for plugins in (everything, [physics_plugin, game_plugin, *reversed(ALL_WEAPON_PLUGINS),
                                 *ALL_MATERIAL_PLUGINS]):
        with Sandbox(64, 64, plugins=plugins) as sb:
            orders.append(sb.systems)
            assert [s.name for s in build_schedule(sb._specs)] == list(sb.systems)
    # Registration order of independent plugins does not change which systems run.
    assert sorted(orders[0]) == sorted(orders[1])


def test_two_lambda_plugins_both_apply():
    calls = []
    with Sandbox(8, 8, plugins=[physics_plugin, lambda sb: calls.append(1), lambda sb: calls.append(2)]):
        pass
    assert calls == [1, 2]
