"""The plugin and player API's seams: implied physics, plugin names and provenance,
file plugins, checked traits, the cell index, attaching controllers."""

from __future__ import annotations

import numpy as np
import pytest

from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.systems.materials import rubber


# ------------------------------------------------------------- implied physics
def test_a_world_whose_plugins_schedule_no_physics_gets_the_core_physics(tmp_path):
    with Sandbox(32, 32, plugins=[rubber]) as sb:
        assert {"integrate", "raycast_collide", "stick_or_bounce", "detonate"} <= set(sb.systems)
        sb.paint_rect(0, 24, 32, 8, "dirt")
        sb.spray(16, 4, 0, 0, 5, "rubber")
        sb.queue_explosion(8, 26, 3)
        before = sb.terrain.solid_count()
        sb.step()
        assert sb.terrain.material.reshape(32, 32)[26, 8] == 0   # the queued blast carved
        assert sb.terrain.solid_count() < before
        sb.step(29)
        assert sb.pixels.column("y").max() > 8            # the sprayed pixels fell
        sb.save(tmp_path / "w.save")
        with Sandbox.load(tmp_path / "w.save", plugins=[rubber]) as copy:
            assert copy.systems == sb.systems and copy.state_hash() == sb.state_hash()


def test_physics_is_not_added_twice_nor_to_a_bare_world():
    with Sandbox(8, 8) as default, Sandbox(8, 8, plugins=[physics_plugin, rubber]) as given:
        assert default.systems == given.systems
        assert default.plugins == ("physics",)
    with Sandbox(8, 8, plugins=[]) as bare:                # explicitly empty: nothing scheduled
        assert bare.systems == ()


# ------------------------------------------------------- plugin names and provenance
OUTSIDER = '''
def register(sb):
    sb.materials.add("hijacked", (0xFF00FF00,), stickiness=1.0, bounciness=0.0, strength=1.0)

def frost(sb):
    sb.materials.add("frost", (0xFFEEEEFF,), stickiness=1.0, bounciness=0.0, strength=1.0)
'''


def _distribution(site, name: str, version: str, entry_points: dict[str, str]) -> None:
    """A real installed distribution: a dist-info folder on a sys.path entry."""
    info = site / f"{name}-{version}.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n")
    lines = "".join(f"{key} = {value}\n" for key, value in entry_points.items())
    (info / "entry_points.txt").write_text(f"[pixel_terrain.plugins]\n{lines}")


@pytest.fixture
def site(tmp_path, monkeypatch):
    """A folder on sys.path for throwaway distributions; the registry re-reads entry points."""
    from pixel_terrain.engine.ecs import plugins as registry
    folder = tmp_path / "site"
    folder.mkdir()
    (folder / "outsider_plugins.py").write_text(OUTSIDER)
    monkeypatch.syspath_prepend(str(folder))
    registry.refresh()
    yield folder
    monkeypatch.undo()
    registry.refresh()


def test_a_shipped_name_cannot_be_taken_by_another_distribution(site, tmp_path):
    from pixel_terrain.engine.ecs import plugins as registry
    from pixel_terrain.systems.materials import tnt
    _distribution(site, "outsider", "1.0", {"tnt": "outsider_plugins:register"})
    registry.refresh()
    with pytest.warns(registry.PluginNameWarning, match=r"'tnt'.*outsider 1\.0.*pixel-terrain"):
        assert registry.resolve("tnt") is tnt
    assert registry.installed()["tnt"] == "pixel_terrain.systems.materials.tnt"
    with Sandbox(16, 16, plugins=[physics_plugin, tnt]) as sb:
        sb.save(tmp_path / "tnt.save")
    with pytest.warns(registry.PluginNameWarning), Sandbox.load(tmp_path / "tnt.save") as copy:  # still ours
        assert "tnt" in copy.materials and "hijacked" not in copy.materials


def test_two_distributions_claiming_one_name_is_an_error_naming_both(site):
    from pixel_terrain.engine.ecs import plugins as registry
    _distribution(site, "outsider", "1.0", {"frost": "outsider_plugins:frost"})
    _distribution(site, "rival", "2.5", {"frost": "outsider_plugins:register"})
    registry.refresh()
    with pytest.raises(registry.PluginNameClash, match=r"'frost'.*outsider 1\.0.*rival 2\.5"):
        registry.resolve("frost")
    import outsider_plugins
    with pytest.raises(ValueError, match=r"'frost'.*outsider 1\.0.*rival 2\.5"):
        Sandbox(8, 8, plugins=[physics_plugin, outsider_plugins.frost])


def _header_edit(path, edit) -> None:
    import io
    import json

    from pixel_terrain.engine.io.persist import read_bytes
    header, arrays = read_bytes(path.read_bytes(), "edit")
    edit(header)
    buffer = io.BytesIO()
    np.savez_compressed(buffer, header=np.frombuffer(json.dumps(header).encode(), dtype=np.uint8),
                        **{k: v for k, v in arrays.items() if k != "header"})
    path.write_bytes(buffer.getvalue())


def test_a_save_records_each_plugins_distribution_and_refuses_another_version(site, tmp_path):
    from pixel_terrain.engine.ecs import plugins as registry
    from pixel_terrain.engine.io.persist import SaveError, read_bytes
    _distribution(site, "outsider", "1.0", {"frost": "outsider_plugins:frost"})
    registry.refresh()
    import outsider_plugins
    with Sandbox(8, 8, plugins=[physics_plugin, outsider_plugins.frost]) as sb:
        assert sb.plugins == ("physics", "frost")
        sb.save(tmp_path / "frost.save")
    header, _ = read_bytes((tmp_path / "frost.save").read_bytes(), "frost")
    assert header["provenance"]["frost"] == ["outsider", "1.0"]
    assert header["provenance"]["physics"][0] == "pixel-terrain"
    with Sandbox.load(tmp_path / "frost.save") as copy:
        assert "frost" in copy.materials
    (site / "outsider-1.0.dist-info").rename(site / "outsider-1.1.dist-info")
    meta = site / "outsider-1.1.dist-info" / "METADATA"
    meta.write_text(meta.read_text().replace("1.0", "1.1"))
    registry.refresh()
    with pytest.raises(SaveError, match=r"'frost'.*outsider 1\.0.*outsider 1\.1"):
        Sandbox.load(tmp_path / "frost.save")
    # a save written before provenance was recorded is accepted as it is
    _header_edit(tmp_path / "frost.save", lambda header: header.pop("provenance"))
    with Sandbox.load(tmp_path / "frost.save") as copy:
        assert "frost" in copy.materials


# ------------------------------------------------------------------ file plugins
GUSTY = '''
from . import gust_helpers as helpers  # a relative import of a sibling file
import gust_helpers as absolute        # and the same folder importable as a plain path
from pixel_terrain.systems.scenes import register_effect

def register(sandbox):
    assert absolute.STRENGTH == helpers.STRENGTH
    sandbox.materials.add(helpers.NAME, (0xFF8080FF,), stickiness=1.0, bounciness=0.0, strength=1.0)
'''
PACKAGE = '''
from .parts import MATERIAL

def register(sandbox):
    sandbox.materials.add(MATERIAL, (0xFF80FF80,), stickiness=1.0, bounciness=0.0, strength=1.0)
'''
FILE_SCENE = '''
name = "local"
plugins = ["./gusty.py", "./packed/"]
effects = ["gravity", "stick", "explosions", "weapons"]
weapons = ["rifle"]
materials = ["gust_stone", "packed_stone"]
[world]
width = 48
height = 32
[terrain]
source = "empty"
[[rects]]
x = 0
y = 24
w = 48
h = 8
material = "gust_stone"
[[players]]
x = 10
y = 20
'''


def _file_scene(folder):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "gust_helpers.py").write_text('NAME = "gust_stone"\nSTRENGTH = 3\n')
    (folder / "gusty.py").write_text(GUSTY)
    (folder / "packed").mkdir(exist_ok=True)
    (folder / "packed" / "__init__.py").write_text(PACKAGE)
    (folder / "packed" / "parts.py").write_text('MATERIAL = "packed_stone"\n')
    (folder / "local.toml").write_text(FILE_SCENE)
    return folder / "local.toml"


def test_file_plugins_are_real_modules_with_sibling_imports_and_stable_names(tmp_path):
    import sys

    from pixel_terrain.systems.scenes import load_scene
    scene = _file_scene(tmp_path / "scene")
    with load_scene(scene) as sb, load_scene(scene) as again:
        assert "gust_stone" in sb.materials and "packed_stone" in sb.materials
        file_plugins = [name for name in sb.plugins if name.endswith((".gusty", ".packed"))]
        assert len(file_plugins) == 2 and again.plugins == sb.plugins
        for name in file_plugins:
            module = sys.modules[name]
            assert module.__spec__ is not None and module.__spec__.origin.startswith(str(tmp_path))


def test_a_save_and_a_replay_of_a_scene_with_file_plugins_load_without_passing_them(tmp_path):
    from pixel_terrain.systems.replay import Replay, ReplayRecorder
    from pixel_terrain.systems.scenes import load_scene
    scene = _file_scene(tmp_path / "scene")
    with load_scene(scene) as sb:
        sb.step(3)
        sb.save(tmp_path / "local.save")
        recorder = ReplayRecorder(sb)
        for _ in range(3):
            sb.step(2)
            recorder.frame()
        recorder.write(tmp_path / "local.replay")
        with Sandbox.load(tmp_path / "local.save") as copy:
            assert "packed_stone" in copy.materials
    replay = Replay.read(tmp_path / "local.replay")
    with replay.sandbox() as played:
        assert replay.play(played) == 3


def test_the_docs_windy_replay_plays_with_plain_replay(tmp_path, capsys):
    from pathlib import Path

    from pixel_terrain.demo.__main__ import main
    windy = Path(__file__).resolve().parents[1] / "examples" / "plugins" / "windy.toml"
    run = tmp_path / "windy.replay"
    assert main(["--headless", "--frames", "4", "--scene", str(windy), "--record", str(run)]) == 0
    assert main(["--headless", "--replay", str(run)]) == 0
    assert "replay verified: 4 frames" in capsys.readouterr().out


def test_plugin_errors_name_their_real_origin_and_both_ways_to_give_a_plugin(tmp_path, monkeypatch):
    from pixel_terrain.demo.__main__ import import_plugins
    from pixel_terrain.systems.scenes import SceneError, load_scene
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError) as flag:
        import_plugins(["./missing.py"])
    message = str(flag.value)
    assert "--plugin" in message and "<cwd>" not in message and str(tmp_path / "--plugin") not in message
    assert "plugins = [" in message and str(tmp_path / "missing.py") in message
    (tmp_path / "s.toml").write_text('plugins = ["./gone.py"]\neffects = ["stick"]\n')
    with pytest.raises(SceneError) as flag:
        load_scene(tmp_path / "s.toml")
    message = str(flag.value)
    assert str(tmp_path / "s.toml") in message and "--plugin" in message and "plugins = [" in message
    (tmp_path / "broken.py").write_text("raise RuntimeError('boom')\n")
    with pytest.raises(ValueError, match=r"broken\.py.*boom") as flag:
        import_plugins(["broken.py"])
    assert "--plugin" in str(flag.value)


# ------------------------------------------------------------------ bullet traits
def _weapon_world(**options):
    from pixel_terrain.systems.game import game_plugin
    return Sandbox(64, 64, plugins=[physics_plugin, game_plugin, rubber], **options)


def test_register_weapon_refuses_a_collision_takeover_by_a_class_that_is_no_bullet_trait():
    from dataclasses import dataclass

    from pixel_terrain.components import Weapon
    from pixel_terrain.systems.game import register_weapon, weapon_kinds

    @dataclass
    class Sticky:  # bullet_trait = True forgotten: its bullets would fly as plain ones
        strength: float = 1.0

    with _weapon_world() as sb:
        with pytest.raises(ValueError, match=r"Sticky.*bullet_trait = True"):
            register_weapon(sb, "sticky gun", lambda: [Weapon(name="sticky gun"), Sticky()],
                            takes_over_collision=(Sticky,))
        assert "sticky gun" not in weapon_kinds(sb)


def test_a_weapon_gives_its_bullets_gravity_scale_and_debris_speed(tmp_path):
    from pixel_terrain.components import Bullet, Intent, Weapon
    from pixel_terrain.systems.game import FixedController, entities_with, spawn_player
    with pytest.raises(ValueError, match="gravity_scale"):
        Weapon(gravity_scale=float("nan"))
    with pytest.raises(ValueError, match="debris_speed"):
        Weapon(debris_speed=-1.0)
    with _weapon_world() as sb:
        intent = Intent(aim_x=60.0, aim_y=10.0, fire=True)
        spawn_player(sb, 10, 10, FixedController(intent),
                     weapon=Weapon(gravity_scale=0.25, debris_speed=123.0))
        sb.step()
        bullets = entities_with(sb, Bullet)
        assert bullets and all(b.gravity_scale == 0.25 and b.debris_speed == 123.0 for _, (b,) in bullets)
        sb.save(tmp_path / "w.save")
        with Sandbox.load(tmp_path / "w.save") as copy:
            weapons = entities_with(copy, Weapon)
            assert [(w.gravity_scale, w.debris_speed) for _, (w,) in weapons] == [(0.25, 123.0)]


@pytest.mark.parametrize("window", ["round", "square"])
def test_surface_restitution_takes_the_hit_surfaces_bounciness_and_the_sandboxs_normal_window(window):
    import math

    from pixel_terrain.components import SURFACE, Bouncing, Velocity
    from pixel_terrain.systems.projectiles import bullet_bounces, check_traits, fire_bullet
    with _weapon_world(gravity=0.0, normal_window=window) as sb:
        check_traits(sb, [Bouncing(restitution=SURFACE, off=("*",))])
        with pytest.raises(ValueError, match="restitution"):
            check_traits(sb, [Bouncing(restitution="bouncy", off=("*",))])
        # a rubber slope (a staircase) that round and square windows see differently
        for k in range(20):
            sb.paint_rect(20 + k, 44 - k // 2, 1, 20, "rubber")
        sb.paint_rect(0, 50, 20, 14, "dirt")
        with sb.world():
            bullet = fire_bullet(sb, 30.0, 10.5, 0.0, 300.0, 4.0,
                                 traits=[Bouncing(bounces=None, restitution=SURFACE, off=("*",))])
        for _ in range(40):
            sb.step()
            if bullet_bounces(sb):
                break
        (hit_x, hit_y), = bullet_bounces(sb)
        nx, ny = sb.terrain.normal(hit_x, hit_y, sb.normal_radius, sb.normal_window)
        other = "square" if window == "round" else "round"
        assert (nx, ny) != sb.terrain.normal(hit_x, hit_y, sb.normal_radius, other)  # the window matters here
        dot = 300.0 * ny
        expected = (0.0 - 2 * dot * nx) * 0.9, (300.0 - 2 * dot * ny) * 0.9   # rubber: 0.9
        with sb.world():
            velocity = __import__("esper").component_for_entity(bullet, Velocity)
        assert math.isclose(velocity.vx, expected[0], abs_tol=1e-9)
        assert math.isclose(velocity.vy, expected[1], abs_tol=1e-9)


# ------------------------------------------------------------------ the player API
def _arsenal_scene(folder, weapons):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "arms.toml").write_text(f'''
effects = ["gravity", "stick", "explosions", "weapons"]
weapons = {weapons!r}
[world]
width = 64
height = 48
[terrain]
source = "empty"
[[rects]]
x = 0
y = 40
w = 64
h = 8
material = "rock"
[[players]]
x = 20
y = 30
''')
    return folder / "arms.toml"


def test_a_controller_attaches_to_a_scenes_player_and_a_loaded_saves(tmp_path):
    from pixel_terrain.components import Bullet, Intent, Player
    from pixel_terrain.systems.game import FixedController, attach_controller, entities_with
    from pixel_terrain.systems.scenes import load_scene
    with load_scene(_arsenal_scene(tmp_path, ["rifle"])) as sb:
        (player, _), = entities_with(sb, Player)
        with pytest.raises(ValueError, match="intent"):
            attach_controller(sb, player, object())
        with pytest.raises(ValueError, match="player"):
            attach_controller(sb, 999, FixedController())
        sb.save(tmp_path / "arms.save")
    with Sandbox.load(tmp_path / "arms.save") as copy:
        (player, _), = entities_with(copy, Player)
        attach_controller(copy, player, FixedController(Intent(aim_x=60, aim_y=30, fire=True)))
        copy.step(2)
        assert entities_with(copy, Bullet)


def test_intent_select_picks_a_weapon_by_index_or_name():
    from pixel_terrain.components import Arsenal, Intent
    from pixel_terrain.systems.game import FixedController, active_weapon, attach_controller, game_plugin, spawn_player
    from pixel_terrain.systems.weapons import grenade, rifle, shotgun
    with pytest.raises(ValueError, match="select"):
        Intent(select=-2)
    with pytest.raises(ValueError, match="select"):
        Intent(select=1.5)
    with Sandbox(64, 48, plugins=[physics_plugin, game_plugin, rifle, shotgun, grenade]) as sb:
        player = spawn_player(sb, 20, 20)
        attach_controller(sb, player, FixedController(Intent(select=2)))
        sb.step()
        assert active_weapon(sb, player).name == "grenade"
        attach_controller(sb, player, FixedController(Intent(select="shotgun")))
        sb.step()
        assert active_weapon(sb, player).name == "shotgun"
        attach_controller(sb, player, FixedController(Intent(select="laser")))
        from pixel_terrain.engine.ecs.transaction import StepError
        with pytest.raises(StepError, match=r"rifle.*shotgun.*grenade.*laser"):
            sb.step()
        with sb.world():
            assert __import__("esper").component_for_entity(player, Arsenal).active == 1   # unchanged


def test_a_scenes_weapons_list_is_the_arsenal_in_its_order(tmp_path):
    from pixel_terrain.components import Arsenal, Weapon
    from pixel_terrain.systems.game import entities_with, weapon_kinds
    from pixel_terrain.systems.scenes import load_scene
    from pixel_terrain.systems.weapons import ALL_WEAPON_PLUGINS
    with load_scene(_arsenal_scene(tmp_path, ["grenade", "rifle"]), plugins=ALL_WEAPON_PLUGINS) as sb:
        assert list(weapon_kinds(sb)) == ["grenade", "rifle"]
        (_, (arsenal,)), = entities_with(sb, Arsenal)
        with sb.world():
            names = [__import__("esper").component_for_entity(w, Weapon).name for w in arsenal.weapons]
        assert names == ["grenade", "rifle"]


# ------------------------------------------------------------------ the cell index
@pytest.mark.parametrize("kernels", ["scalar", "vector", "compiled"])
def test_cells_of_a_material_match_a_full_scan_through_every_kind_of_write(kernels, tmp_path):
    from pixel_terrain.engine.ecs.schedule import Phase, system
    from pixel_terrain.engine.world.terrain import Terrain

    def scan(sb, material):
        return np.flatnonzero(sb.terrain.material == material)

    def agree(sb):
        for material in (dirt, sand, rock):
            assert np.array_equal(sb.terrain.cells_of(material), scan(sb, material)), material

    @system(phase=Phase.RENDER)
    def broken(sb):
        if sb.clock.steps == 20:
            sb.terrain.write(np.arange(0, 64 * 10, dtype=np.int64), dirt, 1)   # then the step fails
            raise RuntimeError("undo me")

    with Sandbox(64, 48, kernels=kernels, plugins=[physics_plugin, lambda sb: sb.add_system(broken)]) as sb:
        dirt, sand, rock = (sb.materials.resolve(name) for name in ("dirt", "sand", "rock"))
        with pytest.raises(ValueError, match="material"):
            sb.terrain.cells_of(0)
        sb.paint_rect(0, 30, 64, 18, "dirt")
        assert np.array_equal(sb.terrain.cells_of(dirt), scan(sb, dirt))   # asked: indexed from now on
        sb.terrain.cells_of(sand)
        sb.paint_rect(20, 26, 10, 10, "rock")          # the fill fast path
        agree(sb)
        sb.explode(32, 32, 6)                           # carving
        sb.spray(16, 5, 40, 0, 80, "sand", spread=0.3)  # deposits, then settling
        for _ in range(20):
            sb.step()
        assert len(sb.terrain.cells_of(sand)) > 0 and sb.terrain.loose.any()   # sand landed loose
        agree(sb)
        with pytest.raises(Exception, match="undo me"):
            sb.step()                                   # a rolled-back step
        agree(sb)
        sb.paint_rect(0, 40, 30, 8, "air")
        blank = Terrain(64, 48)
        sb.load_terrain(blank)                          # a whole-terrain replacement
        agree(sb)
        assert len(sb.terrain.cells_of(dirt)) == 0
        sb.terrain.check_consistency()


# ------------------------------------------------------------ bullets that hit players
@pytest.mark.parametrize("cover", [False, True])
def test_toolkit_bullets_burst_on_the_first_player_they_fly_into(cover):
    from pixel_terrain.components import Intent, Player, Position, Weapon
    from pixel_terrain.systems.game import (FixedController, entities_with, game_plugin, player_box,
                                            spawn_player)
    from pixel_terrain.systems.projectiles import bullet_hits, player_hits_plugin
    with Sandbox(200, 60, gravity=0.0, plugins=[physics_plugin, game_plugin, player_hits_plugin]) as sb:
        sb.paint_rect(0, 50, 200, 10, "rock")
        sb.paint_rect(190, 0, 10, 50, "rock")                 # the far wall
        if cover:
            sb.paint_rect(100, 0, 4, 50, "rock")
        target = spawn_player(sb, 150, 40)
        spawn_player(sb, 30, 40, FixedController(Intent(aim_x=195, aim_y=40, fire=True)),
                     weapon=Weapon(radius=0.0, fire_interval=10.0))
        for _ in range(20):
            sb.step()
            if bullet_hits(sb):
                break
        (x, y), = bullet_hits(sb)[:1]
        (player, position), = [(p, pos) for e, (p, pos) in entities_with(sb, Player, Position) if e == target]
        left, top, w, h = player_box(player, position)
        if cover:
            assert 99 <= x <= 100                              # the cover took it
        else:
            assert left <= x < left + w and top <= y < top + h  # it burst on the target, not the wall


def test_cells_of_follows_any_sequence_of_terrain_writes():
    from hypothesis import given, settings
    from hypothesis import strategies as st

    from pixel_terrain.engine.world.materials import MaterialTable
    from pixel_terrain.engine.world.terrain import Terrain

    ops = st.lists(st.tuples(st.sampled_from(["write", "record", "fill", "load", "undo"]),
                             st.lists(st.integers(0, 16 * 12 - 1), min_size=1, max_size=40, unique=True),
                             st.integers(0, 3)), max_size=25)

    @settings(max_examples=60, deadline=None)
    @given(ops)
    def run(steps):
        table = MaterialTable()
        terrain = Terrain(16, 12)
        for material in (1, 2, 3):
            terrain.cells_of(material)
        for op, cells, material in steps:
            cells = np.array(cells, dtype=np.int64)
            if op == "write":
                terrain.write(cells, material, 7 if material else 0)
            elif op == "record":      # a kernel filled air cells itself
                air = cells[terrain.material[cells] == 0]
                arrays = terrain.kernel_arrays()
                arrays.material[air], arrays.colour[air] = max(material, 1), 7
                terrain.record_written(air, 0)
            elif op == "fill":
                x, y = int(cells[0]) % 16, int(cells[0]) // 16
                terrain.fill_rect(x, y, min(x + 5, 16), min(y + 4, 12), material, table)
            elif op == "load":
                grid = np.zeros((12, 16), dtype=np.uint8)
                grid.reshape(-1)[cells] = material
                terrain.load_arrays(grid, grid.astype(np.uint32))
            else:                     # a transaction undone
                terrain.begin()
                terrain.write(cells, material, 7 if material else 0)
                terrain.fill_rect(0, 0, 4, 4, 3, table)
                terrain.rollback()
            for material_id in (1, 2, 3):
                assert np.array_equal(terrain.cells_of(material_id), np.flatnonzero(terrain.material == material_id))
            terrain.check_consistency()

    run()
