"""The shared suite of scenes: every setting of every knob is timed on the same work.

Scenes (sizes in :mod:`.config`), each run for ``suite_seconds`` of simulated time from
the same start (so a finer ``dt`` runs more steps of the same motion):

* **pour** -- sand poured from one point onto a dirt floor (a heap that settles);
* **bounce box** -- dirt pixels in a closed metal box whose walls never let anything
  stick and give back all speed (every contact a bounce, every bounce a normal);
* **blast field** -- flat dirt, three blasts at the first step and their debris;
* **slope field** -- hills of 10°–45° whose surfaces never let anything stick, pixels
  dropped on them (bounces off slopes: the normal window's work);
* **huge world S / M / L** -- the same three blasts and pour in three world sizes (what
  cost does with the world's size, and the cost the "huge worlds" picks use).

:func:`measure_suite` times each distinct set of Sandbox options on every scene and on
every kernel path, interleaved round by round; a setting's cost is the suite's total
in CPU ms per simulated second (the process's CPU time, so that other work on a shared
machine does not count as the setting's), on the default path for the Pareto chart, with
the other paths and the per-scene costs beside it.  The state hash of every run is kept: the
kernel paths must agree bit for bit.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.kernels.paths import KERNELS, kernels_for

from benchmarks.tradeoffs.common import Measure, Progress, interleaved, is_default, sandbox_accepts
from benchmarks.tradeoffs.config import Config


@dataclass(frozen=True)
class Scene:
    name: str
    size: tuple[int, int]
    build: Callable[[Sandbox], None]
    feed: Callable[[Sandbox, float, float], None] | None = None   # (sandbox, t, dt) before each step


def _pour_feed(x: float, y: float, rate: float) -> Callable[[Sandbox, float, float], None]:
    def feed(sb: Sandbox, t: float, dt: float) -> None:
        n = math.floor((t + dt) * rate) - math.floor(t * rate)
        if n > 0:
            sb.spray(x, y, 0.0, 60.0, n, "sand", spread=0.05)
    return feed


def _box(config: Config) -> Scene:
    w, h = config.box_world

    def build(sb: Sandbox) -> None:
        for x, y, bw, bh in ((0, 0, w, 4), (0, h - 4, w, 4), (0, 0, 4, h), (w - 4, 0, 4, h)):
            sb.paint_rect(x, y, bw, bh, "metal")
        solid = np.flatnonzero(sb.terrain.material != 0)
        sb.terrain.override_cells(solid, stickiness=0.0, bounciness=1.0)
        rng = np.random.default_rng(11)
        for _ in range(config.box_pixels // 10):
            x, y = rng.uniform(12, w - 12), rng.uniform(12, h - 12)
            angle = rng.uniform(0, 2 * math.pi)
            speed = rng.uniform(100, 400)
            sb.spray(x, y, speed * math.cos(angle), speed * math.sin(angle), 10, "dirt", spread=0.3)
    return Scene("bounce box", (w, h), build)


def _slopes(config: Config) -> Scene:
    w, h = config.slope_world

    def build(sb: Sandbox) -> None:
        ground = h - 20
        sb.paint_rect(0, ground, w, h - ground, "dirt")
        hills = (10.0, 20.0, 30.0, 45.0)
        span = w / len(hills)
        xs = np.arange(w) + 0.5
        rise = np.zeros(w)
        for i, angle in enumerate(hills):
            half = span / 2 - 4
            slope = math.tan(math.radians(angle))
            top = min(half * slope, h * 0.45)
            centre = span * (i + 0.5)
            inside = np.abs(xs - centre) < half
            rise[inside] = np.maximum(top - np.abs(xs[inside] - centre) * slope, 0.0)
        ys = np.arange(h)[:, None]
        hill = (ys >= ground - np.floor(rise)[None, :]) & (ys < ground)
        cells = np.flatnonzero(hill.reshape(-1))
        dirt = sb.materials["dirt"]
        # Written straight into the (empty) terrain: one call, not a rectangle per column.
        sb.terrain.write(cells, dirt.id, dirt.palette[0])
        sb.ledger.created += len(cells)
        solid = np.flatnonzero(sb.terrain.material != 0)
        sb.terrain.override_cells(solid, stickiness=0.0, bounciness=0.8)
        rng = np.random.default_rng(12)
        for _ in range(config.slope_pixels // 10):
            sb.spray(float(rng.uniform(8, w - 8)), float(rng.uniform(4, h * 0.3)), 0.0, 0.0, 10, "dirt",
                     spread=0.0)
    return Scene("slope field", (w, h), build)


def _blasts(config: Config) -> Scene:
    w, h = config.blast_world

    def build(sb: Sandbox) -> None:
        sb.paint_rect(0, h // 2, w, h - h // 2, "dirt")

    def feed(sb: Sandbox, t: float, dt: float) -> None:
        if t == 0.0:
            for i in range(3):
                sb.explode(w * (i + 0.5) / 3, h / 2, config.blast_radius)
    return Scene("blast field", (w, h), build, feed)


def _pour(config: Config) -> Scene:
    w, h = config.pour_world

    def build(sb: Sandbox) -> None:
        sb.paint_rect(0, h - 16, w, 16, "dirt")
    return Scene("pour", (w, h), build, _pour_feed(w / 2, max(h - 110.0, 4.0), config.pour_rate))


def _huge(config: Config, label: str, size: tuple[int, int]) -> Scene:
    w, h = size
    pour = _pour_feed(w / 2 + min(60.0, w / 4), 8.0, config.pour_rate)

    def build(sb: Sandbox) -> None:
        sb.paint_rect(0, h // 2, w, h - h // 2, "dirt")

    def feed(sb: Sandbox, t: float, dt: float) -> None:
        if t == 0.0:
            for x in (w / 2 - 48.0, w / 2, w / 2 + 48.0):
                sb.explode(x, h / 2, 20.0)
        pour(sb, t, dt)
    return Scene(f"huge world {label}", (w, h), build, feed)


def scenes(config: Config) -> list[Scene]:
    out = [_pour(config), _box(config), _blasts(config), _slopes(config)]
    out += [_huge(config, label, size) for label, size in zip("SML", config.huge_worlds)]
    return out


def huge_scene(config: Config) -> str:
    """The scene the "huge worlds" picks are costed on: the largest world."""
    return scenes(config)[-1].name


REFERENCE_PATH = "scalar"   # the plain-Python twins: a reference, timed at the defaults only
#: The compiled path with the fused step turned off (``sb.kernels.fuses = False``): every
#: phase its own compiled call, as when a plugin system sits between two phases; timed
#: at the defaults only, beside the fused one.
PER_PHASE_PATH = "compiled-per-phase"


def paths() -> list[str]:
    """Every kernel path this build can run (the shipped default first)."""
    names = [k for k in KERNELS if k != "auto" and sandbox_accepts(kernels=k)]
    default = default_path()
    per_phase = [PER_PHASE_PATH] if "compiled" in names else []
    return [default] + [n for n in names if n != default] + per_phase


def default_path() -> str:
    return kernels_for("auto").name


def run_scene(scene: Scene, options: dict[str, Any], seconds: float, hash_state: bool = True) -> dict:
    """One run of ``scene`` for ``seconds`` of simulated time: wall time of the steps, state
    hash (unless ``hash_state`` is false), ledger imbalance.  Building it is not timed."""
    per_phase = options.get("kernels") == PER_PHASE_PATH
    if per_phase:
        options = {**options, "kernels": "compiled"}
    with Sandbox(scene.size[0], scene.size[1], seed=21, **options) as sb:
        if per_phase:
            sb.kernels.fuses = False
        scene.build(sb)
        sb.schedule  # noqa: B018  (built outside the timing)
        dt = sb.dt
        steps = max(1, round(seconds / dt))
        start = time.process_time()
        for k in range(steps):
            if scene.feed is not None:
                scene.feed(sb, k * dt, dt)
            sb.step()
        elapsed = time.process_time() - start
        return {"seconds": elapsed, "simulated": steps * dt, "hash": sb.state_hash() if hash_state else "",
                "imbalance": abs(sb.census().imbalance)}


def option_key(options: dict[str, Any]) -> tuple:
    """The options that differ from the shipped defaults: settings that are the defaults
    (``dt=1/60``, ``integrator='exact'``, ...) are one run."""
    return tuple(sorted((k, repr(v)) for k, v in options.items() if k == "kernels" or not is_default({k: v})))


@dataclass
class SuiteCosts:
    """The suite's timings: ``costs[key][path][scene]`` in CPU ms per simulated second."""

    scenes: list[str]
    paths: list[str]                 # every path timed (the reference on the defaults only)
    fast_paths: list[str]            # the paths every setting is timed on
    default_path: str
    costs: dict[tuple, dict[str, dict[str, Measure]]]
    hashes: dict[tuple, dict[str, dict[str, str]]]
    imbalance: dict[tuple, int]
    disagree: list[dict[str, Any]]   # option sets on which the kernel paths' hashes differ (none expected)

    def total(self, options: dict[str, Any], path: str | None = None) -> Measure:
        """The whole suite's cost (repeat by repeat, summed over scenes)."""
        per_scene = self.costs[option_key(options)][path or self.default_path]
        n = min(len(m.samples) for m in per_scene.values())
        return Measure.timings([sum(m.samples[k] for m in per_scene.values()) for k in range(n)])

    def scene(self, options: dict[str, Any], scene: str, path: str | None = None) -> Measure:
        return self.costs[option_key(options)][path or self.default_path][scene]

    def by_path(self, options: dict[str, Any]) -> dict[str, Measure]:
        timed = self.costs[option_key(options)]
        return {p: self.total(options, p) for p in self.paths if p in timed}

    def by_scene(self, options: dict[str, Any]) -> dict[str, Measure]:
        return dict(self.costs[option_key(options)][self.default_path])

    def paths_agree(self, options: dict[str, Any]) -> bool:
        found = self.hashes[option_key(options)]
        return all(found[p] == found[self.paths[0]] for p in found)


def measure_suite(option_sets: list[dict[str, Any]], config: Config, progress: Progress | None = None,
                  kernel_paths: list[str] | None = None) -> SuiteCosts:
    """Time every distinct option set on every scene and kernel path, ``config.repeats``
    interleaved rounds (the order rotates each round)."""
    unique: dict[tuple, dict[str, Any]] = {}
    for options in option_sets:
        unique.setdefault(option_key(options), dict(options))
    suite = scenes(config)
    chosen = kernel_paths or paths()
    fast = [p for p in chosen if p not in (REFERENCE_PATH, PER_PHASE_PATH)] or chosen
    defaults = option_key({})
    jobs = [(key, path) for key in unique for path in (chosen if key == defaults else fast)]

    def job(key: tuple, path: str) -> Callable[[], dict]:
        calls = [0]

        def run() -> dict:
            # The state hash of the first and the last round: the paths agree, the runs repeat.
            hashing = calls[0] in (0, config.repeats - 1)
            calls[0] += 1
            return {s.name: run_scene(s, {**unique[key], "kernels": path}, config.suite_seconds, hashing)
                    for s in suite}
        return run

    samples = interleaved([job(k, p) for k, p in jobs], config.repeats, progress, "suite")
    costs: dict[tuple, dict[str, dict[str, Measure]]] = {}
    hashes: dict[tuple, dict[str, dict[str, str]]] = {}
    imbalance: dict[tuple, int] = {}
    for (key, path), runs in zip(jobs, samples):
        per_scene = {}
        for s in suite:
            found = {r[s.name]["hash"] for r in runs if r[s.name]["hash"]}
            if len(found) != 1:
                raise AssertionError(f"suite scene {s.name!r} is not deterministic under {unique[key]}")
            per_scene[s.name] = Measure.timings([1e3 * r[s.name]["seconds"] / r[s.name]["simulated"] for r in runs])
        costs.setdefault(key, {})[path] = per_scene
        hashes.setdefault(key, {})[path] = {s.name: runs[0][s.name]["hash"] for s in suite}
        imbalance[key] = max(imbalance.get(key, 0), max(r[s.name]["imbalance"] for r in runs for s in suite))
    disagree = [unique[key] for key, found in hashes.items() if len({tuple(h.items()) for h in found.values()}) != 1]
    return SuiteCosts([s.name for s in suite], chosen, fast, default_path(), costs, hashes, imbalance, disagree)


def tasks(config: Config) -> int:
    return config.repeats
