"""Knob: ``Sandbox(normal_window="round" | "square")`` × ``normal_radius``.

Scene **slopes**: ground under a straight line at 0°, 5°, … 45° (the other angles
are mirror images of these on a square grid), clean and noisy (a seeded 20 % of the
cells within 2 px of the line flipped).  Normals are asked only where the engine asks
them -- at solid surface cells (solid, with an air 4-neighbour) -- and compared with
the line's exact normal.  Error: the mean angle (°) over all slopes, clean and noisy
weighted alike; the worst slope's mean is shown beside it (a window's bias depends
on the angle).

Cost: µs per call of ``engine.kernels.normals.normals`` at the stated batch sizes (the
number of normals asked in one call; a step asks one per bouncing pixel).  The chart
uses the batch of 100.
"""

from __future__ import annotations

import inspect
import math
import time
from collections.abc import Callable

import numpy as np

from pixel_terrain.engine.kernels import normals as normals_module

from benchmarks.tradeoffs.common import (NOT_AVAILABLE, Cost, Knob, Point, Progress, interleaved,
                                         sandbox_accepts, shipped_default)
from benchmarks.tradeoffs.config import Config

KEY = "normal_window"
TITLE = "normal window × radius"
WINDOWS = ("round", "square")
CHART_BATCH = 100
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


def _timer(fn: Callable, slope: Slope, radius: int, batch: int) -> Callable[[], float]:
    count = len(slope.xs)
    reps = max(1, -(-batch // count))
    xs = np.tile(slope.xs, reps)[:batch]
    ys = np.tile(slope.ys, reps)[:batch]
    calls = max(3, min(60, 6_000 // batch))

    def run() -> float:
        start = time.perf_counter()
        for _ in range(calls):
            fn(slope.material, slope.width, slope.height, xs, ys, radius)
        return (time.perf_counter() - start) / calls
    return run


def measure(config: Config, progress: Progress) -> Knob:
    batches = config.batch_sizes
    knob = Knob(
        key=KEY, title=TITLE,
        scene=(f"slopes 0°–45° in 5° steps, {config.slope_length} px long, clean and with "
               f"{config.noise_fraction:.0%} of the cells within 2 px flipped; solid surface cells only"),
        error_name="mean angle error (°)",
        cost_unit=f"µs per call of normals() at a batch of {CHART_BATCH}",
        reference="the exact normal of the line",
        extra_names=["clean (°)", "worst clean slope (°)", "noisy (°)"]
                    + [f"µs/call @{b}" for b in batches])
    default_window = shipped_default("normal_window") or "square"
    default_radius = shipped_default("normal_radius")
    clean = [Slope(config.slope_length, a) for a in config.slope_angles]
    noisy = [Slope(config.slope_length, a, config.noise_fraction) for a in config.slope_angles]
    settings = []
    for window in WINDOWS:
        fn = normal_function(window)
        if fn is None:
            knob.missing.append(f"normal_window={window!r}: {NOT_AVAILABLE}")
            continue
        settings.extend((window, fn, r) for r in config.normal_radii)
    progress.describe("normal window: errors")
    found = []
    for _window, fn, radius in settings:
        per_clean = [float(s.errors(fn, radius).mean()) for s in clean]
        per_noisy = [float(s.errors(fn, radius).mean()) for s in noisy]
        worst = int(np.argmax(per_clean))
        found.append((float(np.mean(per_clean)), per_clean[worst], config.slope_angles[worst],
                      float(np.mean(per_noisy))))
    progress.step()
    timed_slope = noisy[len(noisy) // 2]
    runs = [_timer(fn, timed_slope, r, b) for _, fn, r in settings for b in batches]
    samples = interleaved(runs, config.repeats, progress, "normal window")
    for k, ((window, _, radius), (clean_mean, worst, worst_angle, noisy_mean)) in enumerate(zip(settings, found)):
        mine = samples[k * len(batches):(k + 1) * len(batches)]
        per_batch = {b: Cost([1e6 * s for s in ss]) for b, ss in zip(batches, mine)}
        chart = per_batch.get(CHART_BATCH) or per_batch[batches[min(1, len(batches) - 1)]]
        extra = {"clean (°)": clean_mean, "worst clean slope (°)": worst, "noisy (°)": noisy_mean}
        extra.update({f"µs/call @{b}": c.median for b, c in per_batch.items()})
        knob.points.append(Point(
            label=f"{window} r{radius}", setting=f"normal_window={window!r}, normal_radius={radius}",
            error=(clean_mean + noisy_mean) / 2, cost=chart, series=window, extra=extra, imbalance=None,
            default=(window == default_window and radius == default_radius),
            note=f"worst clean slope {worst_angle:g}°",
            options={"normal_window": window, "normal_radius": radius}))
    if CHART_BATCH not in batches:
        knob.cost_unit = f"µs per call of normals() at a batch of {batches[min(1, len(batches) - 1)]}"
    return knob
