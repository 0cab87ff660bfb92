"""The projectile toolkit: the one place that flies, raycasts, bursts, escapes and deletes bullets.

A bullet is an esper entity with :class:`components.Bullet`, a position, the position
where its step began, and a velocity (bullets are few, so entities are fine).  What a
weapon's bullet does on a hit is *data*, the bullet traits on it (copied from the
weapon entity when it fires):

* nothing: it **bursts** in the first solid cell it meets;
* :class:`components.Penetrating`: it passes through ``depth`` solid pixels first;
* :class:`components.Bouncing`: a hit on a listed material reflects it about the
  surface normal with a restitution (up to a number of bounces);
* :class:`components.Fuse`: it bursts where it is once the fuse has burnt down;
* :class:`components.Splitting`: bursting also throws a fan of bomblets.

Bursting queues the bullet's blast (``Bullet.radius``, ``debris_speed``) through
:meth:`Sandbox.queue_explosion` for ``detonate`` later in the same step, records the
cell in :func:`bullet_hits`, throws any bomblets and deletes the bullet.  A bullet
that leaves the world (the moving pixels' escape rule) is deleted without a blast.

Two systems do all of it: :func:`move_bullets` (integrate) and :func:`collide_bullets`
(collide).  Its rays are :func:`engine.kernels.raycast.raycast_first_hit_scalar`, the moving
pixels' own traversal, so a change to that walk applies to bullets too.

Its state is registered resources (``bullet_hits``, ``bullet_bounces``: saved, not
hashed; ``bullet_overrides``: neither), read and written only through
:func:`bullet_hits`, :func:`bullet_bounces` and :func:`custom_collision`.
``collide_bullets`` joins the :data:`engine.ecs.schedule.BULLET_COLLISION` set (chained:
registration order): a plugin with a collision system of its own joins the same set
and never names this one.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any
from collections.abc import Iterable

import esper

from pixel_terrain.components import (EVERY_MATERIAL, SURFACE, Bouncing, Bullet, Fuse, Penetrating, Player, Position,
                                      PreviousPosition, Splitting, Velocity)
from pixel_terrain.engine.limits import MAX_BOMBLETS, MAX_RADIUS, MAX_SPEED, integer, number_in
from pixel_terrain.engine.kernels.deposit import nearest_free_scalar
from pixel_terrain.engine.ecs.queries import query
from pixel_terrain.engine.physics import escaped
from pixel_terrain.engine.kernels.raycast import raycast_first_hit_scalar
from pixel_terrain.engine.ecs.resources import AppendLog, FunctionCodec
from pixel_terrain.engine.ecs.schedule import BULLET_COLLISION, MOVEMENT, Phase, system

if TYPE_CHECKING:
    from pixel_terrain.engine.sandbox import Sandbox

# Accumulated float time may fall a hair short of a whole interval.
READY = 1e-12


# ------------------------------------------------------------------ state
def _decode_cells(data: Any) -> AppendLog:
    if not isinstance(data, list):
        raise ValueError(f"expected a list of [x, y] cells, got {type(data).__name__}")
    cells = []
    for item in data:
        if not (isinstance(item, list) and len(item) == 2 and all(type(v) is int for v in item)):
            raise ValueError(f"expected [x, y] int cells, got {item!r}")
        cells.append((item[0], item[1]))
    return AppendLog(cells)


#: Cell logs are saved (tools and tests read them after a load) but not hashed: they
#: record the past and do not decide the future.
CELLS = FunctionCodec(lambda cells: [[int(x), int(y)] for x, y in cells], _decode_cells)


def setup(sb: "Sandbox") -> None:
    """The toolkit's resources and bullet-trait component stores on ``sb`` (idempotent)."""
    if sb.has_resource("bullet_hits"):
        return
    # Cell of every burst, and of every bounce, in order: histories that only grow, so
    # AppendLogs (a step's undo remembers their length, not their items).
    sb.add_resource("bullet_hits", AppendLog(), hashed=False, codec=CELLS)
    sb.add_resource("bullet_bounces", AppendLog(), hashed=False, codec=CELLS)
    # Bullet traits whose plugin does the collision itself (not state: plugins re-register it).
    sb.add_resource("bullet_overrides", set(), saved=False, hashed=False)
    for kind in (Penetrating, Bouncing, Fuse, Splitting):
        sb.register_component(kind, access="bullets")


def bullet_hits(sb: "Sandbox") -> list[tuple[int, int]]:
    """The cell of every burst so far (impact or fuse), in order (resource ``bullet_hits``)."""
    return sb.resource("bullet_hits")


def bullet_bounces(sb: "Sandbox") -> list[tuple[int, int]]:
    """The terrain cell of every bounce so far, in order (resource ``bullet_bounces``)."""
    return sb.resource("bullet_bounces")


def custom_collision(sb: "Sandbox") -> set[type]:
    """Bullet traits whose plugin handles the collision itself (:func:`collide_bullets`
    skips bullets carrying one; resource ``bullet_overrides``)."""
    return sb.resource("bullet_overrides")


# ------------------------------------------------------------- validation
def check_traits(sb: "Sandbox", components: Iterable[object]) -> None:
    """Raise ``ValueError`` naming the field if a bullet trait's data is out of range
    (a material that ``sb`` does not know, a negative depth, ...)."""
    for trait in components:
        if isinstance(trait, Penetrating):
            integer("Penetrating.depth", trait.depth, 0)
        elif isinstance(trait, Bouncing):
            if trait.bounces is not None:
                integer("Bouncing.bounces", trait.bounces, 0)
            if trait.restitution != SURFACE:
                if isinstance(trait.restitution, str):
                    raise ValueError(f"Bouncing.restitution must be a number in 0..1 or SURFACE "
                                     f"({SURFACE!r}: the hit surface's bounciness), got {trait.restitution!r}")
                number_in("Bouncing.restitution", trait.restitution, 0.0, 1.0)
            if not isinstance(trait.off, tuple) or not trait.off:
                raise ValueError(f"Bouncing.off must be a non-empty tuple of material names "
                                 f"(or ({EVERY_MATERIAL!r},)), got {trait.off!r}")
            for name in trait.off:
                if name != EVERY_MATERIAL:
                    sb.materials.resolve(name, "Bouncing.off")
        elif isinstance(trait, Fuse):
            number_in("Fuse.seconds", trait.seconds, 0.0, 1e9)
        elif isinstance(trait, Splitting):
            integer("Splitting.parts", trait.parts, 0, MAX_BOMBLETS)
            number_in("Splitting.speed", trait.speed, 0.0, MAX_SPEED)
            number_in("Splitting.radius", trait.radius, 0.0, MAX_RADIUS)
            number_in("Splitting.fan", trait.fan, 0.0, 2 * math.pi)


# ------------------------------------------------------------------ flying
def fire_bullet(sb: "Sandbox", x: float, y: float, vx: float, vy: float, radius: float,
                owner: int = 0, *, traits: Iterable[object] = (), debris_speed: float = 800.0,
                gravity_scale: float = 1.0) -> int:
    """Create a bullet entity with ``traits`` (inside the sandbox's world context)."""
    return esper.create_entity(Bullet(radius=radius, owner=owner, debris_speed=debris_speed,
                                      gravity_scale=gravity_scale),
                               Position(x, y), PreviousPosition(x, y), Velocity(vx, vy), *traits)


@system(phase=Phase.INTEGRATE, reads=("gravity",), writes=("bullets",), in_sets=(MOVEMENT,))
def move_bullets(sb: "Sandbox") -> None:
    """Semi-implicit Euler for bullets, remembering where each step began."""
    for _, (bullet, position, previous, velocity) in query(Bullet, Position, PreviousPosition, Velocity):
        previous.x, previous.y = position.x, position.y
        velocity.vy += sb.gravity * bullet.gravity_scale * sb.dt
        position.x += velocity.vx * sb.dt
        position.y += velocity.vy * sb.dt


def bullet_escaped(sb: "Sandbox", position: Position) -> bool:
    """Whether a bullet has left the world: the moving pixels' escape rule."""
    return bool(escaped(sb, position.x, position.y))


# ----------------------------------------------------------------- hitting
def _bounces_off(sb: "Sandbox", trait: Bouncing | None, material_id: int) -> bool:
    if trait is None or trait.bounces == 0:
        return False
    for name in trait.off:
        if name == EVERY_MATERIAL or sb.materials.resolve(name, "Bouncing.off") == material_id:
            return True
    return False


def surface_restitution(sb: "Sandbox", x: int, y: int) -> float:
    """The bounciness of the surface at cell ``(x, y)``, first found wins: the cell's
    override (``Terrain.cell_bounciness``), its material's ``surface_bounciness``, its
    material's ``bounciness`` (what ``Bouncing(restitution=SURFACE)`` keeps)."""
    terrain, materials = sb.terrain, sb.materials
    cell = x + y * terrain.width
    if terrain.cell_bounciness is not None and not math.isnan(float(terrain.cell_bounciness[cell])):
        return float(terrain.cell_bounciness[cell])
    material = int(terrain.material[cell])
    surface = float(materials.surface_bounciness_column[material])
    return surface if not math.isnan(surface) else float(materials.bounciness_column[material])


def _bounce(sb: "Sandbox", trait: Bouncing, position: Position, previous: PreviousPosition,
            velocity: Velocity, hit_x: int, hit_y: int, free_x: int, free_y: int) -> None:
    """Reflect about the normal at the hit cell, keep ``restitution`` of the speed, and
    put the bullet on the free cell it came from."""
    nx, ny = sb.terrain.normal(hit_x, hit_y, sb.normal_radius, sb.normal_window)
    dot = velocity.vx * nx + velocity.vy * ny
    if dot < 0:  # only a velocity into the surface is reflected
        velocity.vx -= 2 * dot * nx
        velocity.vy -= 2 * dot * ny
    restitution = surface_restitution(sb, hit_x, hit_y) if trait.restitution == SURFACE else float(trait.restitution)
    velocity.vx *= restitution
    velocity.vy *= restitution
    position.x, position.y = free_x + 0.5, free_y + 0.5
    previous.x, previous.y = position.x, position.y
    if trait.bounces is not None:
        trait.bounces -= 1
    bullet_bounces(sb).append((hit_x, hit_y))


def burst(sb: "Sandbox", entity: int, x: float, y: float, free_x: float, free_y: float) -> None:
    """The bullet bursts at ``(x, y)``: its blast is queued, the cell recorded, its bomblets
    thrown from ``(free_x, free_y)`` (an air point), and the bullet deleted."""
    bullet = esper.component_for_entity(entity, Bullet)
    if bullet.radius > 0:
        sb.queue_explosion(x, y, bullet.radius, debris_speed=bullet.debris_speed)
    bullet_hits(sb).append((math.floor(x), math.floor(y)))
    split = esper.try_component(entity, Splitting)
    if split is not None and split.parts:
        for k in range(split.parts):
            # A fan centred on straight up; one bomblet goes straight up.
            offset = split.fan * (k / (split.parts - 1) - 0.5) if split.parts > 1 else 0.0
            angle = -math.pi / 2 + offset
            fire_bullet(sb, free_x, free_y, math.cos(angle) * split.speed, math.sin(angle) * split.speed,
                        split.radius, bullet.owner, debris_speed=bullet.debris_speed,
                        gravity_scale=bullet.gravity_scale)
    esper.delete_entity(entity, immediate=True)


def _fly_step(sb: "Sandbox", entity: int, position: Position, previous: PreviousPosition,
              velocity: Velocity) -> bool:
    """Resolve this step's ray; True if the bullet burst (and is gone)."""
    terrain = sb.terrain
    # writable: the cells a penetrator passes are cleared for the walk and put back below
    material, width, height = terrain.kernel_arrays().material, terrain.width, terrain.height
    start_x, start_y = math.floor(previous.x), math.floor(previous.y)
    end_x, end_y = math.floor(position.x), math.floor(position.y)
    penetrating = esper.try_component(entity, Penetrating)
    bouncing = esper.try_component(entity, Bouncing)
    # A penetrator bores on along the same ray: the cells it has passed this step are
    # cleared for the next query and put back before returning, so every query walks
    # the one shared traversal from the step's start.  Its start cell was counted when
    # the last step ended there (or is the muzzle).
    cleared: list[tuple[int, int]] = []
    corner_safe = sb.traversal == "corner-safe"  # the moving pixels' walk (Sandbox(traversal=...))
    try:
        if penetrating is not None and 0 <= start_x < width and 0 <= start_y < height:
            start = start_x + start_y * width
            if material[start]:
                cleared.append((start, int(material[start])))
                material[start] = 0
        while True:
            found = raycast_first_hit_scalar(material, width, height, start_x, start_y, end_x, end_y,
                                             corner_safe)
            if found is None:
                return False
            step, hit_x, hit_y, free_x, free_y = found
            cell = hit_x + hit_y * width
            if penetrating is not None and penetrating.depth > 0:
                penetrating.depth -= 1
                cleared.append((cell, int(material[cell])))
                material[cell] = 0
                continue
            break
    finally:
        for cell, value in reversed(cleared):
            material[cell] = value
    if _bounces_off(sb, bouncing, int(material[cell])):
        assert bouncing is not None
        if step == 0:  # it starts the step inside solid: bounce out to the nearest air
            found_free, free_x, free_y = nearest_free_scalar(terrain, hit_x, hit_y)
            if not found_free:
                burst(sb, entity, hit_x + 0.5, hit_y + 0.5, hit_x + 0.5, hit_y + 0.5)
                return True
        _bounce(sb, bouncing, position, previous, velocity, hit_x, hit_y, free_x, free_y)
        return False
    burst(sb, entity, hit_x + 0.5, hit_y + 0.5, free_x + 0.5, free_y + 0.5)
    return True


# It writes the bullet store (it deletes bullets, moves bouncers, throws bomblets) and
# joins the bullet-collision set, a chained set: its members run in registration order,
# so a plugin's collision system, which handles only the bullets carrying its own
# trait, shares the store with it without naming it.
@system(phase=Phase.COLLIDE, reads=("terrain", "materials"), writes=("bullets",),
        emits=("explosions", "bullet_hits", "bullet_bounces"), in_sets=(BULLET_COLLISION,))
def collide_bullets(sb: "Sandbox") -> None:
    """Raycast each bullet's step and act on its traits: bore, bounce or burst; burn
    fuses down; delete bullets that burst or left the world."""
    overrides = tuple(custom_collision(sb))
    for entity, (_, position, previous, velocity) in query(Bullet, Position, PreviousPosition, Velocity):
        if overrides and any(esper.has_component(entity, kind) for kind in overrides):
            continue  # a plugin's own collision system handles this bullet
        with sb.terrain.kernel_writes():  # a penetrator's cleared cells are always put back
            burst_now = _fly_step(sb, entity, position, previous, velocity)
        if burst_now:
            continue
        if bullet_escaped(sb, position):
            esper.delete_entity(entity, immediate=True)
            continue
        fuse = esper.try_component(entity, Fuse)
        if fuse is not None:
            fuse.seconds -= sb.dt
            if fuse.seconds <= READY:
                burst(sb, entity, position.x, position.y, position.x, position.y)


# ----------------------------------------------------------- hitting players
def segment_box_entry(x0: float, y0: float, x1: float, y1: float, left: float, top: float,
                      right: float, bottom: float) -> float | None:
    """Where the segment ``(x0, y0) -> (x1, y1)`` first enters the box ``[left, right) x
    [top, bottom)``, as a fraction 0..1 of the segment (0: it starts inside); None if it
    misses (the slab test)."""
    low, high = 0.0, 1.0
    for start, delta, lo, hi in ((x0, x1 - x0, left, right), (y0, y1 - y0, top, bottom)):
        if delta == 0.0:
            if not lo <= start < hi:
                return None
            continue
        a, b = (lo - start) / delta, (hi - start) / delta
        low, high = max(low, min(a, b)), min(high, max(a, b))
        if low > high:
            return None
    return low


def first_player_hit(sb: "Sandbox", owner: int, x0: float, y0: float, x1: float,
                     y1: float) -> tuple[int, float, float] | None:
    """The first player box (any but ``owner``'s) the segment enters and the point where
    it does, unless terrain lies on the way there; None if none (inside the world context)."""
    best: tuple[float, int, float, float, float, float] | None = None
    for entity, (player, position) in query(Player, Position):
        if entity == owner:
            continue
        left, top = math.floor(position.x - player.width / 2), math.floor(position.y - player.height / 2)
        fraction = segment_box_entry(x0, y0, x1, y1, left, top, left + player.width, top + player.height)
        if fraction is not None and (best is None or fraction < best[0]):
            best = (fraction, entity, left, top, left + player.width, top + player.height)
    if best is None:
        return None
    fraction, entity, left, top, right, bottom = best
    # the entry point, kept inside the box (it lies on its edge)
    x = min(max(x0 + (x1 - x0) * fraction, left), math.nextafter(right, -math.inf))
    y = min(max(y0 + (y1 - y0) * fraction, top), math.nextafter(bottom, -math.inf))
    terrain = sb.terrain
    if raycast_first_hit_scalar(terrain.material, terrain.width, terrain.height, math.floor(x0), math.floor(y0),
                                math.floor(x), math.floor(y), sb.traversal == "corner-safe") is not None:
        return None  # terrain takes the bullet first (collide_bullets)
    return entity, x, y


@system(phase=Phase.COLLIDE, reads=("terrain", "players", "positions"), writes=("bullets",),
        emits=("explosions", "bullet_hits"), before=(BULLET_COLLISION,))
def hit_players(sb: "Sandbox") -> None:
    """A bullet whose step enters another player's box before any terrain bursts there
    (its shooter's own box never stops it)."""
    for entity, (bullet, position, previous) in query(Bullet, Position, PreviousPosition):
        hit = first_player_hit(sb, bullet.owner, previous.x, previous.y, position.x, position.y)
        if hit is not None:
            _, x, y = hit
            burst(sb, entity, x, y, x, y)


def player_hits_plugin(sb: "Sandbox") -> None:
    """Toolkit bullets burst on the players they fly into (with the game plugin): what a
    health plugin builds on (the blast, ``bullet_hits``, the ``explosion`` event).  The
    rule is registered once however many plugins ask for it (``systems.health`` does)."""
    setup(sb)
    if not sb.has_system(hit_players):
        sb.add_system(hit_players)


__all__ = ["MAX_BOMBLETS", "READY", "bullet_bounces", "bullet_escaped", "bullet_hits", "burst", "check_traits",
           "CELLS", "collide_bullets", "custom_collision", "fire_bullet", "move_bullets", "setup",
           "surface_restitution", "segment_box_entry", "first_player_hit", "hit_players", "player_hits_plugin"]
