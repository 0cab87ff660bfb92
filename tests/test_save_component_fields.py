"""Saves and component fields: a save from before a component gained a field loads with
that field's default; a field the component does not have, or one without a default
missing, is refused."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest

from pixel_terrain.components import Player
from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.io.persist import SaveError, read_bytes
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.systems.game import FixedController, entities_with, game_plugin, spawn_player

PLUGINS = [physics_plugin, game_plugin]


def _saved_with_edit(tmp_path: Path, kind: str, edit) -> Path:
    with Sandbox(60, 40, seed=2, plugins=PLUGINS) as sb:
        sb.paint_rect(0, 30, 60, 10, "dirt")
        spawn_player(sb, 30, 20, FixedController(), player=Player(step_up=2, max_slope=30.0))
        sb.step(3)
        sb.save(tmp_path / "good.save")
    header, arrays = read_bytes((tmp_path / "good.save").read_bytes(), "good")
    edited = 0
    for _, components in header["entities"]:
        for name, fields in components:
            if name == kind:
                edit(fields)
                edited += 1
    assert edited == 1
    buffer = io.BytesIO()
    np.savez_compressed(buffer, header=np.frombuffer(json.dumps(header).encode(), dtype=np.uint8), **arrays)
    path = tmp_path / "edited.save"
    path.write_bytes(buffer.getvalue())
    return path


def test_a_save_without_a_field_added_since_loads_with_its_default(tmp_path):
    path = _saved_with_edit(tmp_path, "Player", lambda fields: fields.pop("max_slope"))
    with Sandbox.load(str(path), plugins=PLUGINS) as sb:
        (_, (player,)), = entities_with(sb, Player)
        assert player.max_slope == Player().max_slope   # the default ...
        assert player.step_up == 2                      # ... and every saved field as saved


def test_a_field_the_component_does_not_have_is_refused(tmp_path):
    path = _saved_with_edit(tmp_path, "Player", lambda fields: fields.update(wings=2))
    with pytest.raises(SaveError, match="Player fields"):
        Sandbox.load(str(path), plugins=PLUGINS)


def test_a_missing_field_without_a_default_is_refused(tmp_path):
    path = _saved_with_edit(tmp_path, "Position", lambda fields: fields.pop("x"))
    with pytest.raises(SaveError, match="Position fields"):
        Sandbox.load(str(path), plugins=PLUGINS)
