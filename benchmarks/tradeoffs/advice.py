"""The recommendations table, generated from the measured knobs.

Three uses, each a rule per knob applied to that run's numbers (never hand-picked):

* **60 fps game** -- the cheapest setting whose error is within the knob's game
  tolerance (below); costs within 10 % of the cheapest count as equal, and such a
  tie goes to the shipped default;
* **replays and tests** -- the most accurate setting that costs at most twice the
  game pick (errors within 5 % of the least count as equal: the shipped default wins
  such a tie, else the cheaper);
* **huge worlds** -- the cheapest setting within the knob's looser tolerance (cost is
  what grows with the world).

Settings that stand for one option at several scenes (destruction resolution at two
blast radii) are judged together: the rule must hold in every scene, costs add up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from collections.abc import Callable, Sequence

from benchmarks.tradeoffs.common import Knob, Point, fmt, short_unit, shipped_default

USES = ("60 fps game", "replays and tests", "huge worlds")

Rule = Callable[[Point, Knob], bool]


def _floor_times(k: float) -> Rule:
    return lambda p, knob: p.error <= k * p.extra.get("noise floor (px)", math.inf)


# knob key -> (game rule, its text, huge-world rule, its text)
RULES: dict[str, tuple[Rule, str, Rule, str]] = {
    "integrator": (
        lambda p, k: p.error <= 1.0 and (p.extra.get("bounce energy gain") or 0.0) <= 0.01
        and p.options.get("dt", 0.0) <= 1 / 60 + 1e-12,
        "a step per 1/60 s frame at least, landing within 1 px, bounces gain ≤ 1 % energy",
        lambda p, k: p.error <= 2.0 and (p.extra.get("bounce energy gain") or 0.0) <= 0.01,
        "landing within 2 px, bounces gain ≤ 1 % energy"),
    "traversal": (
        lambda p, k: p.error == 0, "nothing leaks through a 1-px diagonal wall",
        lambda p, k: p.error == 0, "nothing leaks through a 1-px diagonal wall"),
    "normal_window": (
        lambda p, k: p.error <= 5.0, "mean angle error ≤ 5°",
        lambda p, k: p.error <= 8.0, "mean angle error ≤ 8°"),
    "resolution": (
        _floor_times(1.5), "profile within 1.5× the seed-noise floor at both blast radii",
        _floor_times(3.0), "profile within 3× the seed-noise floor at both blast radii"),
    "settle": (
        lambda p, k: p.error <= 10.0, "heap slope within 10° of the repose angle",
        lambda p, k: p.error <= 10.0, "heap slope within 10° of the repose angle"),
    "substeps": (
        lambda p, k: p.error == 0, "no simulated time dropped at 30 fps frames",
        lambda p, k: p.error <= 0.5, "at most half the frame time dropped under load"),
    "kernels": (
        lambda p, k: p.error == 0, "bit-identical to the vector kernel",
        lambda p, k: p.error == 0, "bit-identical to the vector kernel"),
    "crater": (
        lambda p, k: p.error <= 0.4, "at least 60 % of a crater still open after the debris lands",
        lambda p, k: p.error <= 0.4, "at least 60 % of a crater still open after the debris lands"),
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
        return " / ".join(fmt(p.error) for p in self.points)

    @property
    def cost(self) -> str:
        return " / ".join(fmt(p.cost.median) for p in self.points) + " " + short_unit(self.knob.cost_unit)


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


def _cost(group: Sequence[Point]) -> float:
    return sum(p.cost.median for p in group)


def _worst(group: Sequence[Point]) -> float:
    return max(p.error for p in group)


def pick(knob: Knob, use: str) -> Pick | None:
    if not knob.points or knob.key not in RULES:
        return None
    game_rule, game_text, huge_rule, huge_text = RULES[knob.key]
    groups = _groups(knob)
    game = _cheapest(groups, game_rule, knob)
    if use == "60 fps game":
        return Pick(use, knob, game, game_text if _holds(game, game_rule, knob) else
                    f"nothing meets “{game_text}”: the most accurate")
    if use == "huge worlds":
        chosen = _cheapest(groups, huge_rule, knob)
        return Pick(use, knob, chosen, huge_text if _holds(chosen, huge_rule, knob) else
                    f"nothing meets “{huge_text}”: the most accurate")
    budget = 2.0 * _cost(game)
    affordable = [g for g in groups if _cost(g) <= budget * (1 + 1e-9)]
    least = min(_worst(g) for g in affordable)
    tied = [g for g in affordable if _worst(g) <= least * (1 + ERROR_TIE) + 1e-12]
    chosen = min(tied, key=lambda g: (not any(p.default for p in g), _cost(g)))
    return Pick(use, knob, chosen, "the most accurate at ≤ 2× the 60 fps pick's cost")


def _holds(group: Sequence[Point], rule: Rule, knob: Knob) -> bool:
    return all(rule(p, knob) for p in group)


TIE = 0.10         # costs within 10 % of the cheapest count as equal (the machine's noise)
ERROR_TIE = 0.05   # errors within 5 % of the least count as equal


def _cheapest(groups: list[list[Point]], rule: Rule, knob: Knob) -> list[Point]:
    """The cheapest group meeting ``rule`` (a tie within ``TIE`` goes to the shipped
    default, then to the lowest error); none meeting it: the most accurate."""
    meeting = [g for g in groups if _holds(g, rule, knob)]
    if not meeting:
        return min(groups, key=lambda g: (_worst(g), _cost(g)))
    least = min(_cost(g) for g in meeting)
    tied = [g for g in meeting if _cost(g) <= least * (1 + TIE)]
    return min(tied, key=lambda g: (not any(p.default for p in g), _worst(g), _cost(g)))


def recommendations(knobs: Sequence[Knob]) -> list[Pick]:
    out = []
    for use in USES:
        for knob in knobs:
            chosen = pick(knob, use)
            if chosen is not None:
                out.append(chosen)
    return out


# Each Sandbox option and the knob whose 60 fps row decides it.
OPTION_KNOBS = (("integrator", "integrator"), ("dt", "integrator"), ("traversal", "traversal"),
                ("normal_window", "normal_window"), ("normal_radius", "normal_window"),
                ("destruction_resolution", "resolution"), ("settle", "settle"),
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
        recommended = chosen.points[0].options.get(option) if chosen else None
        if shipped is None and recommended is None:
            continue
        agrees = None
        if chosen is not None and shipped is not None:
            agrees = shipped == recommended or (option == "kernels" and shipped == "auto")
            if isinstance(shipped, float) and isinstance(recommended, float):
                agrees = abs(shipped - recommended) < 1e-12
        rows.append(DefaultRow(option, shipped, recommended, key, agrees))
    return rows
