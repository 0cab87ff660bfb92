"""Knob: ``Sandbox(crater="hardness" | "chance")`` × ``debris="ejecta" | "radial"``.

Scene **crater on flat ground**: one blast at the surface of flat dirt, then of flat
rock (strength 0.6), each in its own world wide enough for the ejecta to land; the
terrain is read ``ejecta_seconds`` later.  Error: the fraction of the carved cells
that are solid again (refilled by the crater's own debris), the worse of dirt and
rock -- a crater a player sees stays open (the reference, 0).  Beside it: each
material's open fraction and the share of the debris (by mass) launched within 30°
of vertical (the seed's plume rises as a box: 87 %).

Cost: ms of wall time per blast, its flight and landing (both materials).
"""

from __future__ import annotations

import time

import numpy as np

from pixel_terrain.engine import Sandbox

from benchmarks.tradeoffs.common import (NOT_AVAILABLE, Cost, Knob, Point, Progress, interleaved,
                                         sandbox_accepts, shipped_default)
from benchmarks.tradeoffs.config import Config

KEY = "crater"
TITLE = "crater × debris"
CRATERS = ("hardness", "chance")
DEBRIS = ("ejecta", "radial")
MATERIALS = ("dirt", "rock")


def crater_options(crater: str, debris: str) -> dict | None:
    """The Sandbox options for a setting, or None when this build lacks it."""
    if sandbox_accepts(crater=crater, debris=debris):
        return {"crater": crater, "debris": debris}
    if crater == "chance" and sandbox_accepts(debris=debris) and not sandbox_accepts(crater="chance"):
        return {"debris": debris}     # a build without the option has the seed's chance rule only
    return None


def crater_run(options: dict, material: str, config: Config) -> dict:
    """One blast on flat ``material``; what is still open ``config.ejecta_seconds`` later."""
    width, height = config.ejecta_world
    ground = height * 3 // 4
    with Sandbox(width, height, seed=3, **options) as sb:
        sb.paint_rect(0, ground, width, height - ground, material)
        before = sb.terrain.material_grid() != 0
        start = time.perf_counter()
        sb.explode(width / 2, float(ground), config.ejecta_radius)
        n = len(sb.pixels)
        mass = sb.pixels.mass[:n].astype(np.float64)
        from_vertical = np.degrees(np.arctan2(np.abs(sb.pixels.vx[:n]), -sb.pixels.vy[:n]))
        carved = before & (sb.terrain.material_grid() == 0)
        sb.step(round(config.ejecta_seconds / sb.dt))
        seconds = time.perf_counter() - start
        refilled = carved & (sb.terrain.material_grid() != 0)
        return {"seconds": seconds, "refilled": float(refilled.sum() / max(int(carved.sum()), 1)),
                "near_vertical": float(mass[from_vertical <= 30.0].sum() / mass.sum()) if n else 0.0,
                "imbalance": abs(sb.census().imbalance), "hash": sb.state_hash()}


def setting_run(options: dict, config: Config) -> dict:
    runs = {material: crater_run(options, material, config) for material in MATERIALS}
    return {"seconds": sum(r["seconds"] for r in runs.values()), "runs": runs,
            "hash": tuple(r["hash"] for r in runs.values()),
            "imbalance": max(r["imbalance"] for r in runs.values())}


def measure(config: Config, progress: Progress) -> Knob:
    knob = Knob(
        key=KEY, title=TITLE,
        scene=(f"crater on flat ground: one radius-{config.ejecta_radius:g} blast at the surface of flat dirt "
               f"and of flat rock ({config.ejecta_world[0]}×{config.ejecta_world[1]} each), read "
               f"{config.ejecta_seconds:g} s later"),
        error_name="carved cells refilled (fraction, worse of dirt and rock)",
        cost_unit="ms per blast and its landing (dirt + rock)",
        reference="a crater that stays open (0 refilled)", log_error=False,
        extra_names=["dirt open", "rock open", "dirt within 30° of vertical", "rock within 30° of vertical"])
    default_crater, default_debris = shipped_default("crater"), shipped_default("debris")
    settings = []
    for crater in CRATERS:
        for debris in DEBRIS:
            options = crater_options(crater, debris)
            if options is None:
                knob.missing.append(f"crater={crater!r}, debris={debris!r}: {NOT_AVAILABLE}")
                continue
            settings.append((crater, debris, options))
    progress.describe("crater")
    samples = interleaved([lambda o=o: setting_run(o, config) for *_, o in settings], config.repeats,
                          progress, "crater")
    for (crater, debris, _), runs in zip(settings, samples):
        if len({r["hash"] for r in runs}) != 1:
            raise AssertionError("crater runs must be identical")
        first = runs[0]["runs"]
        knob.points.append(Point(
            label=f"{crater} {debris}", setting=f"crater={crater!r}, debris={debris!r}",
            error=max(first[m]["refilled"] for m in MATERIALS),
            cost=Cost([1e3 * r["seconds"] for r in runs]), series=crater,
            extra={"dirt open": 1.0 - first["dirt"]["refilled"], "rock open": 1.0 - first["rock"]["refilled"],
                   "dirt within 30° of vertical": first["dirt"]["near_vertical"],
                   "rock within 30° of vertical": first["rock"]["near_vertical"]},
            imbalance=max(r["imbalance"] for r in runs),
            default=(crater == (default_crater or "chance") and debris == default_debris),
            options={"crater": crater, "debris": debris}))
    return knob
