"""The Pareto chart (matplotlib, Agg): one panel per knob -- error against cost, the
frontier drawn, dominated settings hollow and grey, the shipped default ringed -- and
an overview with every knob's settings on their absolute costs."""

from __future__ import annotations

import math
from pathlib import Path
from collections.abc import Sequence

from benchmarks.tradeoffs.common import Knob

FRONTIER = "#1f77b4"
DOMINATED = "#9a9a9a"
DEFAULT = "#d62728"
SERIES_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#17becf")


def _symlog_threshold(values: Sequence[float]) -> float:
    positive = [v for v in values if v > 0]
    return min(positive) / 2 if positive else 1.0


def _panel(ax, knob: Knob) -> None:
    points = knob.points
    series = list(dict.fromkeys(p.series for p in points))
    colours = {s: SERIES_COLOURS[i % len(SERIES_COLOURS)] for i, s in enumerate(series)}
    costs = [p.cost.median for p in points]
    errors = [p.error for p in points]
    if max(costs) / max(min(costs), 1e-300) > 3:
        ax.set_xscale("log")
    if knob.log_error and min(errors) > 0 and max(errors) / min(errors) > 5:
        ax.set_yscale("log")
    elif min(errors) >= 0 and max(errors) > 0 and any(e == 0 for e in errors) and \
            max(errors) / _symlog_threshold(errors) > 50:
        ax.set_yscale("symlog", linthresh=_symlog_threshold(errors))
    groups = series if knob.pareto_by_series else [None]
    for group in groups:
        members = [p for p in points if group is None or p.series == group]
        front = sorted((p for p in members if not p.dominated), key=lambda p: p.cost.median)
        if len(front) > 1:
            xs, ys = [], []
            for a, b in zip(front, front[1:]):
                xs += [a.cost.median, b.cost.median]
                ys += [a.error, a.error]
            xs.append(front[-1].cost.median)
            ys.append(front[-1].error)
            ax.plot(xs, ys, drawstyle="default", color=colours[group] if group else FRONTIER,
                    lw=1.4, alpha=0.7, zorder=1)
    for p in points:
        colour = colours[p.series]
        ax.errorbar(p.cost.median, p.error, xerr=[[p.cost.median - p.cost.low], [p.cost.high - p.cost.median]],
                    fmt="none", ecolor=colour if not p.dominated else DOMINATED, elinewidth=0.8, alpha=0.6,
                    zorder=2)
        if p.dominated:
            ax.scatter(p.cost.median, p.error, s=38, facecolors="white", edgecolors=DOMINATED,
                       linewidths=1.4, zorder=3)
        else:
            ax.scatter(p.cost.median, p.error, s=42, color=colour, zorder=3)
        if p.default:
            ax.scatter(p.cost.median, p.error, s=190, facecolors="none", edgecolors=DEFAULT, linewidths=2,
                       zorder=4)
        ax.annotate(p.label, (p.cost.median, p.error), textcoords="offset points", xytext=(5, 4),
                    fontsize=7 if not p.dominated else 6, color="#333333" if not p.dominated else DOMINATED)
    if knob.floor is not None:
        # One floor per series where each series is its own scene, else the knob's.
        floors = {s: next((p.extra.get("noise floor (px)") for p in points if p.series == s), None)
                  for s in series} if knob.pareto_by_series else {None: knob.floor}
        for s, floor in floors.items():
            if floor is None or not math.isfinite(floor):
                continue
            ax.axhline(floor, color=colours[s] if s else "#777777", ls=":", lw=1.2)
            ax.annotate("seed-noise floor" + (f" ({s})" if s else ""), (0.01, floor),
                        xycoords=("axes fraction", "data"), textcoords="offset points", xytext=(2, 3),
                        fontsize=6.5, color="#555555")
    if len(series) > 1:
        ax.legend(handles=[ax.scatter([], [], color=colours[s], s=30, label=s) for s in series],
                  fontsize=7, loc="best", frameon=False)
    ax.set_title(knob.title, fontsize=10, fontweight="bold")
    ax.set_xlabel(knob.cost_unit, fontsize=8)
    ax.set_ylabel(knob.error_name, fontsize=8)
    ax.tick_params(labelsize=7)
    _plain_minor_ticks(ax)
    ax.margins(x=0.12, y=0.12)
    ax.grid(True, which="major", color="#e6e6e6", lw=0.6)
    if knob.missing:
        ax.text(0.02, 0.02, "not measured: " + "; ".join(m.split(":")[0] for m in knob.missing)
                + "\n(option not available in this build)", transform=ax.transAxes, fontsize=6.5,
                color=DEFAULT, va="bottom")


def _plain_minor_ticks(ax) -> None:
    """Log axes spanning less than a decade label their minor ticks, which then collide."""
    from matplotlib.ticker import FuncFormatter

    def plain(value: float, _: object) -> str:
        return f"{value / 1000:g}k" if value >= 1000 else f"{value:g}"

    def two_and_five(value: float, _: object) -> str:
        if value <= 0:
            return ""
        mantissa = value / 10 ** math.floor(math.log10(value) + 1e-9)
        keep = round(mantissa) in (2, 5) and abs(mantissa - round(mantissa)) < 1e-6
        return plain(value, None) if keep else ""

    for axis, scale in ((ax.xaxis, ax.get_xscale()), (ax.yaxis, ax.get_yscale())):
        if scale == "log":
            axis.set_major_formatter(FuncFormatter(plain))
            axis.set_minor_formatter(FuncFormatter(two_and_five))


def _empty(ax, knob: Knob) -> None:
    ax.set_title(knob.title, fontsize=10, fontweight="bold")
    ax.text(0.5, 0.5, "not measured:\n" + "\n".join(knob.missing or ["nothing to measure"]),
            ha="center", va="center", fontsize=8, color=DEFAULT, transform=ax.transAxes, wrap=True)
    ax.set_xticks([])
    ax.set_yticks([])


def _overview(ax, knobs: Sequence[Knob]) -> None:
    """Every knob's settings on their absolute cost (log axis), one row per knob."""
    measured = [k for k in knobs if k.points]
    for row, knob in enumerate(measured):
        y = len(measured) - 1 - row
        for p in knob.points:
            colour = DOMINATED if p.dominated else FRONTIER
            ax.scatter(p.cost.median, y, s=30, color=colour if not p.dominated else "white",
                       edgecolors=colour, linewidths=1.2, zorder=3)
            if p.default:
                ax.scatter(p.cost.median, y, s=150, facecolors="none", edgecolors=DEFAULT, linewidths=2, zorder=4)
        low = min(p.cost.median for p in knob.points)
        high = max(p.cost.median for p in knob.points)
        ax.plot([low, high], [y, y], color="#cccccc", lw=4, zorder=1, solid_capstyle="round")
    ax.set_xscale("log")
    ax.margins(x=0.08)
    ax.set_yticks(range(len(measured)))
    ax.set_yticklabels([f"{k.title}\n({_short_unit(k.cost_unit)})" for k in reversed(measured)], fontsize=7)
    ax.set_title("overview: absolute cost of every setting", fontsize=10, fontweight="bold")
    ax.set_xlabel("cost in each row's unit (log)", fontsize=8)
    ax.tick_params(axis="x", labelsize=7)
    ax.grid(True, axis="x", color="#e6e6e6", lw=0.6)
    _plain_minor_ticks(ax)


def _short_unit(unit: str) -> str:
    return (unit.replace("ms per simulated second of the ", "ms / sim s, ")
                .replace("ms per second of 1/30 s frames of ", "ms / s of frames, ")
                .replace("µs per call of normals() at a batch of ", "µs / call, batch "))


def draw(knobs: Sequence[Knob], path: Path, title: str) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = list(knobs) + ["overview"]
    columns = 4
    rows = math.ceil(len(panels) / columns)
    fig, axes = plt.subplots(rows, columns, figsize=(5.0 * columns, 4.1 * rows), squeeze=False)
    for ax, item in zip(axes.flat, panels):
        if item == "overview":
            _overview(ax, knobs)
        elif item.points:
            _panel(ax, item)
        else:
            _empty(ax, item)
    for ax in list(axes.flat)[len(panels):]:
        ax.axis("off")
    fig.suptitle(title + "  (filled: Pareto frontier · hollow grey: dominated · red ring: shipped default · "
                 "bars: min–max of the repeats)", fontsize=11)
    # Fixed margins: tight_layout measures every tick label and takes seconds.
    fig.subplots_adjust(left=0.04, right=0.99, top=0.91, bottom=0.08, wspace=0.42, hspace=0.42)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
