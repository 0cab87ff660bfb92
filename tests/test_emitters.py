"""Emitters: a spout buried by its own pile stops pouring instead of piling matter up inside solid."""

from __future__ import annotations

import esper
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
