"""Surface normals from the terrain around a point (the seed's Step 1).

Sum the offsets of the solid cells in a window around the point, reverse and
normalise: the normal points away from the mass of solid nearby.  The window is
``window="square"`` (the seed's ``(2r+1)²`` cells) or ``"round"`` (the cells within
``r + 0.5`` of the point, i.e. ``ox² + oy² <= r² + r``).  A square window weighs the
diagonals more than the axes and biases slopes between them (measured: up to 6.6°
off on a 30° slope); the round one is nearly isotropic (see docs/rules/physics.md,
"Normals", for the measured errors).

The seed divides by the length of that sum, which is zero when the window is
uniform (all solid or all air), holds an isolated pixel, or is symmetric (a
checkerboard).  Here such a window is *degenerate*: the normal is the documented
fallback ``(0, -1)`` ("up", y grows downward) and the ``degenerate`` flag is set
so that callers with better information (a bouncing pixel knows where it came
from) can choose their own.  No input gives NaN.

:func:`normal_scalar` is the seed's loop; :func:`normals` is its vectorised twin
and agrees with it exactly (both sum integers and divide by the same square root).
"""

from __future__ import annotations

import math

import numpy as np

from pixel_terrain.engine.kernels.compiled import leaf
from pixel_terrain.engine.limits import integer, one_of

DEFAULT_NORMAL_RADIUS = 4
NORMAL_WINDOWS = ("round", "square")
DEFAULT_NORMAL_WINDOW = "round"
MAX_NORMAL_RADIUS = 16
FALLBACK_NORMAL = (0.0, -1.0)


def check_radius(radius: int, name: str = "radius") -> int:
    """A normal's window radius: an int in 1..MAX_NORMAL_RADIUS."""
    return integer(name, radius, 1, MAX_NORMAL_RADIUS)


def check_window(window: str, name: str = "window") -> str:
    """A normal's window shape: one of NORMAL_WINDOWS."""
    one_of(name, window, NORMAL_WINDOWS)
    return window


@leaf
def normal_scalar(material: np.ndarray, width: int, height: int, x: int, y: int,
                  radius: int = DEFAULT_NORMAL_RADIUS,
                  window: str = DEFAULT_NORMAL_WINDOW) -> tuple[float, float, bool]:
    """``(nx, ny, degenerate)`` at cell ``(x, y)``; cells outside the world are air."""
    avg_x = 0
    avg_y = 0
    reach = radius * radius + radius if window == "round" else 2 * radius * radius
    for oy in range(-radius, radius + 1):
        for ox in range(-radius, radius + 1):
            if ox * ox + oy * oy > reach:
                continue
            cx = x + ox
            cy = y + oy
            if 0 <= cx < width and 0 <= cy < height and material[cx + cy * width] != 0:
                avg_x -= ox
                avg_y -= oy
    if avg_x == 0 and avg_y == 0:
        return FALLBACK_NORMAL[0], FALLBACK_NORMAL[1], True
    length = math.sqrt(avg_x * avg_x + avg_y * avg_y)
    return avg_x / length, avg_y / length, False


def normals(material: np.ndarray, width: int, height: int, xs: np.ndarray, ys: np.ndarray,
            radius: int = DEFAULT_NORMAL_RADIUS,
            window: str = DEFAULT_NORMAL_WINDOW) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vectorised :func:`normal_scalar` for int arrays ``xs``, ``ys``: ``(nx, ny, degenerate)``."""
    xs = np.asarray(xs, dtype=np.int64)
    ys = np.asarray(ys, dtype=np.int64)
    offsets = np.arange(-radius, radius + 1, dtype=np.int64)
    # (points, window) grids of the cells around each point.
    cell_x = xs[:, None, None] + offsets[None, None, :]
    cell_y = ys[:, None, None] + offsets[None, :, None]
    cell_x, cell_y = np.broadcast_arrays(cell_x, cell_y)
    inside = (cell_x >= 0) & (cell_x < width) & (cell_y >= 0) & (cell_y < height)
    solid = np.zeros(cell_x.shape, dtype=bool)
    solid[inside] = material[cell_x[inside] + cell_y[inside] * width] != 0
    if window == "round":
        solid &= (offsets[None, :, None] ** 2 + offsets[None, None, :] ** 2) <= radius * radius + radius
    sum_x = -(solid * offsets[None, None, :]).sum(axis=(1, 2))
    sum_y = -(solid * offsets[None, :, None]).sum(axis=(1, 2))
    degenerate = (sum_x == 0) & (sum_y == 0)
    length = np.sqrt((sum_x * sum_x + sum_y * sum_y).astype(np.float64))
    safe = np.where(degenerate, 1.0, length)
    nx = np.where(degenerate, FALLBACK_NORMAL[0], sum_x / safe)
    ny = np.where(degenerate, FALLBACK_NORMAL[1], sum_y / safe)
    return nx, ny, degenerate
