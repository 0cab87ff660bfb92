"""examples/: the game of one's own runs headless, and the Worms-style map behaves like one."""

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


@pytest.mark.slow
def test_the_game_of_ones_own_is_short_and_runs_headless(tmp_path):
    source = (EXAMPLES / "game.py").read_text(encoding="utf-8")
    assert len(source.splitlines()) <= 60
    env = dict(os.environ, SDL_VIDEODRIVER="dummy", SDL_AUDIODRIVER="dummy", PYGAME_HIDE_SUPPORT_PROMPT="1")
    done = subprocess.run([sys.executable, str(EXAMPLES / "game.py"), "--frames", "40"], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "game: 40 frames on worms-isle.png" in done.stdout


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
