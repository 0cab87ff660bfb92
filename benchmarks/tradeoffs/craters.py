"""Knob: ``Sandbox(crater="hardness" | "chance")`` × ``debris="ejecta" | "radial"``.

Scene **crater on flat ground**: one blast at the surface of flat dirt, then of flat
rock (strength 0.6), each in its own world wide enough for the ejecta to land; the
terrain is read ``ejecta_seconds`` later.  Error: the fraction of the carved cells
that are solid again (refilled by the crater's own debris), the worse of dirt and
rock -- a crater a player sees stays open (the reference, 0).  Beside it: each
material's open fraction and the share of the debris (by mass) launched within 30°
of vertical (the seed's plume rises as a box: 87 %).

Each error is over ``config.seeds`` seeds.  Cost: the shared suite (:mod:`.suite`) on
every kernel path, its blast field beside it.
"""

from __future__ import annotations

import numpy as np

from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.sandbox import CRATER_RULES, DEBRIS_MODES

from benchmarks.tradeoffs.common import NOT_AVAILABLE, Knob, Measure, Point, Progress, sandbox_accepts, shipped_default
from benchmarks.tradeoffs.config import Config
from benchmarks.tradeoffs.suite import SuiteCosts, option_key

KEY = "crater"
TITLE = "crater × debris"
CRATERS = tuple(CRATER_RULES)      # every crater rule this build has (a new one joins by itself)
DEBRIS = tuple(DEBRIS_MODES)
MATERIALS = ("dirt", "rock")


def crater_options(crater: str, debris: str) -> dict | None:
    """The Sandbox options for a setting, or None when this build lacks it."""
    if sandbox_accepts(crater=crater, debris=debris):
        return {"crater": crater, "debris": debris}
    if crater == "chance" and sandbox_accepts(debris=debris) and not sandbox_accepts(crater="chance"):
        return {"debris": debris}     # a build without the option has the seed's chance rule only
    return None


def crater_run(options: dict, material: str, config: Config, seed: int = 0) -> dict:
    """One blast on flat ``material``; what is still open ``config.ejecta_seconds`` later."""
    width, height = config.ejecta_world
    ground = height * 3 // 4
    with Sandbox(width, height, seed=3 + seed, **options) as sb:
        sb.paint_rect(0, ground, width, height - ground, material)
        before = sb.terrain.material_grid() != 0
        sb.explode(width / 2, float(ground), config.ejecta_radius)
        n = len(sb.pixels)
        mass = sb.pixels.mass[:n].astype(np.float64)
        from_vertical = np.degrees(np.arctan2(np.abs(sb.pixels.vx[:n]), -sb.pixels.vy[:n]))
        carved = before & (sb.terrain.material_grid() == 0)
        sb.step(round(config.ejecta_seconds / sb.dt))
        refilled = carved & (sb.terrain.material_grid() != 0)
        return {"refilled": float(refilled.sum() / max(int(carved.sum()), 1)),
                "near_vertical": float(mass[from_vertical <= 30.0].sum() / mass.sum()) if n else 0.0,
                "open": 1.0 - float(refilled.sum() / max(int(carved.sum()), 1)),
                "imbalance": abs(sb.census().imbalance), "hash": sb.state_hash()}


def setting_run(options: dict, config: Config, seed: int = 0) -> dict:
    runs = {material: crater_run(options, material, config, seed) for material in MATERIALS}
    return {"runs": runs, "imbalance": max(r["imbalance"] for r in runs.values())}


def _settings() -> list[tuple[str, str, dict]]:
    out = []
    for crater in CRATERS:
        for debris in DEBRIS:
            options = crater_options(crater, debris)
            if options is not None:
                out.append((crater, debris, options))
    return out


def settings(config: Config) -> list[dict]:
    return [o for *_, o in _settings()]


def measure(config: Config, progress: Progress, costs: SuiteCosts) -> Knob:
    knob = Knob(
        key=KEY, title=TITLE,
        scene=(f"crater on flat ground: one radius-{config.ejecta_radius:g} blast at the surface of flat dirt "
               f"and of flat rock ({config.ejecta_world[0]}×{config.ejecta_world[1]} each), read "
               f"{config.ejecta_seconds:g} s later; {config.seeds} seeds"),
        error_name="carved cells refilled (fraction, worse of dirt and rock)",
        reference="a crater that stays open (0 refilled)", log_error=False,
        extra_names=["dirt open", "rock open", "dirt within 30° of vertical", "rock within 30° of vertical",
                     "blast field (CPU ms / sim s)"],
        huge_scene=costs.scenes[-1])
    default_crater, default_debris = shipped_default("crater"), shipped_default("debris")
    for crater in CRATERS:
        for debris in DEBRIS:
            if crater_options(crater, debris) is None:
                knob.missing.append(f"crater={crater!r}, debris={debris!r}: {NOT_AVAILABLE}")
    for crater, debris, options in _settings():
        progress.describe(f"crater {crater} {debris}")
        runs = [setting_run(options, config, s) for s in range(config.seeds)]

        def of(material: str, key: str, runs: list = runs) -> Measure:
            return Measure([r["runs"][material][key] for r in runs])
        knob.points.append(Point(
            label=f"{crater} {debris}", setting=f"crater={crater!r}, debris={debris!r}",
            error=Measure([max(r["runs"][m]["refilled"] for m in MATERIALS) for r in runs]),
            cost=costs.total(options), series=crater,
            extra={"dirt open": of("dirt", "open"), "rock open": of("rock", "open"),
                   "dirt within 30° of vertical": of("dirt", "near_vertical"),
                   "rock within 30° of vertical": of("rock", "near_vertical"),
                   "blast field (CPU ms / sim s)": costs.scene(options, "blast field")},
            path_costs=costs.by_path(options), scene_costs=costs.by_scene(options),
            imbalance=max([r["imbalance"] for r in runs] + [costs.imbalance[option_key(options)]]),
            default=(crater == (default_crater or "chance") and debris == default_debris),
            options={"crater": crater, "debris": debris}))
    progress.step()
    return knob
