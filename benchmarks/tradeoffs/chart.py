"""The chart (matplotlib, Agg): one panel per knob -- error against cost with both
spreads as error bars, the noise-aware frontier drawn, dominated settings hollow and
grey, the shipped default ringed -- a convergence panel (error against dt, log-log,
the observed order in the legend) and an overview with every knob's settings on their
absolute costs.  Labels are placed so that none overlaps another or a marker; a label
with no free place is left out (the tables name every setting)."""

from __future__ import annotations

import math
from pathlib import Path
from collections.abc import Sequence

from benchmarks.tradeoffs.common import Knob, Point, dt_label, short_unit

FRONTIER = "#1f77b4"
DOMINATED = "#9a9a9a"
DEFAULT = "#d62728"
SERIES_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#17becf")
OFFSETS = ((6, 5), (6, -11), (-6, 5), (-6, -11), (0, 10), (0, -15), (12, 0), (-12, 0), (14, 12), (-14, -16))


def _symlog_threshold(values: Sequence[float]) -> float:
    positive = [v for v in values if v > 0]
    return min(positive) / 2 if positive else 1.0


def _scales(ax, knob: Knob) -> None:
    costs = [p.cost.median for p in knob.points]
    errors = [p.error.median for p in knob.points]
    if max(costs) / max(min(costs), 1e-300) > 3:
        ax.set_xscale("log")
    if knob.log_error and min(errors) > 0 and max(errors) / min(errors) > 5:
        ax.set_yscale("log")
    elif min(errors) >= 0 and max(errors) > 0 and any(e == 0 for e in errors) and \
            max(errors) / _symlog_threshold(errors) > 50:
        ax.set_yscale("symlog", linthresh=_symlog_threshold(errors))


def _panel(ax, knob: Knob) -> list[tuple[Point, str]]:
    points = knob.points
    series = list(dict.fromkeys(p.series for p in points))
    colours = {s: SERIES_COLOURS[i % len(SERIES_COLOURS)] for i, s in enumerate(series)}
    _scales(ax, knob)
    groups = series if knob.pareto_by_series else [None]
    for group in groups:
        members = [p for p in points if group is None or p.series == group]
        front = sorted((p for p in members if not p.dominated), key=lambda p: p.cost.median)
        if len(front) > 1:
            ax.plot([p.cost.median for p in front], [p.error.median for p in front],
                    color=colours[group] if group else FRONTIER, lw=1.2, alpha=0.5, zorder=1)
    for p in points:
        colour = colours[p.series] if not p.dominated else DOMINATED
        x, y = p.cost.median, p.error.median
        ax.errorbar(x, y, xerr=[[x - p.cost.low], [p.cost.high - x]],
                    yerr=[[max(y - p.error.low, 0.0)], [max(p.error.high - y, 0.0)]],
                    fmt="none", ecolor=colour, elinewidth=0.9, capsize=2, alpha=0.8, zorder=2)
        if p.dominated:
            ax.scatter(x, y, s=34, facecolors="white", edgecolors=DOMINATED, linewidths=1.3, zorder=3)
        else:
            ax.scatter(x, y, s=38, color=colour, zorder=3)
        if p.default:
            ax.scatter(x, y, s=170, facecolors="none", edgecolors=DEFAULT, linewidths=2, zorder=4)
    if knob.floor is not None:
        floors = {s: next((p.metric("noise floor (px)").median for p in points if p.series == s), None)
                  for s in series} if knob.pareto_by_series else {None: knob.floor}
        for s, floor in floors.items():
            if floor is None or not math.isfinite(floor):
                continue
            ax.axhline(floor, color=colours[s] if s else "#777777", ls=":", lw=1.2)
    if len(series) > 1:
        handles = [ax.scatter([], [], color=colours[s], s=30, label=s) for s in series]
        if knob.floor is not None:
            handles.append(ax.plot([], [], color="#777777", ls=":", label="seed-noise floor")[0])
        ax.legend(handles=handles, fontsize=7, loc="upper right", frameon=True, framealpha=0.85)
    ax.set_title(knob.title, fontsize=10, fontweight="bold")
    ax.set_xlabel(knob.cost_unit + (" (default path)" if knob.cost_unit.endswith("suite") else ""), fontsize=8)
    ax.set_ylabel(knob.error_name, fontsize=8)
    ax.tick_params(labelsize=7)
    _plain_ticks(ax)
    ax.margins(x=0.15, y=0.15)
    ax.grid(True, which="major", color="#e6e6e6", lw=0.6)
    if knob.missing:
        ax.text(0.02, 0.02, "not measured: " + "; ".join(m.split(":")[0] for m in knob.missing)
                + "\n(option not available in this build)", transform=ax.transAxes, fontsize=6.5,
                color=DEFAULT, va="bottom")
    # Frontier and default labels first: they are the ones a reader looks for.
    order = sorted(points, key=lambda p: (p.dominated and not p.default, -p.default))
    return [(p, p.label) for p in order]


def _place_labels(fig, ax, labels: list[tuple[Point, str]], taken: list) -> None:
    """Annotate each point at the first offset whose box overlaps no other label, no
    marker and stays inside the panel; none free: no label."""
    renderer = fig.canvas.get_renderer()
    panel = ax.get_window_extent(renderer)
    markers = []
    for p, _ in labels:
        x, y = ax.transData.transform((p.cost.median, p.error.median))
        markers.append((x - 4, y - 4, x + 4, y + 4))
    for p, text in labels:
        for dx, dy in OFFSETS:
            note = ax.annotate(text, (p.cost.median, p.error.median), textcoords="offset points", xytext=(dx, dy),
                               fontsize=6.5 if not p.dominated else 6, ha="left" if dx >= 0 else "right",
                               color="#222222" if not p.dominated else "#777777", zorder=5)
            box = note.get_window_extent(renderer)
            rect = (box.x0 - 1, box.y0 - 1, box.x1 + 1, box.y1 + 1)
            inside = panel.x0 <= rect[0] and rect[2] <= panel.x1 and panel.y0 <= rect[1] and rect[3] <= panel.y1
            clash = any(_overlap(rect, other) for other in taken + markers)
            if inside and not clash:
                taken.append(rect)
                break
            note.remove()


def _overlap(a, b) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def _plain_ticks(ax) -> None:
    """Log axes spanning less than a decade label their minor ticks, which then collide."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    def plain(value: float, _: object) -> str:
        return f"{value / 1000:g}k" if value >= 1000 else f"{value:g}"

    for axis, scale in ((ax.xaxis, ax.get_xscale()), (ax.yaxis, ax.get_yscale())):
        if scale == "log":
            axis.set_major_formatter(FuncFormatter(plain))
            axis.set_minor_locator(LogLocator(subs=(2.0, 5.0)))
            axis.set_minor_formatter(FuncFormatter(plain) if _span(axis) < 1.5 else NullFormatter())


def _span(axis) -> float:
    low, high = axis.get_view_interval()
    return math.log10(max(high, 1e-300) / max(low, 1e-300)) if low > 0 else 10.0


def _empty(ax, knob: Knob) -> None:
    ax.set_title(knob.title, fontsize=10, fontweight="bold")
    ax.text(0.5, 0.5, "not measured:\n" + "\n".join(knob.missing or ["nothing to measure"]),
            ha="center", va="center", fontsize=8, color=DEFAULT, transform=ax.transAxes, wrap=True)
    ax.set_xticks([])
    ax.set_yticks([])


def _convergence(ax, knobs: Sequence[Knob], legend_ax=None) -> None:
    """Error against dt, log-log, one line per metric and integrator, order in the legend
    (in ``legend_ax``, a spare panel, when there is one: it would cover the lines)."""
    styles = {"exact": "-", "euler": "--", "exact, cell contact": "-.", "exact, impact contact": "-",
              "settle on": ":"}
    colour_of = {"flight error (px)": "#1f77b4", "bounce phase error (px)": "#d62728",
                 "landing error (px)": "#2ca02c", "energy loss": "#9467bd", "settle time to rest (s)": "#8c564b",
                 "floor bounce after 6 s (px)": "#17becf", "slope bounce after 6 s (px)": "#bcbd22"}
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullLocator

    drawn, dts, flat = 0, set(), []
    for knob in knobs:
        for c in knob.convergence:
            pairs = [(d, e) for d, e in zip(c.dts, c.errors) if e > 0 and math.isfinite(e)]
            order = c.order
            if len(pairs) < 2 or order is None:     # round-off, or no change with dt: named in the table
                flat.append(f"{c.metric.split(' (')[0]}, {c.series}")
                continue
            label = f"{c.metric.split(' (')[0]}, {c.series}: order {order:.2f}"
            ax.plot([d for d, _ in pairs], [e for _, e in pairs], styles.get(c.series, "-"), marker="o", ms=3,
                    color=colour_of.get(c.metric, "#555555"), lw=1.2, label=label)
            dts.update(d for d, _ in pairs)
            drawn += 1
    ax.set_xscale("log")
    ax.set_yscale("log")
    if dts:
        ax.xaxis.set_major_locator(FixedLocator(sorted(dts)))
        ax.xaxis.set_minor_locator(NullLocator())
        ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: dt_label(v)))
    target = legend_ax if legend_ax is not None else ax
    if flat:
        target.text(0.02, 0.02 if legend_ax is not None else 0.98,
                    "no order (round-off, or no change with dt):\n" + "\n".join(flat),
                    transform=target.transAxes, fontsize=6.5, va="bottom" if legend_ax is not None else "top",
                    color="#555555")
    ax.set_title("convergence: error against dt (log-log)", fontsize=10, fontweight="bold")
    ax.set_xlabel("dt (s)", fontsize=8)
    ax.set_ylabel("error (each metric's unit)", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.grid(True, which="major", color="#e6e6e6", lw=0.6)
    if drawn and legend_ax is not None:
        handles, labels = ax.get_legend_handles_labels()
        legend_ax.legend(handles, labels, fontsize=7, loc="upper left", frameon=False,
                         title="convergence (left): metric, series: observed order", title_fontsize=7.5)
    elif drawn:
        ax.legend(fontsize=6, loc="best", frameon=True, framealpha=0.85)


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
    ax.set_yticklabels([f"{k.key}\n({short_unit(k.cost_unit)})" for k in reversed(measured)], fontsize=7)
    ax.set_title("overview: absolute cost of every setting", fontsize=10, fontweight="bold")
    ax.set_xlabel("cost in each row's unit (log)", fontsize=8)
    ax.tick_params(axis="x", labelsize=7)
    ax.grid(True, axis="x", color="#e6e6e6", lw=0.6)
    _plain_ticks(ax)


def draw(knobs: Sequence[Knob], path: Path, title: str) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels: list = list(knobs) + ["convergence", "overview"]
    columns = 3
    rows = math.ceil(len(panels) / columns)
    fig, axes = plt.subplots(rows, columns, figsize=(6.4 * columns, 4.6 * rows), squeeze=False)
    labelled = []
    spare = list(axes.flat)[len(panels):]
    for ax in spare:
        ax.axis("off")
    for ax, item in zip(axes.flat, panels):
        if item == "overview":
            _overview(ax, knobs)
        elif item == "convergence":
            _convergence(ax, knobs, spare[0] if spare else None)
        elif item.points:
            labelled.append((ax, _panel(ax, item)))
        else:
            _empty(ax, item)
    fig.suptitle(title + "  (filled: Pareto frontier · hollow grey: dominated beyond the spread · red ring: "
                 "shipped default · bars: interquartile range of seeds and repeats)", fontsize=11)
    # Fixed margins: tight_layout measures every tick label and takes seconds.
    fig.subplots_adjust(left=0.07, right=0.98, top=0.95, bottom=0.04, wspace=0.32, hspace=0.38)
    fig.canvas.draw()
    for ax, labels in labelled:
        _place_labels(fig, ax, labels, [])
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path
