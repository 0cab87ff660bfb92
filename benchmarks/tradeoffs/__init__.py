"""What accuracy costs: every knob a user can turn, against an exact or converged
reference, each setting's cost on the same work (one shared suite of scenes) and on
every kernel path.

    python -m benchmarks.tradeoffs [--quick] [--out DIR] [--only KNOB,...] [--readme docs/performance.md]

Writes ``DIR/tradeoffs.md`` (recommendations, defaults, convergence, one table per knob,
the suite's per-scene costs) and ``DIR/tradeoffs.png`` (error against cost per knob with
its noise-aware Pareto frontier and error bars, convergence on log-log axes, and an
overview of absolute costs); tqdm shows progress on stderr.  ``--readme`` also copies the
generated recommendations and defaults block into that page, and ``DIR/tradeoffs-<run>.json``
keeps the picks (a test holds the quick run's picks to the full run's).  The committed
docs are one full run::

    python -m benchmarks.tradeoffs --out docs --readme docs/performance.md

The shared suite (:mod:`.suite`: pour, bounce box, blast field, slope field, a huge
world at three sizes) is run under every setting of every knob; each knob module names
the scene its errors come from and its reference: :mod:`.integrator` (integrator × dt:
landing, flight, bounce phase, energy loss and gain), :mod:`.traversal` (corner-safe,
Bresenham, endpoint), :mod:`.normal_window` (round / square × radius on slopes 0°–45°),
:mod:`.resolution` (destruction resolution 1–4 at two blast radii, seed-averaged
profiles and their noise floor), :mod:`.settle` (on / off and settle_rate: heap slope
against the grid's slope, time to rest, dt × settle), :mod:`.substeps` (dt ×
``max_steps_per_advance`` on an overloaded clock), :mod:`.kernels` (every kernel path)
and :mod:`.craters` (every crater rule × ejecta / radial debris: carved cells refilled).
float32 is not an option of the engine and is dropped (the report says so).  A setting
whose option this build lacks is listed as "option not available in this build".
"""

from __future__ import annotations

import gc
import time

from benchmarks.tradeoffs import (craters, integrator, kernels, normal_window, resolution, settle,
                                  substeps, suite, traversal)
from benchmarks.tradeoffs.common import Knob, Point, Progress, mark_knob
from benchmarks.tradeoffs.config import CONFIGS, FULL, QUICK, TINY, Config

PHASES: dict[str, float] = {}    # CPU seconds of each part of the last build (for --help's durations)
MODULES = (integrator, traversal, normal_window, resolution, settle, substeps, kernels, craters)
KNOB_KEYS = tuple(m.KEY for m in MODULES)


def tasks(config: Config, keys: tuple[str, ...] = KNOB_KEYS) -> int:
    """Progress units of a run (suite rounds, substeps rounds, one per error pass)."""
    count = {"integrator": len(config.dts) * 2, "traversal": 1, "normal_window": 1,
             "resolution": len(config.blast_radii), "settle": 1, "substeps": 1, "kernels": 1,
             "crater": 1}
    return config.repeats + sum(count[k] for k in keys)


def warm_up(config: Config) -> None:
    """Run every scene on every kernel path once, untimed: a compiled kernel path compiles
    (or loads its cache) on first use, which is start-up cost, not the cost of a setting."""
    from pixel_terrain.systems.collision_endpoint import endpoint_plugin
    for path in suite.paths():
        for scene in suite.scenes(config):      # the whole suite: the first timed round compiles nothing
            suite.run_scene(scene, {"kernels": path}, config.suite_seconds, hash_state=False)
            suite.run_scene(scene, {"kernels": path, "plugins": [endpoint_plugin]}, config.suite_seconds / 2,
                            hash_state=False)


def kernel_path() -> str:
    """The kernel path a default Sandbox runs in this build and environment."""
    from pixel_terrain.engine import Sandbox
    with Sandbox(8, 8) as sb:
        return sb.kernels.name


def build(config: Config, keys: tuple[str, ...] = KNOB_KEYS, progress: Progress | None = None) -> list[Knob]:
    """Time the suite under every setting of the knobs named by ``keys``, measure their
    errors, and mark their noise-aware Pareto frontiers."""
    own = progress is None
    progress = progress or Progress(tasks(config, keys), quiet=True)
    knobs = []
    progress.describe("warm-up")
    warm_up(config)
    # What exists now (modules, compiled kernels) lives to the end: out of the collector's
    # reach, each timing round's collection scans only its own garbage (150 ms -> ~1 ms).
    gc.collect()
    gc.freeze()
    try:
        chosen = [m for m in MODULES if m.KEY in keys]
        option_sets = [{}] + [o for m in chosen for o in m.settings(config)]
        start = time.process_time()
        costs = suite.measure_suite(option_sets, config, progress)
        PHASES.clear()
        PHASES["suite"] = time.process_time() - start
        for module in chosen:
            start = time.process_time()
            knob = module.measure(config, progress, costs)
            PHASES[module.KEY] = time.process_time() - start
            mark_knob(knob)
            knobs.append(knob)
    finally:
        if own:
            progress.close()
    return knobs


__all__ = ["CONFIGS", "FULL", "KNOB_KEYS", "MODULES", "QUICK", "TINY", "Config", "Knob", "Point",
           "build", "suite", "tasks"]
