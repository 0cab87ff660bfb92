"""Knob: ``Sandbox(integrator="exact" | "euler")`` × ``dt``.

Scene **throw field**: glue pixels (they stick at the first hit) thrown from 59.5 px
above flat dirt in a 3072×512 world, in up to 8 groups of one launch vy (150–650 px/s
up), vx 100–400 px/s, each group landing on ground of its own.  A probe system after
``raycast_collide`` (it only reads; the timed runs run without it and must give the
same state hash) compares every pixel after every step with the exact parabola
``x0 + vx t, y0 + vy t + g t²/2`` and, when it hits the ground row, records the cell it
sticks in.  Errors:

* **landing error** (the primary metric): |centre of the stick cell − x where the exact
  parabola first meets the ground's top edge|, mean over pixels (signed mean beside it:
  negative = short).  A pixel can only stick in a cell, so about 0.25–0.5 px is the
  floor of any integrator;
* max distance from the exact parabola over the flight;
* scene **bounce floor**: pixels dropped from 40–400 px onto a floor whose cells never
  let anything stick and give back all speed (per-cell stickiness 0, bounciness 1):
  the largest energy (½v² − g·y) gain over the run, as a fraction of the drop energy,
  at dt up to 1 s (the largest accepted).  Exact physics would show 0.

Cost: ms of wall time per simulated second of the throw field.
"""

from __future__ import annotations

import math
import time

import numpy as np

from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.engine.ecs.schedule import Phase, system
from pixel_terrain.systems.materials import glue

from benchmarks.tradeoffs.common import (NOT_AVAILABLE, Cost, Knob, Point, Progress, dt_label,
                                         interleaved, sandbox_accepts, shipped_default)
from benchmarks.tradeoffs.config import Config

KEY = "integrator"
TITLE = "integrator × dt"
GRAVITY = 980.0
WORLD = (3072, 512)
GROUND = 460            # first solid row
HEIGHT = 400.5          # launch height
GROUPS = 8
INTEGRATORS = ("exact", "euler")


def integrator_options(name: str) -> dict[str, str] | None:
    """Sandbox keywords for ``name``, or None when this build cannot run it.  A build
    without the option integrates with semi-implicit Euler only (the seed's rule)."""
    if sandbox_accepts(integrator=name):
        return {"integrator": name}
    if name == "euler" and not sandbox_accepts(integrator="euler"):
        return {}
    return None


def launch_set(count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(x0, vx, vy)`` of ``count`` throws; every vx differs (it names a pixel)."""
    groups = max(1, min(GROUPS, count))
    sizes = [count // groups + (1 if g < count % groups else 0) for g in range(groups)]
    x0s, vxs, vys = [], [], []
    landing_end = 0.0
    for g, size in enumerate(sizes):
        vy = -(150.0 + 500.0 * g / max(groups - 1, 1))
        t = flight_time(vy)
        vx = 100.0 + 300.0 * (np.arange(size) + (g + 0.5) / groups) / max(size, 1)
        x0 = max(landing_end + 40.0 - 100.0 * t if g else 32.5, 0.5)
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


def throw_sandbox(options: dict, dt: float, throws, probe: Probe | None) -> Sandbox:
    plugins: list[object] = [physics_plugin, glue]
    if probe is not None:
        plugins.append(probe.plugin)
    sb = Sandbox(WORLD[0], WORLD[1], seed=1, dt=dt, gravity=GRAVITY, plugins=plugins, **options)
    sb.paint_rect(0, GROUND, WORLD[0], WORLD[1] - GROUND, "dirt")
    for x, a, b in zip(*(v.tolist() for v in throws)):
        sb.spray(x, HEIGHT, a, b, 1, "glue")
    return sb


def throw_run(options: dict, dt: float, throws, probe: bool) -> dict:
    """Fly the throws until all have landed: errors (if probed), wall time, state hash."""
    x0, vx, vy = throws
    tracker = Probe(x0, vx, vy) if probe else None
    with throw_sandbox(options, dt, throws, tracker) as sb:
        cap = math.ceil(4.0 / dt)
        steps = 0
        start = time.perf_counter()
        while len(sb.pixels) and steps < cap:
            sb.step()
            steps += 1
        seconds = time.perf_counter() - start
        out = {"seconds": seconds, "simulated": steps * dt, "hash": sb.state_hash(),
               "imbalance": abs(sb.census().imbalance)}
    if tracker is not None:
        exact_x = x0 + vx * flight_time(vy)
        landed = ~np.isnan(tracker.stick_x)
        signed = tracker.stick_x[landed] - exact_x[landed]
        out.update(landing=float(np.abs(signed).mean()), signed=float(signed.mean()),
                   trajectory=float(tracker.max_error.max()), landed=int(landed.sum()), thrown=len(vx))
    return out


def bounce_gain(options: dict, dt: float, count: int, seconds: float) -> tuple[float, int]:
    """Largest energy gain on the bounce floor, as a fraction of the drop energy."""
    # a margin either side: near the world's edge the normal window sees air beyond it
    margin = 32
    width, height, floor = max(8 * count, 64) + 2 * margin, 520, 480
    with Sandbox(width, height, seed=2, dt=dt, gravity=GRAVITY, **options) as sb:
        sb.paint_rect(0, floor, width, height - floor, "dirt")
        cells = np.arange(floor * width, height * width, dtype=np.int64)
        sb.terrain.override_cells(cells, stickiness=0.0, bounciness=1.0)
        drops = np.linspace(40.0, 400.0, count)
        for i, drop in enumerate(drops.tolist()):
            sb.spray(margin + 8.0 * i + 4.5, floor - drop, 0.0, 0.0, 1, "dirt")
        order = np.argsort(sb.pixels.x)
        start_y = sb.pixels.y[order].copy()
        energy0 = -GRAVITY * start_y
        scale = GRAVITY * drops
        worst = 0.0
        for _ in range(max(1, round(seconds / dt))):
            sb.step()
            pixels = sb.pixels
            if len(pixels) != count:
                raise AssertionError("a bouncing pixel stopped or left")
            now = np.argsort(pixels.x)
            energy = 0.5 * (pixels.vx ** 2 + pixels.vy ** 2) - GRAVITY * pixels.y
            worst = max(worst, float(((energy[now] - energy0) / scale).max()))
        return worst, abs(sb.census().imbalance)


def measure(config: Config, progress: Progress) -> Knob:
    knob = Knob(
        key=KEY, title=TITLE,
        scene=f"throw field: {config.throw_pixels:,} glue pixels thrown over flat dirt, 3072×512",
        error_name="mean landing error (px)",
        cost_unit="ms per simulated second of the throw field",
        reference="the exact parabola's first meeting with the ground (and its energy)",
        extra_names=["signed landing (px)", "max path error (px)", "bounce energy gain"],
        notes=["Landing error can not fall below the cell size's rounding (~0.25–0.5 px): a pixel sticks in a cell.",
               f"Bounce energy gain: pixels dropped 40–400 px onto a floor that gives back all speed, "
               f"over {config.bounce_seconds:g} s; the largest gain of ½v² − g·y as a fraction of the drop "
               f"energy (0 = never gains)."])
    default_integrator = shipped_default("integrator") or "euler"
    default_dt = shipped_default("dt")
    throws = launch_set(config.throw_pixels)
    settings = []
    for name in INTEGRATORS:
        options = integrator_options(name)
        if options is None:
            knob.missing.append(f"integrator={name!r}: {NOT_AVAILABLE}")
            continue
        for dt in config.dts:
            settings.append((name, options, dt))
    probed = []
    for name, options, dt in settings:
        progress.describe(f"integrator {name} dt {dt_label(dt)}")
        result = throw_run(options, dt, throws, probe=True)
        gain, imbalance = bounce_gain(options, dt, config.bounce_pixels, config.bounce_seconds)
        result["imbalance"] = max(result["imbalance"], imbalance)
        result["gain"] = gain
        probed.append(result)
    progress.step()
    samples = interleaved([lambda o=o, d=d: _timed_run(o, d, throws) for _, o, d in settings],
                          config.repeats, progress, "integrator")
    for (name, _options, dt), result, runs in zip(settings, probed, samples):
        hashes = {h for _, h in runs}
        if hashes != {result["hash"]}:
            raise AssertionError("the probe changed the throw run")
        ms = [1e3 * s / result["simulated"] for s, _ in runs]
        knob.points.append(Point(
            label=f"{name} {dt_label(dt)}", setting=f"integrator={name!r}, dt={dt_label(dt)} s",
            error=result["landing"], cost=Cost(ms), series=name,
            extra={"signed landing (px)": result["signed"], "max path error (px)": result["trajectory"],
                   "bounce energy gain": result["gain"]},
            imbalance=result["imbalance"],
            default=(name == default_integrator and default_dt is not None and abs(dt - default_dt) < 1e-12),
            note=f"{result['landed']}/{result['thrown']} landed on the ground row",
            options={"integrator": name, "dt": dt}))
    _bounce_only(knob, config, settings)
    return knob


def _bounce_only(knob: Knob, config: Config, settings) -> None:
    """Energy at the dts too large for the throw field (up to 1 s), as notes."""
    measured = {d for _, _, d in settings}
    extra = [d for d in config.bounce_dts if d not in measured]
    names = sorted({(n, tuple(o.items())) for n, o, _ in settings})
    for name, options in names:
        parts = []
        for dt in extra:
            gain, _ = bounce_gain(dict(options), dt, config.bounce_pixels, config.bounce_seconds)
            parts.append(f"dt={dt_label(dt)} s: {gain:.3g}")
        if parts:
            knob.notes.append(f"Bounce energy gain, {name}: " + ", ".join(parts) + ".")


def _timed_run(options: dict, dt: float, throws) -> tuple[float, str]:
    result = throw_run(options, dt, throws, probe=False)
    return result["seconds"], result["hash"]
