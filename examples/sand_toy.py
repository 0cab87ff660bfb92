"""A falling-sand toy: paint materials with the mouse, pick them from a palette.

``python examples/sand_toy.py [--frames N] [--screenshot OUT.png]``: the left mouse pours (sand, dirt,
rubber, glue), builds (rock, metal) or erases (air); keys 1-7 or a swatch pick; Esc quits; headless, a script plays."""

import argparse
import os
import time

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")  # no banner on import

import pygame  # noqa: E402

from pixel_terrain import Sandbox  # noqa: E402
from pixel_terrain.engine.physics import physics_plugin  # noqa: E402
from pixel_terrain.systems.materials import glue, rubber  # noqa: E402
from pixel_terrain.systems.render import Renderer, hud_lines  # noqa: E402

W, H, SWATCH = 640, 360, 26
PALETTE = ("sand", "dirt", "rubber", "glue", "rock", "metal", "air")
POURED = {"sand", "dirt", "rubber", "glue"}    # these fall as moving pixels; the rest are painted
SCRIPT = [(0, 40, "rock", 90, 190, 4, 1), (40, 60, "metal", 380, 210, 5, 0), (60, 200, "sand", 180, 60, 0, 0),
          (200, 270, "dirt", 450, 60, 0, 0), (270, 300, "rubber", 560, 150, 0, 0)]  # frames, material, start, step


def swatch_at(x: int, y: int) -> int | None:   # the palette runs down the right edge
    return (y - 6) // SWATCH if W - SWATCH - 6 <= x < W - 6 and 0 <= (y - 6) // SWATCH < len(PALETTE) else None


def use_brush(sb: Sandbox, material: str, x: int, y: int) -> None:
    x, y = min(max(x, 4), W - 5), min(max(y, 4), H - 5)   # the brush stays inside the world
    if material in POURED:
        sb.spray(x + 0.5, y + 0.5, 0.0, 40.0, 6, material, spread=1.0)
    else:
        sb.paint_rect(x - 4, y - 4, 9, 9, material)  # "air" erases


def main(argv: list[str] | None = None) -> str:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--frames", type=int, default=300, help="frames to run without a display")
    parser.add_argument("--screenshot", help="write the last frame to this PNG")
    args, headless = parser.parse_args(argv), os.environ.get("SDL_VIDEODRIVER") == "dummy"
    pygame.display.init()  # only the display (the HUD starts its fonts): no audio device is opened
    screen = pygame.display.set_mode((W, H))
    with Sandbox(W, H, plugins=[physics_plugin, rubber, glue]) as sb:
        sb.paint_rect(0, H - 12, W, 12, "rock")
        renderer, clock, picked, frame, running = Renderer(sb, W, H), pygame.time.Clock(), 0, 0, True
        while running and not (headless and frame >= args.frames):
            for event in pygame.event.get():
                running &= not (event.type == pygame.QUIT or getattr(event, "key", None) == pygame.K_ESCAPE)
                if event.type == pygame.KEYDOWN and pygame.K_1 <= event.key < pygame.K_1 + len(PALETTE):
                    picked = event.key - pygame.K_1
                elif event.type == pygame.MOUSEBUTTONDOWN and event.button == 1 and swatch_at(*event.pos) is not None:
                    picked = swatch_at(*event.pos)
            for first, last, material, x, y, dx, dy in SCRIPT if headless else ():
                if first <= frame % 300 < last:   # the scripted hand: a ramp, a shelf, sand, dirt, rubber
                    picked = PALETTE.index(material)
                    use_brush(sb, material, x + dx * (frame % 300 - first), y + dy * (frame % 300 - first))
            if not headless and pygame.mouse.get_pressed()[0] and swatch_at(*pygame.mouse.get_pos()) is None:
                use_brush(sb, PALETTE[picked], *pygame.mouse.get_pos())
            start = time.perf_counter()
            sb.advance(sb.dt if headless else clock.tick(60) / 1000)
            sim_ms = (time.perf_counter() - start) * 1000
            renderer.draw(screen, sb, hud=hud_lines(clock.get_fps() or None, sim_ms, renderer.render_ms, sb,
                                                    [f"{picked + 1}: {PALETTE[picked]}"]))
            for i, name in enumerate(PALETTE):   # packed B,G,R,A colours; the picked swatch stands out
                c = 0xFF14141E if name == "air" else sb.materials[name].palette[0]
                box = pygame.Rect(W - SWATCH - 6, 6 + i * SWATCH, SWATCH - 2, SWATCH - 2).inflate(8 * (i == picked), 0)
                pygame.draw.rect(screen, tuple(c.to_bytes(4, "little")[2::-1]), box)
            pygame.display.flip()
            frame += 1
        line = f"sand toy: {frame} frames; {len(sb.pixels):,} moving; {sb.census()}"
    if args.screenshot:
        pygame.image.save(screen, args.screenshot)
    pygame.quit()
    return line


if __name__ == "__main__":
    print(main())
