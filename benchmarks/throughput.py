"""Particle-steps per second of the vectorised path against the scalar reference.

    python -m benchmarks.throughput [--steps 300] [--scalar-steps 20] [--repeats 3]

Two scenarios at destruction resolution 1 on a 4096×1024 world whose lower half is dirt:

* rain  -- 50,000 sand pixels at random in the top quarter, velocities within ±300 px/s;
* blast -- 80 explosions of radius 40 spread along the surface.

A particle-step is one moving pixel advanced by one step (the pixel count at the
start of each step, summed).  The scalar reference (``kernels="scalar"``, the seed's
algorithms one pixel at a time) runs the first ``--scalar-steps`` steps of the same
scenario; the ratio compares both paths on that same slice, and the vectorised
figure for the whole run is printed beside it.  Medians of ``--repeats`` runs.
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Callable

import numpy as np

from pixel_terrain.engine import Sandbox

WIDTH, HEIGHT = 4096, 1024


def rain(kernels: str) -> Sandbox:
    sb = Sandbox(WIDTH, HEIGHT, seed=7, destruction_resolution=1, kernels=kernels)
    sb.paint_rect(0, HEIGHT // 2, WIDTH, HEIGHT // 2, "dirt")
    rng = np.random.default_rng(7)
    count = 50_000
    x = rng.uniform(0, WIDTH, count)
    y = rng.uniform(0, HEIGHT / 4, count)
    vx = rng.uniform(-300, 300, count)
    vy = rng.uniform(-300, 300, count)
    sand = sb.materials.resolve("sand")
    sb.pixels.add(x, y, vx, vy, sand, sb.materials.pick_colours(sand, count, rng), 1)
    sb.ledger.created += count
    return sb


def blast(kernels: str) -> Sandbox:
    sb = Sandbox(WIDTH, HEIGHT, seed=7, destruction_resolution=1, kernels=kernels)
    sb.paint_rect(0, HEIGHT // 2, WIDTH, HEIGHT // 2, "dirt")
    for x in np.linspace(40, WIDTH - 40, 80):
        sb.explode(float(x), HEIGHT / 2, 40.0)
    return sb


def run(make: Callable[[str], Sandbox], kernels: str, steps: int) -> tuple[float, int, Sandbox]:
    sb = make(kernels)
    particle_steps = 0
    start = time.perf_counter()
    for _ in range(steps):
        particle_steps += len(sb.pixels)
        sb.step()
    elapsed = time.perf_counter() - start
    assert sb.census().balanced, sb.census()
    return elapsed, particle_steps, sb


def measure(make: Callable[[str], Sandbox], kernels: str, steps: int, repeats: int) -> tuple[float, int]:
    times, counts = [], []
    for _ in range(repeats):
        elapsed, particle_steps, sb = run(make, kernels, steps)
        sb.close()
        times.append(elapsed)
        counts.append(particle_steps)
    assert len(set(counts)) == 1, "runs of one scenario must be identical"
    return statistics.median(times), counts[0]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--scalar-steps", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    print(f"world {WIDTH}x{HEIGHT}, destruction resolution 1, medians of {args.repeats} runs\n")
    header = ("| scenario | path | steps | particle-steps | seconds | particle-steps/s | "
              "vector ÷ scalar |")
    print(header)
    print("|" + "---|" * 7)
    for name, make in (("rain", rain), ("blast", blast)):
        full_t, full_n = measure(make, "vector", args.steps, args.repeats)
        slice_t, slice_n = measure(make, "vector", args.scalar_steps, args.repeats)
        ref_t, ref_n = measure(make, "scalar", args.scalar_steps, 1)
        assert ref_n == slice_n
        vector_rate = slice_n / slice_t
        scalar_rate = ref_n / ref_t
        print(f"| {name} | vector | {args.steps} | {full_n:,} | {full_t:.3f} | {full_n / full_t:,.0f} | |")
        print(f"| {name} | vector | {args.scalar_steps} | {slice_n:,} | {slice_t:.3f} | "
              f"{vector_rate:,.0f} | {vector_rate / scalar_rate:.1f}× |")
        print(f"| {name} | scalar | {args.scalar_steps} | {ref_n:,} | {ref_t:.3f} | {scalar_rate:,.0f} | |")


if __name__ == "__main__":
    main()
