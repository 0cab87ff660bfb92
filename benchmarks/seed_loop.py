"""The seed's own particle loop, compiled with numba: the yardstick the project's paths are held to.

    python -m benchmarks.seed_loop [--steps 200] [--repeats 5]

Nothing but what the seed's tutorial loop does, one pixel at a time in one compiled
function: semi-implicit Euler (``v += g·dt; p += v·dt``), the 8-connected Bresenham
ray from the previous cell to the new one, and on a hit *stick or bounce*: slower
than the material's stickiness, the pixel becomes terrain in the last air cell;
otherwise it goes back to the centre of that cell with its velocity reflected about
the square-window normal at the hit cell and scaled by the material's bounciness.
A pixel that leaves the world through a side or the bottom is dropped.  No ledger,
no undo, no settling, no clipping of long rays, no broad phase, no per-cell
overrides, no events: the loop a hand-written game would run.

:func:`run_seed_loop` takes a project :class:`~pixel_terrain.engine.Sandbox` *before*
its first step (the same scene the project's paths run: its terrain, its moving
pixels and its materials' stickiness and bounciness) and runs the loop on copies of
its arrays, so :mod:`benchmarks.throughput` can print it beside the project's paths
in one run.  Particle-steps count as there: the moving pixels at the start of each
step, summed.  The two do not end in the same state (the project's rules differ:
exact integration, corner-safe walk, contact-point bounce, settling); the seed loop
measures what the compiler makes of the simplest loop over the same work.
"""

from __future__ import annotations

import argparse
import statistics
import time
import types
from collections.abc import Callable
from typing import Any

import numpy as np

from pixel_terrain.engine import Sandbox


def _normal(material: np.ndarray, width: int, height: int, x: int, y: int, radius: int) -> tuple[float, float]:
    """The seed's normal: the reversed, normalised sum of the solid offsets in the square window."""
    sx = 0.0
    sy = 0.0
    for oy in range(-radius, radius + 1):
        cy = y + oy
        if cy < 0 or cy >= height:
            continue
        for ox in range(-radius, radius + 1):
            cx = x + ox
            if 0 <= cx < width and material[cx + cy * width] != 0:
                sx += ox
                sy += oy
    length = (sx * sx + sy * sy) ** 0.5
    if length == 0.0:
        return 0.0, -1.0
    return -sx / length, -sy / length


def _seed_steps(x: np.ndarray, y: np.ndarray, vx: np.ndarray, vy: np.ndarray, kind: np.ndarray, count: int,
                material: np.ndarray, width: int, height: int, stickiness: np.ndarray,
                bounciness: np.ndarray, gravity: float, dt: float, radius: int, steps: int) -> int:
    """``steps`` steps of the seed loop over the first ``count`` pixels; returns particle-steps."""
    particle_steps = 0
    for _ in range(steps):
        particle_steps += count
        i = 0
        while i < count:
            start_x = int(np.floor(x[i]))
            start_y = int(np.floor(y[i]))
            vy[i] += gravity * dt
            x[i] += vx[i] * dt
            y[i] += vy[i] * dt
            last_x = int(np.floor(x[i]))
            last_y = int(np.floor(y[i]))
            remove = last_x < 0 or last_x >= width or last_y >= height
            # Bresenham from the start cell to the last cell (the seed's rayCast).
            deltax = abs(last_x - start_x)
            deltay = abs(last_y - start_y)
            xinc1 = xinc2 = 1 if last_x >= start_x else -1
            yinc1 = yinc2 = 1 if last_y >= start_y else -1
            if deltax >= deltay:
                xinc1 = 0
                yinc2 = 0
                den = deltax
                numadd = deltay
            else:
                xinc2 = 0
                yinc1 = 0
                den = deltay
                numadd = deltax
            num = den // 2
            cx = start_x
            cy = start_y
            px = start_x
            py = start_y
            hit = False
            for _k in range(den + 1):
                if 0 <= cx < width and 0 <= cy < height and material[cx + cy * width] != 0:
                    hit = True
                    break
                px = cx
                py = cy
                num += numadd
                if num >= den:
                    num -= den
                    cx += xinc1
                    cy += yinc1
                cx += xinc2
                cy += yinc2
            if hit:
                remove = False
                speed = (vx[i] * vx[i] + vy[i] * vy[i]) ** 0.5
                m = kind[i]
                if speed < stickiness[m]:
                    if 0 <= px < width and 0 <= py < height and material[px + py * width] == 0:
                        material[px + py * width] = m
                    remove = True
                else:
                    nx, ny = _normal(material, width, height, cx, cy, radius)
                    dot = vx[i] * nx + vy[i] * ny
                    vx[i] = (vx[i] - 2.0 * dot * nx) * bounciness[m]
                    vy[i] = (vy[i] - 2.0 * dot * ny) * bounciness[m]
                    x[i] = px + 0.5
                    y[i] = py + 0.5
            if remove:
                count -= 1
                x[i] = x[count]
                y[i] = y[count]
                vx[i] = vx[count]
                vy[i] = vy[count]
                kind[i] = kind[count]
            else:
                i += 1
    return particle_steps


_compiled: Callable[..., int] | None = None


def seed_steps() -> Callable[..., int]:
    """The compiled loop (numba is needed; built, or loaded from numba's cache, on first call)."""
    global _compiled
    if _compiled is None:
        import numba

        normal = numba.njit(cache=True)(_normal)
        table: dict[str, Any] = dict(_seed_steps.__globals__)
        table["_normal"] = normal
        loop = types.FunctionType(_seed_steps.__code__, table, "_seed_steps")
        loop.__module__ = __name__
        loop.__qualname__ = "_seed_steps"
        _compiled = numba.njit(cache=True)(loop)
    return _compiled


def run_seed_loop(sb: Sandbox, steps: int) -> tuple[float, int]:
    """Seconds and particle-steps of ``steps`` seed-loop steps over ``sb``'s scene (copied)."""
    pixels = sb.pixels
    count = len(pixels)
    x = pixels.column("x").copy()
    y = pixels.column("y").copy()
    vx = pixels.column("vx").copy()
    vy = pixels.column("vy").copy()
    kind = pixels.column("material").astype(np.int64)
    material = sb.terrain.material.copy()
    loop = seed_steps()
    start = time.perf_counter()
    particle_steps = loop(x, y, vx, vy, kind, count, material, sb.terrain.width, sb.terrain.height,
                          sb.materials.stickiness_column, sb.materials.bounciness_column,
                          float(sb.gravity), float(sb.dt), int(sb.normal_radius), steps)
    return time.perf_counter() - start, int(particle_steps)


def measure_seed_loop(make: Callable[[str], Sandbox], steps: int, repeats: int) -> tuple[float, int]:
    """Median seconds of ``repeats`` runs and the particle-steps of one (every run is identical)."""
    times, counts = [], set()
    for _ in range(repeats):
        with make("vector") as sb:
            elapsed, particle_steps = run_seed_loop(sb, steps)
        times.append(elapsed)
        counts.add(particle_steps)
    assert len(counts) == 1, "runs of the seed loop must be identical"
    return statistics.median(times), counts.pop()


def main(argv: list[str] | None = None) -> None:
    from benchmarks.throughput import SCENARIOS, SMALL_SCENES

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--small-steps", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    with SCENARIOS["rain-small"][1]("vector") as sb:
        run_seed_loop(sb, 1)  # compile (or load) before timing
    for name, (label, make) in SCENARIOS.items():
        steps = args.small_steps if name in SMALL_SCENES else args.steps
        seconds, count = measure_seed_loop(make, steps, args.repeats)
        print(f"{name} ({label}, {steps} steps): {count:,} particle-steps, {count / seconds / 1e6:.2f} M/s")


if __name__ == "__main__":
    main()
