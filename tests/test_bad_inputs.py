"""The bad-input catalogue: every row of README's table is a test, and the table matches.

Each entry: what is wrong, the exception class, a fragment its message must contain,
and a function that provokes it in ``tmp``.  Errors must leave state unchanged; the
facade rows check that through ``state_hash``.
"""

from __future__ import annotations

import re
import textwrap
from pathlib import Path
from typing import Callable

import numpy as np
import pytest

from pixel_terrain.systems.scenes import load_scene
from pixel_terrain.engine import Material, Sandbox
from pixel_terrain.engine.imagemap import write_png

ROOT = Path(__file__).resolve().parent.parent


def _scene(tmp: Path, text: str) -> Callable[[], object]:
    path = tmp / "bad.toml"
    path.write_text(textwrap.dedent(text))
    return lambda: load_scene(str(path))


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
    ("destruction resolution outside 1..8", "ValueError", "destruction_resolution must be an int 1..8",
     lambda tmp: lambda: Sandbox(10, 10, destruction_resolution=9)),
    ("unknown kernels or debris mode", "ValueError", "kernels must be one of",
     lambda tmp: lambda: Sandbox(10, 10, kernels="gpu")),
    ("unknown integrator or normal window", "ValueError", "integrator must be one of",
     lambda tmp: lambda: Sandbox(10, 10, integrator="verlet")),
    ("settle not a bool", "ValueError", "settle must be True or False",
     lambda tmp: lambda: Sandbox(10, 10, settle="yes")),
    ("repose outside (0, 90) degrees", "ValueError", "repose must be None",
     lambda tmp: lambda: Material(9, "steep", (1,), repose=90.0)),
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
    ("replay file truncated or foreign", "SaveError", "not a replay file",
     lambda tmp: lambda: __import__("systems.replay", fromlist=["Replay"]).Replay.read(
         _bytes_file(tmp, "x.replay", b"hello"))),
]


@pytest.mark.parametrize("what, error, fragment, provoke", CATALOGUE, ids=[row[0] for row in CATALOGUE])
def test_each_bad_input_gets_its_error(tmp_path, what, error, fragment, provoke):
    with pytest.raises(ValueError) as raised:
        provoke(tmp_path)()
    assert type(raised.value).__name__ == error
    assert fragment in str(raised.value)


def test_the_readme_table_is_the_catalogue():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    section = readme.split("### Bad input", 1)[1].split("\n## ", 1)[0]
    rows = re.findall(r"^\| (.+?) \| `(\w+)` \| (.+?) \|$", section, re.M)
    assert [(what, error, fragment.strip("`").replace("\\|", "|")) for what, error, fragment in rows] == \
        [(what, error, fragment) for what, error, fragment, _ in CATALOGUE]


def readme_table() -> str:
    """The table for README.md, generated from the catalogue (python -c to refresh it)."""
    lines = ["| bad input | error | message contains |", "|---|---|---|"]
    lines += [f"| {what} | `{error}` | `{fragment.replace('|', chr(92) + '|')}` |"
              for what, error, fragment, _ in CATALOGUE]
    return "\n".join(lines)
