"""docs/extending.md cannot go stale: its code blocks are the example files, and they run."""

from __future__ import annotations

import re
import sys
import types
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from examples.plugins import ash, cluster_bomb, glass, wind
from pixel_terrain.components import Bullet, Intent
from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.ecs.events import EXPLOSION
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.systems.game import FixedController, entities_with, game_plugin, spawn_player
from pixel_terrain.systems.materials import ALL_MATERIAL_PLUGINS
from pixel_terrain.systems.scenes import load_scene
from pixel_terrain.systems.weapons import ALL_WEAPON_PLUGINS, rifle

ROOT = Path(__file__).resolve().parent.parent
GUIDE = (ROOT / "docs" / "extending.md").read_text(encoding="utf-8")
EXAMPLES = [cluster_bomb, ash, glass, wind]


def test_every_included_file_block_is_the_file_itself():
    included = re.findall(r"<!-- file: (\S+) -->\n```\w+\n(.*?)```", GUIDE, re.S)
    assert {path for path, _ in included} == {"examples/plugins/cluster_bomb.py", "examples/plugins/ash.py",
                                              "examples/plugins/glass.py", "examples/plugins/wind.py",
                                              "examples/plugins/windy.toml"}
    for path, block in included:
        assert block == (ROOT / path).read_text(encoding="utf-8"), f"{path} differs from the guide"


def test_the_guide_assembly_example_runs():
    block = re.findall(r"```python\n(.*?)```", GUIDE, re.S)[0]
    namespace: dict[str, object] = {}
    exec(compile(block, "extending.md", "exec"), namespace)
    sb = namespace["sb"]
    try:
        assert {"burst_clusters", "crumble_ash", "shatter_glass", "react_tnt"} <= set(sb.systems)
        assert "ash" in sb.materials and "glass" in sb.materials
    finally:
        sb.close()


def test_cluster_bomb_bursts_into_bomblets_that_make_craters_beside_every_shipped_weapon():
    with Sandbox(400, 200, seed=2, destruction_resolution=1,
                 plugins=[physics_plugin, game_plugin, *ALL_WEAPON_PLUGINS, cluster_bomb]) as sb:
        sb.paint_rect(0, 150, 400, 50, "dirt")
        player = spawn_player(sb, 60, 140, FixedController(Intent(aim_x=200, aim_y=150, fire=True)))
        with sb.world():
            import esper
            from pixel_terrain.components import Arsenal
            arsenal = esper.component_for_entity(player, Arsenal)
            arsenal.active = len(arsenal.weapons) - 1  # the cluster bomb: registered last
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
        ash_id = sb.materials.resolve("ash")
        ash_rows = np.flatnonzero((grid == ash_id).any(axis=1))
        assert ash_rows.min() >= 40  # it fell and piled on the rock
        assert (grid == ash_id).sum() + len(sb.pixels) == 50


def test_glass_shatters_around_a_blast_that_touches_it():
    with Sandbox(80, 60, plugins=[physics_plugin, glass]) as sb:
        sb.paint_rect(0, 50, 80, 10, "rock")
        sb.paint_rect(30, 20, 6, 30, "glass")
        before = sb.census()
        sb.queue_explosion(33, 48, 3)      # touches the foot of the tower
        sb.step()
        glass_id = sb.materials.resolve("glass")
        left = int((sb.terrain.material_grid() == glass_id).sum())
        assert left < 180 - 3 * 3 * 4       # far more than the blast itself carved
        assert sb.census().balanced and sb.census().created == before.created


def test_wind_is_an_effect_only_scenes_that_list_it_schedule(tmp_path):
    with load_scene(ROOT / "examples" / "plugins" / "windy.toml") as sb:
        assert "blow" in sb.systems and "shatter_glass" in sb.systems and "burst_clusters" in sb.systems
        kinds = sb.resource("weapon_kinds")
        assert set(kinds) == {"rifle", "cluster bomb"}
        sb.step(30)
        assert sb.census().balanced
    with Sandbox(8, 8, plugins=[physics_plugin, wind]) as sb:
        assert "blow" not in sb.systems  # registered as an effect, not scheduled


def test_every_shipped_plugin_and_every_example_share_one_unambiguous_schedule():
    with Sandbox(64, 64, plugins=[physics_plugin, game_plugin, *ALL_WEAPON_PLUGINS, *ALL_MATERIAL_PLUGINS,
                                  *EXAMPLES]) as sb:
        systems = sb.systems
        assert systems.index("burst_clusters") < systems.index("throw_bomblets")
        assert systems.index("detonate") < systems.index("shatter_glass")
        assert systems.index("detonate") < systems.index("react_tnt")
        sb.explode(30, 30, 5)
        sb.step()
        assert sb.events.emitted(EXPLOSION)


def test_rifle_alone_with_the_examples_keeps_the_schedule_unambiguous():
    with Sandbox(50, 50, plugins=[physics_plugin, game_plugin, rifle, cluster_bomb, ash]) as sb:
        assert sb.systems[-2:] == ("crumble_ash", "settle")  # settle runs after every reaction


# ------------------------------------------------------------------ the scenes reference
SCENES_PAGE = (ROOT / "docs" / "scenes.md").read_text(encoding="utf-8")
SCENE_ARRAYS = ("rects", "players", "emitters", "events")


def _documented_keys(section: str) -> set[str]:
    """First-column keys of the markdown tables in one part of the reference."""
    keys: set[str] = set()
    for cell in re.findall(r"^\| (`[^|]+`) \|", section, re.M):
        keys |= set(re.findall(r"`(\w+)`", cell))
    return keys


def _reference_part(heading: str) -> str:
    part = SCENES_PAGE.split("## Every key", 1)[1].split(f"### {heading}\n", 1)[1]
    return part.split("\n### ", 1)[0]


def _valid_keys(tmp_path: Path, text: str) -> set[str]:
    """The keys the loader itself accepts where the scene has a key ``bogus``."""
    scene = tmp_path / "probe.toml"
    scene.write_text(text, encoding="utf-8")
    with pytest.raises(ValueError, match="bogus: unknown key; valid keys") as raised:
        load_scene(scene).close()
    return set(re.findall(r"'(\w+)'", str(raised.value).split("valid keys:", 1)[1]))


ALL_EFFECTS = 'effects = ["gravity", "stick", "players", "emitters", "events"]\n'


def test_the_scenes_reference_lists_every_top_level_key(tmp_path):
    documented = _documented_keys(_reference_part("Top level")) | {"world", "terrain", "simulation", *SCENE_ARRAYS}
    assert _valid_keys(tmp_path, ALL_EFFECTS + "bogus = 1\n") == documented


@pytest.mark.parametrize("table", ["world", "simulation"])
def test_the_scenes_reference_lists_every_key_of_a_table(tmp_path, table):
    assert _valid_keys(tmp_path, ALL_EFFECTS + f"[{table}]\nbogus = 1\n") == \
        _documented_keys(_reference_part(f"`[{table}]`"))


@pytest.mark.parametrize("source", ["procedural", "png", "empty"])
def test_the_scenes_reference_lists_every_terrain_key_of_each_source(tmp_path, source):
    part = _reference_part("`[terrain]`")
    common = _documented_keys(part.split("\nWith ", 1)[0])
    own = part.split(f'With `source = "{source}"`', 1)[1].split("\nWith ", 1)[0]
    image = tmp_path / "map.png"
    Image.new("RGB", (8, 8)).save(image)
    extra = f'path = "{image.name}"\n' if source == "png" else ""
    assert _valid_keys(tmp_path, ALL_EFFECTS + f'[world]\nwidth = 8\nheight = 8\n[terrain]\nsource = "{source}"\n'
                       + extra + "bogus = 1\n") == common | _documented_keys(own)


@pytest.mark.parametrize("array", SCENE_ARRAYS)
def test_the_scenes_reference_lists_every_key_of_an_entity_array(tmp_path, array):
    assert _valid_keys(tmp_path, ALL_EFFECTS + f"[[{array}]]\nbogus = 1\n") == \
        _documented_keys(_reference_part(f"`[[{array}]]`"))


def test_the_old_docs_examples_import_still_names_the_same_modules():
    import docs.examples
    import docs.examples.wind
    assert docs.examples.ash is ash and docs.examples.wind is wind


# ------------------------------------------------------------------ every page's code runs
SNIPPET = re.compile(r'^--8<-- "([^"]+)"$', re.M)
PAGES = sorted(p for p in (ROOT / "docs").rglob("*.md") if "api" not in p.relative_to(ROOT / "docs").parts)
PAGE_BLOCKS = [(page, i, block) for page in PAGES
               for i, block in enumerate(re.findall(r"```python\n(.*?)```", page.read_text(encoding="utf-8"), re.S))]


def test_the_guides_have_code_to_run():
    assert {page.name for page, _, _ in PAGE_BLOCKS} >= {"getting-started.md", "tutorial.md", "extending.md",
                                                         "schedule.md", "game-layer.md", "physics.md"}


@pytest.mark.parametrize("page, index, block", PAGE_BLOCKS,
                         ids=[f"{p.relative_to(ROOT / 'docs')}:{i}" for p, i, _ in PAGE_BLOCKS])
def test_every_python_block_of_the_docs_runs(page, index, block, monkeypatch):
    import esper
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    monkeypatch.setenv("SDL_AUDIODRIVER", "dummy")
    monkeypatch.chdir(ROOT)   # blocks name repository files (examples/maps/...) from the top folder
    # A snippet line (the site includes the file there) runs as the file itself.
    source = SNIPPET.sub(lambda m: (ROOT / m.group(1)).read_text(encoding="utf-8"), block)
    module = types.ModuleType(f"docs_block_{page.stem.replace('-', '_')}_{index}")
    monkeypatch.setitem(sys.modules, module.__name__, module)   # dataclasses look their module up
    included = SNIPPET.findall(block)
    module.__file__ = str(ROOT / included[0]) if included else str(page)   # an included file runs as itself
    namespace = module.__dict__
    worlds = set(esper.list_worlds())
    exec(compile(source, f"{page.name} block {index}", "exec"), namespace)
    for value in namespace.values():   # a block that leaves a sandbox open (no `with`) is closed here
        if type(value).__name__ == "Sandbox" and callable(getattr(value, "close", None)):
            value.close()
    assert set(esper.list_worlds()) <= worlds


def test_every_snippet_the_site_includes_exists():
    for page in PAGES:
        for target in SNIPPET.findall(page.read_text(encoding="utf-8")):
            assert (ROOT / target).is_file(), f"{page.name} includes {target}"
