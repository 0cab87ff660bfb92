"""The game layer: players, weapons, bullets and the spray (the seed's Steps 5 and 6).

Game objects are esper entities in the Sandbox's own world; their systems are
plain functions with declared phases like the physics systems.  Nothing here
imports pygame: a player is driven by an :class:`components.IntentSource`
(the keyboard in :mod:`systems.input`, a script in :class:`ScriptedController`).
Bullets -- flying, hitting, bursting -- are the projectile toolkit's
(:mod:`systems.projectiles`); a weapon here only fires them.

Player collision is the seed's box against the terrain, made tunnel-proof: the
box moves in steps of at most one pixel, so it cannot pass a 1-px floor at any
speed.  Its collision footprint narrows at the feet (:func:`footprint`), so it
stands on the ground under its centre on a slope.  A blocked horizontal step
climbs up to ``step_up`` pixels while the ground ahead is no steeper than
``max_slope`` (:func:`climb_rise`); a walking box steps down onto ground that
falls away by at most as much.  A box that finds itself inside terrain (spawned
there, or terrain landed on it) is pushed to the nearest free spot, preferring up.
The world's left, right and bottom edges are walls for players; the sky is open.
Blasts push players away (:func:`knock_back_players`, from the explosion events).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, fields, replace
from typing import TYPE_CHECKING, Any
from collections.abc import Callable

import esper
import numpy as np

from pixel_terrain.components import (Arsenal, Bullet, Controlled, HeldBy, Intent, Player, Position, PreviousPosition,
                                      Sprayer, Velocity, Weapon, check_intent)
from pixel_terrain.engine.ecs.events import EXPLOSION
from pixel_terrain.engine.ecs.transaction import atomic
from pixel_terrain.engine.ecs.queries import components_of, query
from pixel_terrain.engine.ecs.schedule import (BULLET_COLLISION, CONTROLS, EXPLOSION_REACTIONS, FIRING, MOVEMENT,
                                               Phase, SetSpec, system)
from pixel_terrain.engine.limits import MAX_SPEED
from pixel_terrain.systems import projectiles
from pixel_terrain.systems.projectiles import (READY, bullet_escaped, bullet_hits, collide_bullets, fire_bullet,
                                               move_bullets)

if TYPE_CHECKING:
    from pixel_terrain.engine.sandbox import Sandbox

PUSH_OUT_RADIUS = 24  # px searched around a buried player before climbing to the sky


# ------------------------------------------------------------ controllers
@dataclass
class ScriptedController:
    """An intent source from a function of the step number (tests, headless demo, replays)."""

    script: Callable[[int], Intent]

    def intent(self, sandbox: "Sandbox", entity: int) -> Intent:
        """The script's intent for the sandbox's current step number."""
        return self.script(sandbox.clock.steps)


@dataclass
class FixedController:
    """Always the same intent (handy in tests)."""

    fixed: Intent = field(default_factory=Intent)

    def intent(self, sandbox: "Sandbox", entity: int) -> Intent:
        """The fixed intent, every step."""
        return self.fixed


# ------------------------------------------------------------ box collision
#: The footprint's sides are this much steeper than the walkable slope (deg), so on
#: any walkable slope the box rests on its feet, not on the side of its footprint.
FOOT_MARGIN = 3.0
#: Steepest footprint side (deg): a vertical side would make a foot of one column.
MAX_FOOT_SIDE = 85.0


def box_cells(player: Player, x: float, y: float) -> tuple[int, int]:
    """Top-left cell of the box centred at ``(x, y)``."""
    return math.floor(x - player.width / 2), math.floor(y - player.height / 2)


@functools.lru_cache(maxsize=256)
def _footprint(width: int, height: int, foot_width: int, max_slope: float) -> np.ndarray:
    rows_per_column = math.tan(math.radians(min(max_slope + FOOT_MARGIN, MAX_FOOT_SIDE)))
    offset = np.abs(np.arange(width) + 0.5 - width / 2)               # column centre to box centre, px
    rise = np.arange(height)[::-1, None]                                # rows above the bottom row
    half = foot_width / 2 + rise / rows_per_column
    shape = offset[None, :] <= half + 1e-9
    shape.flags.writeable = False
    return shape


def footprint(player: Player) -> np.ndarray:
    """The cells of the box that collide (``height`` x ``width`` bools, read-only).

    The full box above; toward the bottom the rows narrow to ``foot_width`` centred
    columns, each side rising ``max_slope + FOOT_MARGIN`` degrees: a player on a slope
    stands on the ground under its centre, its lower corners free over the hillside.
    """
    return _footprint(player.width, player.height, player.foot_width, player.max_slope)


def box_blocked(sb: "Sandbox", player: Player, left: int, top: int) -> bool:
    """Whether the footprint with box top-left cell ``(left, top)`` overlaps solid or a world wall."""
    terrain = sb.terrain
    if left < 0 or left + player.width > terrain.width or top + player.height > terrain.height:
        return True
    y0 = max(top, 0)
    if y0 >= top + player.height:
        return False  # entirely above the world: open sky
    grid = terrain.material.reshape(terrain.height, terrain.width)
    window = grid[y0:top + player.height, left:left + player.width]
    return bool(np.logical_and(window, footprint(player)[y0 - top:]).any())


def ground_gap(sb: "Sandbox", player: Player, position: Position) -> int | None:
    """Free rows between the box's bottom and the first solid cell of the column under its
    centre (0: standing on it; None: no solid below in the world)."""
    terrain = sb.terrain
    column = math.floor(position.x)
    bottom = box_cells(player, position.x, position.y)[1] + player.height
    if not 0 <= column < terrain.width:
        return None
    below = terrain.material.reshape(terrain.height, terrain.width)[max(bottom, 0):, column]
    solid = np.flatnonzero(below)
    return int(solid[0]) if solid.size else None


def push_out(sb: "Sandbox", player: Player, position: Position) -> bool:
    """Move a buried box to the nearest free spot (ties: up first); True if it moved."""
    left, top = box_cells(player, position.x, position.y)
    if not box_blocked(sb, player, left, top):
        return False
    for radius in range(1, PUSH_OUT_RADIUS + 1):
        best: tuple[int, int, int] | None = None
        for dy in range(-radius, radius + 1):
            for dx in range(-radius, radius + 1):
                if max(abs(dx), abs(dy)) != radius:
                    continue
                key = (dx * dx + dy * dy, dy, abs(dx) * 2 + (dx > 0))
                if (best is None or key < best) and not box_blocked(sb, player, left + dx, top + dy):
                    best = key
                    chosen = (dx, dy)
        if best is not None:
            position.x += chosen[0]
            position.y += chosen[1]
            return True
    # Deeply buried: climb straight up; above the world is always free.
    while box_blocked(sb, player, left, top) and top + player.height > 0:
        top -= 1
        position.y -= 1
    left = min(max(left, 0), sb.terrain.width - player.width)
    position.x = left + player.width / 2
    return True


def _rise_to_free(sb: "Sandbox", player: Player, left: int, top: int, limit: int) -> int | None:
    """Smallest rise in ``0..limit`` that frees the footprint at ``(left, top)``."""
    for rise in range(limit + 1):
        if not box_blocked(sb, player, left, top - rise):
            return rise
    return None


def climb_rise(sb: "Sandbox", player: Player, left: int, top: int, direction: int) -> int | None:
    """The rise (px) a blocked sideways step to box cell ``(left, top)`` climbs, or None.

    None when no rise up to ``step_up`` frees the box, or when the ground over the
    next ``width // 2 + 1`` columns rises steeper than ``max_slope`` (with one pixel of
    slack for the raster): rough steps on a walkable hill climb, a cliff does not.
    """
    rise = _rise_to_free(sb, player, left, top, player.step_up)
    if not rise:
        return rise
    span = player.width // 2 + 1
    allowed = span * math.tan(math.radians(player.max_slope)) + 1.0
    total, at_left, at_top = rise, left, top - rise
    for _ in range(span - 1):
        at_left += direction
        more = _rise_to_free(sb, player, at_left, at_top, math.floor(allowed) - total)
        if more is None:
            return None  # the ground ahead rises too steeply (or a wall stands there)
        total += more
        at_top -= more
    return rise


def _snap_down(sb: "Sandbox", player: Player, position: Position) -> bool:
    """A walking box whose ground fell away by at most ``step_up`` px steps down onto it."""
    left, top = box_cells(player, position.x, position.y)
    if box_blocked(sb, player, left, top + 1):
        return False
    for drop in range(1, player.step_up + 1):
        if box_blocked(sb, player, left, top + drop + 1):
            position.y += drop
            return True
    return False


def _sweep_player(sb: "Sandbox", player: Player, position: Position, velocity: Velocity) -> None:
    dx = velocity.vx * sb.dt
    dy = velocity.vy * sb.dt
    steps = max(1, math.ceil(max(abs(dx), abs(dy))))
    step_x, step_y = dx / steps, dy / steps
    walking = player.on_ground and velocity.vy >= 0  # on the ground and not jumping: keep to it
    direction = 1 if step_x > 0 else -1
    player.on_ground = False
    for _ in range(steps):
        if step_x:
            new_x = position.x + step_x
            left, top = box_cells(player, new_x, position.y)
            if not box_blocked(sb, player, left, top):
                position.x = new_x
                if walking and _snap_down(sb, player, position):
                    velocity.vy = 0.0
            else:
                rise = climb_rise(sb, player, left, top, direction)
                if rise is None:
                    velocity.vx = 0.0
                    step_x = 0.0
                else:
                    position.x = new_x
                    position.y -= rise
        if step_y:
            new_y = position.y + step_y
            left, top = box_cells(player, position.x, new_y)
            if not box_blocked(sb, player, left, top):
                position.y = new_y
            else:
                if step_y > 0:
                    player.on_ground = True
                velocity.vy = 0.0
                step_y = 0.0
    left, top = box_cells(player, position.x, position.y)
    if box_blocked(sb, player, left, top + 1):
        player.on_ground = True


# ------------------------------------------------------------- blasts
def blast_exposure(player: Player, position: Position, x: float, y: float,
                   reach: float) -> tuple[float, float, float]:
    """How hard a blast at ``(x, y)`` reaching ``reach`` px hits the box: ``(fraction, ux, uy)``.

    ``fraction`` falls linearly from 1 (the blast centre on or in the box) to 0 at
    ``reach`` px from the box's nearest point; ``(ux, uy)`` is the unit vector from the
    blast centre to the box centre (straight up when they coincide).
    """
    half_w, half_h = player.width / 2, player.height / 2
    gap_x = max(abs(x - position.x) - half_w, 0.0)
    gap_y = max(abs(y - position.y) - half_h, 0.0)
    distance = math.hypot(gap_x, gap_y)
    fraction = max(0.0, 1.0 - distance / reach) if reach > 0 else 0.0
    dx, dy = position.x - x, position.y - y
    length = math.hypot(dx, dy)
    if length == 0:
        return fraction, 0.0, -1.0
    return fraction, dx / length, dy / length


# ---------------------------------------------------------------- systems
@system(phase=Phase.INPUT, reads=("controllers",), writes=("intents",), in_sets=(CONTROLS,))
def read_intents(sb: "Sandbox") -> None:
    """Refresh every controlled entity's Intent from its source."""
    for entity, (controlled, intent) in query(Controlled, Intent):
        fresh = check_intent(controlled.source.intent(sb, entity))
        # Only materials this world has can be sprayed (a scene loads only some).
        material = sb.materials.resolve(fresh.spray_material, "intent.spray_material")
        if material == 0:
            raise ValueError("intent.spray_material must be solid to spray, got air")
        for f in fields(Intent):
            setattr(intent, f.name, getattr(fresh, f.name))


@system(phase=Phase.INPUT, reads=("intents", "weapons"), writes=("arsenals",), after=("read_intents",))
def select_weapon(sb: "Sandbox") -> None:
    """``Intent.select`` takes a weapon by arsenal index or ``Weapon.name`` (an index or a
    name the arsenal lacks is a ``ValueError`` listing it); ``Intent.switch`` cycles the
    weapon in hand (mouse wheel, Q/E), after a selection."""
    for _, (arsenal, intent) in query(Arsenal, Intent):
        if intent.select is not None and arsenal.weapons:
            arsenal.active = _arsenal_index(arsenal, intent.select)
        if intent.switch and arsenal.weapons:
            arsenal.active = (arsenal.active + intent.switch) % len(arsenal.weapons)


def _arsenal_index(arsenal: Arsenal, select: int | str) -> int:
    names = [weapon.name if (weapon := esper.try_component(w, Weapon)) is not None else None
             for w in arsenal.weapons]
    if isinstance(select, str):
        if select in names:
            return names.index(select)
    elif 0 <= select < len(names):
        return select
    raise ValueError(f"Intent.select must name a weapon of the arsenal: an index 0..{len(names) - 1} or one of "
                     f"{names}, got {select!r}")


def attach_controller(sb: "Sandbox", player: int, controller: object) -> None:
    """Drive ``player`` (a scene's, a loaded save's, any entity with a :class:`Player`) by
    ``controller`` (anything with ``intent(sandbox, entity) -> Intent``), replacing the
    controller it had.  Controllers are not state: saves leave them out, so a loaded
    player is attached again with this."""
    if not callable(getattr(controller, "intent", None)):
        raise ValueError(f"controller must have an intent(sandbox, entity) method, got {controller!r}")
    with sb.world():
        if not (isinstance(player, int) and esper.entity_exists(player) and esper.has_component(player, Player)):
            players = [entity for entity, _ in esper.get_component(Player)]
            raise ValueError(f"player must be a player entity of this sandbox {players}, got {player!r}")
        if esper.has_component(player, Controlled):
            esper.remove_component(player, Controlled)
        if not esper.has_component(player, Intent):
            esper.add_component(player, Intent())
        esper.add_component(player, Controlled(controller))  # type: ignore[arg-type]


@system(phase=Phase.INTEGRATE, reads=("intents", "terrain", "gravity"), writes=("players",), in_sets=(MOVEMENT,))
def move_players(sb: "Sandbox") -> None:
    """Run, jump, fall and collide every player box (Step 6)."""
    for _, (player, position, velocity, intent) in query(Player, Position, Velocity,
                                                                          Intent):
        push_out(sb, player, position)
        if intent.move:
            # Running never brakes a faster flight (a blast's push) in the run's direction.
            limit = max(player.run_speed, abs(velocity.vx))
            velocity.vx = max(-limit, min(limit, velocity.vx + intent.move * player.run_accel))
        elif player.on_ground:
            velocity.vx *= player.friction
        if intent.jump and player.on_ground:
            velocity.vy = -player.jump_speed
        velocity.vy += sb.gravity * sb.dt
        _sweep_player(sb, player, position, velocity)


@system(phase=Phase.EXPLODE, reads=(EXPLOSION, "players", "positions"), writes=("velocities",),
        in_sets=(EXPLOSION_REACTIONS,))
def knock_back_players(sb: "Sandbox") -> None:
    """Every blast pushes the players near it away from its centre and up (see :class:`Player`)."""
    blasts = sb.events.read(EXPLOSION, "knock_back_players")
    if not blasts:
        return
    for _, (player, position, velocity) in query(Player, Position, Velocity):
        for blast in blasts:
            radius = float(blast["radius"])
            fraction, ux, uy = blast_exposure(player, position, float(blast["x"]), float(blast["y"]),
                                              radius * player.knockback_reach)
            speed = player.knockback * radius * fraction
            if speed > 0:
                uy -= player.knockback_lift
                length = math.hypot(ux, uy)
                if length == 0:
                    continue  # straight down, cancelled by as much lift: no push
                ux, uy = ux / length, uy / length
                velocity.vx = max(-MAX_SPEED, min(MAX_SPEED, velocity.vx + ux * speed))
                velocity.vy = max(-MAX_SPEED, min(MAX_SPEED, velocity.vy + uy * speed))
                if velocity.vy < 0:
                    player.on_ground = False  # thrown: no jump from the air, no step down to the ground


def _tick(cooldown: float, dt: float, held: bool) -> float:
    # While the trigger is held the debt carries over, so the rate is exact at any
    # dt; released, a weapon is simply ready (no stored-up burst).
    cooldown -= dt
    return cooldown if held else max(cooldown, 0.0)


def _aim(position: Position, intent: Intent) -> tuple[float, float]:
    if not (math.isfinite(intent.aim_x) and math.isfinite(intent.aim_y)):
        # An Intent checks its aim when made; this catches one assigned NaN later.
        raise ValueError(f"intent aim must be finite, got ({intent.aim_x!r}, {intent.aim_y!r})")
    dx, dy = intent.aim_x - position.x, intent.aim_y - position.y
    length = math.sqrt(dx * dx + dy * dy)
    return (1.0, 0.0) if length == 0 else (dx / length, dy / length)


@system(phase=Phase.INTEGRATE, reads=("intents", "players"), writes=("bullets", "weapons", "rng"),
        after=("move_bullets", "move_players?"), in_sets=(FIRING,))
def fire_weapons(sb: "Sandbox") -> None:
    """Weapons fire bullets toward the holder's aim, at their rate and from their magazine."""
    for weapon_entity, (weapon, held) in query(Weapon, HeldBy):
        position, intent = _holder(held)
        if position is None:
            continue
        arsenal = esper.try_component(held.holder, Arsenal)
        in_hand = arsenal is None or arsenal.active_weapon() == weapon_entity
        _reload(weapon, sb.dt)
        firing = intent.fire and in_hand
        while firing and weapon.cooldown <= READY and (not weapon.magazine or weapon.rounds > 0):
            _shoot(sb, weapon_entity, weapon, position, intent, held.holder)
            weapon.cooldown += weapon.fire_interval
            if weapon.magazine:
                weapon.rounds -= 1
                if weapon.rounds == 0:
                    weapon.reload_left = weapon.reload_time
        weapon.cooldown = _tick(weapon.cooldown, sb.dt, firing)


@system(phase=Phase.INTEGRATE, reads=("intents", "players"), writes=("pixels", "sprayers", "rng"),
        after=("integrate", "fire_weapons?", "move_players?"), in_sets=(FIRING,))
def fire_sprayers(sb: "Sandbox") -> None:
    """Sprayers emit a stream of moving pixels toward the holder's aim, at their rate."""
    for _, (sprayer, held) in query(Sprayer, HeldBy):
        position, intent = _holder(held)
        if position is None:
            continue
        while intent.spray and sprayer.cooldown <= READY:
            ux, uy = _aim(position, intent)
            speed = (sprayer.min_speed + sprayer.max_speed) / 2
            spread = (sprayer.max_speed - sprayer.min_speed) / (2 * speed) + sprayer.spread
            if 0 <= position.x < sb.terrain.width and 0 <= position.y < sb.terrain.height:
                sb.spray(position.x, position.y, ux * speed, uy * speed, sprayer.count,
                         intent.spray_material, spread)
            sprayer.cooldown += sprayer.interval
        sprayer.cooldown = _tick(sprayer.cooldown, sb.dt, intent.spray)


def _reload(weapon: Weapon, dt: float) -> None:
    if weapon.magazine and weapon.rounds == 0:
        weapon.reload_left -= dt
        if weapon.reload_left <= READY:
            weapon.rounds = weapon.magazine
            weapon.reload_left = 0.0


def _shoot(sb: "Sandbox", weapon_entity: int, weapon: Weapon, position: Position, intent: Intent,
           holder: int) -> None:
    """One shot: ``pellets`` bullets, directions jittered within ±spread (seeded)."""
    ux, uy = _aim(position, intent)
    base = math.atan2(uy, ux)
    # Bullet traits are dataclass components, copied for each pellet.
    traits: list[Any] = [c for c in components_of(weapon_entity) if getattr(type(c), "bullet_trait", False)]
    jitters = sb.rng.uniform(-weapon.spread, weapon.spread, weapon.pellets) if weapon.spread else \
        [0.0] * weapon.pellets
    for jitter in jitters:
        angle = base + float(jitter)
        fire_bullet(sb, position.x, position.y, math.cos(angle) * weapon.muzzle_speed,
                    math.sin(angle) * weapon.muzzle_speed, weapon.radius, holder,
                    traits=[replace(trait) for trait in traits], debris_speed=weapon.debris_speed,
                    gravity_scale=weapon.gravity_scale)


def _holder(held: HeldBy) -> tuple[Position | None, Intent]:
    """The holder's position and intent; (None, ...) if the holder is gone."""
    if not esper.entity_exists(held.holder):
        return None, Intent()
    position = esper.try_component(held.holder, Position)
    intent = esper.try_component(held.holder, Intent)
    return (position, intent) if position is not None and intent is not None else (None, Intent())


GAME_SYSTEMS = (read_intents, select_weapon, move_players, move_bullets, fire_weapons, fire_sprayers,
                collide_bullets, knock_back_players)


#: The game layer's system sets (declared by :func:`game_setup`; names in ``engine.ecs.schedule``).
GAME_SETS: tuple[SetSpec, ...] = (
    SetSpec(CONTROLS, doc="input: controllers become intents"),
    SetSpec(FIRING, after=(MOVEMENT,), doc="integrate: weapons, sprayers and emitters fire from where things are"),
    SetSpec(BULLET_COLLISION, chain=True, doc="collide: each weapon's projectile collision, in registration order"),
)


def game_setup(sb: "Sandbox") -> None:
    """The game layer's sets, resources and components, without systems (idempotent).

    Scenes use it to add only the game systems their effects call for.
    """
    if sb.has_resource("weapon_kinds"):
        return
    # The game layer's state is resources (saved and hashed through engine.ecs.resources)
    # and component stores with access names; the projectile toolkit registers its own.
    for game_set in GAME_SETS:
        sb.add_set(game_set.name, after=game_set.after, before=game_set.before, doc=game_set.doc,
                   chain=game_set.chain)
    projectiles.setup(sb)
    sb.add_resource("weapon_kinds", {}, saved=False, hashed=False)  # name -> factory of a weapon's components
    for kind, access in ((Position, "positions"), (PreviousPosition, "positions"), (Velocity, "velocities"),
                         (Intent, "intents"), (Player, "players"), (Bullet, "bullets"), (HeldBy, "weapons"),
                         (Weapon, "weapons"), (Sprayer, "sprayers"), (Arsenal, "arsenals")):
        sb.register_component(kind, access=access)
    sb.register_component(Controlled, access="controllers", saved=False)  # where intents come from, not state


def game_plugin(sb: "Sandbox") -> None:
    """Register the game systems (players, weapons, bullets, spray)."""
    game_setup(sb)
    for fn in GAME_SYSTEMS:
        sb.add_system(fn)


@atomic
def spawn_player(sb: "Sandbox", x: float, y: float, source: object | None = None,
                 player: Player | None = None, weapon: Weapon | None = None,
                 sprayer: Sprayer | None = None) -> int:
    """Create a player entity at ``(x, y)`` (pushed out of terrain) holding a rifle and a
    sprayer (two weapon entities with :class:`components.HeldBy`); returns the player."""
    player = player or Player()
    for name, value, kind in (("player", player, Player), ("weapon", weapon, Weapon), ("sprayer", sprayer, Sprayer)):
        if value is not None and not isinstance(value, kind):
            raise ValueError(f"{name} must be a {kind.__name__}, got {value!r}")
    if source is not None and not callable(getattr(source, "intent", None)):
        raise ValueError(f"source must have an intent(sandbox, entity) method, got {source!r}")
    position = Position(x, y)  # checks x and y
    with sb.world():
        push_out(sb, player, position)
        components: list[object] = [player, position, Velocity(), Intent(aim_x=x + 1.0, aim_y=y)]
        if source is not None:
            components.append(Controlled(source))  # type: ignore[arg-type]
        entity = esper.create_entity(*components)
        # Weapons are entities of their own, held by the player: every registered
        # weapon kind (weapon plugins), or a plain rifle when there are none.
        kinds = weapon_kinds(sb) if sb.has_resource("weapon_kinds") else {}
        if weapon is not None or not kinds:
            arsenal = [esper.create_entity(weapon or Weapon(), HeldBy(entity))]
        else:
            arsenal = [esper.create_entity(*factory(), HeldBy(entity)) for factory in kinds.values()]
        esper.add_component(entity, Arsenal(arsenal))
        esper.create_entity(sprayer or Sprayer(), HeldBy(entity))
        return entity


def weapon_kinds(sb: "Sandbox") -> dict[str, Callable[[], list[object]]]:
    """The registered weapons (resource ``weapon_kinds``): name -> factory of the weapon
    entity's components, in order."""
    return sb.resource("weapon_kinds")


def register_weapon(sb: "Sandbox", name: str, factory: Callable[[], list[object]],
                    takes_over_collision: tuple[type, ...] = ()) -> None:
    """For weapon plugins: players spawned from now on carry a weapon made by ``factory``
    (the components of the weapon entity: a :class:`Weapon` and any bullet traits, the
    data the projectile toolkit acts on; see :mod:`systems.projectiles`).

    A weapon needs no system of its own.  Traits listed in ``takes_over_collision`` are
    skipped by :func:`collide_bullets`: for a behaviour the toolkit lacks, the plugin's
    own system decides what such bullets do.  Bad trait data raises ``ValueError``
    naming the field, and nothing is registered.
    """
    game_setup(sb)
    if not isinstance(name, str) or not name:
        raise ValueError(f"name must be a non-empty string, got {name!r}")
    if name in weapon_kinds(sb):
        raise ValueError(f"a weapon named {name!r} is already registered")
    for kind in takes_over_collision:
        if not isinstance(kind, type) or getattr(kind, "bullet_trait", False) is not True:
            raise ValueError(f"takes_over_collision: {getattr(kind, '__name__', kind)!r} is not a bullet trait: "
                             f"its class needs bullet_trait = True (copied onto every bullet it fires); "
                             f"without it its bullets would fly as plain ones")
    components = factory()
    projectiles.check_traits(sb, components)
    for component in components:
        sb.register_component(type(component))
    weapon_kinds(sb)[name] = factory
    projectiles.custom_collision(sb).update(takes_over_collision)


def active_weapon(sb: "Sandbox", player: int) -> Weapon | None:
    """The weapon in ``player``'s hand."""
    with sb.world():
        arsenal = esper.try_component(player, Arsenal)
        weapon_entity = arsenal.active_weapon() if arsenal else None
        return esper.try_component(weapon_entity, Weapon) if weapon_entity is not None else None


def fires_weapons(sb: "Sandbox") -> bool:
    """Whether this world's schedule fires weapons (a scene may have players but no weapons)."""
    return "fire_weapons" in sb.systems


def sprays(sb: "Sandbox") -> bool:
    """Whether this world's schedule lets players spray pixels."""
    return "fire_sprayers" in sb.systems


def player_exists(sb: "Sandbox", entity: int) -> bool:
    """Whether ``entity`` is still a player (not out, not deleted)."""
    with sb.world():
        return esper.entity_exists(entity) and esper.try_component(entity, Player) is not None


def entities_with(sb: "Sandbox", *kinds: type) -> list[tuple[int, Any]]:
    """Snapshot of ``query(*kinds)`` in the sandbox's world (components typed ``Any``, as
    :func:`query`'s: their types are the ``kinds`` asked for)."""
    with sb.world():
        return list(query(*kinds))


def player_box(player: Player, position: Position) -> tuple[int, int, int, int]:
    """(left, top, width, height) of the player's box in cells."""
    left, top = box_cells(player, position.x, position.y)
    return left, top, player.width, player.height


__all__ = ["FixedController", "GAME_SYSTEMS", "ScriptedController", "active_weapon", "attach_controller",
           "blast_exposure", "box_blocked", "bullet_escaped", "bullet_hits", "climb_rise", "collide_bullets",
           "entities_with", "fire_bullet", "fire_sprayers", "fire_weapons", "fires_weapons", "footprint", "game_plugin",
           "ground_gap", "knock_back_players", "move_bullets", "move_players", "player_box", "player_exists",
           "push_out", "read_intents", "register_weapon", "select_weapon", "spawn_player", "sprays", "weapon_kinds"]
