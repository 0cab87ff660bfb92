"""What every knob module shares: measurements with their spread, the result records,
option detection, interleaved timing, and the noise-aware Pareto frontier.

A knob module exposes ``KEY``, ``TITLE``, ``settings(config)`` (the Sandbox options of
each setting, timed on the shared suite by :mod:`.suite`) and ``measure(config, progress,
costs) -> Knob``.  Each :class:`Point` is one setting: its errors (lower is better)
against an exact or converged reference, each a :class:`Measure` over at least five
seeds or throw sets, and its cost, a :class:`Measure` over at least five interleaved
repeats of the same work.  A setting whose option the installed engine does not accept
is not measured: it is listed in ``Knob.missing`` with the note "option not available in
this build", and the report says so.

Noise: a measure's spread is its interquartile range (for a jackknifed error, the
estimate ± one jackknife standard error).  One setting *beats* another on a metric only
when its upper bound is below the other's lower bound; a point is *dominated* only when
another beats it on one metric and is beaten by it on none (:func:`mark_pareto`).  The
recommendations (:mod:`.advice`) use the same rule, so no pick rests on a difference
inside the noise.
"""

from __future__ import annotations

import gc
import inspect
import math
import time
from dataclasses import dataclass, field
from typing import Any
from collections.abc import Callable, Iterable, Sequence

import numpy as np

from pixel_terrain.engine import Sandbox

NOT_AVAILABLE = "option not available in this build"
MARGIN = 0.25       # a timing is cheaper only by at least this much in its best round (at 0.20 the
#                     huge world's dt 1/30 against 1/60, 20.1 % apart, flipped from run to run)
ROUND_OFF = 1e-9    # errors closer than this (px, degrees, fractions) are equal


# ------------------------------------------------------------------ measures
class Measure:
    """Samples of one metric (errors over seeds, or timings over repeats) and their spread:
    the interquartile range, or explicit bounds (a jackknife interval)."""

    @classmethod
    def exact(cls, value: float) -> Measure:
        return cls([float(value)])

    @classmethod
    def jackknife(cls, full: float, leave_one_out: Sequence[float]) -> Measure:
        """``full`` ± the jackknife standard error of the ``leave_one_out`` estimates."""
        values = np.asarray(leave_one_out, dtype=np.float64)
        n = len(values)
        se = float(math.sqrt((n - 1) / n * np.sum((values - values.mean()) ** 2))) if n > 1 else 0.0
        return cls([float(v) for v in values], lower=full - se, upper=full + se, _centre=full)

    def __init__(self, samples: Sequence[float], lower: float | None = None, upper: float | None = None,
                 _centre: float | None = None, rounds: bool = False) -> None:
        self.samples = [float(s) for s in samples]
        if not self.samples:
            raise ValueError("a measure needs at least one sample")
        self.lower, self.upper = lower, upper
        self._centre = _centre
        self.rounds = rounds      # sample k of every such measure is from timing round k

    @classmethod
    def timings(cls, samples: Sequence[float]) -> Measure:
        """Costs from interleaved rounds: sample k of each setting shares round k's load."""
        return cls(samples, rounds=True)

    @property
    def median(self) -> float:
        return float(self._centre) if self._centre is not None else float(np.median(self.samples))

    @property
    def low(self) -> float:
        return float(self.lower) if self.lower is not None else float(np.percentile(self.samples, 25))

    @property
    def high(self) -> float:
        return float(self.upper) if self.upper is not None else float(np.percentile(self.samples, 75))

    @property
    def spread(self) -> float:
        """(high − low) / median: how much the seeds or repeats disagreed."""
        return (self.high - self.low) / abs(self.median) if self.median else 0.0

    def beats(self, other: Measure) -> bool:
        """Lower beyond the spread.  Two timings: at least ``MARGIN`` cheaper in their best
        round (the least-loaded one; on a shared 2-core machine a run's CPU time is
        bimodal, a sibling hyperthread's load nearly doubling it) and cheaper in the median
        round.  Anything else (errors): a gap between the two intervals that no seed or
        repeat closed."""
        if self.rounds and other.rounds and len(self.samples) >= 2 and len(other.samples) >= 2:
            return min(self.samples) <= (1.0 - MARGIN) * min(other.samples) and self.median < other.median
        # Below ROUND_OFF apart (1e-14 px against 3e-14 px) is the same error.
        return self.high < other.low and other.low - self.high > ROUND_OFF * max(1.0, abs(other.low))

    def __repr__(self) -> str:
        return f"Measure({self.median:g} [{self.low:g}–{self.high:g}], n={len(self.samples)})"


def close(a: float, b: float) -> bool:
    """Equal to within round-off: thresholds compare with this, never with ``==``."""
    return abs(a - b) <= 1e-9 * max(1.0, abs(a), abs(b))


def at_most(value: float, limit: float) -> bool:
    """``value <= limit`` that a last-digit round-off (0.5000000000000007) does not flip."""
    return value < limit or close(value, limit)


# ------------------------------------------------------------------ records
Cost = Measure      # a cost is a Measure of timings in the knob's unit


@dataclass
class Point:
    """One setting of one knob."""

    label: str                      # short, for the chart ("exact 1/60")
    setting: str                    # for the table ("integrator='exact', dt=1/60 s")
    error: Measure                  # the knob's primary metric (lower is better)
    cost: Measure                   # the suite's cost on the default kernel path
    extra: dict[str, Any] = field(default_factory=dict)      # further metrics (floats or Measures)
    objectives: tuple[str, ...] = ()  # names in ``extra`` that also count for dominance
    path_costs: dict[str, Measure] = field(default_factory=dict)   # the suite's cost on every path
    scene_costs: dict[str, Measure] = field(default_factory=dict)  # per suite scene, default path
    imbalance: int | None = 0      # max |ledger imbalance| of its Sandbox runs; None: no Sandbox
    default: bool = False          # the shipped default setting
    dominated: bool = False        # filled by :func:`mark_pareto`
    series: str = ""               # chart: points of one series are joined by a line
    note: str = ""
    options: dict[str, Any] = field(default_factory=dict)   # the Sandbox options it stands for

    @property
    def option_key(self) -> tuple:
        return tuple(sorted((k, repr(v)) for k, v in self.options.items())) or (self.setting,)

    def metric(self, name: str) -> Measure:
        value = self.extra[name]
        return value if isinstance(value, Measure) else Measure.exact(value)

    def metrics(self) -> list[Measure]:
        """Every metric that counts for dominance: the errors, then the cost."""
        return [self.error] + [self.metric(n) for n in self.objectives] + [self.cost]


@dataclass
class Knob:
    """Everything measured for one knob."""

    key: str
    title: str
    scene: str                      # the named scene of the errors and its size
    error_name: str                 # what ``Point.error`` measures
    cost_unit: str = "CPU ms per simulated second of the suite"
    points: list[Point] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)    # settings not measured, and why
    notes: list[str] = field(default_factory=list)
    extra_names: list[str] = field(default_factory=list)
    reference: str = ""             # what the error is measured against
    floor: float | None = None     # a noise floor of the error metric, if any
    floor_name: str = ""
    log_error: bool = True
    pareto_by_series: bool = False  # True: each series is its own scene (its own frontier)
    convergence: list[Convergence] = field(default_factory=list)
    huge_scene: str = ""           # the suite scene whose cost the "huge worlds" picks use

    @property
    def measured(self) -> bool:
        return bool(self.points)

    def frontier(self) -> list[Point]:
        return sorted((p for p in self.points if not p.dominated), key=lambda p: p.cost.median)

    def default_point(self) -> Point | None:
        return next((p for p in self.points if p.default), None)


@dataclass
class Convergence:
    """Error against dt for one metric and one integrator, with the observed order."""

    metric: str
    series: str
    dts: list[float]
    errors: list[float]
    note: str = ""

    @property
    def order(self) -> float | None:
        """The least-squares slope of log error on log dt over the errors above round-off."""
        pairs = [(d, e) for d, e in zip(self.dts, self.errors) if e > 1e-8 and math.isfinite(e)]
        if len(pairs) < 2 or len(pairs) < len(self.dts):
            return None
        x = np.log([d for d, _ in pairs])
        y = np.log([e for _, e in pairs])
        if np.ptp(x) == 0:
            return None
        return float(np.polyfit(x, y, 1)[0])


# ------------------------------------------------------------------ options
def sandbox_accepts(**options: Any) -> bool:
    """Whether this build's ``Sandbox`` takes ``options`` (an unknown keyword or an
    unknown value is a TypeError or ValueError there; a kernel path whose compiler is
    not installed, an ImportError or RuntimeError)."""
    try:
        with Sandbox(8, 8, **options):
            return True
    except (TypeError, ValueError, ImportError, RuntimeError):
        return False


def shipped_default(name: str) -> Any:
    """The default of ``Sandbox(name=...)`` in this build, or None if there is none."""
    parameter = inspect.signature(Sandbox.__init__).parameters.get(name)
    if parameter is None or parameter.default is inspect.Parameter.empty:
        return None
    return parameter.default


def is_default(options: dict[str, Any]) -> bool:
    """Whether every option in ``options`` is its shipped default (``dt`` to round-off)."""
    for name, value in options.items():
        shipped = shipped_default(name)
        if isinstance(value, float) and isinstance(shipped, float):
            if not close(value, shipped):
                return False
        elif value != shipped:
            return False
    return True


# ------------------------------------------------------------------ timing
class Progress:
    """A tqdm bar over the whole run (``total`` units), or nothing when ``quiet``."""

    def __init__(self, total: int, quiet: bool = False) -> None:
        self.bar = None
        if not quiet:
            from tqdm import tqdm
            self.bar = tqdm(total=total, unit="task", dynamic_ncols=True, leave=True)

    def describe(self, text: str) -> None:
        if self.bar is not None:
            self.bar.set_description_str(text[:48])

    def step(self, n: int = 1) -> None:
        if self.bar is not None:
            self.bar.update(n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def interleaved(runs: Sequence[Callable[[], Any]], repeats: int,
                progress: Progress | None = None, label: str = "") -> list[list[Any]]:
    """Call every run once per round for ``repeats`` rounds, each round in another order:
    the start moves by ``len(runs) / repeats`` each round, so that every run is timed
    early, midway and late in a round, and a burst of load on a shared machine falls on
    all settings alike.  Returns the samples per run."""
    samples: list[list[Any]] = [[] for _ in runs]
    count = len(runs)
    stride = max(1, count // max(repeats, 1))
    for round_ in range(repeats):
        if progress is not None:
            progress.describe(f"{label} {round_ + 1}/{repeats}")
        gc.collect()
        for k in range(count):
            i = (k + round_ * stride) % count
            # The young generations only (a full collection costs more than a run; one
            # per round): as timeit does, no collection runs inside a timing.
            gc.collect(1)
            gc.disable()
            try:
                samples[i].append(runs[i]())
            finally:
                gc.enable()
        if progress is not None:
            progress.step()
    return samples


def timed(fn: Callable[[], Any]) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


# ------------------------------------------------------------------ Pareto
def mark_knob(knob: Knob) -> None:
    """Mark the dominated points of ``knob`` (per series when each series is a scene)."""
    if knob.pareto_by_series:
        for series in {p.series for p in knob.points}:
            mark_pareto(p for p in knob.points if p.series == series)
    else:
        mark_pareto(knob.points)


def dominates(q: Point, p: Point) -> bool:
    """``q`` beats ``p`` beyond the spread on some metric and ``p`` beats ``q`` on none."""
    pairs = list(zip(q.metrics(), p.metrics()))
    return any(a.beats(b) for a, b in pairs) and not any(b.beats(a) for a, b in pairs)


def mark_pareto(points: Iterable[Point]) -> None:
    """Mark every point that another dominates beyond the noise (:func:`dominates`)."""
    points = list(points)
    for p in points:
        p.dominated = any(dominates(q, p) for q in points if q is not p)


# ------------------------------------------------------------------ formatting
def fmt(value: Any, digits: int = 3) -> str:
    """A number as the report prints it (and as the README quotes it)."""
    if isinstance(value, Measure):
        value = value.median
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "—"
    if value == 0:
        return "0"
    if isinstance(value, float) and math.isinf(value):
        return "∞"
    if isinstance(value, int) or (isinstance(value, float) and value.is_integer() and abs(value) < 1e15
                                  and abs(value) >= 10):
        return f"{int(value):,}"
    magnitude = abs(value)
    if magnitude >= 1000:
        return f"{value:,.0f}"
    if magnitude >= 1:
        return f"{value:.{max(digits - 1 - int(math.log10(magnitude)), 0)}f}"
    return f"{value:.{digits}g}"


def fmt_measure(m: Any) -> str:
    """``median [low–high]`` of a measure (a plain number as itself)."""
    if not isinstance(m, Measure):
        return fmt(m)
    if len(m.samples) == 1 and m.lower is None:
        return fmt(m.median)
    if close(m.low, m.high):
        return f"{fmt(m.median)} [±0]"
    return f"{fmt(m.median)} [{fmt(m.low)}–{fmt(m.high)}]"


fmt_cost = fmt_measure


def dt_label(dt: float) -> str:
    if close(dt, 1.0):
        return "1"
    inverse = 1.0 / dt
    return f"1/{round(inverse)}" if abs(inverse - round(inverse)) < 1e-9 else f"{dt:g}"


def short_unit(unit: str) -> str:
    """A cost unit without its scene."""
    if unit.startswith("CPU ms per simulated second"):
        return "CPU ms / sim s"
    if unit.startswith("ms per frame"):
        return "ms / frame"
    return unit
