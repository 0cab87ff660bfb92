"""Per-frame cost of simulation and rendering at 1280×720 with 20,000 to 1,000,000 moving pixels.

    python -m benchmarks.frame [--frames 300] [--warmup 120] [--targets 20000,100000,300000,1000000]
                               [--kernels auto] [--normals] [--paths fused,per-phase] [--threads N]

Headless (SDL's dummy video driver).  Each ``--targets`` entry is one run (by default
20,000, 100,000, 300,000 and 1,000,000 moving pixels) on the ``--kernels`` path (``auto``: compiled when
numba is installed), and the table puts them side by side.  A ``Sandbox.generated(3072, 1024)`` world with
the physics and game plugins; one player (``spawn_player`` with a
``ScriptedController``) runs back and forth, jumps, and fires small-radius bullets
at the ground; the camera follows it.  Every frame the scene tops the moving
pixels up toward ``--target`` (at most ``target/60`` new ones a frame) by spraying
them upward from just above the ground at 16 points across the view, so they fly,
land, pile up and dirty terrain tiles the whole time.

Each frame is one ``sb.step()`` at dt = 1/60 (timed as *simulation*) and one
``Renderer.draw`` with the standard HUD (timed as *rendering*; it includes the
dirty-tile upload).  ``pygame.display.flip`` is not timed: under the dummy driver
it measures nothing.  Medians and worst frames after the warm-up are printed as a
markdown table.  On the compiled path each target runs twice, side by side in the
table: ``fused`` (the core motion systems fused where the schedule lets them,
``engine.fusion``; with the game's sprayers between integrate and the ray walk, the
ray walk and respond are fused) and ``per phase`` (``sb.kernels.fuses = False``: one
system per phase, Python between them); ``--paths`` picks either.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time

os.environ["SDL_VIDEODRIVER"] = "dummy"
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import pygame  # noqa: E402

from pixel_terrain.components import Intent, Player, Position, Weapon  # noqa: E402
from pixel_terrain.engine import Sandbox  # noqa: E402
from pixel_terrain.systems.game import ScriptedController, entities_with, game_plugin, spawn_player  # noqa: E402
from pixel_terrain.engine.physics import physics_plugin  # noqa: E402
from pixel_terrain.systems.render import Camera, Renderer, hud_lines  # noqa: E402

VIEW = (1280, 720)
WORLD = (3072, 1024)
SOURCES = 16


def _script(step: int) -> Intent:
    """Run right then left (3 s each), hop every 2 s, aim at the ground ahead, fire."""
    t = step / 60
    direction = 1 if (step // 180) % 2 == 0 else -1
    return Intent(move=direction, jump=step % 120 == 0,
                  aim_x=WORLD[0] / 2 + 500 * math.sin(t * 0.7), aim_y=WORLD[1] * 0.75,
                  fire=True)


def _ground(sb: Sandbox, x: int) -> int:
    """Top solid row of column ``x`` (the world height if the column is all air)."""
    column = sb.terrain.material_grid()[:, x]
    solid = column != 0
    return int(solid.argmax()) if solid.any() else sb.terrain.height


def _top_up(sb: Sandbox, camera: Camera, target: int, frame: int) -> None:
    deficit = min(target - len(sb.pixels), max(1, target // 60))
    if deficit <= 0:
        return
    width = sb.terrain.width
    per_source = -(-deficit // SOURCES)
    for i in range(SOURCES):
        x = min(max(camera.x + (i + 0.5) * camera.view_width / SOURCES, 0), width - 1)
        y = min(max(_ground(sb, int(x)) - 24, 2), sb.terrain.height - 1)
        material = "sand" if (i + frame) % 3 else "dirt"
        sb.spray(float(x), float(y), 0.0, -650.0, per_source, material, spread=0.6)


def run(frames: int, warmup: int, target: int, normals: bool, seed: int,
        kernels: str = "auto", fuse: bool = True) -> dict[str, list[float]]:
    pygame.init()
    screen = pygame.display.set_mode(VIEW)
    samples: dict[str, list[float]] = {"sim": [], "render": [], "total": [], "moving": [], "tiles": []}
    with Sandbox.generated(*WORLD, seed=seed, plugins=[physics_plugin, game_plugin], kernels=kernels) as sb:
        samples["kernels"] = [sb.kernels.name]  # type: ignore[list-item]
        sb.kernels.fuses = fuse
        spawn_player(sb, WORLD[0] / 2, 0, ScriptedController(_script),
                     weapon=Weapon(fire_interval=0.75, radius=25.0))
        camera = Camera(*VIEW, *WORLD)
        renderer = Renderer(sb, *VIEW, show_normals=normals)
        sim_ms = 0.0
        for frame in range(warmup + frames):
            _top_up(sb, camera, target, frame)
            start = time.perf_counter()
            sb.step()
            sim_ms = (time.perf_counter() - start) * 1000
            players = entities_with(sb, Player, Position)
            if players:
                position = players[0][1][1]
                camera.follow(position.x, position.y)
            moving = len(sb.pixels)
            renderer.draw(screen, sb, camera, hud=hud_lines(60.0, sim_ms, renderer.render_ms, sb))
            pygame.display.flip()
            pygame.event.pump()
            if frame >= warmup:
                samples["sim"].append(sim_ms)
                samples["render"].append(renderer.render_ms)
                samples["total"].append(sim_ms + renderer.render_ms)
                samples["moving"].append(moving)
                samples["tiles"].append(renderer.tiles_uploaded_last_frame)
        census = sb.census()
        assert census.balanced, census
    pygame.quit()
    return samples


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--frames", type=int, default=300, help="measured frames (after the warm-up)")
    parser.add_argument("--warmup", type=int, default=120, help="frames run before measuring")
    parser.add_argument("--targets", default="20000,100000,300000,1000000",
                        help="moving pixels kept alive, one run each")
    parser.add_argument("--kernels", default="auto", help="kernel path (auto, compiled, vector, scalar)")
    parser.add_argument("--normals", action="store_true", help="draw the normals overlay too")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--paths", default="fused,per-phase",
                        help="compiled physics as run: fused and/or per-phase (other kernel paths: one run)")
    parser.add_argument("--threads", type=int, default=0,
                        help="threads of the compiled parallel phases (0: numba's default)")
    args = parser.parse_args(argv)
    try:
        targets = [int(t) for t in args.targets.split(",") if t]
    except ValueError:
        parser.error(f"--targets must be comma-separated ints, got {args.targets!r}")
    if args.frames < 1 or args.warmup < 0 or not targets or min(targets) < 0:
        parser.error("--frames must be >= 1, --warmup and every target >= 0")
    threads = ""
    if args.kernels in ("auto", "compiled"):
        try:
            import numba
        except ImportError:
            pass
        else:
            if args.threads > 0:
                numba.set_num_threads(args.threads)
            threads = f" on {numba.get_num_threads()} thread(s)"
    paths = [p for p in args.paths.split(",") if p]
    if not paths or set(paths) - {"fused", "per-phase"}:
        parser.error(f"--paths must be fused and/or per-phase, got {args.paths!r}")
    runs, walls, columns = [], [], []
    for target in targets:
        for path in paths:
            wall = time.perf_counter()
            runs.append(run(args.frames, args.warmup, target, args.normals, args.seed, args.kernels,
                            fuse=path == "fused"))
            walls.append(time.perf_counter() - wall)
            if runs[-1]["kernels"][0] != "compiled":  # the other paths do not fuse: one run
                columns.append(f"{target:,} moving")
                break
            columns.append(f"{target:,} {path}")
    kernels = runs[0]["kernels"][0]
    if kernels == "compiled":
        kernels = f"compiled ({' and '.join(paths)}), parallel integrator{threads}"
    print(f"view {VIEW[0]}x{VIEW[1]}, world {WORLD[0]}x{WORLD[1]}, {args.frames} frames after "
          f"{args.warmup} warm-up, dt = 1/60, kernels: {kernels}, normals overlay "
          f"{'on' if args.normals else 'off'}; median ms per frame (worst in brackets)\n")
    print("| per frame | " + " | ".join(columns) + " |")
    print("|---|" + "---:|" * len(columns))
    for key, label in (("sim", "simulation (`sb.step()`)"), ("render", "rendering (`Renderer.draw` + HUD)"),
                       ("total", "total")):
        cells = [f"{statistics.median(s[key]):.2f} ({max(s[key]):.2f})" for s in runs]
        print(f"| {label} | " + " | ".join(cells) + " |")
    cells = [f"{statistics.median(s['moving']):,.0f}" for s in runs]
    print("| moving pixels (median) | " + " | ".join(cells) + " |")
    cells = [f"{statistics.median(s['tiles']):.0f}" for s in runs]
    print("| tiles uploaded (median) | " + " | ".join(cells) + " |")
    print("\nwall time " + ", ".join(f"{w:.1f} s" for w in walls)
          + "; targets: total ≤ 16.7 ms median up to 100k moving, ≤ 33 ms at 1M")

if __name__ == "__main__":
    main()
