"""docs/extending.md cannot go stale: its code blocks are the example files, and they run."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from pixel_terrain.components import Bullet, Intent
from docs.examples import ash, cluster_bomb
from pixel_terrain.engine import Sandbox
from pixel_terrain.systems.game import FixedController, entities_with, game_plugin, spawn_player
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.systems.weapons import rifle

ROOT = Path(__file__).resolve().parent.parent
GUIDE = (ROOT / "docs" / "extending.md").read_text(encoding="utf-8")


def test_every_included_file_block_is_the_file_itself():
    included = re.findall(r"<!-- file: (\S+) -->\n```python\n(.*?)```", GUIDE, re.S)
    assert {path for path, _ in included} == {"docs/examples/cluster_bomb.py", "docs/examples/ash.py"}
    for path, block in included:
        assert block == (ROOT / path).read_text(encoding="utf-8"), f"{path} differs from the guide"


def test_the_guide_assembly_example_runs():
    block = re.findall(r"```python\n(.*?)```", GUIDE, re.S)[0]
    namespace: dict[str, object] = {}
    exec(compile(block, "extending.md", "exec"), namespace)
    sb = namespace["sb"]
    try:
        assert "burst_clusters" in sb.systems and "crumble_ash" in sb.systems
        assert "ash" in sb.materials
    finally:
        sb.close()


def test_cluster_bomb_bursts_into_bomblets_that_make_craters():
    with Sandbox(400, 200, seed=2, destruction_resolution=1,
                 plugins=[physics_plugin, game_plugin, cluster_bomb]) as sb:
        sb.paint_rect(0, 150, 400, 50, "dirt")
        spawn_player(sb, 60, 140, FixedController(Intent(aim_x=200, aim_y=150, fire=True)))
        bombs_seen = bomblets_seen = 0
        for _ in range(200):
            sb.step()
            bullets = entities_with(sb, Bullet)
            bombs_seen = max(bombs_seen, sum(1 for _, (b,) in bullets if b.radius == 25.0))
            bomblets_seen = max(bomblets_seen, sum(1 for _, (b,) in bullets if b.radius == 10.0))
            assert sb.census().balanced
        assert bombs_seen >= 1 and bomblets_seen >= cluster_bomb.Cluster().bomblets
        surface = sb.terrain.material_grid()[150]
        assert (surface == 0).sum() >= 3  # several holes in the top row of the ground


def test_ash_crumbles_and_settles_without_losing_a_pixel():
    with Sandbox(60, 60, plugins=[physics_plugin, ash]) as sb:
        sb.paint_rect(0, 50, 60, 10, "rock")
        sb.paint_rect(20, 20, 10, 5, "ash")  # a floating slab of ash
        total = sb.census().static
        for _ in range(120):
            sb.step()
            c = sb.census()
            assert c.balanced and c.static + c.dynamic == total
        grid = sb.terrain.material_grid()
        ash_rows = np.flatnonzero((grid == ash.ASH).any(axis=1))
        assert ash_rows.min() >= 40  # it fell and piled on the rock
        assert (grid == ash.ASH).sum() + len(sb.pixels) == 50


def test_rifle_alone_with_the_examples_keeps_the_schedule_unambiguous():
    with Sandbox(50, 50, plugins=[physics_plugin, game_plugin, rifle, cluster_bomb, ash]) as sb:
        assert sb.systems.index("burst_clusters") > sb.systems.index("collide_bullets")
        assert sb.systems[-1] == "crumble_ash"
