"""Where a game object is and how fast it moves: position, previous position, velocity."""

from __future__ import annotations

from dataclasses import dataclass

from pixel_terrain.components.fields import real_field
from pixel_terrain.engine.limits import MAX_COORDINATE, MAX_SPEED


@dataclass(slots=True)
class Position:
    """Centre of a game object, px (y grows downward)."""

    x: float
    y: float

    def __post_init__(self) -> None:
        real_field(self, "x", -MAX_COORDINATE, MAX_COORDINATE)
        real_field(self, "y", -MAX_COORDINATE, MAX_COORDINATE)


@dataclass(slots=True)
class PreviousPosition:
    """Where the object was at the start of the step (the ray runs from here)."""

    x: float
    y: float

    def __post_init__(self) -> None:
        real_field(self, "x", -MAX_COORDINATE, MAX_COORDINATE)
        real_field(self, "y", -MAX_COORDINATE, MAX_COORDINATE)


@dataclass(slots=True)
class Velocity:
    """Velocity in px/s; each component finite and within ``±MAX_SPEED`` (``engine.limits``)."""

    vx: float = 0.0
    vy: float = 0.0

    def __post_init__(self) -> None:
        real_field(self, "vx", -MAX_SPEED, MAX_SPEED)
        real_field(self, "vy", -MAX_SPEED, MAX_SPEED)
