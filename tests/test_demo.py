"""The demo as a player meets it: headless runs, real pygame events in its loop, a real window.

Everything runs under SDL's dummy video driver except the last test, which opens a
real window on an Xvfb display and types into it with xdotool.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

pygame = pytest.importorskip("pygame")

from pixel_terrain.components import Bullet, Player, Position, Velocity  # noqa: E402
from pixel_terrain.demo.__main__ import Demo, demo_plugins, main, offered_materials, parse_args  # noqa: E402
from pixel_terrain.engine import Sandbox  # noqa: E402
from pixel_terrain.engine.io.imagemap import read_png, write_png  # noqa: E402
from pixel_terrain.systems.game import box_blocked, entities_with, player_box  # noqa: E402
from pixel_terrain.systems.render import SKY_COLOUR  # noqa: E402
from pixel_terrain.systems.scenes import list_scenes, load_scene  # noqa: E402
from pixel_terrain.systems.spawn import standing_spot  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def weapon_names() -> list[str]:
    with Sandbox(8, 8, plugins=demo_plugins()) as sb:
        return list(sb.resource("weapon_kinds"))


def summary_of(out: str) -> str:
    lines = [line for line in out.splitlines() if line.startswith("summary:")]
    assert len(lines) == 1, out
    return lines[0]


def stands_on_ground(sb: Sandbox, entity: int) -> bool:
    """The player's box is free and the row under it holds solid (or is the world's bottom)."""
    with sb.world():
        import esper
        player, position = esper.component_for_entity(entity, Player), esper.component_for_entity(entity, Position)
    left, top, w, h = player_box(player, position)
    return not box_blocked(sb, player, left, top) and box_blocked(sb, player, left, top + 1)


# ------------------------------------------------------------- headless runs
@pytest.mark.slow
def test_headless_demo_writes_a_screenshot_and_one_summary_line(tmp_path, capsys):
    shot = tmp_path / "shot.png"
    assert main(["--headless", "--frames", "40", "--width", "320", "--height", "200",
                 "--screenshot", str(shot)]) == 0
    rgba, _ = read_png(shot)
    assert rgba.shape == (200, 320, 4)
    summary = summary_of(capsys.readouterr().out)
    assert summary.startswith("summary: frames 40; census static ") and "(balanced)" in summary
    assert "; weapon " in summary
    # The bottom rows of the generated world are rock, so they are not sky.
    sky = np.array([(SKY_COLOUR >> 16) & 255, (SKY_COLOUR >> 8) & 255, SKY_COLOUR & 255])
    assert not np.all(rgba[-1, :, :3] == sky, axis=-1).any()


@pytest.mark.slow
def test_the_dummy_driver_alone_runs_the_scripted_session_and_ends(tmp_path):
    env = dict(os.environ, SDL_VIDEODRIVER="dummy", SDL_AUDIODRIVER="dummy")
    script = Path(sys.executable).parent / "pixel-terrain"
    command = [str(script)] if script.exists() else [sys.executable, "-m", "pixel_terrain"]
    done = subprocess.run([*command, "--frames", "5", "--width", "200", "--height", "120",
                           "--world-width", "400", "--world-height", "200"],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "running the scripted headless session" in done.stdout
    assert summary_of(done.stdout).startswith("summary: frames 5;")
    # Without --screenshot the frame goes to a fresh temporary folder, never the current one.
    assert not (tmp_path / "demo-shot.png").exists()
    shot = Path(re.search(r"^screenshot: (.+)$", done.stdout, re.M).group(1))
    assert shot.name == "demo-shot.png" and shot.exists() and shot.parent != tmp_path
    shutil.rmtree(shot.parent)


def test_version_prints_the_distribution_version(capsys):
    from importlib.metadata import version
    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out.strip() == f"pixel-terrain {version('pixel-terrain')}"


def test_help_names_the_command_and_lists_the_options(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--help"])
    assert exit_info.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: pixel-terrain ") and "`" not in out
    for option in ("--terrain", "--mask", "--air-colour", "--headless", "--frames", "--screenshot",
                   "--no-parallax", "--scene"):
        assert option in out


def test_a_screenshot_into_a_missing_folder_is_refused_up_front(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--headless", "--screenshot", str(tmp_path / "nowhere" / "shot.png")])
    assert exit_info.value.code == 2
    assert "--screenshot: the folder" in capsys.readouterr().err


def test_headless_demo_plays_on_a_png_without_alpha_and_says_which_rule(tmp_path, capsys):
    image = np.zeros((150, 400, 3), dtype=np.uint8)
    image[:] = (0, 0, 255)                  # blue sky is the key colour here
    image[100:, :] = (120, 80, 40)          # brown ground
    path = tmp_path / "map.png"
    write_png(path, image)
    shot = tmp_path / "shot.png"
    assert main(["--headless", "--frames", "10", "--width", "320", "--height", "120",
                 "--terrain", str(path), "--air-colour", "0,0,255", "--screenshot", str(shot)]) == 0
    out = capsys.readouterr().out
    assert "no alpha" in out and "0,0,255" in out
    rgba, _ = read_png(shot)
    assert rgba.shape == (120, 320, 4)


def test_demo_reports_a_bad_terrain_file(tmp_path, capsys):
    bad = tmp_path / "not.png"
    bad.write_text("hello")
    assert main(["--headless", "--frames", "1", "--terrain", str(bad)]) == 2
    assert "not a PNG" in capsys.readouterr().err


def test_demo_lists_scenes_and_runs_one_headless(tmp_path, capsys):
    assert main(["--list-scenes"]) == 0
    listing = capsys.readouterr().out
    for name in ("caves", "sand-rain", "artillery", "bounce-lab"):
        assert name in listing
    shot = tmp_path / "rain.png"
    assert main(["--headless", "--scene", "sand-rain", "--frames", "20", "--width", "320", "--height", "180",
                 "--screenshot", str(shot)]) == 0
    out = capsys.readouterr().out
    assert "scene sand-rain" in out and "emit" in out and "detonate" not in out
    assert read_png(shot)[0].shape == (180, 320, 4)


@pytest.mark.slow
@pytest.mark.parametrize("scene", list_scenes())
def test_every_shipped_scene_runs_600_headless_frames(tmp_path, capsys, scene):
    assert main(["--headless", "--scene", scene, "--frames", "600", "--width", "320", "--height", "180",
                 "--screenshot", str(tmp_path / "shot.png")]) == 0
    summary = summary_of(capsys.readouterr().out)
    assert summary.startswith("summary: frames 600;") and "(balanced)" in summary


def test_the_demo_offers_only_materials_the_scene_loads():
    with load_scene("bounce-lab") as sb:
        offered = offered_materials(sb)
        assert "glue" not in offered and "rubber" in offered
        assert all(name in sb.materials for name in offered)


@pytest.mark.slow
def test_demo_records_a_replay_and_plays_it_back_verified(tmp_path, capsys):
    run = tmp_path / "run.replay"
    assert main(["--headless", "--frames", "25", "--width", "320", "--height", "180",
                 "--record", str(run), "--screenshot", str(tmp_path / "a.png")]) == 0
    recorded = capsys.readouterr().out
    assert "recorded 25 frames" in recorded
    assert main(["--headless", "--replay", str(run), "--width", "320", "--height", "180",
                 "--screenshot", str(tmp_path / "b.png")]) == 0
    replayed = capsys.readouterr().out
    assert "replay verified: 25 frames" in replayed
    assert summary_of(recorded) == summary_of(replayed)


# ------------------------------------------------------------------- spawn
def test_the_player_spawns_standing_on_the_top_surface_of_a_tall_map(tmp_path):
    image = np.zeros((900, 300, 3), dtype=np.uint8)
    image[850:, :] = (120, 80, 40)            # the floor, 850 px down
    image[300:320, 60:140] = (120, 80, 40)    # a ledge over the spawn column
    image[0:700, 200:215] = (90, 90, 90)      # a spire from the top of the world
    write_png(tmp_path / "tall.png", image)
    with Sandbox.from_png(str(tmp_path / "tall.png"), plugins=demo_plugins()) as sb:
        x, y = standing_spot(sb.terrain, 75, 15, 15)
        assert abs(x - 75) <= 1 and y == 300 - 7.5          # on the ledge, not 550 px below it
        x, y = standing_spot(sb.terrain, 207, 15, 15)       # on the spire's column: beside it
        assert y == 850 - 7.5 and not 200 - 15 < x - 7.5 < 215
    args = parse_args(["--headless", "--terrain", str(tmp_path / "tall.png"), "--width", "200", "--height", "120"])
    screen = pygame.display.set_mode((200, 120))
    demo = Demo(args, screen, demo_plugins())
    try:
        assert stands_on_ground(demo.sb, demo.player)
        for _ in range(3):
            demo.frame(1 / 60)
        with demo.sb.world():
            import esper
            assert esper.component_for_entity(demo.player, Position).y > 250  # no fall from the top
    finally:
        demo.sb.close()


# ------------------------------------------- real events into the demo loop
@pytest.fixture
def keyboard_demo():
    """The demo loop with the keyboard (not the script) driving the player, on a flat world."""
    pygame.display.init()
    pygame.font.init()
    args = parse_args(["--width", "320", "--height", "180", "--world-width", "640", "--world-height", "240"])
    screen = pygame.display.set_mode((320, 180))
    demo = Demo(args, screen, demo_plugins())
    pygame.event.clear()
    for _ in range(20):          # settle onto the ground
        demo.tick(1 / 60)
    yield demo
    demo.sb.close()


def key(kind: int, code: int) -> None:
    pygame.event.post(pygame.event.Event(kind, key=code, mod=0, unicode="", scancode=0))


def test_q_e_and_the_wheel_switch_weapons_through_the_event_loop(keyboard_demo):
    demo = keyboard_demo
    names = weapon_names()
    assert demo.weapon_text().split()[0] == names[0]
    key(pygame.KEYDOWN, pygame.K_e)
    key(pygame.KEYUP, pygame.K_e)
    demo.tick(1 / 60)
    assert demo.weapon_text().split()[0] == names[1]
    key(pygame.KEYDOWN, pygame.K_q)
    demo.tick(1 / 60)
    assert demo.weapon_text().split()[0] == names[0]
    pygame.event.post(pygame.event.Event(pygame.MOUSEWHEEL, x=0, y=-1, flipped=False))
    pygame.event.post(pygame.event.Event(pygame.MOUSEWHEEL, x=0, y=-1, flipped=False))
    demo.tick(1 / 60)
    assert demo.weapon_text().split()[0] == names[2]
    pygame.event.post(pygame.event.Event(pygame.MOUSEWHEEL, x=0, y=1, flipped=False))
    demo.tick(1 / 60)
    assert demo.weapon_text().split()[0] == names[1]


def test_a_click_shorter_than_a_frame_fires_once(keyboard_demo):
    demo = keyboard_demo
    assert not entities_with(demo.sb, Bullet)
    pygame.event.post(pygame.event.Event(pygame.MOUSEBUTTONDOWN, button=1, pos=(300, 20)))
    pygame.event.post(pygame.event.Event(pygame.MOUSEBUTTONUP, button=1, pos=(300, 20)))
    demo.tick(1 / 60)
    fired = {entity for entity, _ in entities_with(demo.sb, Bullet)}
    assert len(fired) == 1
    for _ in range(30):
        demo.tick(1 / 60)
        assert {entity for entity, _ in entities_with(demo.sb, Bullet)} <= fired  # no second shot


def test_a_key_tap_shorter_than_a_frame_jumps_once(keyboard_demo):
    demo = keyboard_demo
    assert stands_on_ground(demo.sb, demo.player)
    key(pygame.KEYDOWN, pygame.K_SPACE)
    key(pygame.KEYUP, pygame.K_SPACE)
    demo.tick(1 / 60)
    with demo.sb.world():
        import esper
        assert esper.component_for_entity(demo.player, Velocity).vy < 0   # going up
    for _ in range(90):
        demo.tick(1 / 60)
    assert stands_on_ground(demo.sb, demo.player)                          # landed, no second jump
    for _ in range(5):
        demo.tick(1 / 60)
        assert stands_on_ground(demo.sb, demo.player)


def test_material_keys_pick_only_offered_materials_and_esc_quits(keyboard_demo):
    demo = keyboard_demo
    offered = demo.keyboard.materials
    key(pygame.KEYDOWN, pygame.K_2)
    demo.tick(1 / 60)
    assert demo.keyboard.spray_material == offered[1]
    key(pygame.KEYDOWN, pygame.K_9)   # beyond the offered materials: ignored
    demo.tick(1 / 60)
    assert demo.keyboard.spray_material == offered[1]
    key(pygame.KEYDOWN, pygame.K_ESCAPE)
    demo.tick(1 / 60)
    assert not demo.running


# --------------------------------------------------------- a real window
@pytest.mark.slow
def test_a_real_window_under_xvfb_switches_weapon_with_e_and_quits_with_esc(tmp_path):
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        pytest.skip("Xvfb is not installed (.ci/run installs it): no X display to open a real window on")
    xdotool = shutil.which("xdotool")
    if xdotool is None:
        pytest.skip("xdotool is not installed (.ci/run installs it): nothing to type into the window")
    read, write = os.pipe()
    server = subprocess.Popen([xvfb, "-displayfd", str(write), "-screen", "0", "800x600x24", "-nolisten", "tcp"],
                              pass_fds=(write,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(write)
    demo = None
    try:
        with os.fdopen(read) as handle:
            display = handle.readline().strip()
        assert display, "Xvfb did not report a display"
        env = {k: v for k, v in os.environ.items() if k != "SDL_VIDEODRIVER"}
        env.update(DISPLAY=f":{display}", SDL_AUDIODRIVER="dummy")
        demo = subprocess.Popen([sys.executable, "-m", "pixel_terrain", "--width", "400", "--height", "300",
                                 "--world-width", "800", "--world-height", "400"],
                                cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert demo.stdout is not None
        first = demo.stdout.readline()
        assert "window 400x300 open" in first, first + demo.stderr.read() if demo.stderr else first
        time.sleep(1.0)   # a few frames in the window

        def xdo(*words: str) -> None:
            subprocess.run([xdotool, *words], env=env, check=True, timeout=30)
        xdo("mousemove", "200", "150")   # no window manager: keys go to the window under the pointer
        xdo("key", "e")
        time.sleep(0.5)
        xdo("key", "Escape")
        out, err = demo.communicate(timeout=60)
        assert demo.returncode == 0, err
        summary = summary_of(out)
        assert summary.split("; weapon ")[1].split()[0] == weapon_names()[1], summary
        frames = int(summary.split("frames ")[1].split(";")[0])
        assert frames > 10
    finally:
        if demo is not None and demo.poll() is None:
            demo.kill()
            demo.wait()
        server.terminate()
        server.wait(timeout=30)


def test_standing_spot_refuses_bad_sizes_and_positions():
    with Sandbox(40, 20) as sb:
        for bad in ({"width": 0}, {"height": True}, {"width": 2.5}):
            with pytest.raises(ValueError, match="must be an int >= 1"):
                standing_spot(sb.terrain, 5, **bad)
        with pytest.raises(ValueError, match="x must be a finite number"):
            standing_spot(sb.terrain, float("nan"))
        assert standing_spot(sb.terrain, 20, 4, 4) == (20.0, 18.0)   # an empty world: on its bottom


def test_presses_on_a_paused_game_are_dropped(keyboard_demo):
    demo = keyboard_demo
    key(pygame.KEYDOWN, pygame.K_p)
    demo.tick(1 / 60)
    assert demo.paused
    pygame.event.post(pygame.event.Event(pygame.MOUSEBUTTONDOWN, button=1, pos=(300, 20)))
    pygame.event.post(pygame.event.Event(pygame.MOUSEBUTTONUP, button=1, pos=(300, 20)))
    demo.tick(1 / 60)
    key(pygame.KEYDOWN, pygame.K_p)
    demo.tick(1 / 60)
    assert not demo.paused and not entities_with(demo.sb, Bullet)
