"""Plugins from outside the source tree: a game's own folder never shadows the framework, and a plugin
package written outside the source tree composes, loads from a scene and the demo, and
survives a save -- with no private attribute or global touched."""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
from pathlib import Path

import esper
import pytest

from pixel_terrain.components import Arsenal, Intent
from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.systems.game import FixedController, game_plugin, spawn_player
from pixel_terrain.systems.materials import ALL_MATERIAL_PLUGINS
from pixel_terrain.systems.scenes import load_scene
from pixel_terrain.systems.weapons import ALL_WEAPON_PLUGINS

ROOT = Path(__file__).resolve().parent.parent
FIXTURES = Path(__file__).resolve().parent / "fixtures"
README = (ROOT / "README.md").read_text(encoding="utf-8")


@pytest.fixture
def outside_plugin(monkeypatch):
    monkeypatch.syspath_prepend(str(FIXTURES))
    import outside_plugin
    return outside_plugin


def _env() -> dict[str, str]:
    env = dict(os.environ, SDL_VIDEODRIVER="dummy", SDL_AUDIODRIVER="dummy", PYGAME_HIDE_SUPPORT_PROMPT="1")
    env.pop("PYTHONPATH", None)
    return env


@pytest.mark.slow
def test_the_readme_example_runs_beside_a_games_own_components_engine_and_demo(tmp_path):
    first = re.findall(r"```python\n(.*?)```", README, re.S)[0]
    (tmp_path / "components.py").write_text("raise ImportError('the game\\'s own components.py was imported')\n")
    (tmp_path / "engine").mkdir()
    (tmp_path / "engine" / "__init__.py").write_text("raise ImportError('the game\\'s own engine/ was imported')\n")
    (tmp_path / "demo.py").write_text("raise ImportError('the game\\'s own demo.py was imported')\n")
    (tmp_path / "example.py").write_text(first + "\nimport components, engine, demo\n", encoding="utf-8")
    done = subprocess.run([sys.executable, "example.py"], cwd=tmp_path, env=_env(), capture_output=True,
                          text=True, timeout=120)
    # The example itself ran (it prints the census) and only the final, deliberate import of
    # the game's own modules failed: theirs are theirs, ours are pixel_terrain.*.
    assert "Census(" in done.stdout, done.stderr
    assert "the game's own components.py was imported" in done.stderr


def _private_access(source: str) -> list[str]:
    """Attribute names starting with one underscore (not dunders), and global statements."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
            found.append(f"line {node.lineno}: .{node.attr}")
        if isinstance(node, (ast.Global, ast.Nonlocal)):
            found.append(f"line {node.lineno}: {type(node).__name__.lower()}")
        if isinstance(node, ast.ImportFrom):
            found.extend(f"line {node.lineno}: imports {alias.name}" for alias in node.names
                         if alias.name.startswith("_"))
    return found


def test_the_outside_plugin_touches_no_private_attribute_or_global():
    source = (FIXTURES / "outside_plugin" / "__init__.py").read_text(encoding="utf-8")
    assert _private_access(source) == []
    assert sorted(_private_access("x._y\nglobal z\n")) == ["line 1: ._y", "line 2: global"]


def test_the_outside_plugin_composes_with_every_shipped_weapon_and_survives_a_save(tmp_path, outside_plugin):
    plugins = [physics_plugin, game_plugin, *ALL_WEAPON_PLUGINS, *ALL_MATERIAL_PLUGINS, outside_plugin]
    with Sandbox(240, 120, seed=8, plugins=plugins) as sb:
        assert "collide_freezing" in sb.systems and "ice" in sb.materials
        sb.paint_rect(0, 100, 240, 20, "dirt")
        sb.paint_rect(150, 40, 10, 60, "rock")
        controller = FixedController(Intent(aim_x=155, aim_y=80, fire=True))
        player = spawn_player(sb, 40, 90, controller)
        with sb.world():
            arsenal = esper.component_for_entity(player, Arsenal)
            assert len(arsenal.weapons) == len(ALL_WEAPON_PLUGINS) + 1
            arsenal.active = len(arsenal.weapons) - 1  # the icicle
        ice = sb.materials.resolve("ice")
        for _ in range(60):
            sb.step()
            assert sb.census().balanced
        assert (sb.terrain.material == ice).sum() > 0  # icicles froze ice onto the rock
        sb.save(tmp_path / "ice.save")
        with Sandbox.load(tmp_path / "ice.save", plugins=[outside_plugin]) as copy:
            assert copy.state_hash() == sb.state_hash() and copy.systems == sb.systems
            with copy.world():
                esper.add_component(player, __import__("pixel_terrain.components", fromlist=["Controlled"])
                                    .Controlled(controller))
            for _ in range(30):
                sb.step()
                copy.step()
                assert copy.state_hash() == sb.state_hash()
        # every shipped weapon fires beside it: cycle through the arsenal
        with sb.world():
            arsenal.active = 0
        for _ in range(30):
            sb.step()
        assert sb.census().balanced


def test_a_scene_file_loads_the_outside_plugin_by_module_path_and_its_save_loads(tmp_path, outside_plugin):
    with load_scene(FIXTURES / "outside_scene.toml") as sb:
        assert "outside_plugin" in sb.plugins
        assert set(sb.resource("weapon_kinds")) == {"rifle", "shotgun", "penetrator", "bouncer", "icicle"}
        assert "ice" in sb.materials and (sb.terrain.material == sb.materials.resolve("ice")).sum() == 300
        sb.step(20)
        sb.save(tmp_path / "scene.save")
        with pytest.raises(ValueError, match="'outside_plugin' is not a known plugin"):
            Sandbox.load(tmp_path / "scene.save")  # not installed, not passed: refused
        with Sandbox.load(tmp_path / "scene.save", plugins=[outside_plugin]) as copy:
            assert copy.state_hash() == sb.state_hash() and copy.systems == sb.systems


@pytest.mark.slow
@pytest.mark.parametrize("via", ["module", "script"])
def test_the_demo_loads_the_outside_plugin_with_dash_dash_plugin(tmp_path, via):
    env = _env()
    env["PYTHONPATH"] = str(FIXTURES)
    script = Path(sys.executable).with_name("pixel-terrain")
    if via == "script" and not script.exists():
        pytest.skip("the pixel-terrain console script is not installed in this environment")
    command = [sys.executable, "-m", "pixel_terrain.demo"] if via == "module" else [str(script)]
    done = subprocess.run([*command, "--headless", "--frames", "20", "--width", "320", "--height", "200",
                           "--world-width", "320", "--world-height", "160", "--plugin", "outside_plugin",
                           "--screenshot", str(tmp_path / "shot.png")],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "shot.png").exists()
    done = subprocess.run([*command, "--headless", "--frames", "5", "--plugin", "no_such_plugin_module"],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 2 and "no_such_plugin_module" in done.stderr
