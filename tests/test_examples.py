"""examples/: every example is short and runs headless (no audio device, no banner), the drill
plugin's entry point loads, and the Worms-style map behaves like one."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

from pixel_terrain.components import Player  # noqa: E402
from pixel_terrain.engine import Sandbox  # noqa: E402
from pixel_terrain.systems.game import box_blocked, box_cells  # noqa: E402
from pixel_terrain.systems.spawn import standing_spot  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
WORMS_MAP = EXAMPLES / "maps" / "worms-isle.png"


GALLERY = {  # script -> (arguments, what its last line starts with, the view's size)
    "game.py": (["--frames", "40"], "game: 40 frames on worms-isle.png", (960, 540)),
    "sand_toy.py": (["--frames", "90"], "sand toy: 90 frames;", (640, 360)),
    "map_viewer.py": (["--frames", "30"], "map viewer: 30 frames on worms-isle.png: 1500x700", (960, 540)),
    "duel.py": (["--frames", "600"], "duel: turn ", (960, 540)),
}
DRILL = EXAMPLES / "drill-plugin"


def _headless_env() -> dict[str, str]:
    """The dummy video driver and nothing else: no audio driver chosen, no banner switch set,
    so an example that opened the mixer or imported pygame bare would show it."""
    env = dict(os.environ, SDL_VIDEODRIVER="dummy")
    for name in ("SDL_AUDIODRIVER", "PYGAME_HIDE_SUPPORT_PROMPT", "PYTHONPATH"):
        env.pop(name, None)
    return env


@pytest.mark.parametrize("source", [*GALLERY, "plugins/cluster_bomb.py", "plugins/ash.py", "plugins/glass.py",
                                    "plugins/wind.py", "drill-plugin/pixel_terrain_drill.py"])
def test_every_example_is_at_most_80_lines(source):
    assert len((EXAMPLES / source).read_text(encoding="utf-8").splitlines()) <= 80


@pytest.mark.slow
@pytest.mark.parametrize("script", GALLERY)
def test_every_gallery_example_runs_headless_quietly_and_writes_its_screenshot(tmp_path, script):
    arguments, expected, size = GALLERY[script]
    shot = tmp_path / "shot.png"
    done = subprocess.run([sys.executable, str(EXAMPLES / script), *arguments, "--screenshot", str(shot)],
                          cwd=tmp_path, env=_headless_env(), capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[-1].startswith(expected), done.stdout
    if script == "duel.py":   # the bots' duel ends: health taken, knockback, a player out
        assert done.stdout.splitlines()[-1].endswith(" out"), done.stdout
    assert "pygame-ce" not in done.stdout and "Hello from the pygame community" not in done.stdout  # no banner
    assert "ALSA" not in done.stderr and "audio" not in done.stderr.lower(), done.stderr  # no mixer opened
    with Image.open(shot) as image:
        assert image.size == size
        colours = np.unique(np.asarray(image.convert("RGB")).reshape(-1, 3), axis=0)
        assert len(colours) > 16  # a drawn frame, not a blank one
    assert sorted(path.name for path in tmp_path.iterdir()) == ["shot.png"]  # nothing else left behind


@pytest.mark.slow
def test_the_drill_is_its_own_distribution_whose_entry_point_the_registry_and_scenes_find(tmp_path):
    """The drill's pyproject declares its entry point; metadata written from that declaration
    (what installing it writes) makes the plugin registry, a scene and a save find it by name.
    (.ci/wheel-check installs the distribution itself with pip.)"""
    import tomllib
    project = tomllib.loads((DRILL / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    points = project["entry-points"]["pixel_terrain.plugins"]
    assert points == {"drill": "pixel_terrain_drill"}
    info = tmp_path / f"pixel_terrain_drill-{project['version']}.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {project['name']}\nVersion: {project['version']}\n")
    (info / "entry_points.txt").write_text("[pixel_terrain.plugins]\n" +
                                           "".join(f"{k} = {v}\n" for k, v in points.items()))
    (tmp_path / "pixel_terrain_drill.py").write_bytes((DRILL / "pixel_terrain_drill.py").read_bytes())
    (tmp_path / "drilling.toml").write_text(
        'effects = ["gravity", "stick", "explosions", "weapons"]\nweapons = ["rifle", "drill"]\n'
        '[world]\nwidth = 200\nheight = 100\n[terrain]\nsource = "empty"\n'
        '[[rects]]\nx = 0\ny = 60\nw = 200\nh = 40\nmaterial = "rock"\n[[players]]\nx = 20\ny = 50\n')
    check = """
import sys
from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.ecs import plugins
from pixel_terrain.systems.scenes import load_scene
assert plugins.installed()["drill"] == "pixel_terrain_drill", plugins.installed()
with load_scene("drilling.toml") as sb:
    assert list(sb.resource("weapon_kinds")) == ["rifle", "drill"]
    sb.step(5)
    sb.save("drilling.save")
    expected = sb.state_hash()
with Sandbox.load("drilling.save") as loaded:   # the save names the drill; the registry finds it
    assert loaded.state_hash() == expected
print("drill found")
"""
    env = dict(_headless_env(), PYTHONPATH=str(tmp_path))
    done = subprocess.run([sys.executable, "-c", check], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "drill found"


def test_a_drill_bullet_bores_through_rock_then_bursts_into_bomblets(monkeypatch):
    monkeypatch.syspath_prepend(str(DRILL))
    import pixel_terrain_drill
    from pixel_terrain.components import Bullet, Intent
    from pixel_terrain.engine.physics import physics_plugin
    from pixel_terrain.systems.game import FixedController, entities_with, game_plugin, spawn_player
    from pixel_terrain.systems.projectiles import bullet_hits

    with Sandbox(300, 200, gravity=0.0, plugins=[physics_plugin, game_plugin, pixel_terrain_drill]) as sb:
        sb.paint_rect(100, 0, 200, 200, "rock")            # a rock wall from x = 100
        spawn_player(sb, 40, 100, FixedController(Intent(aim_x=299, aim_y=100, fire=True)))
        for _ in range(30):
            sb.step()
            assert sb.census().balanced
            if bullet_hits(sb):
                break
        (x, y), = bullet_hits(sb)                            # one drill bullet burst ...
        assert (x, y) == (100 + pixel_terrain_drill.DEPTH, 100)  # ... in the cell after the 80 it bored
        assert len(entities_with(sb, Bullet)) == 4           # and threw its four bomblets,
        for _ in range(120):                                  # which burst in turn where they land
            sb.step()
            assert sb.census().balanced
            if not entities_with(sb, Bullet):
                break
        assert len(bullet_hits(sb)) == 5


def test_the_worms_map_is_a_24_bit_image_with_overhangs_and_black_air():
    with Image.open(WORMS_MAP) as image:
        assert image.mode == "RGB" and 1400 <= image.width <= 1600 and 600 <= image.height <= 800
        rgb = np.asarray(image)
    solid = rgb.any(axis=2)
    # An overhang: some column has solid above air above solid.
    below_air = np.logical_or.accumulate(solid, axis=0) & ~solid
    assert (below_air & np.roll(solid, -1, axis=0))[:-1].any()
    with Sandbox.from_png(str(WORMS_MAP)) as sb:
        assert "key colour" in sb.terrain.source and "0,0,0" in sb.terrain.source
        assert sb.terrain.solid_count() == int(solid.sum())


@pytest.mark.parametrize("column", [100, 375, 750, 1200, 1450])
def test_a_player_spawned_on_the_worms_map_stands_on_its_ground(column):
    with Sandbox.from_png(str(WORMS_MAP)) as sb:
        player = Player()
        x, y = standing_spot(sb.terrain, column, player.width, player.height)
        left, top = box_cells(player, x, y)
        assert not box_blocked(sb, player, left, top) and box_blocked(sb, player, left, top + 1)
        assert abs(x - column) <= 256
