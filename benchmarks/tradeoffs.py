"""What accuracy costs in time: every accuracy knob swept against an exact reference.

    python -m benchmarks.tradeoffs [--quick] [--out DIR]      (default DIR: out/tradeoffs)

Writes ``DIR/tradeoffs.md`` (one markdown table, a row per setting) and
``DIR/tradeoffs.png`` (accuracy against cost, one series per knob, drawn with
pygame under SDL's dummy driver); a progress bar goes to stderr.  ``--quick`` runs
smaller scenarios with fewer repeats (well under a minute on 2 cores); the full run
takes a few minutes.  Each row names its knob with exactly one of the words
``timestep``, ``resolution``, ``normal``, ``endpoint``, ``raycast``, ``float32``,
``float64``.  Every error is measured against an exact reference in the same run,
from the same scenario as its cost:

* **timestep** -- dt from 1/30 s to 1/480 s (dt = 1/60/k is a 1/60 s frame split into
  k substeps).  Real Sandbox runs: glue pixels (they stick at the first hit) are
  sprayed over flat dirt with different launch velocities, in up to 8 groups of one
  launch vy, each group from its own point so that it lands (in one step) on ground
  of its own; a probe system after ``raycast_collide`` compares every pixel's position
  after every step with the closed-form ballistic path ``x0 + vx t, y0 + vy t + g t²/2``
  (max trajectory error) and, where its last step crosses the top of the ground row,
  with the closed-form landing x (landing error).  Semi-implicit Euler's position
  error is ``g dt t / 2``: linear in dt.
* **resolution** -- destruction resolution 1..4: the same seeded blasts along a dirt
  surface, then a few seconds of settling.  Crater fidelity = IoU of the settled solid
  set against the resolution-1 run's, inside two blast radii of the blast centres
  (the whole-world IoU is reported beside it); moving pixels right after the blasts.
  The resolution-1 row compares a second resolution-1 run with the first (IoU 1:
  the runs are deterministic) and gives, as the floor, the IoU of resolution-1 runs
  with two other seeds (the debris flies chaotically: any change moves it).
* **normal** -- normal window radius 1..6: mean angle between
  ``engine.normals.normals`` and the analytic normal at the surface cells of a disc
  and of a 30° slope, clean and with a seeded fraction of the cells within 2 px of the
  surface flipped.  Cost = time per normal.
* **endpoint** / **raycast** -- collision: the engine's Bresenham raycast against
  endpoint-only sampling (``systems.collision_endpoint``: only the end cell of a step
  is checked).  Dirt pixels are fired at a 1-px metal wall (its cells have a
  stickiness override of 0, so every hit bounces and no deposit can spill past it)
  at log-uniform speeds in four bands from 20 to 100,000 px/s and angles within ±45°;
  each starts a uniform fraction of its first step's x travel before the wall, so the
  step reaches the wall at a uniform phase, as a pixel arriving from afar would.
  Tunnelled = on the far side of the wall after that step.  Cost = that step.
* **float32** / **float64** -- state precision: the engine stores float64.  The same
  semi-implicit Euler update as ``systems.physics.integrate`` (previous position
  copied, ``vy += g dt; x += vx dt; y += vy dt``) runs in numpy in each dtype for
  many pixels flying at coordinates near 30,000 px (the world limit is 32,768) and is
  compared with the exact result of that recurrence (closed form in extended
  precision), which isolates rounding from the timestep's own error: position error
  after 1 s and 10 s, and time per particle-step.

Cost columns: wall time per simulated second (median of the repeats), per normal, or
per particle-step; particle-steps per second (moving pixels per step, summed, over
wall time); and the ledger imbalance (``census().imbalance``, checked after every step
of the probed runs and at the end of every timed run; 0 everywhere).  Timed runs are
the measured scenario again without the probe (their state hashes equal the probed
run's), in rounds that time every setting of a knob once, so that a burst of load on
the shared machine falls on all settings alike.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import platform
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence, TextIO

import numpy as np

from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.normals import normals
from pixel_terrain.engine.schedule import Phase, system
from pixel_terrain.systems.collision_endpoint import endpoint_plugin
from pixel_terrain.systems.materials import glue
from pixel_terrain.engine.physics import physics_plugin

KNOB_WORDS = ("timestep", "resolution", "normal", "endpoint", "raycast", "float32", "float64")
GRAVITY = 980.0


# ------------------------------------------------------------------ configuration
@dataclass(frozen=True)
class Config:
    """Sizes of every scenario; ``FULL`` and ``QUICK`` are the two the CLI runs."""

    name: str
    repeats: int
    # timestep
    timestep_frames: tuple[tuple[int, int], ...]   # (frame rate, substeps): dt = 1/rate/substeps
    throw_pixels: int
    # resolution
    resolutions: tuple[int, ...]
    crater_world: tuple[int, int]
    crater_blasts: int
    crater_radius: float
    settle_seconds: float
    # normal
    normal_radii: tuple[int, ...]
    disc_radius: int
    slope_length: int
    noise_fraction: float
    # collision
    tunnel_bands: tuple[tuple[float, float], ...]
    tunnel_pixels: int                              # per band
    # precision
    precision_pixels: int
    precision_seconds: tuple[float, ...]


FULL = Config(
    name="full", repeats=15,
    timestep_frames=((30, 1), (60, 1), (60, 2), (60, 4), (60, 8)), throw_pixels=4000,
    resolutions=(1, 2, 3, 4), crater_world=(2048, 512), crater_blasts=12, crater_radius=48.0,
    settle_seconds=5.0,
    normal_radii=(1, 2, 3, 4, 5, 6), disc_radius=60, slope_length=400, noise_fraction=0.2,
    tunnel_bands=((20.0, 200.0), (200.0, 2e3), (2e3, 2e4), (2e4, 1e5)), tunnel_pixels=3000,
    precision_pixels=1_000_000, precision_seconds=(1.0, 10.0),
)
QUICK = dataclasses.replace(
    FULL, name="quick", repeats=2, throw_pixels=400,
    crater_world=(512, 256), crater_blasts=3, crater_radius=24.0, settle_seconds=3.0,
    disc_radius=40, slope_length=240, tunnel_pixels=300, precision_pixels=50_000,
)


# ------------------------------------------------------------------ rows
@dataclass
class Row:
    """One setting of one knob: its accuracy and its cost."""

    knob: str               # exactly one of KNOB_WORDS
    setting: str
    metric: str             # what ``error`` measures (lower is better)
    error: float
    detail: str             # further accuracy numbers
    cost: float             # seconds per ``cost_unit``
    cost_unit: str          # "sim s", "normal", "particle-step"
    rate: float | None      # particle-steps per second of wall time
    imbalance: int | None   # max |ledger imbalance| over the Sandbox runs; None: no Sandbox
    series: str             # plot: the line this point belongs to (in the knob's panel)
    label: str              # plot: the point's label
    x: float                # plot: cost in the panel's unit
    y: float                # plot: error in the panel's unit
    in_table: bool = True   # False: a second plotted metric of a setting already in the table


class Progress:
    """A plain text progress bar on stderr (one line per update when not a terminal)."""

    def __init__(self, total: int, stream: TextIO | None = None, width: int = 30) -> None:
        self.total = max(total, 1)
        self.done = 0
        self.stream = stream if stream is not None else sys.stderr
        self.width = width
        self.start = time.perf_counter()
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._printed = -1

    def show(self, label: str) -> None:
        filled = round(self.width * self.done / self.total)
        bar = "#" * filled + "-" * (self.width - filled)
        text = (f"[{bar}] {self.done:>3}/{self.total} {100 * self.done / self.total:3.0f}% "
                f"{time.perf_counter() - self.start:6.1f} s  {label}")
        if self.tty:
            self.stream.write("\r" + text[:118].ljust(118))
        elif self.done != self._printed:   # not a terminal: one line per finished unit
            self.stream.write(text + "\n")
            self._printed = self.done
        self.stream.flush()

    def step(self, label: str = "") -> None:
        self.done = min(self.done + 1, self.total)
        self.show(label)

    def finish(self) -> None:
        self.done = self.total
        self.show("done")
        if self.tty:
            self.stream.write("\n")
        self.stream.flush()


class _NoProgress(Progress):
    def __init__(self) -> None:
        super().__init__(1)

    def show(self, label: str) -> None:
        pass

    def finish(self) -> None:
        pass


# ------------------------------------------------------------------ timestep
THROW_WORLD = (3072, 512)
THROW_GROUND = 460          # first solid row: the ground's top edge is y = 460
THROW_HEIGHT = 400.5        # launch height: 59.5 px above the ground
THROW_GROUPS = 8


def _flight_time(vy: float, y0: float = THROW_HEIGHT, ground: float = THROW_GROUND,
                 g: float = GRAVITY) -> float:
    return (-vy + math.sqrt(vy * vy + 2.0 * g * (ground - y0))) / g


def launch_set(count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(x0, vx, vy)`` of ``count`` throws from ``THROW_HEIGHT``.

    Up to 8 groups of one launch vy each (150..650 px/s up), vx 100..400 px/s; every vx
    differs (it names a pixel in flight).  A group lands in one step, in a stretch of
    ground of its own (launched from its own x0), so no pixel can meet another's deposit
    before the ground row.
    """
    groups = max(1, min(THROW_GROUPS, count))
    sizes = [count // groups + (1 if g < count % groups else 0) for g in range(groups)]
    x0s, vxs, vys = [], [], []
    landing_end = 0.0
    for g, size in enumerate(sizes):
        vy = -(150.0 + 500.0 * g / max(groups - 1, 1))
        t = _flight_time(vy)
        # Every vx different across groups: group g takes the g-th offset between steps.
        vx = 100.0 + 300.0 * (np.arange(size) + (g + 0.5) / groups) / max(size, 1)
        x0 = landing_end + 40.0 - 100.0 * t if g else 32.5
        x0 = max(x0, 0.5)
        landing_end = x0 + 400.0 * t
        x0s.append(np.full(size, x0))
        vxs.append(vx)
        vys.append(np.full(size, vy))
    if landing_end + 40 > THROW_WORLD[0]:
        raise AssertionError("the throws do not fit in the world")
    return np.concatenate(x0s), np.concatenate(vxs), np.concatenate(vys)


def exact_landing_x(x0: np.ndarray, vx: np.ndarray, vy: np.ndarray, y0: float = THROW_HEIGHT,
                    ground: float = THROW_GROUND, g: float = GRAVITY) -> np.ndarray:
    """Where ``x0 + vx t, y0 + vy t + g t²/2`` reaches ``y = ground`` (t > 0)."""
    t = (-vy + np.sqrt(vy * vy + 2.0 * g * (ground - y0))) / g
    return x0 + vx * t


class TrajectoryProbe:
    """A plugin whose system, after ``raycast_collide``, compares every moving pixel
    with its closed-form ballistic path; it only reads, so the run is unchanged."""

    def __init__(self, x0: np.ndarray, vx: np.ndarray, vy: np.ndarray, y0: float = THROW_HEIGHT,
                 ground: int = THROW_GROUND, g: float = GRAVITY) -> None:
        self.x0, self.vx, self.vy, self.y0, self.ground, self.g = x0, vx, vy, y0, ground, g
        self.order = np.argsort(vx, kind="stable")
        self.sorted_vx = vx[self.order]
        count = len(vx)
        self.max_error = np.zeros(count)
        self.landing_x = np.full(count, np.nan)
        self.hit_elsewhere = np.zeros(count, dtype=bool)
        self.samples = 0

    def register(self, sb: Sandbox) -> None:
        @system(phase=Phase.COLLIDE, reads=("pixels", "contacts"), writes=("trajectory_probe",),
                after=("raycast_collide",), name="trajectory_probe")
        def trajectory_probe(sandbox: Sandbox) -> None:
            self.observe(sandbox)

        sb.add_resource("trajectory_probe", self, saved=False, hashed=False)
        sb.add_system(trajectory_probe)

    def observe(self, sb: Sandbox) -> None:
        pixels, contacts = sb.pixels, sb.contacts
        if len(pixels) == 0 or contacts is None:
            return
        where = np.searchsorted(self.sorted_vx, pixels.vx)
        where = np.minimum(where, len(self.sorted_vx) - 1)
        if not np.array_equal(self.sorted_vx[where], pixels.vx):
            raise AssertionError("a thrown pixel's vx changed in flight")
        ids = self.order[where]
        t = (sb.clock.steps + 1) * sb.dt
        x, y = pixels.x, pixels.y
        ex = self.x0[ids] + self.vx[ids] * t
        ey = self.y0 + self.vy[ids] * t + 0.5 * self.g * t * t
        self.max_error[ids] = np.maximum(self.max_error[ids], np.hypot(x - ex, y - ey))
        self.samples += len(ids)
        hit = contacts.hit
        prev_y = pixels.prev_y
        crossed = hit & (contacts.hit_y == self.ground) & (prev_y < self.ground) & (y >= self.ground)
        fraction = (self.ground - prev_y[crossed]) / (y[crossed] - prev_y[crossed])
        self.landing_x[ids[crossed]] = pixels.prev_x[crossed] + fraction * (x[crossed] - pixels.prev_x[crossed])
        self.hit_elsewhere[ids[hit & ~crossed]] = True


@dataclass
class ThrowResult:
    max_trajectory_error: float
    mean_landing_error: float
    max_landing_error: float
    landed: int
    thrown: int
    imbalance: int
    steps: int
    particle_steps: int
    seconds: float          # wall time of the steps
    state_hash: str


def _throw_sandbox(dt: float, x0: np.ndarray, vx: np.ndarray, vy: np.ndarray,
                   probe: TrajectoryProbe | None, integrator: str = "euler") -> Sandbox:
    plugins: list[object] = [physics_plugin, glue]
    if probe is not None:
        plugins.append(probe.register)
    width, height = THROW_WORLD
    sb = Sandbox(width, height, seed=1, dt=dt, gravity=GRAVITY, plugins=plugins, integrator=integrator)
    sb.paint_rect(0, THROW_GROUND, width, height - THROW_GROUND, "dirt")
    for x, a, b in zip(x0.tolist(), vx.tolist(), vy.tolist()):
        sb.spray(x, THROW_HEIGHT, a, b, 1, "glue")
    return sb


def throw_run(dt: float, throws: tuple[np.ndarray, np.ndarray, np.ndarray], *, probe: bool = True,
              max_seconds: float = 4.0, integrator: str = "euler") -> ThrowResult:
    """Throw one glue pixel per ``(x0, vx, vy)`` over flat ground and fly them until all land.

    The report measures the seed's semi-implicit Euler (``integrator="euler"``); the
    engine's default exact integrator has no trajectory error at any dt."""
    x0, vx, vy = throws
    tracker = TrajectoryProbe(x0, vx, vy) if probe else None
    with _throw_sandbox(dt, x0, vx, vy, tracker, integrator) as sb:
        imbalance = abs(sb.census().imbalance)
        cap = math.ceil(max_seconds / dt)
        steps = particle_steps = 0
        elapsed = 0.0
        while len(sb.pixels) and steps < cap:
            particle_steps += len(sb.pixels)
            start = time.perf_counter()
            sb.step()
            elapsed += time.perf_counter() - start
            steps += 1
            if probe:
                imbalance = max(imbalance, abs(sb.census().imbalance))
        imbalance = max(imbalance, abs(sb.census().imbalance))
        state = sb.state_hash()
    if tracker is None:
        return ThrowResult(math.nan, math.nan, math.nan, 0, len(vx), imbalance, steps, particle_steps,
                           elapsed, state)
    exact = exact_landing_x(x0, vx, vy)
    landed = ~np.isnan(tracker.landing_x)
    landing_error = np.abs(tracker.landing_x[landed] - exact[landed])
    return ThrowResult(float(tracker.max_error.max()),
                       float(landing_error.mean()) if landed.any() else math.nan,
                       float(landing_error.max()) if landed.any() else math.nan,
                       int(landed.sum()), len(vx), imbalance, steps, particle_steps, elapsed, state)


def _dt_label(rate: int, substeps: int) -> str:
    return f"1/{rate * substeps}"


def timestep_rows(config: Config, progress: Progress) -> list[Row]:
    throws = launch_set(config.throw_pixels)
    settings = [(rate, substeps, 1.0 / rate / substeps) for rate, substeps in config.timestep_frames]
    measured = []
    for rate, substeps, dt in settings:
        progress.show(f"timestep dt = {_dt_label(rate, substeps)} s (probed)")
        measured.append(throw_run(dt, throws, probe=True))
        progress.step(f"timestep dt = {_dt_label(rate, substeps)} s (probed)")
    timed: list[list[ThrowResult]] = [[] for _ in settings]
    for round_ in _rounds(config, progress, "timestep"):
        for runs, (_, _, dt) in zip(timed, settings):
            runs.append(throw_run(dt, throws, probe=False))
    rows = []
    for (rate, substeps, dt), result, runs in zip(settings, measured, timed):
        if any(t.state_hash != result.state_hash for t in runs):
            raise AssertionError("the probe changed the run")
        label = _dt_label(rate, substeps)
        seconds = statistics.median(t.seconds for t in runs)
        simulated = result.steps * dt
        imbalance = max([result.imbalance] + [t.imbalance for t in runs])
        frame = f"1/{rate} s frame, {substeps} substep{'s' if substeps > 1 else ''}"
        rows.append(Row(
            knob="timestep", setting=f"dt = {label} s ({frame})",
            metric="max trajectory error vs ballistic path (px)", error=result.max_trajectory_error,
            detail=(f"landing x error mean {result.mean_landing_error:.3g} px, max "
                    f"{result.max_landing_error:.3g} px ({result.landed}/{result.thrown} "
                    f"pixels landed on the ground row)"),
            cost=seconds / simulated, cost_unit="sim s", rate=result.particle_steps / seconds,
            imbalance=imbalance, series="max trajectory error", label=label,
            x=1e3 * seconds / simulated, y=result.max_trajectory_error))
        rows.append(dataclasses.replace(rows[-1], series="mean landing x error",
                                        y=result.mean_landing_error, label="", in_table=False))
    return rows


def _rounds(config: Config, progress: Progress, knob: str) -> Iterable[int]:
    """Timing rounds; each round times every setting once, so that a burst of load on
    the shared machine lands on all settings alike rather than on one."""
    repeats = max(config.repeats, 1)
    for round_ in range(repeats):
        progress.show(f"{knob}: timing round {round_ + 1}/{repeats}")
        yield round_
        progress.step(f"{knob}: timing round {round_ + 1}/{repeats}")


# ------------------------------------------------------------------ resolution
@dataclass
class CraterResult:
    solid: np.ndarray        # (height, width) bool: the settled terrain
    region: np.ndarray       # (height, width) bool: within two blast radii of a centre
    moving_after_blasts: int
    still_moving: int
    imbalance: int
    particle_steps: int
    seconds: float
    simulated: float
    state_hash: str


def blast_centres(config: Config) -> list[tuple[float, float]]:
    width, height = config.crater_world
    surface = height // 2
    xs = np.linspace(0.15 * width, 0.85 * width, config.crater_blasts)
    return [(float(x), float(surface)) for x in xs]


def crater_run(resolution: int, config: Config, seed: int = 3) -> CraterResult:
    """The same seeded blasts at ``resolution``, then ``settle_seconds`` of settling."""
    width, height = config.crater_world
    surface = height // 2
    centres = blast_centres(config)
    with Sandbox(width, height, seed=seed, destruction_resolution=resolution) as sb:
        sb.paint_rect(0, surface, width, height - surface, "dirt")
        imbalance = abs(sb.census().imbalance)
        start = time.perf_counter()
        for x, y in centres:
            sb.explode(x, y, config.crater_radius)
        moving = len(sb.pixels)
        steps = round(config.settle_seconds / sb.dt)
        particle_steps = 0
        for _ in range(steps):
            particle_steps += len(sb.pixels)
            sb.step()
        elapsed = time.perf_counter() - start
        imbalance = max(imbalance, abs(sb.census().imbalance))
        solid = sb.terrain.material_grid() != 0
        still = len(sb.pixels)
        state = sb.state_hash()
        simulated = steps * sb.dt
    ys, xs = np.mgrid[0:height, 0:width]
    region = np.zeros((height, width), dtype=bool)
    for x, y in centres:
        region |= (xs + 0.5 - x) ** 2 + (ys + 0.5 - y) ** 2 < (2 * config.crater_radius) ** 2
    return CraterResult(solid, region, moving, still, imbalance, particle_steps, elapsed, simulated, state)


def iou(a: np.ndarray, b: np.ndarray, region: np.ndarray | None = None) -> float:
    """Intersection over union of two boolean masks (inside ``region`` if given)."""
    if region is not None:
        a, b = a & region, b & region
    union = np.count_nonzero(a | b)
    return 1.0 if union == 0 else np.count_nonzero(a & b) / union


def resolution_rows(config: Config, progress: Progress) -> list[Row]:
    progress.show("resolution 1 (reference run, and two other seeds)")
    reference = crater_run(1, config)
    # The floor: how much the settled terrain differs between two seeds at resolution 1
    # (the debris flies chaotically), whatever the block size.
    floor = [iou(crater_run(1, config, seed=seed).solid, reference.solid, reference.region)
             for seed in (4, 5)]
    progress.step("resolution 1 (reference run, and two other seeds)")
    runs: list[list[CraterResult]] = [[] for _ in config.resolutions]
    for round_ in _rounds(config, progress, "resolution"):
        for results, resolution in zip(runs, config.resolutions):
            results.append(crater_run(resolution, config))
    rows = []
    for resolution, results in zip(config.resolutions, runs):
        if len({r.state_hash for r in results}) != 1:
            raise AssertionError("crater runs with one seed must be identical")
        measured = results[0]
        crater_iou = iou(measured.solid, reference.solid, measured.region)
        world_iou = iou(measured.solid, reference.solid)
        seconds = statistics.median(r.seconds for r in results)
        imbalance = max([reference.imbalance] + [r.imbalance for r in results])
        vs = "a second res-1 run" if resolution == 1 else "the res-1 run"
        if resolution == 1:
            vs += f" (res 1 with seeds 4 and 5 instead: {floor[0]:.4f}, {floor[1]:.4f})"
        rows.append(Row(
            knob="resolution", setting=f"destruction resolution {resolution} ({resolution}×{resolution} blocks)",
            metric="1 − crater IoU vs res 1 (within 2 blast radii)", error=1.0 - crater_iou,
            detail=(f"crater IoU {crater_iou:.4f} vs {vs}, whole-world IoU {world_iou:.5f}; "
                    f"{measured.moving_after_blasts:,} moving pixels right after {config.crater_blasts} "
                    f"blasts (r = {config.crater_radius:g}), {measured.still_moving} still moving after "
                    f"{measured.simulated:g} s"),
            cost=seconds / measured.simulated, cost_unit="sim s", rate=measured.particle_steps / seconds,
            imbalance=imbalance, series="1 − crater IoU", label=f"res {resolution}",
            x=1e3 * seconds / measured.simulated, y=1.0 - crater_iou))
        if resolution == 1:
            rows.append(dataclasses.replace(rows[-1], series="res 1, other seeds", label="other seeds",
                                            y=1.0 - statistics.fmean(floor), in_table=False))
    return rows


# ------------------------------------------------------------------ normal
@dataclass
class Surface:
    material: np.ndarray     # flat uint8, index x + y*width
    width: int
    height: int
    xs: np.ndarray           # surface cells of the clean shape, where the normal is asked
    ys: np.ndarray
    nx: np.ndarray           # the analytic normal there
    ny: np.ndarray


def _surface(solid: np.ndarray, distance: np.ndarray, true_nx: np.ndarray, true_ny: np.ndarray,
             margin: int, noise: float, seed: int) -> Surface:
    """``solid``: the clean shape; ``distance``: signed distance to its boundary (> 0 in air)."""
    height, width = solid.shape
    padded = np.pad(solid, 1, constant_values=False)
    air_neighbour = ~padded[:-2, 1:-1] | ~padded[2:, 1:-1] | ~padded[1:-1, :-2] | ~padded[1:-1, 2:]
    surface = solid & air_neighbour
    surface[:margin, :] = surface[-margin:, :] = False
    surface[:, :margin] = surface[:, -margin:] = False
    grid = solid.copy()
    if noise > 0:
        rng = np.random.default_rng(seed)
        near = np.abs(distance) <= 2.0
        flip = near & (rng.random(grid.shape) < noise)
        grid ^= flip
    ys, xs = np.nonzero(surface)
    return Surface(grid.astype(np.uint8).reshape(-1), width, height, xs.astype(np.int64),
                   ys.astype(np.int64), true_nx[ys, xs], true_ny[ys, xs])


def disc_surface(radius: int, noise: float = 0.0, seed: int = 5) -> Surface:
    size = 2 * radius + 40
    centre = size / 2
    ys, xs = np.mgrid[0:size, 0:size]
    dx, dy = xs + 0.5 - centre, ys + 0.5 - centre
    dist = np.hypot(dx, dy)
    safe = np.where(dist == 0, 1.0, dist)
    return _surface(dist < radius, dist - radius, dx / safe, dy / safe, 10, noise, seed)


def slope_surface(length: int, angle_degrees: float = 30.0, noise: float = 0.0, seed: int = 6) -> Surface:
    """Ground under a line rising to the right at ``angle_degrees``."""
    angle = math.radians(angle_degrees)
    width = length
    height = int(length * math.tan(angle)) + 60
    ys, xs = np.mgrid[0:height, 0:width]
    line_y = (height - 30) - math.tan(angle) * (xs + 0.5)        # the surface's y at each x
    distance = (line_y - (ys + 0.5)) * math.cos(angle)            # > 0 above the line (air)
    nx = np.full(xs.shape, -math.sin(angle))
    ny = np.full(xs.shape, -math.cos(angle))
    return _surface(distance < 0, distance, nx, ny, 10, noise, seed)


def angle_errors(surface: Surface, radius: int, window: str = "square") -> np.ndarray:
    """Degrees between ``engine.normals.normals`` and the analytic normal at each surface cell.

    The report measures the seed's square window; the engine's default is the round one."""
    nx, ny, _ = normals(surface.material, surface.width, surface.height, surface.xs, surface.ys, radius, window)
    cosine = np.clip(nx * surface.nx + ny * surface.ny, -1.0, 1.0)
    return np.degrees(np.arccos(cosine))


def normal_surfaces(config: Config) -> dict[str, Surface]:
    noise = config.noise_fraction
    return {"clean disc": disc_surface(config.disc_radius),
            "clean slope": slope_surface(config.slope_length),
            "noisy disc": disc_surface(config.disc_radius, noise),
            "noisy slope": slope_surface(config.slope_length, noise=noise)}


def normal_rows(config: Config, progress: Progress) -> list[Row]:
    surfaces = normal_surfaces(config)
    timed = [surfaces["noisy disc"], surfaces["noisy slope"]]
    points = sum(len(s.xs) for s in timed)
    loops = max(1, 20_000 // points)
    progress.show("normal: angle errors")
    errors = {radius: {name: angle_errors(s, radius) for name, s in surfaces.items()}
              for radius in config.normal_radii}
    progress.step("normal: angle errors")
    samples: dict[int, list[float]] = {radius: [] for radius in config.normal_radii}
    for round_ in _rounds(config, progress, "normal"):
        for radius in config.normal_radii:
            for _ in range(3):
                start = time.perf_counter()
                for _ in range(loops):
                    for s in timed:
                        normals(s.material, s.width, s.height, s.xs, s.ys, radius, "square")
                samples[radius].append((time.perf_counter() - start) / (loops * points))
    rows = []
    for radius in config.normal_radii:
        noisy = np.concatenate([errors[radius]["noisy disc"], errors[radius]["noisy slope"]])
        clean = np.concatenate([errors[radius]["clean disc"], errors[radius]["clean slope"]])
        per_normal = statistics.median(samples[radius])
        detail = ", ".join(f"{name} {float(e.mean()):.2f}°" for name, e in errors[radius].items())
        rows.append(Row(
            knob="normal", setting=f"normal window radius {radius} ({2 * radius + 1}×{2 * radius + 1})",
            metric="mean angle error on noisy surfaces (°)", error=float(noisy.mean()),
            detail=(f"{detail} (disc r = {config.disc_radius}, slope 30°; noisy: "
                    f"{config.noise_fraction:.0%} of cells within 2 px of the surface flipped; "
                    f"{len(clean)} clean + {len(noisy)} noisy surface cells)"),
            cost=per_normal, cost_unit="normal", rate=None, imbalance=None,
            series="noisy surfaces", label=f"r {radius}", x=1e6 * per_normal, y=float(noisy.mean())))
        rows.append(dataclasses.replace(rows[-1], series="clean surfaces", label="",
                                        y=float(clean.mean()), in_table=False))
    return rows


# ------------------------------------------------------------------ collision
TUNNEL_WORLD = (3584, 2816)
TUNNEL_WALL_X = 1760
TUNNEL_ANGLE = math.radians(45.0)
TUNNEL_DT = 1 / 60


@dataclass
class TunnelResult:
    fired: int
    tunnelled: int
    imbalance: int
    seconds: float           # wall time of the one step
    state_hash: str


def tunnel_pixels(low: float, high: float, count: int, dt: float = TUNNEL_DT, seed: int = 9,
                  world: tuple[int, int] = TUNNEL_WORLD,
                  wall_x: int = TUNNEL_WALL_X) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(x, y, vx, vy)`` of pixels that reach the wall within their first step.

    Speeds log-uniform in ``low..high``, angles uniform within ±45°; each starts a
    uniform fraction of its first step's x travel before the wall's left edge, so the
    step ends at a uniform phase past that edge (as a pixel arriving from afar would).
    """
    rng = np.random.default_rng(seed)
    speed = np.exp(rng.uniform(math.log(low), math.log(high), count))
    angle = rng.uniform(-TUNNEL_ANGLE, TUNNEL_ANGLE, count)
    vx, vy = speed * np.cos(angle), speed * np.sin(angle)
    reach = vx * dt                                   # x travelled in the first step
    x = wall_x - rng.uniform(0.0, 1.0, count) * reach
    x = np.clip(x, 0.0, wall_x - 1e-9)               # never inside the wall itself
    y = world[1] / 2 + rng.uniform(-150.0, 150.0, count)
    return x, y, vx, vy


def tunnel_run(kind: str, pixels: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
               world: tuple[int, int] = TUNNEL_WORLD, wall_x: int = TUNNEL_WALL_X,
               dt: float = TUNNEL_DT) -> TunnelResult:
    """Fire dirt pixels at a 1-px metal wall for one step with ``kind`` collision.

    The wall's cells have a stickiness override of 0, so every hit bounces back (no
    deposit can spill past a 1-px wall); tunnelled = on the far side after the step.
    """
    if kind not in ("raycast", "endpoint"):
        raise ValueError(f"kind must be 'raycast' or 'endpoint', got {kind!r}")
    collide = physics_plugin if kind == "raycast" else endpoint_plugin
    width, height = world
    with Sandbox(width, height, seed=2, dt=dt, gravity=GRAVITY, plugins=[collide]) as sb:
        sb.paint_rect(wall_x, 0, 1, height, "metal")
        sb.terrain.override_cells(wall_x + np.arange(height, dtype=np.int64) * width, stickiness=0.0)
        x, y, vx, vy = pixels
        for a, b, c, d in zip(x.tolist(), y.tolist(), vx.tolist(), vy.tolist()):
            sb.spray(a, b, c, d, 1, "dirt")
        one = np.zeros(1, dtype=np.int64)
        sb.terrain.any_solid_in_boxes(one, one, one, one)   # build the broad phase outside the timing
        sb.schedule                                          # and the schedule,
        np.count_nonzero(sb.terrain.material)                # and map the fresh pages
        start = time.perf_counter()
        sb.step()
        seconds = time.perf_counter() - start
        census = sb.census()
        if census.escaped:
            raise AssertionError("a pixel left the world: make the tunnel world larger")
        far = np.count_nonzero(sb.pixels.x >= wall_x + 1)
        far += int(np.count_nonzero(sb.terrain.material_grid()[:, wall_x + 1:]))
        return TunnelResult(len(x), int(far), abs(census.imbalance), seconds, sb.state_hash())


def _speed(v: float) -> str:
    return f"{v:,.0f}"


def _short(v: float) -> str:
    return f"{v / 1000:g}k" if v >= 1000 else f"{v:g}"


def collision_rows(config: Config, progress: Progress) -> list[Row]:
    dt = TUNNEL_DT
    cases = [(low, high, kind, tunnel_pixels(low, high, config.tunnel_pixels, dt))
             for low, high in config.tunnel_bands for kind in ("endpoint", "raycast")]
    runs: list[list[TunnelResult]] = [[] for _ in cases]
    for round_ in _rounds(config, progress, "endpoint and raycast"):
        for results, (_, _, kind, pixels) in zip(runs, cases):
            results.append(tunnel_run(kind, pixels))
    rows = []
    for (low, high, kind, _), results in zip(cases, runs):
        if len({r.state_hash for r in results}) != 1:
            raise AssertionError("tunnel runs must be identical")
        measured = results[0]
        seconds = statistics.median(r.seconds for r in results)
        band = f"{_speed(low)}–{_speed(high)} px/s"
        how = "end cell only" if kind == "endpoint" else "Bresenham ray, every cell"
        rows.append(Row(
            knob=kind, setting=f"{kind} ({how}), {band}",
            metric="tunnelling rate through a 1-px wall", error=measured.tunnelled / measured.fired,
            detail=(f"{measured.tunnelled} of {measured.fired} pixels tunnelled "
                    f"(angles within ±45°, dt = 1/60 s, one step)"),
            cost=seconds / dt, cost_unit="sim s", rate=measured.fired / seconds,
            imbalance=max(r.imbalance for r in results), series=kind, label=f"≤{_short(high)}",
            x=1e3 * seconds / dt, y=100.0 * measured.tunnelled / measured.fired))
    return rows


# ------------------------------------------------------------------ precision
PRECISION_DT = 1 / 60


@dataclass
class PrecisionResult:
    errors: dict[float, tuple[float, float]]   # seconds -> (max, mean) position error, px
    seconds_per_particle_step: float


def precision_start(count: int, seed: int = 13) -> tuple[np.ndarray, ...]:
    """Pixels near x = 29,000 px and y = 31,000 px, thrown up for ~10 s of flight."""
    rng = np.random.default_rng(seed)
    x0 = rng.uniform(28_000.0, 30_000.0, count)
    y0 = rng.uniform(30_500.0, 32_000.0, count)
    vx = rng.uniform(-200.0, 200.0, count)
    vy = -GRAVITY * 5.0 + rng.uniform(-100.0, 100.0, count)   # apex after ~5 s, y stays >= ~18,000
    return x0, y0, vx, vy


def exact_euler(x0: np.ndarray, y0: np.ndarray, vx: np.ndarray, vy: np.ndarray, steps: int,
                dt_denominator: int = 60, g: float = GRAVITY) -> tuple[np.ndarray, np.ndarray]:
    """Position after ``steps`` semi-implicit Euler steps of dt = 1/``dt_denominator``, exactly
    (closed form ``x0 + n vx dt``, ``y0 + n vy dt + g dt² n(n+1)/2`` in extended precision)."""
    ld = np.longdouble
    n = ld(steps)
    dt = ld(1) / ld(dt_denominator)
    x = x0.astype(ld) + n * vx.astype(ld) * dt
    y = y0.astype(ld) + n * vy.astype(ld) * dt + ld(g) * dt * dt * n * (n + ld(1)) / ld(2)
    return x, y


def precision_run(dtype: type, count: int, checkpoints: Sequence[float], *,
                  errors: bool = True) -> PrecisionResult:
    """The engine's integrate update in numpy with ``dtype`` state, against the exact recurrence."""
    start_state = precision_start(count)
    steps_at = {round(s / PRECISION_DT): s for s in checkpoints}
    total_steps = max(steps_at)
    found: dict[float, tuple[float, float]] = {}
    x, y, vx, vy = (a.astype(dtype) for a in start_state)
    prev_x, prev_y = np.empty_like(x), np.empty_like(y)
    dt = dtype(PRECISION_DT)
    gdt = dtype(GRAVITY) * dt
    elapsed = 0.0
    done = 0
    for target in sorted(steps_at):
        begin = time.perf_counter()
        for _ in range(target - done):
            prev_x[:] = x
            prev_y[:] = y
            vy += gdt
            x += vx * dt
            y += vy * dt
        elapsed += time.perf_counter() - begin
        done = target
        if errors:
            ex, ey = exact_euler(*start_state, target)
            error = np.hypot((x.astype(np.longdouble) - ex).astype(np.float64),
                             (y.astype(np.longdouble) - ey).astype(np.float64))
            found[steps_at[target]] = (float(error.max()), float(error.mean()))
    return PrecisionResult(found, elapsed / (total_steps * count))


def precision_rows(config: Config, progress: Progress) -> list[Row]:
    last = max(config.precision_seconds)
    dtypes = (np.float32, np.float64)
    timings: dict[type, list[float]] = {dtype: [] for dtype in dtypes}
    measured: dict[type, PrecisionResult] = {}
    for round_ in _rounds(config, progress, "float32 and float64"):
        for dtype in dtypes:
            result = precision_run(dtype, config.precision_pixels, config.precision_seconds,
                                   errors=round_ == 0)
            measured.setdefault(dtype, result)
            timings[dtype].append(result.seconds_per_particle_step)
    rows = []
    for dtype in dtypes:
        name = np.dtype(dtype).name
        errors = measured[dtype].errors
        per_step = statistics.median(timings[dtype])
        worst = errors[last][0]
        detail = "; ".join(f"after {s:g} s: max {errors[s][0]:.3g} px, mean {errors[s][1]:.3g} px"
                           for s in sorted(errors))
        rows.append(Row(
            knob=name, setting=f"{name} state, {config.precision_pixels:,} pixels near 30,000 px",
            metric=f"max position error after {last:g} s vs exact recurrence (px)", error=worst,
            detail=detail + " (dt = 1/60 s)", cost=per_step, cost_unit="particle-step", rate=1.0 / per_step,
            imbalance=None, series=name, label=f"{last:g} s", x=1e9 * per_step, y=worst))
        for seconds in sorted(errors):
            if seconds != last:
                rows.append(dataclasses.replace(rows[-1], label=f"{seconds:g} s", y=errors[seconds][0],
                                                in_table=False))
    return rows


# ------------------------------------------------------------------ the plot
PANELS = (  # (title, knobs, x label, y label)
    ("timestep: dt 1/30 .. 1/480 s", ("timestep",), "wall ms per simulated second",
     "error vs ballistic path (px)"),
    ("destruction resolution 1 .. 4", ("resolution",), "wall ms per simulated second",
     "1 − crater IoU vs resolution 1"),
    ("normal window radius 1 .. 6", ("normal",), "µs per normal", "mean angle error (°)"),
    ("collision: endpoint vs raycast, 1-px wall", ("endpoint", "raycast"),
     "wall ms per simulated second (one step)", "tunnelled (%)"),
    ("state precision near 30,000 px", ("float32", "float64"), "ns per particle-step",
     "max position error (px)"),
)
OVERVIEW_NAMES = {"timestep": "timestep (dt)", "resolution": "destruction resolution",
                  "normal": "normal radius (noisy)", "collision": "endpoint to raycast",
                  "precision": "float32 to float64"}
COLOURS = {
    "max trajectory error": (31, 119, 180), "mean landing x error": (120, 180, 230),
    "1 − crater IoU": (230, 120, 10), "res 1, other seeds": (150, 150, 150),
    "noisy surfaces": (44, 150, 44), "clean surfaces": (150, 210, 130),
    "endpoint": (214, 39, 40), "raycast": (60, 60, 60),
    "float32": (148, 103, 189), "float64": (140, 86, 75),
    "timestep": (31, 119, 180), "resolution": (230, 120, 10), "normal": (44, 150, 44),
    "collision": (214, 39, 40), "precision": (148, 103, 189),
}
INK = (30, 30, 30)
GRID = (225, 225, 225)


@dataclass
class _Series:
    name: str
    points: list[tuple[float, float, str]]
    colour: tuple[int, int, int]


class _Axis:
    """One axis: linear, or log10 with a band below the lowest decade for zeros."""

    def __init__(self, values: Sequence[float], low_px: float, high_px: float, *, log: bool | None = None,
                 zero_band: float = 0.0) -> None:
        finite = [v for v in values if math.isfinite(v)]
        positive = [v for v in finite if v > 0]
        if log is None:
            log = bool(positive) and len(positive) == len(finite) and max(positive) / min(positive) > 4
        self.log = log and bool(positive)
        self.has_zero = self.log and len(positive) < len(finite)
        band = zero_band if self.has_zero else 0.0
        self.zero_px = low_px
        self.low_px = low_px + band if high_px < low_px else low_px + band
        if high_px < low_px:        # a y axis: pixels grow downward
            self.low_px = low_px - band
        self.high_px = high_px
        if self.log:
            lo, hi = math.log10(min(positive)), math.log10(max(positive))
            pad = max(0.06 * (hi - lo), 0.08)
            self.lo, self.hi = lo - pad, hi + pad
            if self.hi - self.lo < 0.6:
                middle = (self.hi + self.lo) / 2
                self.lo, self.hi = middle - 0.3, middle + 0.3
        else:
            lo, hi = (min(finite), max(finite)) if finite else (0.0, 1.0)
            if hi <= lo:
                lo, hi = lo - 0.5 * (abs(lo) or 1.0), hi + 0.5 * (abs(hi) or 1.0)
            step = _nice_step((hi - lo) / 5)
            self.lo = math.floor(lo / step) * step
            self.hi = math.ceil(hi / step) * step
            self.step = step

    def __call__(self, value: float) -> float:
        if self.log:
            if value <= 0:
                return self.zero_px
            t = (math.log10(value) - self.lo) / (self.hi - self.lo)
        else:
            t = (value - self.lo) / (self.hi - self.lo)
        return self.low_px + t * (self.high_px - self.low_px)

    def ticks(self) -> list[tuple[float, str, bool]]:
        """``(value, label, major)``; label "" = an unlabelled minor tick."""
        out: list[tuple[float, str, bool]] = []
        if self.log:
            decades = self.hi - self.lo
            steps = (1, 1.5, 2, 3, 4, 5, 6, 7, 8, 9) if decades <= 1.3 else range(1, 10)
            for k in range(math.floor(self.lo), math.ceil(self.hi) + 1):
                for m in steps:
                    value = m * 10.0 ** k
                    if not self.lo - 1e-9 <= math.log10(value) <= self.hi + 1e-9:
                        continue
                    if m == 1:
                        out.append((value, _tick_label(value), True))
                    else:
                        show = (decades <= 1.3 and m in (1.5, 2, 3, 4, 5, 7)) or (decades <= 2.6 and m in (2, 5))
                        out.append((value, _tick_label(value) if show else "", False))
            if decades > 6:   # label every other decade
                out = [(v, label if round(math.log10(v)) % 2 == 0 else "", major) for v, label, major in out]
            if self.has_zero:
                out.append((0.0, "0", True))
        else:
            value = self.lo
            while value <= self.hi + self.step * 1e-6:
                out.append((value, _tick_label(value), True))
                value += self.step
        return out


def _nice_step(raw: float) -> float:
    exponent = math.floor(math.log10(raw)) if raw > 0 else 0
    for m in (1, 2, 2.5, 5, 10):
        if m * 10 ** exponent >= raw:
            return m * 10 ** exponent
    return 10 ** (exponent + 1)


def _tick_label(value: float) -> str:
    if value == 0:
        return "0"
    if abs(value) >= 1e5 or abs(value) < 1e-3:
        exponent = math.floor(math.log10(abs(value)) + 1e-9)
        mantissa = value / 10 ** exponent
        return f"1e{exponent}" if abs(mantissa - 1) < 1e-6 else f"{mantissa:g}e{exponent}"
    if abs(value) >= 1000:
        return f"{value / 1000:g}k"
    return f"{value:.6g}"


def _panel_series(rows: Sequence[Row], knobs: Sequence[str]) -> list[_Series]:
    series: dict[str, _Series] = {}
    for row in rows:
        if row.knob in knobs:
            entry = series.setdefault(row.series, _Series(row.series, [], COLOURS.get(row.series, INK)))
            entry.points.append((row.x, row.y, row.label))
    return list(series.values())


def overview_series(rows: Sequence[Row]) -> list[_Series]:
    """Each knob's main series, cost and error divided by those of its cheapest setting."""
    groups = {"timestep": [r for r in rows if r.knob == "timestep" and r.series == "max trajectory error"],
              "resolution": [r for r in rows if r.knob == "resolution" and r.in_table],
              "normal": [r for r in rows if r.knob == "normal" and r.series == "noisy surfaces"],
              "precision": [r for r in rows if r.knob in ("float32", "float64") and r.in_table]}
    collision = []
    for kind in ("endpoint", "raycast"):
        members = [r for r in rows if r.knob == kind]
        if members:
            collision.append(dataclasses.replace(
                members[0], x=statistics.fmean(r.x for r in members),
                y=statistics.fmean(r.y for r in members), label=kind))
    groups["collision"] = collision
    out = []
    for knob, members in groups.items():
        if not members:
            continue
        cheapest = min(members, key=lambda r: r.x)
        base_x = cheapest.x if cheapest.x > 0 else 1.0
        base_y = cheapest.y if cheapest.y > 0 else 1.0
        best = min(range(len(members)), key=lambda i: (members[i].y, -i))
        names = [r.knob if knob == "precision" else r.label for r in members]
        points = [(r.x / base_x, r.y / base_y, names[i] if i == best else "") for i, r in enumerate(members)]
        out.append(_Series(OVERVIEW_NAMES[knob], points, COLOURS[knob]))
    return out


def _text(surface, font, text: str, pos: tuple[float, float], colour=INK, anchor: str = "topleft",
          angle: float = 0) -> None:
    image = font.render(text, True, colour)
    if angle:
        import pygame
        image = pygame.transform.rotate(image, angle)
    rect = image.get_rect(**{anchor: (round(pos[0]), round(pos[1]))})
    surface.blit(image, rect)


def _draw_axes(surface, fonts, rect, title: str, xlabel: str, ylabel: str, series: Sequence[_Series], *,
               xlog: bool | None = None, ylog: bool | None = None, legend_at: str = "topright",
               labelled: Iterable[str] | None = None) -> None:
    import pygame
    left, top, width, height = rect
    plot = pygame.Rect(left + 92, top + 44, width - 92 - 24, height - 44 - 74)
    _text(surface, fonts["panel"], title, (left + width / 2, top + 8), anchor="midtop")
    xs = [p[0] for s in series for p in s.points]
    ys = [p[1] for s in series for p in s.points]
    ax = _Axis(xs, plot.left + 12, plot.right - 12, log=xlog)
    ay = _Axis(ys, plot.bottom - 10, plot.top + 12, log=ylog, zero_band=26)
    pygame.draw.rect(surface, (252, 252, 252), plot)
    for value, label, major in ax.ticks():
        px = ax(value)
        if not plot.left <= px <= plot.right:
            continue
        if major:
            pygame.draw.line(surface, GRID, (px, plot.top), (px, plot.bottom))
        pygame.draw.line(surface, INK, (px, plot.bottom), (px, plot.bottom + (7 if major else 4)))
        if label:
            _text(surface, fonts["tick"], label, (px, plot.bottom + 9), anchor="midtop")
    for value, label, major in ay.ticks():
        py = ay(value)
        if not plot.top <= py <= plot.bottom:
            continue
        if major:
            pygame.draw.line(surface, GRID, (plot.left, py), (plot.right, py))
        pygame.draw.line(surface, INK, (plot.left - (7 if major else 4), py), (plot.left, py))
        if label:
            _text(surface, fonts["tick"], label, (plot.left - 10, py), anchor="midright")
    if ay.has_zero:
        zero = ay(0.0)
        pygame.draw.line(surface, (190, 190, 190), (plot.left, zero - 13), (plot.right, zero - 13))
    pygame.draw.rect(surface, INK, plot, 1)
    _text(surface, fonts["label"], xlabel + (" (log)" if ax.log else ""), (plot.centerx, plot.bottom + 40),
          anchor="midtop")
    _text(surface, fonts["label"], ylabel + (" (log)" if ay.log else ""), (left + 14, plot.centery),
          anchor="midleft", angle=90)
    labelled = set(labelled) if labelled is not None else {series[0].name} if series else set()
    drawn: list[list[tuple[float, float, str, float]]] = []
    for entry in series:
        points = [(ax(x), ay(y), label, y) for x, y, label in entry.points if math.isfinite(y)]
        drawn.append(points)
        if len(points) > 1:
            pygame.draw.lines(surface, entry.colour, False, [(p[0], p[1]) for p in points], 3)
        for px, py, label, y in points:
            if ay.log and y <= 0:
                pygame.draw.circle(surface, (255, 255, 255), (px, py), 7)
                pygame.draw.circle(surface, entry.colour, (px, py), 7, 3)
            else:
                pygame.draw.circle(surface, entry.colour, (px, py), 6)
    # Point labels, each at the first of a few spots around its marker that is free.
    taken = [pygame.Rect(round(p[0]) - 7, round(p[1]) - 7, 14, 14) for points in drawn for p in points]
    for entry, points in zip(series, drawn):
        if entry.name not in labelled:
            continue
        for px, py, label, _ in points:
            if not label:
                continue
            image = fonts["point"].render(label, True, entry.colour)
            w, h = image.get_size()
            spots = [(px + 9, py - h - 2), (px + 9, py + 3), (px - w - 9, py - h - 2), (px - w - 9, py + 3),
                     (px - w / 2, py - h - 10), (px - w / 2, py + 10), (px + 12, py - h / 2),
                     (px - w - 12, py - h / 2)]
            spots += [(x, py - h / 2 + d) for d in (h + 4, -h - 4, 2 * h + 8, -2 * h - 8)
                      for x in (px + 12, px - w - 12)]
            spots += [(px + 12 + w / 2, py - h / 2 + d) for d in (h + 4, -h - 4, 0)]
            best, least = None, None
            for sx, sy in spots:   # the first free spot, else the one overlapping least
                box = pygame.Rect(round(sx), round(sy), w, h)
                if not plot.contains(box):
                    continue
                overlap = sum(box.clip(other).width * box.clip(other).height for other in taken)
                if least is None or overlap < least:
                    best, least = box, overlap
                if overlap == 0:
                    break
            if best is None:
                best = pygame.Rect(round(px + 9), round(py - h - 2), w, h)
            surface.blit(image, best)
            taken.append(best)
    # Legend, in the corner that the lines and labels cover least.
    line_height = 24
    legend_width = max(fonts["legend"].size(s.name)[0] for s in series) + 46 if series else 0
    legend_height = line_height * len(series) + 10
    zero = 26 if ay.has_zero else 0
    lefts = {"left": plot.left + 8, "centre": plot.centerx - legend_width // 2,
             "right": plot.right - legend_width - 8}
    tops = {"top": plot.top + 8, "middle": plot.centery - legend_height // 2,
            "bottom": plot.bottom - legend_height - 8 - zero}
    corners = {f"{v}{h}": (x, y) for v, y in tops.items() for h, x in lefts.items()}
    order = [legend_at] + [c for c in corners if c != legend_at]
    samples = []
    for points in drawn:
        for a, b in zip(points, points[1:] or points):
            for t in np.linspace(0.0, 1.0, 25):
                samples.append((a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])))

    def covered(corner: str) -> int:
        box = pygame.Rect(*corners[corner], legend_width, legend_height).inflate(8, 8)
        return sum(box.collidepoint(x, y) for x, y in samples) + 40 * len(box.collidelistall(taken))

    choice = min(order, key=covered)  # ties keep the preferred corner (min is stable)
    box = pygame.Rect(*corners[choice], legend_width, legend_height)
    pygame.draw.rect(surface, (255, 255, 255), box)
    pygame.draw.rect(surface, (180, 180, 180), box, 1)
    for i, entry in enumerate(series):
        y = box.top + 8 + i * line_height + 9
        pygame.draw.line(surface, entry.colour, (box.left + 8, y), (box.left + 30, y), 3)
        pygame.draw.circle(surface, entry.colour, (box.left + 19, y), 5)
        _text(surface, fonts["legend"], entry.name, (box.left + 38, y), anchor="midleft")


def draw_plot(rows: Sequence[Row], path: str | os.PathLike[str], title: str = "What accuracy costs in time") -> None:
    """Accuracy against cost: an overview (all knobs, normalised) and one panel per knob."""
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    import pygame
    pygame.font.init()
    fonts = {"title": pygame.font.Font(None, 40), "panel": pygame.font.Font(None, 28),
             "label": pygame.font.Font(None, 24), "tick": pygame.font.Font(None, 22),
             "point": pygame.font.Font(None, 22), "legend": pygame.font.Font(None, 22),
             "note": pygame.font.Font(None, 23)}
    width, height = 1860, 1160
    surface = pygame.Surface((width, height))
    surface.fill((255, 255, 255))
    _text(surface, fonts["title"], title, (width / 2, 14), anchor="midtop")
    _text(surface, fonts["note"],
          "Error against an exact reference (lower is better) vs the cost measured in the same run; "
          "lower left is better.  Hollow markers on the '0' line: no error at all.",
          (width / 2, 50), (80, 80, 80), anchor="midtop")
    cell_w, cell_h, top = width // 3, (height - 84) // 2, 84
    cells = [(c * cell_w, top + r * cell_h, cell_w, cell_h) for r in range(2) for c in range(3)]
    _draw_axes(surface, fonts, cells[0], "all knobs, relative to their cheapest setting",
               "cost ÷ cost of the cheapest setting", "error ÷ error of the cheapest setting",
               overview_series(rows), xlog=True, ylog=True, legend_at="bottomleft",
               labelled=[OVERVIEW_NAMES[k] for k in OVERVIEW_NAMES])
    legends = {"timestep": "topright", "resolution": "bottomleft", "normal": "topright",
               "endpoint": "bottomleft", "float32": "topleft"}
    for cell, (panel_title, knobs, xlabel, ylabel) in zip(cells[1:], PANELS):
        series = _panel_series(rows, knobs)
        if not series:
            continue
        labelled = [s.name for s in series] if knobs[0] in ("endpoint", "float32", "resolution") else None
        _draw_axes(surface, fonts, cell, panel_title, xlabel, ylabel, series,
                   ylog=False if knobs[0] in ("endpoint", "resolution") else None,
                   legend_at=legends[knobs[0]], labelled=labelled)
    pygame.image.save(surface, str(path))


# ------------------------------------------------------------------ the report
def progress_total(config: Config) -> int:
    rounds = max(config.repeats, 1)
    return len(config.timestep_frames) + 1 + 1 + 5 * rounds


def build_rows(config: Config, progress: Progress | None = None) -> list[Row]:
    """Every knob's rows (plot-only points included; see :func:`table_rows`)."""
    progress = progress if progress is not None else _NoProgress()
    rows: list[Row] = []
    for builder in (timestep_rows, resolution_rows, normal_rows, collision_rows, precision_rows):
        rows.extend(builder(config, progress))
    return rows


def table_rows(rows: Iterable[Row]) -> list[Row]:
    """The rows of the table (one per setting; plot-only points left out)."""
    return [r for r in rows if r.in_table]


def _fmt(value: float) -> str:
    if value == 0:
        return "0"
    if not math.isfinite(value):
        return "—"
    if abs(value) >= 1e4 or abs(value) < 1e-3:
        return f"{value:.3g}"
    return f"{value:.4g}"


def _cost(row: Row) -> str:
    seconds = row.cost
    for unit, scale in (("s", 1.0), ("ms", 1e-3), ("µs", 1e-6), ("ns", 1e-9)):
        if seconds >= scale:
            return f"{seconds / scale:.3g} {unit} / {row.cost_unit}"
    return f"{seconds / 1e-9:.3g} ns / {row.cost_unit}"


def _rate(rate: float | None) -> str:
    if rate is None:
        return "—"
    if rate >= 1e6:
        return f"{rate / 1e6:.3g} M"
    if rate >= 1e3:
        return f"{rate / 1e3:.3g} k"
    return f"{rate:.3g}"


def markdown(rows: Sequence[Row], config: Config, wall_seconds: float) -> str:
    lines = [
        "# Accuracy against cost",
        "",
        f"`python -m benchmarks.tradeoffs{' --quick' if config.name == 'quick' else ''}` "
        f"({config.name} run, {config.repeats} timed repeats, medians; {wall_seconds:.0f} s wall; "
        f"Python {platform.python_version()}, numpy {np.__version__}, {os.cpu_count()} cores). "
        "Errors are against an exact reference, lower is better; every cost comes from the same "
        "scenario as its error. ![plot](tradeoffs.png)",
        "",
        "| knob | setting | error metric | error | more accuracy | cost | particle-steps/s | "
        "ledger imbalance |",
        "|---|---|---|---:|---|---:|---:|---:|",
    ]
    for row in table_rows(rows):
        imbalance = "n/a (no Sandbox)" if row.imbalance is None else str(row.imbalance)
        lines.append(f"| {row.knob} | {row.setting} | {row.metric} | {_fmt(row.error)} | {row.detail} | "
                     f"{_cost(row)} | {_rate(row.rate)} | {imbalance} |")
    lines += [
        "",
        "Cost: wall time per simulated second (`sim s`), per normal, or per particle-step; "
        "particle-steps/s counts the moving pixels of every step over wall time.  See the "
        "docstring of `benchmarks/tradeoffs.py` for every scenario.",
        "",
    ]
    return "\n".join(lines)


def write_report(rows: Sequence[Row], out: str | os.PathLike[str], config: Config,
                 wall_seconds: float = 0.0) -> tuple[Path, Path]:
    """Write ``tradeoffs.md`` and ``tradeoffs.png`` into ``out``; returns their paths."""
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    table = folder / "tradeoffs.md"
    table.write_text(markdown(rows, config, wall_seconds), encoding="utf-8")
    image = folder / "tradeoffs.png"
    draw_plot(rows, image, title=f"What accuracy costs in time ({config.name} run)")
    return table, image


def main(argv: list[str] | None = None) -> tuple[Path, Path]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="small scenarios, 2 repeats (< 1 min)")
    parser.add_argument("--out", default="out/tradeoffs", help="output folder (default: out/tradeoffs)")
    args = parser.parse_args(argv)
    config = QUICK if args.quick else FULL
    start = time.perf_counter()
    progress = Progress(progress_total(config))
    progress.show("starting")
    rows = build_rows(config, progress)
    progress.finish()
    paths = write_report(rows, args.out, config, time.perf_counter() - start)
    print(f"wrote {paths[0]} and {paths[1]} in {time.perf_counter() - start:.1f} s")
    return paths


if __name__ == "__main__":
    main()
