"""Knob: ``Sandbox(kernels=...)``: every kernel path this build has (``engine.kernels.
paths.KERNELS``; a path added there joins by itself), and the compiled path with its
fused step turned off (``suite.PER_PHASE_PATH``: ``sb.kernels.fuses = False``).

Scene: the whole shared suite (:mod:`.suite`) at the shipped defaults.  The paths are
the same rules, so the error is the fraction of suite scenes whose state hash after
the run differs from the first path's (0 = bit-identical, as the tests require).  A
compiled path's first run (compiling or loading its cache) is not timed: it is a
one-off start-up cost.

Cost: the suite in CPU ms per simulated second on that path.
"""

from __future__ import annotations

from benchmarks.tradeoffs.common import NOT_AVAILABLE, Knob, Measure, Point, Progress, sandbox_accepts
from benchmarks.tradeoffs.config import Config
from benchmarks.tradeoffs.suite import PER_PHASE_PATH, SuiteCosts, option_key

from pixel_terrain.engine.kernels.paths import KERNELS

KEY = "kernels"
TITLE = "kernels"


def settings(config: Config) -> list[dict]:
    return [{}]


def measure(config: Config, progress: Progress, costs: SuiteCosts) -> Knob:
    knob = Knob(
        key=KEY, title=TITLE,
        scene="the shared suite at the shipped defaults",
        error_name="suite scenes whose state hash differs (fraction)",
        reference=f"the {costs.paths[0]} path's state hashes", log_error=False,
        extra_names=[f"{s} (CPU ms / sim s)" for s in costs.scenes], huge_scene=costs.scenes[-1])
    for name in KERNELS:
        if name != "auto" and not sandbox_accepts(kernels=name):
            knob.missing.append(f"kernels={name!r}: {NOT_AVAILABLE}")
    hashes = costs.hashes[option_key({})]
    first = hashes[costs.paths[0]]
    for path, measured in costs.by_path({}).items():
        differs = sum(hashes[path][s] != first[s] for s in costs.scenes) / len(costs.scenes)
        per_scene = {f"{s} (CPU ms / sim s)": costs.scene({}, s, path) for s in costs.scenes}
        setting = "kernels='compiled', sb.kernels.fuses=False" if path == PER_PHASE_PATH else f"kernels={path!r}"
        knob.points.append(Point(
            label=path, setting=setting, error=Measure.exact(differs), cost=measured,
            series="kernels", extra=per_scene, path_costs={path: measured},
            scene_costs={s: costs.scene({}, s, path) for s in costs.scenes},
            imbalance=costs.imbalance[option_key({})], default=(path == costs.default_path),
            options={"kernels": path}))
    knob.notes.append(f"The shipped default is kernels='auto': here the {costs.default_path} path.  Every other "
                      f"knob's cost is timed on every path but the plain-Python reference "
                      f"({', '.join(p for p in costs.paths if p not in costs.fast_paths) or 'none'}), which "
                      f"runs the defaults only.")
    knob.notes.append("Every setting of every knob gave the same state hash on every path it was timed on."
                      if not costs.disagree else
                      f"**The paths disagree** under {costs.disagree} (a bug: the paths must agree bit for bit).")
    progress.step()
    return knob
