"""What accuracy costs: every knob a user can turn, against an exact or converged
reference, with its cost from the same run.

    python -m benchmarks.tradeoffs [--quick] [--out DIR] [--only KNOB,...] [--readme docs/performance.md]

Writes ``DIR/tradeoffs.md`` (recommendations, defaults, one table per knob) and
``DIR/tradeoffs.png`` (error against cost per knob with its Pareto frontier, and an
overview of absolute costs); tqdm shows progress on stderr.  ``--readme`` also copies
the generated recommendations and defaults block into that README.  The committed
docs are one full run::

    python -m benchmarks.tradeoffs --out docs --readme docs/performance.md

One module per knob (each docstring names its scene, reference and cost unit):
:mod:`.integrator` (integrator × dt, landing error, bounce energy),
:mod:`.traversal` (corner-safe, Bresenham, endpoint), :mod:`.normal_window`
(round / square × radius on slopes 0°–45°), :mod:`.resolution` (destruction
resolution 1–4 at two blast radii, seed-averaged profiles and their noise floor),
:mod:`.settle` (on / off: heap slope vs repose), :mod:`.substeps` (dt ×
``max_steps_per_advance``: time dropped), :mod:`.kernels` (vector / compiled) and
:mod:`.craters` (hardness / chance crater × ejecta / radial debris: carved cells
refilled).
float32 is not an option of the engine and is dropped (the report says so).  A
setting whose option this build lacks is listed as "option not available in this
build" instead of failing.
"""

from __future__ import annotations

from benchmarks.tradeoffs import (craters, integrator, kernels, normal_window, resolution, settle,
                                  substeps, traversal)
from benchmarks.tradeoffs.common import Knob, Point, Progress, mark_knob
from benchmarks.tradeoffs.config import CONFIGS, FULL, QUICK, TINY, Config

MODULES = (integrator, traversal, normal_window, resolution, settle, substeps, kernels, craters)
KNOB_KEYS = tuple(m.KEY for m in MODULES)


def tasks(config: Config, keys: tuple[str, ...] = KNOB_KEYS) -> int:
    """Progress units of a run (one per timing round, plus the error passes)."""
    count = {"integrator": 1 + config.repeats, "traversal": config.repeats,
             "normal_window": 1 + config.repeats,
             "resolution": len(config.blast_radii) * config.crater_seeds,
             "settle": config.repeats, "substeps": config.repeats, "kernels": config.repeats,
             "crater": config.repeats}
    return sum(count[k] for k in keys)


def warm_up() -> None:
    """Run every code path once, untimed: a compiled kernel path compiles (or loads its
    cache) on first use, which is start-up cost, not the cost of a setting."""
    from pixel_terrain.engine import Sandbox
    from pixel_terrain.systems.collision_endpoint import endpoint_plugin
    from benchmarks.tradeoffs.common import sandbox_accepts
    variants: list[dict] = [{}, {"plugins": [endpoint_plugin]}]
    for name, values in (("integrator", ("exact", "euler")), ("traversal", ("corner-safe", "bresenham")),
                         ("normal_window", ("round", "square")), ("settle", (True, False)),
                         ("kernels", ("vector", "compiled")), ("crater", ("hardness", "chance")),
                         ("debris", ("ejecta", "radial"))):
        variants += [{name: v} for v in values if sandbox_accepts(**{name: v})]
    for options in variants:
        with Sandbox(96, 64, seed=1, **options) as sb:
            sb.paint_rect(0, 40, 96, 24, "dirt")
            sb.paint_rect(60, 10, 1, 30, "metal")
            sb.explode(30.0, 40.0, 8.0)
            sb.spray(20.0, 10.0, 400.0, 50.0, 40, "sand", spread=0.5)
            sb.step(20)
            sb.advance(0.05)


def kernel_path() -> str:
    """The kernel path a default Sandbox runs in this build and environment."""
    from pixel_terrain.engine import Sandbox
    with Sandbox(8, 8) as sb:
        return sb.kernels.name


def build(config: Config, keys: tuple[str, ...] = KNOB_KEYS, progress: Progress | None = None) -> list[Knob]:
    """Measure the knobs named by ``keys`` and mark their Pareto frontiers."""
    own = progress is None
    progress = progress or Progress(tasks(config, keys), quiet=True)
    knobs = []
    progress.describe("warm-up")
    warm_up()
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
