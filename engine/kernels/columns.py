"""Named groups of the arrays the batch twins take, so no call can swap two same-typed columns.

A twin that reads a dozen float64 columns used to take them positionally; a call that
passed ``prev_x`` where ``x`` was meant ran, silently wrong.  These named tuples group
them by what they are, and a twin reads them by name (``pixels.prev_x``).  They are
plain :class:`typing.NamedTuple` classes, which numba compiles as it compiles tuples:
the compiled path is still the scalar code itself (see ``engine.kernels.compiled``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class MotionColumns(NamedTuple):
    """A moving pixel's position, previous position and velocity (float64, one entry a pixel)."""

    x: np.ndarray
    y: np.ndarray
    prev_x: np.ndarray
    prev_y: np.ndarray
    vx: np.ndarray
    vy: np.ndarray


class FlightColumns(NamedTuple):
    """A moving pixel's position and velocity (float64, one entry a pixel)."""

    x: np.ndarray
    y: np.ndarray
    vx: np.ndarray
    vy: np.ndarray


class RayColumns(NamedTuple):
    """Rays between float positions (float64, one entry a ray): from ``from_*`` to ``to_*``."""

    from_x: np.ndarray
    from_y: np.ndarray
    to_x: np.ndarray
    to_y: np.ndarray


class PixelColumns(NamedTuple):
    """Every column of the moving pixels (``engine.world.pixels.PixelStore``), its
    ``parked`` cache too (int64: 0, or the terrain revision it parked at plus one)."""

    x: np.ndarray
    y: np.ndarray
    prev_x: np.ndarray
    prev_y: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    material: np.ndarray
    mass: np.ndarray
    colour: np.ndarray
    parked: np.ndarray


class ParkingGrid(NamedTuple):
    """What a waiting pixel needs to know whether terrain near it changed since it parked:
    the terrain's per-chunk near-change stamps (``Terrain.near_change_stamp``,
    ``chunks_wide`` a row of ``chunk``-cell chunks) and its revision now (``revision``)."""

    near_stamp: np.ndarray
    chunks_wide: int
    chunk: int
    revision: int


class HitColumns(NamedTuple):
    """The columns of a :class:`~engine.kernels.raycast.RayHits`: one entry a ray."""

    hit: np.ndarray
    step: np.ndarray
    hit_x: np.ndarray
    hit_y: np.ndarray
    prev_x: np.ndarray
    prev_y: np.ndarray


class TerrainGrid(NamedTuple):
    """The terrain's cell arrays (flat, row-major) and its size."""

    material: np.ndarray
    colour: np.ndarray
    loose: np.ndarray
    width: int
    height: int


class SurfaceRules(NamedTuple):
    """Stickiness and bounciness: per moving material, per hit material (``surface_*``)
    and per cell (``cell_*``, float32; empty when the world has no overrides); NaN = not set."""

    stickiness: np.ndarray
    surface_stickiness: np.ndarray
    bounciness: np.ndarray
    surface_bounciness: np.ndarray
    cell_stickiness: np.ndarray
    cell_bounciness: np.ndarray


class DepositWindow(NamedTuple):
    """Where a deposit looks for room: ``engine.kernels.deposit.WINDOW_OFFSETS`` and its index."""

    offsets: np.ndarray
    offset_index: np.ndarray


class ContactRule(NamedTuple):
    """How a bounce is timed (``Sandbox(contact=...)``, see ``engine.physics``): ``impact``
    finds the time of impact on the step's parabola and flies the rest of the step
    (``dt`` long steps; the rest is checked with the ``corner_safe`` walk); False is the
    seed's cell rule (the last air cell, the rest of the step dropped)."""

    impact: bool
    dt: float
    corner_safe: bool
