"""Pinned state hashes of a blast-and-spray run and a game with weapon plugins (beside
the pins of tests/test_state_hashes.py): a move of code (the Sandbox split, the plugin
host, the undo) changes no simulation result.  (A scene's hash covers its plugin config,
which holds the scene file's absolute path, so scene pins would hold on one checkout
only.)  A deliberate change of a physical rule changes these on purpose: re-pin them in
the same commit and say why."""

from __future__ import annotations

import esper
import pytest

from pixel_terrain.components import Intent
from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.systems.game import game_plugin, spawn_player
from pixel_terrain.systems.weapons import cluster_bomb, grenade


def _blast_and_spray() -> Sandbox:
    sb = Sandbox.generated(200, 120, seed=3, kernels="vector")
    sb.explode(100, 60, 20)
    sb.spray(50, 10, 100, -50, 300, "sand", 0.3)
    sb.step(30)
    return sb


def _game_with_weapons() -> Sandbox:
    sb = Sandbox.generated(160, 100, seed=5, kernels="vector",
                           plugins=[physics_plugin, game_plugin, grenade, cluster_bomb])
    player = spawn_player(sb, 40, 10)
    sb.step(5)
    with sb.world():
        esper.component_for_entity(player, Intent).fire = True
    sb.step(40)
    return sb


# Re-pinned when strength became hardness and debris an ejecta curtain (engine.kernels.carve),
# and "game with weapons" again when players learned to climb: the Player component's climb,
# footprint and knockback fields (covered by the hash), the narrowed footprint and the blast push;
# both when bounces moved to the time of impact (contact="impact", in the hash's header too).
# Re-pinned for structural support (engine.kernels.support): materials gained ``bearing``,
# rock's rubble a repose, and what a blast leaves unsupported falls.
CASES = {
    "blast and spray": (_blast_and_spray, "379aacfac21c22ef6223e36a3bcbd0ad"),
    # with the Weapon and Intent fields this branch added (the simulation is main's)
    "game with weapons": (_game_with_weapons, "c4eb4c8d36feb546363af4178f8281e2"),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_the_state_hash_of_a_pinned_scenario_is_unchanged(name):
    build, digest = CASES[name]
    with build() as sb:
        assert sb.state_hash() == digest
