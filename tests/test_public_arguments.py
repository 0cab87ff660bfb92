"""Every public argument, fed every kind of bad value.

The public API is listed in :data:`ENTRIES`: the Sandbox's constructor options and
methods (files, plugins, registries, resources, editing, time), the terrain's queries,
every component in ``components`` (and the game layer's ``Health``, ``Emitter`` and
``ScriptedExplosion``) placed in a running game, ``Material`` and the material table,
the weapon, player, health and effect helpers, and the scene loader's options.  A test
checks that every public Sandbox method is listed or excused (:data:`NOT_ARGUMENTS`).

Each argument of each entry gets each value of :data:`BAD_VALUES` (NaN, ±inf,
negatives, zero, huge floats and ints, an int beyond float range, bools for numbers,
strings, None, wrong-length sequences, numpy scalars and arrays, foreign objects) with
the entry's other arguments valid -- 5,475 attempts, marked ``slow``; the fast loop feeds
:data:`FAST_VALUES`, seven of them, one of each kind that found a problem.  The call either

* raises a ``ValueError`` or ``TypeError`` whose message names the argument, with the
  sandbox's ``state_hash`` unchanged; or
* is accepted, and then five steps run without error, every pixel and every number in
  every component finite, the census balanced.

Nothing else: no other exception type, no silent state change, no accepted value that
breaks a later step.  One allowance (:data:`WORLD_DEPENDENT`): a well-formed material or
weapon *name* that the running world happens to lack is refused by the first step that
uses it, a ``StepError`` naming the field with the step undone.
"""

from __future__ import annotations

import atexit
import dataclasses
import functools
import inspect
import math
import shutil
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import esper
import numpy as np
import pytest

from pixel_terrain.components import (Arsenal, Bouncing, Bullet, Fuse, HeldBy, Intent, Penetrating, Player,
                                      Position, PreviousPosition, Splitting, Sprayer, Velocity, Weapon)
from pixel_terrain.engine import Material, Sandbox, StepError, Terrain, system
from pixel_terrain.engine.ecs.schedule import Phase
from pixel_terrain.engine.io.imagemap import write_png
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.systems.emitters import Emitter, ScriptedExplosion, emitters_plugin, events_plugin
from pixel_terrain.systems.game import (FixedController, attach_controller, game_plugin, register_weapon,
                                        spawn_player)
from pixel_terrain.systems.health import Health, add_health, health_plugin, set_health_defaults
from pixel_terrain.systems.projectiles import fire_bullet
from pixel_terrain.systems.scenes import load_scene, register_effect
from pixel_terrain.systems.weapons import grenade

BAD_VALUES: list[tuple[str, object]] = [
    ("NaN", math.nan), ("inf", math.inf), ("-inf", -math.inf), ("-1", -1), ("-0.5", -0.5), ("0", 0),
    ("0.0", 0.0), ("0.5", 0.5), ("1e300", 1e300), ("-1e300", -1e300), ("10**30", 10**30), ("2**63", 2**63),
    ("10**400", 10**400), ("True", True), ("False", False), ("'x'", "x"), ("''", ""), ("None", None),
    ("[1.0, 2.0, 3.0]", [1.0, 2.0, 3.0]), ("()", ()), ("object()", object()), ("np.float64(nan)", np.float64("nan")),
    ("np.int64(-5)", np.int64(-5)), ("np.array([1.0, 2.0])", np.array([1.0, 2.0])), ("{}", {}),
]
#: The fast loop's share: one of each kind that found a problem in the full audit.
FAST_VALUES = [(label, value) for label, value in BAD_VALUES
               if label in ("NaN", "-1", "10**400", "True", "'x'", "None", "np.array([1.0, 2.0])")]
STEPS = 5
#: Fields whose value is checked when it is made only as far as any world allows (a
#: material's or a weapon's *name*): which names exist is the world's, so a name the
#: running world lacks is refused by the first step -- a ``StepError`` naming the field
#: and listing the world's choices, the step undone.
WORLD_DEPENDENT = {("Intent", "spray_material"), ("Intent", "select"), ("Emitter", "material")}
#: Arguments that name a file: a string that names none is the ``OSError`` opening it
#: raises (``FileNotFoundError``), as for any file Python opens.
PATHS = {("Sandbox.from_png", "mask"), ("Sandbox.from_png", "properties")}
PLAYER = 1  # the entity id of game_world's player


def game_world() -> Sandbox:
    """A running game: floor, sand in flight, a player with the grenade, health, emitters, events."""
    sb = Sandbox(48, 32, seed=1, plugins=[physics_plugin, game_plugin, grenade, health_plugin,
                                          emitters_plugin, events_plugin])
    sb.paint_rect(0, 24, 48, 8, "dirt")
    sb.spray(10.5, 5.5, 40.0, 0.0, 5, "sand")
    spawn_player(sb, 30, 20, FixedController(Intent(aim_x=40, aim_y=5, fire=True)))
    return sb


@dataclass(frozen=True)
class Entry:
    """One public callable: ``call(sb, arguments)`` makes the call in the world ``world()``
    (returning a new Sandbox it made, if any, to be stepped and closed); ``valid`` are
    arguments it accepts, each of which is replaced by each bad value in turn."""

    name: str
    call: Callable[[Sandbox, dict[str, Any]], object]
    valid: dict[str, Any]
    world: Callable[[], Sandbox] = game_world
    skip: frozenset[str] = field(default_factory=frozenset)  # arguments of any value (documented why)


def _non_finite(data: object) -> bool:
    if isinstance(data, float):
        return math.isnan(data) or (math.isinf(data) and data < 0)
    if isinstance(data, (list, tuple)):
        return any(_non_finite(item) for item in data)
    if isinstance(data, dict):
        return any(_non_finite(item) for item in data.values())
    return False


def _all_numbers_finite(sb: Sandbox) -> str | None:
    """None if every pixel column and every component number is finite (a +inf field,
    such as a fuse of no end, may be meant) and the census balances; else what is not."""
    pixels = sb.pixels
    for name in ("x", "y", "prev_x", "prev_y", "vx", "vy"):
        if not np.isfinite(getattr(pixels, name)).all():
            return f"pixels.{name} holds non-finite values"
    for entity, components in sb.entity_records():
        for kind, fields in components:
            if _non_finite(fields):
                return f"entity {entity} {kind} holds a non-finite number: {fields}"
    if not sb.census().balanced:
        return f"census unbalanced: {sb.census()}"
    return None


def _attempt(entry: Entry, sb: Sandbox, argument: str, label: str, value: object) -> tuple[str | None, bool]:
    """(None if the bad value is handled well, else what went wrong; whether ``sb`` is
    as it was -- refused with its hash unchanged -- and may serve the next attempt)."""
    where = f"{entry.name}({argument}={label})"
    before = sb.state_hash()
    try:
        made = entry.call(sb, {**entry.valid, argument: value})
    except (ValueError, TypeError) as error:
        if sb.state_hash() != before:
            return f"{where}: refused, but the sandbox changed", False
        if argument not in str(error):
            return f"{where}: {type(error).__name__} does not name {argument!r}: {error}", True
        return None, True
    except OSError as error:
        if (entry.name, argument) in PATHS and isinstance(value, str) and sb.state_hash() == before:
            return None, True
        return f"{where}: {type(error).__name__} (not a ValueError or TypeError): {error}", False
    except Exception as error:
        return f"{where}: {type(error).__name__} (not a ValueError or TypeError): {error}", False
    target = made if isinstance(made, Sandbox) else sb
    try:
        return _runs(entry, target, argument, where), target is not sb and sb.state_hash() == before
    finally:
        if target is not sb:
            target.close()


def _runs(entry: Entry, target: Sandbox, argument: str, where: str) -> str | None:
    """None if ``target`` (which accepted the value) hashes, steps and stays finite."""
    try:
        accepted = target.state_hash()
    except Exception as error:
        return f"{where}: accepted, then state_hash fails: {type(error).__name__}: {error}"
    try:
        target.step(STEPS)
    except StepError as error:
        cause = error.__cause__
        if ((entry.name, argument) in WORLD_DEPENDENT and isinstance(cause, ValueError)
                and argument in str(cause) and target.state_hash() == accepted):
            return None
        return f"{where}: accepted, then a step fails: {type(cause).__name__}: {cause}"
    except Exception as error:
        return f"{where}: accepted, then a step fails: {type(error).__name__}: {error}"
    problem = _all_numbers_finite(target)
    return None if problem is None else f"{where}: accepted, then {problem}"


def audit(entry: Entry, values: list[tuple[str, object]]) -> tuple[int, list[str]]:
    """(attempts made, problems found) for every argument of ``entry`` and each of
    ``values``.  A world that refused a value unchanged serves the next attempt."""
    problems: list[str] = []
    attempts = 0
    sb: Sandbox | None = None
    try:
        for argument in entry.valid:
            if argument in entry.skip:
                continue
            for label, value in values:
                if sb is None:
                    sb = entry.world()
                problem, reusable = _attempt(entry, sb, argument, label, value)
                attempts += 1
                if problem is not None:
                    problems.append(problem)
                if not reusable:
                    sb.close()
                    sb = None
    finally:
        if sb is not None:
            sb.close()
    return attempts, problems


# ------------------------------------------------------------------ entries
def _in_world(make: Callable[..., object]) -> Callable[[Sandbox, dict[str, Any]], object]:
    def call(sb: Sandbox, arguments: dict[str, Any]) -> object:
        with sb.world():
            return make(sb, **arguments)
    return call


def _player(sb: Sandbox) -> int:
    with sb.world():
        return next(entity for entity, _ in esper.get_component(Player))


def _bullet_with(sb: Sandbox, component: object) -> None:
    parts: dict[type, object] = {Bullet: Bullet(radius=3.0), Position: Position(20.5, 5.5),
                                 PreviousPosition: PreviousPosition(20.5, 5.5), Velocity: Velocity(50.0, 0.0)}
    parts[type(component)] = component
    with sb.world():
        esper.create_entity(*parts.values())


def _trait(sb: Sandbox, component: object) -> None:
    with sb.world():
        fire_bullet(sb, 20.5, 5.5, 50.0, 0.0, 3.0, traits=[component])


def _replace_on_player(sb: Sandbox, component: object) -> None:
    with sb.world():
        esper.add_component(_player(sb), component)


def _held_weapon(sb: Sandbox, component: object) -> None:
    with sb.world():
        esper.create_entity(Weapon(), component)


def _spawned(keyword: str, intent: Intent) -> Callable[[Sandbox, object], None]:
    def place(sb: Sandbox, component: object) -> None:
        spawn_player(sb, 12, 20, FixedController(intent), **{keyword: component})
    return place


def _controlled_by(sb: Sandbox, intent: object) -> None:
    spawn_player(sb, 12, 20, FixedController(intent))  # type: ignore[arg-type]


def _entity(sb: Sandbox, component: object) -> None:
    with sb.world():
        esper.create_entity(component)


def _with_health(sb: Sandbox, component: object) -> None:
    add_health(sb, _player(sb), component)  # type: ignore[arg-type]


def _material(sb: Sandbox, material: object) -> None:
    sb.materials.register(material)  # type: ignore[arg-type]
    _use_material(sb, material.name)  # type: ignore[attr-defined]


def _use_material(sb: Sandbox, name: str) -> None:
    sb.paint_rect(20, 16, 6, 8, name)
    sb.spray(23.5, 2.5, 0.0, 200.0, 20, name)
    sb.queue_explosion(23.0, 20.0, 4.0)


PLACEMENTS: dict[type, tuple[Callable[[Sandbox, object], None], dict[str, Any]]] = {
    Position: (_bullet_with, {"x": 20.5, "y": 5.5}),
    PreviousPosition: (_bullet_with, {"x": 20.5, "y": 5.5}),
    Velocity: (_bullet_with, {"vx": 50.0, "vy": 0.0}),
    Bullet: (_bullet_with, {"radius": 3.0, "debris_speed": 800.0, "owner": 0, "gravity_scale": 1.0}),
    Penetrating: (_trait, {"depth": 4}),
    Bouncing: (_trait, {"bounces": 2, "off": ("dirt",), "restitution": 0.5}),
    Fuse: (_trait, {"seconds": 0.05}),
    Splitting: (_trait, {"parts": 3, "speed": 100.0, "radius": 2.0, "fan": 1.0}),
    HeldBy: (_held_weapon, {"holder": 1}),
    Arsenal: (_replace_on_player, {"weapons": [], "active": 0}),
    Weapon: (_spawned("weapon", Intent(aim_x=40, aim_y=5, fire=True)),
             {"fire_interval": 0.01, "muzzle_speed": 300.0, "radius": 3.0, "name": "gun", "pellets": 2,
              "spread": 0.1, "magazine": 3, "reload_time": 0.02, "rounds": 1, "reload_left": 0.0, "cooldown": 0.0,
              "gravity_scale": 1.0, "debris_speed": 500.0}),
    Sprayer: (_spawned("sprayer", Intent(aim_x=40, aim_y=5, spray=True)),
              {"interval": 0.01, "count": 3, "min_speed": 100.0, "max_speed": 200.0, "spread": 0.1,
               "cooldown": 0.0, "materials": ("sand", "dirt")}),
    Player: (_spawned("player", Intent(move=1, jump=True)),
             {f.name: f.default for f in dataclasses.fields(Player)}),
    Intent: (_controlled_by, {f.name: f.default for f in dataclasses.fields(Intent)} | {"select": 0}),
    Health: (_with_health, {"hp": 50.0, "max_hp": 100.0, "blast_damage": 1.0, "blast_reach": 1.5}),
    Emitter: (_entity, {"x": 5.0, "y": 5.0, "width": 3.0, "height": 2.0, "rate": 200.0, "vx": 10.0, "vy": 0.0,
                        "spread": 5.0, "material": "sand", "backlog": 0.0, "active": True}),
    ScriptedExplosion: (_entity, {"at": 0.02, "x": 20.0, "y": 24.0, "radius": 4.0, "debris_speed": 300.0}),
    Material: (_material, {"id": 40, "name": "clay", "palette": (0xFF808080,), "stickiness": 100.0,
                           "bounciness": 0.5, "strength": 0.2, "surface_stickiness": 10.0,
                           "surface_bounciness": 0.3, "repose": 30.0, "bearing": 1000}),
}


def _component_entry(kind: type) -> Entry:
    place, valid = PLACEMENTS[kind]
    return Entry(kind.__name__, lambda sb, arguments: place(sb, kind(**arguments)), valid)


@functools.cache
def _files() -> Path:
    """A folder of this process's own with a terrain PNG and a save of the game world."""
    folder = Path(tempfile.mkdtemp(prefix="public-arguments-"))
    atexit.register(shutil.rmtree, folder, True)  # gone when the test run ends
    rgba = np.zeros((24, 32, 4), dtype=np.uint8)
    rgba[16:, :, :] = 200
    write_png(folder / "map.png", rgba)
    with game_world() as sb:
        sb.save(str(folder / "game.save"))
    return folder


def _from_png(sb: Sandbox, arguments: dict[str, Any]) -> Sandbox:
    return Sandbox.from_png(str(_files() / "map.png"), **arguments)


def _load(sb: Sandbox, arguments: dict[str, Any]) -> Sandbox:
    return Sandbox.load(str(_files() / "game.save"), **arguments)


SANDBOX_OPTIONS = {"seed": 3, "gravity": 980.0, "dt": 1 / 60, "destruction_resolution": 1, "normal_radius": 3,
                   "kernels": "auto", "max_steps_per_advance": 8, "debris": "ejecta", "crater": "hardness",
                   "traversal": "corner-safe", "contact": "impact", "integrator": "exact", "settle": True,
                   "settle_rate": 60.0, "normal_window": "round", "bounce": True, "materials": None, "plugins": None}


def _new_sandbox(sb: Sandbox, arguments: dict[str, Any]) -> Sandbox:
    made = Sandbox(**arguments)
    try:
        made.paint_rect(0, made.terrain.height - 4, made.terrain.width, 4, "dirt")
        made.spray(2.5, 1.5, 30.0, 0.0, 5, "sand")
        made.queue_explosion(4.0, float(made.terrain.height - 2), 2.0)
    except BaseException:
        made.close()
        raise
    return made


def _audited_plugin(sb: Sandbox) -> None:
    sb.add_resource("audited", [0])


@system(phase=Phase.RESPOND, name="audited_system")
def _audited_system(sb: Sandbox) -> None:
    pass


def _system_named(sb: Sandbox, name: object) -> None:
    @system(phase=Phase.RESPOND, name=name)  # type: ignore[arg-type]
    def audited(sandbox: Sandbox) -> None:
        pass
    sb.add_system(audited)


ENTRIES: list[Entry] = [
    Entry("Sandbox", _new_sandbox, {"width": 32, "height": 24, **SANDBOX_OPTIONS}),
    Entry("Sandbox.generated", lambda sb, a: Sandbox.generated(**a), {"width": 48, "height": 32, "world_seed": 2}),
    Entry("Sandbox.from_terrain", lambda sb, a: Sandbox.from_terrain(**a),
          {"terrain": Terrain(16, 12), "seed": 1, "dt": 0.02}),
    Entry("Sandbox.from_png", _from_png, {"mask": None, "material": "dirt", "air_colour": None, "properties": None,
                                          "air_tolerance": 0, "seed": 1}),
    Entry("Sandbox.load", _load, {"plugins": (grenade,)}),
    Entry("Sandbox.step", lambda sb, a: sb.step(**a), {"n": 1}),
    Entry("Sandbox.advance", lambda sb, a: sb.advance(**a), {"seconds": 0.02}),
    Entry("Sandbox.paint_rect", lambda sb, a: sb.paint_rect(**a), {"x": 2, "y": 2, "w": 3, "h": 3, "material": "sand"}),
    Entry("Sandbox.explode", lambda sb, a: sb.explode(**a), {"x": 20.0, "y": 24.0, "radius": 4.0,
                                                            "debris_speed": 300.0}),
    Entry("Sandbox.queue_explosion", lambda sb, a: sb.queue_explosion(**a), {"x": 20.0, "y": 24.0, "radius": 4.0,
                                                                            "debris_speed": 300.0}),
    Entry("Sandbox.spray", lambda sb, a: sb.spray(**a), {"x": 5.5, "y": 5.5, "vx": 30.0, "vy": -10.0, "count": 4,
                                                        "material": "sand", "spread": 0.2}),
    Entry("Sandbox.load_terrain", lambda sb, a: sb.load_terrain(**a), {"terrain": Terrain(48, 32)}),
    Entry("Sandbox.use", lambda sb, a: sb.use(**a), {"plugin": _audited_plugin, "name": "audited"}),
    Entry("Sandbox.register_component", lambda sb, a: sb.register_component(**a),
          {"kind": Fuse, "access": "fuses", "saved": True}),
    Entry("Sandbox.add_system", lambda sb, a: sb.add_system(**a), {"fn": _audited_system}),
    Entry("Sandbox.has_system", lambda sb, a: sb.has_system(**a), {"fn": "detonate"}),
    Entry("system(name=...)", lambda sb, a: _system_named(sb, **a), {"name": "audited"}),
    Entry("Sandbox.add_set", lambda sb, a: sb.add_set(**a), {"name": "audited", "after": (), "before": (),
                                                            "doc": "", "chain": False}),
    Entry("Sandbox.add_resource", lambda sb, a: sb.add_resource(**a),
          {"name": "audited", "value": [1, 2], "saved": True, "hashed": True, "transient": False}),
    Entry("Sandbox.resource", lambda sb, a: sb.resource(**a), {"name": "explosions"}),
    Entry("Sandbox.set_resource", lambda sb, a: sb.set_resource(**a), {"name": "explosions", "value": []}),
    Entry("Sandbox.has_resource", lambda sb, a: sb.has_resource(**a), {"name": "explosions"}),
    Entry("Sandbox.entity_records", lambda sb, a: sb.entity_records(**a), {"ranked": False, "strict": False}),
    Entry("Terrain.is_solid", lambda sb, a: sb.terrain.is_solid(**a), {"x": 3, "y": 3}),
    Entry("Terrain.are_solid", lambda sb, a: sb.terrain.are_solid(**a),
          {"xs": np.array([1, 2]), "ys": np.array([3, 4])}),
    Entry("Terrain.material_at", lambda sb, a: sb.terrain.material_at(**a),
          {"xs": np.array([1, 2]), "ys": np.array([3, 4])}),
    Entry("Terrain.normal", lambda sb, a: sb.terrain.normal(**a), {"x": 3, "y": 24, "radius": 3}),
    Entry("Terrain.normals", lambda sb, a: sb.terrain.normals(**a),
          {"xs": np.array([1, 2]), "ys": np.array([24, 24]), "radius": 3}),
    Entry("Terrain.cells_of", lambda sb, a: sb.terrain.cells_of(**a), {"material": 1}),
    Entry("Terrain.set_loose", lambda sb, a: sb.terrain.set_loose(**a), {"loose": np.zeros(48 * 32, dtype=bool)}),
    Entry("Terrain.override_cells", lambda sb, a: sb.terrain.override_cells(**a),
          {"flat_index": 30 * 48 + 3, "stickiness": 10.0, "bounciness": 0.5, "strength": 0.5}),
    Entry("MaterialTable.add", lambda sb, a: _use_material(sb, sb.materials.add(**a).name),
          {"name": "clay", "palette": (0xFF808080,), "stickiness": 100.0, "bounciness": 0.5, "strength": 0.2,
           "repose": 30.0, "bearing": 1000}),
    Entry("spawn_player", lambda sb, a: spawn_player(sb, **a), {"x": 12.0, "y": 20.0, "source": None,
                                                               "player": None, "weapon": None, "sprayer": None}),
    Entry("attach_controller", lambda sb, a: attach_controller(sb, **a),
          {"player": PLAYER, "controller": FixedController(Intent(move=1))}),
    Entry("fire_bullet", _in_world(fire_bullet), {"x": 20.5, "y": 5.5, "vx": 50.0, "vy": 0.0, "radius": 3.0,
                                                  "owner": 0, "traits": (), "debris_speed": 300.0,
                                                  "gravity_scale": 1.0}),
    Entry("register_weapon", lambda sb, a: register_weapon(sb, **a),
          {"name": "audited", "factory": grenade.make, "takes_over_collision": ()}),
    Entry("add_health", lambda sb, a: add_health(sb, **a), {"entity": PLAYER, "health": None}),
    Entry("set_health_defaults", lambda sb, a: set_health_defaults(sb, **a), {"health": Health()}),
    Entry("register_effect", lambda sb, a: register_effect(sb, **a),
          {"name": "audited", "systems": (), "requires": (), "doc": "", "components": ()}),
    Entry("load_scene", lambda sb, a: load_scene(**a), {"name_or_path": "sand-rain", "kernels": "auto", "plugins": ()}),
    *(_component_entry(kind) for kind in PLACEMENTS),
]
#: Public Sandbox members that take no argument worth auditing, and why.
NOT_ARGUMENTS = {
    "close": "no argument", "world": "no argument", "state_hash": "no argument", "census": "no argument",
    "component_name": "a type, asked by the engine (not state-changing)", "is_saved_component": "as component_name",
    "known_access": "no argument", "resource_entries": "no argument",
    "save": "a path: tests/test_persist.py and tests/test_bad_inputs.py",
    "checkpoint": "the transactions' own undo (engine.ecs.transaction), tests/test_transactions.py",
    "load_property_mask": "a path: tests/test_property_mask.py",
}


def test_every_public_sandbox_method_is_audited_or_excused():
    listed = {entry.name.split(".", 1)[1] for entry in ENTRIES if entry.name.startswith("Sandbox.")}
    public = {name for name, member in inspect.getmembers(Sandbox) if not name.startswith("_")
              and callable(member) and not isinstance(inspect.getattr_static(Sandbox, name), property)}
    assert public - listed - set(NOT_ARGUMENTS) == set()
    options = set(inspect.signature(Sandbox.__init__).parameters) - {"self"}
    assert options == set(ENTRIES[0].valid)


def test_every_field_of_every_audited_component_is_fed_bad_values():
    for kind, (_, valid) in PLACEMENTS.items():
        assert set(valid) == {f.name for f in dataclasses.fields(kind)}, kind.__name__


@pytest.mark.parametrize("entry", ENTRIES, ids=[entry.name for entry in ENTRIES])
def test_each_argument_fed_the_telling_bad_values_is_refused_naming_it_or_runs(entry):
    attempts, problems = audit(entry, FAST_VALUES)
    assert not problems, f"{len(problems)} of {attempts}:\n" + "\n".join(problems)


@pytest.mark.slow
@pytest.mark.parametrize("entry", ENTRIES, ids=[entry.name for entry in ENTRIES])
def test_each_argument_fed_every_bad_value_is_refused_naming_it_or_runs(entry):
    attempts, problems = audit(entry, BAD_VALUES)
    assert not problems, f"{len(problems)} of {attempts}:\n" + "\n".join(problems)


def test_the_valid_arguments_of_every_entry_are_accepted_and_run():
    """The audit's baseline: with no bad value every entry runs (so a refusal is the bad value's doing)."""
    for entry in ENTRIES:
        with entry.world() as sb:
            made = entry.call(sb, dict(entry.valid))
            target = made if isinstance(made, Sandbox) else sb
            try:
                target.step(STEPS)
                assert _all_numbers_finite(target) is None, entry.name
            finally:
                if target is not sb:
                    target.close()
