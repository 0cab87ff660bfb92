"""Knob: substeps (``dt``) × ``max_steps_per_advance``.

Scene **busy frames**: a 512×256 world with a dirt floor; every frame of 1/30 s (a
game that renders at 30 fps, or a 60 fps game that missed a frame) sprays a batch of
dirt pixels at 300–800 px/s from four points and calls ``advance(1/30)``.  A cap of
``max_steps_per_advance`` steps per call keeps a slow machine out of a spiral of
death, and drops the rest of the frame's time (``clock.dropped_seconds``): the game
then runs in slow motion.  Error: simulated seconds dropped per second of frames (0 =
real time; 0.5 = half speed).  It is exact arithmetic, min(cap·dt, 1/30) of each
1/30 s, and the run checks it against the clock.

Cost: ms of wall time per second of frames (30 frames) of the busy frames scene.
Settings that run identically (same dt, a cap that no frame reaches: the same
steps per frame) pool their timing samples.
"""

from __future__ import annotations

import time

import numpy as np

from pixel_terrain.engine import Sandbox

from benchmarks.tradeoffs.common import Cost, Knob, Point, Progress, dt_label, interleaved, shipped_default
from benchmarks.tradeoffs.config import Config

KEY = "substeps"
TITLE = "substeps × max_steps_per_advance"
FRAME = 1 / 30
WORLD = (512, 256)


def frames_run(dt: float, cap: int, config: Config) -> dict:
    rng = np.random.default_rng(7)
    per_frame = max(1, config.substep_pixels // config.substep_frames)
    with Sandbox(WORLD[0], WORLD[1], seed=3, dt=dt, max_steps_per_advance=cap) as sb:
        sb.paint_rect(0, 224, WORLD[0], 32, "dirt")
        elapsed = 0.0
        for frame in range(config.substep_frames):
            x = 64.0 + 128.0 * (frame % 4)
            speed = float(rng.uniform(300.0, 800.0))
            sb.spray(x, 40.0, speed * 0.6 * (1 if frame % 2 else -1), -speed * 0.8, per_frame, "dirt",
                     spread=0.3)
            start = time.perf_counter()
            sb.advance(FRAME)
            elapsed += time.perf_counter() - start
        fed = config.substep_frames * FRAME
        return {"seconds": elapsed, "fed": fed, "dropped": sb.clock.dropped_seconds,
                "imbalance": abs(sb.census().imbalance), "hash": sb.state_hash()}


def measure(config: Config, progress: Progress) -> Knob:
    knob = Knob(
        key=KEY, title=TITLE,
        scene=(f"busy frames: {config.substep_frames} frames of 1/30 s, "
               f"{config.substep_pixels:,} dirt pixels sprayed in batches, 512×256"),
        error_name="simulated s dropped per s of frames",
        cost_unit="ms per second of 1/30 s frames of busy frames",
        reference="real time (nothing dropped)", log_error=False,
        extra_names=["steps per frame"])
    default_dt = shipped_default("dt")
    default_cap = shipped_default("max_steps_per_advance")
    settings = [(dt, cap) for dt in config.substep_dts for cap in config.step_caps]
    progress.describe("substeps")
    samples = interleaved([lambda d=d, c=c: frames_run(d, c, config) for d, c in settings],
                          config.repeats, progress, "substeps")
    # Settings whose runs are identical (same dt, a cap no frame reaches) are one
    # computation: they share their samples, so that noise does not rank them.
    # (The hash includes the cap itself, so the key is dt and the steps each frame runs.)
    pooled: dict[tuple, list[float]] = {}
    for (dt, cap), runs in zip(settings, samples):
        if len({r["hash"] for r in runs}) != 1:
            raise AssertionError("busy frames runs must be identical")
        pooled.setdefault((dt, min(cap, round(FRAME / dt))), []).extend(
            1e3 * r["seconds"] / r["fed"] for r in runs)
    for (dt, cap), runs in zip(settings, samples):
        first = runs[0]
        dropped = first["dropped"] / first["fed"]
        expected = max(0.0, 1.0 - cap * dt / FRAME)
        if abs(dropped - expected) > 0.02 + dt / first["fed"]:
            raise AssertionError(f"dropped {dropped} differs from the clock's rule {expected}")
        knob.points.append(Point(
            label=f"{dt_label(dt)}×{cap}", setting=f"dt={dt_label(dt)} s, max_steps_per_advance={cap}",
            error=dropped, cost=Cost(pooled[(dt, min(cap, round(FRAME / dt)))]),
            series=f"dt {dt_label(dt)}", extra={"steps per frame": min(cap, round(FRAME / dt))},
            imbalance=max(r["imbalance"] for r in runs),
            default=(default_dt is not None and abs(dt - default_dt) < 1e-12 and cap == default_cap),
            options={"dt": dt, "max_steps_per_advance": cap}))
    return knob
