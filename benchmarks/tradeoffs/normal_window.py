"""Knob: ``Sandbox(normal_window="round" | "square")`` × ``normal_radius``.

Scene **slopes**: ground under a straight line at 0°, 5°, … 45° (the other angles
are mirror images of these on a square grid), clean and noisy (a seeded 20 % of the
cells within 2 px of the line flipped).  Normals are asked only where the engine asks
them -- at solid surface cells (solid, with an air 4-neighbour) -- and compared with
the line's exact normal.  Error: the mean angle (°) over all slopes, clean and noisy
weighted alike; the worst slope's mean is shown beside it (a window's bias depends
on the angle).

Cost: the shared suite (:mod:`.suite`) with the window and radius as Sandbox options,
on every kernel path (the default compiled path runs a normal about ten times cheaper
than the numpy function); the bounce box (every contact a bounce) is shown beside it.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable

import numpy as np

from pixel_terrain.engine.kernels import normals as normals_module

from benchmarks.tradeoffs.common import NOT_AVAILABLE, Knob, Measure, Point, Progress, sandbox_accepts, shipped_default
from benchmarks.tradeoffs.config import Config
from benchmarks.tradeoffs.suite import SuiteCosts, option_key

KEY = "normal_window"
TITLE = "normal window × radius"
WINDOWS = ("round", "square")
_WINDOW_PARAMETERS = ("window", "normal_window", "shape")


def normal_function(window: str) -> Callable | None:
    """``f(material, width, height, xs, ys, radius) -> (nx, ny, degenerate)`` for the
    window shape, or None when this build has no such window."""
    kernel = normals_module.normals
    parameters = inspect.signature(kernel).parameters
    name = next((p for p in _WINDOW_PARAMETERS if p in parameters), None)
    if name is not None and sandbox_accepts(normal_window=window):
        return lambda m, w, h, xs, ys, r: kernel(m, w, h, xs, ys, r, **{name: window})
    if name is None and window == "square" and not sandbox_accepts(normal_window="square"):
        return kernel      # a build without the option has the seed's square window only
    return None


class Slope:
    """Ground under a line rising to the right at ``angle`` degrees; surface cells and
    the exact normal there."""

    def __init__(self, length: int, angle: float, noise: float = 0.0, seed: int = 6) -> None:
        radians = math.radians(angle)
        width = length
        height = int(length * math.tan(radians)) + 60
        ys, xs = np.mgrid[0:height, 0:width]
        line_y = (height - 30) - math.tan(radians) * (xs + 0.5)
        distance = (line_y - (ys + 0.5)) * math.cos(radians)        # > 0 above the line
        solid = distance < 0
        if noise > 0:
            rng = np.random.default_rng(seed + int(angle))
            solid ^= (np.abs(distance) <= 2.0) & (rng.random(solid.shape) < noise)
        padded = np.pad(solid, 1, constant_values=True)
        air_neighbour = ~padded[:-2, 1:-1] | ~padded[2:, 1:-1] | ~padded[1:-1, :-2] | ~padded[1:-1, 2:]
        surface = solid & air_neighbour & (np.abs(distance) <= 3.0)
        margin = 12
        surface[:, :margin] = surface[:, -margin:] = False
        self.ys, self.xs = (a.astype(np.int64) for a in np.nonzero(surface))
        self.material = solid.astype(np.uint8).reshape(-1)
        self.width, self.height = width, height
        self.nx, self.ny = -math.sin(radians), -math.cos(radians)

    def errors(self, fn: Callable, radius: int) -> np.ndarray:
        nx, ny, _ = fn(self.material, self.width, self.height, self.xs, self.ys, radius)
        return np.degrees(np.arccos(np.clip(nx * self.nx + ny * self.ny, -1.0, 1.0)))


def _settings(config: Config) -> list[tuple[str, Callable, int]]:
    out = []
    for window in WINDOWS:
        fn = normal_function(window)
        if fn is not None:
            out.extend((window, fn, r) for r in config.normal_radii)
    return out


def settings(config: Config) -> list[dict]:
    return [{"normal_window": w, "normal_radius": r} for w, _, r in _settings(config)]


def measure(config: Config, progress: Progress, costs: SuiteCosts) -> Knob:
    knob = Knob(
        key=KEY, title=TITLE,
        scene=(f"slopes 0°–45° in 5° steps, {config.slope_length} px long, clean and with "
               f"{config.noise_fraction:.0%} of the cells within 2 px flipped ({config.seeds} noise seeds); "
               f"solid surface cells only"),
        error_name="mean angle error (°)",
        reference="the exact normal of the line",
        extra_names=["clean (°)", "worst clean slope (°)", "noisy (°)", "bounce box (CPU ms / sim s)"],
        huge_scene=costs.scenes[-1])
    default_window = shipped_default("normal_window") or "square"
    default_radius = shipped_default("normal_radius")
    for window in WINDOWS:
        if normal_function(window) is None:
            knob.missing.append(f"normal_window={window!r}: {NOT_AVAILABLE}")
    clean = [Slope(config.slope_length, a) for a in config.slope_angles]
    noisy = [[Slope(config.slope_length, a, config.noise_fraction, seed=6 + 100 * s) for a in config.slope_angles]
             for s in range(config.seeds)]
    progress.describe("normal window: errors")
    for window, fn, radius in _settings(config):
        per_clean = [float(s.errors(fn, radius).mean()) for s in clean]
        clean_mean = float(np.mean(per_clean))
        per_seed = [float(np.mean([s.errors(fn, radius).mean() for s in slopes])) for slopes in noisy]
        worst = int(np.argmax(per_clean))
        options = {"normal_window": window, "normal_radius": radius}
        suite_options = options if sandbox_accepts(**options) else {}
        knob.points.append(Point(
            label=f"{window} r{radius}", setting=f"normal_window={window!r}, normal_radius={radius}",
            error=Measure([(clean_mean + n) / 2 for n in per_seed]), cost=costs.total(suite_options),
            series=window,
            extra={"clean (°)": clean_mean, "worst clean slope (°)": per_clean[worst],
                   "noisy (°)": Measure(per_seed),
                   "bounce box (CPU ms / sim s)": costs.scene(suite_options, "bounce box")},
            path_costs=costs.by_path(suite_options), scene_costs=costs.by_scene(suite_options),
            imbalance=costs.imbalance[option_key(suite_options)],
            default=(window == default_window and radius == default_radius),
            note=f"worst clean slope {config.slope_angles[worst]:g}°", options=options))
    progress.step()
    return knob
