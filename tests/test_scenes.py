"""Scenes: exactly the systems their effects call for, and errors that name file and key."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

from pixel_terrain.systems.scenes import load_scene
from pixel_terrain.engine import Sandbox
from pixel_terrain.systems.scenes import EFFECTS, SceneError, list_scenes, resolve_effects
from helpers import write_file

PLAYER_SYSTEMS = {"read_intents", "move_players", "select_weapon"}
BULLET_SYSTEMS = {"move_bullets", "collide_bullets", "fire_weapons"}
EXPLOSION_SYSTEMS = {"detonate", "run_events"}

EXPECTED = {
    "caves": {"read_intents", "select_weapon", "integrate", "move_players", "move_bullets", "fire_weapons",
              "fire_sprayers", "raycast_collide", "collide_bullets", "stick_or_bounce", "detonate", "settle",
              "knock_back_players"},
    "sand-rain": {"integrate", "emit", "raycast_collide", "stick_or_bounce", "settle"},
    "artillery": {"run_events", "integrate", "raycast_collide", "stick_or_bounce", "detonate", "settle"},
    "bounce-lab": {"read_intents", "integrate", "move_players", "fire_sprayers", "emit", "raycast_collide",
                   "stick_or_bounce", "settle"},
}


def test_the_four_scenes_ship():
    assert set(EXPECTED) <= set(list_scenes())


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_each_scene_schedules_exactly_what_its_effects_imply(name):
    with load_scene(name) as sb:
        assert set(sb.systems) == EXPECTED[name]
        implied = {fn.spec.name for effect in resolve_effects(list(sb.resource("scene")["effects"]))
                   for fn in EFFECTS[effect].systems}
        assert set(sb.systems) == implied  # weapons are data: they bring no system of their own
        assert len(sb.systems) == len(set(sb.systems))


def test_sand_rain_has_no_player_bullet_or_explosion_system():
    with load_scene("sand-rain") as sb:
        assert not set(sb.systems) & (PLAYER_SYSTEMS | BULLET_SYSTEMS | EXPLOSION_SYSTEMS)


def test_artillery_has_only_scripted_explosions_and_bounce_lab_none():
    with load_scene("artillery") as sb:
        assert not set(sb.systems) & (PLAYER_SYSTEMS | BULLET_SYSTEMS)
    with load_scene("bounce-lab") as sb:
        assert not set(sb.systems) & (BULLET_SYSTEMS | EXPLOSION_SYSTEMS)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_each_scene_runs_with_the_ledger_balanced(name):
    with load_scene(name) as sb:
        for _ in range(40):
            sb.step()
            assert sb.census().balanced
        assert np.isfinite(sb.pixels.x).all() and np.isfinite(sb.pixels.vy).all()


def test_sand_rain_piles_sand_and_artillery_carves():
    with load_scene("sand-rain") as sb:
        sand = sb.materials.resolve("sand")
        before = sb.terrain.solid_count_by_material()[sand]
        sb.step(90)
        assert sb.terrain.solid_count_by_material()[sand] > before
    with load_scene("artillery") as sb:
        before = sb.terrain.material_grid().copy()
        sb.step(35)  # the first blast is at 0.5 s
        assert ((before != 0) & (sb.terrain.material_grid() == 0)).any() or len(sb.pixels) > 0


def test_without_the_bounce_effect_every_hit_sticks(tmp_path):
    scene = write(tmp_path, """
        effects = ["stick"]
        [world]
        width = 60
        height = 60
        [terrain]
        source = "empty"
        [[rects]]
        x = 0
        y = 50
        w = 60
        h = 10
        material = "metal"
    """)
    with load_scene(str(scene)) as sb:
        assert sb.gravity == 0.0 and not sb.bounce_enabled
        sb.spray(30, 20, 0, 3000, 5, "metal")  # far faster than metal's stickiness
        sb.step(3)
        assert len(sb.pixels) == 0 and sb.census().static == 60 * 10 + 5


def write(tmp_path, text: str):
    return write_file(tmp_path, textwrap.dedent(text))


@pytest.mark.parametrize("text, key, hint", [
    ('effects = ["gravity", "lasers"]', "effects", "valid choices"),
    ('effects = []', "effects", "valid choices"),
    ('effects = ["stick"]\n[world]\nwidth = 0', "[world] width", "1..32768"),
    ('effects = ["stick"]\n[world]\nwidth = "wide"', "[world] width", "expected int"),
    ('effects = ["stick"]\n[world]\ndepth = 3', "[world] depth", "valid keys"),
    ('effects = ["stick"]\n[simulation]\ndt = -1.0', "[simulation] dt", "1e-06..1.0"),
    ('effects = ["stick"]\n[simulation]\ndebris = "confetti"', "[simulation] debris", "ejecta"),
    ('effects = ["stick"]\n[simulation]\ngravity = 500.0', "[simulation] gravity", "effect 'gravity'"),
    ('effects = ["stick"]\n[[emitters]]\nx = 1', "emitters", "effect 'emitters'"),
    ('effects = ["stick"]\nweapons = ["rifle"]', "weapons", "effect 'weapons'"),
    ('effects = ["weapons"]\nweapons = ["laser"]', "weapons", "valid choices"),
    ('effects = ["stick"]\nmaterials = ["lava"]', "materials", "valid choices"),
    ('effects = ["stick"]\n[terrain]\nsource = "noise"', "[terrain] source", "procedural"),
    ('effects = ["stick"]\n[terrain]\ncave_density = 0.9', "[terrain]", "cave_density"),
    ('effects = ["stick"]\n[terrain]\nsource = "png"', "[terrain] path", "FILE.png"),
    ('effects = ["emitters"]\n[[emitters]]\nmaterial = "unobtainium"', "[[emitters]] #1 material", "one of"),
    ('effects = ["stick"\n', "", "not valid TOML"),
])
def test_bad_scenes_name_the_file_the_key_and_the_choices(tmp_path, text, key, hint):
    path = write(tmp_path, text)
    with pytest.raises(SceneError) as error:
        load_scene(str(path))
    message = str(error.value)
    assert str(path) in message and key in message and hint in message
    assert isinstance(error.value, ValueError)


def test_unknown_scene_name_lists_the_shipped_ones():
    with pytest.raises(SceneError, match="sand-rain"):
        load_scene("no-such-scene")


def test_effect_dependencies_are_pulled_in():
    # Players and explosions together bring the blast push of their own accord.
    assert resolve_effects(["weapons"]) == ["players", "stick", "explosions", "bullets", "weapons", "knockback"]
    assert "knockback" not in resolve_effects(["players", "spray"])
    for name, effect in EFFECTS.items():
        for dependency in effect.requires:
            assert dependency in EFFECTS, (name, dependency)


def test_png_scene_loads_its_image_relative_to_the_file(tmp_path):
    from pixel_terrain.engine.io.imagemap import write_png
    image = np.zeros((40, 50, 4), dtype=np.uint8)
    image[30:, :] = (100, 90, 80, 255)
    write_png(tmp_path / "map.png", image)
    path = write(tmp_path, """
        effects = ["gravity", "stick"]
        [world]
        width = 50
        height = 40
        [terrain]
        source = "png"
        path = "map.png"
    """)
    with load_scene(str(path)) as sb:
        assert sb.terrain.solid_count() == 50 * 10
    bad = write(tmp_path, """
        effects = ["stick"]
        [world]
        width = 60
        height = 40
        [terrain]
        source = "png"
        path = "map.png"
    """)
    with pytest.raises(SceneError, match="50x40"):
        load_scene(str(bad))


# ------------------------------------------------------------ open lists
def test_a_scene_loads_a_plugin_file_beside_it_and_accepts_what_it_adds(tmp_path):
    from pixel_terrain.systems.scenes import SceneError
    (tmp_path / "goo.py").write_text(
        "from pixel_terrain.engine.world.materials import pack_bgra\n"
        "def register(sb):\n"
        "    sb.materials.add('goo', (pack_bgra(10, 200, 10),), stickiness=50.0)\n", encoding="utf-8")
    path = write_file(tmp_path, 'plugins = ["./goo.py"]\neffects = ["stick"]\nmaterials = ["goo"]\n'
                                '[terrain]\nsource = "empty"\n[[rects]]\nx = 0\ny = 10\nw = 8\nh = 2\n'
                                'material = "goo"\n[world]\nwidth = 16\nheight = 16\n')
    with load_scene(path) as sb:
        assert "goo" in sb.materials and sb.census().static == 16
    missing = write_file(tmp_path, 'plugins = ["./nothing.py"]\neffects = ["stick"]\n', "missing.toml")
    with pytest.raises(SceneError, match="plugins: './nothing.py'"):
        load_scene(missing)
    unknown = write_file(tmp_path, 'effects = ["stick"]\nmaterials = ["unobtainium"]\n', "unknown.toml")
    with pytest.raises(SceneError, match="materials: unknown 'unobtainium'"):
        load_scene(unknown)


def test_an_effect_name_cannot_be_registered_twice():
    from pixel_terrain.systems.scenes import register_effect
    with Sandbox(8, 8) as sb:
        register_effect(sb, "breeze")
        with pytest.raises(ValueError, match="already registered"):
            register_effect(sb, "breeze")
        with pytest.raises(ValueError, match="already registered"):
            register_effect(sb, "gravity")


def test_a_plugin_effect_that_needs_bounce_makes_the_scene_list_it(tmp_path):
    """bounce is a Sandbox option fixed before a scene's plugins register their effects:
    a plugin effect requiring it is a SceneError that names the fix, and listing it works."""
    write_file(tmp_path, textwrap.dedent('''
        from pixel_terrain.systems.scenes import register_effect

        def register(sb):
            register_effect(sb, "springy", requires=("bounce",))
    '''), "springy.py")
    needs = write_file(tmp_path, 'plugins = ["./springy.py"]\neffects = ["springy"]\n', "needs.toml")
    with pytest.raises(SceneError, match=r"\['springy'\] need the effect 'bounce': list 'bounce' in effects"):
        load_scene(needs)
    listed = write_file(tmp_path, 'plugins = ["./springy.py"]\neffects = ["springy", "bounce"]\n', "listed.toml")
    with load_scene(listed) as sb:
        assert sb.bounce_enabled
