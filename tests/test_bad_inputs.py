"""The bad-input catalogue: every row of the table in docs/saves.md is a test, and the table matches.

Each entry: what is wrong, the exception class, a fragment its message must contain,
and a function that provokes it in ``tmp``.  Errors must leave state unchanged; the
facade rows check that through ``state_hash``.
"""

from __future__ import annotations

import json
import re
import textwrap
import zipfile
from pathlib import Path
from collections.abc import Callable

import numpy as np
import pytest

from pixel_terrain.systems.scenes import load_scene
from pixel_terrain.components import Intent, Weapon
from pixel_terrain.engine import Material, Sandbox, StepError
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.systems.game import FixedController, game_plugin, spawn_player
from pixel_terrain.systems.replay import Replay
from pixel_terrain.engine.io.imagemap import write_png

ROOT = Path(__file__).resolve().parent.parent


def _scene(tmp: Path, text: str | bytes) -> Callable[[], object]:
    path = tmp / "bad.toml"
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(textwrap.dedent(text))
    return lambda: load_scene(str(path))


def _game(call: Callable[[Sandbox], object]) -> Callable[[], object]:
    """A sandbox with the game layer and a player whose controller sprays glue, which
    this world (no material plugins) lacks; ``call`` must leave the state unchanged."""
    def run() -> object:
        with Sandbox(40, 30, seed=1, plugins=[physics_plugin, game_plugin]) as sb:
            sb.paint_rect(0, 20, 40, 10, "dirt")
            spawn_player(sb, 10, 10, FixedController(Intent(aim_x=30, aim_y=25, spray=True,
                                                            spray_material="glue")))
            before = sb.state_hash()
            try:
                return call(sb)
            finally:
                assert sb.state_hash() == before, "a failed step changed the sandbox"
    return run


def _replay_file(tmp: Path, **fields: object) -> Path:
    body = {"format": "pixel-terrain-replay", "version": 1, "controlled": [], "frames": [],
            "elapsed": [], "hashes": [], "intents": [], **fields}
    path = tmp / "edited.replay"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("start.save", b"")
        archive.writestr("replay.json", json.dumps(body))
    return path


def _png(tmp: Path, name: str, shape: tuple[int, ...]) -> Path:
    path = tmp / name
    write_png(path, np.full(shape, 200, dtype=np.uint8))
    return path


def _facade(call: Callable[[Sandbox], object]) -> Callable[[], object]:
    def run() -> object:
        with Sandbox(40, 30, seed=1) as sb:
            sb.paint_rect(0, 20, 40, 10, "dirt")
            sb.spray(5, 5, 100, 0, 5, "sand")
            before = sb.state_hash()
            try:
                return call(sb)
            finally:
                assert sb.state_hash() == before, "a rejected call changed the sandbox"
    return run


def _bytes_file(tmp: Path, name: str, content: bytes) -> Path:
    path = tmp / name
    path.write_bytes(content)
    return path


# (what is wrong, exception, message fragment, provoke(tmp))
CATALOGUE: list[tuple[str, str, str, Callable[[Path], Callable[[], object]]]] = [
    ("world size 0 or above 32768", "ValueError", "width must be an int in 1..32768",
     lambda tmp: lambda: Sandbox(0, 10)),
    ("dt outside (0, 1] s, NaN or inf", "ValueError", "dt must be a finite number of seconds in (0, 1]",
     lambda tmp: lambda: Sandbox(10, 10, dt=float("nan"))),
    ("destruction resolution outside 1..8", "ValueError", "destruction_resolution must be an int in 1..8",
     lambda tmp: lambda: Sandbox(10, 10, destruction_resolution=9)),
    ("unknown kernels or debris mode", "ValueError", "kernels must be one of",
     lambda tmp: lambda: Sandbox(10, 10, kernels="gpu")),
    ("unknown integrator or normal window", "ValueError", "integrator must be one of",
     lambda tmp: lambda: Sandbox(10, 10, integrator="verlet")),
    ("settle not a bool", "ValueError", "settle must be True or False",
     lambda tmp: lambda: Sandbox(10, 10, settle="yes")),
    ("repose outside (0, 90) degrees", "ValueError", "repose must be None",
     lambda tmp: lambda: Material(9, "steep", (1,), repose=90.0)),
    ("bearing not None nor an int in 1..2^30", "ValueError", "bearing must be None",
     lambda tmp: lambda: Material(9, "paper", (1,), bearing=0)),
    ("NaN or inf position", "ValueError", "x must be a finite number",
     lambda tmp: _facade(lambda sb: sb.explode(float("nan"), 5, 3))),
    ("NaN, inf or huge (over 10^6 px/s) velocity", "ValueError", "vx must be a finite number",
     lambda tmp: _facade(lambda sb: sb.spray(5, 5, float("inf"), 0, 1, "sand"))),
    ("negative radius", "ValueError", "radius must be in 0..",
     lambda tmp: _facade(lambda sb: sb.explode(5, 5, -1))),
    ("negative count", "ValueError", "count must be an int",
     lambda tmp: _facade(lambda sb: sb.spray(5, 5, 0, 0, -3, "sand"))),
    ("negative or zero rectangle size", "ValueError", "w must be an int >= 1",
     lambda tmp: _facade(lambda sb: sb.paint_rect(0, 0, 0, 5, "dirt"))),
    ("spray position outside the world", "ValueError", "x must be inside the world",
     lambda tmp: _facade(lambda sb: sb.spray(99, 5, 0, 0, 1, "sand"))),
    ("unknown material name or id", "ValueError", "material must be one of",
     lambda tmp: _facade(lambda sb: sb.paint_rect(0, 0, 5, 5, "lava"))),
    ("spraying air", "ValueError", "material must be solid to spray",
     lambda tmp: _facade(lambda sb: sb.spray(5, 5, 0, 0, 1, "air"))),
    ("step count negative", "ValueError", "n must be an int",
     lambda tmp: _facade(lambda sb: sb.step(-1))),
    ("advance by NaN or negative seconds", "ValueError", "seconds must be a finite number >= 0",
     lambda tmp: _facade(lambda sb: sb.advance(-0.5))),
    ("terrain file that is not a PNG", "PNGError", "not a PNG",
     lambda tmp: lambda: Sandbox.from_png(str(_bytes_file(tmp, "map.png", b"GIF89a...")))),
    ("truncated PNG", "PNGError", "truncated",
     lambda tmp: lambda: Sandbox.from_png(str(_bytes_file(
         tmp, "cut.png", _png(tmp, "whole.png", (20, 30, 4)).read_bytes()[:60])))),
    ("material mask of another size", "ValueError", "they must match",
     lambda tmp: lambda: Sandbox.from_png(str(_png(tmp, "map.png", (20, 30, 4))),
                                          mask=str(_png(tmp, "mask.png", (21, 30, 3))))),
    ("mask colour that names no material", "ValueError", "name no material",
     lambda tmp: lambda: Sandbox.from_png(str(_png(tmp, "map.png", (20, 30, 4))),
                                          mask=str(_png(tmp, "mask.png", (20, 30, 3))))),
    ("air key colour not R,G,B in 0..255", "ValueError", "air_colour must be three ints",
     lambda tmp: lambda: Sandbox.from_png(str(_png(tmp, "map.png", (20, 30, 3))), air_colour=(0, 0, 300))),
    ("scene: unknown effect", "SceneError", "effects: unknown 'lasers'; valid choices",
     lambda tmp: _scene(tmp, 'effects = ["lasers"]')),
    ("scene: unknown key", "SceneError", "[world] depth: unknown key; valid keys",
     lambda tmp: _scene(tmp, 'effects = ["stick"]\n[world]\ndepth = 3')),
    ("scene: value of the wrong type or out of range", "SceneError", "[simulation] dt: must be in",
     lambda tmp: _scene(tmp, 'effects = ["stick"]\n[simulation]\ndt = 5.0')),
    ("scene: entities without their effect", "SceneError", "needs the effect 'emitters'",
     lambda tmp: _scene(tmp, 'effects = ["stick"]\n[[emitters]]\nx = 1')),
    ("scene: not TOML", "SceneError", "not valid TOML",
     lambda tmp: _scene(tmp, 'effects = [')),
    ("save file empty", "SaveError", "empty file",
     lambda tmp: lambda: Sandbox.load(str(_bytes_file(tmp, "x.save", b"")))),
    ("save file truncated or foreign", "SaveError", "not a save file",
     lambda tmp: lambda: Sandbox.load(str(_bytes_file(tmp, "x.save", b"PK\x03\x04 garbage")))),
    ("save naming a plugin no registry knows (`sys:exit`)", "SaveError", "'sys:exit' is not a known plugin",
     lambda tmp: lambda: Sandbox.load(_edited_save(tmp, lambda h, a: h.update(plugins=[["sys:exit", {}]])))),
    ("save with a NaN pixel position", "SaveError", "pixels_x holds non-finite values",
     lambda tmp: lambda: Sandbox.load(_edited_save(tmp, lambda h, a: a["pixels_x"].__setitem__(0, float("nan"))))),
    ("save whose ledger does not balance", "SaveError", "ledger does not balance",
     lambda tmp: lambda: Sandbox.load(_edited_save(tmp, lambda h, a: h["ledger"].__setitem__(0, 10**6)))),
    ("replay file truncated or foreign", "ReplayError", "not a replay file",
     lambda tmp: lambda: Replay.read(_bytes_file(tmp, "x.replay", b"hello"))),
    ("replay field of the wrong type or out of range", "ReplayError",
     "corrupt replay: ValueError: frames must be a list",
     lambda tmp: lambda: Replay.read(_replay_file(tmp, frames="many"))),
    ("world above 2^26 cells (8192x8192)", "ValueError", "width * height must be at most 67,108,864 cells",
     lambda tmp: lambda: Sandbox(8192, 8193)),
    ("dt beyond float range (10**400)", "ValueError", "dt must be a finite number of seconds in (0, 1]",
     lambda tmp: lambda: Sandbox(10, 10, dt=10 ** 400)),
    ("terrain query at a fractional, infinite or non-number cell", "ValueError",
     "x must be an integer cell coordinate",
     lambda tmp: _facade(lambda sb: sb.terrain.is_solid(1.5, 5))),
    ("terrain normals at cells beyond ±2^40", "ValueError", "xs must be integer cell coordinates in -2**40..2**40",
     lambda tmp: _facade(lambda sb: sb.terrain.normals([1e30], [5]))),
    ("intent with a NaN or huge aim", "ValueError", "Intent.aim_x must be a finite number in -1e+09..1e+09",
     lambda tmp: lambda: Intent(aim_x=float("nan"))),
    ("weapon or sprayer with interval 0 (would fire forever)", "ValueError",
     "Weapon.fire_interval must be a finite number in (0, 1e+06]",
     lambda tmp: lambda: Weapon(fire_interval=0.0)),
    ("a system raising mid-step (intent sprays a material the world lacks)", "StepError",
     "system 'read_intents' (INPUT phase) failed in step 0: ValueError: intent.spray_material must be one of",
     lambda tmp: _game(lambda sb: sb.step())),
    ("scene: an array item that is not a table", "SceneError", "[[rects]] #1: expected a table",
     lambda tmp: _scene(tmp, 'effects = ["stick"]\nrects = [1, 2]')),
    ("scene: not UTF-8", "SceneError", "not UTF-8",
     lambda tmp: _scene(tmp, b'effects = ["stick"]\nname = "caf\xe9"')),
    ("scene: emitter of air", "SceneError", "material: must be a solid material (an emitter creates matter)",
     lambda tmp: _scene(tmp, 'effects = ["emitters"]\n[[emitters]]\nmaterial = "air"')),
    ("scene: world above 2^26 cells", "SceneError", "[world] width: width * height must be at most",
     lambda tmp: _scene(tmp, 'effects = ["stick"]\n[world]\nwidth = 32768\nheight = 32768')),
]


def _edited_save(tmp, edit):
    """A small valid save, decoded, changed by ``edit(header, arrays)`` and written again."""
    import io
    import json

    from pixel_terrain.engine.io.persist import read_bytes
    with Sandbox(8, 8) as sb:
        sb.paint_rect(0, 6, 8, 2, "dirt")
        sb.spray(2, 1, 10, 0, 3, "sand")
        sb.save(tmp / "good.save")
    header, arrays = read_bytes((tmp / "good.save").read_bytes(), "good")
    arrays = {k: v.copy() for k, v in arrays.items()}
    edit(header, arrays)
    buffer = io.BytesIO()
    np.savez_compressed(buffer, header=np.frombuffer(json.dumps(header).encode(), dtype=np.uint8), **arrays)
    (tmp / "edited.save").write_bytes(buffer.getvalue())
    return str(tmp / "edited.save")


@pytest.mark.parametrize("what, error, fragment, provoke", CATALOGUE, ids=[row[0] for row in CATALOGUE])
def test_each_bad_input_gets_its_error(tmp_path, what, error, fragment, provoke):
    # A StepError (a RuntimeError) is the one non-ValueError: the step's arguments were
    # fine, a system failed -- and the step was undone.
    with pytest.raises((ValueError, StepError)) as raised:
        provoke(tmp_path)()
    assert type(raised.value).__name__ == error
    assert fragment in str(raised.value)


def test_the_documented_table_is_the_catalogue():
    page = (ROOT / "docs" / "saves.md").read_text(encoding="utf-8")
    section = page.split("### Bad input", 1)[1].split("\n## ", 1)[0]
    rows = re.findall(r"^\| (.+?) \| `(\w+)` \| (.+?) \|$", section, re.M)
    assert [(what, error, fragment.strip("`").replace("\\|", "|")) for what, error, fragment in rows] == \
        [(what, error, fragment) for what, error, fragment, _ in CATALOGUE]


def readme_table() -> str:
    """The table for docs/saves.md, generated from the catalogue (python -c to refresh it)."""
    lines = ["| bad input | error | message contains |", "|---|---|---|"]
    lines += [f"| {what} | `{error}` | `{fragment.replace('|', chr(92) + '|')}` |"
              for what, error, fragment, _ in CATALOGUE]
    return "\n".join(lines)
