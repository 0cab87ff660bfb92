"""Players and what drives them: the intent a controller hands over, the controller, the
player's body and movement rules."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

from pixel_terrain.components.fields import flag_field, int_field, name_field, real_field
from pixel_terrain.engine.limits import MAX_COORDINATE, MAX_SPEED

if TYPE_CHECKING:
    from pixel_terrain.engine.sandbox import Sandbox


@dataclass(slots=True)
class Intent:
    """What a controller wants this step, in plain numbers (no pygame)."""

    move: int = 0            # -1 left, 0 none, +1 right
    jump: bool = False
    aim_x: float = 0.0       # world coordinates of the aim point
    aim_y: float = 0.0
    fire: bool = False
    spray: bool = False
    spray_material: str = "sand"
    switch: int = 0          # -1 previous weapon, +1 next weapon, 0 keep
    select: int | str | None = None  # a weapon to take: arsenal index or Weapon.name (None: keep)

    def __post_init__(self) -> None:
        check_intent(self)


def check_intent(intent: "Intent") -> "Intent":
    """Check every field of ``intent`` (ValueError naming it); returns the intent."""
    if not isinstance(intent, Intent):
        raise ValueError(f"an intent source must return an Intent, got {intent!r}")
    int_field(intent, "move", -1, 1)
    flag_field(intent, "jump")
    real_field(intent, "aim_x", -MAX_COORDINATE, MAX_COORDINATE)
    real_field(intent, "aim_y", -MAX_COORDINATE, MAX_COORDINATE)
    flag_field(intent, "fire")
    flag_field(intent, "spray")
    name_field(intent, "spray_material")
    int_field(intent, "switch", -1000, 1000)
    if intent.select is not None:
        if isinstance(intent.select, str):
            if not intent.select:
                raise ValueError("Intent.select must be None, an arsenal index 0..1000 or a weapon name, got ''")
        else:
            try:
                int_field(intent, "select", 0, 1000)
            except ValueError:
                raise ValueError(f"Intent.select must be None, an arsenal index 0..1000 or a weapon name, "
                                 f"got {intent.select!r}") from None
    return intent


class IntentSource(Protocol):
    """Anything that decides a player's intent each step: a keyboard, a script, a replay."""

    def intent(self, sandbox: Sandbox, entity: int) -> Intent: ...


@dataclass(slots=True)
class Controlled:
    """The entity's Intent is refreshed from ``source`` in the input phase."""

    source: IntentSource


#: Largest walkable slope a player may be given (deg): steeper is a wall, not a climb.
MAX_CLIMB_SLOPE = 85.0


@dataclass(slots=True)
class Player:
    """A box that runs, jumps, climbs and collides with the terrain.

    The climb (Worms-style): a blocked step sideways may rise up to ``step_up`` px,
    but only while the ground over the next half box width rises no steeper than
    ``max_slope`` degrees (rough 2-3 px steps on a 45 degree hill walk; a cliff does
    not).  The collision footprint narrows at the feet to ``foot_width`` columns under
    the centre, with sides steeper than ``max_slope``, so on any walkable slope the box
    stands on the ground under its centre instead of hanging by a corner.

    Blasts push: an explosion of radius ``R`` gives a player within
    ``knockback_reach * R`` of it (nearest point of the box) a speed of
    ``knockback * R * (1 - distance / reach)`` px/s away from the blast centre, the
    direction tilted up by ``knockback_lift`` (a blast throws players up and away).
    """

    width: int = 15
    height: int = 15
    run_accel: float = 40.0      # px/s added per step while a direction is held
    run_speed: float = 500.0     # px/s, top running speed
    jump_speed: float = 500.0    # px/s, upward speed of a jump
    friction: float = 0.8        # horizontal speed kept per step on the ground with no direction held
    step_up: int = 4             # px a walking box may rise in one column
    on_ground: bool = False
    max_slope: float = 50.0      # deg: steepest ground the box walks up without a jump
    foot_width: int = 1          # columns of the footprint's bottom row, centred
    knockback: float = 8.0       # px/s of push per px of blast radius, at the blast centre
    knockback_reach: float = 2.0  # blasts push out to this multiple of their radius
    knockback_lift: float = 0.5  # upward tilt of the push: (away + lift * up), normalised

    def __post_init__(self) -> None:
        int_field(self, "width", 1, 1024)
        int_field(self, "height", 1, 1024)
        real_field(self, "run_accel", 0, MAX_SPEED)
        real_field(self, "run_speed", 0, MAX_SPEED)
        real_field(self, "jump_speed", 0, MAX_SPEED)
        real_field(self, "friction", 0, 1)
        int_field(self, "step_up", 0, 1024)
        flag_field(self, "on_ground")
        real_field(self, "max_slope", 0, MAX_CLIMB_SLOPE)
        int_field(self, "foot_width", 1, self.width)
        real_field(self, "knockback", 0, 1e4)
        real_field(self, "knockback_reach", 0, 100, low_open=True)
        real_field(self, "knockback_lift", 0, 10)
