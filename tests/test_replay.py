"""Replays: record a run's intents, play them back, the same state hash every frame."""

from __future__ import annotations

import numpy as np
import pytest

from pixel_terrain.components import Intent
from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.io.persist import SaveError
from pixel_terrain.systems.game import ScriptedController, game_plugin, spawn_player
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.systems.replay import Replay, ReplayMismatch, ReplayRecorder
from pixel_terrain.systems.weapons import ALL_WEAPON_PLUGINS

PLUGINS = [physics_plugin, game_plugin, *ALL_WEAPON_PLUGINS]


def noisy_script(seed: int):
    rng = np.random.default_rng(seed)  # a "human": unpredictable, but fixed once recorded
    moves = rng.integers(-1, 2, 400)
    fires = rng.random(400) < 0.1
    sprays = rng.random(400) < 0.2

    def script(step: int) -> Intent:
        k = step % 400
        return Intent(move=int(moves[k]), jump=bool(k % 37 == 0), aim_x=150 + 2 * k, aim_y=140,
                      fire=bool(fires[k]), spray=bool(sprays[k]), switch=1 if k % 50 == 49 else 0)

    return script


def record(tmp_path, frames: int = 90):
    sb = Sandbox.generated(320, 180, seed=3, plugins=PLUGINS)
    spawn_player(sb, 80, 10, ScriptedController(noisy_script(7)))
    recorder = ReplayRecorder(sb)
    frame_times = np.random.default_rng(1).uniform(0.004, 0.05, frames)  # uneven wall-clock frames
    for elapsed in frame_times:
        sb.advance(float(elapsed))
        recorder.frame(float(elapsed))
    path = tmp_path / "run.replay"
    recorder.write(path)
    return sb, recorder, path


@pytest.mark.slow
def test_replaying_gives_the_identical_hash_sequence_every_frame(tmp_path):
    sb, recorder, path = record(tmp_path)
    with sb:
        replay = Replay.read(path)
        assert replay.hashes == recorder.hashes and sum(replay.frames) == sb.clock.steps
        assert len(set(replay.hashes)) > len(replay.hashes) // 2  # the run really changed state
        with replay.sandbox() as again:
            assert replay.play(again) == len(replay.frames)
            assert again.state_hash() == sb.state_hash()


def test_a_tampered_replay_is_caught_at_the_first_wrong_frame(tmp_path):
    sb, recorder, path = record(tmp_path, frames=30)
    sb.close()
    replay = Replay.read(path)
    key = sorted(replay.intents)[len(replay.intents) // 2]
    replay.intents[key] = Intent(move=1, fire=True, aim_x=0, aim_y=0)
    with replay.sandbox() as again:
        with pytest.raises(ReplayMismatch, match="frame"):
            replay.play(again)


@pytest.mark.parametrize("content", [b"", b"not a zip", b"PK\x03\x04" + b"\x00" * 20])
def test_bad_replay_files_raise_value_errors(tmp_path, content):
    path = tmp_path / "bad.replay"
    path.write_bytes(content)
    with pytest.raises(ValueError) as error:
        Replay.read(path)
    assert isinstance(error.value, SaveError) and str(path) in str(error.value)


def test_truncated_replay_is_rejected(tmp_path):
    sb, _, path = record(tmp_path, frames=10)
    sb.close()
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(SaveError):
        Replay.read(path)
