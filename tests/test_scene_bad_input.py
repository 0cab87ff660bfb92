"""Scenes under bad input: every bad value is a SceneError naming file and key.

(That every shipped scene runs the demo's 600 headless frames, offering only the
materials it loads, is in tests/test_demo.py.)"""

from __future__ import annotations

import copy
import math
import tomllib
from typing import Any

import pytest

from pixel_terrain.engine.world.terrain import MAX_WORLD_CELLS
from pixel_terrain.systems.scenes import SceneError, load_scene
from helpers import write_file

SMALL = '''
name = "small"
effects = ["gravity", "stick", "bounce", "explosions", "players", "spray", "emitters", "events"]
materials = ["rubber"]

[world]
width = 64
height = 48
seed = 3

[terrain]
source = "procedural"
seed = 5

[simulation]
dt = 0.016
destruction_resolution = 2
normal_radius = 3
gravity = 900.0
debris = "ejecta"
max_steps_per_advance = 4

[[rects]]
x = 0
y = 40
w = 64
h = 8
material = "metal"

[[players]]
x = 20.0
y = 10.0

[[emitters]]
x = 30.0
y = 2.0
width = 4.0
height = 1.0
rate = 200.0
vx = 10.0
vy = 0.0
spread = 5.0
material = "sand"

[[events]]
at = 0.05
x = 32.0
y = 40.0
radius = 6.0
debris_speed = 300.0
'''


def _toml(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float) and math.isnan(value):
        return "nan"
    if isinstance(value, str):
        return '"' + value + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + "}"
    return repr(value)


def _dump(data: dict[str, Any]) -> str:
    """Enough of a TOML writer for the scene format (inline tables for arrays of tables)."""
    return "\n".join(f"{key} = {_toml(value)}" for key, value in data.items()) + "\n"


def _leaves(data: Any, path: tuple = ()) -> list[tuple]:
    if isinstance(data, dict):
        return [leaf for key, value in data.items() for leaf in _leaves(value, path + (key,))]
    if isinstance(data, list) and data and all(isinstance(v, dict) for v in data):
        return [leaf for i, value in enumerate(data) for leaf in _leaves(value, path + (i,))]
    return [path]


BAD_VALUES = [1, -1, 1.5, float("nan"), float("inf"), "x", True, [1], [], {"a": 1}, 10 ** 18]


@pytest.mark.slow
def test_every_bad_value_of_every_key_is_a_scene_error_or_a_working_scene(tmp_path):
    """Each leaf of a scene using every table, replaced by values of other types and
    ranges: loading raises SceneError naming the file, or the scene loads and runs."""
    base = tomllib.loads(SMALL)
    leaves = _leaves(base) + [("rects",), ("players",), ("effects", 0), ("world",)]
    tried = 0
    for leaf in leaves:
        for bad in BAD_VALUES:
            data = copy.deepcopy(base)
            target = data
            for key in leaf[:-1]:
                target = target[key]
            target[leaf[-1]] = bad
            path = write_file(tmp_path, _dump(data))
            tried += 1
            try:
                sb = load_scene(path)
            except SceneError as error:
                assert str(path) in str(error), (leaf, bad, error)
                continue
            except Exception as error:  # pragma: no cover - the failure being tested for
                pytest.fail(f"{leaf} = {bad!r}: {type(error).__name__}: {error}")
            with sb:
                sb.step(3)
                assert sb.census().balanced, (leaf, bad)
    assert tried > 300


def test_rects_of_plain_numbers_are_a_scene_error_not_a_type_error(tmp_path):
    path = write_file(tmp_path, 'effects = ["stick"]\nrects = [1, 2]\n')
    with pytest.raises(SceneError, match=r"scene\.toml: \[\[rects\]\] #1: expected a table"):
        load_scene(path)


def test_players_of_plain_numbers_are_a_scene_error_not_a_type_error(tmp_path):
    path = write_file(tmp_path, 'effects = ["players"]\nplayers = [1]\n')
    with pytest.raises(SceneError, match=r"\[\[players\]\] #1: expected a table"):
        load_scene(path)


def test_a_scene_that_is_not_utf8_is_a_scene_error_naming_the_file(tmp_path):
    path = write_file(tmp_path, b'effects = ["stick"]\nname = "caf\xe9"\n')
    with pytest.raises(SceneError, match=r"scene\.toml: not UTF-8"):
        load_scene(path)


def test_an_emitter_of_air_is_refused_because_it_would_destroy_mass(tmp_path):
    path = write_file(tmp_path, 'effects = ["emitters"]\n[[emitters]]\nx = 1.0\nmaterial = "air"\n')
    with pytest.raises(SceneError, match=r"\[\[emitters\]\] #1 material: must be a solid material"):
        load_scene(path)


def test_an_effects_list_of_numbers_is_a_scene_error(tmp_path):
    path = write_file(tmp_path, 'effects = [1, [2]]\n')
    with pytest.raises(SceneError, match="effects: expected a list of names"):
        load_scene(path)


def test_a_world_above_the_cell_limit_is_a_scene_error_up_front(tmp_path):
    path = write_file(tmp_path, 'effects = ["stick"]\n[world]\nwidth = 32768\nheight = 32768\n')
    with pytest.raises(SceneError, match=f"\\[world\\] width: width \\* height must be at most {MAX_WORLD_CELLS:,}"):
        load_scene(path)


def test_png_terrain_of_air_is_refused_because_its_solid_pixels_are_matter(tmp_path):
    path = write_file(tmp_path, 'effects = ["stick"]\n[world]\nwidth = 8\nheight = 8\n'
                            '[terrain]\nsource = "png"\npath = "map.png"\nmaterial = "air"\n')
    with pytest.raises(SceneError, match=r"\[terrain\] material: must be a solid material"):
        load_scene(path)
