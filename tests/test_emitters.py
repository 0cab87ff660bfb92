"""Emitters: a spout buried by its own pile stops pouring instead of piling matter up inside solid."""

from __future__ import annotations

import esper
import pytest
import numpy as np

from pixel_terrain.engine import Sandbox
from pixel_terrain.systems.emitters import Emitter, emitters_plugin
from pixel_terrain.engine.physics import physics_plugin
from helpers import ledger_balances


def test_an_emitter_inside_solid_creates_nothing_and_the_ledger_balances():
    with Sandbox(32, 32, plugins=(physics_plugin, emitters_plugin)) as sb:
        sb.paint_rect(0, 0, 32, 32, "rock")
        with sb.world():
            esper.create_entity(Emitter(x=4, y=4, width=8, height=8, rate=600, material="sand"))
        created = sb.census().created
        sb.step(10)
        assert sb.census().created == created
        assert len(sb.pixels) == 0
        assert ledger_balances(sb)


def test_an_emitter_pours_only_where_its_area_is_air():
    with Sandbox(64, 64, plugins=(physics_plugin, emitters_plugin)) as sb:
        sb.paint_rect(0, 8, 64, 56, "rock")           # the lower half of the spout is buried
        with sb.world():
            esper.create_entity(Emitter(x=0, y=0, width=64, height=16, rate=6000, material="sand"))
        sb.step(1)
        assert len(sb.pixels) > 0
        assert (np.floor(sb.pixels.y) < 8).all()        # every new pixel started in the air
        assert ledger_balances(sb)


def test_a_spout_that_buries_itself_stops_and_nothing_waits_inside_solid():
    # A pour into a closed box fills it to the spout; from then on the spout is clogged.
    with Sandbox(24, 24, settle=False, plugins=(physics_plugin, emitters_plugin)) as sb:
        sb.paint_rect(0, 0, 24, 24, "metal")
        sb.paint_rect(4, 4, 16, 16, "air")
        with sb.world():
            esper.create_entity(Emitter(x=4, y=4, width=16, height=2, rate=600, material="sand"))
        sb.step(150)
        moving_before = len(sb.pixels)
        created_before = sb.census().created
        sb.step(60)
        assert sb.census().created == created_before     # the full box takes nothing more
        assert len(sb.pixels) <= moving_before
        assert ledger_balances(sb)


def test_the_emitter_orders_itself_by_sets_after_every_other_firing_system():
    """``emit`` names sets, never another plugin's system, and still runs after everything
    that moves and every other member of ``firing`` (the game plugin's set)."""
    from pixel_terrain.engine.ecs.schedule import FIRING, MOVEMENT
    from pixel_terrain.systems.emitters import emit
    from pixel_terrain.systems.game import game_plugin

    assert set(emit.spec.after) == {MOVEMENT, FIRING}
    with Sandbox(32, 24, plugins=[physics_plugin, game_plugin, emitters_plugin]) as sb:
        order = list(sb.systems)
        for earlier in ("integrate", "move_players", "move_bullets", "fire_weapons", "fire_sprayers"):
            assert order.index(earlier) < order.index("emit"), earlier
    with Sandbox(32, 24, plugins=[physics_plugin, emitters_plugin]) as sb:  # no game: still after integrate
        assert sb.systems.index("integrate") < sb.systems.index("emit")


def test_an_unclogged_spout_buried_deep_pours_pixels_that_park_and_wait_for_nothing():
    # Clogging off: a spout deep inside a pile still pours; its pixels find no air within
    # the search's reach, park, and cost no search until the pile near them changes.
    from pixel_terrain.engine.kernels import deposit

    with Sandbox(160, 160, plugins=(physics_plugin,)) as sb:
        sb.use(emitters_plugin, clog=False)
        sb.paint_rect(0, 40, 160, 120, "sand")
        sb.terrain.set_loose(sb.terrain.material != 0)  # a pile: deposited, loose sand
        with sb.world():
            esper.create_entity(Emitter(x=60, y=100, width=20, height=10, rate=1200, material="sand"))
        sb.step(10)
        assert len(sb.pixels) > 0 and (sb.pixels.parked != 0).all()
        assert ledger_balances(sb)
        poured = len(sb.pixels)
        with sb.world():
            for _, emitter in esper.get_component(Emitter):
                emitter.active = False
        deposit.WORK.reset()
        sb.step(5)
        assert len(sb.pixels) == poured and deposit.WORK.cells == 0
        sb.paint_rect(50, 40, 40, 58, "air")  # opened down to just above the spout
        sb.step(30)
        assert len(sb.pixels) == 0        # out, down and deposited
        assert ledger_balances(sb)


def test_clog_must_be_a_bool():
    with Sandbox(16, 16, plugins=(physics_plugin,)) as sb:
        with pytest.raises(ValueError, match="clog must be True or False"):
            sb.use(emitters_plugin, clog="no")
