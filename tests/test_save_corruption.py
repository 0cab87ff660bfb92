"""Loading a save runs no code and accepts nothing it would refuse as fresh input.

* a byte-flip sweep over every byte of a small save: each flip raises ``SaveError`` or
  loads the identical state;
* a table of semantic edits (each a decoded save changed in one field) that must be
  refused, naming what is wrong;
* a save naming ``sys:exit`` (or any name the registry does not know) imports and calls
  nothing; the caller's own plugins are accepted by name;
* the state hash covers every entity and component, and a scene's whole definition.
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import esper
import numpy as np
import pytest

from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.io.persist import SaveError, load_decoded, read_bytes
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.systems.emitters import ScriptedExplosion, events_plugin
from pixel_terrain.systems.scenes import SCENE_DIR, load_scene


def tiny() -> Sandbox:
    """A 6x4 world (not square: swapped sizes show) with terrain, moving pixels, a queued blast."""
    sb = Sandbox(6, 4, seed=3, plugins=[physics_plugin, events_plugin])
    sb.paint_rect(0, 3, 6, 1, "dirt")
    sb.spray(2.5, 0.5, 30.0, 0.0, 2, "sand")
    sb.queue_explosion(1.0, 3.0, 1.0)
    with sb.world():
        esper.create_entity(ScriptedExplosion(at=5.0, x=3.0, y=3.0, radius=2.0))
    sb.step(1)
    sb.advance(0.004)
    return sb


def _write(path: Path, header: dict, arrays: dict) -> None:
    buffer = io.BytesIO()
    np.savez_compressed(buffer, header=np.frombuffer(json.dumps(header).encode(), dtype=np.uint8), **arrays)
    path.write_bytes(buffer.getvalue())


@pytest.mark.slow
def test_every_single_byte_flip_is_refused_or_loads_the_identical_state(tmp_path):
    with tiny() as sb:
        path = tmp_path / "tiny.save"
        sb.save(path)
        good = path.read_bytes()
        expected = sb.state_hash()
    outcomes = {"refused": 0, "identical": 0}
    for index in range(len(good)):
        data = bytearray(good)
        data[index] ^= 0xFF
        try:  # Sandbox.load minus reading the file (the bytes stay in memory: fast)
            loaded = load_decoded(*read_bytes(bytes(data), f"flip {index}"), Sandbox, (), f"flip {index}")
        except SaveError:
            outcomes["refused"] += 1
            continue
        with loaded:
            assert loaded.state_hash() == expected, f"flipping byte {index} loaded a different state"
        outcomes["identical"] += 1
    assert outcomes["refused"] > len(good) // 2  # most bytes matter


def _edited(tmp_path: Path, edit) -> Path:
    with tiny() as sb:
        sb.save(tmp_path / "good.save")
    header, arrays = read_bytes((tmp_path / "good.save").read_bytes(), "good")
    arrays = {k: v.copy() for k, v in arrays.items()}
    edit(header, arrays)
    path = tmp_path / "edited.save"
    _write(path, header, arrays)
    return path


def _set(array_name, index, value):
    def edit(header, arrays):
        arrays[array_name].reshape(-1)[index] = value
    return edit


def _swap_sizes(header, arrays):
    options = header["options"]
    options["width"], options["height"] = options["height"], options["width"]


def _header(*keys, value):
    def edit(header, arrays):
        target = header
        for key in keys[:-1]:
            target = target[key]
        target[keys[-1]] = value(target[keys[-1]]) if callable(value) else value
    return edit


SEMANTIC_EDITS = {
    "NaN pixel position": (_set("pixels_x", 0, math.nan), "pixels_x holds non-finite"),
    "infinite velocity": (_set("pixels_vy", 0, math.inf), "pixels_vy holds non-finite"),
    "negative mass": (_set("pixels_mass", 0, -1), "pixels_mass must be positive"),
    "zero mass": (_set("pixels_mass", 0, 0), "pixels_mass must be positive"),
    "unbalanced ledger": (_header("ledger", 0, value=lambda v: v + 1), "ledger does not balance"),
    "unknown terrain material id": (_set("terrain_material", 0, 200), "unknown material ids"),
    "unknown pixel material id": (_set("pixels_material", 0, 201), "pixels_material"),
    "swapped width and height": (_swap_sizes, "terrain_material"),
    "NaN clock leftover": (_header("clock", "leftover", value=math.nan), "clock.leftover"),
    "leftover beyond dt": (_header("clock", "leftover", value=1.0), "clock.leftover"),
    "negative step count": (_header("clock", "steps", value=-1), "clock.steps"),
    "NaN queued blast radius": (_header("resources", "explosions", value=[[1.0, 3.0, math.nan, 800.0]]),
                                "radius must be a finite number"),
    "1e12 queued blast radius": (_header("resources", "explosions", value=[[1.0, 3.0, 1e12, 800.0]]),
                                 "radius must be a finite number in"),
    "an escaped pixel": (_set("pixels_x", 0, -5.0), "outside the world"),
    "unregistered component kind": (_header("entities", 0, 1, 0, 0, value="os:system"), "not registered"),
    "component field that does not exist": (_header("entities", 0, 1, 0, 1, value={"at": 5.0, "evil": 1}),
                                            "fields"),
    "NaN component field": (_header("entities", 0, 1, 0, 1, "radius", value=math.nan), "must be finite"),
    "missing resource": (_header("resources", value=lambda r: {k: v for k, v in r.items() if k != "explosions"}),
                         "resources"),
    "unknown option": (_header("options", value=lambda o: {**o, "turbo": True}), "options"),
    "bad random state": (_header("rng", value={"bit_generator": "MT19937"}), "rng"),
    "material that contradicts the plugins'": (_header("materials", 1, "strength", value=0.5), "dirt"),
    "queued event of an unknown kind": (_header("resources", "event_queue", "events",
                                                value=lambda e: [[99, 1, "sneaky", {}]]), "event"),
}


@pytest.mark.parametrize("case", sorted(SEMANTIC_EDITS))
def test_a_semantically_corrupt_save_is_refused_naming_what(tmp_path, case):
    edit, message = SEMANTIC_EDITS[case]
    path = _edited(tmp_path, edit)
    worlds = set(esper.list_worlds())
    with pytest.raises(SaveError, match=message.replace(".", r"\.").replace("(", r"\(")):
        Sandbox.load(path)
    assert set(esper.list_worlds()) <= worlds  # nothing half-loaded is left behind


def test_the_unedited_round_trip_of_the_table_loads(tmp_path):
    path = _edited(tmp_path, lambda header, arrays: None)
    with Sandbox.load(path) as copy, tiny() as sb:
        assert copy.state_hash() == sb.state_hash()


def test_a_save_naming_sys_exit_imports_and_calls_nothing(tmp_path):
    path = _edited(tmp_path, _header("plugins", value=[["sys:exit", {}]]))
    with pytest.raises(SaveError, match="'sys:exit' is not a known plugin"):
        Sandbox.load(path)  # a SystemExit would end the test run instead
    path = _edited(tmp_path, _header("plugins", value=[["os", {}], ["physics", {}]]))
    with pytest.raises(SaveError, match="'os' is not a known plugin"):
        Sandbox.load(path)


def _local_plugin(sb: Sandbox) -> None:
    sb.add_resource("visits", [0])


def test_a_callers_plugin_is_accepted_by_name_and_only_when_passed(tmp_path):
    with Sandbox(8, 8, plugins=[physics_plugin, _local_plugin]) as sb:
        sb.resource("visits")[0] = 7
        sb.save(tmp_path / "local.save")
        assert "test_save_corruption:_local_plugin" in sb.plugins
        with pytest.raises(SaveError, match="not a known plugin"):
            Sandbox.load(tmp_path / "local.save")
        with Sandbox.load(tmp_path / "local.save", plugins=[_local_plugin]) as copy:
            assert copy.resource("visits") == [7] and copy.state_hash() == sb.state_hash()
        with Sandbox.load(tmp_path / "local.save",
                          plugins={"test_save_corruption:_local_plugin": _local_plugin}) as copy:
            assert copy.resource("visits") == [7]


def test_a_lambda_plugin_cannot_be_saved(tmp_path):
    with Sandbox(8, 8, plugins=[physics_plugin, lambda sb: None]) as sb:
        with pytest.raises(SaveError, match="cannot be saved"):
            sb.save(tmp_path / "x.save")


# ------------------------------------------------------------------ the hash
def test_the_hash_sees_every_entity_without_the_game_layer():
    with Sandbox(16, 16, plugins=[physics_plugin, events_plugin]) as sb:
        before = sb.state_hash()
        with sb.world():
            event = esper.create_entity(ScriptedExplosion(at=1.0, x=3.0, y=3.0, radius=2.0))
        with_event = sb.state_hash()
        assert with_event != before
        with sb.world():
            esper.component_for_entity(event, ScriptedExplosion).radius = 3.0
        assert sb.state_hash() != with_event
        with sb.world():
            esper.create_entity()  # even an entity with no component is state
        assert sb.state_hash() not in (before, with_event)


def test_entity_ids_survive_a_save_and_the_hash_ignores_gaps(tmp_path):
    with Sandbox(16, 16, plugins=[physics_plugin, events_plugin]) as sb:
        with sb.world():
            ids = [esper.create_entity(ScriptedExplosion(at=9.0, x=float(i), y=3.0, radius=1.0)) for i in range(5)]
            for gone in ids[1:4]:
                esper.delete_entity(gone, immediate=True)
        sb.save(tmp_path / "ids.save")
        with Sandbox.load(tmp_path / "ids.save") as copy:
            with copy.world():
                assert sorted(esper.get_entities()) == [ids[0], ids[4]]
            assert copy.state_hash() == sb.state_hash()
            with sb.world():
                esper.create_entity(ScriptedExplosion(at=9.0, x=9.0, y=3.0, radius=1.0))
            with copy.world():
                esper.create_entity(ScriptedExplosion(at=9.0, x=9.0, y=3.0, radius=1.0))
            assert copy.state_hash() == sb.state_hash()


def test_a_scene_save_embeds_the_scene_and_never_reads_the_file_again(tmp_path):
    scene = tmp_path / "mine.toml"
    scene.write_text((SCENE_DIR / "artillery.toml").read_text(encoding="utf-8"), encoding="utf-8")
    with load_scene(scene) as sb:
        sb.step(3)
        sb.save(tmp_path / "mine.save")
        scene.write_text('effects = ["stick"]\n', encoding="utf-8")  # the file changes afterwards
        with Sandbox.load(tmp_path / "mine.save") as copy:
            assert copy.systems == sb.systems and copy.state_hash() == sb.state_hash()
            assert copy.resource("scene")["text"] == sb.resource("scene")["text"]
        scene.unlink()  # or is gone
        with Sandbox.load(tmp_path / "mine.save") as copy:
            assert copy.state_hash() == sb.state_hash()


def test_the_hash_covers_the_whole_scene_definition(tmp_path):
    text = (SCENE_DIR / "artillery.toml").read_text(encoding="utf-8")
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    a.write_text(text, encoding="utf-8")
    b.write_text(text.replace('description = "', 'description = "edited: ', 1) if 'description = "' in text
                 else text + '\ndescription = "edited"\n', encoding="utf-8")
    with load_scene(a) as first, load_scene(b) as second:
        assert first.state_hash() != second.state_hash()


@pytest.mark.slow
def test_every_single_byte_flip_of_a_replay_is_refused_caught_or_identical(tmp_path):
    from pixel_terrain.components import Intent
    from pixel_terrain.systems.game import ScriptedController, game_plugin, spawn_player
    from pixel_terrain.systems.replay import Replay, ReplayMismatch, ReplayRecorder

    with Sandbox(12, 10, seed=1, plugins=[physics_plugin, game_plugin]) as sb:
        sb.paint_rect(0, 8, 12, 2, "dirt")
        spawn_player(sb, 4, 3, ScriptedController(lambda step: Intent(move=1, spray=step == 1)))
        recorder = ReplayRecorder(sb)
        for _ in range(2):
            sb.step()
            recorder.frame()
        recorder.write(tmp_path / "tiny.replay")
        expected = recorder.hashes
    good = (tmp_path / "tiny.replay").read_bytes()
    import tempfile
    shm = Path("/dev/shm")  # memory-backed where there is one: thousands of tiny writes
    folder = Path(tempfile.mkdtemp(dir=shm if shm.is_dir() else tmp_path))
    flipped = folder / "flipped.replay"
    refused = 0
    for index in range(len(good)):
        data = bytearray(good)
        data[index] ^= 0xFF
        flipped.write_bytes(bytes(data))
        try:
            replay = Replay.read(flipped)
            copy = replay.sandbox()
        except SaveError:
            refused += 1
            continue
        with copy:
            try:  # what it holds either replays exactly or is caught at the first wrong frame
                replay.play(copy)
            except ReplayMismatch:
                continue
            assert replay.hashes == expected, f"flipping byte {index} changed the recorded hashes unseen"
    flipped.unlink(missing_ok=True)
    folder.rmdir()
    assert refused > len(good) // 2


@pytest.mark.parametrize("member", ["header.npy", "pixels_x.npy", "terrain_colour.npy"])
def test_a_member_that_is_not_a_numpy_array_is_a_save_error(tmp_path, member):
    """numpy hands back the raw bytes of a member without the npy magic: with its CRC
    right (a hand edit, a faulty writer) that must be refused, not an AttributeError."""
    import zipfile
    with tiny() as sb:
        sb.save(tmp_path / "good.save")
    with zipfile.ZipFile(tmp_path / "good.save") as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    members[member] = b"\x92NOMPY" + members[member][6:]
    with zipfile.ZipFile(tmp_path / "edited.save", "w") as archive:
        for name, content in members.items():
            archive.writestr(name, content)
    with pytest.raises(SaveError, match=f"{member.removesuffix('.npy')}.*not a numpy array"):
        Sandbox.load(tmp_path / "edited.save")


def test_a_corrupt_member_is_refused_without_a_decoder_warning(tmp_path):
    """A forged npy header naming a deprecated dtype alias made numpy warn on the way to
    the SaveError: decoding a save prints nothing, whatever the file holds."""
    import warnings
    import zipfile
    with tiny() as sb:
        sb.save(tmp_path / "good.save")
    with zipfile.ZipFile(tmp_path / "good.save") as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    assert b"'|u1'" in members["terrain_loose.npy"]
    members["terrain_loose.npy"] = members["terrain_loose.npy"].replace(b"'|u1'", b"'|a1'", 1)
    with zipfile.ZipFile(tmp_path / "edited.save", "w") as archive:
        for name, content in members.items():
            archive.writestr(name, content)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with pytest.raises(SaveError):
            Sandbox.load(tmp_path / "edited.save")
    assert not caught, [str(w.message) for w in caught]
