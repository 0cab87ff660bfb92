"""Cost of moving players: ``move_players`` per step on flat ground, up a rough slope, and on
the demo's seed-0 walk over the first hill.

    python -m benchmarks.players [--steps 200] [--players 1]

Each case holds right for ``--steps`` steps (dt = 1/60, run speed 500 px/s: about 8 px
a step, one collision sub-step per pixel) and times the ``move_players`` system alone,
called inside the sandbox's world exactly as the schedule calls it.  ``flat``: rock at
one height.  ``rough 45``: a 45 degree rock ramp whose surface rises in 3 px steps (every
column crossing is a climb and its slope look-ahead).  ``seed-0 hill``: the demo's world
and spawn.  Medians and worst steps, in ms, as a markdown table.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from collections.abc import Callable


from pixel_terrain.components import Intent
from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.systems.game import FixedController, game_plugin, move_players, spawn_player


def ramp(angle: float, step: int) -> Sandbox:
    sb = Sandbox(2400, 1400, plugins=[physics_plugin, game_plugin])
    slope = math.tan(math.radians(angle))
    for x in range(sb.terrain.width):
        rise = math.floor(max(0, x - 100) * slope / step) * step
        top = max(1350 - rise, 40)
        sb.paint_rect(x, top, 1, sb.terrain.height - top, "rock")
    return sb


def seed_zero() -> Sandbox:
    from pixel_terrain.demo.__main__ import build_world, demo_plugins, parse_args
    return build_world(parse_args([]), demo_plugins())


def run(build: Callable[[], Sandbox], start: Callable[[Sandbox], tuple[float, float]], steps: int,
        players: int) -> list[float]:
    sb = build()
    try:
        x, y = start(sb)
        for i in range(players):
            spawn_player(sb, x - 20 * i, y, FixedController(Intent(move=1)))
        sb.step(5)  # land
        times = []
        for _ in range(steps):
            with sb.world():
                begin = time.perf_counter()
                move_players(sb)
                times.append((time.perf_counter() - begin) * 1000)
            sb.step()
        return times
    finally:
        sb.close()


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--players", type=int, default=1)
    args = parser.parse_args(argv)

    def demo_spawn(sb: Sandbox) -> tuple[float, float]:
        from pixel_terrain.demo.__main__ import spawn_spot
        return spawn_spot(sb)

    cases = {
        "flat": (lambda: ramp(0, 1), lambda sb: (60.0, 1342.0)),
        "rough 45 (3 px steps)": (lambda: ramp(45, 3), lambda sb: (60.0, 1342.0)),
        "seed-0 hill": (seed_zero, demo_spawn),
    }
    print(f"| case | move_players median ms | worst ms |  ({args.players} player(s), {args.steps} steps)")
    print("|---|---|---|")
    for name, (build, start) in cases.items():
        times = run(build, start, args.steps, args.players)
        print(f"| {name} | {statistics.median(times):.3f} | {max(times):.3f} |")


if __name__ == "__main__":
    main()
