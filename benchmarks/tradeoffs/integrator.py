"""Knob: ``Sandbox(integrator="exact" | "euler")`` × ``dt``.

Errors, each over ``config.seeds`` throw / drop sets (the spread is the interquartile
range over the sets):

* scene **throw field**: glue pixels (they stick at the first hit) thrown from 59.5 px
  above flat dirt in a 3072×512 world, in up to 8 groups of one launch vy (150–650
  px/s up), vx 100–400 px/s (each set jitters vx and the launch x), each group landing
  on ground of its own.  A probe after ``raycast_collide`` (it only reads; the timed
  suite runs without it) compares every pixel after every step with the exact parabola
  ``x0 + vx t, y0 + vy t + g t²/2``: the **flight error** is the largest distance, and
  the **landing error** |centre of the stick cell − where the parabola first meets the
  ground's top edge| (a pixel sticks in a cell: about 0.25–0.5 px is every
  integrator's floor);
* scene **bounce floor**: pixels dropped from 40–400 px (each set jitters the heights)
  onto a floor whose cells never let anything stick and give back all speed
  (stickiness 0, bounciness 1), for ``bounce_seconds``: the **bounce phase error**
  |y − the analytic elastic bounce's y| at the end (mean over drops, px; the primary
  metric, the one dt moves), the **energy loss** (damping: the largest fraction of a
  drop's energy ½v² − g·y gone at the end, over drops) and the **energy gain** (the
  largest fraction gained at any step).  Exact physics shows 0 for all three.

Convergence: each error against dt on log-log axes, with the observed order (the
least-squares slope; none where the error is round-off or at the cell floor).

Cost: the shared suite (:mod:`.suite`) in CPU ms per simulated second, on every kernel path.
"""

from __future__ import annotations

import math

import numpy as np

from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.engine.ecs.schedule import Phase, system
from pixel_terrain.systems.materials import glue

from benchmarks.tradeoffs.common import (NOT_AVAILABLE, Convergence, Knob, Measure, Point, Progress, dt_label,
                                         is_default, sandbox_accepts)
from benchmarks.tradeoffs.config import Config
from benchmarks.tradeoffs.suite import SuiteCosts

KEY = "integrator"
TITLE = "integrator × dt"
GRAVITY = 980.0
WORLD = (3072, 512)
GROUND = 460            # first solid row
HEIGHT = 400.5          # launch height
GROUPS = 8
INTEGRATORS = ("exact", "euler")
METRICS = ("landing error (px)", "flight error (px)", "bounce phase error (px)", "energy loss", "energy gain")


def integrator_options(name: str) -> dict[str, str] | None:
    """Sandbox keywords for ``name``, or None when this build cannot run it."""
    if sandbox_accepts(integrator=name):
        return {"integrator": name}
    if name == "euler" and not sandbox_accepts(integrator="euler"):
        return {}
    return None


def launch_set(count: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(x0, vx, vy)`` of ``count`` throws; every vx differs (it names a pixel).  Set
    ``seed`` jitters each vx within its slot and the groups' launch x."""
    rng = np.random.default_rng(1000 + seed)
    groups = max(1, min(GROUPS, count))
    sizes = [count // groups + (1 if g < count % groups else 0) for g in range(groups)]
    x0s, vxs, vys = [], [], []
    landing_end = 0.0
    for g, size in enumerate(sizes):
        vy = -(150.0 + 500.0 * g / max(groups - 1, 1))
        t = flight_time(vy)
        slot = (np.arange(size) + (rng.uniform(0.05, 0.95, size) if seed else (g + 0.5) / groups)) / max(size, 1)
        vx = 100.0 + 300.0 * slot
        x0 = max(landing_end + 40.0 - 100.0 * t if g else 32.5, 0.5) + (float(rng.uniform(0, 1)) if seed else 0.0)
        landing_end = x0 + 400.0 * t
        x0s.append(np.full(size, x0))
        vxs.append(vx)
        vys.append(np.full(size, vy))
    if landing_end + 40 > WORLD[0]:
        raise AssertionError("the throws do not fit in the world")
    return np.concatenate(x0s), np.concatenate(vxs), np.concatenate(vys)


def flight_time(vy: np.ndarray | float) -> np.ndarray | float:
    """When the exact parabola from ``HEIGHT`` reaches the ground's top edge."""
    return (-vy + np.sqrt(vy * vy + 2.0 * GRAVITY * (GROUND - HEIGHT))) / GRAVITY


class Probe:
    """After ``raycast_collide``: distance from the parabola, and where each pixel sticks."""

    def __init__(self, x0: np.ndarray, vx: np.ndarray, vy: np.ndarray) -> None:
        self.x0, self.vx, self.vy = x0, vx, vy
        self.order = np.argsort(vx, kind="stable")
        self.sorted_vx = vx[self.order]
        self.max_error = np.zeros(len(vx))
        self.stick_x = np.full(len(vx), np.nan)

    def plugin(self, sb: Sandbox) -> None:
        @system(phase=Phase.COLLIDE, reads=("pixels", "contacts"), writes=(),
                after=("raycast_collide",), name="throw_probe")
        def throw_probe(sandbox: Sandbox) -> None:
            self.observe(sandbox)

        sb.add_system(throw_probe)

    def observe(self, sb: Sandbox) -> None:
        pixels, contacts = sb.pixels, sb.contacts
        if len(pixels) == 0 or contacts is None:
            return
        where = np.minimum(np.searchsorted(self.sorted_vx, pixels.vx), len(self.sorted_vx) - 1)
        if not np.array_equal(self.sorted_vx[where], pixels.vx):
            raise AssertionError("a thrown pixel's vx changed in flight")
        ids = self.order[where]
        t = (sb.clock.steps + 1) * sb.dt
        ex = self.x0[ids] + self.vx[ids] * t
        ey = HEIGHT + self.vy[ids] * t + 0.5 * GRAVITY * t * t
        self.max_error[ids] = np.maximum(self.max_error[ids], np.hypot(pixels.x - ex, pixels.y - ey))
        landed = contacts.hit & (contacts.hit_y == GROUND)
        self.stick_x[ids[landed]] = contacts.prev_x[landed] + 0.5


def throw_run(options: dict, dt: float, throws, probe: bool = True) -> dict:
    """Fly the throws until all have landed: errors (if probed), state hash, ledger."""
    x0, vx, vy = throws
    tracker = Probe(x0, vx, vy) if probe else None
    plugins: list[object] = [physics_plugin, glue]
    if tracker is not None:
        plugins.append(tracker.plugin)
    with Sandbox(WORLD[0], WORLD[1], seed=1, dt=dt, gravity=GRAVITY, plugins=plugins, **options) as sb:
        sb.paint_rect(0, GROUND, WORLD[0], WORLD[1] - GROUND, "dirt")
        for x, a, b in zip(*(v.tolist() for v in throws)):
            sb.spray(x, HEIGHT, a, b, 1, "glue")
        cap = math.ceil(4.0 / dt)
        steps = 0
        while len(sb.pixels) and steps < cap:
            sb.step()
            steps += 1
        out: dict = {"hash": sb.state_hash(), "imbalance": abs(sb.census().imbalance)}
    if tracker is not None:
        exact_x = x0 + vx * flight_time(vy)
        landed = ~np.isnan(tracker.stick_x)
        signed = tracker.stick_x[landed] - exact_x[landed]
        out.update(landing=float(np.abs(signed).mean()), signed=float(signed.mean()),
                   trajectory=float(tracker.max_error.max()), landed=int(landed.sum()), thrown=len(vx))
    return out


def elastic_y(floor: float, drop: np.ndarray, t: float) -> np.ndarray:
    """The analytic elastic bounce: y at time ``t`` of a point released at rest ``drop``
    above the plane ``y = floor`` (period 2·sqrt(2h/g))."""
    period = 2.0 * np.sqrt(2.0 * drop / GRAVITY)
    s = np.mod(t + period / 2, period) - period / 2
    return floor - drop + 0.5 * GRAVITY * s * s


def bounce_run(options: dict, dt: float, count: int, seconds: float, seed: int = 0) -> dict:
    """Drops onto the elastic floor: phase error, energy loss and gain, ledger."""
    margin = 32       # near the world's edge the normal window sees air beyond it
    width, height, floor = max(8 * count, 64) + 2 * margin, 520, 480
    rng = np.random.default_rng(2000 + seed)
    with Sandbox(width, height, seed=2, dt=dt, gravity=GRAVITY, **options) as sb:
        sb.paint_rect(0, floor, width, height - floor, "dirt")
        cells = np.arange(floor * width, height * width, dtype=np.int64)
        sb.terrain.override_cells(cells, stickiness=0.0, bounciness=1.0)
        drops = np.linspace(40.0, 400.0, count) + (rng.uniform(0.0, 3.0, count) if seed else 0.0)
        for i, drop in enumerate(drops.tolist()):
            sb.spray(margin + 8.0 * i + 4.5, floor - drop, 0.0, 0.0, 1, "dirt")
        start_y = floor - drops
        scale = GRAVITY * drops
        gain = 0.0
        steps = max(1, round(seconds / dt))
        energy = -GRAVITY * start_y
        ids = np.arange(count)
        for _ in range(steps):
            sb.step()
            pixels = sb.pixels
            ids = np.round((pixels.x - margin - 4.5) / 8.0).astype(np.int64)
            energy = 0.5 * (pixels.vx ** 2 + pixels.vy ** 2) - GRAVITY * pixels.y
            gain = max(gain, float(((energy - (-GRAVITY * start_y[ids])) / scale[ids]).max(initial=0.0)))
        change = (energy - (-GRAVITY * start_y[ids])) / scale[ids]
        exact = elastic_y(float(floor), drops[ids], steps * dt)
        return {"phase": float(np.abs(sb.pixels.y - exact).mean()) if len(ids) else math.nan,
                "loss": float(max(0.0, -change.min())) if len(ids) else 1.0,
                "gain": gain, "kept": len(sb.pixels), "dropped": count,
                "imbalance": abs(sb.census().imbalance)}


def variants() -> list[tuple[str, dict]]:
    """``(series, Sandbox options)``: each integrator, and -- where this build has the
    ``contact`` option (exact bounces at the time of impact) -- the exact integrator with
    the seed's contact rule (``contact="cell"``: the pixel put in the last air cell, the
    rest of the step dropped)."""
    out = [(name, o) for name in INTEGRATORS if (o := integrator_options(name)) is not None]
    exact = integrator_options("exact")
    if exact is not None and sandbox_accepts(contact="cell"):
        out.append(("exact, cell contact", {**exact, "contact": "cell"}))
    return out


def settings(config: Config) -> list[dict]:
    return [{**o, "dt": dt} for _, o in variants() for dt in config.dts]


def measure(config: Config, progress: Progress, costs: SuiteCosts) -> Knob:
    knob = Knob(
        key=KEY, title=TITLE,
        scene=(f"throw field ({config.throw_pixels:,} glue pixels over flat dirt, 3072×512) and bounce floor "
               f"({config.bounce_pixels} drops of 40–400 px onto an elastic floor, {config.bounce_seconds:g} s); "
               f"{config.seeds} throw / drop sets"),
        error_name="bounce phase error (px)",
        reference="the exact parabola and the analytic elastic bounce",
        extra_names=list(METRICS[:2]) + ["signed landing (px)"] + list(METRICS[3:]),
        huge_scene=costs.scenes[-1])
    knob.notes.append("Landing error cannot fall below the cell size's rounding (~0.25–0.5 px): a pixel sticks "
                      "in a cell.")
    knob.notes.append(f"Energy loss: the largest fraction of a drop's energy gone after {config.bounce_seconds:g} s "
                      f"(semi-implicit Euler damps a bounce by about g·dt·t/(2h)); energy gain: the largest "
                      f"fraction gained at any step (0 = never gains).")
    per_series: dict[str, list[tuple[float, dict[str, Measure]]]] = {}
    for name in INTEGRATORS:
        if integrator_options(name) is None:
            knob.missing.append(f"integrator={name!r}: {NOT_AVAILABLE}")
    for name, options in variants():
        for dt in config.dts:
            progress.describe(f"integrator {name} dt {dt_label(dt)}")
            throws = [throw_run(options, dt, launch_set(config.throw_pixels, s)) for s in range(config.seeds)]
            bounces = [bounce_run(options, dt, config.bounce_pixels, config.bounce_seconds, s)
                       for s in range(config.seeds)]
            metrics = {"landing error (px)": Measure([t["landing"] for t in throws]),
                       "flight error (px)": Measure([t["trajectory"] for t in throws]),
                       "signed landing (px)": Measure([t["signed"] for t in throws]),
                       "bounce phase error (px)": Measure([b["phase"] for b in bounces]),
                       "energy loss": Measure([b["loss"] for b in bounces]),
                       "energy gain": Measure([b["gain"] for b in bounces])}
            per_series.setdefault(name, []).append((dt, metrics))
            setting = {**options, "dt": dt}
            words = ", ".join(f"{k}={v!r}" for k, v in options.items())
            knob.points.append(Point(
                label=f"{name} {dt_label(dt)}", setting=f"{words}, dt={dt_label(dt)} s",
                error=metrics["bounce phase error (px)"], cost=costs.total(setting), series=name,
                extra={k: v for k, v in metrics.items() if k != "bounce phase error (px)"},
                objectives=("landing error (px)", "energy loss", "energy gain"),
                path_costs=costs.by_path(setting), scene_costs=costs.by_scene(setting),
                imbalance=max([t["imbalance"] for t in throws] + [b["imbalance"] for b in bounces]
                              + [costs.imbalance[_key(setting)]]),
                default=is_default(setting) if options else False,
                note=f"{min(t['landed'] for t in throws)}/{throws[0]['thrown']} landed on the ground row",
                options=setting))
        progress.step()
    for name, rows in per_series.items():
        dts = [d for d, _ in rows]
        for metric in ("flight error (px)", "bounce phase error (px)", "landing error (px)", "energy loss"):
            knob.convergence.append(Convergence(metric, name, dts, [m[metric].median for _, m in rows]))
    _exact_bounces(knob, config)
    _large_dts(knob, config)
    return knob


def _exact_bounces(knob: Knob, config: Config) -> None:
    """The bounce engine's own convergence probe (``benchmarks.tradeoffs.bounce``: one
    pixel on a floor and in a 45° valley against the analytic elastic bounce), where this
    build has it: its error after 6 s at every dt, with each contact rule."""
    try:
        from benchmarks.tradeoffs import bounce as probe
    except ImportError:
        return
    contacts = ["impact", "cell"] if sandbox_accepts(contact="cell") else [None]
    for scene in probe.SCENES:
        for contact in contacts:
            options = {} if contact is None else {"contact": contact}
            result = probe.convergence(scene, tuple(config.dts), **options)
            knob.convergence.append(Convergence(
                f"{scene} bounce after {probe.SECONDS:g} s (px)", "exact" + (f", {contact} contact" if contact else ""),
                list(result.dts), list(result.errors), note="one pixel, the bounce engine's probe"))


def _key(options: dict) -> tuple:
    from benchmarks.tradeoffs.suite import option_key
    return option_key(options)


def _large_dts(knob: Knob, config: Config) -> None:
    """Energy at the dts too large for the throw field (up to 1 s), as notes."""
    for name in INTEGRATORS:
        options = integrator_options(name)
        if options is None:
            continue
        parts = []
        for dt in config.bounce_dts:
            run = bounce_run(options, dt, config.bounce_pixels, config.bounce_seconds)
            parts.append(f"dt={dt_label(dt)} s: loss {run['loss']:.3g}, gain {run['gain']:.3g}")
        if parts:
            knob.notes.append(f"Bounce energy at large dt, {name}: " + "; ".join(parts) + ".")
