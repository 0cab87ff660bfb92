"""Knob: ``Sandbox(kernels="vector" | "compiled")``.

Scene **blast field**: a 1024×384 world, dirt below half height, four blasts of radius
32 (debris ``ejecta``) and a spray of dirt pixels, then a fixed number of steps.  The
kernels are the same algorithm, so the error is whether the state hash after the
run differs from the vector kernel's (0 = bit-identical, as the tests require).  The
compiled kernel's first run (numba compiling or loading its cache) is not timed: it
is a one-off start-up cost.

Cost: ms of wall time per simulated second of the blast field.
"""

from __future__ import annotations

import time

from pixel_terrain.engine import Sandbox

from benchmarks.tradeoffs.common import (NOT_AVAILABLE, Cost, Knob, Point, Progress, interleaved,
                                         sandbox_accepts, shipped_default)
from benchmarks.tradeoffs.config import Config

KEY = "kernels"
TITLE = "kernels"
KERNELS = ("vector", "compiled")
WORLD = (1024, 384)


def blast_run(kernels: str, config: Config) -> dict:
    width, height = WORLD
    with Sandbox(width, height, seed=5, kernels=kernels) as sb:
        sb.paint_rect(0, height // 2, width, height - height // 2, "dirt")
        for i in range(4):
            sb.explode(width * (i + 0.5) / 4, height / 2, 32.0)
        sb.spray(width / 2, 20.0, 300.0, -200.0, config.kernel_pixels, "dirt", spread=0.5)
        start = time.perf_counter()
        sb.step(config.kernel_steps)
        seconds = time.perf_counter() - start
        return {"seconds": seconds, "simulated": config.kernel_steps * sb.dt, "hash": sb.state_hash(),
                "imbalance": abs(sb.census().imbalance)}


def measure(config: Config, progress: Progress) -> Knob:
    knob = Knob(
        key=KEY, title=TITLE,
        scene=(f"blast field: 1024×384 dirt, 4 blasts of radius 32 and {config.kernel_pixels:,} sprayed "
               f"pixels, {config.kernel_steps} steps"),
        error_name="state hash differs from vector (0/1)",
        cost_unit="ms per simulated second of the blast field",
        reference="the vector kernel's state hash", log_error=False)
    default = shipped_default("kernels")
    settings = []
    for name in KERNELS:
        if not sandbox_accepts(kernels=name):
            knob.missing.append(f"kernels={name!r}: {NOT_AVAILABLE}")
            continue
        settings.append(name)
    progress.describe("kernels: warm-up")
    for name in settings:
        blast_run(name, config)   # compile / load caches outside the timing
    samples = interleaved([lambda k=k: blast_run(k, config) for k in settings], config.repeats,
                          progress, "kernels")
    reference = samples[0][0]["hash"] if settings and settings[0] == "vector" else None
    for name, runs in zip(settings, samples):
        if len({r["hash"] for r in runs}) != 1:
            raise AssertionError("blast field runs must be identical")
        differs = 0.0 if reference is None or runs[0]["hash"] == reference else 1.0
        knob.points.append(Point(
            label=name, setting=f"kernels={name!r}", error=differs,
            cost=Cost([1e3 * r["seconds"] / r["simulated"] for r in runs]), series="kernels",
            imbalance=max(r["imbalance"] for r in runs),
            default=(name == default) or (default == "auto" and name == "compiled"),
            options={"kernels": name}))
    if default == "auto":
        knob.notes.append("The shipped default is kernels='auto': compiled when numba is importable, else vector.")
    return knob
