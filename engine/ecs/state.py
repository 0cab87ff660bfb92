"""The Sandbox's state as data: its hash, its entity records, and its one undo.

What decides a sandbox's future is *declared*, never found by looking at its
attributes: the core state (:data:`CORE_STATE`: terrain, pixel store, ledger, clock,
random generator, the last step's contacts), the plugin host's registries, every
registered resource, and the entities of its esper world.  Three things read that
declaration:

* :func:`state_hash` -- a digest of it (same seed and calls, same hash);
* :func:`entity_records` -- every entity with its saved components (saves and the hash);
* :class:`Checkpoint` -- the one undo, made by every transaction
  (``engine.ecs.transaction.run_atomically``): ``Sandbox.step`` (a system that raises
  undoes its step), the editing calls made between steps (``paint_rect``, ``explode``,
  ``spray``, ...) and ``Sandbox.use`` (a plugin that raises leaves nothing behind).

What a checkpoint restores, and what it costs a step that does not fail:

* the pixel store -- copy-on-write per column into a second buffer kept beside each
  column (:meth:`engine.world.pixels.PixelStore.begin`); columns a step rewrites whole copy
  nothing (a pixel-heavy step costs 12-22 % more with the undo: see docs/saves.md, "Failed steps");
* the terrain -- an undo journal of the cells written (:meth:`engine.world.terrain.Terrain.begin`);
* the ledger, the clock, the random generator's state and the contacts -- a few numbers;
* the registries -- applied plugins, systems, sets, components, materials, event kinds;
* every registered resource (new ones dropped; values rebound, containers copied so that
  no edit at any depth survives -- one level when their items are immutable, else deep --,
  ``transient`` ones (caches) not copied at all, objects with ``snapshot``/``restore_snapshot`` -- the event queue -- by
  their own snapshot);
* the esper world -- every entity and its components' attribute values
  (:class:`engine.ecs.queries.WorldSnapshot`), for the few game objects there are.

An attribute a plugin sets on the sandbox object is not state: register a resource.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
from typing import TYPE_CHECKING, Any

import numpy as np

from pixel_terrain.engine.ecs.queries import NO_ENTITY, WorldSnapshot, components_of, entity_ids, is_entity_field
from pixel_terrain.engine.ecs.resources import plain_data
from pixel_terrain.engine.ecs.schedule import CORE_RESOURCES
from pixel_terrain.engine.ecs.transaction import TransactionMemoryError

if TYPE_CHECKING:
    from pixel_terrain.engine.sandbox import Sandbox

#: The Sandbox fields that hold simulation state: every core resource a system may write
#: (:data:`~engine.ecs.schedule.CORE_RESOURCES`) but the material table, which the plugin
#: host's registries restore.  A rollback rebinds each, and puts the contents of the
#: mutable ones back (pixels and terrain by their journals; ledger, clock and generator
#: by value).  One list, so a core resource systems may write cannot escape the undo.
CORE_STATE = tuple(name for name in CORE_RESOURCES if name != "materials")

_CONTAINERS = (list, dict, set, np.ndarray)


class Checkpoint:
    """The declared state of a sandbox as it was when made; :meth:`rollback` puts it back.

    A step's checkpoint journals pixels and terrain (a step inside a step is refused);
    a plugin's journals them only when it is the outermost (a plugin applied by another
    plugin is covered by the outer one's journal).
    """

    __slots__ = ("sandbox", "journal", "fields", "ledger", "clock", "rng", "host", "materials", "resources",
                 "world")

    def __init__(self, sandbox: "Sandbox", *, nested: bool = False, what: str = "the call") -> None:
        self.sandbox = sandbox
        self.journal = not (nested and sandbox.pixels.in_transaction)
        began = False
        try:
            if self.journal:
                began = not sandbox.pixels.in_transaction  # (else begin() refuses a step inside a step)
                sandbox.pixels.begin()
                sandbox.terrain.begin()
            self._take(sandbox)
        except BaseException as error:
            if began:  # nothing has changed since begin(): end the journals, leave no trace
                sandbox.terrain.rollback()
                sandbox.pixels.rollback()
            if isinstance(error, MemoryError) and not isinstance(error, TransactionMemoryError):
                raise TransactionMemoryError(f"not enough memory to set up the undo of {what}: refused, "
                                             f"the sandbox is unchanged") from error
            raise

    def _take(self, sandbox: "Sandbox") -> None:
        self.fields = {name: getattr(sandbox, name) for name in CORE_STATE}  # rebound on rollback
        ledger, clock = sandbox.ledger, sandbox.clock
        self.ledger = (ledger.created, ledger.destroyed, ledger.escaped)
        self.clock = (clock.steps, clock.leftover, clock.dropped_seconds)
        self.rng = sandbox.rng.bit_generator.state
        self.host = (len(sandbox._applied), len(sandbox._all_plugin_names), len(sandbox._plugin_names),
                     len(sandbox._specs), len(sandbox._sets), dict(sandbox.components),
                     dict(sandbox._component_access), set(sandbox._unsaved_components))
        self.materials = sandbox.materials.snapshot()
        self.resources = {name: (res, res.value, None if res.transient else _snapshot(res.value), res.saved,
                                 res.hashed, res.codec)
                          for name, res in sandbox._resources.items()}
        self.world: WorldSnapshot | None = None
        if not sandbox.closed:
            with sandbox.world():
                self.world = WorldSnapshot()

    def commit(self) -> None:
        if self.journal:
            self.sandbox.pixels.commit()
            self.sandbox.terrain.commit()

    def rollback(self) -> None:
        sb = self.sandbox
        if self.journal:
            for name, value in self.fields.items():
                setattr(sb, name, value)
            sb.pixels.rollback()
            sb.terrain.rollback()
            sb.ledger.created, sb.ledger.destroyed, sb.ledger.escaped = self.ledger
            sb.clock.steps, sb.clock.leftover, sb.clock.dropped_seconds = self.clock
            sb.rng.bit_generator.state = self.rng
        # Without a journal (a plugin applied inside another's), terrain and pixels keep
        # what it did -- the outer checkpoint undoes them if the outer plugin fails -- and
        # so do the ledger, clock and generator that go with them: restoring those alone
        # would leave the census unbalanced.  Its registrations are undone below.
        applied, all_names, top, specs, sets, components, access, unsaved = self.host
        del sb._applied[applied:]
        del sb._all_plugin_names[all_names:]
        del sb._plugin_names[top:]
        del sb._plugin_configs[top:]
        del sb._specs[specs:]
        del sb._sets[sets:]
        sb.components, sb._component_access, sb._unsaved_components = components, access, unsaved
        sb.materials.restore(self.materials)
        sb._resources.clear()
        for name, (res, value, snapshot, saved, hashed, codec) in self.resources.items():
            res.value, res.saved, res.hashed, res.codec = value, saved, hashed, codec
            _restore(value, snapshot)
            sb._resources[name] = res
        if self.world is not None and not sb.closed:
            with sb.world():
                self.world.restore()


_ATOMS = (int, float, str, bytes, bool, type(None), complex, np.generic)


def _flat(items: Any) -> bool:
    """True if no item is itself mutable (tuples of atoms count as atoms)."""
    for item in items:
        if not isinstance(item, _ATOMS) and not (isinstance(item, tuple) and all(isinstance(i, _ATOMS) for i in item)):
            return False
    return True


def frozen_copy(value: Any) -> Any:
    """A copy of a container that later edits of ``value`` at any depth cannot reach:
    one level when its items are immutable (the common case: cheap), else a deep copy."""
    if isinstance(value, np.ndarray):
        return value.copy() if value.dtype != object else copy.deepcopy(value)
    if isinstance(value, dict):
        return value.copy() if _flat(value.keys()) and _flat(value.values()) else copy.deepcopy(value)
    return value.copy() if _flat(value) else copy.deepcopy(value)


def _snapshot(value: Any) -> Any:
    if hasattr(value, "snapshot") and hasattr(value, "restore_snapshot"):
        return value.snapshot()
    if isinstance(value, _CONTAINERS):
        return frozen_copy(value)
    return None


def _restore(value: Any, snapshot: Any) -> None:
    if snapshot is None:
        return
    if hasattr(value, "restore_snapshot"):
        value.restore_snapshot(snapshot)
    elif isinstance(value, np.ndarray):
        value[...] = snapshot
    else:
        # the snapshot itself goes in (not a copy): a checkpoint is rolled back once
        value.clear()
        if isinstance(value, list):
            value.extend(snapshot)
        else:
            value.update(snapshot)


# Plugin configuration keys that say where a plugin's files live, not what the world is.
LOCATION_KEYS = frozenset({"origin"})


def state_hash(sb: "Sandbox") -> str:
    """A digest of everything that decides the future (see ``Sandbox.state_hash``)."""
    digest = hashlib.blake2b(digest_size=16)
    header = (sb.terrain.width, sb.terrain.height, sb.gravity, sb.clock.dt, sb.debris, sb.crater, sb.traversal,
              sb.contact, sb.bounce_enabled, sb.clock.max_steps, tuple(sb.materials),
              sb.destruction_resolution, sb.normal_radius, sb.integrator, sb.settle_enabled,
              sb.settle_rate, sb.normal_window, sb.clock.steps, sb.clock.leftover, sb.ledger.created,
              sb.ledger.destroyed, sb.ledger.escaped)
    digest.update(repr(header).encode())
    digest.update(repr(sb.rng.bit_generator.state).encode())
    # the plugins and their configuration: a scene's is its whole definition
    # (configured plugins only: an observer such as a probe does not change the state).
    # Where a plugin's files lie is not state: the same scene in another folder (a fresh
    # clone, another machine) is the same world and must hash alike.
    configured = [(name, {k: v for k, v in config.items() if k not in LOCATION_KEYS})
                  for name, config in sb.plugin_configs if config]
    digest.update(json.dumps(configured, sort_keys=True).encode())
    digest.update(sb.terrain.material.tobytes())
    digest.update(sb.terrain.colour.tobytes())
    digest.update(sb.terrain.loose.tobytes())
    digest.update(sb.terrain.settle_dirty.ids().astype(np.int64).tobytes())
    for name, override in sb.terrain.property_overrides().items():  # only when allocated
        digest.update(name.encode())
        digest.update(override.tobytes())
    for name, column in sb.pixels.snapshot().items():
        digest.update(name.encode())
        digest.update(column.tobytes())
    for res in sb.resource_entries():
        if res.hashed:
            digest.update(res.name.encode())
            digest.update(res.digest_bytes())
    if not sb.closed:
        digest.update(json.dumps(entity_records(sb, ranked=True), sort_keys=True,
                                 separators=(",", ":"), allow_nan=True).encode())
    return digest.hexdigest()


def entity_records(sb: "Sandbox", *, ranked: bool = False, strict: bool = False) -> list[list[Any]]:
    """Every entity with its saved components (see ``Sandbox.entity_records``)."""
    records: list[list[Any]] = []
    with sb.world():
        ids = entity_ids()
        rank = {e: i for i, e in enumerate(ids)}
        for entity in ids:
            components: list[list[Any]] = []
            for component in components_of(entity):
                kind = type(component)
                if not sb.is_saved_component(kind):
                    continue
                name = sb.component_name(kind)
                if strict and ":" in name:
                    raise ValueError(f"entity {entity} has a component {name} that no plugin registered "
                                     f"(sandbox.register_component)")
                try:
                    fields = component_fields(component, rank if ranked else None, strict)
                except ValueError as error:
                    raise ValueError(f"entity {entity}, component {name}: {error}") from None
                components.append([name, fields])
            components.sort(key=lambda c: c[0])
            records.append([rank[entity] if ranked else entity, components])
    return records


def component_fields(component: object, rank: dict[int, int] | None, strict: bool = False) -> Any:
    """A component's fields as plain data (entity references by ``rank`` when given)."""
    if not dataclasses.is_dataclass(component):
        if strict:
            raise ValueError("components must be dataclasses to be saved")
        return repr(component)
    out: dict[str, Any] = {}
    for f in dataclasses.fields(component):
        value = getattr(component, f.name)
        if rank is not None and is_entity_field(f):
            if isinstance(value, (list, tuple)):
                value = [rank.get(v, NO_ENTITY) for v in value]
            else:
                value = rank.get(value, NO_ENTITY)
        try:
            out[f.name] = plain_data(value, f.name)
        except ValueError:
            if strict:
                raise
            out[f.name] = repr(value)  # not plain data (NaN, an object): hashed by repr, refused by save
    return out


class StateRecords:
    """The Sandbox's hash, entity records and undo as methods; mixed into ``engine.sandbox.Sandbox``."""

    def checkpoint(self, *, what: str = "the call", nested: bool = False) -> Checkpoint:
        """The undo of the sandbox as it is now (:class:`Checkpoint`: ``commit`` or
        ``rollback`` it); ``what`` names the call in a ``TransactionMemoryError``.
        Transactions (``engine.ecs.transaction.run_atomically``) make one each."""
        return Checkpoint(self, what=what, nested=nested)  # type: ignore[arg-type]

    def state_hash(self) -> str:
        """A digest of everything that decides the future: same seed and calls, same hash.

        Covers the core state, every hashed resource (a scene's full definition among
        them) and every entity with every saved component, whichever plugins are loaded
        (entities by rank, so ids that differ only in the gaps hash the same).
        """
        return state_hash(self)  # type: ignore[arg-type]

    def entity_records(self, *, ranked: bool = False, strict: bool = False) -> list[list[Any]]:
        """Every entity with its saved components: ``[id, [[kind, {field: value}], ...]]``.

        Components registered with ``saved=False`` are left out.  With ``ranked``,
        entity ids -- the entity's own and those in fields marked ``ENTITY_REF`` -- are
        replaced by the entity's rank in id order (``NO_ENTITY`` for a dead one or none): what the hash sees.
        With ``strict`` (saving), an unregistered component or a field that is not plain
        data is a ``ValueError``; otherwise such values are described by ``repr``.
        """
        return entity_records(self,  # type: ignore[arg-type]
                               ranked=ranked, strict=strict)

