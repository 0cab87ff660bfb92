"""Knob: ``Sandbox(destruction_resolution=1..4)`` at two blast radii.

Scene **crater field**: a W×H world, dirt below half height, a row of blasts of radius
r along the surface, then a few seconds for the debris to come down.  Debris flight
is chaotic (the seed jitters it), so one run says little: the metric is the
**seed-averaged height profile** -- for each column near a blast, the surface height
averaged over several seeds -- and the error of resolution k is the mean |difference|
(px) between its profile (seed set B) and resolution 1's (seed set A).  The **noise
floor** is resolution 1 (set B) against resolution 1 (set A): differences below it are
seed noise, not resolution.

Cost: ms of wall time per simulated second of the crater field (blasts included),
median over the seed set B runs, which are interleaved across resolutions.
"""

from __future__ import annotations

import time

import numpy as np

from pixel_terrain.engine import Sandbox

from benchmarks.tradeoffs.common import Cost, Knob, Point, Progress, shipped_default
from benchmarks.tradeoffs.config import Config

KEY = "resolution"
TITLE = "destruction resolution"


def centres(config: Config) -> list[float]:
    width, _ = config.crater_world
    count = config.crater_blasts
    return [width * (i + 0.5) / count for i in range(count)]


def crater_run(resolution: int, radius: float, seed: int, config: Config) -> dict:
    width, height = config.crater_world
    surface = height // 2
    with Sandbox(width, height, seed=seed, destruction_resolution=resolution) as sb:
        sb.paint_rect(0, surface, width, height - surface, "dirt")
        steps = round(config.crater_settle_seconds / sb.dt)
        start = time.perf_counter()
        for x in centres(config):
            sb.explode(x, float(surface), radius)
        sb.step(steps)
        seconds = time.perf_counter() - start
        solid = sb.terrain.material_grid() != 0
        # Surface height per column: rows of air above the first solid cell.
        profile = np.where(solid.any(axis=0), solid.argmax(axis=0), height).astype(np.float64)
        return {"profile": profile, "seconds": seconds, "simulated": steps * sb.dt,
                "imbalance": abs(sb.census().imbalance), "moving": len(sb.pixels)}


def region(config: Config, radius: float) -> np.ndarray:
    xs = np.arange(config.crater_world[0]) + 0.5
    return np.any([np.abs(xs - c) <= 2 * radius for c in centres(config)], axis=0)


def measure(config: Config, progress: Progress) -> Knob:
    knob = Knob(
        key=KEY, title=TITLE,
        scene=(f"crater field: {config.crater_world[0]}×{config.crater_world[1]} dirt, "
               f"{config.crater_blasts} blasts of radius " + " or ".join(f"{r:g}" for r in config.blast_radii)
               + f", {config.crater_settle_seconds:g} s to settle"),
        error_name="height-profile difference vs resolution 1 (px)",
        cost_unit="ms per simulated second of the crater field",
        reference=f"resolution 1, profile averaged over {config.crater_seeds} other seeds",
        extra_names=["noise floor (px)", "moving at end"], pareto_by_series=True)
    default = shipped_default("destruction_resolution")
    n = config.crater_seeds
    set_a = list(range(100, 100 + n))
    set_b = list(range(200, 200 + n))
    floors = []
    for radius in config.blast_radii:
        progress.describe(f"resolution r={radius:g}: reference seeds")
        reference = np.mean([crater_run(1, radius, s, config)["profile"] for s in set_a], axis=0)
        mask = region(config, radius)
        settings = list(config.resolutions)
        # One round per seed of set B: every resolution runs that seed, order rotating.
        rounds: list[list[dict]] = [[] for _ in settings]
        for round_, seed in enumerate(set_b):
            for k in range(len(settings)):
                i = (k + round_) % len(settings)
                rounds[i].append(crater_run(settings[i], radius, seed, config))
            progress.step()
        floor = None
        for resolution, runs in zip(settings, rounds):
            profile = np.mean([r["profile"] for r in runs], axis=0)
            error = float(np.abs(profile - reference)[mask].mean())
            if resolution == 1:
                floor = error
                floors.append(error)
            knob.points.append(Point(
                label=f"res {resolution}, r {radius:g}",
                setting=f"destruction_resolution={resolution}, blast radius {radius:g}",
                error=error, cost=Cost([1e3 * r["seconds"] / r["simulated"] for r in runs]),
                series=f"blast radius {radius:g}",
                extra={"noise floor (px)": floor if floor is not None else float("nan"),
                       "moving at end": max(r["moving"] for r in runs)},
                imbalance=max(r["imbalance"] for r in runs), default=(resolution == default),
                options={"destruction_resolution": resolution}))
        for p in knob.points:
            if p.series == f"blast radius {radius:g}":
                p.extra["noise floor (px)"] = floor
    knob.floor = max(floors) if floors else None
    knob.floor_name = "seed-noise floor (resolution 1 vs itself, other seeds)"
    knob.notes.append("Costs are medians over the seed set B runs (one per seed, interleaved across "
                      "resolutions); resolution 1's own error is the noise floor.")
    return knob
