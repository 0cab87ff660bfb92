"""Save files: everything that decides a Sandbox's future, in one versioned file.

Format (version 2): a zip archive written by ``numpy.savez_compressed`` (no pickles):
``header`` is UTF-8 JSON -- format name, version, constructor options, the plugins by
*registry name* with their configuration (a scene plugin's configuration is the scene
file's whole text, so loading never reads a file that may have changed), materials,
ledger, clock, random-generator state, every saved resource (encoded by its codec),
and every esper entity with its saved components -- and the other members are the
terrain arrays (material, colour, per-cell overrides) and the moving pixels' columns.
Nothing here knows any plugin's state: resources and components are iterated.

Writing is atomic: the file is written next to its destination and renamed over it,
so a crash mid-save leaves the old file intact.

Loading trusts nothing in the file.  Plugins are looked up by name in the registry
(``engine.ecs.plugins``: the caller's plugins and installed entry points); a name found
nowhere -- ``"sys:exit"`` say -- is a :class:`SaveError` and nothing is imported or
called for it.  The one exception: a known plugin may *bundle* others
(``bundled_plugins(config)``: the scene plugin imports the file plugins its scene lists,
from where the scene says), asked only when a saved name is otherwise unknown.  The
header's ``provenance`` records which distribution and version provided each plugin;
a plugin that now comes from another is a :class:`SaveError` naming both (a save
without it, written before it was recorded, is accepted).  After decoding, everything
is checked like fresh input -- sizes,
dtypes, material ids, finite columns, positive integer masses, no moving pixel inside
escaped, the ledger's balance, the clock, the random state, every resource
(its codec validates), every entity's components (registered kinds only) -- and any
failure, including any decoder's own exception, is a :class:`SaveError` (a
``ValueError``) naming what; the half-built sandbox is closed, never returned.

Entity ids are kept exactly, through esper's public API only: the loader creates
entities in id order (and placeholders for the gaps, deleted at once).  Components
registered with ``saved=False`` (controllers) are not saved: reattach one after loading.
"""

from __future__ import annotations

import dataclasses
import io
import json
import zipfile
import os
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any
from collections.abc import Mapping, Sequence

import esper
import numpy as np

from pixel_terrain.engine.ecs import plugins as registry
from pixel_terrain.engine.ecs.queries import check_entity_ref, is_entity_field
from pixel_terrain.engine.io.files import atomic_write
from pixel_terrain.engine.kernels.paths import loadable_kernels
from pixel_terrain.engine.kernels.settle import DEFAULT_SETTLE_RATE
from pixel_terrain.engine.limits import MAX_ENTITY_ID, MAX_WORLD_SIDE, finite, integer
from pixel_terrain.engine.ecs.resources import plain_data

if TYPE_CHECKING:
    from pixel_terrain.engine.sandbox import Sandbox

FORMAT = "pixel-terrain-save"
VERSION = 2
_PIXEL_DTYPES = {"x": "float64", "y": "float64", "prev_x": "float64", "prev_y": "float64", "vx": "float64",
                 "vy": "float64", "material": "uint8", "colour": "uint32", "mass": "int64"}
_OPTIONS = ("width", "height", "seed", "gravity", "dt", "destruction_resolution", "normal_radius", "kernels",
            "max_steps_per_advance", "debris", "crater", "integrator", "settle", "settle_rate", "normal_window",
            "traversal", "bounce", "contact")
#: Saves written before exact gravity, settling, the round normal window, the
#: corner-safe walk and hardness craters lack those options; they ran with the seed's
#: rules, so they continue with them.
_SEED_RULES = {"crater": "chance", "integrator": "euler", "settle": False, "normal_window": "square",
               "traversal": "bresenham", "settle_rate": DEFAULT_SETTLE_RATE, "contact": "cell"}
MAX_PIXEL_SPEED = 1e7  # px/s: far above any speed the facade accepts (sprays reach 3e6)


class SaveError(ValueError):
    """A file that is not a loadable save; nothing was loaded."""


# ------------------------------------------------------------------ save
def save(sb: "Sandbox", path: str | os.PathLike[str]) -> None:
    """Write ``sb`` to ``path`` atomically (see the module docstring)."""
    if sb.closed:
        raise RuntimeError("this sandbox is closed")
    plugins = []
    for name, config in sb.plugin_configs:
        if "<" in name:
            raise SaveError(f"plugin {name!r} cannot be saved: a save names plugins by registry name, and a "
                            f"local function or lambda has none; use a module-level function or a module")
        plugins.append([name, config])
    resources = {}
    for res in sb.resource_entries():
        if res.saved:
            try:
                resources[res.name] = res.encoded()
            except ValueError as error:
                raise SaveError(f"cannot save: {error}") from None
    try:
        entities = sb.entity_records(strict=True)
        parse_entities(sb, json.loads(json.dumps(entities)))  # what the load will check, on what it will read
    except ValueError as error:
        raise SaveError(f"cannot save: {error}") from None
    header = {
        "format": FORMAT, "version": VERSION,
        "options": {"width": sb.terrain.width, "height": sb.terrain.height, "seed": sb.seed,
                    "gravity": sb.gravity, "dt": sb.clock.dt, "destruction_resolution": sb.destruction_resolution,
                    "normal_radius": sb.normal_radius, "kernels": sb.kernels.name,
                    "max_steps_per_advance": sb.clock.max_steps, "debris": sb.debris, "crater": sb.crater,
                    "traversal": sb.traversal, "integrator": sb.integrator,
                    "settle": sb.settle_enabled, "settle_rate": sb.settle_rate, "normal_window": sb.normal_window,
                    "bounce": sb.bounce_enabled, "contact": sb.contact},
        "plugins": plugins,
        # which distribution and version provided each plugin (None: the caller's own)
        "provenance": {name: list(found) if found else None for name, found in sb.plugin_provenance.items()},
        "materials": [dataclasses.asdict(m) for m in sb.materials],
        "ledger": [sb.ledger.created, sb.ledger.destroyed, sb.ledger.escaped],
        "clock": {"steps": sb.clock.steps, "leftover": sb.clock.leftover,
                  "dropped_seconds": sb.clock.dropped_seconds},
        "rng": sb.rng.bit_generator.state,
        "resources": resources,
        "entities": entities,
        "terrain_source": sb.terrain.source,
    }
    arrays: dict[str, np.ndarray] = {
        "header": np.frombuffer(json.dumps(header).encode("utf-8"), dtype=np.uint8),
        # (height, width): a save whose width and height were swapped is caught by its shape
        "terrain_material": sb.terrain.material.reshape(sb.terrain.shape),
        "terrain_colour": sb.terrain.colour.reshape(sb.terrain.shape),
        "terrain_loose": sb.terrain.loose.reshape(sb.terrain.shape),
        "terrain_settle_dirty": sb.terrain.settle_dirty.ids().astype(np.int64),
    }
    for name, override in sb.terrain.property_overrides().items():
        arrays["override_" + name] = override
    for name, column in sb.pixels.snapshot().items():
        arrays["pixels_" + name] = column
    buffer = io.BytesIO()
    # numpy's stub would match the **arrays mapping against its allow_pickle: bool keyword.
    np.savez_compressed(buffer, **arrays)  # type: ignore[arg-type]
    atomic_write(path, buffer.getvalue())


# ------------------------------------------------------------------ read
def _read(path: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    try:
        data = path.read_bytes()
    except OSError as error:
        raise SaveError(f"{path}: cannot be read: {error}") from None
    return read_bytes(data, str(path))


def read_bytes(data: bytes, where: str) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Decode a save's bytes into (header, arrays); every decoder failure is a SaveError."""
    if not data:
        raise SaveError(f"{where}: empty file, not a save")
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as members:
            names = members.namelist()
            if len(set(names)) != len(names):
                raise SaveError(f"{where}: a member name appears twice (a corrupt save)")
            bad = members.testzip()  # every member read in full: its CRC is checked
            if bad is not None:
                raise SaveError(f"{where}: member {bad!r} is corrupt (its CRC does not match)")
        # a warning while decoding (a forged npy header naming a deprecated dtype) is corruption too
        with warnings.catch_warnings(), np.load(io.BytesIO(data), allow_pickle=False) as archive:
            warnings.simplefilter("error")
            arrays = {name: archive[name] for name in archive.files}
        for name, array in arrays.items():
            # numpy returns a member without the npy magic as its raw bytes
            if not isinstance(array, np.ndarray):
                raise SaveError(f"{where}: member {name!r} is not a numpy array (a corrupt save)")
    except SaveError:
        raise
    except Exception as error:  # zipfile, zlib, numpy's header parser, MemoryError: all mean "corrupt"
        raise SaveError(f"{where}: not a save file (or truncated): {type(error).__name__}: {error}") from None
    if "header" not in arrays or arrays["header"].dtype != np.uint8 or arrays["header"].ndim != 1:
        raise SaveError(f"{where}: not a save file (no header)")
    try:
        # NaN and infinities parse (a material's stickiness may be infinite); the checks
        # after decoding name any field where they are not allowed
        header = json.loads(arrays.pop("header").tobytes().decode("utf-8"))
    except Exception as error:
        raise SaveError(f"{where}: corrupt header: {type(error).__name__}: {error}") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise SaveError(f"{where}: not a {FORMAT} file")
    if header.get("version") != VERSION:
        raise SaveError(f"{where}: save format version {header.get('version')!r} is not supported "
                        f"(this build reads version {VERSION})")
    return header, arrays


def _expect(condition: bool, message: str) -> None:
    if not condition:
        raise ValueError(message)


def _check_arrays(header: dict[str, Any], arrays: dict[str, np.ndarray]) -> int:
    options = header.get("options")
    # Older saves lack some of the later rules' options (each defaults to the seed's).
    if not (isinstance(options, dict)
            and set(_OPTIONS) - set(_SEED_RULES) - {"bounce"} <= set(options) <= set(_OPTIONS)):
        raise ValueError(f"options must hold exactly {list(_OPTIONS)}")
    for name, value in _SEED_RULES.items():
        options.setdefault(name, value)
    if "bounce" not in options:  # older saves kept it beside the options, as "bounce_enabled"
        if "bounce_enabled" not in header:
            raise ValueError("options.bounce (or an older save's bounce_enabled) is missing")
        options["bounce"] = header["bounce_enabled"]
    if not isinstance(options["bounce"], bool):
        raise ValueError(f"options.bounce must be true or false, got {options['bounce']!r}")
    width = integer("options.width", options["width"], 1, MAX_WORLD_SIDE)
    height = integer("options.height", options["height"], 1, MAX_WORLD_SIDE)
    size = width * height
    for name, dtype in (("terrain_material", "uint8"), ("terrain_colour", "uint32")):
        array = arrays.get(name)
        _expect(array is not None and array.dtype == dtype and array.shape == (height, width),
                f"{name} missing or not {dtype}[height {height}, width {width}]"
                f"{'' if array is None else f', got shape {array.shape}'}")
    counts = set()
    for name, dtype in _PIXEL_DTYPES.items():
        array = arrays.get("pixels_" + name)
        if not (array is not None and array.dtype == dtype and array.ndim == 1):
            raise ValueError(f"pixels_{name} missing or not a {dtype} column")
        counts.add(len(array))
    _expect(len(counts) == 1, "pixel columns differ in length")
    loose = arrays.get("terrain_loose")
    _expect(loose is None or (loose.dtype == np.uint8 and loose.shape == (height, width)),
            f"terrain_loose must be uint8[height {height}, width {width}]")
    expected = {"terrain_material", "terrain_colour", "terrain_loose", "terrain_settle_dirty",
                *("pixels_" + n for n in _PIXEL_DTYPES),
                *("override_cell_" + n for n in ("stickiness", "bounciness", "strength"))}
    for name in arrays:
        _expect(name in expected, f"unknown member {name!r}")
        if name.startswith("override_"):
            _expect(arrays[name].dtype == np.float32 or arrays[name].dtype == np.float64,
                    f"{name} must be a float column")
            _expect(arrays[name].shape == (size,), f"{name} has the wrong size")
    return counts.pop()


# ------------------------------------------------------------------ load
def load(path: str | os.PathLike[str], sandbox_class: type["Sandbox"],
         plugins: Sequence[object] | Mapping[str, object] = ()) -> "Sandbox":
    """Build the Sandbox saved at ``path``; continues exactly as the saved one would."""
    path = Path(path)
    header, arrays = _read(path)
    return load_decoded(header, arrays, sandbox_class, plugins, str(path))


def load_decoded(header: dict[str, Any], arrays: dict[str, np.ndarray], sandbox_class: type["Sandbox"],
                 plugins: Sequence[object] | Mapping[str, object], where: str) -> "Sandbox":
    """A sandbox from a decoded save (see :func:`read_bytes`); ``SaveError`` for anything wrong."""
    try:
        _check_arrays(header, arrays)
        options = dict(header["options"])
        if "kernels" in options:
            options["kernels"] = loadable_kernels(options["kernels"])
        listed = header.get("plugins")
        if not isinstance(listed, list):
            raise ValueError("plugins must be a list of [name, config]")
        for item in listed:
            _expect(isinstance(item, list) and len(item) == 2 and isinstance(item[0], str)
                    and isinstance(item[1], dict), f"plugins: bad entry {item!r}")
        plugins = _with_bundled(listed, plugins, where)
        chosen = [(registry.resolve(name, plugins), config, name) for name, config in listed]
        _check_provenance(header.get("provenance"), chosen)
    except SaveError:
        raise
    except (registry.UnknownPlugin, _ProvenanceMismatch) as error:
        raise SaveError(f"{where}: {error}") from None
    except (ValueError, TypeError, KeyError) as error:
        raise SaveError(f"{where}: corrupt save: {error}") from None
    width, height = options.pop("width"), options.pop("height")
    try:
        sb = sandbox_class(width, height, plugins=[], **options)
    except Exception as error:  # bad options
        raise SaveError(f"{where}: corrupt save: options: {type(error).__name__}: {error}") from None
    try:
        for plugin, config, name in chosen:
            sb.use(plugin, name=name, **config)
        _restore(sb, header, arrays)
    except Exception as error:
        sb.close()
        raise SaveError(f"{where}: corrupt save: {type(error).__name__}: {error}") from None
    return sb


def _with_bundled(listed: list[list[Any]], plugins: Sequence[object] | Mapping[str, object],
                  where: str) -> Sequence[object] | Mapping[str, object]:
    """``plugins`` and, if a saved name is otherwise unknown, the plugins that the known
    ones bundle: a known plugin with ``bundled_plugins(config)`` (the scene plugin: the
    files its scene lists, imported from where the scene says) offers them."""
    def known(name: str) -> object | None:
        try:
            return registry.resolve(name, plugins)
        except registry.UnknownPlugin:
            return None

    found = [(known(name), config) for name, config in listed]
    if all(plugin is not None for plugin, _ in found):
        return plugins
    extra: list[object] = []
    for plugin, config in found:
        offer = getattr(plugin, "bundled_plugins", None)
        if callable(offer):
            try:
                extra.extend(offer(config))
            except ValueError as error:
                raise SaveError(f"{where}: the plugins its scene names do not load: {error}") from None
    if not extra:
        return plugins
    if isinstance(plugins, Mapping):
        return {**{registry.identity(p): p for p in extra}, **plugins}
    return [*plugins, *extra]


class _ProvenanceMismatch(ValueError):
    pass


def _describe(found: Any) -> str:
    return f"{found[0]} {found[1]}" if found else "no installed distribution (a caller's own plugin)"


def _check_provenance(saved: Any, chosen: list[tuple[object, dict[str, Any], str]]) -> None:
    """Each plugin must come from the distribution and version the save names; a save
    without provenance (written before it was recorded) or a plugin it lacks is accepted."""
    if saved is None:
        return
    _expect(isinstance(saved, dict), "provenance must be a table of plugin name -> [distribution, version]")
    for plugin, _config, name in chosen:
        if name not in saved:
            continue
        then = saved[name]
        _expect(then is None or (isinstance(then, list) and len(then) == 2 and all(isinstance(v, str) for v in then)),
                f"provenance: bad entry for {name!r}: {then!r}")
        now = registry.provenance(name, plugin)
        if (list(now) if now else None) != then:
            raise _ProvenanceMismatch(
                f"plugin {name!r} was saved with {_describe(then)} but {_describe(now)} provides it now; "
                f"install {_describe(then)} to load this save")


def _restore(sb: "Sandbox", header: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
    from pixel_terrain.engine.world.materials import AIR, Material
    from pixel_terrain.engine.physics import escaped

    # materials: the plugins rebuilt the table; the save may add rows, never contradict one
    rows = header["materials"]
    _expect(isinstance(rows, list), "materials must be a list")
    saved_rows = []
    # A save from before structural support (rows without "bearing") takes, for each row
    # the plugins registered too, that row's bearing and repose (the two numbers the rule
    # added or changed: rock's rubble became gravel): it loads, and saves anew, with
    # today's materials and continues under today's rules.
    before_support = any(isinstance(row, dict) and "bearing" not in row for row in rows)
    registered: dict[tuple[object, object], Material] = {(m.id, m.name): m for m in sb.materials}
    for row in rows:
        _expect(isinstance(row, dict), "materials: rows must be objects")
        row = dict(row)
        row["palette"] = tuple(row.get("palette", ()))
        known = registered.get((row.get("id"), row.get("name"))) if before_support else None
        if known is not None:
            row["bearing"], row["repose"] = known.bearing, known.repose
        saved_rows.append(Material(**row))
    for material in saved_rows:
        sb.materials.register(material)
    _expect(len(sb.materials) == len(saved_rows), "materials: the plugins register materials the save lacks")

    terrain = sb.terrain
    material_ids = arrays["terrain_material"]
    unknown = set(np.unique(material_ids).tolist()) - set(sb.materials.ids().tolist())
    _expect(not unknown, f"terrain holds unknown material ids {sorted(unknown)}")
    terrain.load_arrays(material_ids, arrays["terrain_colour"])
    source = header.get("terrain_source", terrain.source)
    _expect(isinstance(source, str), "terrain_source must be a string")
    terrain.source = source
    if "terrain_loose" in arrays:  # saves from before settling have no loose cells
        terrain.set_loose(arrays["terrain_loose"].reshape(-1))
    chunks = arrays.get("terrain_settle_dirty", np.zeros(0, dtype=np.int64))
    _expect(chunks.dtype == np.int64 and chunks.ndim == 1 and not ((chunks < 0) | (
        chunks >= terrain.chunks_wide * terrain.chunks_high)).any(),
        "terrain_settle_dirty must hold settle chunk ids")
    if terrain.track_settle:
        terrain.settle_dirty.update(chunks.tolist())
    terrain.clear_property_overrides()
    overrides = {name: arrays.get("override_cell_" + name) for name in ("stickiness", "bounciness", "strength")}
    if any(v is not None for v in overrides.values()):
        terrain.set_property_overrides(**overrides)  # validates the values
        for name, values in overrides.items():
            if values is not None:  # keep the saved arrays exactly (an all-NaN one too)
                setattr(terrain, "cell_" + name, values.copy())

    columns = {name: arrays["pixels_" + name] for name in _PIXEL_DTYPES}
    for name in ("x", "y", "prev_x", "prev_y", "vx", "vy"):
        bad = np.flatnonzero(~np.isfinite(columns[name]))
        _expect(not len(bad), f"pixels_{name} holds non-finite values (row {bad[0] if len(bad) else -1})")
    for name in ("vx", "vy"):
        _expect(not (np.abs(columns[name]) > MAX_PIXEL_SPEED).any(), f"pixels_{name} holds speeds over "
                f"{MAX_PIXEL_SPEED:g} px/s")
    _expect(not (columns["mass"] < 1).any(), "pixels_mass must be positive integers")
    pixel_materials = set(np.unique(columns["material"]).tolist())
    solid_ids = set(sb.materials.ids()[1:].tolist())
    _expect(AIR not in pixel_materials and pixel_materials <= set(sb.materials.ids().tolist()),
            f"pixels_material holds unknown or air ids {sorted(pixel_materials - solid_ids)}")
    x, y = columns["x"], columns["y"]
    _expect(not np.any(escaped(sb, x, y)), "a moving pixel is outside the world (escaped)")
    # (a moving pixel may be inside solid: one waiting for a way out, see engine.kernels.deposit)
    pixels = sb.pixels
    pixels.clear()
    pixels.add(columns["x"], columns["y"], columns["vx"], columns["vy"], columns["material"],
               columns["colour"], columns["mass"])
    pixels.column("prev_x")[:] = columns["prev_x"]
    pixels.column("prev_y")[:] = columns["prev_y"]

    ledger = header["ledger"]
    _expect(isinstance(ledger, list) and len(ledger) == 3, "ledger must be [created, destroyed, escaped]")
    created, destroyed, gone = (integer(f"ledger[{i}]", v, 0) for i, v in enumerate(ledger))
    static, dynamic = terrain.solid_count(), pixels.total_mass()
    _expect(static + dynamic == created - destroyed - gone,
            f"ledger does not balance: static {static} + dynamic {dynamic} != created {created} - destroyed "
            f"{destroyed} - escaped {gone}")
    sb.ledger.created, sb.ledger.destroyed, sb.ledger.escaped = created, destroyed, gone

    clock = header["clock"]
    _expect(isinstance(clock, dict), "clock must be an object")
    steps = integer("clock.steps", clock["steps"], 0)
    leftover = finite("clock.leftover", clock["leftover"])
    _expect(0.0 <= leftover < sb.clock.dt, f"clock.leftover must be in 0..dt ({sb.clock.dt}), got {leftover!r}")
    dropped = finite("clock.dropped_seconds", clock["dropped_seconds"])
    _expect(dropped >= 0, f"clock.dropped_seconds must be >= 0, got {dropped!r}")
    sb.clock.steps, sb.clock.leftover, sb.clock.dropped_seconds = steps, leftover, dropped

    state = header["rng"]
    _expect(isinstance(state, dict) and state.get("bit_generator") == "PCG64", "rng must be a PCG64 state")
    sb.rng.bit_generator.state = state

    saved = header["resources"]
    _expect(isinstance(saved, dict), "resources must be an object")
    wanted = {res.name: res for res in sb.resource_entries() if res.saved}
    _expect(set(saved) == set(wanted), f"resources: the save holds {sorted(saved)}, the plugins register "
            f"{sorted(wanted)}")
    for name, res in wanted.items():
        try:
            res.value = res.codec.decode(saved[name])
        except (ValueError, TypeError, KeyError) as error:
            raise ValueError(f"resource {name!r}: {error}") from None

    _restore_entities(sb, header["entities"])


def _restore_entities(sb: "Sandbox", records: Any) -> None:
    built, highest = parse_entities(sb, records)
    _build_entities(sb, built, highest)


def parse_entities(sb: "Sandbox", records: Any) -> tuple[list[tuple[int, list[Any]]], int]:
    """Check saved entity records and make their components (each validates itself);
    ``ValueError`` naming what is wrong.  Saving runs the same checks on what it writes,
    so nothing a save writes can fail to load."""
    _expect(isinstance(records, list), "entities must be a list")
    built: list[tuple[int, list[Any]]] = []
    last = 0
    highest = 0
    for record in records:
        _expect(isinstance(record, list) and len(record) == 2 and isinstance(record[1], list),
                "entities: each is [id, components]")
        entity = integer("entity id (ids increase)", record[0], last + 1, MAX_ENTITY_ID)
        last = entity
        highest = max(highest, entity)
        components = []
        kinds_seen = set()
        for item in record[1]:
            _expect(isinstance(item, list) and len(item) == 2 and isinstance(item[0], str)
                    and isinstance(item[1], dict), f"entity {entity}: each component is [kind, fields]")
            kind_name, fields = item
            kind = sb.components.get(kind_name)
            if not (kind is not None and dataclasses.is_dataclass(kind)):
                raise ValueError(f"entity {entity}: component kind {kind_name!r} is not registered by the save's "
                                 "plugins")
            _expect(kind_name not in kinds_seen, f"entity {entity}: component {kind_name} twice")
            kinds_seen.add(kind_name)
            declared = {f.name: f for f in dataclasses.fields(kind)}
            # A save from before a component gained a field (with a default) loads with
            # that default; a field the component does not have, or lacks no default for, is refused.
            optional = {name for name, f in declared.items()
                        if f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING}
            _expect(set(fields) <= set(declared) and set(declared) - set(fields) <= optional,
                    f"entity {entity}: {kind_name} fields {sorted(fields)} are not {sorted(declared)}")
            values = {}
            for name, value in fields.items():
                value = plain_data(value, f"entity {entity} {kind_name}.{name}")
                if is_entity_field(declared[name]):
                    refs = value if isinstance(value, list) else [value]
                    for ref in refs:
                        highest = max(highest, check_entity_ref(f"entity {entity} {kind_name}.{name}", ref,
                                                                MAX_ENTITY_ID))
                if isinstance(value, list) and str(declared[name].type).startswith(("tuple", "Tuple")):
                    value = tuple(value)
                values[name] = value
            try:
                components.append(kind(**values))
            except (TypeError, ValueError) as error:
                raise ValueError(f"entity {entity}: {kind_name}: {error}") from None
        built.append((entity, components))
    return built, highest


def _build_entities(sb: "Sandbox", built: list[tuple[int, list[Any]]], highest: int) -> None:
    with sb.world():
        esper.clear_database()
        alive = {entity for entity, _ in built}
        # Recreate every id up to the highest one named (placeholders for the gaps, so a
        # dead entity an id field still names is never reborn), through the public API.
        for expected in range(1, highest + 1):
            created = esper.create_entity()
            _expect(created == expected, "entity ids could not be recreated")
            if created not in alive:
                esper.delete_entity(created, immediate=True)
        for entity, components in built:
            for component in components:
                esper.add_component(entity, component)
