"""State that changes only through the API, and an undo that covers all of it.

* The terrain's arrays (``material``, ``colour``, ``loose``) are read-only views: a
  direct write raises instead of slipping past the ledger, the undo and the broad phase.
* A failed step undoes the material table and nested containers inside resources; a
  ``transient`` resource (a cache) is neither saved, hashed nor copied by the undo.
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from pixel_terrain.engine import Phase, Sandbox, StepError, system
from pixel_terrain.engine.physics import physics_plugin


@pytest.fixture
def sb():
    with Sandbox(64, 48, seed=5, plugins=[physics_plugin]) as sandbox:
        sandbox.paint_rect(0, 30, 64, 18, "dirt")
        yield sandbox


@pytest.mark.parametrize("name", ["material", "colour", "loose"])
def test_a_direct_write_into_a_terrain_array_raises_and_changes_nothing(sb, name):
    before = sb.state_hash()
    array = getattr(sb.terrain, name)
    with pytest.raises(ValueError, match="read-only"):
        array[0] = 1
    with pytest.raises(ValueError, match="read-only"):
        array.reshape(sb.terrain.shape)[5, 5] = 1
    assert sb.state_hash() == before
    sb.terrain.check_consistency()


def test_terrain_arrays_cannot_be_rebound(sb):
    with pytest.raises(AttributeError):
        sb.terrain.material = np.zeros_like(sb.terrain.material)


@pytest.mark.parametrize("kernels", ["scalar", "vector", "compiled"])
def test_every_internal_writer_still_writes_through_the_read_only_views(kernels):
    """Paint, blast, spray, deposit and settle write the real arrays; the views show it."""
    with Sandbox(64, 48, seed=5, plugins=[physics_plugin], kernels=kernels) as sb:
        _blast_spray_and_settle(sb)


def _blast_spray_and_settle(sb: Sandbox) -> None:
    sb.paint_rect(0, 30, 64, 18, "dirt")
    solid = int(np.count_nonzero(sb.terrain.material))
    sb.explode(32, 32, 6, debris_speed=400)
    sb.spray(20, 5, 0, 30, 40, "sand")
    sb.step(60)
    assert int(np.count_nonzero(sb.terrain.material)) != solid
    assert not sb.terrain.material.flags.writeable
    sb.terrain.check_consistency()
    assert sb.census().balanced


def _fail_once(sb: Sandbox, act, phase: Phase = Phase.RESPOND) -> None:
    """Register a system that does ``act(sb)`` then raises, on the next step only."""
    armed = {"on": True}

    def failing(sandbox: Sandbox) -> None:
        if armed["on"]:
            armed["on"] = False
            act(sandbox)
            raise RuntimeError("after the act")

    sb.add_system(system(phase=phase, name="act_then_fail")(failing))


def _assert_failed_step_undone(sb: Sandbox, act) -> None:
    _fail_once(sb, act)
    before = sb.state_hash()
    with pytest.raises(StepError):
        sb.step()
    assert sb.state_hash() == before
    sb.terrain.check_consistency()
    assert sb.census().balanced
    sb.step()  # the next step runs


def test_a_material_added_by_a_failed_step_is_gone(sb):
    names = [m.name for m in sb.materials]

    def add(sandbox: Sandbox) -> None:
        sandbox.materials.add("glass", (0xFF00FFFF,), stickiness=10.0, bounciness=0.5, strength=0.1)

    _assert_failed_step_undone(sb, add)
    assert [m.name for m in sb.materials] == names
    assert "glass" not in names


def test_a_nested_container_in_a_resource_is_undone(sb):
    sb.add_resource("scores", {"teams": [1, 2], "by_name": {"a": [3]}})

    def edit(sandbox: Sandbox) -> None:
        scores = sandbox.resource("scores")
        scores["teams"].append(99)
        scores["by_name"]["a"][0] = -1

    _assert_failed_step_undone(sb, edit)
    assert sb.resource("scores") == {"teams": [1, 2], "by_name": {"a": [3]}}


def test_an_edited_event_payload_is_undone(sb):
    events = sb.events
    events.declare("ping")
    events.emit("ping", {"who": [1, 2]})
    payload_before = copy.deepcopy(events.emitted("ping"))

    def edit(sandbox: Sandbox) -> None:
        for payload in sandbox.events.emitted("ping"):
            payload["who"].append(3)
            payload["extra"] = True

    _assert_failed_step_undone(sb, edit)
    assert events.emitted("ping") == payload_before == [{"who": [1, 2]}]


def test_a_transient_resource_is_neither_saved_nor_hashed_nor_copied_by_the_undo(sb, tmp_path):
    cache = np.zeros(1_000_000)
    sb.add_resource("cache", cache, transient=True)
    before = sb.state_hash()
    cache[:10] = 7.0  # a cache changes freely: not state
    assert sb.state_hash() == before
    sb.save(tmp_path / "world.zip")
    entry = next(r for r in sb.resource_entries() if r.name == "cache")
    assert (entry.saved, entry.hashed, entry.transient) == (False, False, True)

    def write(sandbox: Sandbox) -> None:
        sandbox.resource("cache")[:] = 1.0

    _fail_once(sb, write)
    with pytest.raises(StepError):
        sb.step()
    assert sb.resource("cache") is cache and (cache == 1.0).all()  # not copied, so not put back


def test_a_transient_resource_cannot_also_be_saved_or_hashed(sb):
    with pytest.raises(ValueError, match="transient"):
        sb.add_resource("cache", [], transient=True, saved=True)
    with pytest.raises(ValueError, match="transient"):
        sb.add_resource("cache", [], transient=True, hashed=True)


# ------------------------------------------------------------ entity references
def _game() -> Sandbox:
    from pixel_terrain.systems.game import game_plugin
    sandbox = Sandbox(64, 48, seed=5, plugins=[physics_plugin, game_plugin])
    sandbox.paint_rect(0, 30, 64, 18, "dirt")
    return sandbox


def test_an_entity_reference_may_hold_no_entity_and_its_save_loads(tmp_path):
    import esper

    from pixel_terrain.components import Arsenal, HeldBy, Position
    from pixel_terrain.engine import NO_ENTITY
    from pixel_terrain.engine.ecs.queries import NO_ENTITY as documented
    assert NO_ENTITY is documented
    with _game() as sb:
        with sb.world():
            esper.create_entity(Position(3, 3), HeldBy(NO_ENTITY))
            esper.create_entity(Position(4, 4), Arsenal([NO_ENTITY]))
        sb.step(2)
        sb.save(tmp_path / "world.save")
        with Sandbox.load(tmp_path / "world.save") as copy_:
            assert copy_.state_hash() == sb.state_hash()
            copy_.step(2)
            sb.step(2)
            assert copy_.state_hash() == sb.state_hash()


@pytest.mark.parametrize("bad", [-2, -1000, 1 << 40, 2.5])
def test_a_save_refuses_what_the_load_would_refuse(tmp_path, bad):
    import esper

    from pixel_terrain.components import HeldBy, Position
    from pixel_terrain.engine import NO_ENTITY
    from pixel_terrain.engine.io.persist import SaveError
    with _game() as sb:
        with sb.world():
            held = HeldBy(NO_ENTITY)
            esper.create_entity(Position(3, 3), held)
            held.holder = bad  # edited after it was made
        with pytest.raises(SaveError, match="holder"):
            sb.save(tmp_path / "world.save")
        assert not (tmp_path / "world.save").exists()


# ------------------------------------------------------------ components check themselves
def _bad_components():
    from pixel_terrain.components import Arsenal, Bouncing, Fuse, HeldBy, Penetrating, Splitting
    from pixel_terrain.engine.limits import MAX_BOMBLETS
    return [
        ("Splitting.parts", lambda: Splitting(parts=10**9)),
        ("Splitting.parts", lambda: Splitting(parts=MAX_BOMBLETS + 1)),
        ("Splitting.parts", lambda: Splitting(parts=-1)),
        ("Splitting.speed", lambda: Splitting(speed=float("nan"))),
        ("Splitting.radius", lambda: Splitting(radius=-1.0)),
        ("Splitting.fan", lambda: Splitting(fan=100.0)),
        ("Fuse.seconds", lambda: Fuse(seconds=-1.0)),
        ("Fuse.seconds", lambda: Fuse(seconds=float("inf"))),
        ("Penetrating.depth", lambda: Penetrating(depth=-3)),
        ("Penetrating.depth", lambda: Penetrating(depth=2.5)),
        ("Bouncing.bounces", lambda: Bouncing(bounces=-1)),
        ("Bouncing.restitution", lambda: Bouncing(restitution=1.5)),
        ("Bouncing.off", lambda: Bouncing(off=())),
        ("Bouncing.off", lambda: Bouncing(off=("metal", 3))),
        ("Arsenal.weapons", lambda: Arsenal(weapons=[1, "x"])),
        ("Arsenal.weapons", lambda: Arsenal(weapons=[-7])),
        ("Arsenal.active", lambda: Arsenal(weapons=[1], active=-1)),
        ("HeldBy.holder", lambda: HeldBy(-2)),
        ("HeldBy.holder", lambda: HeldBy(1.5)),
    ]


@pytest.mark.parametrize("field_name,make", _bad_components(), ids=[f"{n}-{i}" for i, (n, _) in
                                                                   enumerate(_bad_components())])
def test_a_component_refuses_bad_values_when_made(field_name, make):
    with pytest.raises(ValueError, match=field_name.replace(".", r"\.")):
        make()


def test_good_components_are_accepted_as_they_are():
    from pixel_terrain.components import Arsenal, Bouncing, Fuse, HeldBy, Penetrating, Splitting
    from pixel_terrain.engine import NO_ENTITY
    assert Splitting(parts=0).parts == 0 and Fuse(seconds=0.0).seconds == 0.0
    assert Penetrating(depth=0).depth == 0 and Bouncing(bounces=None).bounces is None
    assert HeldBy(NO_ENTITY).holder == NO_ENTITY and Arsenal([2, 3], 1).active_weapon() == 3


def _save_with_field_edit(tmp_path, edit) -> Path:
    """A saved game with a cluster bomb in flight, its header edited by ``edit``."""
    import json
    import zipfile

    from pixel_terrain.components import Splitting
    from pixel_terrain.systems.game import fire_bullet
    path = tmp_path / "world.save"
    with _game() as sb:
        with sb.world():
            fire_bullet(sb, 10, 10, 50, 0, 5.0, traits=[Splitting(parts=4)])
        sb.save(path)
    with zipfile.ZipFile(path) as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    header_member = next(n for n in members if n.startswith("header"))
    import io as _io
    raw = np.load(_io.BytesIO(members[header_member]))
    header = json.loads(raw.tobytes().decode("utf-8"))
    edit(header)
    buffer = _io.BytesIO()
    np.save(buffer, np.frombuffer(json.dumps(header).encode("utf-8"), dtype=np.uint8))
    members[header_member] = buffer.getvalue()
    with zipfile.ZipFile(path, "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    return path


def test_a_save_with_too_many_bomblets_is_refused_on_load(tmp_path):
    from pixel_terrain.engine.io.persist import SaveError

    def edit(header):
        for _entity, components in header["entities"]:
            for kind, fields in components:
                if "Splitting" in kind:
                    fields["parts"] = 10**9

    path = _save_with_field_edit(tmp_path, edit)
    with pytest.raises(SaveError, match="Splitting.parts"):
        Sandbox.load(path)


def _wrong_crc(path, member: str) -> None:
    """Rewrite the save with ``member``'s recorded CRC off by one (its data intact and
    well-formed: only the CRC check can tell)."""
    import struct
    import zipfile
    data = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as archive:
        info = archive.getinfo(member)
    wrong = struct.pack("<I", (info.CRC + 1) & 0xFFFFFFFF)
    data[info.header_offset + 14:info.header_offset + 18] = wrong  # the local header's CRC
    central = data.index(b"PK\x01\x02" + data[info.header_offset + 4:info.header_offset + 14][:0])
    while True:  # the central directory entry naming the member
        name_length = struct.unpack_from("<H", data, central + 28)[0]
        if bytes(data[central + 46:central + 46 + name_length]) == member.encode():
            data[central + 16:central + 20] = wrong
            break
        extra, comment = struct.unpack_from("<HH", data, central + 30)
        central += 46 + name_length + extra + comment
    path.write_bytes(bytes(data))


@pytest.mark.parametrize("member", ["terrain_colour.npy", "terrain_material.npy", "header.npy"])
def test_a_save_member_whose_crc_does_not_match_is_a_save_error(tmp_path, member):
    from pixel_terrain.engine.io.persist import SaveError
    path = tmp_path / "world.save"
    with _game() as sb:
        sb.save(path)
    _wrong_crc(path, member)
    with pytest.raises(SaveError, match="(?i)crc|corrupt"):
        Sandbox.load(path)


def test_a_save_with_two_members_of_one_name_is_a_save_error(tmp_path):
    """A flipped name byte can make two members share a name: which one is read would
    be the reader's whim, so such a file is refused."""
    import zipfile

    from pixel_terrain.engine.io.persist import SaveError
    path = tmp_path / "world.save"
    with _game() as sb:
        sb.save(path)
    with zipfile.ZipFile(path) as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    twice = tmp_path / "twice.save"
    import warnings
    with zipfile.ZipFile(twice, "w") as archive, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # zipfile warns of the duplicate name
        for name, data in members.items():
            archive.writestr(name, data)
        import io as _io
        colour = np.load(_io.BytesIO(members["terrain_colour.npy"]))
        recoloured = _io.BytesIO()
        np.save(recoloured, np.where(colour != 0, colour ^ 0x00010101, 0).astype(colour.dtype))
        archive.writestr("terrain_colour.npy", recoloured.getvalue())  # well-formed, another state
    with pytest.raises(SaveError, match="twice|duplicate"):
        Sandbox.load(twice)
