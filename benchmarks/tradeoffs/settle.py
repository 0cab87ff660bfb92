"""Knobs: ``Sandbox(settle=True | False)`` and, settling, ``settle_rate`` (settle passes
per simulated second: the speed in px/s at which loose matter falls and topples).

Scene **sand pour**: sand poured from one point 150 px above a dirt floor (a few
pixels each step, 60 px/s down with a little spread), then steps until the terrain has
not changed for half a second (the heap is at rest; at the default settle rate a 60-px pile
topples in well under a second).  Error: |slope of the heap − the material's angle of repose|
(°); the slope the grid can hold for it (the material's ``repose_steps``, drop
cells per reach cells) is shown beside it.  The heap's slope is measured where the profile is steepest on average: half
its peak height over half its width at half height (a 45° triangle gives 45°, a
1-px tower nearly 90°).

Cost: ms of wall time per simulated second of the sand pour.
"""

from __future__ import annotations

import math
import time

import numpy as np

from pixel_terrain.engine import Sandbox

from benchmarks.tradeoffs.common import (NOT_AVAILABLE, Cost, Knob, Point, Progress, interleaved,
                                         sandbox_accepts, shipped_default)
from benchmarks.tradeoffs.config import Config

KEY = "settle"
TITLE = "settle"
WORLD = (400, 260)
FLOOR = 240
FALLBACK_REPOSE = 45.0
RATES = (750.0, 3000.0, 6000.0)  # settle passes per second besides the shipped default


def settle_options(on: bool) -> dict | None:
    if sandbox_accepts(settle=on):
        return {"settle": on}
    if not on and not sandbox_accepts(settle=False):
        return {}        # a build without the option never settles
    return None


def repose_angle(sb: Sandbox, material: str = "sand") -> tuple[float | None, float | None]:
    """``(repose, grid angle)`` in degrees: the material's angle of repose and the slope
    the grid can hold for it (``repose_steps``: drop cells per reach cells), or None."""
    row = sb.materials[material]
    value = getattr(row, "repose", None)
    steps = getattr(row, "repose_steps", None)
    grid = math.degrees(math.atan2(*steps)) if steps and steps[0] else None
    return (float(value) if value is not None else None), grid


def heap_angle(solid: np.ndarray, floor: int) -> tuple[float, float]:
    """``(angle in degrees, peak height in px)`` of the heap on the floor."""
    above = solid[:floor]
    height = np.where(above.any(axis=0), floor - above.argmax(axis=0), 0).astype(np.float64)
    peak = float(height.max())
    if peak == 0:
        return 0.0, 0.0
    half_width = np.count_nonzero(height >= peak / 2) / 2
    return math.degrees(math.atan2(peak / 2, max(half_width, 0.5))), peak


def pour_run(options: dict, config: Config) -> dict:
    """Pour, then step until the terrain has not changed for half a second (at most
    ``4 ×`` the pour time): the heap is at rest."""
    with Sandbox(WORLD[0], WORLD[1], seed=4, **options) as sb:
        sb.paint_rect(0, FLOOR, WORLD[0], WORLD[1] - FLOOR, "dirt")
        pour_steps = max(1, round(config.pour_seconds / sb.dt))
        per_step = -(-config.pour_pixels // pour_steps)
        left = config.pour_pixels
        quiet = round(0.5 / sb.dt)
        start = time.perf_counter()
        for _ in range(pour_steps):
            if left > 0:
                n = min(per_step, left)
                sb.spray(WORLD[0] / 2, FLOOR - 150.0, 0.0, 60.0, n, "sand", spread=0.05)
                left -= n
            sb.step()
        steps = pour_steps
        while steps < 5 * pour_steps:
            revision = sb.terrain.revision
            sb.step(quiet)
            steps += quiet
            if sb.terrain.revision == revision and len(sb.pixels) == 0:
                break
        seconds = time.perf_counter() - start
        angle, peak = heap_angle(sb.terrain.material_grid() != 0, FLOOR)
        repose, grid = repose_angle(sb)
        return {"seconds": seconds, "simulated": steps * sb.dt, "angle": angle, "peak": peak,
                "repose": repose, "grid": grid, "imbalance": abs(sb.census().imbalance),
                "moving": len(sb.pixels), "hash": sb.state_hash(), "rested": steps * sb.dt}


def column_rest(options: dict, dt: float = 1 / 60) -> float:
    """Simulated seconds until a freed column of loose sand (40 × 265 px on rock, its
    walls just erased) is at rest: the flow speed ``settle_rate`` sets (a grain falls
    its height in 0.74 s).  Untimed; NaN if the build cannot write loose cells."""
    width, height, floor = 700, 320, 310
    with Sandbox(width, height, seed=1, dt=dt, **options) as sb:
        sb.paint_rect(0, floor, width, height - floor, "rock")
        ys, xs = np.mgrid[floor - 265:floor, width // 2 - 20:width // 2 + 20]
        sand = sb.materials["sand"]
        try:
            sb.terrain.write((xs + ys * width).reshape(-1).astype(np.int64), sand.id, sand.palette[0], loose=True)
        except TypeError:
            return math.nan
        last = steps = 0
        while steps * dt < 30.0 and (steps - last) * dt <= 0.5:
            revision = sb.terrain.revision
            sb.step()
            steps += 1
            if sb.terrain.revision != revision or len(sb.pixels):
                last = steps
        return last * dt


def measure(config: Config, progress: Progress) -> Knob:
    knob = Knob(
        key=KEY, title=TITLE,
        scene=(f"sand pour: {config.pour_pixels:,} sand pixels poured onto a floor over "
               f"{config.pour_seconds:g} s, then until at rest"),
        error_name="|heap slope − repose angle| (°)",
        cost_unit="ms per simulated second of the sand pour",
        reference="the material's angle of repose", log_error=False,
        extra_names=["heap slope (°)", "repose (°)", "grid angle (°)", "peak (px)", "at rest after (s)",
                     "freed column at rest (s)"])
    default = shipped_default("settle")
    default_rate = shipped_default("settle_rate")
    settings = []
    for on in (True, False):
        options = settle_options(on)
        if options is None:
            knob.missing.append(f"settle={on}: {NOT_AVAILABLE}")
            continue
        settings.append((on, options))
        if on and default_rate is not None:
            for rate in RATES:
                if rate != default_rate:
                    settings.append((on, {**options, "settle_rate": rate}))
    progress.describe("settle")
    samples = interleaved([lambda o=o: pour_run(o, config) for _, o in settings], config.repeats,
                          progress, "settle")
    for (on, options), runs in zip(settings, samples):
        if len({r["hash"] for r in runs}) != 1:
            raise AssertionError("sand pour runs must be identical")
        first = runs[0]
        repose = first["repose"]
        if repose is None:
            repose = FALLBACK_REPOSE
            note = "no repose angle in this build's material table: 45° (a square grid's diagonal) used"
            if note not in knob.notes:
                knob.notes.append(note)
        rate = options.get("settle_rate")
        label = ("settle off" if not on else "settle on" if rate is None else f"settle at {rate:g} passes/s")
        setting = f"settle={on}" + ("" if rate is None else f", settle_rate={rate:g}")
        knob.points.append(Point(
            label=label, setting=setting,
            error=abs(first["angle"] - repose), cost=Cost([1e3 * r["seconds"] / r["simulated"] for r in runs]),
            series="settle", extra={"freed column at rest (s)": column_rest(options) if on else math.nan,
                                    "heap slope (°)": first["angle"], "repose (°)": repose,
                                    "grid angle (°)": first["grid"], "peak (px)": first["peak"],
                                    "at rest after (s)": first["rested"]},
            imbalance=max(r["imbalance"] for r in runs),
            default=rate is None and ((default is not None and bool(default) == on) or (default is None and not on)),
            options=dict(options)))
    return knob
