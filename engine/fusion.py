"""The fused physics step: the core motion phases as one system, in as few compiled calls as they allow.

The core systems ``integrate`` (INTEGRATE), ``raycast_collide`` (COLLIDE) and
``stick_or_bounce`` (RESPOND) run one after another with Python between them: each is
dispatched by the step, builds its column tuples, and the respond phase works out on
the numpy path which cells its deposits may write (for the undo).  When the schedule
lets them run back to back (:func:`step_plan`), a kernel path that fuses
(``Kernels.fuses``: the compiled path) runs them as one system instead:

* one compiled call, :func:`motion_scalar`: the integrator (:func:`~engine.physics.integrate_scalar`),
  the ray walk (:func:`~engine.kernels.raycast.raycast_pixels_scalar`) and the list of
  the cells the deposits may write (:func:`deposit_reach_scalar`) -- over
  ``PARALLEL_MIN_ROWS`` rows or more, the integrator and the walk are each a parallel
  call on every core instead, the same result for any thread count;
* the respond twin (:func:`~engine.physics.respond_scalar`) in its own compiled call,
  since the terrain's books (counts, stamps, occupancy) must take its writes before the
  unburial that follows reads them.

The very twins the per-phase path runs, in the same order over the same columns: the
state is the same bit for bit (held by a hypothesis test over random scenes and plugin
sets).

**When.**  The fused system takes the place of a *run* of consecutive core motion
systems (two or three of them, in phase order).  A foreign system the schedule puts
between two of them is moved ahead of the run only when it commutes with every member
it is moved past (:func:`~engine.ecs.schedule.commutes`: declared access, disjoint);
otherwise the run is cut there, and a member left alone runs as its own system.  A
plugin system that writes pixels between integrate and the ray walk (the game's
sprayers) leaves ``[raycast_collide, stick_or_bounce]`` fused; one that declares no
access at all is never moved.  :attr:`Sandbox.schedule` is the schedule as declared;
:attr:`Sandbox.step_plan` the one a step runs.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from pixel_terrain.engine.ecs.schedule import SystemSpec, commutes
from pixel_terrain.engine.kernels.columns import FlightColumns, HitColumns, MotionColumns, RayColumns
from pixel_terrain.engine.kernels import compiled as compiled_kernels
from pixel_terrain.engine.kernels.compiled import twin
from pixel_terrain.engine.kernels.deposit import DEPOSIT_RADIUS, WINDOW_OFFSETS
from pixel_terrain.engine.kernels.raycast import hit_columns, raycast_pixels_scalar, unfilled_hits
from pixel_terrain.engine.physics import (integrate, integrate_scalar, raycast_collide, respond_twin_within,
                                          stick_or_bounce, unbury)

if TYPE_CHECKING:
    from pixel_terrain.engine.sandbox import Sandbox

#: The core motion systems a fused step stands for, in the order they run.
MOTION_SYSTEMS = (integrate, raycast_collide, stick_or_bounce)

_WINDOW_DX = np.ascontiguousarray(WINDOW_OFFSETS[:, 0], dtype=np.int64)
_WINDOW_DY = np.ascontiguousarray(WINDOW_OFFSETS[:, 1], dtype=np.int64)


# ----------------------------------------------------------------- the plan
def step_plan(schedule: tuple[SystemSpec, ...], fuse: bool) -> tuple[SystemSpec, ...]:
    """``schedule`` as a step runs it: with ``fuse``, each run of consecutive core motion
    systems (see the module docstring) replaced by one fused system, the foreign
    systems between them moved ahead of it; without, ``schedule`` itself."""
    if not fuse:
        return schedule
    core = list(MOTION_SYSTEMS)
    plan: list[SystemSpec] = []
    run: list[SystemSpec] = []    # core members of the open run (it runs where it closes)
    moved: list[SystemSpec] = []  # foreign systems met inside it, each commuting with the members before it

    def close() -> None:
        if len(run) >= 2:
            plan.extend(moved)  # ahead of the fused run
            plan.append(fused_spec(tuple(run)))
        else:
            plan.extend(run)  # nothing fused: the order as declared
            plan.extend(moved)
        run.clear()
        moved.clear()

    for spec in schedule:
        member = spec.fn in core
        if member and run and core.index(spec.fn) == core.index(run[-1].fn) + 1:
            run.append(spec)
            continue
        if member:
            close()
            run.append(spec)
            continue
        if run and all(commutes(spec, m) for m in run):
            moved.append(spec)
            continue
        close()
        plan.append(spec)
    close()
    return tuple(plan)


def fused_spec(members: tuple[SystemSpec, ...]) -> SystemSpec:
    """One system that runs ``members`` (consecutive core motion systems) fused."""
    names = tuple(m.name for m in members)
    fns = tuple(m.fn for m in members)
    does = (integrate in fns, raycast_collide in fns, stick_or_bounce in fns)

    scratch = [_NO_REACH]  # the cells deposits may write, listed each step (kept to be reused)

    def fused(sb: Sandbox) -> None:
        run_fused(sb, *does, scratch)

    fused.__qualname__ = fused.__name__ = "fused_" + "_".join(names)
    return SystemSpec(name="+".join(names), phase=members[-1].phase, fn=fused,
                      reads=tuple(sorted({r for m in members for r in m.reads})),
                      writes=tuple(sorted({w for m in members for w in m.writes})),
                      emits=tuple(sorted({e for m in members for e in m.emits})),
                      doc="fused: " + ", then ".join(names))


# ------------------------------------------------------------------ the step
def run_fused(sb: Sandbox, integrates: bool, raycasts: bool, responds: bool, scratch: list[np.ndarray]) -> None:
    """The core motion systems named by the flags (consecutive, the ray walk among them),
    fused: the same state as running those of :func:`~engine.physics.integrate`,
    :func:`~engine.physics.raycast_collide` and :func:`~engine.physics.stick_or_bounce`
    one after another.  ``scratch[0]`` is a buffer for the cells deposits may write
    (replaced by a bigger one when it is too small)."""
    pixels, terrain, kernels = sb.pixels, sb.terrain, sb.kernels
    count = len(pixels)
    if count == 0:
        if raycasts:
            sb.contacts = None
        return
    if not raycasts:
        raise ValueError("a fused run of the core motion systems holds the ray walk (raycast_collide)")
    hits = unfilled_hits(count)
    exact = sb.integrator == "exact"
    dt, gravity = sb.dt, sb.gravity
    fall = 0.5 * gravity * dt * dt  # one Python float, as integrate() makes it
    integrated = not integrates
    if integrates and count >= compiled_kernels.PARALLEL_MIN_ROWS:
        kernels.integrate(pixels, gravity, dt, exact, fall)  # its parallel build, on every core
        integrated = True
    if integrated:
        # The integrator does not run: the columns as the respond phase takes them (writable).
        out = MotionColumns(x=pixels.column("x"), y=pixels.column("y"), prev_x=pixels.column("prev_x"),
                            prev_y=pixels.column("prev_y"), vx=pixels.column("vx"), vy=pixels.column("vy"))
        now = FlightColumns(x=out.x, y=out.y, vx=out.vx, vy=out.vy)
    else:
        now = FlightColumns(x=pixels.x, y=pixels.y, vx=pixels.vx, vy=pixels.vy)  # before fresh_column swaps them
        out = MotionColumns(x=pixels.fresh_column("x"), y=pixels.fresh_column("y"),
                            prev_x=pixels.fresh_column("prev_x"), prev_y=pixels.fresh_column("prev_y"),
                            vx=pixels.fresh_column("vx"), vy=pixels.fresh_column("vy"))
    # The cells deposits may write are listed only for the undo (inside a transaction).
    listing = responds and terrain.in_transaction
    reach = scratch[0] if listing else _NO_REACH
    walk = (terrain.material, terrain.width, terrain.height)
    rays = (sb.traversal == "corner-safe", kernels.occupancy_table(terrain), kernels.first_solid_row(terrain),
            hit_columns(hits))
    if count >= compiled_kernels.PARALLEL_MIN_ROWS:  # the ray walk on every core, on its own; then the reach
        kernels.run(raycast_pixels_scalar, count)(
            *walk, RayColumns(from_x=out.prev_x, from_y=out.prev_y, to_x=out.x, to_y=out.y), *rays)
        listed = kernels.run(deposit_reach_scalar)(*walk, hit_columns(hits), _WINDOW_DX, _WINDOW_DY, reach) \
            if listing else 0
    else:
        listed = kernels.run(motion_scalar)(now, out, gravity, dt, exact, fall, integrated, *walk, *rays, listing,
                                            _WINDOW_DX, _WINDOW_DY, reach)
    if listed > len(reach):  # more than the scratch holds: grow it, list again (nothing was written)
        reach = scratch[0] = np.empty(2 * listed, dtype=np.int64)
        kernels.run(deposit_reach_scalar)(terrain.material, terrain.width, terrain.height, hit_columns(hits),
                                          _WINDOW_DX, _WINDOW_DY, reach)
    if not responds:
        sb.contacts = hits
        return
    may_write = reach[:listed] if listing else None
    fresh = respond_twin_within(sb, hits, may_write)
    sb.contacts = None
    if len(fresh):
        unbury(sb, fresh=np.sort(fresh))  # as stick_or_bounce does


_NO_REACH = np.zeros(0, dtype=np.int64)


@twin
def motion_scalar(now: FlightColumns, out: MotionColumns, gravity: float, dt: float, exact: bool, fall: float,
                  integrated: bool, material: np.ndarray, width: int, height: int, corner_safe: bool,
                  occupancy: np.ndarray, top_row: int, hits: HitColumns, list_reach: bool,
                  window_dx: np.ndarray, window_dy: np.ndarray, reach: np.ndarray) -> int:
    """Integrate (unless ``integrated``) and walk every ray, then (with ``list_reach``)
    list the cells the deposits may write into ``reach``; returns how many there are
    (0 without ``list_reach``; more than ``len(reach)`` means only the first fit)."""
    if not integrated:
        integrate_scalar(now, out, gravity, dt, exact, fall)
    rays = RayColumns(from_x=out.prev_x, from_y=out.prev_y, to_x=out.x, to_y=out.y)
    raycast_pixels_scalar(material, width, height, rays, corner_safe, occupancy, top_row, hits)
    if not list_reach:
        return 0
    return deposit_reach_scalar(material, width, height, hits, window_dx, window_dy, reach)


@twin
def deposit_reach_scalar(material: np.ndarray, width: int, height: int, hits: HitColumns, window_dx: np.ndarray,
                         window_dy: np.ndarray, reach: np.ndarray) -> int:
    """The air cells of the deposit windows (``window_dx``, ``window_dy``: the offsets of
    ``engine.kernels.deposit.WINDOW_OFFSETS``) around the cell before each hit: a
    superset of the cells a respond phase's deposits may write
    (``engine.kernels.deposit.may_deposit_into``).  Written into ``reach`` as far as it
    holds them; returns how many there are."""
    count = 0
    capacity = len(reach)
    for i in range(len(hits.hit)):
        if not hits.hit[i]:
            continue
        x = hits.prev_x[i]
        y = hits.prev_y[i]
        inside = DEPOSIT_RADIUS <= x < width - DEPOSIT_RADIUS and DEPOSIT_RADIUS <= y < height - DEPOSIT_RADIUS
        for k in range(len(window_dx)):
            cx = x + window_dx[k]
            cy = y + window_dy[k]
            if not inside and not (0 <= cx < width and 0 <= cy < height):
                continue
            cell = cx + cy * width
            if material[cell] == 0:
                if count < capacity:
                    reach[count] = cell
                count += 1
    return count
