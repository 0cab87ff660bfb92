"""Step cost of the shipped ``sand-rain`` scene over a long run (issue 11: no cost cliffs).

    python -m benchmarks.sand_rain [--steps 20000] [--window 500] [--kernels vector]

Runs the scene headless and prints, per window of ``--window`` steps, the median and
worst wall time of one step, the moving pixels, and two deterministic work counters:
the ray points walked (``engine.kernels.raycast.WORK``) and the cells the unbury search looked
at (``engine.kernels.deposit.WORK``), per step.  The last line compares the late median step
cost (last window) with the early one (the first window after the warm-up).  Its piles
reach the emitters after about 1,100 steps; before issue 11 each buried pixel then
scanned the whole world, and a step took about a second.  Timings are printed, never
asserted (tests/test_walls.py asserts the work counters on a small version).
"""

from __future__ import annotations

import argparse
import statistics
import time

from pixel_terrain.engine.kernels import deposit, raycast
from pixel_terrain.systems.scenes import load_scene


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--window", type=int, default=500)
    parser.add_argument("--kernels", default="vector", choices=("vector", "scalar"))
    args = parser.parse_args()
    sb = load_scene("sand-rain", kernels=args.kernels)
    medians = []
    print(f"{'steps':>13} {'median ms':>10} {'worst ms':>9} {'pixels':>8} {'ray pts/step':>13} "
          f"{'unbury cells/step':>18}")
    for start in range(0, args.steps, args.window):
        times = []
        raycast.WORK.reset()
        deposit.WORK.reset()
        for _ in range(min(args.window, args.steps - start)):
            t0 = time.perf_counter()
            sb.step()
            times.append(time.perf_counter() - t0)
        n = len(times)
        medians.append(statistics.median(times))
        print(f"{start:>6}-{start + n:<6} {medians[-1] * 1e3:>10.2f} {max(times) * 1e3:>9.1f} "
              f"{len(sb.pixels):>8} {raycast.WORK.points / n:>13.0f} {deposit.WORK.cells / n:>18.0f}",
              flush=True)
        census = sb.census()
        assert census.static + census.dynamic == census.created - census.destroyed - census.escaped
    early = medians[1] if len(medians) > 1 else medians[0]
    print(f"late / early median step cost: {medians[-1] / early:.2f}")


if __name__ == "__main__":
    main()
