"""Scenes: a TOML file says what a world needs, and exactly that pipeline is built.

A scene names its ``effects``; each effect brings the systems it needs and pulls in
the effects it depends on (listed in :data:`EFFECTS`), and nothing else is scheduled:
a sand rain has no player, bullet or explosion system.  The file also gives the world
(size, seed), the terrain (procedural with :class:`engine.world.worldgen.WorldParams`
fields, or a PNG with an optional mask and property mask), simulation parameters,
extra weapon and material plugins, and entities: players, emitters, scripted
explosions and painted rectangles.

Every mistake is a :class:`SceneError` (a ``ValueError``) that names the file, the key
and the valid choices: values of the wrong type, out of range or naming nothing known,
arrays whose items are not tables, files that are not UTF-8 TOML, and materials that
create matter (emitters) given as air.
The format is documented in docs/scenes.md (every key) and by the shipped scene files beside this module.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any
from collections.abc import Callable

from pixel_terrain.engine import physics
from pixel_terrain.engine.ecs.schedule import spec_of
from pixel_terrain.engine.limits import MAX_WORLD_SIDE
from pixel_terrain.systems import emitters, game

if TYPE_CHECKING:
    from pixel_terrain.engine.sandbox import Sandbox

SCENE_DIR = Path(__file__).resolve().parent


@dataclass(frozen=True)
class Effect:
    """What one effect name brings: its systems (functions), the effects it needs, the
    component types it registers (a type, or ``(type, access)``) and an optional
    ``setup(sandbox)`` run before its systems are added (idempotent, e.g. the game layer's)."""

    systems: tuple[Any, ...] = ()
    requires: tuple[str, ...] = ()
    doc: str = ""
    components: tuple[Any, ...] = ()
    setup: Callable[["Sandbox"], None] | None = None
    implied_by: tuple[str, ...] = ()  # joins by itself when every one of these effects is in


#: An effect a plugin registers is an :class:`Effect` like the shipped ones (the old name).
PluginEffect = Effect

#: The shipped effects: name -> :class:`Effect` (plugins add theirs with :func:`register_effect`).
EFFECTS: dict[str, Effect] = {
    "stick": Effect((physics.integrate, physics.raycast_collide, physics.stick_or_bounce), (),
                    "moving pixels fly, raycast against the terrain and stick where they land"),
    "gravity": Effect((), ("stick",), "gravity pulls moving pixels down (without it gravity is 0)"),
    "bounce": Effect((), ("stick",), "fast hits bounce about the surface normal (without it every hit sticks)"),
    "explosions": Effect((physics.detonate,), ("stick",), "queued explosions carve the terrain into debris"),
    "players": Effect((game.read_intents, game.move_players), (), "player boxes that run, jump, climb and collide",
                      setup=game.game_setup),
    "knockback": Effect((game.knock_back_players,), ("players", "explosions"), "blasts push players away",
                        setup=game.game_setup, implied_by=("players", "explosions")),
    "bullets": Effect((game.move_bullets, game.collide_bullets), ("explosions",), "bullets fly and explode on contact",
                      setup=game.game_setup),
    "weapons": Effect((game.select_weapon, game.fire_weapons), ("players", "bullets"),
                      "players fire the weapons listed under `weapons`", setup=game.game_setup),
    "spray": Effect((game.fire_sprayers,), ("players", "stick"), "players spray moving pixels", setup=game.game_setup),
    "emitters": Effect((emitters.emit,), ("stick",), "emitters rain moving pixels over an area",
                       ((emitters.Emitter, "emitters"),)),
    "events": Effect((emitters.run_events,), ("explosions",), "scripted explosions at given times",
                     ((emitters.ScriptedExplosion, "events"),)),
    "settle": Effect((physics.settle,), ("stick",),
                     "deposited sand and dirt topple to their angle of repose (heaps, not whiskers)"),
    "render": Effect((), (), "the demo draws the scene (no simulation system)"),
}


def _weapon_plugins() -> dict[str, Any]:
    from pixel_terrain.systems.weapons import ALL_WEAPON_PLUGINS
    return {module.__name__.rsplit(".", 1)[-1]: module for module in ALL_WEAPON_PLUGINS}


def _material_plugins() -> dict[str, Any]:
    from pixel_terrain.systems import materials
    return {module.__name__.rsplit(".", 1)[-1]: module for module in materials.ALL_MATERIAL_PLUGINS}


def register_effect(sb: "Sandbox", name: str, *, systems: tuple[Any, ...] = (), requires: tuple[str, ...] = (),
                    doc: str = "", components: tuple[type, ...] = ()) -> None:
    """For plugins: an effect scenes may list in ``effects``; its systems are scheduled only then.

    A name already shipped or registered is a ``ValueError`` (never a replacement).
    """
    if not sb.has_resource("scene_effects"):
        sb.add_resource("scene_effects", {}, saved=False, hashed=False)
    table = sb.resource("scene_effects")
    if name in EFFECTS or name in table:
        raise ValueError(f"an effect named {name!r} is already registered")
    table[name] = Effect(tuple(systems), tuple(requires), doc, tuple(components))


def effect_table(sb: "Sandbox | None") -> dict[str, Effect]:
    """Every effect a scene on ``sb`` may list: the shipped ones and those its plugins registered."""
    table: dict[str, Effect] = dict(EFFECTS)
    if sb is not None and sb.has_resource("scene_effects"):
        table.update(sb.resource("scene_effects"))
    return table


class SceneError(ValueError):
    """A scene file that cannot be built; the message names the file and the key."""


class _Reader:
    """Typed access to one table of the scene, with errors that name file and key."""

    def __init__(self, path: Path, table: dict[str, Any], where: str) -> None:
        self.path, self.table, self.where = path, table, where
        self.used: set[str] = set()

    def fail(self, key: str, message: str) -> SceneError:
        return SceneError(f"{self.path}: {self.where}{key}: {message}")

    def get(self, key: str, kind: type | tuple[type, ...], default: Any = None, *,
            low: float | None = None, high: float | None = None, choices: tuple[Any, ...] = ()) -> Any:
        self.used.add(key)
        if key not in self.table:
            return default
        value = self.table[key]
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if isinstance(value, bool) and kind is not bool:
            raise self.fail(key, f"expected {getattr(kind, '__name__', kind)}, got {value!r}")
        if not isinstance(value, kind):
            raise self.fail(key, f"expected {getattr(kind, '__name__', kind)}, got {value!r}")
        if isinstance(value, float) and not math.isfinite(value):
            raise self.fail(key, f"must be finite, got {value!r}")
        number: Any = value  # a number whenever a bound is given
        if low is not None and number < low or high is not None and number > high:
            raise self.fail(key, f"must be in {low}..{high}, got {value!r}")
        if choices and value not in choices:
            raise self.fail(key, f"must be one of {list(choices)}, got {value!r}")
        return value

    def strings(self, key: str, choices: tuple[str, ...]) -> list[str]:
        values = self.get(key, list, [])
        for value in values:
            if not isinstance(value, str):
                raise self.fail(key, f"expected a list of names, got {value!r} in it; valid choices: {sorted(choices)}")
            if value not in choices:
                raise self.fail(key, f"unknown {value!r}; valid choices: {sorted(choices)}")
        if len(set(values)) != len(values):
            raise self.fail(key, f"lists a name twice: {values}")
        return values

    def tables(self, key: str) -> list[dict[str, Any]]:
        """An array of tables (``[[key]]``): each item must be a table."""
        items = self.get(key, list, [])
        for i, item in enumerate(items):
            if not isinstance(item, dict):
                raise SceneError(f"{self.path}: [[{key}]] #{i + 1}: expected a table "
                                 f"([[{key}]] with keys), got {item!r}")
        return items

    def check_unknown(self) -> None:
        unknown = sorted(set(self.table) - self.used)
        if unknown:
            raise self.fail(unknown[0], f"unknown key; valid keys: {sorted(self.used)}")


def resolve_effects(requested: list[str], table: dict[str, Any] | None = None) -> list[str]:
    """The requested effects plus everything they depend on, in a stable order."""
    table = EFFECTS if table is None else table
    wanted: list[str] = []

    def add(name: str) -> None:
        for dependency in table[name].requires:
            add(dependency)
        if name not in wanted:
            wanted.append(name)

    for name in requested:
        add(name)
    for name, effect in table.items():
        implied_by = getattr(effect, "implied_by", ())
        if implied_by and all(other in wanted for other in implied_by):
            add(name)
    return wanted


def scene_path(name_or_path: str | Path) -> Path:
    """A path as given, or the name of a shipped scene (``caves`` → the shipped caves.toml)."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        return path
    candidate = SCENE_DIR / f"{name_or_path}.toml"
    if not candidate.exists():
        raise SceneError(f"scene {str(name_or_path)!r} not found; shipped scenes: {list_scenes()}")
    return candidate


def list_scenes() -> list[str]:
    """The shipped scenes' names (the TOML files beside this module), sorted."""
    return sorted(p.stem for p in SCENE_DIR.glob("*.toml"))


def _parse(text: str, path: Path) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise SceneError(f"{path}: not valid TOML: {error}") from None


def _scene_options(path: Path, data: dict[str, Any], kernels: str) -> tuple[int, int, dict[str, Any]]:
    """The Sandbox's constructor options a scene gives (checked)."""
    effects_listed = data.get("effects", [])
    world = _Reader(path, data.get("world", {}) if isinstance(data.get("world", {}), dict) else {}, "[world] ")
    width = world.get("width", int, 1024, low=1, high=MAX_WORLD_SIDE)
    height = world.get("height", int, 512, low=1, high=MAX_WORLD_SIDE)
    seed = world.get("seed", int, 0, low=0)
    world.check_unknown()
    from pixel_terrain.engine.world.terrain import check_size
    try:
        check_size(width, height)
    except ValueError as error:
        raise world.fail("width", str(error)) from None
    sim = _Reader(path, data.get("simulation", {}) if isinstance(data.get("simulation", {}), dict) else {},
                  "[simulation] ")
    has_gravity = isinstance(effects_listed, list) and "gravity" in effects_listed
    if not has_gravity and "gravity" in sim.table:
        raise sim.fail("gravity", "is set but the effect 'gravity' is not listed in effects")
    options = dict(
        seed=seed,
        dt=sim.get("dt", float, 1 / 60, low=1e-6, high=1.0),
        destruction_resolution=sim.get("destruction_resolution", int, 2, low=1, high=8),
        normal_radius=sim.get("normal_radius", int, 3, low=1, high=16),
        gravity=sim.get("gravity", float, 980.0, low=-1e6, high=1e6) if has_gravity else 0.0,
        debris=sim.get("debris", str, "ejecta", choices=("ejecta", "radial")),
        crater=sim.get("crater", str, "hardness", choices=("hardness", "chance")),
        traversal=sim.get("traversal", str, "corner-safe", choices=("corner-safe", "bresenham")),
        contact=sim.get("contact", str, "impact", choices=("impact", "cell")),
        max_steps_per_advance=sim.get("max_steps_per_advance", int, 8, low=1, high=10_000),
        kernels=kernels,
        settle=isinstance(effects_listed, list) and "settle" in effects_listed,
        bounce=isinstance(effects_listed, list) and "bounce" in effects_listed,
    )
    sim.check_unknown()
    return width, height, options


#: Where file plugins live in ``sys.modules``: one package per folder, named by its path.
FILE_PLUGIN_PACKAGE = "pixel_terrain_file_plugins"
#: Every plugin error ends with this: what a plugin entry is, and both ways to give one.
PLUGIN_HELP = ("a plugin is a module path (package.module) or a file (./x.py, or a package folder ./x/ "
               "with __init__.py): list it in a scene's `plugins = [...]` (files relative to the scene) "
               "or give it to the demo with --plugin MODULE_OR_FILE (files relative to the working folder)")


def _folder_package(folder: Path) -> str:
    """The package whose ``__path__`` is ``folder`` (made once): files in it import as its
    submodules, so a plugin's relative imports (``from . import helpers``) find its siblings."""
    import hashlib
    import importlib.machinery
    import importlib.util
    import sys

    if FILE_PLUGIN_PACKAGE not in sys.modules:
        root = importlib.machinery.ModuleSpec(FILE_PLUGIN_PACKAGE, None, is_package=True)
        root.submodule_search_locations = []
        sys.modules[FILE_PLUGIN_PACKAGE] = importlib.util.module_from_spec(root)
    name = f"{FILE_PLUGIN_PACKAGE}.f{hashlib.sha256(str(folder).encode()).hexdigest()[:12]}"
    if name not in sys.modules:
        spec = importlib.machinery.ModuleSpec(name, None, is_package=True)
        spec.submodule_search_locations = [str(folder)]
        package = importlib.util.module_from_spec(spec)
        package.__doc__ = f"file plugins in {folder}"
        sys.modules[name] = package
        setattr(sys.modules[FILE_PLUGIN_PACKAGE], name.rsplit(".", 1)[1], package)
    return name


def import_plugin(entry: str, base: Path, origin: str) -> Any:
    """A plugin named by trusted input: ``package.module`` (imported) or a file -- ``./x.py``,
    or a package folder ``./x/`` -- relative to ``base`` (a scene's folder, or the working
    folder for the demo's ``--plugin``).  ``origin`` says where the entry was written
    (``"<scene file>: plugins"``, ``"--plugin"``); every error names it and :data:`PLUGIN_HELP`.

    A file imports as a real module: ``<FILE_PLUGIN_PACKAGE>.f<hash of its folder>.<name>``,
    the same name each time for the same file (its registry name, which saves record), with
    its folder as that package's path (relative imports of siblings work) and on ``sys.path``
    (plain ``import sibling`` works too)."""
    import importlib
    import sys

    target = (base / entry)
    if _is_file_entry(entry):
        file = target.resolve()
        if file.is_dir():
            if not (file / "__init__.py").is_file():
                raise SceneError(f"{origin}: {entry!r}: the folder {file} has no __init__.py; {PLUGIN_HELP}")
        elif not file.is_file() or file.suffix != ".py":
            raise SceneError(f"{origin}: {entry!r}: no such file {file}; {PLUGIN_HELP}")
        stem = file.name if file.is_dir() else file.stem
        if not stem.isidentifier():
            raise SceneError(f"{origin}: {entry!r}: {stem!r} is not a Python module name; {PLUGIN_HELP}")
        folder = str(file.parent)
        if folder not in sys.path:
            sys.path.append(folder)
        module_name = f"{_folder_package(file.parent)}.{stem}"
        try:
            return importlib.import_module(module_name)
        except Exception as error:
            raise SceneError(f"{origin}: {entry!r} ({file}) failed to import: {error!r}; {PLUGIN_HELP}") from None
    try:
        return importlib.import_module(entry)
    except ImportError as error:
        raise SceneError(f"{origin}: {entry!r} cannot be imported: {error}; {PLUGIN_HELP}") from None


def load_scene(name_or_path: str | Path, *, kernels: str = "auto", plugins: Any = ()) -> "Sandbox":
    """Build the Sandbox a scene file describes (see the module docstring).

    ``plugins`` (objects) and the scene's own ``plugins`` (imported: a scene file is
    input its user chose) are applied first; then the scene plugin (:func:`scene_plugin`, configured with the
    file's whole text) builds the pipeline; then the terrain and entities are placed.
    A save of the result embeds the text, so loading it never reads the file again.
    """
    from pixel_terrain.engine.sandbox import Sandbox

    path = scene_path(name_or_path)
    try:
        raw = path.read_bytes()
    except OSError as error:
        raise SceneError(f"{path}: cannot be read: {error}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as error:
        raise SceneError(f"{path}: not UTF-8 text (byte {error.start}): a scene is a UTF-8 TOML file") from None
    data = _parse(text, path)
    top = _Reader(path, data, "")
    listed = top.get("plugins", list, [])
    for entry in listed:
        if not isinstance(entry, str) or not entry:
            raise top.fail("plugins", f"entries must be module paths or files, got {entry!r}")
    outside = [import_plugin(entry, path.parent, f"{path}: plugins") for entry in listed]
    width, height, options = _scene_options(path, data, kernels)
    config = {"text": text, "origin": str(path.resolve())}
    try:
        # Plugins come as functions, modules and (function, config) pairs.
        chosen: list[Any] = [*plugins, *outside, (scene_plugin, config)]
        sb = Sandbox(width, height, plugins=chosen, **options)
    except SceneError:
        raise
    except ValueError as error:
        raise SceneError(f"{path}: {error}") from None
    try:
        effects = list(sb.resource("scene")["effects"])
        _load_terrain(sb, path, data.get("terrain", {}), width, height)
        _place_entities(sb, path, data, effects)
        sb.schedule  # noqa: B018  (build now: an ambiguous or broken pipeline fails here, naming the systems)
    except SceneError:
        sb.close()
        raise
    except ValueError as error:  # anything the engine refused names the file at least
        sb.close()
        raise SceneError(f"{path}: {error}") from None
    except Exception:
        sb.close()
        raise
    return sb


def scene_plugin(sb: "Sandbox", *, text: str, origin: str = "<scene>") -> None:
    """The plugin a scene is: ``text`` is the scene file's whole TOML, ``origin`` its path.

    It checks the scene against what the sandbox's plugins offer (effects, weapons,
    materials: shipped, installed, or registered by the scene's own ``plugins``,
    which must already be applied), schedules exactly the systems the effects call
    for, applies the weapon and material plugins the scene names, and registers the
    ``"scene"`` resource (name, path and text).  Terrain and entities are placed by
    :func:`load_scene`; a save restores them instead.
    """
    path = Path(origin)
    data = _parse(text, path)
    top = _Reader(path, data, "")
    for section in ("world", "terrain", "simulation"):
        top.get(section, dict, {})
    for array in ("players", "emitters", "events", "rects"):
        top.tables(array)
    top.get("plugins", list, [])
    table = effect_table(sb)
    requested = top.strings("effects", tuple(table))
    if not requested:
        raise top.fail("effects", f"a scene needs at least one effect; valid choices: {sorted(table)}")
    weapons = top.get("weapons", list, [])
    material_names = top.get("materials", list, [])
    for key, values in (("weapons", weapons), ("materials", material_names)):
        if not all(isinstance(v, str) for v in values) or len(set(values)) != len(values):
            raise top.fail(key, f"must be a list of distinct names, got {values!r}")
    top.get("name", str, path.stem)
    top.get("description", str, "")
    top.check_unknown()
    effects = resolve_effects(requested, table)
    for array, effect in (("players", "players"), ("emitters", "emitters"), ("events", "events")):
        if data.get(array) and effect not in effects:
            raise top.fail(array, f"needs the effect {effect!r} in effects; effects listed: {requested}")
    if weapons and "weapons" not in effects:
        raise top.fail("weapons", f"needs the effect 'weapons' in effects; effects listed: {requested}")
    if "bounce" in effects and "bounce" not in requested and not sb.bounce_enabled:
        # bounce is a Sandbox option, set before any plugin effect is known: it comes
        # from the listed effects alone, so an effect that needs it makes the scene list it
        needing = [e for e in requested if "bounce" in resolve_effects([e], table)]
        raise top.fail("effects", f"{needing} need the effect 'bounce': list 'bounce' in effects")
    if ("bounce" in effects) != sb.bounce_enabled:  # an option of the Sandbox, as load_scene builds it
        raise top.fail("effects", f"{'lists' if 'bounce' in effects else 'lacks'} the effect 'bounce' but the "
                                  f"sandbox was made with bounce={sb.bounce_enabled}; build scenes with load_scene")

    added: set[str] = set()
    set_up: list[Any] = []
    for effect in effects:  # setups and components first, then the systems in effect order
        entry = table[effect]
        if entry.setup is not None and entry.setup not in set_up:
            set_up.append(entry.setup)
            entry.setup(sb)
        for kind in entry.components:
            kind, access = kind if isinstance(kind, tuple) else (kind, None)
            sb.register_component(kind, access=access)
    for effect in effects:
        for fn in table[effect].systems:
            if spec_of(fn).name not in added:
                added.add(spec_of(fn).name)
                sb.add_system(fn)
    for weapon in weapons:
        kinds = sb.resource("weapon_kinds") if sb.has_resource("weapon_kinds") else {}
        if weapon in kinds:
            continue
        plugin = _weapon_plugins().get(weapon) or _installed_plugin(weapon)
        if plugin is not None:
            sb.use(plugin)
        kinds = sb.resource("weapon_kinds") if sb.has_resource("weapon_kinds") else {}
        if weapon not in kinds:
            raise top.fail("weapons", f"unknown {weapon!r}; valid choices: "
                                      f"{sorted(set(_weapon_plugins()) | set(kinds))} (or a weapon a plugin registers; "
                                      f"{PLUGIN_HELP})")
    if weapons:
        # The scene's list is the arsenal, in its order: weapons its plugins registered
        # beside those are left out of the players it spawns.
        kinds = sb.resource("weapon_kinds")
        listed = {weapon: kinds[weapon] for weapon in weapons}
        kinds.clear()
        kinds.update(listed)
    for material in material_names:
        if material in sb.materials:
            continue
        plugin = _material_plugins().get(material) or _installed_plugin(material)
        if plugin is not None:
            sb.use(plugin)
        if material not in sb.materials:
            raise top.fail("materials", f"unknown {material!r}; valid choices: "
                                        f"{sorted(set(_material_plugins()) | {m.name for m in sb.materials})} "
                                        f"(or a material a plugin registers; {PLUGIN_HELP})")
    sb.add_resource("scene", {"name": path.stem, "path": origin, "text": text, "effects": tuple(effects)},
                    saved=False, hashed=False)


def bundled_plugins(config: dict[str, Any]) -> list[Any]:
    """The file plugins a scene's ``plugins`` list names, imported from where the scene
    says (the folder of the ``origin`` a save records): what loading a save or a replay
    of the scene needs, as loading the scene itself would (``engine.io.persist`` asks for
    them only when a saved plugin name is otherwise unknown).  Module paths are not
    imported for a save: those must be installed or passed, as for any save."""
    text, origin = config.get("text"), config.get("origin")
    if not isinstance(text, str) or not isinstance(origin, str) or origin.startswith("<"):
        return []
    path = Path(origin)
    listed = _Reader(path, _parse(text, path), "").get("plugins", list, [])
    return [import_plugin(entry, path.parent, f"{path} (the scene this save was made from): plugins")
            for entry in listed if isinstance(entry, str) and _is_file_entry(entry)]


def _is_file_entry(entry: str) -> bool:
    """``./x.py``, ``../x/``, ``/abs/x.py``, ``x.py``: a file or package folder, not a module path."""
    return entry.endswith((".py", "/")) or entry.startswith(("./", "../", "/"))


#: A scene schedules exactly the core systems its effects name: no implied physics.
scene_plugin.replaces_physics = True  # type: ignore[attr-defined]
#: Saves and replays of a scene find its file plugins where the scene says.
scene_plugin.bundled_plugins = bundled_plugins  # type: ignore[attr-defined]


def _installed_plugin(name: str) -> Any:
    """A plugin an installed distribution declares under ``name`` (None if none)."""
    from pixel_terrain.engine.ecs import plugins as registry
    if name not in registry.installed() and name not in registry.clashes():
        return None
    return registry.resolve(name)


def _load_terrain(sb: "Sandbox", path: Path, table: dict[str, Any], width: int, height: int) -> None:
    from pixel_terrain.engine.world.terrain import Terrain
    from pixel_terrain.engine.world.worldgen import WorldParams, generate_world

    reader = _Reader(path, table, "[terrain] ")
    source = reader.get("source", str, "procedural", choices=("procedural", "png", "empty"))
    if source == "empty":
        reader.check_unknown()
        return
    if source == "procedural":
        params = {}
        for f in fields(WorldParams):
            kind = int if f.type in ("int", int) else float
            value = reader.get(f.name, kind)
            if value is not None:
                params[f.name] = value
        world_seed = reader.get("seed", int, sb.seed, low=0)
        reader.check_unknown()
        try:
            world_params = WorldParams(**params)
        except ValueError as error:
            raise SceneError(f"{path}: [terrain] {error}") from None
        try:
            grid = generate_world(width, height, seed=world_seed, params=world_params)
        except ValueError as error:
            raise SceneError(f"{path}: [terrain] {error}") from None
        sb.load_terrain(Terrain.from_material_grid(grid, sb.materials))
        return
    image = reader.get("path", str)
    if image is None:
        raise reader.fail("path", "source = 'png' needs path = 'FILE.png' (relative to the scene file)")
    mask = reader.get("mask", str)
    air = reader.get("air_colour", list)
    material = reader.get("material", str, "dirt")
    reader.check_unknown()
    try:
        material_id = sb.materials.resolve(material, "material")
    except ValueError as error:
        raise reader.fail("material", str(error)) from None
    if material_id == 0:  # the image's solid pixels are matter created
        raise reader.fail("material", "must be a solid material (the image's solid pixels), got 'air'")
    base = path.parent
    try:
        terrain = Terrain.from_png(base / image, sb.materials, mask=None if mask is None else base / mask,
                                   material=material, air_colour=air)
    except (ValueError, OSError) as error:
        raise SceneError(f"{path}: [terrain] {error}") from None
    if (terrain.width, terrain.height) != (width, height):
        raise reader.fail("path", f"image is {terrain.width}x{terrain.height} but [world] says "
                                  f"{width}x{height}; they must match")
    sb.load_terrain(terrain)


def _place_entities(sb: "Sandbox", path: Path, data: dict[str, Any], effects: list[str]) -> None:
    for i, rect in enumerate(data.get("rects", [])):
        r = _Reader(path, rect, f"[[rects]] #{i + 1} ")
        x = r.get("x", int, 0, low=-(1 << 40), high=1 << 40)
        y = r.get("y", int, 0, low=-(1 << 40), high=1 << 40)
        w, h = r.get("w", int, 1, low=1), r.get("h", int, 1, low=1)
        material = r.get("material", str, "dirt")
        r.check_unknown()
        try:
            sb.materials.resolve(material, "material")
        except ValueError as error:
            raise r.fail("material", str(error)) from None
        sb.paint_rect(x, y, w, h, material)
    if "players" in effects:
        from pixel_terrain.systems.game import spawn_player
        for i, player in enumerate(data.get("players", [])):
            r = _Reader(path, player, f"[[players]] #{i + 1} ")
            x = r.get("x", float, sb.terrain.width / 4, low=0, high=sb.terrain.width - 1)
            y = r.get("y", float, 8.0, low=-sb.terrain.height, high=sb.terrain.height - 1)
            r.check_unknown()
            spawn_player(sb, x, y)
    if "emitters" in effects:
        from pixel_terrain.systems.emitters import Emitter
        for i, emitter in enumerate(data.get("emitters", [])):
            r = _Reader(path, emitter, f"[[emitters]] #{i + 1} ")
            values = dict(
                x=r.get("x", float, 0.0, low=0, high=sb.terrain.width - 1),
                y=r.get("y", float, 0.0, low=0, high=sb.terrain.height - 1),
                width=r.get("width", float, 1.0, low=0, high=sb.terrain.width),
                height=r.get("height", float, 1.0, low=0, high=sb.terrain.height),
                rate=r.get("rate", float, 1000.0, low=0, high=1e7),
                vx=r.get("vx", float, 0.0, low=-1e6, high=1e6), vy=r.get("vy", float, 0.0, low=-1e6, high=1e6),
                spread=r.get("spread", float, 0.0, low=0, high=1e6),
                material=r.get("material", str, "sand"))
            r.check_unknown()
            try:
                material_id = sb.materials.resolve(values["material"], "material")
            except ValueError as error:
                raise r.fail("material", str(error)) from None
            if material_id == 0:
                raise r.fail("material", "must be a solid material (an emitter creates matter), got 'air'")
            with sb.world():
                import esper
                esper.create_entity(Emitter(**values))
    if "events" in effects:
        from pixel_terrain.systems.emitters import ScriptedExplosion
        for i, event in enumerate(data.get("events", [])):
            r = _Reader(path, event, f"[[events]] #{i + 1} ")
            values = dict(at=r.get("at", float, 0.0, low=0, high=1e6),
                          x=r.get("x", float, 0.0, low=-1e9, high=1e9),
                          y=r.get("y", float, 0.0, low=-1e9, high=1e9),
                          radius=r.get("radius", float, 40.0, low=0, high=1e6),
                          debris_speed=r.get("debris_speed", float, 800.0, low=0, high=1e6))
            r.check_unknown()
            with sb.world():
                import esper
                esper.create_entity(ScriptedExplosion(**values))


