"""What every knob module shares: the result records, option detection, interleaved
timing with medians and spread, and the Pareto frontier.

A knob module exposes ``KEY``, ``TITLE`` and ``measure(config, progress) -> Knob``.
Each :class:`Point` is one setting: its error (lower is better) against an exact or
converged reference and its cost from the same run.  A setting whose option the
installed engine does not accept is not measured: it is listed in ``Knob.missing``
with the note "option not available in this build", and the report says so.
"""

from __future__ import annotations

import gc
import inspect
import math
import statistics
import time
from dataclasses import dataclass, field
from typing import Any
from collections.abc import Callable, Iterable, Sequence

from pixel_terrain.engine import Sandbox

NOT_AVAILABLE = "option not available in this build"


# ------------------------------------------------------------------ records
@dataclass
class Cost:
    """Timing samples of one setting, already in the knob's cost unit."""

    samples: list[float]

    @property
    def median(self) -> float:
        return statistics.median(self.samples)

    @property
    def low(self) -> float:
        return min(self.samples)

    @property
    def high(self) -> float:
        return max(self.samples)

    @property
    def spread(self) -> float:
        """(max − min) / median: how much the repeats disagreed."""
        return (self.high - self.low) / self.median if self.median > 0 else 0.0


@dataclass
class Point:
    """One setting of one knob."""

    label: str                      # short, for the chart ("exact 1/60")
    setting: str                    # for the table ("integrator='exact', dt=1/60 s")
    error: float                    # the knob's primary metric (lower is better)
    cost: Cost
    extra: dict[str, float] = field(default_factory=dict)   # further metrics, by column name
    imbalance: int | None = 0      # max |ledger imbalance| of its Sandbox runs; None: no Sandbox
    default: bool = False          # the shipped default setting
    dominated: bool = False        # filled by :func:`mark_pareto`
    series: str = ""               # chart: points of one series are joined by a line
    note: str = ""
    options: dict[str, Any] = field(default_factory=dict)   # the Sandbox options it stands for

    @property
    def option_key(self) -> tuple:
        return tuple(sorted((k, repr(v)) for k, v in self.options.items())) or (self.setting,)


@dataclass
class Knob:
    """Everything measured for one knob."""

    key: str
    title: str
    scene: str                      # the named scene and its size
    error_name: str                 # what ``Point.error`` measures
    cost_unit: str                  # e.g. "ms per simulated second of 'throw field'"
    points: list[Point] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)    # settings not measured, and why
    notes: list[str] = field(default_factory=list)
    extra_names: list[str] = field(default_factory=list)
    reference: str = ""             # what the error is measured against
    floor: float | None = None     # a noise floor of the error metric, if any
    floor_name: str = ""
    log_error: bool = True
    pareto_by_series: bool = False  # True: each series is its own scene (its own frontier)

    @property
    def measured(self) -> bool:
        return bool(self.points)

    def frontier(self) -> list[Point]:
        return sorted((p for p in self.points if not p.dominated), key=lambda p: p.cost.median)

    def default_point(self) -> Point | None:
        return next((p for p in self.points if p.default), None)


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
    """Call every run once per round for ``repeats`` rounds, in an order that rotates
    each round, so that a burst of load on a shared machine falls on all settings
    alike.  Each run returns what it measured (seconds, or seconds and a hash);
    returns the samples per run."""
    samples: list[list[Any]] = [[] for _ in runs]
    count = len(runs)
    for round_ in range(repeats):
        if progress is not None:
            progress.describe(f"{label} timing {round_ + 1}/{repeats}")
        for k in range(count):
            i = (k + round_) % count
            gc.collect()
            gc.disable()          # as timeit does: a collection is not the setting's cost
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


def mark_pareto(points: Iterable[Point]) -> None:
    """Mark every point that another beats on one axis and equals or beats on the other
    (median cost, error) as dominated."""
    points = list(points)
    for p in points:
        p.dominated = any(
            (q.cost.median <= p.cost.median and q.error <= p.error)
            and (q.cost.median < p.cost.median or q.error < p.error)
            for q in points if q is not p)


# ------------------------------------------------------------------ formatting
def fmt(value: float, digits: int = 3) -> str:
    """A number as the report prints it (and as the README quotes it)."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "—"
    if value == 0:
        return "0"
    if isinstance(value, int) or (isinstance(value, float) and value.is_integer() and abs(value) < 1e15
                                  and abs(value) >= 10):
        return f"{int(value):,}"
    if math.isinf(value):
        return "∞"
    magnitude = abs(value)
    if magnitude >= 1000:
        return f"{value:,.0f}"
    if magnitude >= 1:
        return f"{value:.{max(digits - 1 - int(math.log10(magnitude)), 0)}f}"
    return f"{value:.{digits}g}"


def fmt_cost(cost: Cost) -> str:
    return f"{fmt(cost.median)} [{fmt(cost.low)}–{fmt(cost.high)}]"


def dt_label(dt: float) -> str:
    if dt == 1.0:
        return "1"
    inverse = 1.0 / dt
    return f"1/{round(inverse)}" if abs(inverse - round(inverse)) < 1e-9 else f"{dt:g}"


def short_unit(unit: str) -> str:
    """A cost unit without its scene: "ms / sim s", "µs / call @100", "ms / s of frames"."""
    if unit.startswith("ms per simulated second"):
        return "ms / sim s"
    if unit.startswith("ms per second of 1/30 s frames"):
        return "ms / s of frames"
    if unit.startswith("µs per call"):
        return "µs / call @" + unit.rsplit(" ", 1)[-1]
    return unit
