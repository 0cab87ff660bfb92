"""Entity order after a load: a loaded game visits its entities in the same order as the
game it was saved from, so simultaneous hits resolve alike (regressions found by the
full-game state machine in test_state_machine.py)."""

from __future__ import annotations

import esper

from pixel_terrain.components import Bullet, Controlled, Intent
from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.systems.game import FixedController, entities_with, fire_bullet, game_plugin, spawn_player

W, H = 64, 48


# ------------------------------------------- regressions: entity order after a load
def test_a_loaded_game_resolves_simultaneous_bullet_hits_in_the_same_order(tmp_path):
    """Nine bullets (entities 1..9) are fired and all but 7 and 8 removed: the original
    Bullet set keeps its grown 32-slot table (7 before 8), the loaded copy's fresh 8-slot
    table holds 8 in slot 0 and 7 in slot 7.  Both bullets land in the same step, and their
    explosions must be queued in the same order in both (systems query entities sorted by
    id, ``engine.ecs.queries``; iterating esper's sets directly made the copy diverge)."""
    with Sandbox(W, H, plugins=[physics_plugin, game_plugin]) as sb:
        sb.paint_rect(0, 40, W, 8, "dirt")
        with sb.world():
            bullets = [fire_bullet(sb, 4.5 + 6 * k, 30.0, 0.0, 0.0, 4.0) for k in range(9)]
            for entity in bullets:
                if entity not in (7, 8):
                    esper.delete_entity(entity, immediate=True)
        path = tmp_path / "two-bullets.save"
        sb.save(path)
        with Sandbox.load(path) as copy:
            assert copy.state_hash() == sb.state_hash()
            for k in range(12):
                sb.step()
                copy.step()
                assert copy.state_hash() == sb.state_hash(), (
                    f"diverged after {k + 1} steps: hits {sb.resource('bullet_hits')} vs "
                    f"{copy.resource('bullet_hits')}")


SHOTGUN_RANGE = [(223, 0, 4, 36), (143, 64, 1, 26), (161, 56, 2, 29), (209, 86, 8, 15), (108, 15, 3, 30),
                 (233, 43, 6, 35)]


def test_a_loaded_shotgun_fight_continues_identically(tmp_path):
    """The same order dependence in play: a shotgun fired at a wall, saved with four
    pellets in flight (entities 11, 12, 15 and 17 at step 42 under the hardness crater;
    12, 13, 15 and 16 at step 43 when it was found; seven since structural support drops
    what the blasts cut free); with esper's set order the loaded copy queued the pellets'
    explosions in another order on the very next step."""
    from pixel_terrain.systems.weapons import shotgun

    def build() -> tuple[Sandbox, Intent]:
        # The regression's own rules (the defaults it was found under): 2×2 debris blocks, radius-3 normals.
        sb = Sandbox(256, 128, seed=22, destruction_resolution=2, normal_radius=3,
                     plugins=[physics_plugin, game_plugin, shotgun])
        sb.paint_rect(0, 110, 256, 18, "dirt")
        for rect in SHOTGUN_RANGE:
            sb.paint_rect(*rect, "dirt")
        intent = Intent(aim_x=220.5, aim_y=74.5, fire=True)
        spawn_player(sb, 48.0, 60.0, FixedController(intent))
        return sb, intent

    sb, intent = build()
    with sb:
        sb.step(42)
        assert len(entities_with(sb, Bullet)) == 7
        path = tmp_path / "shotgun.save"
        sb.save(path)
        with Sandbox.load(path) as copy:
            with copy.world():
                esper.add_component(1, Controlled(FixedController(intent)))
            assert copy.state_hash() == sb.state_hash()
            for k in range(10):
                sb.step()
                copy.step()
                assert copy.state_hash() == sb.state_hash(), (
                    f"diverged after {k + 1} steps: hits {sb.resource('bullet_hits')[-4:]} vs "
                    f"{copy.resource('bullet_hits')[-4:]}")
