"""The recommendations table, generated from the measured knobs.

Three uses, each a rule per knob applied to that run's numbers (never hand-picked):

* **60 fps game** -- the cheapest setting whose errors are within the knob's game
  tolerance (below), costed on the suite;
* **replays and tests** -- the most accurate setting that costs at most
  ``REPLAY_BUDGET`` (1.75) × the game pick;
* **huge worlds** -- the cheapest setting within the knob's looser tolerance, costed on
  the suite's largest world.

"Cheapest" and "most accurate" use the Pareto rule of :mod:`.common`: a setting is
cheaper (or more accurate) than another only beyond both spreads, so the candidates are
every setting that nothing beats beyond the noise; among them the shipped default
wins, then the setting nearest it in the knob's order, then the lower median error.  Tolerances compare
with :func:`.common.at_most` (never ``==`` on floats) and stand well clear of the
values measured, so a quick run and a full run pick the same (a test holds them to it).
Settings that stand for one option at several scenes (destruction resolution at two
blast radii) are judged together: the rule must hold in every scene.
"""

from __future__ import annotations

from dataclasses import dataclass
from collections.abc import Callable, Sequence

from benchmarks.tradeoffs.common import Knob, Measure, Point, at_most, fmt, fmt_measure, shipped_default, short_unit

USES = ("60 fps game", "replays and tests", "huge worlds")
# Median against median.  A halved dt costs 1.3-1.5x on the suite, a quartered one 1.9-2.6x
# (the suite's per-run work, its blasts, does not grow with the steps): the one is
# affordable and the other not in the quick run and the full run alike.
REPLAY_BUDGET = 1.75

Rule = Callable[[Point], bool]


def _metric(p: Point, name: str) -> float:
    value = p.extra.get(name)
    if value is None:
        return 0.0
    return value.median if isinstance(value, Measure) else float(value)


def _within_floor(k: float) -> Rule:
    return lambda p: at_most(p.error.median, k * _metric(p, "noise floor (px)"))


# knob key -> (game rule, its text, huge-world rule, its text)
RULES: dict[str, tuple[Rule, str, Rule, str]] = {
    "integrator": (
        lambda p: at_most(_metric(p, "landing error (px)"), 1.0) and at_most(_metric(p, "energy gain"), 0.01)
        and at_most(_metric(p, "energy loss"), 0.2) and at_most(p.options.get("dt", 1.0), 1 / 60),
        "a step per 1/60 s frame at least, landing within 1 px, bounces gain ≤ 1 % and lose ≤ 20 % in 6 s",
        lambda p: at_most(_metric(p, "landing error (px)"), 2.0) and at_most(_metric(p, "energy gain"), 0.01)
        and at_most(_metric(p, "energy loss"), 0.5),
        "landing within 2 px, bounces gain ≤ 1 % and lose ≤ 50 % in 6 s"),
    "traversal": (
        lambda p: at_most(p.error.high, 0.001), "at most 0.1 % leaks through a 1-px diagonal wall",
        lambda p: at_most(p.error.high, 0.001), "at most 0.1 % leaks through a 1-px diagonal wall"),
    "normal_window": (
        lambda p: at_most(p.error.median, 5.0), "mean angle error ≤ 5°",
        lambda p: at_most(p.error.median, 8.0), "mean angle error ≤ 8°"),
    "resolution": (
        _within_floor(1.2), "profile within 1.2× the seed-noise floor at both blast radii",
        _within_floor(1.2), "profile within 1.2× the seed-noise floor at both blast radii"),
    "settle": (
        lambda p: at_most(p.error.median, 10.0), "heap slope within 10° of the grid's slope",
        lambda p: at_most(p.error.median, 10.0), "heap slope within 10° of the grid's slope"),
    "substeps": (
        lambda p: at_most(_metric(p, "dropped at 30 fps frames"), 0.01) and at_most(p.cost.median, 100.0),
        "nothing dropped at 30 fps frames; overloaded frames within 100 ms",
        lambda p: at_most(p.error.median, 0.6) and at_most(p.cost.median, 250.0),
        "under overload at most 60 % dropped, frames within 250 ms"),
    "kernels": (
        lambda p: at_most(p.error.median, 0.0), "bit-identical to the other paths",
        lambda p: at_most(p.error.median, 0.0), "bit-identical to the other paths"),
    "crater": (
        lambda p: at_most(p.error.median, 0.4), "at least 60 % of a crater still open after the debris lands",
        lambda p: at_most(p.error.median, 0.4), "at least 60 % of a crater still open after the debris lands"),
}


@dataclass
class Pick:
    use: str
    knob: Knob
    points: list[Point]          # one per scene of the chosen option
    rule: str

    @property
    def setting(self) -> str:
        return ", ".join(f"{k}={_value(v)}" for k, v in self.points[0].options.items()) or self.points[0].setting

    @property
    def error(self) -> str:
        return " / ".join(fmt_measure(p.error) for p in self.points)

    @property
    def cost(self) -> str:
        measure = _cost(self.points, self.knob, self.use == "huge worlds")
        unit = short_unit(self.knob.cost_unit)
        if self.use == "huge worlds" and self.knob.huge_scene:
            unit += f" ({self.knob.huge_scene})"
        return f"{fmt(measure.median)} {unit}"


def _value(v: object) -> str:
    if isinstance(v, float) and 0 < v < 1:
        inverse = 1 / v
        if abs(inverse - round(inverse)) < 1e-9:
            return f"1/{round(inverse)}"
    return repr(v) if isinstance(v, str) else str(v)


def _groups(knob: Knob) -> list[list[Point]]:
    groups: dict[tuple, list[Point]] = {}
    for p in knob.points:
        groups.setdefault(p.option_key, []).append(p)
    return list(groups.values())


def _cost(group: Sequence[Point], knob: Knob, huge: bool = False) -> Measure:
    """The group's cost: the suite (every point of a group shares it), or its huge world."""
    p = group[0]
    if huge and knob.huge_scene and knob.huge_scene in p.scene_costs:
        return p.scene_costs[knob.huge_scene]
    return p.cost


def _error(group: Sequence[Point]) -> Measure:
    """The group's error: its worst scene's."""
    return max((p.error for p in group), key=lambda m: m.median)


def _holds(group: Sequence[Point], rule: Rule) -> bool:
    return all(rule(p) for p in group)


def _best(groups: list[list[Point]], key: Callable[[list[Point]], Measure],
          tie: Callable[[list[Point]], tuple]) -> list[Point]:
    """Among ``groups``, those that no other beats on ``key`` beyond the spread; of them,
    the first by ``tie``."""
    measures = [key(g) for g in groups]
    candidates = [g for g, m in zip(groups, measures) if not any(o.beats(m) for o in measures)]
    return min(candidates, key=tie)


def _tie(knob: Knob, huge: bool = False) -> Callable[[list[Point]], tuple]:
    """A tie (nothing beats it beyond the noise) goes to the shipped default, then to the
    setting nearest it in the knob's order (the smallest change from the default: a near
    tie of medians never decides), then to the lower median error."""
    groups = _groups(knob)
    default = next((i for i, g in enumerate(groups) if any(p.default for p in g)), 0)
    index = {id(g[0]): i for i, g in enumerate(groups)}
    return lambda g: (not any(p.default for p in g), abs(index.get(id(g[0]), 0) - default), _error(g).median,
                      _cost(g, knob, huge).median)


def pick(knob: Knob, use: str) -> Pick | None:
    if not knob.points or knob.key not in RULES:
        return None
    game_rule, game_text, huge_rule, huge_text = RULES[knob.key]
    groups = _groups(knob)
    game = _cheapest(groups, game_rule, knob)
    if use == "60 fps game":
        return Pick(use, knob, game, game_text if _holds(game, game_rule) else
                    f"nothing meets “{game_text}”: the most accurate")
    if use == "huge worlds":
        chosen = _cheapest(groups, huge_rule, knob, huge=True)
        return Pick(use, knob, chosen, huge_text if _holds(chosen, huge_rule) else
                    f"nothing meets “{huge_text}”: the most accurate")
    budget = _cost(game, knob).median * REPLAY_BUDGET
    affordable = [g for g in groups if at_most(_cost(g, knob).median, budget)]
    chosen = _best(affordable, _error, _tie(knob))
    return Pick(use, knob, chosen, f"the most accurate at ≤ {REPLAY_BUDGET:g}× the 60 fps pick's cost")


def _cheapest(groups: list[list[Point]], rule: Rule, knob: Knob, huge: bool = False) -> list[Point]:
    """The cheapest group meeting ``rule`` beyond the noise (ties: the default, then the
    lower error); none meeting it: the most accurate."""
    meeting = [g for g in groups if _holds(g, rule)]
    if not meeting:
        return _best(groups, _error, lambda g: (_error(g).median, _cost(g, knob, huge).median))
    return _best(meeting, lambda g: _cost(g, knob, huge), _tie(knob, huge))


def recommendations(knobs: Sequence[Knob]) -> list[Pick]:
    out = []
    for use in USES:
        for knob in knobs:
            chosen = pick(knob, use)
            if chosen is not None:
                out.append(chosen)
    return out


def pick_table(picks: Sequence[Pick]) -> dict[str, dict[str, str]]:
    """``{use: {knob key: setting}}``: what a quick and a full run must agree on."""
    out: dict[str, dict[str, str]] = {}
    for p in picks:
        out.setdefault(p.use, {})[p.knob.key] = p.setting
    return out


# Each Sandbox option and the knob whose 60 fps row decides it.
OPTION_KNOBS = (("integrator", "integrator"), ("dt", "integrator"), ("contact", "integrator"),
                ("traversal", "traversal"),
                ("normal_window", "normal_window"), ("normal_radius", "normal_window"),
                ("destruction_resolution", "resolution"), ("settle", "settle"), ("settle_rate", "settle"),
                ("max_steps_per_advance", "substeps"), ("kernels", "kernels"), ("crater", "crater"),
                ("debris", "crater"))


@dataclass
class DefaultRow:
    option: str
    shipped: object
    recommended: object | None
    knob: str
    agrees: bool | None


def defaults(knobs: Sequence[Knob], picks: Sequence[Pick]) -> list[DefaultRow]:
    by_key = {p.knob.key: p for p in picks if p.use == "60 fps game"}
    rows = []
    for option, key in OPTION_KNOBS:
        shipped = shipped_default(option)
        chosen = by_key.get(key)
        recommended = chosen.points[0].options.get(option, shipped) if chosen else None
        if option == "settle_rate" and chosen is not None and "settle_rate" not in chosen.points[0].options:
            recommended = shipped if chosen.points[0].options.get("settle", True) else None
        if shipped is None and recommended is None:
            continue
        agrees = None
        if chosen is not None and shipped is not None:
            agrees = shipped == recommended or (option == "kernels" and shipped == "auto")
            if isinstance(shipped, float) and isinstance(recommended, float):
                agrees = abs(shipped - recommended) <= 1e-12
        rows.append(DefaultRow(option, shipped, recommended, key, agrees))
    return rows
