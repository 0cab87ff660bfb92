"""Save files: round trips are exact, writes are atomic, bad files load nothing."""

from __future__ import annotations

import io
import os
import zipfile

import esper
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pixel_terrain.systems.scenes import load_scene
from pixel_terrain.components import Controlled, Intent
from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.io.persist import SaveError
from pixel_terrain.systems.game import ScriptedController, game_plugin, spawn_player
from pixel_terrain.systems.materials import ALL_MATERIAL_PLUGINS
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.systems.weapons import ALL_WEAPON_PLUGINS
from helpers import assert_continue_alike

EVERYTHING = [physics_plugin, game_plugin, *ALL_WEAPON_PLUGINS, *ALL_MATERIAL_PLUGINS]


def script(step: int) -> Intent:
    return Intent(move=1 if step % 60 < 30 else -1, jump=step % 25 == 0, aim_x=250, aim_y=160,
                  fire=step % 12 == 0, spray=step % 4 == 0, switch=1 if step % 30 == 29 else 0)


def busy_sandbox() -> tuple[Sandbox, int]:
    sb = Sandbox.generated(320, 180, seed=6, plugins=EVERYTHING)
    player = spawn_player(sb, 80, 10, ScriptedController(script))
    sb.explode(200, 110, 20)
    sb.queue_explosion(120, 120, 10)
    sb.terrain.override_cells(np.flatnonzero(sb.terrain.material)[:50], strength=1.0)
    sb.step(37)
    sb.advance(0.01)  # leave some leftover time in the clock
    return sb, player


def test_round_trip_gives_the_same_hash_and_continues_identically(tmp_path):
    sb, player = busy_sandbox()
    with sb:
        path = tmp_path / "game.save"
        sb.save(path)
        with Sandbox.load(path) as copy:
            assert copy.state_hash() == sb.state_hash()
            assert copy.census() == sb.census()
            assert copy.systems == sb.systems
            with copy.world():  # controllers are not state: reattach one
                esper.add_component(player, Controlled(ScriptedController(script)))
            assert_continue_alike(sb, copy, 60)


def test_a_scene_round_trips(tmp_path):
    with load_scene("sand-rain") as sb:
        sb.step(30)
        sb.save(tmp_path / "rain.save")
        with Sandbox.load(tmp_path / "rain.save") as copy:
            assert copy.state_hash() == sb.state_hash() and copy.systems == sb.systems
            sb.step(20)
            copy.step(20)
            assert copy.state_hash() == sb.state_hash()


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**32), steps=st.integers(0, 30), resolution=st.integers(1, 3))
def test_round_trip_property(tmp_path_factory, seed, steps, resolution):
    path = tmp_path_factory.mktemp("saves") / "s.save"
    with Sandbox(64, 48, seed=seed, destruction_resolution=resolution) as sb:
        sb.paint_rect(0, 30, 64, 18, "dirt")
        sb.spray(10, 5, 900, -100, 20, "sand", spread=0.5)
        sb.explode(40, 30, 9)
        sb.step(steps)
        sb.save(path)
        with Sandbox.load(path) as copy:
            assert copy.state_hash() == sb.state_hash()
            sb.step(10)
            copy.step(10)
            assert copy.state_hash() == sb.state_hash()


def test_saving_is_atomic_a_failed_save_leaves_the_old_file(tmp_path, monkeypatch):
    path = tmp_path / "slot.save"
    with Sandbox(32, 32) as sb:
        sb.paint_rect(0, 20, 32, 12, "dirt")
        sb.save(path)
        old = path.read_bytes()
        sb.explode(16, 20, 6)

        def crash(*args, **kwargs):
            raise OSError("disk pulled out mid-save")

        monkeypatch.setattr(os, "replace", crash)
        with pytest.raises(OSError, match="mid-save"):
            sb.save(path)
    assert path.read_bytes() == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["slot.save"]  # no temporary left behind


def _files(tmp_path, good: bytes) -> dict[str, bytes]:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        archive.writestr("something.npy", b"not numpy")
    header_only = io.BytesIO()
    np.savez(header_only, header=np.frombuffer(b'{"format": "pixel-terrain-save", "version": 99}', np.uint8))
    foreign_header = io.BytesIO()
    np.savez(foreign_header, header=np.frombuffer(b'{"format": "other"}', np.uint8))
    cases = {"empty": b"", "text": b"hello, world\n", "foreign zip": buffer.getvalue(),
             "future version": header_only.getvalue(), "foreign header": foreign_header.getvalue(),
             "png": b"\x89PNG\r\n\x1a\n" + b"\x00" * 40}
    for cut in (10, len(good) // 3, len(good) // 2, len(good) - 5):
        cases[f"truncated at {cut}"] = good[:cut]
    return cases


def test_bad_files_raise_value_error_and_load_nothing(tmp_path):
    with Sandbox(40, 30) as sb:
        sb.paint_rect(0, 20, 40, 10, "rock")
        sb.save(tmp_path / "good.save")
    good = (tmp_path / "good.save").read_bytes()
    for label, content in _files(tmp_path, good).items():
        path = tmp_path / "bad.save"
        path.write_bytes(content)
        worlds = len(esper.list_worlds())
        with pytest.raises(ValueError) as error:
            Sandbox.load(path)
        assert isinstance(error.value, SaveError), label
        assert str(path) in str(error.value), label
        assert len(esper.list_worlds()) == worlds, f"{label}: a world was left behind"


def test_a_sandbox_with_a_lambda_plugin_cannot_be_saved(tmp_path):
    with Sandbox(10, 10, plugins=[physics_plugin, lambda sb: None]) as sb:
        with pytest.raises(SaveError, match="cannot be saved"):
            sb.save(tmp_path / "x.save")
    assert not (tmp_path / "x.save").exists()
