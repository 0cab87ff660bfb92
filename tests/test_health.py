"""The health plugin: blasts hurt players by distance, a player at 0 is out, health persists."""

from __future__ import annotations

import math

import pytest

from pixel_terrain.components import Player, Position
from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.systems.game import FixedController, entities_with, game_plugin, spawn_player
from pixel_terrain.systems.health import (PLAYER_OUT, Health, add_health, alive_players, blast_damage, health_of,
                                          health_plugin, hud_text, players_out)

PLUGINS = [physics_plugin, game_plugin, health_plugin]
GROUND = 150


def arena(width: int = 400) -> Sandbox:
    sb = Sandbox(width, 200, plugins=PLUGINS)
    sb.paint_rect(0, GROUND, width, 50, "metal")  # metal: blasts do not carve it, so players stay put
    return sb


def standing_player(sb: Sandbox, x: float) -> int:
    return spawn_player(sb, x, GROUND - 8, FixedController())


def hp(sb: Sandbox, entity: int) -> float:
    health = health_of(sb, entity)
    assert health is not None
    return health.hp


def test_players_get_default_health_on_their_first_step():
    with arena() as sb:
        entity = standing_player(sb, 100)
        assert health_of(sb, entity) is None
        sb.step()
        assert hp(sb, entity) == 100.0 and alive_players(sb) == [entity]
        assert hud_text(sb) == "health: P1 100"


def test_blast_damage_falls_with_distance_to_zero_at_the_reach():
    with arena(800) as sb:
        radius = 40.0
        near, mid, far, beyond = (standing_player(sb, x) for x in (100, 300, 500, 700))
        sb.step()
        # Blasts level with the box centres, each at its own distance from the box's near side.
        offsets = {near: 0.0, mid: 20.0, far: 45.0, beyond: 61.0}  # reach = 1.5 * 40 = 60 px
        for entity, gap in offsets.items():
            (_, (player, position)), = [e for e in entities_with(sb, Player, Position) if e[0] == entity]
            sb.explode(position.x - player.width / 2 - gap, position.y, radius)
        sb.step()
        taken = {entity: 100.0 - hp(sb, entity) for entity in offsets}
        assert taken[near] == pytest.approx(40.0)                     # 1 hp per px of radius, at the centre
        assert taken[near] > taken[mid] > taken[far] > 0.0
        assert taken[mid] == pytest.approx(40.0 * (1 - 20 / 60))
        assert taken[far] == pytest.approx(40.0 * (1 - 45 / 60))
        assert taken[beyond] == 0.0


def test_player_at_zero_is_out_and_the_game_goes_on():
    with arena() as sb:
        first, second = standing_player(sb, 100), standing_player(sb, 300)
        sb.step()
        add_health(sb, first, Health(hp=30.0))
        (_, (player, position)), = [e for e in entities_with(sb, Player, Position) if e[0] == first]
        sb.explode(position.x, position.y, 40.0)   # 40 hp at the centre: more than it has
        sb.step()
        assert alive_players(sb) == [second]
        assert players_out(sb) == [first]
        assert health_of(sb, first) is None
        assert [e["entity"] for e in sb.events.emitted(PLAYER_OUT)] == [first]
        # Its weapons went with it; the other player and every system carry on.
        assert hud_text(sb) == "health: P1 out  P2 100"
        sb.step(30)
        assert alive_players(sb) == [second] and sb.census().balanced


def test_health_is_saved_loaded_and_hashed(tmp_path):
    with arena() as sb:
        first, second = standing_player(sb, 100), standing_player(sb, 300)
        sb.step()
        add_health(sb, second, Health(hp=55.0, max_hp=80.0))
        sb.explode(100, GROUND - 8, 20.0)
        sb.step()
        path = tmp_path / "duel.save"
        sb.save(path)
        with Sandbox.load(path, plugins=PLUGINS) as copy:
            assert copy.state_hash() == sb.state_hash()
            assert hp(copy, first) == hp(sb, first) < 100.0
            assert health_of(copy, second) == Health(hp=55.0, max_hp=80.0)


def test_damage_is_deterministic():
    def run() -> str:
        with arena() as sb:
            standing_player(sb, 100)
            standing_player(sb, 160)
            sb.step()
            sb.queue_explosion(130, GROUND - 4, 30.0)
            sb.step(5)
            return sb.state_hash()
    assert run() == run()


def test_pure_damage_rule_matches_the_formula():
    player, position = Player(), Position(100.0, 50.0)
    health = Health(blast_damage=2.0, blast_reach=2.0)
    assert blast_damage(health, player, position, 100.0, 50.0, 10.0) == 20.0            # inside the box
    assert blast_damage(health, player, position, 100.0 + 7.5 + 10.0, 50.0, 10.0) == pytest.approx(10.0)
    assert blast_damage(health, player, position, 100.0 + 7.5 + 20.0, 50.0, 10.0) == 0.0


@pytest.mark.parametrize("field, value", [("hp", -1.0), ("hp", 101.0), ("max_hp", 0.0), ("max_hp", float("nan")),
                                          ("blast_damage", -0.5), ("blast_reach", 0.0), ("hp", "full")])
def test_health_rejects_bad_fields_naming_them(field, value):
    with pytest.raises(ValueError, match=f"Health.{field} must be"):
        Health(**{field: value})


def test_add_health_rejects_a_non_player():
    with arena() as sb:
        with pytest.raises(ValueError, match="entity must be a player"):
            add_health(sb, 999)


def test_a_failed_step_undoes_damage_knockback_and_a_knock_out():
    from pixel_terrain.components import Velocity
    from pixel_terrain.engine import Phase, StepError, system

    @system(phase=Phase.RENDER, reads=("health",))
    def fail_after_the_blast(sb: Sandbox) -> None:
        if sb.events.emitted("explosion"):
            raise RuntimeError("boom")

    with Sandbox(400, 200, plugins=[*PLUGINS, lambda sb: sb.add_system(fail_after_the_blast)]) as sb:
        sb.paint_rect(0, GROUND, 400, 50, "metal")
        first, second = standing_player(sb, 100), standing_player(sb, 300)
        sb.step()
        add_health(sb, first, Health(hp=10.0))
        (_, (player, position)), = [e for e in entities_with(sb, Player, Position) if e[0] == second]
        sb.queue_explosion(position.x, position.y, 30.0)        # hurts and pushes the second
        sb.queue_explosion(100, GROUND - 8, 30.0)                # knocks the first out
        before = sb.state_hash()
        (_, (velocity,)), = [e for e in entities_with(sb, Velocity) if e[0] == second]
        speed_before = (velocity.vx, velocity.vy)
        with pytest.raises(StepError, match="fail_after_the_blast"):
            sb.step()
        assert sb.state_hash() == before
        assert alive_players(sb) == [first, second] and players_out(sb) == []
        assert hp(sb, first) == 10.0 and hp(sb, second) == 100.0
        (_, (velocity,)), = [e for e in entities_with(sb, Velocity) if e[0] == second]
        assert (velocity.vx, velocity.vy) == speed_before


def test_a_two_player_duel_is_the_game_plugin_plus_health():
    """One player fires the rifle at the other until it is out; the shooter stays in."""
    from pixel_terrain.components import Intent

    class AimAt:
        """Fires every 20 steps at the target's feet."""

        def __init__(self, target: int) -> None:
            self.target = target

        def intent(self, sb: Sandbox, entity: int) -> Intent:
            import esper
            position = esper.try_component(self.target, Position)
            if position is None:
                return Intent()
            return Intent(aim_x=position.x, aim_y=position.y + 8, fire=sb.clock.steps % 20 == 0)

    with Sandbox(800, 200, seed=3, plugins=PLUGINS) as sb:
        sb.paint_rect(0, GROUND, 800, 50, "rock")
        sb.paint_rect(60, GROUND - 60, 80, 60, "metal")          # the shooter's tower, looking down
        sb.paint_rect(270, GROUND - 100, 10, 100, "metal")       # a wall the target is pushed against
        target = standing_player(sb, 260)
        shooter = spawn_player(sb, 132, GROUND - 68, AimAt(target))  # at the tower's edge
        for _ in range(300):
            sb.step()
            if target in players_out(sb):
                break
        assert players_out(sb) == [target] and alive_players(sb) == [shooter]
        assert hp(sb, shooter) == 100.0   # its blasts land far below it: out of reach
        sb.step(40)                       # the shooter aims at nobody now; nothing breaks
        assert sb.census().balanced


def test_a_bullet_bursts_on_the_player_it_flies_into_but_not_on_its_shooter():
    from pixel_terrain.components import Bullet
    from pixel_terrain.systems.game import fire_bullet
    from pixel_terrain.systems.projectiles import bullet_hits

    with arena(600) as sb:
        shooter, target = standing_player(sb, 100), standing_player(sb, 400)
        sb.step()
        (_, (_, at)), = [e for e in entities_with(sb, Player, Position) if e[0] == target]
        at = Position(at.x, at.y)  # where it was hit (the blast then pushes it)
        with sb.world():
            # From inside the shooter's own box, level, fast: it must pass the shooter and stop at the target.
            fire_bullet(sb, 100.0, at.y, 3000.0, 0.0, 20.0, shooter)
        for _ in range(10):
            sb.step()
        assert not entities_with(sb, Bullet)
        (hit_x, hit_y), = bullet_hits(sb)
        assert hit_x == math.floor(at.x - 7.5) and at.y - 7.5 <= hit_y < at.y + 7.5  # the box's near side
        # A radius-20 burst on the near side of the box in cells, at most a pixel from the
        # side of the box of the player's position: 20 hp, less under 1/30 of it.
        assert 80.0 <= hp(sb, target) <= 80.0 + 20.0 / 30.0
        assert hp(sb, shooter) == 100.0


def test_terrain_in_front_of_a_player_takes_the_bullet_first():
    from pixel_terrain.systems.game import fire_bullet
    from pixel_terrain.systems.projectiles import bullet_hits

    with arena(600) as sb:
        sb.paint_rect(300, GROUND - 40, 6, 40, "metal")
        shooter, target = standing_player(sb, 100), standing_player(sb, 400)
        sb.step()
        (_, (_, at)), = [e for e in entities_with(sb, Player, Position) if e[0] == target]
        with sb.world():
            fire_bullet(sb, 100.0, at.y, 3000.0, 0.0, 20.0, shooter)
        sb.step(10)
        (hit_x, _), = bullet_hits(sb)
        assert hit_x == 300 and hp(sb, target) == 100.0


def test_health_and_the_toolkit_player_hits_share_one_bullet_rule():
    """Bullets hitting players is one system: the health plugin and
    ``player_hits_plugin`` together register it once, and a shot bursts once."""
    from pixel_terrain.systems.game import fire_bullet
    from pixel_terrain.systems.projectiles import bullet_hits, hit_players, player_hits_plugin

    with Sandbox(600, 200, plugins=[*PLUGINS, player_hits_plugin]) as sb:
        sb.paint_rect(0, GROUND, 600, 50, "metal")
        shooter, target = standing_player(sb, 100), standing_player(sb, 400)
        sb.step()
        assert sb.systems.count(hit_players.__name__) == 1
        (_, (_, at)), = [e for e in entities_with(sb, Player, Position) if e[0] == target]
        with sb.world():
            fire_bullet(sb, 100.0, at.y, 3000.0, 0.0, 20.0, shooter)
        sb.step(10)
        assert len(bullet_hits(sb)) == 1 and 80.0 <= hp(sb, target) <= 80.0 + 20.0 / 30.0
