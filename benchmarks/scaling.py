"""Cost follows activity, not world size: idle steps, steps per moving pixel, dirty-tile renders.

    python -m benchmarks.scaling [--repeats 5]

1. *Idle step* (nothing moving, the full core and game pipelines) at 512×256,
   2048×1024 and 8192×4096, half of each world solid.  Target: the largest ≤ 1.5× the
   smallest.
2. *Step cost* at 1k, 10k and 100k moving pixels, in two settings: pixels in open sky
   (the occupancy broad phase skips their rays) and pixels at rest in air pockets of a
   terrain lattice (every ray is cast).  Target: close to linear (the µs per pixel stays flat).
3. *Render* of a 1280×720 view over a 3072×1024 world: the tile upload after a small
   explosion (a few dirty tiles) against a full re-upload, and whole frames of each.

Figures are medians of ``--repeats`` timings, each over many steps.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from pixel_terrain.engine import Sandbox
from pixel_terrain.systems.game import game_plugin
from pixel_terrain.engine.physics import physics_plugin


def _median_step_seconds(sb: Sandbox, steps: int, repeats: int) -> float:
    sb.step(5)  # warm-up: caches, the occupancy table
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        sb.step(steps)
        samples.append((time.perf_counter() - start) / steps)
    return statistics.median(samples)


def idle(repeats: int) -> list[tuple[str, float]]:
    rows = []
    for width, height in ((512, 256), (2048, 1024), (8192, 4096)):
        with Sandbox(width, height, plugins=[physics_plugin, game_plugin]) as sb:
            sb.paint_rect(0, height // 2, width, height - height // 2, "dirt")
            rows.append((f"{width}×{height}", _median_step_seconds(sb, 2000, repeats)))
    return rows


def moving(repeats: int) -> list[tuple[str, int, float]]:
    rows = []
    rng = np.random.default_rng(1)
    for setting in ("open sky", "terrain lattice"):
        for count in (1_000, 10_000, 100_000):
            with Sandbox(2048, 1024, gravity=0.0, plugins=[physics_plugin]) as sb:
                if setting == "open sky":
                    sb.paint_rect(0, 900, 2048, 124, "dirt")
                    x = rng.uniform(100, 1948, count)  # far from the sides: none escapes
                    y = rng.uniform(100, 600, count)
                    vx, vy = rng.uniform(-30, 30, count), rng.uniform(-30, 30, count)
                else:
                    # Solid pixels every 4 cells: every 8×8 occupancy block holds terrain.
                    grid = sb.terrain.material.reshape(1024, 2048)
                    lattice = np.zeros_like(grid)
                    lattice[::4, ::4] = 1
                    sb.terrain.write(np.flatnonzero(lattice.reshape(-1)), 1, 0xFF7A5430)
                    sb.ledger.created += int(lattice.sum())
                    cells = rng.choice(np.flatnonzero(lattice.reshape(-1) == 0), count, replace=False)
                    x, y = cells % 2048 + 0.5, cells // 2048 + 0.5
                    vx = vy = np.zeros(count)
                sand = sb.materials.resolve("sand")
                sb.pixels.add(x, y, vx, vy, sand, sb.materials.pick_colours(sand, count, rng), 1)
                sb.ledger.created += count
                seconds = _median_step_seconds(sb, 10, repeats)
                assert len(sb.pixels) == count and sb.census().balanced
                rows.append((setting, count, seconds))
    return rows


def render(repeats: int) -> list[tuple[str, float, int]]:
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    import pygame

    from pixel_terrain.systems.render import Camera, Renderer

    pygame.init()
    screen = pygame.display.set_mode((1280, 720))
    rows = []
    with Sandbox.generated(3072, 1024, seed=2) as sb:
        camera = Camera(1280, 720, 3072, 1024)
        camera.follow(1536, 512)
        renderer = Renderer(sb, 1280, 720)
        renderer.draw(screen, sb, camera)
        for label, dirty in (("few dirty tiles (one r=10 blast)", False), ("full re-upload", True)):
            sync_times, frame_times, tiles = [], [], []
            for i in range(repeats * 4):
                if dirty:
                    sb.terrain.dirty_tiles[:] = True
                else:
                    sb.explode(1000 + 37 * i, 500, 10)
                start = time.perf_counter()
                tiles.append(renderer.sync(sb.terrain))
                sync_times.append(time.perf_counter() - start)
                if dirty:
                    sb.terrain.dirty_tiles[:] = True
                else:
                    sb.explode(1000 + 37 * i, 520, 10)
                start = time.perf_counter()
                renderer.draw(screen, sb, camera)
                frame_times.append(time.perf_counter() - start)
            rows.append((label + ": tile upload", statistics.median(sync_times), int(statistics.median(tiles))))
            rows.append((label + ": whole frame", statistics.median(frame_times), int(statistics.median(tiles))))
    pygame.quit()
    return rows


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)

    idle_rows = idle(args.repeats)
    print("Idle step (nothing moving; full core + game pipeline)\n")
    print("| world | µs per step | ÷ smallest |")
    print("|---|---:|---:|")
    for label, seconds in idle_rows:
        print(f"| {label} | {seconds * 1e6:.1f} | {seconds / idle_rows[0][1]:.2f}× |")

    print("\nStep cost against moving pixels (2048×1024, core physics)\n")
    print("| setting | moving pixels | ms per step | µs per pixel |")
    print("|---|---:|---:|---:|")
    for setting, count, seconds in moving(args.repeats):
        print(f"| {setting} | {count:,} | {seconds * 1e3:.2f} | {seconds / count * 1e6:.3f} |")

    print("\nRender, 1280×720 view of 3072×1024\n")
    print("| case | ms | tiles uploaded |")
    print("|---|---:|---:|")
    for label, seconds, tiles in render(args.repeats):
        print(f"| {label} | {seconds * 1e3:.2f} | {tiles} |")


if __name__ == "__main__":
    main()
