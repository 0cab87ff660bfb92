"""Fixed timesteps with leftover time (the seed's Step 2, without its demo's two defects).

The seed's demo ran at most one step per frame (slow motion below ~62 fps) and
recomputed the leftover from the current frame only (dropping time).  Here the
leftover is carried across calls and as many steps run as the time allows, up to
``max_steps`` per call; time beyond the cap is dropped on purpose (and counted in
``dropped_seconds``) so that a slow frame cannot cause a spiral of death.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pixel_terrain.engine.limits import as_real

# Float time accumulated from many small frames can fall a hair short of a whole
# step; this tolerance counts such a remainder as a step.
_STEP_EPSILON = 1e-9


def check_dt(dt: object) -> float:
    """A step's length: a finite number of seconds in (0, 1], as a float."""
    number = as_real(dt)
    if not (math.isfinite(number) and 0.0 < number <= 1.0):
        raise ValueError(f"dt must be a finite number of seconds in (0, 1], got {dt!r}")
    return number


@dataclass(slots=True)
class FixedClock:
    dt: float
    max_steps: int = 8
    leftover: float = 0.0
    steps: int = 0
    dropped_seconds: float = 0.0

    def plan(self, seconds: float) -> int:
        """How many steps ``seconds`` more of wall time buys; updates the leftover."""
        number = as_real(seconds)
        finite = math.isfinite(number) and number >= 0
        available = self.leftover + number
        if not finite:
            raise ValueError(f"seconds must be a finite number >= 0, got {seconds!r}")
        # Compare before converting: for huge times available / dt is inf, which int() refuses.
        wanted = available / self.dt + _STEP_EPSILON
        steps = self.max_steps if wanted >= self.max_steps else int(math.floor(wanted))
        self.leftover = max(available - steps * self.dt, 0.0)
        if self.leftover >= self.dt:
            # Only reached when capped: keep less than one step of debt.
            self.dropped_seconds += self.leftover - math.fmod(self.leftover, self.dt)
            self.leftover = math.fmod(self.leftover, self.dt)
        return steps
