"""esper components of game objects (players, bullets, weapons, emitters).

Moving terrain pixels are *not* entities: there can be hundreds of thousands of
them, so they live as numpy columns in :class:`engine.pixels.PixelStore`.  esper
holds the few game objects, each a plain dataclass component on an entity of the
Sandbox's own world.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(slots=True)
class Position:
    x: float
    y: float


@dataclass(slots=True)
class PreviousPosition:
    x: float
    y: float


@dataclass(slots=True)
class Velocity:
    vx: float = 0.0
    vy: float = 0.0


__all__ = ["Position", "PreviousPosition", "Velocity"]
