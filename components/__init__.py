"""esper components of game objects: players, bullets, weapons and what they share.

Moving terrain pixels are *not* entities: there can be hundreds of thousands of
them, so they live as numpy columns in :class:`engine.pixels.PixelStore`.  esper
holds the few game objects, each a plain dataclass component on an entity of the
Sandbox's own world.  Defaults are the seed demo's constants.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

from pixel_terrain.engine.ecs import ENTITY_REF


@dataclass(slots=True)
class Position:
    """Centre of a game object, px (y grows downward)."""

    x: float
    y: float


@dataclass(slots=True)
class PreviousPosition:
    """Where the object was at the start of the step (the ray runs from here)."""

    x: float
    y: float


@dataclass(slots=True)
class Velocity:
    vx: float = 0.0
    vy: float = 0.0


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


class IntentSource(Protocol):
    """Anything that decides a player's intent each step: a keyboard, a script, a replay."""

    def intent(self, sandbox: object, entity: int) -> Intent: ...


@dataclass(slots=True)
class Controlled:
    """The entity's Intent is refreshed from ``source`` in the input phase."""

    source: IntentSource


@dataclass(slots=True)
class Player:
    """A box that runs, jumps and collides with the terrain (the seed's Step 6)."""

    width: int = 15
    height: int = 15
    run_accel: float = 40.0      # px/s added per step while a direction is held
    run_speed: float = 500.0     # px/s, top running speed
    jump_speed: float = 500.0    # px/s, upward speed of a jump
    friction: float = 0.8        # horizontal speed kept per step with no direction held
    step_up: int = 1             # px ledge the player walks up
    on_ground: bool = False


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
        if self.magazine and not self.rounds and not self.reload_left:
            self.rounds = self.magazine


@dataclass(slots=True)
class Arsenal:
    """The weapons (entities) a player carries and which one is in hand."""

    weapons: list[int] = field(default_factory=list, metadata=ENTITY_REF)
    active: int = 0

    def active_weapon(self) -> int | None:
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


__all__ = ["Arsenal", "Bouncing", "Bullet", "Controlled", "EVERY_MATERIAL", "Fuse", "HeldBy", "Intent", "IntentSource",
           "Penetrating", "Player", "Position", "PreviousPosition", "Splitting", "Sprayer", "Velocity", "Weapon"]
