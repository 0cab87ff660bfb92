"""Bounce convergence: the exact integrator with bounces against analytic elastic bounces.

Two scenes, restitution 1 and no sticking (a probe material with stickiness 0 and
bounciness 1 on metal, which sets no surface rule), gravity 980 px/s²:

* **floor**: a pixel dropped from rest 40 px above a flat floor (its top edge, the
  plane ``y = FLOOR``).  Analytic: the 1D elastic bounce, period ``2·√(2h/g)``.
* **slope**: a 90° valley of two 45° slopes.  Each slope is the grid's staircase
  (solid where ``x + y ≥ s``, resp. ``y − x ≥ d``); the analytic surface is the
  staircase's mean line (``x + y = s + ½``, resp. ``y − x = d − ½``), the line the
  engine's normal (exact at 45°) is perpendicular to.  In a 90° valley the distances
  ``u``, ``w`` from the two lines are independent 1D elastic bounces under
  ``g/√2`` (a bounce off one wall flips only the velocity along its normal), so the
  analytic path is two 1D bounces.  The pixel starts on the valley's axis moving
  horizontally, with both bounces 40 px high and half a period apart: each wall is
  hit while the other is 40 px away, out of the normal's window.

The error is the distance from the analytic position after ``SECONDS`` (6 s), and the
largest distance over the run; the observed order between two dts is
``log(e₁/e₂) / log(dt₁/dt₂)``.  An error at rounding level (below ``ROUNDING`` px)
has no order to observe: it is reported as None.

    python -m benchmarks.tradeoffs.bounce [--contact impact|cell] [--kernels PATH] [--picture OUT.png]

:func:`convergence` is the function a report calls; :func:`bounce_error` one run.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass

from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.world.materials import Material, MaterialTable, pack_bgra

GRAVITY = 980.0
SECONDS = 6.0
DTS = (1 / 30, 1 / 60, 1 / 120, 1 / 240)
SCENES = ("floor", "slope")
REFERENCES = ("line", "grid")
HEIGHT = 40.0          # px: the drop (floor) and each wall's bounce height (slope)
ROUNDING = 1e-6        # px: an error below this is rounding, with no order to observe

# floor scene
FLOOR = 100            # first solid row
FLOOR_WORLD = (16, 128)
# slope scene: the valley's vertex (of the mean lines) and the staircase constants
SLOPE_WORLD = (200, 160)
_S = 240               # right wall: solid where x + y >= _S
_D = 40                # left wall: solid where y - x >= _D


@dataclass(frozen=True)
class Convergence:
    """Errors of one scene over several dts (px) and the orders observed between them."""

    scene: str
    reference: str                   # "line" (analytic) or "grid" (exact among the cells)
    options: dict
    dts: tuple[float, ...]
    errors: tuple[float, ...]        # distance from the analytic position after SECONDS
    max_errors: tuple[float, ...]    # largest distance over the run
    orders: tuple[float | None, ...]  # between consecutive dts (None: at rounding level)

    @property
    def order(self) -> float | None:
        """The observed order between the smallest two dts' neighbours: the least-squares
        slope of log error on log dt (None when any error is at rounding level)."""
        if any(e < ROUNDING for e in self.errors):
            return None
        xs = [math.log(dt) for dt in self.dts]
        ys = [math.log(e) for e in self.errors]
        mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
        return sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)


def _probe_table() -> MaterialTable:
    table = MaterialTable()
    table.register(Material(9, "probe", (pack_bgra(250, 250, 250),), stickiness=0.0, bounciness=1.0))
    return table


def _one_d_bounce(t: float, height: float, gravity: float, phase: float) -> float:
    """Height above the floor at ``t`` of an elastic 1D bounce ``height`` high whose last
    bounce before ``t = 0`` was ``phase`` seconds earlier."""
    speed = math.sqrt(2.0 * gravity * height)
    period = 2.0 * speed / gravity
    since = math.fmod(t + phase, period)
    return speed * since - 0.5 * gravity * since * since


def _floor_start() -> tuple[float, float, float, float]:
    return FLOOR_WORLD[0] / 2 + 0.5, FLOOR - HEIGHT, 0.0, 0.0


def _floor_exact(t: float) -> tuple[float, float]:
    # From rest at the apex: half a period after a bounce.
    half = math.sqrt(2.0 * HEIGHT / GRAVITY)
    return _floor_start()[0], FLOOR - _one_d_bounce(t, HEIGHT, GRAVITY, half)


_SLOPE_G = GRAVITY / math.sqrt(2.0)
_SLOPE_PERIOD = 2.0 * math.sqrt(2.0 * _SLOPE_G * HEIGHT) / _SLOPE_G


def _slope_point(u: float, w: float) -> tuple[float, float]:
    """The point ``u`` px from the left wall's mean line and ``w`` from the right one's."""
    r2 = math.sqrt(2.0)
    return (r2 * (u - w) + _S - _D + 1) / 2, (_S + _D - r2 * (u + w)) / 2


def _slope_exact(t: float) -> tuple[float, float]:
    # w last bounced a quarter period before t = 0, u three quarters: both at 3/4 height.
    u = _one_d_bounce(t, HEIGHT, _SLOPE_G, 0.75 * _SLOPE_PERIOD)
    w = _one_d_bounce(t, HEIGHT, _SLOPE_G, 0.25 * _SLOPE_PERIOD)
    return _slope_point(u, w)


def _slope_start() -> tuple[float, float, float, float]:
    x, y = _slope_point(0.75 * HEIGHT, 0.75 * HEIGHT)
    speed = math.sqrt(2.0 * _SLOPE_G * HEIGHT)
    return x, y, -speed / math.sqrt(2.0), 0.0


# ------------------------------------------------------------ the grid's exact bounce
def _rising_root(a: float, b: float, c: float) -> float:
    """The positive root of ``a·τ² + b·τ + c`` at which it rises, or inf."""
    disc = b * b - 4.0 * a * c
    if disc < 0.0:
        return math.inf
    root = math.sqrt(disc)
    if b > 0.0:
        tau = 2.0 * c / (-b - root)
    elif a != 0.0:
        tau = (-b + root) / (2.0 * a)
    else:
        return math.inf
    return tau if tau > 0.0 else math.inf


class GridPath:
    """The exact continuous path of a pixel among the cells of a terrain: parabolas from
    face to face of the cells it crosses (every crossing of a grid line solved in closed
    form), reflected about the terrain's normal where it would enter a solid cell.  It is
    what a time-of-impact bounce is exact against: the terrain the engine has, not the
    line it was drawn from."""

    def __init__(self, sb: Sandbox, x: float, y: float, vx: float, vy: float) -> None:
        self.terrain, self.gravity = sb.terrain, sb.gravity
        self.radius, self.window = sb.normal_radius, sb.normal_window
        self.x, self.y, self.vx, self.vy = x, y, vx, vy
        self.cell = (math.floor(x), math.floor(y))
        self.time = 0.0

    def advance_to(self, t_end: float) -> tuple[float, float]:
        g = self.gravity
        while True:
            cx, cy = self.cell
            tx, step = math.inf, (0, 0)
            if self.vx > 0:
                tx, step = (cx + 1 - self.x) / self.vx, (1, 0)
            elif self.vx < 0:
                tx, step = (cx - self.x) / self.vx, (-1, 0)
            down = _rising_root(0.5 * g, self.vy, self.y - (cy + 1))  # through the bottom face
            up = _rising_root(-0.5 * g, -self.vy, cy - self.y)         # through the top face
            tau = min(tx, down, up, t_end - self.time)
            if tau == down and tau < tx:
                step = (0, 1)
            elif tau == up and tau < tx:
                step = (0, -1)
            self.x += self.vx * tau
            self.y += self.vy * tau + 0.5 * g * tau * tau
            self.vy += g * tau
            self.time += tau
            if self.time >= t_end:
                return self.x, self.y
            nxt = (cx + step[0], cy + step[1])
            inside = 0 <= nxt[0] < self.terrain.width and 0 <= nxt[1] < self.terrain.height
            if inside and self.terrain.is_solid(*nxt):
                nx, ny = self.terrain.normal(*nxt, radius=self.radius, window=self.window)
                dot = self.vx * nx + self.vy * ny
                if dot < 0:
                    self.vx -= 2.0 * dot * nx
                    self.vy -= 2.0 * dot * ny
            else:
                self.cell = nxt


def scene_sandbox(scene: str, dt: float, **options: object) -> Sandbox:
    """The scene's world with its pixel, ready to step (``options`` go to the Sandbox)."""
    if scene == "floor":
        sb = Sandbox(*FLOOR_WORLD, dt=dt, gravity=GRAVITY, materials=_probe_table(), settle=False, **options)
        sb.paint_rect(0, FLOOR, FLOOR_WORLD[0], FLOOR_WORLD[1] - FLOOR, "metal")
        x, y, vx, vy = _floor_start()
    elif scene == "slope":
        sb = Sandbox(*SLOPE_WORLD, dt=dt, gravity=GRAVITY, materials=_probe_table(), settle=False, **options)
        width, height = SLOPE_WORLD
        for x in range(width):
            top = min(max(_S - x, 0), max(x + _D, 0))  # the first solid row of column x
            if top < height:
                sb.paint_rect(x, top, 1, height - top, "metal")
        x, y, vx, vy = _slope_start()
    else:
        raise ValueError(f"scene must be one of {SCENES}, got {scene!r}")
    sb.spray(x, y, vx, vy, 1, "probe")
    return sb


def bounce_error(scene: str, dt: float, seconds: float = SECONDS, reference: str = "line",
                 **options: object) -> tuple[float, float]:
    """``(error after seconds, largest error over the run)`` in px for one run, against
    the analytic bounce off the scene's line (``reference="line"``) or the exact path
    among the scene's cells (``"grid"``, :class:`GridPath`)."""
    if reference not in REFERENCES:
        raise ValueError(f"reference must be one of {REFERENCES}, got {reference!r}")
    steps = int(round(seconds / dt))
    worst = 0.0
    with scene_sandbox(scene, dt, **options) as sb:
        exact = _floor_exact if scene == "floor" else _slope_exact
        if reference == "grid":
            exact = GridPath(sb, *(_floor_start() if scene == "floor" else _slope_start())).advance_to
        for k in range(1, steps + 1):
            sb.step()
            if len(sb.pixels) != 1:
                raise AssertionError(f"{scene} at dt={dt}: the probe left the flight (stuck or escaped)")
            ex, ey = exact(k * dt)
            error = math.hypot(float(sb.pixels.x[0]) - ex, float(sb.pixels.y[0]) - ey)
            worst = max(worst, error)
    return error, worst


def convergence(scene: str, dts: tuple[float, ...] = DTS, seconds: float = SECONDS, reference: str = "line",
                **options: object) -> Convergence:
    """Errors of ``scene`` at every dt against ``reference`` (see :func:`bounce_error`)
    and the observed orders (``options`` go to the Sandbox, e.g. ``contact="cell"``,
    ``kernels="scalar"``)."""
    runs = [bounce_error(scene, dt, seconds, reference, **options) for dt in dts]
    errors = tuple(e for e, _ in runs)
    orders: list[float | None] = []
    for (dt1, e1), (dt2, e2) in zip(zip(dts, errors), zip(dts[1:], errors[1:])):
        orders.append(None if min(e1, e2) < ROUNDING else math.log(e1 / e2) / math.log(dt1 / dt2))
    return Convergence(scene=scene, reference=reference, options=dict(options), dts=tuple(dts), errors=errors,
                       max_errors=tuple(m for _, m in runs), orders=tuple(orders))


def table(results: list[Convergence]) -> str:
    """A markdown table of convergence results (one row per scene and options)."""
    dts = results[0].dts
    head = "| scene | against | options | " + " | ".join(f"1/{round(1 / dt)}" for dt in dts) + " | order |"
    lines = [head, "|" + "---|" * (len(dts) + 4)]
    for r in results:
        options = ", ".join(f"{k}={v!r}" for k, v in r.options.items()) or "defaults"
        order = "rounding" if r.order is None else f"{r.order:.2f}"
        lines.append(f"| {r.scene} | {r.reference} | {options} | " + " | ".join(f"{e:.3g}" for e in r.errors)
                     + f" | {order} |")
    return "\n".join(lines)


def trace(scene: str, dt: float, seconds: float = SECONDS, **options: object) -> list[tuple[float, float]]:
    """The probe's position after every step of one run."""
    points = []
    with scene_sandbox(scene, dt, **options) as sb:
        for _ in range(int(round(seconds / dt))):
            sb.step()
            points.append((float(sb.pixels.x[0]), float(sb.pixels.y[0])))
    return points


def picture(path: str, dt: float = 1 / 60) -> None:
    """Draw both scenes at ``dt`` against their analytic paths (matplotlib) into ``path``."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (drop, valley) = plt.subplots(1, 2, figsize=(11, 4.2), dpi=110)
    times = [dt * (k + 1) for k in range(int(round(SECONDS / dt)))]
    fine = [k * 0.002 for k in range(int(SECONDS / 0.002) + 1)]
    drop.plot(fine, [FLOOR - _floor_exact(t)[1] for t in fine], color="0.6", lw=3, label="analytic")
    for contact, colour in (("impact", "tab:blue"), ("cell", "tab:red")):
        ys = [FLOOR - y for _, y in trace("floor", dt, contact=contact)]
        drop.plot(times, ys, color=colour, lw=1, label=f"contact={contact!r}")
    drop.set(title=f"40 px drop, restitution 1, dt = 1/{round(1 / dt)}", xlabel="t (s)",
             ylabel="height above the floor (px)")
    drop.legend(loc="upper right", fontsize=8)
    with scene_sandbox("slope", dt) as sb:
        solid = sb.terrain.material.reshape(sb.terrain.height, sb.terrain.width) != 0
    valley.imshow(solid, cmap="Greys", alpha=0.35, interpolation="nearest", origin="upper",
                  extent=(0, solid.shape[1], solid.shape[0], 0))  # cell (x, y) spans x..x+1, y..y+1
    xs, ys = zip(*(_slope_exact(t) for t in fine))
    valley.plot(xs, ys, color="0.6", lw=3, label="analytic (45° lines)")
    for contact, colour in (("impact", "tab:blue"), ("cell", "tab:red")):
        xs, ys = zip(*trace("slope", dt, contact=contact))
        valley.plot(xs, ys, color=colour, lw=0.8, label=f"contact={contact!r}")
    valley.set(title=f"45° valley, 6 s, dt = 1/{round(1 / dt)}", xlim=(55, 145), ylim=(150, 80), xlabel="x (px)",
               ylabel="y (px)")
    valley.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--contact", action="append", help="contact rule(s) to measure (default: the Sandbox's)")
    parser.add_argument("--kernels", default="auto")
    parser.add_argument("--picture", metavar="OUT.png", help="also draw both scenes at 1/60 against the analytic paths")
    args = parser.parse_args(argv)
    if args.picture:
        picture(args.picture)
    results = []
    for contact in args.contact or [None]:
        options: dict[str, object] = {"kernels": args.kernels}
        if contact is not None:
            options["contact"] = contact
        for scene, reference in (("floor", "line"), ("slope", "line"), ("slope", "grid")):
            results.append(convergence(scene, reference=reference, **options))
    print(table(results))


if __name__ == "__main__":
    main()
