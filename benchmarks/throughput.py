"""Particle-steps per second of the three kernel paths, side by side, from one run.

    python -m benchmarks.throughput [--steps 300] [--small-steps 200] [--scalar-steps 10]
                                    [--small-scalar-steps 200] [--repeats 5] [--threads N]
                                    [--only rain,blast,rain-small,blast-small]

Scenarios, all at destruction resolution 1 with the lower half of the world dirt:

* rain        -- 4096×1024, 50,000 sand pixels at random in the top quarter,
                 velocities within ±300 px/s (``--steps`` steps);
* blast       -- 4096×1024, 80 explosions of radius 40 spread along the surface
                 (``--steps`` steps);
* rain-small  -- 1024×512, 10,000 sand pixels sprayed in 100 clumps of 100 (random
                 points in the top quarter, velocities within ±300 px/s, spread 0.3;
                 ``--small-steps`` steps): the scene where fixed per-step costs show;
* blast-small -- 2048×512, 40 explosions of radius 40 spread along the surface
                 (``--small-steps`` steps).

rain-small and both blasts are the scenes of the issue that set the targets (its
"rain" is rain-small); rain is a bigger rain for the steady per-pixel cost.

A particle-step is one moving pixel advanced by one step (the pixel count at the start
of each step, summed).  ``vector``, ``per phase`` and ``fused`` run the whole scenario; the scalar
reference (``kernels="scalar"``: the twins as plain Python, the seed's algorithm one
pixel at a time) runs the first ``--scalar-steps`` steps of rain and blast and the first
``--small-scalar-steps`` of rain-small (by default all of it), and the ratios to it
compare every path on that same slice (where all three must end with the same state
hash).
``seed loop`` is :mod:`benchmarks.seed_loop`: the seed's own loop (semi-implicit Euler,
Bresenham ray, stick or bounce, nothing else) compiled with numba, run over the same
scene for the same steps in the same run, so ``fused ÷ seed loop`` (and ``per phase ÷ seed loop``) compares the
project's compiled path with what the compiler makes of the bare loop (its own
particle-step count, since its rules differ; see that module).
``fused`` is the compiled path as a Sandbox runs it by default: the core motion
systems fused (``engine.fusion``: integrate, ray walk and deposit reach in one compiled
call, then respond); ``per phase`` is the same compiled kernels one system per phase,
Python between them (``sb.kernels.fuses = False``).  Both end every run with the same
state hash (checked).  The parallel integrator runs on ``--threads`` threads (default:
numba's default, every core; the state hash is the same for any count).
Times are medians of ``--repeats`` runs (the scalar slice runs once); the compiled
kernels are loaded (or compiled) once before anything is timed.  The output is
markdown, ready to paste.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np

from pixel_terrain.engine import Sandbox
from benchmarks.seed_loop import measure_seed_loop, run_seed_loop
from pixel_terrain.engine.kernels.compiled import available

WIDTH, HEIGHT = 4096, 1024
SMALL = (1024, 512)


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


def rain_small(kernels: str) -> Sandbox:
    width, height = SMALL
    sb = Sandbox(width, height, seed=7, destruction_resolution=1, kernels=kernels)
    sb.paint_rect(0, height // 2, width, height // 2, "dirt")
    rng = np.random.default_rng(7)
    for _ in range(100):
        sb.spray(float(rng.uniform(0, width)), float(rng.uniform(0, height / 4)),
                 float(rng.uniform(-300, 300)), float(rng.uniform(-300, 300)), 100, "sand", spread=0.3)
    return sb


def blast_small(kernels: str) -> Sandbox:
    width, height = 2048, 512
    sb = Sandbox(width, height, seed=7, destruction_resolution=1, kernels=kernels)
    sb.paint_rect(0, height // 2, width, height // 2, "dirt")
    for x in np.linspace(40, width - 40, 40):
        sb.explode(float(x), height / 2, 40.0)
    return sb


SCENARIOS: dict[str, tuple[str, Callable[[str], Sandbox]]] = {
    "rain": (f"{WIDTH}×{HEIGHT}, 50k pixels", rain),
    "blast": (f"{WIDTH}×{HEIGHT}, 80 × r40", blast),
    "rain-small": (f"{SMALL[0]}×{SMALL[1]}, 10k pixels in clumps of 100", rain_small),
    "blast-small": ("2048×512, 40 × r40", blast_small),
}
SMALL_SCENES = ("rain-small", "blast-small")  # run --small-steps steps


#: The paths a column is measured on: (kernel path, whether the core motion systems fuse).
PATHS = {"vector": ("vector", False), "per phase": ("compiled", False), "fused": ("compiled", True),
         "scalar": ("scalar", False)}


def run(make: Callable[[str], Sandbox], path: str, steps: int) -> tuple[float, int, str]:
    """Seconds, particle-steps and the final state hash of one run on ``path`` (a :data:`PATHS` key)."""
    kernels, fuse = PATHS[path]
    with make(kernels) as sb:
        sb.kernels.fuses = fuse
        particle_steps = 0
        start = time.perf_counter()
        for _ in range(steps):
            particle_steps += len(sb.pixels)
            sb.step()
        elapsed = time.perf_counter() - start
        assert sb.census().balanced, sb.census()
        return elapsed, particle_steps, sb.state_hash()


def measure(make: Callable[[str], Sandbox], path: str, steps: int, repeats: int) -> tuple[float, int, str]:
    times, results = [], set()
    for _ in range(repeats):
        elapsed, particle_steps, digest = run(make, path, steps)
        times.append(elapsed)
        results.add((particle_steps, digest))
    assert len(results) == 1, "runs of one scenario must be identical"
    (particle_steps, digest), = results
    return statistics.median(times), particle_steps, digest


def _rate(count: int, seconds: float) -> str:
    return f"{count / seconds / 1e6:.2f} M"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=300, help="steps of rain and blast")
    parser.add_argument("--small-steps", type=int, default=200, help="steps of rain-small and blast-small")
    parser.add_argument("--scalar-steps", type=int, default=10, help="steps of the slice all paths run")
    parser.add_argument("--small-scalar-steps", type=int, default=200,
                        help="steps of rain-small's slice all paths run")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--threads", type=int, default=0,
                        help="threads of the compiled parallel phases (0: numba's default)")
    parser.add_argument("--only", default=",".join(SCENARIOS), help="comma-separated scenarios")
    args = parser.parse_args(argv)
    names = [name for name in args.only.split(",") if name]
    unknown = sorted(set(names) - set(SCENARIOS))
    if unknown:
        parser.error(f"unknown scenarios {unknown}; choose from {list(SCENARIOS)}")
    paths = ["vector"] + (["per phase", "fused"] if available() else [])
    if available():
        import numba

        if args.threads > 0:
            numba.set_num_threads(args.threads)
        print(f"compiled paths: fused and per phase, parallel integrator on {numba.get_num_threads()} thread(s)")
        start = time.perf_counter()
        # Load (or compile) every kernel the scenarios call before timing: numba loads
        # each one from its cache when first called.
        for path in ("per phase", "fused"):
            run(rain_small, path, 80)
            run(blast_small, path, 5)
        with rain_small("vector") as sb:
            run_seed_loop(sb, 1)
        print(f"compiled kernels ready in {time.perf_counter() - start:.2f} s (untimed below)\n")
    else:
        print("numba is not installed: the compiled paths are left out\n")
    compiled_cols = available()
    full_rows, slice_rows = [], []
    for name in names:
        label, make = SCENARIOS[name]
        steps = args.small_steps if name in SMALL_SCENES else args.steps
        full = {k: measure(make, k, steps, args.repeats) for k in paths}
        assert len({digest for _, _, digest in full.values()}) == 1, f"{name}: the paths disagree"
        seed = measure_seed_loop(make, steps, args.repeats) if compiled_cols else None
        slice_steps = args.small_scalar_steps if name == "rain-small" else args.scalar_steps
        part = {k: measure(make, k, slice_steps, args.repeats) for k in paths}
        part["scalar"] = measure(make, "scalar", slice_steps, 1)
        assert len({digest for _, _, digest in part.values()}) == 1, f"{name}: the paths disagree"
        count = full["vector"][1]
        row = f"| {name} | {label} | {steps} | {count:,} | {_rate(count, full['vector'][0])} |"
        if compiled_cols and seed is not None:
            fused, per_phase = count / full["fused"][0], count / full["per phase"][0]
            seed_rate = seed[1] / seed[0]
            row += (f" {_rate(count, full['per phase'][0])} | {_rate(count, full['fused'][0])} |"
                    f" {fused / per_phase:.2f} | {full['vector'][0] / full['fused'][0]:.1f}× |"
                    f" {_rate(seed[1], seed[0])} | {per_phase / seed_rate:.2f} | {fused / seed_rate:.2f} |")
        full_rows.append(row)
        n = part["scalar"][1]
        seconds = {k: part[k][0] for k in part}
        row = (f"| {name} | {slice_steps} | {n:,} | {_rate(n, seconds['scalar'])} | "
               f"{_rate(n, seconds['vector'])} |")
        if compiled_cols:
            row += f" {_rate(n, seconds['per phase'])} | {_rate(n, seconds['fused'])} |"
        row += f" {seconds['scalar'] / seconds['vector']:.1f}× |"
        if compiled_cols:
            row += f" {seconds['scalar'] / seconds['fused']:.1f}× |"
        slice_rows.append(row)
    print(f"Whole runs, particle-steps per second, medians of {args.repeats}:\n")
    print("| scenario | world | steps | particle-steps | vector |"
          + (" compiled per phase | compiled fused | fused ÷ per phase | fused ÷ vector | seed loop (numba) |"
             " per phase ÷ seed loop | fused ÷ seed loop |" if compiled_cols else ""))
    print("|---|---|---:|---:|---:|" + ("---:|" * 7 if compiled_cols else ""))
    print("\n".join(full_rows))
    print("\nThe same first steps on every path (same state hash at the end); "
          "scalar = the plain-Python reference:\n")
    print("| scenario | steps | particle-steps | scalar | vector |"
          + (" compiled per phase | compiled fused |" if compiled_cols else "")
          + " vector ÷ scalar |" + (" fused ÷ scalar |" if compiled_cols else ""))
    print("|---|---:|---:|---:|---:|" + ("---:|---:|" if compiled_cols else "") + "---:|"
          + ("---:|" if compiled_cols else ""))
    print("\n".join(slice_rows))

if __name__ == "__main__":
    main()
