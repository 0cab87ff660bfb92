"""Draw the pictures of docs/rules/players.md with the code checked out.

    python docs/rules/players_pictures.py SUFFIX   # writes docs/images/players-*-SUFFIX.png

``hill``: the demo's own seed-0 world; the player walks right from the demo's spawn
for at most 240 steps or until x = 1528 (half-way up the first hill), 3x zoom.
``slope``: a player dropped onto a 50 degree rock slope rests for 2 s, 6x zoom.
``knockback`` (after only): a blast beside a player and the path it is thrown on, 3x zoom.
The ``before`` pictures were drawn by this script on the code before players climbed.
"""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
import pygame  # noqa: E402

from pixel_terrain.components import Intent, Player, Position  # noqa: E402
from pixel_terrain.demo.__main__ import build_world, demo_plugins, parse_args  # noqa: E402
from pixel_terrain.engine import Sandbox  # noqa: E402
from pixel_terrain.engine.physics import physics_plugin  # noqa: E402
from pixel_terrain.systems.game import (FixedController, ScriptedController, entities_with, game_plugin,  # noqa: E402
                                        spawn_player)
from pixel_terrain.systems.render import Camera, Renderer  # noqa: E402
from pixel_terrain.systems.spawn import standing_spot  # noqa: E402

IMAGES = Path(__file__).resolve().parents[1] / "images"


def save(sb: Sandbox, view_w: int, view_h: int, zoom: int, centre: tuple[float, float] | None, out: Path) -> None:
    camera = Camera(view_w, view_h, sb.terrain.width, sb.terrain.height)
    if centre is not None:
        camera.follow(*centre)
    view = pygame.Surface((view_w, view_h))
    Renderer(sb, view_w, view_h, parallax=False).draw(view, sb, camera)
    pygame.image.save(pygame.transform.scale(view, (view_w * zoom, view_h * zoom)), str(out))


def hill(out: Path) -> str:
    sb = build_world(parse_args([]), demo_plugins())
    x, y = standing_spot(sb.terrain, sb.terrain.width / 4, 15, 15)
    spawn_player(sb, x, y, ScriptedController(lambda step: Intent(move=1, aim_x=4000.0, aim_y=300.0)))
    steps = 0
    while steps < 240:
        sb.step()
        steps += 1
        (_, (player, position)), = entities_with(sb, Player, Position)
        if position.x >= 1528:
            break
    save(sb, 400, 225, 3, (position.x, position.y), out)
    sb.close()
    return f"hill: after {steps} steps x = {position.x:.1f}, on the ground: {player.on_ground}"


def slope(out: Path) -> str:
    width, height = 120, 68
    sb = Sandbox(width, height, plugins=[physics_plugin, game_plugin])
    rise = math.tan(math.radians(50))
    for x in range(width):
        top = max(10, min(60, int(60 - max(0, x - 30) * rise)))
        sb.paint_rect(x, top, 1, height - top, "rock")
    spawn_player(sb, 50, 5, FixedController(Intent(aim_x=200.0, aim_y=20.0)))
    sb.step(120)
    (_, (player, position)), = entities_with(sb, Player, Position)
    grid = sb.terrain.material.reshape(height, width) != 0
    bottom = math.floor(position.y - player.height / 2) + player.height
    gap = int(grid[:, math.floor(position.x)].argmax()) - bottom
    save(sb, width, height, 6, None, out)
    sb.close()
    return f"slope: ground under the centre {gap} px below the box"


def knockback(out: Path) -> str:
    """A rifle blast (radius 60) 30 px left of a standing player on dirt: the
    player's path over the next 1.5 s, a dot every 3 steps."""
    width, height = 400, 135
    sb = Sandbox(width, height, seed=1, plugins=[physics_plugin, game_plugin])
    sb.paint_rect(0, 100, width, height - 100, "dirt")
    spawn_player(sb, 90, 92, FixedController(Intent(aim_x=300.0, aim_y=92.0)))
    sb.step(10)
    (_, (player, position)), = entities_with(sb, Player, Position)
    sb.explode(position.x - player.width / 2 - 30, position.y + 4, 60.0)
    path = []
    for _ in range(90):
        sb.step()
        (_, (player, position)), = entities_with(sb, Player, Position)
        path.append((position.x, position.y))
    zoom = 3
    view = pygame.Surface((width, height))
    Renderer(sb, width, height, parallax=False).draw(view, sb, Camera(width, height, width, height))
    picture = pygame.transform.scale(view, (width * zoom, height * zoom))
    for x, y in path[::3]:
        pygame.draw.circle(picture, (255, 230, 90), (round(x * zoom), round(y * zoom)), 3)
    pygame.image.save(picture, str(out))
    return f"knockback: landed {path[-1][0] - 90:.0f} px to the right, highest {92 - min(y for _, y in path):.0f} px up"


def main(suffix: str) -> None:
    pygame.display.init()
    pygame.font.init()
    pygame.display.set_mode((1, 1))
    IMAGES.mkdir(exist_ok=True)
    print(hill(IMAGES / f"players-hill-{suffix}.png"))
    print(slope(IMAGES / f"players-slope-{suffix}.png"))
    if suffix != "before":  # blasts did not push players before
        print(knockback(IMAGES / "players-knockback.png"))
    pygame.quit()


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "after")
