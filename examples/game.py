"""A game of one's own on pixel-terrain: a PNG map, a player with weapons, the render loop.

``python examples/game.py [MAP.png] [--frames N] [--screenshot OUT.png]``: A/D run, W/space jump,
left click fires, Q/E or the wheel switch weapons, Esc quits; under SDL's dummy video driver
it runs N frames and exits.
"""

import argparse
import os
import time
from pathlib import Path

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")  # no banner on import

import esper  # noqa: E402
import pygame  # noqa: E402

from pixel_terrain import Sandbox  # noqa: E402
from pixel_terrain.components import Position  # noqa: E402
from pixel_terrain.engine.physics import physics_plugin  # noqa: E402
from pixel_terrain.systems.game import active_weapon, game_plugin, spawn_player  # noqa: E402
from pixel_terrain.systems.input import PygameController  # noqa: E402
from pixel_terrain.systems.render import Camera, Renderer, hud_lines  # noqa: E402
from pixel_terrain.systems.spawn import standing_spot  # noqa: E402
from pixel_terrain.systems.weapons import rifle, shotgun  # noqa: E402

MAP = Path(__file__).with_name("maps") / "worms-isle.png"  # 24-bit RGB: black is air


def main(argv: list[str] | None = None) -> str:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("map", nargs="?", default=str(MAP))
    parser.add_argument("--frames", type=int, default=120, help="frames to run without a display")
    parser.add_argument("--screenshot", help="write the last frame to this PNG")
    args = parser.parse_args(argv)
    headless = os.environ.get("SDL_VIDEODRIVER") == "dummy"
    pygame.display.init()  # only the display (the HUD starts its fonts): no audio device is opened
    screen = pygame.display.set_mode((960, 540))
    with Sandbox.from_png(args.map, plugins=[physics_plugin, game_plugin, rifle, shotgun]) as sb:
        camera = Camera(960, 540, sb.terrain.width, sb.terrain.height)
        renderer = Renderer(sb, 960, 540)
        controller = PygameController(camera.screen_to_world, materials=("sand",))
        player = spawn_player(sb, *standing_spot(sb.terrain, sb.terrain.width / 3), controller)
        clock, frame, running = pygame.time.Clock(), 0, True
        while running and not (headless and frame >= args.frames):
            for event in pygame.event.get():
                running &= not (event.type == pygame.QUIT or getattr(event, "key", None) == pygame.K_ESCAPE)
                controller.handle_event(event)
            start = time.perf_counter()
            sb.advance(sb.dt if headless else clock.tick(120) / 1000)
            sim_ms = (time.perf_counter() - start) * 1000
            with sb.world():
                position = esper.component_for_entity(player, Position)
            camera.follow(position.x, position.y)
            weapon = active_weapon(sb, player)
            renderer.draw(screen, sb, camera, hud=hud_lines(clock.get_fps() or None, sim_ms, renderer.render_ms, sb,
                                                            [f"weapon: {weapon.name if weapon else 'none'}"]))
            pygame.display.flip()
            frame += 1
        line = f"game: {frame} frames on {Path(args.map).name}; player at ({position.x:.0f}, {position.y:.0f})"
    if args.screenshot:
        pygame.image.save(screen, args.screenshot)
    pygame.quit()
    print(line)
    return line


if __name__ == "__main__":
    main()
