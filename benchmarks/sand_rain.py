"""Step cost of the shipped ``sand-rain`` scene over a long run (issue 11: no cost cliffs).

    python -m benchmarks.sand_rain [--steps 20000] [--window 500] [--kernels vector] [--settle both]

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
    parser.add_argument("--kernels", default="vector", choices=("vector", "scalar", "compiled"))
    parser.add_argument("--settle", default="own", choices=("own", "per-pass", "both"),
                        help="the settle passes the path's own way, one kernel call and terrain write a pass, "
                             "or both side by side (two copies of the scene stepped in turn)")
    args = parser.parse_args()
    ways = ("per-pass", "own") if args.settle == "both" else (args.settle,)
    sandboxes = [load_scene("sand-rain", kernels=args.kernels) for _ in ways]
    for sb, way in zip(sandboxes, ways):
        sb.kernels.per_pass_settle = way == "per-pass"
    medians: list[list[float]] = [[] for _ in ways]
    print(f"kernels {sandboxes[0].kernels.name}; median (worst) ms per step, settle " + " | ".join(ways))
    print(f"{'steps':>13} " + " ".join(f"{way + ' median':>16} {'worst':>7}" for way in ways)
          + f" {'pixels':>8} {'ray pts/step':>13} {'unbury cells/step':>18}")
    for start in range(0, args.steps, args.window):
        times: list[list[float]] = [[] for _ in ways]
        raycast.WORK.reset()
        deposit.WORK.reset()
        n = min(args.window, args.steps - start)
        for _ in range(n):
            for sb, spent in zip(sandboxes, times):
                t0 = time.perf_counter()
                sb.step()
                spent.append(time.perf_counter() - t0)
        for column, spent in zip(medians, times):
            column.append(statistics.median(spent))
        sb = sandboxes[0]
        print(f"{start:>6}-{start + n:<6} "
              + " ".join(f"{column[-1] * 1e3:>16.2f} {max(spent) * 1e3:>7.1f}" for column, spent in zip(medians, times))
              + f" {len(sb.pixels):>8} {raycast.WORK.points / n / len(ways):>13.0f}"
              f" {deposit.WORK.cells / n / len(ways):>18.0f}", flush=True)
        for sb in sandboxes:
            census = sb.census()
            assert census.static + census.dynamic == census.created - census.destroyed - census.escaped
    if len(ways) > 1:
        assert len({sb.state_hash() for sb in sandboxes}) == 1, "the settle ways disagree"
        print("state hashes equal; per-pass / own median step cost by window: "
              + " ".join(f"{a / b:.1f}" for a, b in zip(*medians)))
    for way, column in zip(ways, medians):
        early = column[1] if len(column) > 1 else column[0]
        print(f"{way}: late / early median step cost: {column[-1] / early:.2f}")


if __name__ == "__main__":
    main()
