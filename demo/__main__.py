"""``python -m demo``: a window onto a procedural world you can blow up.

Left click blasts a crater, right click sprays pixels, 1–5 pick the spray
material, P pauses, R resets, Esc quits.  With no display (or ``--headless``)
it runs a scripted session under SDL's dummy driver, writes a screenshot and
prints the census.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time


def _parse(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m demo", description=__doc__.split("\n")[0])
    parser.add_argument("--width", type=int, default=1280, help="world and window width (px)")
    parser.add_argument("--height", type=int, default=720, help="world and window height (px)")
    parser.add_argument("--seed", type=int, default=0, help="world and simulation seed")
    parser.add_argument("--headless", action="store_true",
                        help="no window: scripted run with the dummy video driver")
    parser.add_argument("--frames", type=int, default=180, help="frames to run headless")
    parser.add_argument("--screenshot", default="demo-shot.png", help="headless screenshot path")
    return parser.parse_args(argv)


def _no_display() -> bool:
    return (os.environ.get("SDL_VIDEODRIVER") in (None, "") and not os.environ.get("DISPLAY")
            and not os.environ.get("WAYLAND_DISPLAY") and sys.platform.startswith("linux"))


def main(argv: list[str] | None = None) -> int:
    args = _parse(argv)
    if not args.headless and _no_display():
        print("demo: no display found; running headless (use --headless to ask for it)")
        args.headless = True
    if args.headless:
        os.environ["SDL_VIDEODRIVER"] = "dummy"
        os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    import pygame

    from engine import Sandbox
    from systems.render import Renderer

    materials = ("sand", "dirt", "rock", "metal", "sand")

    def new_world() -> Sandbox:
        return Sandbox.generated(args.width, args.height, seed=args.seed)

    pygame.init()
    screen = pygame.display.set_mode((args.width, args.height))
    pygame.display.set_caption("destructible pixel terrain")
    renderer = Renderer(args.width, args.height)
    sb = new_world()
    spray_material = materials[0]
    paused = False
    sim_ms = 0.0
    fps = 0.0
    last = time.perf_counter()
    frame = 0
    running = True
    while running:
        now = time.perf_counter()
        elapsed, last = now - last, now
        fps = 0.9 * fps + 0.1 * (1.0 / max(elapsed, 1e-6))
        if args.headless:
            elapsed = sb.dt  # fixed time per frame: the run is reproducible
            t = frame * sb.dt
            if frame % 30 == 10:
                sb.explode(args.width * (0.2 + 0.6 * ((frame // 30) % 5) / 4), args.height * 0.55, 40)
            if frame % 3 == 0:
                sb.spray(args.width * 0.15, args.height * 0.1, 900 * math.cos(t), -200, 40, "sand", 0.2)
            if frame + 1 >= args.frames:
                running = False
        for event in pygame.event.get():
            if event.type == pygame.QUIT or (event.type == pygame.KEYDOWN and event.key == pygame.K_ESCAPE):
                running = False
            elif event.type == pygame.KEYDOWN:
                if event.key == pygame.K_p:
                    paused = not paused
                elif event.key == pygame.K_r:
                    sb.close()
                    sb = new_world()
                elif pygame.K_1 <= event.key <= pygame.K_5:
                    spray_material = materials[event.key - pygame.K_1]
            elif event.type == pygame.MOUSEBUTTONDOWN and event.button == 1:
                sb.explode(event.pos[0], event.pos[1], 40)
        if not args.headless and pygame.mouse.get_pressed()[2]:
            mx, my = pygame.mouse.get_pos()
            if 0 <= mx < args.width and 0 <= my < args.height:
                sb.spray(mx, my, 0.0, -600.0, 20, spray_material, spread=1.0)
        if not paused:
            start = time.perf_counter()
            sb.advance(elapsed)
            sim_ms = (time.perf_counter() - start) * 1000
        renderer.draw(screen, sb)
        c = sb.census()
        renderer.draw_hud(screen, [
            f"FPS {fps:5.1f}   sim {sim_ms:5.1f} ms   moving {len(sb.pixels):,}   spray: {spray_material}",
            f"static {c.static:,}  dynamic {c.dynamic:,}  created {c.created:,}  "
            f"destroyed {c.destroyed:,}  escaped {c.escaped:,}",
            "LMB blast  RMB spray  1-5 material  P pause  R reset  Esc quit" + ("  [paused]" if paused else ""),
        ])
        pygame.display.flip()
        frame += 1
    if args.headless:
        pygame.image.save(screen, args.screenshot)
        print(f"screenshot: {args.screenshot}")
        print(f"census after {frame} frames: {sb.census()}")
    sb.close()
    pygame.quit()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
