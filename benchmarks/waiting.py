"""Step cost of waiting pixels: a spout buried in its own pile, against the same scene without it.

    python -m benchmarks.waiting [--waiting 1000] [--steps 200] [--kernels compiled vector scalar]

A 512×256 world whose lower half is a sand pile (loose cells, as a deposit leaves
them) under a light sand rain.  The buried scene also has a spout deep inside the
pile, more than the unburial search's reach from any air, with clogging off
(``emitters_plugin(clog=False)``): during the warm-up it pours ``--waiting`` pixels,
then stops.  Each is a *waiting pixel*, at rest inside solid until terrain near it
changes.  Per kernel
path it prints the median and worst step time of both scenes side by side (the
waiting pixels parked vs. none at all), their ratio, and the cells the numpy
unburial search looked at per step (``engine.kernels.deposit.WORK``, deterministic).
Before waiting pixels were parked, each searched again every step: 1,137 of them
took a step from 0.22 ms to 35 ms on the compiled path and from 1.35 ms to 577 ms
on numpy.  Timings are printed, never asserted (the tests assert the parking
itself: tests/test_parking.py).
"""

from __future__ import annotations

import argparse
import statistics
import time

import esper
import numpy as np

from pixel_terrain.engine.kernels import deposit
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.engine.sandbox import Sandbox
from pixel_terrain.systems.emitters import Emitter, emitters_plugin

WIDTH, HEIGHT, GROUND = 512, 256, 128


def scene(kernels: str, waiting: int, warmup: int) -> tuple[Sandbox, int | None]:
    """The pile under the rain, and the entity of a spout buried in it that pours
    ``waiting`` pixels over ``warmup`` steps (none if ``waiting`` is 0)."""
    sb = Sandbox(WIDTH, HEIGHT, kernels=kernels, seed=1, plugins=(physics_plugin,))
    sb.use(emitters_plugin, clog=False)
    sb.paint_rect(0, GROUND, WIDTH, HEIGHT - GROUND, "sand")
    sb.terrain.set_loose(sb.terrain.material != 0)  # a pile: deposited, loose sand
    spout = None
    with sb.world():
        esper.create_entity(Emitter(x=0, y=0, width=WIDTH, height=8, rate=600, material="sand"))
        if waiting:
            # 60..100 px deep: the search (reach 32) finds no air from any point of it.
            spout = esper.create_entity(Emitter(x=64, y=GROUND + 60, width=WIDTH - 128, height=40,
                                                rate=waiting / (warmup * sb.dt), material="sand"))
    return sb, spout


def warm_up(sb: Sandbox, spout: int | None, steps: int) -> None:
    """``steps`` steps, then the buried spout stops (its pixels stay, waiting)."""
    sb.step(steps)
    if spout is not None:
        with sb.world():
            esper.component_for_entity(spout, Emitter).active = False


def buried(sb: Sandbox) -> int:
    """Moving pixels inside solid (the waiting ones)."""
    x = np.floor(sb.pixels.x).astype(np.int64)
    y = np.floor(sb.pixels.y).astype(np.int64)
    inside = (x >= 0) & (x < WIDTH) & (y >= 0) & (y < HEIGHT)
    return int(sb.terrain.are_solid(x[inside], y[inside]).sum())


def measure(sb: Sandbox, steps: int) -> tuple[float, float, float]:
    """Median and worst step time (ms) and unburial cells per step over ``steps`` steps."""
    times = []
    deposit.WORK.reset()
    for _ in range(steps):
        t0 = time.perf_counter()
        sb.step()
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e3, max(times) * 1e3, deposit.WORK.cells / steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--waiting", type=int, default=1000)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--warmup", type=int, default=60)
    parser.add_argument("--kernels", nargs="+", default=["compiled", "vector", "scalar"],
                        choices=("compiled", "vector", "scalar"))
    args = parser.parse_args()
    print(f"{'path':>9} {'waiting':>8} {'median ms':>10} {'worst ms':>9} {'none ms':>8} {'ratio':>6} "
          f"{'search cells/step':>18}")
    for kernels in args.kernels:
        steps = args.steps if kernels != "scalar" else max(10, args.steps // 10)
        warmup = args.warmup if kernels != "scalar" else max(5, args.warmup // 10)
        (loaded, spout), (empty, _) = scene(kernels, args.waiting, warmup), scene(kernels, 0, warmup)
        with loaded, empty:
            warm_up(loaded, spout, warmup)
            warm_up(empty, None, warmup)
            loaded.step(2)  # (the last poured pixels park)
            empty.step(2)
            count = buried(loaded)
            # Interleaved windows, so load on the machine falls on both alike.
            loaded_runs, empty_runs = [], []
            for _ in range(4):
                loaded_runs.append(measure(loaded, steps // 4))
                empty_runs.append(measure(empty, steps // 4))
            median = statistics.median(run[0] for run in loaded_runs)
            worst = max(run[1] for run in loaded_runs)
            none = statistics.median(run[0] for run in empty_runs)
            cells = statistics.mean(run[2] for run in loaded_runs)
            print(f"{kernels:>9} {count:>8} {median:>10.3f} {worst:>9.1f} {none:>8.3f} {median / none:>6.2f} "
                  f"{cells:>18.0f}", flush=True)
            for sb in (loaded, empty):
                census = sb.census()
                assert census.static + census.dynamic == census.created - census.destroyed - census.escaped


if __name__ == "__main__":
    main()
