"""The demo's HUD and controls: the weapon line, pause, reset, --air-tolerance, the health line."""

from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

pygame = pytest.importorskip("pygame")

from pixel_terrain.components import Intent  # noqa: E402
from pixel_terrain.demo.__main__ import Demo, demo_plugins, main, parse_args  # noqa: E402
from pixel_terrain.engine import Sandbox  # noqa: E402
from pixel_terrain.engine.io.imagemap import write_png  # noqa: E402
from pixel_terrain.systems.game import entities_with  # noqa: E402


def make_demo(*argv: str) -> Demo:
    pygame.display.init()
    pygame.font.init()
    args = parse_args(["--width", "320", "--height", "180", *argv])
    demo = Demo(args, pygame.display.set_mode((320, 180)), demo_plugins(args.plugin))
    pygame.event.clear()
    return demo


@pytest.fixture
def keyboard_demo():
    demo = make_demo("--world-width", "640", "--world-height", "240")
    for _ in range(10):
        demo.tick(1 / 60)
    yield demo
    demo.sb.close()


def held_line(demo: Demo) -> str:
    return demo.hud_lines()[-1]


# ------------------------------------------------------------------ weapon line
def test_hud_names_a_weapon_only_where_the_scene_has_weapons():
    for scene, has_weapons in (("bounce-lab", False), ("caves", True)):
        demo = make_demo("--scene", scene, "--headless")
        try:
            demo.frame(1 / 60)
            line = held_line(demo)
            assert ("weapon:" in line) is has_weapons, (scene, line)
            assert "spray:" in line                      # both scenes spray
            assert (demo.weapon_text() == "none") is not has_weapons
            assert demo.summary().endswith("weapon none") is not has_weapons
        finally:
            demo.sb.close()


def test_hud_weapon_line_on_the_procedural_world(keyboard_demo):
    assert f"weapon: {keyboard_demo.weapon_text()} (wheel, Q/E)" in held_line(keyboard_demo)


# ------------------------------------------------------------------- pause
def key(kind: int, code: int) -> None:
    pygame.event.post(pygame.event.Event(kind, key=code, mod=0, unicode="", scancode=0))


def test_weapon_switched_while_paused_is_in_hand_when_play_resumes(keyboard_demo):
    demo = keyboard_demo
    first = demo.weapon_text().split()[0]
    key(pygame.KEYDOWN, pygame.K_p)
    key(pygame.KEYUP, pygame.K_p)
    demo.tick(1 / 60)
    assert demo.paused
    steps = demo.sb.clock.steps
    key(pygame.KEYDOWN, pygame.K_e)
    key(pygame.KEYUP, pygame.K_e)
    for _ in range(3):                       # paused frames: nothing steps, the pick waits
        demo.tick(1 / 60)
    assert demo.sb.clock.steps == steps and demo.weapon_text().split()[0] == first
    key(pygame.KEYDOWN, pygame.K_p)
    demo.tick(1 / 60)
    assert not demo.paused
    assert demo.weapon_text().split()[0] != first   # the pick made while paused


def test_a_click_while_paused_still_fires_nothing_later(keyboard_demo):
    from pixel_terrain.components import Bullet
    demo = keyboard_demo
    key(pygame.KEYDOWN, pygame.K_p)
    demo.tick(1 / 60)
    pygame.event.post(pygame.event.Event(pygame.MOUSEBUTTONDOWN, button=1, pos=(300, 20)))
    pygame.event.post(pygame.event.Event(pygame.MOUSEBUTTONUP, button=1, pos=(300, 20)))
    demo.tick(1 / 60)
    key(pygame.KEYDOWN, pygame.K_p)
    demo.tick(1 / 60)
    assert not entities_with(demo.sb, Bullet)


# ------------------------------------------------------------------- reset
def test_after_reset_the_aim_follows_the_mouse_at_once(keyboard_demo):
    demo = keyboard_demo
    pygame.event.post(pygame.event.Event(pygame.MOUSEMOTION, pos=(300, 30), rel=(0, 0), buttons=(0, 0, 0)))
    demo.tick(1 / 60)
    key(pygame.KEYDOWN, pygame.K_r)
    key(pygame.KEYUP, pygame.K_r)
    demo.tick(1 / 60)                        # the reset, then one step: no mouse motion since
    (_, (intent,)), = [e for e in entities_with(demo.sb, Intent) if e[0] == demo.player]
    expected = demo.camera.screen_to_world(300, 30)
    # The step used the camera of that frame; the aim is the mouse's world point, not (0, 0)'s.
    assert intent.aim_x > demo.camera.screen_to_world(0, 0)[0] + 200
    assert abs(intent.aim_y - expected[1]) < demo.args.height


# ------------------------------------------------------------ air tolerance
def halo_map(path) -> None:
    """A Worms-style 24-bit map: black air, a brown island ringed by a near-black halo."""
    image = np.zeros((120, 200, 3), dtype=np.uint8)
    image[60:110, 40:160] = (130, 90, 50)
    image[58:60, 40:160] = (12, 8, 10)     # anti-aliasing halo above the island
    image[60:110, 38:40] = (20, 16, 14)    # ... and at its side
    write_png(path, image)


def test_air_tolerance_makes_near_black_halos_air(tmp_path):
    path = tmp_path / "map.png"
    halo_map(path)
    with Sandbox.from_png(str(path)) as exact, Sandbox.from_png(str(path), air_tolerance=24) as tolerant:
        assert exact.terrain.is_solid(100, 58) and exact.terrain.is_solid(38, 80)
        assert not tolerant.terrain.is_solid(100, 58) and not tolerant.terrain.is_solid(38, 80)
        assert tolerant.terrain.is_solid(100, 60) and tolerant.census().static == 50 * 120
        assert "within 24" in tolerant.terrain.source
    with Sandbox.from_png(str(path), air_tolerance=16) as partial:
        assert not partial.terrain.is_solid(100, 58) and partial.terrain.is_solid(38, 80)  # 20 > 16


@pytest.mark.parametrize("bad", [-1, 255, 2.5, True, "12"])
def test_air_tolerance_is_validated(tmp_path, bad):
    path = tmp_path / "map.png"
    halo_map(path)
    with pytest.raises(ValueError, match=r"air_tolerance must be an int in 0\.\.254"):
        Sandbox.from_png(str(path), air_tolerance=bad)


def test_demo_air_tolerance_option(tmp_path, capsys):
    path = tmp_path / "map.png"
    halo_map(path)
    for bad in ("-1", "255"):
        with pytest.raises(SystemExit):
            parse_args(["--terrain", str(path), "--air-tolerance", bad])
        assert "--air-tolerance must be in 0..254" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        parse_args(["--air-tolerance", "10"])
    assert "--air-tolerance needs --terrain" in capsys.readouterr().err
    assert main(["--headless", "--frames", "3", "--width", "200", "--height", "120", "--terrain", str(path),
                 "--air-tolerance", "24", "--screenshot", str(tmp_path / "shot.png")]) == 0
    assert "(each channel within 24) are air" in capsys.readouterr().out


# ------------------------------------------------------------------ health
def test_health_plugin_shows_in_the_hud():
    demo = make_demo("--world-width", "640", "--world-height", "240", "--plugin", "health", "--headless")
    try:
        demo.frame(1 / 60)
        assert "health: P1 100" in demo.hud_lines()
    finally:
        demo.sb.close()
