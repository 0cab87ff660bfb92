"""A map viewer for any Worms-style PNG: pan over it, blast holes in it, see what the engine read.

``python examples/map_viewer.py [MAP.png] [--air-colour R,G,B] [--frames N] [--screenshot OUT.png]``:
arrows/WASD or a right-drag pan, a left click blasts, the wheel sizes the blast, Esc quits.
A 24-bit map (no alpha) needs no options: black is air; headless, the view sweeps the map.
"""

import argparse
import os
import time
from pathlib import Path

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")  # no banner on import

import pygame  # noqa: E402

from pixel_terrain import Sandbox  # noqa: E402
from pixel_terrain.systems.render import Camera, Renderer, hud_lines  # noqa: E402

MAP = Path(__file__).with_name("maps") / "worms-isle.png"
VIEW = (960, 540)
PAN = {pygame.K_LEFT: (-1, 0), pygame.K_a: (-1, 0), pygame.K_RIGHT: (1, 0), pygame.K_d: (1, 0),
       pygame.K_UP: (0, -1), pygame.K_w: (0, -1), pygame.K_DOWN: (0, 1), pygame.K_s: (0, 1)}


def main(argv: list[str] | None = None) -> str:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("map", nargs="?", default=str(MAP))
    parser.add_argument("--air-colour", type=lambda t: tuple(int(p) for p in t.split(",")), metavar="R,G,B",
                        help="the key colour of air in a map without alpha (default black)")
    parser.add_argument("--frames", type=int, default=120, help="frames to run without a display")
    parser.add_argument("--screenshot", help="write the last frame to this PNG")
    args, headless = parser.parse_args(argv), os.environ.get("SDL_VIDEODRIVER") == "dummy"
    pygame.display.init()  # only the display (the HUD starts its fonts): no audio device is opened
    screen = pygame.display.set_mode(VIEW)
    with Sandbox.from_png(args.map, air_colour=args.air_colour) as sb:   # a ValueError names a bad map
        w, h = sb.terrain.width, sb.terrain.height
        camera, renderer, clock = Camera(*VIEW, w, h), Renderer(sb, *VIEW), pygame.time.Clock()
        centre, radius, frame, running = [w / 2, h / 2], 30, 0, True
        rule = sb.terrain.source.split(": ", 1)[-1]    # how the image was read (the path dropped)
        about = f"{Path(args.map).name}: {w}x{h}, {sb.terrain.solid_count():,} solid; {rule}"
        while running and not (headless and frame >= args.frames):
            for event in pygame.event.get():
                running &= not (event.type == pygame.QUIT or getattr(event, "key", None) == pygame.K_ESCAPE)
                if event.type == pygame.MOUSEBUTTONDOWN and event.button == 1:
                    sb.explode(*camera.screen_to_world(*event.pos), radius)
                elif event.type == pygame.MOUSEWHEEL:
                    radius = min(max(radius + 5 * event.y, 5), 200)
                elif event.type == pygame.MOUSEMOTION and event.buttons[2]:
                    centre = [centre[0] - event.rel[0], centre[1] - event.rel[1]]
            keys = pygame.key.get_pressed()
            for key, (dx, dy) in PAN.items():
                centre = [centre[0] + 12 * dx * keys[key], centre[1] + 12 * dy * keys[key]]
            if headless:   # sweep left to right along the middle, blasting every 20 frames
                centre = [w * (0.1 + 0.8 * frame / max(args.frames - 1, 1)), h / 2]
                if frame % 20 == 10:
                    sb.explode(*camera.screen_to_world(VIEW[0] // 2, VIEW[1] * 2 // 3), radius)
            centre = [min(max(centre[0], 0), w), min(max(centre[1], 0), h)]
            camera.follow(*centre)
            start = time.perf_counter()
            sb.advance(sb.dt if headless else clock.tick(60) / 1000)
            sim_ms = (time.perf_counter() - start) * 1000
            renderer.draw(screen, sb, camera, hud=hud_lines(clock.get_fps() or None, sim_ms, renderer.render_ms, sb,
                                                            [about, f"blast radius {radius} (wheel)"]))
            pygame.display.flip()
            frame += 1
        line = f"map viewer: {frame} frames on {about}; {sb.census()}"
    if args.screenshot:
        pygame.image.save(screen, args.screenshot)
    pygame.quit()
    return line


if __name__ == "__main__":
    print(main())
