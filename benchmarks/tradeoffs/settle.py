"""Knobs: ``Sandbox(settle=True | False)`` and, settling, ``settle_rate`` (settle passes
per simulated second: the speed in px/s at which loose matter falls and topples).

Scene **sand pour**: sand poured from one point 150 px above a dirt floor (a few pixels
each step, 60 px/s down with a little spread; each of ``config.seeds`` seeds jitters the
spread), then steps until the terrain has not changed for half a second.  Error:
|slope of the heap − the slope the grid can hold for sand| (°): the material's
``repose_steps`` (drop cells per reach cells; sand's 30° repose is held as one cell per
two, 26.57°).  The heap's slope is half its peak height over half its width at half
height (a 45° triangle gives 45°, a 1-px tower nearly 90°).  Beside it, the **time to
rest** (simulated seconds from the first grain until nothing moves), a separate
measure from the cost, and a freed column's time to rest (the flow speed).

**dt × settle**: the same pour at each of ``config.settle_dts``: the time to rest
against dt, with its observed order against the finest dt (convergence table).

Cost: the shared suite on the same steps for every setting (:mod:`.suite`); an earlier
version divided by each run's own time to rest, which made the slower setting look
cheaper.
"""

from __future__ import annotations

import math

import numpy as np

from pixel_terrain.engine import Sandbox

from benchmarks.tradeoffs.common import (NOT_AVAILABLE, Convergence, Knob, Measure, Point, Progress, dt_label,
                                         is_default, sandbox_accepts, shipped_default)
from benchmarks.tradeoffs.config import Config
from benchmarks.tradeoffs.suite import SuiteCosts, option_key

KEY = "settle"
TITLE = "settle"
WORLD = (400, 260)
FLOOR = 240
RATES = (750.0, 6000.0)  # settle passes per second besides the shipped default


def settle_options(on: bool) -> dict | None:
    if sandbox_accepts(settle=on):
        return {"settle": on}
    if not on and not sandbox_accepts(settle=False):
        return {}        # a build without the option never settles
    return None


def grid_angle(sb: Sandbox, material: str = "sand") -> tuple[float | None, float | None]:
    """``(repose, grid angle)`` in degrees: the material's angle of repose and the slope
    the grid can hold for it (``repose_steps``: drop cells per reach cells), or None."""
    row = sb.materials[material]
    value = getattr(row, "repose", None)
    steps = getattr(row, "repose_steps", None)
    grid = math.degrees(math.atan2(steps[0], steps[1])) if steps and steps[0] else None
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


def pour_run(options: dict, config: Config, seed: int = 0) -> dict:
    """Pour, then step until the terrain has not changed for half a second (at most five
    times the pour): the heap is at rest."""
    with Sandbox(WORLD[0], WORLD[1], seed=4 + seed, **options) as sb:
        sb.paint_rect(0, FLOOR, WORLD[0], WORLD[1] - FLOOR, "dirt")
        dt = sb.dt
        pour_steps = max(1, round(config.pour_seconds / dt))
        per_second = config.pour_pixels / (pour_steps * dt)
        poured = 0
        last_change = steps = 0
        while steps < 5 * pour_steps and (steps < pour_steps or (steps - last_change) * dt < 0.5):
            if steps < pour_steps:
                n = min(math.floor((steps + 1) * dt * per_second) - poured, config.pour_pixels - poured)
                if n > 0:
                    sb.spray(WORLD[0] / 2, FLOOR - 150.0, 0.0, 60.0, n, "sand", spread=0.05)
                    poured += n
            revision = sb.terrain.revision
            sb.step()
            steps += 1
            if sb.terrain.revision != revision or len(sb.pixels):
                last_change = steps
        angle, peak = heap_angle(sb.terrain.material_grid() != 0, FLOOR)
        repose, grid = grid_angle(sb)
        return {"angle": angle, "peak": peak, "repose": repose, "grid": grid, "rest": last_change * dt,
                "imbalance": abs(sb.census().imbalance), "hash": sb.state_hash()}


def column_rest(options: dict, dt: float = 1 / 60, tall: int = 265) -> float:
    """Simulated seconds until a freed column of loose sand (40 × ``tall`` px on rock, its
    walls just erased) is at rest: the flow speed ``settle_rate`` sets.  NaN if the
    build cannot write loose cells."""
    width, height, floor = 700, tall + 55, tall + 45
    with Sandbox(width, height, seed=1, dt=dt, **options) as sb:
        sb.paint_rect(0, floor, width, height - floor, "rock")
        ys, xs = np.mgrid[floor - tall:floor, width // 2 - 20:width // 2 + 20]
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


def _settings() -> list[tuple[bool, dict]]:
    out = []
    default_rate = shipped_default("settle_rate")
    for on in (True, False):
        options = settle_options(on)
        if options is None:
            continue
        out.append((on, options))
        if on and default_rate is not None:
            out += [(on, {**options, "settle_rate": rate}) for rate in RATES if rate != default_rate]
    return out


def settings(config: Config) -> list[dict]:
    return [o for _, o in _settings()]


def measure(config: Config, progress: Progress, costs: SuiteCosts) -> Knob:
    knob = Knob(
        key=KEY, title=TITLE,
        scene=(f"sand pour: {config.pour_pixels:,} sand pixels poured onto a floor over "
               f"{config.pour_seconds:g} s, then until at rest; {config.seeds} seeds"),
        error_name="|heap slope − grid slope| (°)",
        reference="the slope the grid holds for sand (its repose_steps)", log_error=False,
        extra_names=["heap slope (°)", "repose (°)", "peak (px)", "time to rest (s)", "freed column at rest (s)"],
        huge_scene=costs.scenes[-1])
    for on in (True, False):
        if settle_options(on) is None:
            knob.missing.append(f"settle={on}: {NOT_AVAILABLE}")
    grid_note = None
    for on, options in _settings():
        progress.describe(f"settle {options}")
        runs = [pour_run(options, config, s) for s in range(config.seeds)]
        first = runs[0]
        reference = first["grid"] if first["grid"] is not None else (first["repose"] or 45.0)
        grid_note = grid_note or (f"Sand's repose {first['repose']:g}° is held by the grid as "
                                  f"{reference:.2f}° (repose_steps); the error is against that."
                                  if first["repose"] is not None else None)
        rate = options.get("settle_rate")
        label = "settle off" if not on else "settle on" if rate is None else f"settle {rate:g}/s"
        setting = f"settle={on}" + ("" if rate is None else f", settle_rate={rate:g}")
        knob.points.append(Point(
            label=label, setting=setting,
            error=Measure([abs(r["angle"] - reference) for r in runs]), cost=costs.total(options),
            series="settle",
            extra={"heap slope (°)": Measure([r["angle"] for r in runs]), "repose (°)": first["repose"],
                   "peak (px)": Measure([r["peak"] for r in runs]),
                   "time to rest (s)": Measure([r["rest"] for r in runs]),
                   "freed column at rest (s)": column_rest(options, tall=config.column_height) if on else math.nan},
            path_costs=costs.by_path(options), scene_costs=costs.by_scene(options),
            imbalance=max([r["imbalance"] for r in runs] + [costs.imbalance[option_key(options)]]),
            default=is_default({"settle": on, **({"settle_rate": rate} if rate is not None else {})}),
            options=dict(options)))
    if grid_note:
        knob.notes.append(grid_note)
    knob.notes.append("Time to rest is simulated seconds, not a cost: the cost column is the same steps of the "
                      "suite for every setting.")
    _dt_settle(knob, config, progress)
    return knob


def _dt_settle(knob: Knob, config: Config, progress: Progress) -> None:
    """dt × settle: the default pour's time to rest at each dt, against the finest."""
    options = settle_options(True)
    if options is None or len(config.settle_dts) < 2:
        return
    progress.describe("dt × settle")
    dts = sorted(config.settle_dts, reverse=True)
    rests, slopes = [], []
    for dt in dts:
        runs = [pour_run({**options, "dt": dt}, config, s) for s in range(config.seeds)]
        rests.append(float(np.median([r["rest"] for r in runs])))
        slopes.append(float(np.median([r["angle"] for r in runs])))
    finest = rests[-1]
    coarse = dts[:-1]
    knob.convergence.append(Convergence(
        "settle time to rest (s)", "settle on", coarse, [abs(r - finest) for r in rests[:-1]],
        note=f"against dt={dt_label(dts[-1])} s ({finest:.3g} s)"))
    knob.notes.append("dt × settle (time to rest / heap slope at each dt): "
                      + ", ".join(f"dt={dt_label(d)} s: {r:.3g} s / {a:.1f}°" for d, r, a in zip(dts, rests, slopes))
                      + ".")
