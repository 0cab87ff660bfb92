"""What accuracy costs: every knob a user can turn, against an exact or converged
reference, with its cost from the same run.

    python -m benchmarks.tradeoffs [--quick] [--out DIR] [--only KNOB,...] [--readme README.md]

Writes ``DIR/tradeoffs.md`` (recommendations, defaults, one table per knob) and
``DIR/tradeoffs.png`` (error against cost per knob with its Pareto frontier, and an
overview of absolute costs); tqdm shows progress on stderr.  ``--readme`` also copies
the generated recommendations and defaults block into that README.  The committed
docs are one full run::

    python -m benchmarks.tradeoffs --out docs --readme README.md

One module per knob (each docstring names its scene, reference and cost unit):
:mod:`.integrator` (integrator × dt, landing error, bounce energy),
:mod:`.traversal` (corner-safe, Bresenham, endpoint), :mod:`.normal_window`
(round / square × radius on slopes 0°–45°), :mod:`.resolution` (destruction
resolution 1–4 at two blast radii, seed-averaged profiles and their noise floor),
:mod:`.settle` (on / off: heap slope vs repose), :mod:`.substeps` (dt ×
``max_steps_per_advance``: time dropped) and :mod:`.kernels` (vector / compiled).
float32 is not an option of the engine and is dropped (the report says so).  A
setting whose option this build lacks is listed as "option not available in this
build" instead of failing.
"""

from __future__ import annotations

from benchmarks.tradeoffs import (integrator, kernels, normal_window, resolution, settle, substeps,
                                  traversal)
from benchmarks.tradeoffs.common import Knob, Point, Progress, mark_knob
from benchmarks.tradeoffs.config import CONFIGS, FULL, QUICK, TINY, Config

MODULES = (integrator, traversal, normal_window, resolution, settle, substeps, kernels)
KNOB_KEYS = tuple(m.KEY for m in MODULES)


def tasks(config: Config, keys: tuple[str, ...] = KNOB_KEYS) -> int:
    """Progress units of a run (one per timing round, plus the error passes)."""
    count = {"integrator": 1 + config.repeats, "traversal": config.repeats,
             "normal_window": 1 + config.repeats,
             "resolution": len(config.blast_radii) * config.crater_seeds,
             "settle": config.repeats, "substeps": config.repeats, "kernels": config.repeats}
    return sum(count[k] for k in keys)


def build(config: Config, keys: tuple[str, ...] = KNOB_KEYS, progress: Progress | None = None) -> list[Knob]:
    """Measure the knobs named by ``keys`` and mark their Pareto frontiers."""
    own = progress is None
    progress = progress or Progress(tasks(config, keys), quiet=True)
    knobs = []
    try:
        for module in MODULES:
            if module.KEY in keys:
                knob = module.measure(config, progress)
                mark_knob(knob)
                knobs.append(knob)
    finally:
        if own:
            progress.close()
    return knobs


__all__ = ["CONFIGS", "FULL", "KNOB_KEYS", "MODULES", "QUICK", "TINY", "Config", "Knob", "Point",
           "build", "tasks"]
