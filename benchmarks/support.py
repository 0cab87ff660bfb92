"""Cost of structural support: one blast on the demo's world, with and without the rule.

    python -m benchmarks.support [--blasts 60] [--kernels compiled vector]

The demo's procedural 3072×1024 world (seed 0).  The same ``--blasts`` blasts (radius
20, 40 or 60, at or up to 120 px under the surface at random columns, the same for
every run) are carved one at a time.  Per kernel path it prints the median and worst
time of the support rule alone after each blast (``engine.kernels.support.drop_unsupported``:
the window of the blast's box grown by ``SUPPORT_REACH`` = 256 cells, swept once),
beside the median time of the blast's carve, and how many blasts dropped something
and how many cells fell.  A blast that carved nothing costs the rule nothing, and
without blasts it never runs.  The first call of each path (numba's compile, or load
from its cache) is left out.  Timings are printed, never asserted (the tests assert
the rule: tests/test_support.py).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import pixel_terrain.engine.physics as physics
from pixel_terrain.engine.kernels import support
from pixel_terrain.engine.sandbox import Sandbox


def blasts(count: int, sb: Sandbox) -> list[tuple[float, float, float]]:
    """``count`` blasts at random columns, from the surface to 120 px under it."""
    rng = np.random.default_rng(0)
    grid = sb.terrain.material_grid()
    found = []
    for _ in range(count):
        x = float(rng.uniform(50, sb.terrain.width - 50))
        column = np.flatnonzero(grid[:, int(x)] != 0)
        y = float(column[0] + rng.uniform(0, 120)) if len(column) else sb.terrain.height / 2
        found.append((x, y, float(rng.choice([20.0, 40.0, 60.0]))))
    return found


def measure(kernels: str, count: int) -> dict[str, float]:
    """Median and worst ms of the rule per blast, the carve's median, and what fell."""
    timings: list[float] = []
    fell: list[int] = []
    rule = support.drop_unsupported

    def timed(sb: Sandbox, x: float, y: float, radius: float) -> int:
        start = time.perf_counter()
        cells = rule(sb, x, y, radius)
        timings.append(time.perf_counter() - start)
        fell.append(cells)
        return cells

    carve_times: list[float] = []
    physics.drop_unsupported = timed
    try:
        with Sandbox.generated(3072, 1024, seed=0, kernels=kernels) as sb:
            plan = blasts(count + 1, sb)
            for x, y, radius in plan:
                start = time.perf_counter()
                sb.explode(x, y, radius)
                carve_times.append(time.perf_counter() - start - timings[-1])
    finally:
        physics.drop_unsupported = rule
    rule_ms = [t * 1e3 for t in timings[1:]]
    return {"median": statistics.median(rule_ms), "worst": max(rule_ms),
            "carve": statistics.median(t * 1e3 for t in carve_times[1:]),
            "dropped": sum(1 for n in fell[1:] if n), "cells": sum(fell[1:])}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--blasts", type=int, default=60)
    parser.add_argument("--kernels", nargs="+", default=["compiled", "vector"])
    args = parser.parse_args(argv)
    print(f"{'kernels':>9} {'rule median':>12} {'rule worst':>11} {'blast rest':>11} {'dropped':>8} {'cells':>7}")
    for kernels in args.kernels:
        found = measure(kernels, args.blasts)
        print(f"{kernels:>9} {found['median']:>9.2f} ms {found['worst']:>8.2f} ms {found['carve']:>8.2f} ms "
              f"{found['dropped']:>8} {found['cells']:>7}")


if __name__ == "__main__":
    main()
