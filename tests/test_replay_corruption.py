"""Replays under corruption: every decoder failure is a ReplayError (a ValueError).

The sweep flips every byte of a small replay once; reading it and playing it back
must either raise ``ReplayError`` or play back identically (every frame's hash
verified).  Before, 553 of 4,886 flips raised zlib.error, NotImplementedError,
RuntimeError, KeyError and others.
"""

from __future__ import annotations

import io
import json
import zipfile
from collections import Counter
from pathlib import Path

import pytest

from pixel_terrain.components import Intent
from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.io.persist import SaveError
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.systems.game import ScriptedController, game_plugin, spawn_player
from pixel_terrain.systems.replay import Replay, ReplayError, ReplayMismatch, ReplayRecorder


def _script(step: int) -> Intent:
    return Intent(move=1, aim_x=20, aim_y=14, fire=step == 1, spray=step == 0)


def _small_replay(tmp_path: Path) -> Path:
    sb = Sandbox(24, 16, seed=2, plugins=[physics_plugin, game_plugin])
    sb.paint_rect(0, 12, 24, 4, "dirt")
    spawn_player(sb, 6, 4, ScriptedController(_script))
    recorder = ReplayRecorder(sb)
    for elapsed in (0.02, 0.01):
        sb.advance(elapsed)
        recorder.frame(elapsed)
    sb.step()
    recorder.frame()
    path = tmp_path / "small.replay"
    recorder.write(path)
    sb.close()
    return path


def _outcome(path: Path) -> str:
    try:
        replay = Replay.read(path)
        with replay.sandbox() as sb:
            replay.play(sb)
    except ReplayError:
        return "ReplayError"
    return "identical"


@pytest.mark.slow
def test_a_byte_flip_sweep_raises_only_replay_errors_or_plays_back_identically(tmp_path):
    original = _small_replay(tmp_path)
    data = original.read_bytes()
    assert _outcome(original) == "identical"
    outcomes: Counter[str] = Counter()
    flipped_path = tmp_path / "flipped.replay"
    for i in range(len(data)):
        flipped = bytearray(data)
        flipped[i] ^= 0x01 if i % 2 else 0xFF  # every byte once: low bit or all bits
        flipped_path.write_bytes(bytes(flipped))
        try:
            outcomes[_outcome(flipped_path)] += 1
        except Exception as error:  # pragma: no cover - the failure being tested for
            pytest.fail(f"flipping byte {i} raised {type(error).__name__}: {error}")
    assert sum(outcomes.values()) == len(data) and outcomes["ReplayError"] > len(data) // 2


def _rewrite(path: Path, edit) -> Path:
    """The replay at ``path`` with its replay.json passed through ``edit(data)``."""
    with zipfile.ZipFile(path) as archive:
        start = archive.read("start.save")
        data = json.loads(archive.read("replay.json"))
    edit(data)
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("start.save", start)
        archive.writestr("replay.json", json.dumps(data))
    edited = path.with_name("edited.replay")
    edited.write_bytes(out.getvalue())
    return edited


def test_replay_error_is_a_value_error_and_a_save_error():
    assert issubclass(ReplayError, ValueError) and issubclass(ReplayError, SaveError)
    assert issubclass(ReplayMismatch, ReplayError) and issubclass(ReplayMismatch, AssertionError)


@pytest.mark.parametrize("edit, fragment", [
    (lambda d: d["intents"][0][2].update(aim_x=float("nan")), "Intent.aim_x must be a finite number"),
    (lambda d: d["intents"][0][2].update(move=7), "Intent.move must be an int in -1..1"),
    (lambda d: d["intents"][0][2].update(laser=True), "unexpected keyword argument 'laser'"),
    (lambda d: d["frames"].__setitem__(0, 10 ** 9), "frame steps must be an int in 0..10000"),
    (lambda d: d["frames"].__setitem__(0, 1.5), "frame steps must be an int"),
    (lambda d: d["elapsed"].__setitem__(0, -1), "elapsed must be null or seconds"),
    (lambda d: d["hashes"].__setitem__(0, "zz"), "hashes must be 32 hex digits"),
    (lambda d: d["hashes"].pop(), "frames but"),
    (lambda d: d.__setitem__("intents", {"a": 1}), "intents must be a list"),
    (lambda d: d["intents"].__setitem__(0, [1, 2]), "not enough values"),
], ids=["nan-aim", "move-7", "unknown-field", "huge-frame", "float-frame", "negative-time", "bad-hash",
        "short-hashes", "intents-object", "short-entry"])
def test_semantic_edits_of_a_replay_are_replay_errors_naming_the_file(tmp_path, edit, fragment):
    path = _rewrite(_small_replay(tmp_path), edit)
    with pytest.raises(ReplayError, match="corrupt replay") as raised:
        Replay.read(path)
    assert fragment in str(raised.value) and str(path) in str(raised.value)


def test_a_replay_whose_intents_spray_a_material_the_world_lacks_is_refused_before_playing(tmp_path):
    path = _rewrite(_small_replay(tmp_path), lambda d: d["intents"][0][2].update(spray_material="glue"))
    replay = Replay.read(path)
    with pytest.raises(ReplayError, match="sprays what the world lacks"):
        replay.sandbox()


def test_a_replay_naming_an_entity_the_start_save_lacks_is_refused(tmp_path):
    path = _rewrite(_small_replay(tmp_path), lambda d: d.__setitem__("controlled", [999]))
    with pytest.raises(ReplayError, match="controlled entity 999 is not in the start save"):
        Replay.read(path).sandbox()


def test_a_step_failing_during_playback_is_a_replay_error_and_is_undone(tmp_path):
    replay = Replay.read(_small_replay(tmp_path))
    with replay.sandbox() as sb:
        key = min(replay.intents)
        intent = replay.intents[key]
        object.__setattr__(intent, "spray_material", "air")  # slips past the checks made at read
        before = sb.state_hash()
        with pytest.raises(ReplayError, match="frame 0 does not replay") as raised:
            replay.play(sb)
        assert "StepError" in repr(raised.value.__cause__) or raised.value.__cause__ is not None
        assert sb.state_hash() == before
