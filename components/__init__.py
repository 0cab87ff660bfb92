"""esper components of game objects: players, bullets, weapons and what they share.

Moving terrain pixels are *not* entities: there can be hundreds of thousands of
them, so they live as numpy columns in :class:`engine.world.pixels.PixelStore`.  esper
holds the few game objects, each a plain dataclass component on an entity of the
Sandbox's own world.  Defaults are the seed demo's constants.

Every component checks its numbers when it is made (``__post_init__``): a value
that is not finite, of the wrong type or out of range raises ``ValueError`` naming
the component and the field, so bad input stops where it enters instead of
failing a system mid-step.  Systems write these fields every step, so later
assignments are not re-checked; :func:`check_intent` re-checks an intent when a
controller hands it over.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

from pixel_terrain.engine.ecs.queries import ENTITY_REF
from pixel_terrain.engine.limits import MAX_COORDINATE, MAX_SPEED, flag, int_in, is_int, number_in

if TYPE_CHECKING:
    from pixel_terrain.engine.sandbox import Sandbox

# Field checks for ``__post_init__``: each names ``Component.field`` in its error (the
# rules are the shared validators of engine.limits) and stores the converted value.
def _label(owner: object, name: str) -> str:
    return f"{type(owner).__name__}.{name}"


def real_field(owner: object, name: str, low: float, high: float, *, low_open: bool = False) -> None:
    """Check ``owner.name`` is a finite real number in ``low..high`` (stored as float)."""
    number = number_in(_label(owner, name), getattr(owner, name), low, high, low_open=low_open)
    object.__setattr__(owner, name, number)


def int_field(owner: object, name: str, low: int, high: int) -> None:
    """Check ``owner.name`` is an int in ``low..high`` (stored as int)."""
    object.__setattr__(owner, name, int_in(_label(owner, name), getattr(owner, name), low, high))


def flag_field(owner: object, name: str) -> None:
    """Check ``owner.name`` is a bool (stored as bool)."""
    object.__setattr__(owner, name, flag(_label(owner, name), getattr(owner, name)))


def name_field(owner: object, name: str) -> None:
    """Check ``owner.name`` is a material name or id (resolved later, by the material table)."""
    value = getattr(owner, name)
    if not isinstance(value, str) and not is_int(value):
        raise ValueError(f"{_label(owner, name)} must be a material name or id, got {value!r}")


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


@dataclass(slots=True)
class Bullet:
    """A projectile: flies like a moving pixel (``gravity_scale`` of gravity) and, when it
    bursts, blasts a disc of ``radius`` px with debris at ``debris_speed`` (0 = no blast).

    What happens on a hit is data on further components (the *bullet traits*):
    :class:`Penetrating`, :class:`Bouncing`, :class:`Fuse`, :class:`Splitting`.  A bullet
    with none of them bursts in the first solid cell it meets.
    """

    radius: float = 60.0          # explosion radius, px
    debris_speed: float = 800.0
    owner: int = field(default=0, metadata=ENTITY_REF)  # entity that fired it
    gravity_scale: float = 1.0

    def __post_init__(self) -> None:
        real_field(self, "radius", 0, 1e6)
        real_field(self, "debris_speed", 0, MAX_SPEED)
        real_field(self, "gravity_scale", -1e3, 1e3)


@dataclass(slots=True)
class HeldBy:
    """A weapon entity is carried by ``holder``: it fires from the holder's position
    toward the holder's aim, when the holder's intent says so."""

    holder: int = field(metadata=ENTITY_REF)


@dataclass(slots=True)
class Weapon:
    """Fires bullets toward the aim point, at its rate, from an optional magazine.

    Components on the weapon entity whose class sets ``bullet_trait = True`` (such as
    :class:`Penetrating` or :class:`Bouncing`) are copied onto every bullet it fires:
    a weapon's behaviour on hit is data on the weapon entity.
    """

    fire_interval: float = 0.150   # s between shots
    muzzle_speed: float = 2000.0   # px/s
    radius: float = 60.0           # explosion radius of its bullets
    name: str = "rifle"
    pellets: int = 1               # bullets per shot (a shotgun fires several)
    spread: float = 0.0            # rad: each pellet's direction is jittered within ±spread
    magazine: int = 0              # rounds per magazine; 0 = no magazine (fires forever)
    reload_time: float = 0.0       # s to refill an empty magazine
    rounds: int = 0                # rounds left in the magazine
    reload_left: float = 0.0       # s until the reload completes
    cooldown: float = 0.0          # s until the next shot

    def __post_init__(self) -> None:
        # A zero interval would fire forever within one step.
        real_field(self, "fire_interval", 0, 1e6, low_open=True)
        real_field(self, "muzzle_speed", 0, MAX_SPEED)
        real_field(self, "radius", 0, 1e6)
        int_field(self, "pellets", 1, 1000)
        real_field(self, "spread", 0, math.pi)
        int_field(self, "magazine", 0, 1_000_000)
        real_field(self, "reload_time", 0, 1e6)
        int_field(self, "rounds", 0, 1_000_000)
        real_field(self, "reload_left", 0, 1e6)
        real_field(self, "cooldown", -1e6, 1e6)
        if self.magazine and not self.rounds and not self.reload_left:
            self.rounds = self.magazine


@dataclass(slots=True)
class Arsenal:
    """The weapons (entities) a player carries and which one is in hand."""

    weapons: list[int] = field(default_factory=list, metadata=ENTITY_REF)
    active: int = 0

    def active_weapon(self) -> int | None:
        """The weapon entity in hand (``active`` wraps around the list), or None if there is none."""
        return self.weapons[self.active % len(self.weapons)] if self.weapons else None


EVERY_MATERIAL = "*"  # in Bouncing.off: bounce off whatever is hit


@dataclass(slots=True)
class Penetrating:
    """Bullet trait: passes through ``depth`` solid pixels (counted along its path, across
    steps), then the next solid pixel is a hit like any other."""

    bullet_trait = True
    depth: int = 40


@dataclass(slots=True)
class Bouncing:
    """Bullet trait: a hit on a material named in ``off`` (``"*"``: every material)
    reflects the bullet about the surface normal, keeping ``restitution`` of its speed,
    up to ``bounces`` times (None: no limit); any other hit bursts."""

    bullet_trait = True
    bounces: int | None = 5
    off: tuple[str, ...] = ("metal",)
    restitution: float = 1.0


@dataclass(slots=True)
class Fuse:
    """Bullet trait: bursts where it is once ``seconds`` of flight have passed (a hit that
    is not a bounce still bursts it sooner)."""

    bullet_trait = True
    seconds: float = 2.0


@dataclass(slots=True)
class Splitting:
    """Bullet trait: when it bursts it also throws ``parts`` bomblets in a fan of ``fan``
    rad around straight up at ``speed`` px/s, each a plain bullet of blast ``radius``
    that bursts on contact."""

    bullet_trait = True
    parts: int = 6
    speed: float = 500.0
    radius: float = 10.0
    fan: float = 2.0


@dataclass(slots=True)
class Sprayer:
    """Emits a stream of moving pixels toward the aim point (the seed's right click)."""

    interval: float = 0.015        # s between bursts
    count: int = 150               # pixels per burst (seed demo: 150)
    min_speed: float = 1500.0      # px/s
    max_speed: float = 2500.0
    spread: float = 0.1            # fraction of the speed used to jitter each pixel
    cooldown: float = 0.0
    materials: tuple[str, ...] = field(default=("sand", "dirt", "rock", "metal", "sand"))

    def __post_init__(self) -> None:
        real_field(self, "interval", 0, 1e6, low_open=True)  # zero would spray forever within one step
        int_field(self, "count", 0, 10_000_000)
        real_field(self, "min_speed", 0, MAX_SPEED)
        real_field(self, "max_speed", 0, MAX_SPEED, low_open=True)
        if self.min_speed > self.max_speed:
            raise ValueError(f"Sprayer.min_speed must be <= max_speed, got {self.min_speed!r} > {self.max_speed!r}")
        real_field(self, "spread", 0, 1)
        real_field(self, "cooldown", -1e6, 1e6)


__all__ = ["Arsenal", "Bouncing", "Bullet", "Controlled", "EVERY_MATERIAL", "Fuse", "HeldBy", "Intent", "IntentSource",
           "MAX_CLIMB_SLOPE", "Penetrating", "Player", "Position", "PreviousPosition", "Splitting", "Sprayer",
           "Velocity", "Weapon", "check_intent", "flag_field", "int_field", "name_field", "real_field"]
