"""Knob: ``Sandbox(destruction_resolution=1..4)`` at two blast radii.

Scene **crater field**: a W×H world, dirt below half height, a row of blasts of radius
r along the surface, then a few seconds for the debris to come down.  Debris flight
is chaotic (the seed jitters it), so one run says little: the metric is the
**seed-averaged height profile** -- for each column near a blast, the surface height
averaged over several seeds -- and the error of resolution k is the mean |difference|
(px) between its profile (seed set B) and resolution 1's (seed set A).  The **noise
floor** is resolution 1 (set B) against resolution 1 (set A): differences below it are
seed noise, not resolution.

Cost: the shared suite (:mod:`.suite`) on every kernel path; its three huge worlds show
resolution × world size.
"""

from __future__ import annotations

import numpy as np

from pixel_terrain.engine import Sandbox

from benchmarks.tradeoffs.common import Knob, Measure, Point, Progress, shipped_default
from benchmarks.tradeoffs.config import Config
from benchmarks.tradeoffs.suite import SuiteCosts, option_key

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
        for x in centres(config):
            sb.explode(x, float(surface), radius)
        sb.step(steps)
        solid = sb.terrain.material_grid() != 0
        # Surface height per column: rows of air above the first solid cell.
        profile = np.where(solid.any(axis=0), solid.argmax(axis=0), height).astype(np.float64)
        return {"profile": profile, "imbalance": abs(sb.census().imbalance), "moving": len(sb.pixels)}


def region(config: Config, radius: float) -> np.ndarray:
    xs = np.arange(config.crater_world[0]) + 0.5
    return np.any([np.abs(xs - c) <= 2 * radius for c in centres(config)], axis=0)


def settings(config: Config) -> list[dict]:
    return [{"destruction_resolution": r} for r in config.resolutions]


def _error(profiles: list[np.ndarray], reference: np.ndarray, mask: np.ndarray) -> Measure:
    """Mean |seed-averaged profile − reference| with its jackknife interval over seeds."""
    def error(ps: list[np.ndarray]) -> float:
        return float(np.abs(np.mean(ps, axis=0) - reference)[mask].mean())
    full = error(profiles)
    return Measure.jackknife(full, [error(profiles[:k] + profiles[k + 1:]) for k in range(len(profiles))])


def measure(config: Config, progress: Progress, costs: SuiteCosts) -> Knob:
    knob = Knob(
        key=KEY, title=TITLE,
        scene=(f"crater field: {config.crater_world[0]}×{config.crater_world[1]} dirt, "
               f"{config.crater_blasts} blasts of radius " + " or ".join(f"{r:g}" for r in config.blast_radii)
               + f", {config.crater_settle_seconds:g} s to settle"),
        error_name="height-profile difference vs resolution 1 (px)",
        reference=f"resolution 1, profile averaged over {config.crater_seeds} other seeds",
        extra_names=["noise floor (px)", "moving at end"] + [f"{n} (CPU ms / sim s)" for n in costs.scenes[-3:]],
        pareto_by_series=True, huge_scene=costs.scenes[-1])
    default = shipped_default("destruction_resolution")
    n = config.crater_seeds
    set_a = list(range(100, 100 + n))
    set_b = list(range(200, 200 + n))
    floors = []
    for radius in config.blast_radii:
        progress.describe(f"resolution r={radius:g}")
        reference = np.mean([crater_run(1, radius, s, config)["profile"] for s in set_a], axis=0)
        mask = region(config, radius)
        found = []
        for resolution in config.resolutions:
            runs = [crater_run(resolution, radius, seed, config) for seed in set_b]
            found.append((resolution, runs, _error([r["profile"] for r in runs], reference, mask)))
        floor = next((e for r, _, e in found if r == 1), None)
        if floor is not None:
            floors.append(floor.median)
        for resolution, runs, error in found:
            options = {"destruction_resolution": resolution}
            extra: dict = {"noise floor (px)": floor if floor is not None else float("nan"),
                           "moving at end": max(r["moving"] for r in runs)}
            extra.update({f"{s} (CPU ms / sim s)": costs.scene(options, s) for s in costs.scenes[-3:]})
            knob.points.append(Point(
                label=f"res {resolution}, r {radius:g}",
                setting=f"destruction_resolution={resolution}, blast radius {radius:g}",
                error=error, cost=costs.total(options), series=f"blast radius {radius:g}", extra=extra,
                path_costs=costs.by_path(options), scene_costs=costs.by_scene(options),
                imbalance=max([r["imbalance"] for r in runs] + [costs.imbalance[option_key(options)]]),
                default=(resolution == default), options=options))
        progress.step()
    knob.floor = max(floors) if floors else None
    knob.floor_name = "seed-noise floor (resolution 1 vs itself, other seeds)"
    knob.notes.append("Errors are seed-averaged profiles with a jackknife interval (leave one seed out); "
                      "resolution 1's own error is the noise floor.  The huge-world columns show resolution × "
                      "world size.")
    return knob
