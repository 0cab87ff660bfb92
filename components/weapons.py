"""Weapons and what they fire: bullets, who holds a weapon, the arsenal, and the bullet
traits of the projectile toolkit (penetrating, bouncing, fuse, splitting, spraying)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from pixel_terrain.components.fields import entity_field, field_label, int_field, real_field
from pixel_terrain.engine.ecs.queries import ENTITY_REF, check_entity_ref
from pixel_terrain.engine.limits import (MAX_ARSENAL, MAX_BOMBLETS, MAX_COUNT, MAX_ENTITY_ID, MAX_RADIUS, MAX_SECONDS,
                                         MAX_SPEED)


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
        entity_field(self, "owner")
        real_field(self, "gravity_scale", -1e3, 1e3)


@dataclass(slots=True)
class HeldBy:
    """A weapon entity is carried by ``holder``: it fires from the holder's position
    toward the holder's aim, when the holder's intent says so."""

    holder: int = field(metadata=ENTITY_REF)

    def __post_init__(self) -> None:
        entity_field(self, "holder")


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
    gravity_scale: float = 1.0     # of gravity, for its bullets (0: they fly straight)
    debris_speed: float = 800.0    # px/s, the debris of its bullets' blasts

    def __post_init__(self) -> None:
        real_field(self, "gravity_scale", -1e3, 1e3)
        real_field(self, "debris_speed", 0, MAX_SPEED)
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

    def __post_init__(self) -> None:
        label = field_label(self, "weapons")
        if not isinstance(self.weapons, list) or len(self.weapons) > MAX_ARSENAL:
            raise ValueError(f"{label} must be a list of at most {MAX_ARSENAL} entity ids, got {self.weapons!r}")
        self.weapons = [check_entity_ref(label, weapon, MAX_ENTITY_ID) for weapon in self.weapons]
        int_field(self, "active", 0, MAX_COUNT)

    def active_weapon(self) -> int | None:
        """The weapon entity in hand (``active`` wraps around the list), or None if there is none."""
        return self.weapons[self.active % len(self.weapons)] if self.weapons else None


EVERY_MATERIAL = "*"  # in Bouncing.off: bounce off whatever is hit
SURFACE = "surface"  # as Bouncing.restitution: the hit surface's own bounciness


@dataclass(slots=True)
class Penetrating:
    """Bullet trait: passes through ``depth`` solid pixels (counted along its path, across
    steps), then the next solid pixel is a hit like any other."""

    bullet_trait = True
    depth: int = 40

    def __post_init__(self) -> None:
        int_field(self, "depth", 0, MAX_COUNT)


@dataclass(slots=True)
class Bouncing:
    """Bullet trait: a hit on a material named in ``off`` (``"*"``: every material)
    reflects the bullet about the surface normal (the sandbox's ``normal_radius`` and
    ``normal_window``), keeping ``restitution`` of its speed, up to ``bounces`` times
    (None: no limit); any other hit bursts.  ``restitution=SURFACE``: the hit surface's
    own bounciness, as for moving pixels (the cell's override, else the material's
    ``surface_bounciness``, else its ``bounciness``)."""

    bullet_trait = True
    bounces: int | None = 5
    off: tuple[str, ...] = ("metal",)
    restitution: float | str = 1.0

    def __post_init__(self) -> None:
        if self.bounces is not None:
            int_field(self, "bounces", 0, MAX_COUNT)
        off = self.off
        if not isinstance(off, (tuple, list)) or not off or len(off) > 256 \
                or not all(isinstance(name, str) and name for name in off):
            raise ValueError(f"{field_label(self, 'off')} must be a non-empty tuple of material names "
                             f"(or ({EVERY_MATERIAL!r},)), got {off!r}")
        self.off = tuple(off)
        if not (isinstance(self.restitution, str) and self.restitution == SURFACE):  # SURFACE: the hit surface's
            if isinstance(self.restitution, str):
                raise ValueError(f"Bouncing.restitution must be a number in 0..1 or SURFACE ({SURFACE!r}), "
                                 f"got {self.restitution!r}")
            real_field(self, "restitution", 0.0, 1.0)


@dataclass(slots=True)
class Fuse:
    """Bullet trait: bursts where it is once ``seconds`` of flight have passed (a hit that
    is not a bounce still bursts it sooner)."""

    bullet_trait = True
    seconds: float = 2.0

    def __post_init__(self) -> None:
        real_field(self, "seconds", 0.0, MAX_SECONDS)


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

    def __post_init__(self) -> None:
        int_field(self, "parts", 0, MAX_BOMBLETS)
        real_field(self, "speed", 0.0, MAX_SPEED)
        real_field(self, "radius", 0.0, MAX_RADIUS)
        real_field(self, "fan", 0.0, 2 * math.pi)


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

