"""Emitters (a steady rain of moving pixels over an area) and scripted events.

Both are esper entities in the Sandbox's world, so a scene file can place any number
of them: an :class:`Emitter` emits ``rate`` pixels per second at random points of
its rectangle (by default points of it inside solid are *clogged* and pour nothing:
``emitters_plugin(sandbox, clog=False)`` pours there too); a
:class:`ScriptedExplosion` queues a blast at time ``at`` (seconds of simulated time)
and is then removed.  Randomness comes from ``sandbox.rng``.
Both check their numbers when made (``ValueError`` naming the field), and the
emitter's material is checked against the world's table when it emits (it must
be solid: an emitter creates matter).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import esper
import numpy as np

from pixel_terrain.components import flag_field, name_field, real_field
from pixel_terrain.engine.limits import MAX_COORDINATE, MAX_SPEED
from pixel_terrain.engine.ecs.queries import query_one
from pixel_terrain.engine.ecs.schedule import FIRING, MOVEMENT, Phase, system

if TYPE_CHECKING:
    from pixel_terrain.engine.sandbox import Sandbox

MAX_RATE = 1e7  # pixels per second
CLOGGING = "emitter_clogging"  # the resource holding emitters_plugin's ``clog`` (when it is off)


@dataclass(slots=True)
class Emitter:
    """Emits ``rate`` pixels/s of ``material`` inside the rectangle (x, y, width, height)."""

    x: float
    y: float
    width: float = 1.0
    height: float = 1.0
    rate: float = 1000.0          # pixels per second
    vx: float = 0.0
    vy: float = 0.0
    spread: float = 0.0           # px/s of uniform jitter on each velocity axis
    material: str = "sand"
    backlog: float = 0.0          # fractional pixels carried to the next step
    active: bool = True

    def __post_init__(self) -> None:
        real_field(self, "x", -MAX_COORDINATE, MAX_COORDINATE)
        real_field(self, "y", -MAX_COORDINATE, MAX_COORDINATE)
        real_field(self, "width", 0, MAX_COORDINATE)
        real_field(self, "height", 0, MAX_COORDINATE)
        real_field(self, "rate", 0, MAX_RATE)
        real_field(self, "vx", -MAX_SPEED, MAX_SPEED)
        real_field(self, "vy", -MAX_SPEED, MAX_SPEED)
        real_field(self, "spread", 0, MAX_SPEED)
        name_field(self, "material")
        real_field(self, "backlog", 0, MAX_RATE)
        flag_field(self, "active")


@dataclass(slots=True)
class ScriptedExplosion:
    """Blast at ``(x, y)`` with ``radius`` once the simulated time reaches ``at`` seconds."""

    at: float
    x: float
    y: float
    radius: float
    debris_speed: float = 800.0

    def __post_init__(self) -> None:
        real_field(self, "at", 0, 1e9)
        real_field(self, "x", -MAX_COORDINATE, MAX_COORDINATE)
        real_field(self, "y", -MAX_COORDINATE, MAX_COORDINATE)
        real_field(self, "radius", 0, 1e6)
        real_field(self, "debris_speed", 0, MAX_SPEED)


@system(phase=Phase.INTEGRATE, reads=("materials",), writes=("pixels", "ledger", "rng", "emitters"),
        after=(MOVEMENT, FIRING), in_sets=(FIRING,))
def emit(sb: "Sandbox") -> None:
    """Each active emitter adds its share of pixels for this step (new pixels start next step).

    It fires with the ``firing`` set, after everything that moves and after every other
    member of the set (weapons and sprayers), ordered by set, never by another plugin's
    system name."""
    from pixel_terrain.engine.physics import unbury

    width, height = sb.terrain.width, sb.terrain.height
    for _, emitter in query_one(Emitter):
        if not emitter.active or emitter.rate <= 0:
            continue
        emitter.backlog += emitter.rate * sb.dt
        count = math.floor(emitter.backlog)
        if count == 0:
            continue
        emitter.backlog -= count
        material = sb.materials.resolve(emitter.material, "emitter material")
        if material == 0:  # an emitter of air would count pixels created that never exist
            raise ValueError("emitter material must be solid, got air")
        xs = np.clip(emitter.x + sb.rng.uniform(0.0, emitter.width, count), 0.0, np.nextafter(width, 0))
        ys = np.clip(emitter.y + sb.rng.uniform(0.0, emitter.height, count), 0.0, np.nextafter(height, 0))
        jitter = sb.rng.uniform(-emitter.spread, emitter.spread, (2, count))
        colours = sb.materials.pick_colours(material, count, sb.rng)
        # A spout buried by its own pile is clogged there (unless clogging is off): no
        # pixel is made inside solid, so a world filled up to its spouts stops pouring
        # instead of making matter that has nowhere to go.  (Not for cost: a pixel made
        # where it finds no way out is parked, and waits for almost nothing.)
        if sb.has_resource(CLOGGING) and not sb.resource(CLOGGING):
            air = np.ones(count, dtype=bool)
        else:
            air = ~sb.terrain.are_solid(np.floor(xs).astype(np.int64), np.floor(ys).astype(np.int64))
        poured = int(np.count_nonzero(air))
        if poured == 0:
            continue
        first = len(sb.pixels)
        sb.pixels.add(xs[air], ys[air], emitter.vx + jitter[0][air], emitter.vy + jitter[1][air], material,
                      colours[air], 1)
        sb.ledger.created += poured
        unbury(sb, first)


@system(phase=Phase.INPUT, reads=("clock",), writes=("events",), emits=("explosions",))
def run_events(sb: "Sandbox") -> None:
    """Queue the scripted explosions whose time has come (the explode phase carves them)."""
    now = sb.clock.steps * sb.dt
    for entity, event in query_one(ScriptedExplosion):
        if now + 1e-9 >= event.at:
            sb.queue_explosion(event.x, event.y, event.radius, debris_speed=event.debris_speed)
            esper.delete_entity(entity, immediate=True)


def emitters_plugin(sb: "Sandbox", *, clog: bool = True) -> None:
    """Emitters (``clog``: whether a spout's points inside solid pour nothing; the default)."""
    if not isinstance(clog, bool):
        raise ValueError(f"clog must be True or False, got {clog!r}")
    if not clog:
        # Saved and hashed through the plugin's config, which a load applies again.
        sb.add_resource(CLOGGING, False, saved=False, hashed=False)
    sb.register_component(Emitter, access="emitters")
    sb.add_system(emit)


def events_plugin(sb: "Sandbox") -> None:
    """Register scripted explosions and the ``run_events`` system (blasts at given times)."""
    sb.register_component(ScriptedExplosion, access="events")
    sb.add_system(run_events)
