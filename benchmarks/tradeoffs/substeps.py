"""Knob: substeps (``dt``) × ``max_steps_per_advance``, on an overloaded clock.

Scene **busy frames**: the suite's bounce box (steady work: every contact a bounce)
driven by a game loop that feeds ``advance()`` the time its previous frame took, as a
game does, on a machine ``OVERLOAD`` times too slow for the default: each frame lasts a
fixed ``RENDER_MS`` plus, per step it ran, ``OVERLOAD`` × 1/60 s scaled by that dt's
*measured* cost per step on the suite's bounce box (relative to the default dt's, repeat
by repeat).  The engine's own clock decides the steps and drops what its cap refuses
(``clock.dropped_seconds``); the next frame is as long as this one took -- the spiral of
death a cap exists to stop.  Nothing is a formula: the run is the clock under that load.
Measured over the second half of the frames (the steady state), once per timing
repeat of the suite:

* error: simulated seconds dropped per second of frames (0 = real time; 0.5 = the game
  runs at half speed);
* cost: the frame time under overload (ms; a long frame is a game that stalls);
* beside them: the time dropped at plain 30 fps frames (``advance(1/30)`` each frame)
  and the steps each overloaded frame ran.
"""

from __future__ import annotations

import statistics

from pixel_terrain.engine import Sandbox

from benchmarks.tradeoffs.common import Knob, Measure, Point, Progress, dt_label, is_default
from benchmarks.tradeoffs.config import Config
from benchmarks.tradeoffs.suite import SuiteCosts, scenes

KEY = "substeps"
TITLE = "substeps × max_steps_per_advance"
FRAME = 1 / 30
RENDER_MS = 8.0      # the rest of a frame (drawing, game logic), wall ms
OVERLOAD = 1.25      # a default step takes 1.25 × its dt of wall time on the overloaded machine
SCENE = "bounce box"


def _scene(config: Config):
    return next(s for s in scenes(config) if s.name == SCENE)


def frames_run(dt: float, cap: int, config: Config, step_ms: float | None) -> dict:
    """The game loop on the overloaded clock (each step costing ``step_ms`` of frame
    time), or at plain 30 fps frames (``step_ms`` None)."""
    scene = _scene(config)
    with Sandbox(*scene.size, seed=21, dt=dt, max_steps_per_advance=cap) as sb:
        scene.build(sb)
        frame = FRAME
        half = config.substep_frames // 2
        fed = dropped0 = 0.0
        frames: list[float] = []
        steps: list[int] = []
        for k in range(config.substep_frames):
            if k == half:
                dropped0, fed = sb.clock.dropped_seconds, 0.0
            ran = sb.advance(frame)
            fed += frame
            if k >= half:
                frames.append(frame)
                steps.append(ran)
            if step_ms is not None:
                frame = (RENDER_MS + ran * step_ms) / 1e3
        return {"dropped": (sb.clock.dropped_seconds - dropped0) / fed, "frame_ms": 1e3 * statistics.mean(frames),
                "steps": statistics.mean(steps), "imbalance": abs(sb.census().imbalance)}


def settings(config: Config) -> list[dict]:
    return [{"dt": dt} for dt in config.substep_dts]    # the suite measures each dt's cost per step


def measure(config: Config, progress: Progress, costs: SuiteCosts) -> Knob:
    knob = Knob(
        key=KEY, title=TITLE,
        scene=(f"busy frames: the bounce box under a game loop on a machine where a default step takes "
               f"{OVERLOAD:g}× its dt, {config.substep_frames} frames (the second half measured)"),
        error_name="simulated s dropped per s of frames (overloaded)",
        cost_unit="ms per frame under overload",
        reference="real time (nothing dropped)", log_error=False,
        extra_names=["dropped at 30 fps frames", "steps per overloaded frame"], huge_scene="")
    default_dt = 1 / 60
    settings_ = [(dt, cap) for dt in config.substep_dts for cap in config.step_caps]
    progress.describe("substeps")
    plain = {(dt, cap): frames_run(dt, cap, config, None) for dt, cap in settings_}
    base = costs.scene({}, SCENE).samples
    for dt, cap in settings_:
        mine = costs.scene({"dt": dt}, SCENE).samples
        # ms per step at dt over ms per step at the default dt, repeat by repeat
        runs = [frames_run(dt, cap, config, OVERLOAD * 1e3 * default_dt * (m * dt) / (b * default_dt))
                for m, b in zip(mine, base)]
        knob.points.append(Point(
            label=f"{dt_label(dt)}×{cap}", setting=f"dt={dt_label(dt)} s, max_steps_per_advance={cap}",
            error=Measure([r["dropped"] for r in runs]), cost=Measure.timings([r["frame_ms"] for r in runs]),
            series=f"dt {dt_label(dt)}",
            extra={"dropped at 30 fps frames": plain[(dt, cap)]["dropped"],
                   "steps per overloaded frame": Measure([r["steps"] for r in runs])},
            imbalance=max([r["imbalance"] for r in runs] + [plain[(dt, cap)]["imbalance"]]),
            default=is_default({"dt": dt, "max_steps_per_advance": cap}),
            options={"dt": dt, "max_steps_per_advance": cap}))
    progress.step()
    knob.notes.append(f"The overloaded loop: each frame lasts {RENDER_MS:g} ms plus {OVERLOAD:g} × 1/60 s per step "
                      f"at the default dt (a finer dt's step costs what the suite measured for it, relative to "
                      f"that); the engine's clock runs the steps and drops the rest.  30 fps frames: advance(1/30) "
                      f"each frame.")
    return knob
