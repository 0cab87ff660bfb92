"""The ``health`` plugin: players have hit points, blasts hurt them, a player at 0 is out.

Apply :func:`health_plugin` (entry point ``health``) next to the game plugin and every
player gets a :class:`Health` (from the ``health_defaults`` resource) at the start of
its first step; :func:`add_health` gives one explicitly.  Each blast -- any
``engine.ecs.events.EXPLOSION`` event, whatever caused it -- takes from every player
within ``blast_reach * radius`` of it (measured to the nearest point of the box)::

    damage = blast_damage * radius * (1 - distance / (blast_reach * radius))

so a radius-60 rifle blast on a player takes 60 hp at the default ``blast_damage``
of 1 hp per px of radius, half as much 45 px away, nothing from 90 px.  Bullets burst
on the players they fly into (the toolkit's rule, :func:`systems.projectiles.hit_players`:
any player's box but the shooter's, unless terrain stops the bullet first; registered
once with :func:`~systems.projectiles.player_hits_plugin`), so a shot can be aimed at a player.  A player
whose ``hp`` reaches 0 is *out*: the player entity and the weapons it holds are
deleted (systems that look a holder up find nothing and skip it), its id is appended
to the ``players_out`` resource, and a ``player_out`` event is emitted with its id and
last position.  Everything is component and resource state changed by systems inside
the step, so damage is deterministic, undone with a failed step, saved, loaded and
hashed like any other state.

A two-player hot-seat game is this plugin plus two :func:`~systems.game.spawn_player`
calls: :func:`alive_players` says who is still in, :func:`players_out` who is not,
:func:`health_of` how much each has left; the demo's HUD shows :func:`hud_text`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import esper

from pixel_terrain.components import HeldBy, Player, Position, real_field
from pixel_terrain.engine.ecs.events import EXPLOSION
from pixel_terrain.engine.ecs.queries import query
from pixel_terrain.engine.ecs.schedule import EXPLOSION_REACTIONS, Phase, system
from pixel_terrain.systems.game import blast_exposure, game_setup
from pixel_terrain.systems.projectiles import player_hits_plugin

if TYPE_CHECKING:
    from pixel_terrain.engine.sandbox import Sandbox

#: Event kind emitted when a player's health reaches 0: ``{"entity", "x", "y"}``.
PLAYER_OUT = "player_out"
MAX_HP = 1e6


@dataclass(slots=True)
class Health:
    """Hit points of a player and how blasts take them (see the module docstring)."""

    hp: float = 100.0
    max_hp: float = 100.0
    blast_damage: float = 1.0    # hp per px of blast radius, at the blast centre
    blast_reach: float = 1.5     # blasts hurt out to this multiple of their radius

    def __post_init__(self) -> None:
        real_field(self, "max_hp", 0, MAX_HP, low_open=True)
        real_field(self, "hp", 0, self.max_hp)
        real_field(self, "blast_damage", 0, MAX_HP)
        real_field(self, "blast_reach", 0, 100, low_open=True)


def blast_damage(health: Health, player: Player, position: Position, x: float, y: float, radius: float) -> float:
    """The hp a blast of ``radius`` at ``(x, y)`` takes from this player (before clamping at 0)."""
    fraction, _, _ = blast_exposure(player, position, x, y, radius * health.blast_reach)
    return health.blast_damage * radius * fraction


def health_setup(sb: "Sandbox") -> None:
    """The plugin's component, resources and event kind, without systems (idempotent)."""
    if sb.has_resource("health_defaults"):
        return
    game_setup(sb)
    sb.register_component(Health, access="health")
    sb.add_resource("health_defaults", asdict(Health()))   # fields of the Health new players get
    sb.add_resource("players_out", [])                     # ids of the players that are out, in order
    sb.events.declare(PLAYER_OUT)


def set_health_defaults(sb: "Sandbox", health: Health) -> None:
    """Players given health from now on (:func:`give_health`) start as a copy of ``health``."""
    health_setup(sb)
    if not isinstance(health, Health):
        raise ValueError(f"health must be a Health, got {health!r}")
    sb.set_resource("health_defaults", asdict(health))


def _default_health(sb: "Sandbox") -> Health:
    return Health(**sb.resource("health_defaults"))


@system(phase=Phase.INPUT, reads=("players",), writes=("health",))
def give_health(sb: "Sandbox") -> None:
    """Every player without a Health gets one from ``health_defaults``."""
    for entity, _ in query(Player):
        if esper.try_component(entity, Health) is None:
            esper.add_component(entity, _default_health(sb))


@system(phase=Phase.EXPLODE, reads=(EXPLOSION, "players", "positions"),
        writes=("health", "players", "positions", "velocities", "intents", "weapons", "arsenals", "sprayers",
                "players_out"),
        emits=(PLAYER_OUT,), in_sets=(EXPLOSION_REACTIONS,))
def damage_players(sb: "Sandbox") -> None:
    """Each blast takes health from the players near it; a player at 0 is out."""
    blasts = sb.events.read(EXPLOSION, "damage_players")
    if not blasts:
        return
    out: list[tuple[int, Position]] = []
    for entity, (health, player, position) in query(Health, Player, Position):
        for blast in blasts:
            damage = blast_damage(health, player, position, float(blast["x"]), float(blast["y"]),
                                  float(blast["radius"]))
            health.hp = max(0.0, health.hp - damage)
        if health.hp == 0.0:
            out.append((entity, position))
    for entity, position in out:
        knock_out(sb, entity, position)


def knock_out(sb: "Sandbox", entity: int, position: Position) -> None:
    """Take ``entity`` out of the game (inside a step): it and the entities it holds are
    deleted, its id joins ``players_out`` and a ``player_out`` event says where it was."""
    held = [e for e, (h,) in query(HeldBy) if h.holder == entity]
    for weapon in held:
        esper.delete_entity(weapon, immediate=True)
    esper.delete_entity(entity, immediate=True)
    sb.resource("players_out").append(entity)
    sb.events.emit(PLAYER_OUT, {"entity": entity, "x": position.x, "y": position.y})


HEALTH_SYSTEMS = (give_health, damage_players)


def health_plugin(sb: "Sandbox") -> None:
    """Players have health; blasts hurt by distance; a player at 0 is out."""
    health_setup(sb)
    player_hits_plugin(sb)
    for fn in HEALTH_SYSTEMS:
        sb.add_system(fn)


# ------------------------------------------------------------ queries
def add_health(sb: "Sandbox", entity: int, health: Health | None = None) -> Health:
    """Give player ``entity`` a Health (default: ``health_defaults``); returns it."""
    health_setup(sb)
    if health is not None and not isinstance(health, Health):
        raise ValueError(f"health must be a Health, got {health!r}")
    with sb.world():
        if not esper.entity_exists(entity) or esper.try_component(entity, Player) is None:
            raise ValueError(f"entity must be a player, got {entity!r}")
        health = health or _default_health(sb)
        esper.add_component(entity, health)
        return health


def health_of(sb: "Sandbox", entity: int) -> Health | None:
    """The Health of ``entity`` (None: no health, or out)."""
    with sb.world():
        return esper.try_component(entity, Health) if esper.entity_exists(entity) else None


def alive_players(sb: "Sandbox") -> list[int]:
    """The player entities still in the game, in id order."""
    with sb.world():
        return sorted(entity for entity, _ in query(Player))


def players_out(sb: "Sandbox") -> list[int]:
    """The ids of the players that are out, in the order they went out."""
    return list(sb.resource("players_out")) if sb.has_resource("players_out") else []


def hud_text(sb: "Sandbox") -> str | None:
    """``"health: P1 100  P2 40  P3 out"`` -- players numbered in the order they were made
    (out ones too); None when the world has no health plugin or no player with health."""
    if not sb.has_resource("players_out"):
        return None
    with sb.world():
        shown: dict[int, str] = {entity: f"{health.hp:.0f}" for entity, (health, _) in query(Health, Player)}
    for entity in players_out(sb):
        shown[entity] = "out"
    if not shown:
        return None
    return "health: " + "  ".join(f"P{number} {shown[entity]}" for number, entity in enumerate(sorted(shown), 1))


__all__ = ["HEALTH_SYSTEMS", "Health", "PLAYER_OUT", "add_health", "alive_players", "blast_damage",
           "damage_players", "give_health", "health_of", "health_plugin", "health_setup",
           "hud_text", "knock_out", "players_out", "set_health_defaults"]
