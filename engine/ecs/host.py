"""The plugin host: what plugins register on a Sandbox, and the schedule built from it.

:class:`PluginHost` is the half of the Sandbox that plugins talk to: applying plugins
(:meth:`PluginHost.use`, atomic through the one undo of ``engine.ecs.state``), the
registries they fill -- component types and their access names, systems, system sets,
resources (named state with a codec; esper has none) -- and the schedule built once
from them on first use.  It owns no simulation state of its own; the core state
(terrain, pixels, ledger, clock, ...) is the Sandbox's.
"""

from __future__ import annotations

import copy
from typing import TYPE_CHECKING, Any
from collections.abc import Sequence

from pixel_terrain.engine.ecs import plugins as registry
from pixel_terrain.engine.ecs.events import EventQueue
from pixel_terrain.engine.ecs.resources import PLAIN, Codec, Resource, check_resource_name, plain_data
from pixel_terrain.engine.ecs.schedule import (CORE_RESOURCES, CORE_SETS, ScheduleError, SetSpec, SystemFn,
                                               SystemSpec, build_schedule, spec_of)
from pixel_terrain.engine.ecs.transaction import run_atomically

if TYPE_CHECKING:
    from pixel_terrain.engine.world.materials import MaterialTable


class PluginHost:
    """Plugin application and the registries; mixed into ``engine.sandbox.Sandbox``."""

    materials: "MaterialTable"

    def _init_host(self) -> None:
        self._resources: dict[str, Resource] = {}
        self._specs: list[SystemSpec] = []
        self._sets: list[SetSpec] = list(CORE_SETS)
        self._schedule: tuple[SystemSpec, ...] | None = None
        self._step_plan: tuple[object, tuple[SystemSpec, ...]] | None = None  # (what it was made from, plan)
        self.components: dict[str, type] = {}
        self._component_access: dict[str, str] = {}   # component name -> access name
        self._unsaved_components: set[type] = set()
        self._plugin_names: list[str] = []           # top-level plugins: what a save records
        self._plugin_configs: list[dict[str, Any]] = []
        self._plugin_provenance: dict[str, tuple[str, str] | None] = {}
        self._all_plugin_names: list[str] = []
        self._applied: list[object] = []
        self._applying = 0

    # ------------------------------------------------------------ plugins
    def use(self, plugin: object, *, name: str | None = None, **config: Any) -> None:
        """Apply a plugin: a function ``fn(sandbox, **config)`` or a module with ``register``.

        A plugin registers what it brings -- components (:meth:`register_component`),
        systems (:meth:`add_system`), sets (:meth:`add_set`), resources
        (:meth:`add_resource`), materials (``sandbox.materials.add``), event kinds
        (``sandbox.events.declare``) -- and nothing under ``engine/`` needs to change
        for it.  Each plugin applies once.  ``config`` (plain JSON data) is passed to it
        and saved with it; ``name`` is its registry name (default: its entry point's
        name if an installed distribution declares it, else ``module:qualname``) --
        a save names plugins only so, and :meth:`load` resolves only such names.

        Atomic: a plugin that raises leaves the sandbox as it was (the same undo as a
        failed step: registries, materials, event kinds, resources, entities, pixels and
        terrain), and can be fixed and applied again.
        """
        register = getattr(plugin, "register", None) if not callable(plugin) else plugin
        if not callable(register):
            raise ValueError(f"plugins must be functions fn(sandbox) or modules with register(sandbox), "
                             f"got {plugin!r}")
        if any(applied is plugin for applied in self._applied):
            return
        try:
            config = plain_data(config, "config")
        except ValueError as error:
            raise ValueError(f"plugin config must be plain data: {error}") from None
        plugin_name = name if name is not None else registry.name_of(plugin)
        if name is None and plugin_name in self._all_plugin_names and "<" in plugin_name:
            # two local functions (lambdas) share a qualname: number them (they cannot be saved anyway)
            plugin_name = f"{plugin_name}#{sum(n.startswith(plugin_name) for n in self._all_plugin_names) + 1}"
        if plugin_name in self._all_plugin_names:
            raise ValueError(f"a different plugin is already applied under the name {plugin_name!r}")
        nested = self._applying > 0

        def apply() -> None:
            register(self, **config)
            # Recorded as the last part of the transaction, so a plugin that raised (or was
            # interrupted) can be fixed and applied again.  A plugin another plugin applies
            # is re-applied by that one: only top-level ones are recorded for saving.
            self._applied.append(plugin)
            self._all_plugin_names.append(plugin_name)
            if not nested:
                self._plugin_names.append(plugin_name)
                self._plugin_configs.append(config)
                self._plugin_provenance[plugin_name] = registry.provenance(plugin_name, plugin)

        self._applying += 1
        try:
            run_atomically(self, apply, what=f"plugin {plugin_name!r}", nested=True)  # type: ignore[arg-type]
        finally:
            self._applying -= 1

    @property
    def plugins(self) -> tuple[str, ...]:
        """The registry names of every applied plugin (those applied by others too), in order."""
        return tuple(self._all_plugin_names)

    @property
    def plugin_configs(self) -> tuple[tuple[str, dict[str, Any]], ...]:
        """``(name, config)`` of every applied plugin, in order (what a save records)."""
        return tuple(zip(self._plugin_names, (copy.deepcopy(c) for c in self._plugin_configs)))

    @property
    def plugin_provenance(self) -> dict[str, tuple[str, str] | None]:
        """Top-level plugin name -> (distribution, version) that provided it (None: the
        caller's own plugin); a save records it and loading refuses a mismatch."""
        return dict(self._plugin_provenance)

    # ---------------------------------------------------------- registries
    def register_component(self, kind: type, *, access: str | None = None, saved: bool = True) -> type:
        """Declare a component type a plugin brings (listed in ``sandbox.components``).

        ``access`` is the name systems use for this store in ``reads``/``writes``
        (default: the class name; several kinds may share one, e.g. ``"bullets"``).
        ``saved=False`` marks a component that is not state (a controller: where
        intents come from); saves and ``state_hash`` skip it.  Saved components must
        be dataclasses whose fields are plain data; entity-id fields are marked with
        ``metadata=engine.ecs.queries.ENTITY_REF``.
        """
        if not isinstance(kind, type):
            raise ValueError(f"kind must be a class, got {kind!r}")
        existing = self.components.get(kind.__name__)
        if existing is not None and existing is not kind:
            raise ValueError(f"a different component is already registered as {kind.__name__!r}")
        if access is not None:
            check_resource_name(access)
        self.components[kind.__name__] = kind
        if access is not None or kind.__name__ not in self._component_access:
            self._component_access[kind.__name__] = access or kind.__name__
        if not saved:
            self._unsaved_components.add(kind)
        return kind

    def component_name(self, kind: type) -> str:
        """The name a component type is saved and hashed under (``module:qualname`` if unregistered)."""
        if self.components.get(kind.__name__) is kind:
            return kind.__name__
        return f"{kind.__module__}:{kind.__qualname__}"  # unregistered: hashed, but cannot be saved

    def is_saved_component(self, kind: type) -> bool:
        return kind not in self._unsaved_components

    def add_system(self, fn: SystemFn | SystemSpec) -> None:
        """Register a system (before the first step; the schedule is then fixed)."""
        if self._schedule is not None:
            raise ScheduleError("the schedule is already built; add systems before the first step")
        self._specs.append(spec_of(fn))

    def has_system(self, fn: SystemFn | SystemSpec | str) -> bool:
        """Whether a system of that name (or that system's name) is registered."""
        name = fn if isinstance(fn, str) else spec_of(fn).name
        return any(spec.name == name for spec in self._specs)

    def add_set(self, name: str, *, after: Sequence[str] = (), before: Sequence[str] = (), doc: str = "",
                chain: bool = False) -> None:
        """Declare a system set and order it (``after``/``before`` name systems or sets).

        Declaring a set again adds an order to it; systems join sets with
        ``@system(in_sets=(...))``.  ``chain``: the members of one phase run in
        registration order.  The core declares ``engine.ecs.schedule.CORE_SETS``;
        plugins declare their own (the game layer's in ``systems.game``).
        """
        if self._schedule is not None:
            raise ScheduleError("the schedule is already built; add sets before the first step")
        check_resource_name(name)
        self._sets.append(SetSpec(name, tuple(after), tuple(before), doc, chain))

    def known_access(self) -> set[str]:
        """Every name a system may read, write or emit: core state, resources, event
        kinds, component stores (class and access names)."""
        return (set(CORE_RESOURCES) | set(self._resources) | set(self.events.kinds) | set(self.components)
                | set(self._component_access.values()))

    # ---------------------------------------------------------- resources
    def add_resource(self, name: str, value: Any, *, saved: bool | None = None, hashed: bool | None = None,
                     codec: Codec | None = None, transient: bool = False) -> Any:
        """Register named state a plugin owns; returns ``value``.

        ``saved`` (default True): written by :meth:`save` and restored by :meth:`load`;
        ``hashed`` (default True): part of :meth:`state_hash`.  Either needs ``codec``
        (see ``engine.ecs.resources``; default: plain JSON data).  A failed step or
        plugin puts every resource back, nested containers included.  ``transient``: a
        cache that decides nothing -- neither saved nor hashed, and not copied by the
        undo (a failed step leaves its contents as they are; it is only rebound); it
        cannot also be ``saved`` or ``hashed``.  A name already registered is a
        ``ValueError`` (never a silent replacement).
        """
        check_resource_name(name)
        if not isinstance(transient, bool):
            raise ValueError(f"transient must be True or False, got {transient!r}")
        if transient and (saved or hashed):
            raise ValueError("a transient resource is neither saved nor hashed: "
                             "pass transient=True without saved=True or hashed=True")
        if name in self._resources or name in CORE_RESOURCES:
            raise ValueError(f"a resource named {name!r} is already registered")
        keep = not transient
        self._resources[name] = Resource(name, value, keep if saved is None else bool(saved),
                                         keep if hashed is None else bool(hashed), codec or PLAIN, transient)
        return value

    def resource(self, name: str) -> Any:
        """The value of resource ``name``; ``ValueError`` listing the registered ones."""
        res = self._resources.get(name)
        if res is None:
            raise ValueError(f"name must be a registered resource {sorted(self._resources)}, got {name!r}")
        return res.value

    def set_resource(self, name: str, value: Any) -> None:
        """Replace the value of a registered resource."""
        self.resource(name)
        self._resources[name].value = value

    def has_resource(self, name: str) -> bool:
        return name in self._resources

    @property
    def resources(self) -> tuple[str, ...]:
        """The registered resource names, sorted."""
        return tuple(sorted(self._resources))

    def resource_entries(self) -> list[Resource]:
        """The registered resources (name order), for engine.io.persist."""
        return [self._resources[n] for n in sorted(self._resources)]

    @property
    def events(self) -> EventQueue:
        """The event queue (see ``engine.ecs.events``)."""
        return self._resources["event_queue"].value

    # ------------------------------------------------------------ schedule
    @property
    def schedule(self) -> tuple[SystemSpec, ...]:
        """The systems in run order (built once, on first use)."""
        if self._schedule is None:
            self._schedule = build_schedule(self._specs, sets=self._sets, known=self.known_access())
        return self._schedule

    @property
    def step_plan(self) -> tuple[SystemSpec, ...]:
        """The systems as a step runs them: :attr:`schedule`, with the core motion systems
        fused into one when the kernel path fuses and the schedule lets them (``engine.fusion``)."""
        from pixel_terrain.engine.fusion import step_plan

        schedule = self.schedule
        fuse = bool(getattr(getattr(self, "kernels", None), "fuses", False))
        made = self._step_plan
        if made is None or made[0] != (id(schedule), fuse):
            made = self._step_plan = ((id(schedule), fuse), step_plan(schedule, fuse))
        return made[1]

    @property
    def systems(self) -> tuple[str, ...]:
        return tuple(spec.name for spec in self.schedule)
