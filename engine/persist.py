"""Save files: everything that decides a Sandbox's future, in one versioned file.

Format (version 1): a zip archive written by ``numpy.savez_compressed`` (no pickles):
``header`` is UTF-8 JSON -- format name, version, constructor options, the plugins by
importable name (or the scene file), ledger, clock, random-generator state, explosion
queue, materials, the esper entities with their dataclass components -- and the other
members are the terrain arrays (material, colour, per-cell overrides) and the moving
pixels' columns.

Writing is atomic: the file is written next to its destination and renamed over it,
so a crash mid-save leaves the old file intact.  Loading checks everything before it
builds anything; a truncated, empty or foreign file, or one from an unknown version,
raises :class:`SaveError` (a ``ValueError``).

Controllers (:class:`components.Controlled`) are not saved: they are where intents come
from (a keyboard, a script), not state; reattach one after loading.
"""

from __future__ import annotations

import dataclasses
import importlib
import io
import itertools
import json
import os
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import esper
import numpy as np

from pixel_terrain.engine.files import atomic_write

if TYPE_CHECKING:
    from pixel_terrain.engine.sandbox import Sandbox

FORMAT = "pixel-terrain-save"
VERSION = 1
_PIXEL_DTYPES = {"x": "float64", "y": "float64", "prev_x": "float64", "prev_y": "float64", "vx": "float64",
                 "vy": "float64", "material": "uint8", "colour": "uint32", "mass": "int64"}


class SaveError(ValueError):
    """A file that is not a loadable save; nothing was loaded."""


def _qualified(obj: object) -> str:
    module = getattr(obj, "__module__", None)
    name = getattr(obj, "__qualname__", None) or getattr(obj, "__name__", None)
    if not module or not name or "<" in name:
        raise SaveError(f"plugin {obj!r} cannot be saved: only module-level functions and modules "
                        f"can be imported again on load")
    return f"{module}:{name}"


def _import(qualified: str) -> Any:
    """The object named ``module:qualname``."""
    module_name, _, name = qualified.partition(":")
    try:
        obj: Any = importlib.import_module(module_name)
        for part in filter(None, name.split(".")):
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as error:
        raise SaveError(f"save names {qualified!r}, which cannot be imported: {error}") from None
    return obj


def _revive(kind: type, fields: dict[str, Any]) -> Any:
    """A dataclass from its saved fields; JSON turned tuples into lists, so turn them back."""
    tuples = {f.name for f in dataclasses.fields(kind) if str(f.type).startswith(("tuple", "Tuple"))}
    return kind(**{k: tuple(v) if k in tuples and isinstance(v, list) else v for k, v in fields.items()})


def _plugin_name(plugin: object) -> str:
    if isinstance(plugin, type(os)):  # a module with register()
        return f"{plugin.__name__}:"
    return _qualified(plugin)


def _load_plugin(name: str) -> object:
    return _import(name)  # "module:" names the module itself


def _component_record(component: object) -> dict[str, Any]:
    if not dataclasses.is_dataclass(component):
        raise SaveError(f"component {component!r} cannot be saved: components must be dataclasses")
    fields = {f.name: getattr(component, f.name) for f in dataclasses.fields(component)}
    return {"type": _qualified(type(component)), "fields": fields}


def _entities() -> tuple[list[dict[str, Any]], int]:
    from pixel_terrain.components import Controlled
    records = []
    for entity, components in sorted(esper._entities.items()):
        records.append({"entity": entity, "components": [
            _component_record(c) for kind, c in sorted(components.items(), key=lambda kv: kv[0].__name__)
            if kind is not Controlled]})
    # esper keeps its next entity id in an itertools.count; its repr is the only
    # non-consuming way to read it ("count(7)").
    next_id = int(repr(esper._entity_count)[len("count("):-1])
    return records, next_id


def save(sb: "Sandbox", path: str | os.PathLike[str]) -> None:
    """Write ``sb`` to ``path`` atomically (see the module docstring)."""
    if sb.closed:
        raise RuntimeError("this sandbox is closed")
    with sb.world():
        entities, next_id = _entities()
    header = {
        "format": FORMAT, "version": VERSION,
        "options": {"width": sb.terrain.width, "height": sb.terrain.height, "seed": sb.seed,
                    "gravity": sb.gravity, "dt": sb.clock.dt, "destruction_resolution": sb.destruction_resolution,
                    "normal_radius": sb.normal_radius, "kernels": sb.kernels,
                    "max_steps_per_advance": sb.clock.max_steps, "debris": sb.debris,
                    "traversal": sb.traversal, "integrator": sb.integrator,
                    "settle": sb.settle_enabled, "normal_window": sb.normal_window},
        "scene": getattr(sb, "scene_path", "") or "",
        "plugins": [] if getattr(sb, "scene_path", "") else [_plugin_name(p) for p in sb._applied],
        "materials": [dataclasses.asdict(m) for m in sb.materials],
        "ledger": [sb.ledger.created, sb.ledger.destroyed, sb.ledger.escaped],
        "clock": {"steps": sb.clock.steps, "leftover": sb.clock.leftover,
                  "dropped_seconds": sb.clock.dropped_seconds},
        "rng": sb.rng.bit_generator.state,
        "explosions": [list(e) for e in sb.explosions],
        "bounce_enabled": sb.bounce_enabled,
        "bullet_hits": [list(h) for h in getattr(sb, "bullet_hits", [])],
        "entities": entities, "next_entity": next_id,
        "terrain_source": sb.terrain.source,
    }
    arrays: dict[str, np.ndarray] = {
        "header": np.frombuffer(json.dumps(header).encode("utf-8"), dtype=np.uint8),
        "terrain_material": sb.terrain.material, "terrain_colour": sb.terrain.colour,
        "terrain_loose": sb.terrain.loose,
        "terrain_settle_dirty": np.array(sorted(sb.terrain.settle_dirty), dtype=np.int64),
    }
    for name, override in sb.terrain.property_overrides().items():
        arrays["override_" + name] = override
    for name, column in sb.pixels.snapshot().items():
        arrays["pixels_" + name] = column
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    atomic_write(path, buffer.getvalue())


def _read(path: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    try:
        data = path.read_bytes()
    except OSError as error:
        raise SaveError(f"{path}: cannot be read: {error}") from None
    if not data:
        raise SaveError(f"{path}: empty file, not a save")
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as archive:
            arrays = {name: archive[name] for name in archive.files}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError, KeyError) as error:
        raise SaveError(f"{path}: not a save file (or truncated): {error}") from None
    if "header" not in arrays or arrays["header"].dtype != np.uint8:
        raise SaveError(f"{path}: not a save file (no header)")
    try:
        header = json.loads(arrays.pop("header").tobytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise SaveError(f"{path}: corrupt header: {error}") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise SaveError(f"{path}: not a {FORMAT} file")
    if header.get("version") != VERSION:
        raise SaveError(f"{path}: save format version {header.get('version')!r} is not supported "
                        f"(this build reads version {VERSION})")
    return header, arrays


def _check_arrays(path: Path, header: dict[str, Any], arrays: dict[str, np.ndarray]) -> int:
    try:
        size = int(header["options"]["width"]) * int(header["options"]["height"])
    except (KeyError, TypeError, ValueError):
        raise SaveError(f"{path}: corrupt header: options") from None
    for name, dtype in (("terrain_material", "uint8"), ("terrain_colour", "uint32")):
        array = arrays.get(name)
        if array is None or array.dtype != dtype or array.shape != (size,):
            raise SaveError(f"{path}: {name} missing or not {dtype}[{size}]")
    counts = set()
    for name, dtype in _PIXEL_DTYPES.items():
        array = arrays.get("pixels_" + name)
        if array is None or array.dtype != dtype or array.ndim != 1:
            raise SaveError(f"{path}: pixels_{name} missing or not a {dtype} column")
        counts.add(len(array))
    if len(counts) != 1:
        raise SaveError(f"{path}: pixel columns differ in length")
    for name in arrays:
        if name.startswith("override_") and arrays[name].shape != (size,):
            raise SaveError(f"{path}: {name} has the wrong size")
    return counts.pop()


def load(path: str | os.PathLike[str]) -> "Sandbox":
    """Build the Sandbox saved at ``path``; continues exactly as the saved one would."""
    from pixel_terrain.engine.materials import Material, MaterialTable
    from pixel_terrain.engine.sandbox import Sandbox

    path = Path(path)
    header, arrays = _read(path)
    _check_arrays(path, header, arrays)
    try:
        materials = MaterialTable(_revive(Material, row) for row in header["materials"])
        plugins = [_load_plugin(name) for name in header["plugins"]]
        entities = [(record["entity"], [(_import(c["type"]), c["fields"]) for c in record["components"]])
                    for record in header["entities"]]
    except (KeyError, TypeError) as error:
        raise SaveError(f"{path}: corrupt header: {error!r}") from None
    options = dict(header["options"])
    if options.get("kernels") == "compiled":
        # The paths agree bit for bit: a save made with numba loads without it.
        options["kernels"] = "auto"
    if header.get("scene"):
        from pixel_terrain.systems.scenes import load_scene  # interim back edge, replaced by the plugin registry
        sb = load_scene(header["scene"], kernels=options["kernels"])
    else:
        width, height = options.pop("width"), options.pop("height")
        sb = Sandbox(width, height, materials=materials, plugins=plugins, **options)
    try:
        _restore(sb, header, arrays, materials, entities)
    except (KeyError, TypeError, ValueError) as error:
        sb.close()
        raise SaveError(f"{path}: corrupt save: {error!r}") from None
    return sb


def _restore(sb: "Sandbox", header: dict[str, Any], arrays: dict[str, np.ndarray], materials: Any,
             entities: list[tuple[int, list[tuple[type, dict[str, Any]]]]]) -> None:
    for material in materials:
        sb.materials.register(material)
    terrain = sb.terrain
    terrain.load_arrays(arrays["terrain_material"].reshape(terrain.shape),
                        arrays["terrain_colour"].reshape(terrain.shape))
    terrain.source = header.get("terrain_source", terrain.source)
    if "terrain_loose" in arrays:  # saves from before settling have no loose cells
        loose = arrays["terrain_loose"]
        if loose.dtype != np.uint8 or loose.shape != terrain.loose.shape:
            raise ValueError("terrain_loose has the wrong type or size")
        terrain.set_loose(loose)
    terrain.settle_dirty.clear()
    if "terrain_settle_dirty" in arrays:
        chunks = arrays["terrain_settle_dirty"]
        if chunks.dtype != np.int64 or chunks.ndim != 1 or ((chunks < 0) | (
                chunks >= terrain.chunks_wide * terrain.chunks_high)).any():
            raise ValueError("terrain_settle_dirty holds no valid chunk ids")
        if terrain.track_settle:
            terrain.settle_dirty.update(chunks.tolist())
    terrain.clear_property_overrides()
    for name in ("cell_stickiness", "cell_bounciness", "cell_strength"):
        if "override_" + name in arrays:
            setattr(terrain, name, arrays["override_" + name].copy())
    pixels = sb.pixels
    pixels.clear()
    columns = {name: arrays["pixels_" + name] for name in _PIXEL_DTYPES}
    pixels.add(columns["x"], columns["y"], columns["vx"], columns["vy"], columns["material"],
               columns["colour"], columns["mass"])
    pixels.column("prev_x")[:] = columns["prev_x"]
    pixels.column("prev_y")[:] = columns["prev_y"]
    sb.ledger.created, sb.ledger.destroyed, sb.ledger.escaped = (int(v) for v in header["ledger"])
    clock = header["clock"]
    sb.clock.steps, sb.clock.leftover = int(clock["steps"]), float(clock["leftover"])
    sb.clock.dropped_seconds = float(clock["dropped_seconds"])
    sb.rng.bit_generator.state = header["rng"]
    sb.explosions[:] = [tuple(float(v) for v in e) for e in header["explosions"]]
    sb.bounce_enabled = bool(header["bounce_enabled"])
    if hasattr(sb, "bullet_hits"):
        sb.bullet_hits[:] = [tuple(h) for h in header["bullet_hits"]]
    with sb.world():
        esper.clear_database()
        for entity, components in entities:
            # Entity ids are part of the state (bullets name their owner): keep them.
            esper._entities[entity] = {}
            for kind, fields in components:
                esper.add_component(entity, _revive(kind, fields))
        esper._entity_count = itertools.count(int(header["next_entity"]))
