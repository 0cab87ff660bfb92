"""Knob: ray traversal -- ``Sandbox(traversal="corner-safe" | "bresenham")`` and the
endpoint-only collision plugin (``systems.collision_endpoint``).

Scene **diagonal wall**: an N×N world cut by a 1-px 45° metal line (cells with
x + y = N − 1, which touch only at their corners); its cells have a per-cell
stickiness of 0, so every hit bounces and no deposit can spill past it.  Dirt pixels
at log-uniform speeds of 30–3,000 px/s, aimed within ±60° of the line's normal, each
starting a uniform fraction of its first step's travel before the line (as a pixel
arriving from afar would), sprayed in clumps of 10 with a 10 % jitter, are run for one
step of 1/60 s.  Error: the fraction that
ends on the far side (moving or deposited), over ``config.seeds`` fire sets.  The exact
answer is 0.

Cost: the shared suite (:mod:`.suite`) on every kernel path (the endpoint plugin runs
the suite too).
"""

from __future__ import annotations

import math
import time

import numpy as np

from pixel_terrain.engine import Sandbox
from pixel_terrain.systems.collision_endpoint import endpoint_plugin

from benchmarks.tradeoffs.common import NOT_AVAILABLE, Knob, Measure, Point, Progress, sandbox_accepts, shipped_default
from benchmarks.tradeoffs.config import Config
from benchmarks.tradeoffs.suite import SuiteCosts, option_key

KEY = "traversal"
TITLE = "ray traversal"
DT = 1 / 60
SPEEDS = (30.0, 3000.0)
CLUMP = 10            # pixels per spray (jittered by 10 % of the speed)
TRAVERSALS = ("corner-safe", "bresenham")


def traversal_options(name: str) -> dict | None:
    """Sandbox keywords for ``name``; ``"endpoint"`` is the plugin.  A build without the
    option walks the seed's 8-connected Bresenham line only."""
    if name == "endpoint":
        return {"plugins": [endpoint_plugin]}
    if sandbox_accepts(traversal=name):
        return {"traversal": name}
    if name == "bresenham" and not sandbox_accepts(traversal="bresenham"):
        return {}
    return None


def fire_set(count: int, size: int, seed: int = 9) -> tuple[np.ndarray, ...]:
    """``(x, y, vx, vy)``: pixels on the near side (x + y < size − 1) that reach the line
    within their first step."""
    rng = np.random.default_rng(seed)
    line = size - 1
    out: list[np.ndarray] = [np.empty(0)] * 4
    need = count
    while need > 0:
        n = 2 * need
        speed = np.exp(rng.uniform(math.log(SPEEDS[0]), math.log(SPEEDS[1]), n))
        angle = math.pi / 4 + rng.uniform(-math.pi / 3, math.pi / 3, n)
        dx, dy = np.cos(angle), np.sin(angle)
        # A point on the line's centre diagonal (x + y = line + 1 at cell centres).
        t = rng.uniform(0.2 * size, 0.8 * size, n)
        tx, ty = t, line + 1.0 - t
        back = rng.uniform(0.0, 1.0, n) * speed * DT
        x, y = tx - dx * back, ty - dy * back
        ok = (np.floor(x) + np.floor(y) < line) & (x >= 0) & (y >= 0) & (x < size) & (y < size)
        idx = np.flatnonzero(ok)[:need]
        for k, column in enumerate((x, y, speed * dx, speed * dy)):
            out[k] = np.concatenate([out[k], column[idx]])
        need -= len(idx)
    return tuple(out)


def leak_run(options: dict, pixels, size: int) -> dict:
    """One step of the diagonal wall with ``options``: far-side count, wall time, hash.

    Each ``(x, y, vx, vy)`` is a spray of ``CLUMP`` pixels with a little spread (seeded),
    so that setting the scene up costs little beside the step it times."""
    line = size - 1
    with Sandbox(size, size, seed=2, dt=DT, **options) as sb:
        for i in range(size):
            sb.paint_rect(i, line - i, 1, 1, "metal")
        xs = np.arange(size, dtype=np.int64)
        sb.terrain.override_cells(xs + (line - xs) * size, stickiness=0.0)
        for a, b, c, d in zip(*(v.tolist() for v in pixels)):
            sb.spray(a, b, c, d, CLUMP, "dirt", spread=0.1)
        sb.schedule  # noqa: B018  (built outside the timing)
        np.count_nonzero(sb.terrain.material)
        start = time.perf_counter()
        sb.step()
        seconds = time.perf_counter() - start
        census = sb.census()
        far = int(np.count_nonzero(np.floor(sb.pixels.x) + np.floor(sb.pixels.y) > line))
        grid = sb.terrain.material_grid()
        ys, xs2 = np.nonzero(grid)
        far += int(np.count_nonzero(xs2 + ys > line))
        return {"far": far, "fired": len(pixels[0]) * CLUMP, "escaped": census.escaped, "seconds": seconds,
                "imbalance": abs(census.imbalance), "hash": sb.state_hash()}


def _settings() -> list[tuple[str, dict]]:
    out = []
    for name in TRAVERSALS + ("endpoint",):
        options = traversal_options(name)
        if options is not None:
            out.append((name, options))
    return out


def settings(config: Config) -> list[dict]:
    return [o for _, o in _settings()]


def measure(config: Config, progress: Progress, costs: SuiteCosts) -> Knob:
    size = config.traversal_world
    knob = Knob(
        key=KEY, title=TITLE,
        scene=(f"diagonal wall: {size}×{size} world cut by a 1-px 45° metal line, "
               f"{config.traversal_pixels:,} dirt pixels at 30–3,000 px/s, one 1/60 s step; "
               f"{config.seeds} fire sets"),
        error_name="leaked through the line (fraction)",
        reference="0 (a wall is a wall)", log_error=False, extra_names=["leaked", "fired"],
        huge_scene=costs.scenes[-1])
    default = shipped_default("traversal") or "bresenham"
    for name in TRAVERSALS + ("endpoint",):
        if traversal_options(name) is None:
            knob.missing.append(f"traversal={name!r}: {NOT_AVAILABLE}")
    progress.describe("traversal")
    sets = [fire_set(max(1, config.traversal_pixels // CLUMP), size, seed=9 + s) for s in range(config.seeds)]
    for name, options in _settings():
        runs = [leak_run(options, pixels, size) for pixels in sets]
        setting = ("collision_endpoint plugin (end cell only)" if name == "endpoint"
                   else f"traversal={name!r}")
        knob.points.append(Point(
            label=name, setting=setting, error=Measure([r["far"] / r["fired"] for r in runs]),
            cost=costs.total(options), series="traversal",
            extra={"leaked": Measure([r["far"] for r in runs]), "fired": runs[0]["fired"]},
            path_costs=costs.by_path(options), scene_costs=costs.by_scene(options),
            imbalance=max([r["imbalance"] for r in runs] + [costs.imbalance[option_key(options)]]),
            default=(name == default),
            options={"collision": "endpoint"} if name == "endpoint" else {"traversal": name}))
    progress.step()
    return knob
