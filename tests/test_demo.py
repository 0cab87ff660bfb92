"""The headless demo and the renderer, under SDL's dummy video driver."""

from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

pygame = pytest.importorskip("pygame")

from pixel_terrain.engine import Sandbox  # noqa: E402
from pixel_terrain.engine.imagemap import read_png  # noqa: E402
from pixel_terrain.systems.render import SKY_COLOUR, Renderer  # noqa: E402


def test_headless_demo_writes_a_screenshot_of_the_world(tmp_path, capsys):
    from pixel_terrain.demo.__main__ import main

    shot = tmp_path / "shot.png"
    assert main(["--headless", "--frames", "40", "--width", "320", "--height", "200",
                 "--screenshot", str(shot)]) == 0
    rgba, _ = read_png(shot)
    assert rgba.shape == (200, 320, 4)
    out = capsys.readouterr().out
    assert "census after 40 frames" in out
    # The bottom rows of the generated world are rock, so they are not sky.
    sky = np.array([(SKY_COLOUR >> 16) & 255, (SKY_COLOUR >> 8) & 255, SKY_COLOUR & 255])
    assert not np.all(rgba[-1, :, :3] == sky, axis=-1).any()


def test_renderer_shows_terrain_colour_sky_and_moving_pixels():
    with Sandbox(64, 48, seed=1) as sb:
        sb.paint_rect(0, 30, 64, 18, "dirt")
        painted = sb.terrain.colour.copy()
        sb.explode(32, 36, 6)
        sb.step(2)  # heavy debris is drawn 2x2 and starts out covering its crater
        renderer = Renderer(64, 48)
        frame = renderer.compose(sb)
        background = renderer.compose_background(sb)  # sky gradient and parallax layer
        assert frame[45, 5] == sb.terrain.colour[5 + 45 * 64]  # a known solid pixel
        occupied = set()  # cells moving pixels cover (heavier than 1: 2x2)
        for x, y, mass in zip(np.floor(sb.pixels.x).astype(int).tolist(),
                              np.floor(sb.pixels.y).astype(int).tolist(), sb.pixels.mass.tolist()):
            occupied.update([(x, y)] if mass == 1 else [(x, y), (x + 1, y), (x, y + 1), (x + 1, y + 1)])
        crater = [(x, y) for y in range(32, 40) for x in range(28, 36)
                  if not sb.terrain.is_solid(x, y) and (x, y) not in occupied]
        assert crater, "the blast carved cells that no debris covers"
        for x, y in crater:
            assert frame[y, x] == background[y, x] != painted[x + y * 64]
        for x, y, colour in zip(sb.pixels.x, sb.pixels.y, sb.pixels.colour):
            assert frame[int(y), int(x)] in {int(c) | 0xFF000000 for c in sb.pixels.colour}
        assert len(sb.pixels) > 0


def test_headless_demo_plays_on_a_png_without_alpha_and_says_which_rule(tmp_path, capsys):
    from pixel_terrain.demo.__main__ import main
    from pixel_terrain.engine.imagemap import write_png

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


def test_demo_help_lists_the_options(capsys):
    from pixel_terrain.demo.__main__ import main

    with pytest.raises(SystemExit) as exit_info:
        main(["--help"])
    assert exit_info.value.code == 0
    out = capsys.readouterr().out
    for option in ("--terrain", "--mask", "--air-colour", "--headless", "--frames", "--screenshot"):
        assert option in out


def test_demo_reports_a_bad_terrain_file(tmp_path, capsys):
    from pixel_terrain.demo.__main__ import main

    bad = tmp_path / "not.png"
    bad.write_text("hello")
    assert main(["--headless", "--frames", "1", "--terrain", str(bad)]) == 2
    assert "not a PNG" in capsys.readouterr().err


def test_demo_lists_scenes_and_runs_one_headless(tmp_path, capsys):
    from pixel_terrain.demo.__main__ import main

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


def test_demo_records_a_replay_and_plays_it_back_verified(tmp_path, capsys):
    from pixel_terrain.demo.__main__ import main

    run = tmp_path / "run.replay"
    assert main(["--headless", "--frames", "25", "--width", "320", "--height", "180",
                 "--record", str(run), "--screenshot", str(tmp_path / "a.png")]) == 0
    recorded = capsys.readouterr().out
    assert "recorded 25 frames" in recorded
    assert main(["--headless", "--replay", str(run), "--width", "320", "--height", "180",
                 "--screenshot", str(tmp_path / "b.png")]) == 0
    replayed = capsys.readouterr().out
    assert "replay verified: 25 frames" in replayed
    census = [line for line in recorded.splitlines() if line.startswith("census")]
    assert census and census == [line for line in replayed.splitlines() if line.startswith("census")]
