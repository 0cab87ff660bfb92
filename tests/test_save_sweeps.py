"""Byte-flip and truncation sweeps over a save of a game in full swing.

The save (:func:`_game_in_flight`) holds what a real game leaves mid-step: the game,
weapon, health and water material plugins and a file plugin; two players with their
arsenals; a grenade in flight (``Fuse``, ``Bouncing``), a cluster bomb in flight
(``Splitting``) and the bomblets of one that burst; settling in progress (loose cells in
dirty settle chunks, a sand pile with pixels waiting inside it, parked).

Two sweeps, each exhaustive (marked ``slow``; CI runs it) and over a seeded sample (the
fast loop):

* **raw** -- one byte of the file flipped (every byte), or the file cut short (every
  length): the save either is a
  ``SaveError`` or loads as exactly the saved state (same ``state_hash``) and then steps
  exactly as the original does.  Never another exception, never another state.
* **forged** -- one bit flipped or the member cut short *inside* a member (every byte of
  each npy preamble, every ``FORGED_STRIDE``-th byte and length of the rest), the archive
  rebuilt with CRCs that match (a corrupt writer or a hand edit): the save either is a
  ``SaveError`` or loads a state that runs -- steps without error, every pixel finite,
  the census balanced.  (Another state may load here: the edit may be a valid one.)
"""

from __future__ import annotations

import io
import random
import zipfile
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import esper
import numpy as np
import pytest

from pixel_terrain.components import Bullet, Fuse, Splitting
from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.io.persist import SaveError, load_decoded, read_bytes
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.systems.game import game_plugin, spawn_player
from pixel_terrain.systems.health import Health, health_plugin
from pixel_terrain.systems.materials import water
from pixel_terrain.systems.projectiles import fire_bullet
from pixel_terrain.systems.scenes import import_plugin
from pixel_terrain.systems.weapons import cluster_bomb, grenade

NPY_PREAMBLE = 10  # bytes: the magic string, the version and the header's length
FORGED_STRIDE = 41  # the exhaustive forged sweep flips every 41st byte (a prime: no alignment with fields)
STEPS_AFTER = 2  # a loaded save must run this many steps (and match the original's)
PEBBLE = '''
def register(sandbox):
    sandbox.materials.add("pebble", (0xFF8080FF,), stickiness=1.0, bounciness=0.0, strength=1.0)
'''


@dataclass(frozen=True)
class SavedGame:
    data: bytes                   # the save file's bytes
    plugins: tuple[object, ...]   # what Sandbox.load is given (the file plugin)
    expected: str                 # the saved state's hash ...
    after: str                    # ... and its hash STEPS_AFTER steps later


def _game_in_flight(folder: Path) -> SavedGame:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "pebble.py").write_text(PEBBLE, encoding="utf-8")
    pebble = import_plugin("./pebble.py", folder, "test_save_sweeps")
    plugins = [physics_plugin, game_plugin, grenade, cluster_bomb, health_plugin, water, pebble]
    width, height = 112, 56
    # Few settle passes a step (the default runs dozens): settling lasts, and a load steps fast.
    with Sandbox(width, height, seed=2, plugins=plugins, settle_rate=240.0) as sb:
        sb.paint_rect(0, 8, 64, height - 8, "sand")  # a loose pile deep enough to park pixels in
        sb.terrain.set_loose(sb.terrain.material != 0)
        sb.paint_rect(64, 44, width - 64, height - 44, "dirt")
        sb.paint_rect(86, 38, 4, 6, "pebble")
        for k in range(4):
            sb.spray(10.5 + k, 50.5, 0.0, 0.0, 2, "sand")  # 42 cells under the pile's surface
        sb.spray(74.5, 1.5, 0.0, 0.0, 20, "water")
        sb.spray(80.5, 1.5, 30.0, 0.0, 20, "sand")
        first = spawn_player(sb, 72, 38)
        second = spawn_player(sb, 100, 38)
        with sb.world():
            fire_bullet(sb, 70.5, 20.5, 200.0, -150.0, 4.0, first, traits=grenade.make()[1:])
            fire_bullet(sb, 84.5, 2.5, 40.0, -100.0, 4.0, first, traits=cluster_bomb.make()[1:])
            fire_bullet(sb, 96.5, 38.5, 0.0, 300.0, 3.0, second, traits=cluster_bomb.make()[1:])
        sb.step(2)
        _assert_in_full_swing(sb)
        sb.save(folder / "game.save")
        expected = sb.state_hash()
        sb.step(STEPS_AFTER)
        after = sb.state_hash()
    return SavedGame((folder / "game.save").read_bytes(), (pebble,), expected, after)


def _assert_in_full_swing(sb: Sandbox) -> None:
    """The save holds everything the sweeps are meant to cover (so a change to the
    physics cannot quietly leave part of it out)."""
    assert {"game", "grenade", "cluster_bomb", "health", "water"} <= set(sb.plugins)
    assert any(name.endswith(".pebble") for name in sb.plugins)  # the file plugin
    with sb.world():
        bullets = {entity for entity, _ in esper.get_component(Bullet)}
        assert bullets & {entity for entity, _ in esper.get_component(Fuse)}, "no grenade in flight"
        assert bullets & {entity for entity, _ in esper.get_component(Splitting)}, "no cluster bomb in flight"
        assert any(not esper.has_component(b, Fuse) and not esper.has_component(b, Splitting) for b in bullets), \
            "no bomblet in flight"
        assert len(esper.get_component(Health)) == 2
    terrain = sb.terrain
    dirty = terrain.settle_dirty.ids()
    assert len(dirty) and (terrain.loose_per_chunk[dirty] > 0).any(), "no loose cells in dirty chunks"
    cx, cy = np.floor(sb.pixels.x).astype(np.int64), np.floor(sb.pixels.y).astype(np.int64)
    assert sb.terrain.are_solid(cx, cy).sum() >= 4, "no pixels waiting inside solid"
    assert np.count_nonzero(sb.pixels.parked) >= 4, "no parked pixels"


@pytest.fixture(scope="module")
def game(tmp_path_factory) -> SavedGame:
    return _game_in_flight(tmp_path_factory.mktemp("sweeps"))


def _load(game: SavedGame, data: bytes, label: str) -> Sandbox | None:
    """The loaded sandbox, or None for a SaveError; any other exception fails the test
    naming ``label``."""
    try:
        return load_decoded(*read_bytes(data, label), Sandbox, game.plugins, label)
    except SaveError:
        return None
    except Exception as error:
        raise AssertionError(f"{label}: {type(error).__name__} instead of SaveError: {error}") from error


def _refused_or_identical(game: SavedGame, data: bytes, label: str) -> str:
    loaded = _load(game, data, label)
    if loaded is None:
        return "refused"
    with loaded:
        assert loaded.state_hash() == game.expected, f"{label} loaded a different state"
        loaded.step(STEPS_AFTER)
        assert loaded.state_hash() == game.after, f"{label} loaded but then ran differently"
    return "identical"


def _refused_or_runs(game: SavedGame, data: bytes, label: str) -> str:
    loaded = _load(game, data, label)
    if loaded is None:
        return "refused"
    with loaded:
        try:
            loaded.step(STEPS_AFTER)
        except Exception as error:
            raise AssertionError(f"{label} loaded but cannot step: {error!r}") from error
        _assert_sound(loaded, label)
    return "runs"


def _assert_sound(sb: Sandbox, label: str) -> None:
    """The census balances, every pixel is finite with a mass, the terrain's tables agree
    (``helpers.assert_sane`` without its unbury search, which would double the sweep)."""
    assert sb.census().balanced, f"{label}: {sb.census()}"
    for name in ("x", "y", "prev_x", "prev_y", "vx", "vy"):
        assert np.isfinite(getattr(sb.pixels, name)).all(), f"{label}: pixels.{name} not finite"
    assert (np.asarray(sb.pixels.mass) >= 1).all(), f"{label}: a pixel without mass"
    sb.terrain.check_consistency()


def _flipped(data: bytes, index: int, mask: int = 0xFF) -> bytes:
    changed = bytearray(data)
    changed[index] ^= mask
    return bytes(changed)


def _members(data: bytes) -> dict[str, bytes]:
    with zipfile.ZipFile(io.BytesIO(data)) as archive:
        return {name: archive.read(name) for name in archive.namelist()}


def _rezipped(members: dict[str, bytes]) -> bytes:
    """An archive of ``members`` with fresh, matching CRCs (stored: quick to build)."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_STORED) as archive:
        for name, content in members.items():
            archive.writestr(name, content)
    return buffer.getvalue()


def _raw_cases(data: bytes, sample: int | None) -> Iterator[tuple[str, bytes]]:
    flips = range(len(data)) if sample is None else sorted(random.Random(1).sample(range(len(data)), sample))
    for index in flips:
        yield f"byte {index} flipped", _flipped(data, index)
    for length in range(len(data)):  # a cut file fails fast: every length, even in the fast loop
        yield f"cut to {length} bytes", data[:length]


def _forged_cases(data: bytes, sample: int | None) -> Iterator[tuple[str, bytes]]:
    """One bit flipped inside a member, and each member cut short, the archive rebuilt
    with matching CRCs.  In the header a low bit (digits stay digits, letters letters:
    edits the JSON still parses); in the arrays any bit.  Every byte of each member's npy
    preamble (magic, version, header length); of the rest, a seeded ``sample`` -- or, with
    ``sample=None``, every ``FORGED_STRIDE``-th byte (a forged case loads and steps: the
    whole of a 50 kB save would take half an hour) and every ``FORGED_STRIDE``-th cut."""
    members = _members(data)
    rng = random.Random(2)
    body = [(name, index) for name, content in members.items() for index in range(NPY_PREAMBLE, len(content))]
    spots = [(name, index) for name in members for index in range(NPY_PREAMBLE)]
    spots += rng.sample(body, sample) if sample is not None else body[::FORGED_STRIDE]
    for name, index in spots:
        mask = 1 << (index % 4 if name == "header.npy" else rng.randrange(8))
        yield f"{name} byte {index} ^ {mask:#x}", _rezipped({**members, name: _flipped(members[name], index, mask)})
    for name, content in members.items():
        cuts = (range(0, len(content), FORGED_STRIDE) if sample is None
                else sorted(rng.sample(range(len(content)), min(6, len(content)))))
        for length in cuts:
            yield f"{name} cut to {length} bytes", _rezipped({**members, name: content[:length]})


def _sweep(game: SavedGame, cases: Iterable[tuple[str, bytes]],
           check: Callable[[SavedGame, bytes, str], str]) -> dict[str, int]:
    outcomes: dict[str, int] = {}
    for label, data in cases:
        outcome = check(game, data, label)
        outcomes[outcome] = outcomes.get(outcome, 0) + 1
    return outcomes


def test_a_sampled_raw_flip_or_cut_is_refused_or_loads_the_identical_state(game):
    outcomes = _sweep(game, _raw_cases(game.data, sample=150), _refused_or_identical)
    assert outcomes["refused"] > sum(outcomes.values()) // 2 and outcomes.get("identical", 0) > 0, outcomes


@pytest.mark.slow
def test_every_raw_flip_or_cut_is_refused_or_loads_the_identical_state(game):
    outcomes = _sweep(game, _raw_cases(game.data, sample=None), _refused_or_identical)
    assert outcomes["refused"] > sum(outcomes.values()) // 2 and outcomes.get("identical", 0) > 0, outcomes


def test_a_sampled_forged_flip_or_cut_is_refused_or_loads_a_state_that_runs(game):
    outcomes = _sweep(game, _forged_cases(game.data, sample=60), _refused_or_runs)
    assert outcomes.get("refused", 0) > 0 and outcomes.get("runs", 0) > 0, outcomes


@pytest.mark.slow
def test_every_forged_flip_or_cut_is_refused_or_loads_a_state_that_runs(game):
    outcomes = _sweep(game, _forged_cases(game.data, sample=None), _refused_or_runs)
    assert outcomes.get("refused", 0) > 0 and outcomes.get("runs", 0) > 0, outcomes
