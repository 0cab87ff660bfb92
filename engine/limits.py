"""Every numeric limit of the framework and the validators that enforce them: one home
for each bound, used by the engine, the components, the systems and the save format.

Each validator names the argument and the accepted range in its ``ValueError``.
"""

from __future__ import annotations

import math

import numpy as np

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


def finite(name: str, value: object) -> float:
    """``value`` as a float, or ``ValueError`` naming ``name`` unless it is a finite real."""
    try:
        number = float(value) if not isinstance(value, bool) and isinstance(  # type: ignore[arg-type]
            value, (int, float, np.integer, np.floating)) else math.nan
    except OverflowError:  # an int beyond float range
        number = math.nan
    if not math.isfinite(number):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return number


def bounded(name: str, value: object, limit: float) -> float:
    """``value`` as a float in ``-limit..limit``, else ``ValueError`` naming ``name``."""
    number = finite(name, value)
    if abs(number) > limit:
        raise ValueError(f"{name} must be a finite number in -{limit:g}..{limit:g}, got {value!r}")
    return number


def integer(name: str, value: object, low: int, high: int | None = None) -> int:
    """``value`` as an int in ``low..high`` (no bool, no float), else ``ValueError``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) \
            or int(value) < low or (high is not None and int(value) > high):
        bound = f"{low}..{high}" if high is not None else f">= {low}"
        raise ValueError(f"{name} must be an int {bound}, got {value!r}")
    return int(value)
