"""The plugin and player API's seams: implied physics, plugin names and provenance,
file plugins, checked traits, the cell index, attaching controllers."""

from __future__ import annotations

import numpy as np
import pytest

from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.systems.materials import rubber


# ------------------------------------------------------------- implied physics
def test_a_world_whose_plugins_schedule_no_physics_gets_the_core_physics(tmp_path):
    with Sandbox(32, 32, plugins=[rubber]) as sb:
        assert {"integrate", "raycast_collide", "stick_or_bounce", "detonate"} <= set(sb.systems)
        sb.paint_rect(0, 24, 32, 8, "dirt")
        sb.spray(16, 4, 0, 0, 5, "rubber")
        sb.queue_explosion(8, 26, 3)
        before = sb.terrain.solid_count()
        sb.step(30)
        assert sb.pixels.column("y").max() > 8            # the sprayed pixels fell
        assert sb.terrain.material.reshape(32, 32)[26, 8] == 0   # the queued blast carved
        assert sb.terrain.solid_count() != before
        sb.save(tmp_path / "w.save")
        with Sandbox.load(tmp_path / "w.save", plugins=[rubber]) as copy:
            assert copy.systems == sb.systems and copy.state_hash() == sb.state_hash()


def test_physics_is_not_added_twice_nor_to_a_bare_world():
    with Sandbox(8, 8) as default, Sandbox(8, 8, plugins=[physics_plugin, rubber]) as given:
        assert default.systems == given.systems
        assert default.plugins == ("physics",)
    with Sandbox(8, 8, plugins=[]) as bare:                # explicitly empty: nothing scheduled
        assert bare.systems == ()
