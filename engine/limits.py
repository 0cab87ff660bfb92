"""The framework's shared numeric limits and the validators that enforce them: one home
for each bound that more than one module uses (the engine, the components, the systems
and the save format).  A bound that only one module knows of stays beside its rule
(``MAX_NORMAL_RADIUS`` in ``engine.kernels.normals``, a replay's frame limits in
``systems.replay``).

Each validator names the argument and the accepted range in its ``ValueError`` and
returns the value converted (a float, an int, a bool).  Modules with checks of their
own (cell coordinates, a step's ``dt``, a component's fields) build them from these.
"""

from __future__ import annotations

import math
from typing import Any, TypeGuard

import numpy as np

# World size.  At most 2^26 cells (an 8192×8192 world, or 32768×2048): the terrain
# then holds 320 MiB (a uint8 material and a uint32 colour per cell), and every
# operation works in memory proportional to the cells it touches.  Larger worlds are
# refused up front rather than failing later with MemoryError.
MAX_WORLD_SIDE = 1 << 15  # coordinates stay exact in float32 pixel maths and int64 indices
MAX_WORLD_CELLS = 1 << 26
# Cell coordinates given to queries: far outside any world, and small enough that
# index arithmetic (x + y * width, a normal's window) stays exact in int64.
MAX_CELL_COORDINATE = 1 << 40

MAX_STEPS_PER_CALL = 1_000_000
MAX_SPRAY = 10_000_000
# Bounds that keep every product in the physics finite in float64 (a speed squared,
# a coordinate plus a radius); far beyond any game (the world is at most 32768 px).
MAX_SPEED = 1e6          # px/s: speeds up to 10^6 stay exact
MAX_COORDINATE = 1e9     # px, for blast centres and entity positions
MAX_RADIUS = 1e6         # px
MAX_GRAVITY = 1e6        # px/s²
MAX_SPREAD = 2.0         # jitter as a fraction of the speed: sprayed speeds stay <= 3 * MAX_SPEED
MAX_SETTLE_RATE = 10_000.0  # settle passes per simulated second: at dt = 1 s, 10^4 passes in a step

# Entities and the game objects components describe (checked when a component is made,
# so a save that loads can run).  A save holds ids up to MAX_ENTITY_ID (the loader
# recreates every id up to the highest).
MAX_ENTITY_ID = 1 << 22
MAX_BOMBLETS = 256             # bomblets one splitting bullet throws
MAX_COUNT = 1_000_000_000      # a bounded count: bounces, penetrated cells, an arsenal's index
MAX_SECONDS = 1e9              # s: fuses, timers
MAX_ARSENAL = 1024             # weapons one arsenal holds


def is_int(value: object) -> TypeGuard[int | np.integer[Any]]:
    """An int or numpy integer, never a bool (``True`` is an int to Python, never a count)."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def as_real(value: object) -> float:
    """``value`` as a float; NaN unless it is a real number (no bool) within float range."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        return math.nan
    try:
        return float(value)
    except OverflowError:  # an int beyond float range, such as 10**400
        return math.nan


def finite(name: str, value: object) -> float:
    """``value`` as a float, or ``ValueError`` naming ``name`` unless it is a finite real."""
    number = as_real(value)
    if not math.isfinite(number):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return number


def bounded(name: str, value: object, limit: float) -> float:
    """``value`` as a float in ``-limit..limit``, else ``ValueError`` naming ``name``."""
    number = finite(name, value)
    if abs(number) > limit:
        raise ValueError(f"{name} must be a finite number in -{limit:g}..{limit:g}, got {value!r}")
    return number


def number_in(name: str, value: object, low: float, high: float, *, low_open: bool = False) -> float:
    """``value`` as a float in ``low..high`` (``(low, high]`` if ``low_open``), else
    ``ValueError`` naming ``name`` and the range."""
    number = as_real(value)
    if not (math.isfinite(number) and (low < number if low_open else low <= number) and number <= high):
        accepted = f"({low:g}, {high:g}]" if low_open else f"{low:g}..{high:g}"
        raise ValueError(f"{name} must be a finite number in {accepted}, got {value!r}")
    return number


def positive(name: str, value: object) -> float:
    """``value`` as a finite float ``> 0``, else ``ValueError`` naming ``name``."""
    number = as_real(value)
    if not (math.isfinite(number) and number > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return number


def integer(name: str, value: object, low: int, high: int | None = None) -> int:
    """``value`` as an int in ``low..high`` (no bool, no float; no upper bound when
    ``high`` is None), else ``ValueError`` saying "an int in low..high" or "an int >= low"."""
    if not is_int(value) or int(value) < low or (high is not None and int(value) > high):
        bound = f"in {low}..{high}" if high is not None else f">= {low}"
        raise ValueError(f"{name} must be an int {bound}, got {value!r}")
    return int(value)


def flag(name: str, value: object) -> bool:
    """``value`` as a bool (Python or numpy), else ``ValueError`` naming ``name``."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def rgb_triple(name: str, value: object) -> tuple[int, int, int]:
    """``value`` as three ints R, G, B in 0..255, else ``ValueError`` naming ``name``."""
    try:
        channels = tuple(int(v) for v in value)  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        channels = ()
    if len(channels) != 3 or not all(0 <= v <= 255 for v in channels):
        raise ValueError(f"{name} must be three ints R,G,B in 0..255, got {value!r}")
    return channels[0], channels[1], channels[2]


def one_of(name: str, value: object, choices: tuple[object, ...]) -> object:
    """``value`` if it is one of ``choices``, else ``ValueError`` listing them."""
    if value not in choices:
        raise ValueError(f"{name} must be one of {choices}, got {value!r}")
    return value
