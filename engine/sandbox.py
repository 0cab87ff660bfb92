"""The Sandbox facade: one world of destructible terrain and everything in it.

A Sandbox owns the core state -- terrain, materials, pixel store, ledger, clock,
random generator -- and the *resources* plugins register (``add_resource``; the core
registers two itself: the ``"explosions"`` queue and the ``"event_queue"``), because
esper has no resources; and it owns one esper world context (a unique name) for its
game objects, switched to while its systems run and deleted by :meth:`Sandbox.close`
(or leaving a ``with`` block, or garbage collection).

Every public call validates all of its arguments before it changes anything: bad
input raises ``ValueError`` naming the argument and the accepted range, and the
sandbox is left exactly as it was.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import hashlib
import itertools
import json
import math
import weakref
from typing import TYPE_CHECKING, Any, Callable, Iterator, Mapping, Sequence

import esper
import numpy as np

from pixel_terrain.engine.ecs import plugins as registry
from pixel_terrain.engine.kernels.carve import DEFAULT_DEBRIS_SPEED
from pixel_terrain.engine.kernels.settle import DEFAULT_SETTLE_RATE, check_settle_rate
from pixel_terrain.engine.limits import (MAX_COORDINATE, MAX_GRAVITY, MAX_RADIUS, MAX_SPEED, MAX_SPRAY, MAX_SPREAD,
                                          MAX_STEPS_PER_CALL, bounded, finite, integer)
from pixel_terrain.engine.world.clock import FixedClock, check_dt
from pixel_terrain.engine.kernels.paths import KERNELS, Kernels, kernels_for, resolve_kernels  # noqa: F401 (re-exported)
from pixel_terrain.engine.ecs.queries import entity_ids, is_entity_field
from pixel_terrain.engine.ecs.events import EXPLOSION, EventCodec, EventQueue
from pixel_terrain.engine.world.ledger import Census, Ledger
from pixel_terrain.engine.world.materials import AIR, MaterialTable
from pixel_terrain.engine.kernels.normals import DEFAULT_NORMAL_RADIUS, DEFAULT_NORMAL_WINDOW, NORMAL_WINDOWS, check_radius
from pixel_terrain.engine.world.pixels import PixelStore
from pixel_terrain.engine.kernels.raycast import RayHits
from pixel_terrain.engine.ecs.resources import PLAIN, Codec, FunctionCodec, Resource, check_resource_name, plain_data
from pixel_terrain.engine.ecs.schedule import (CORE_RESOURCES, SHIPPED_SETS, ScheduleError, SetSpec, SystemFn,
                                           SystemSpec, build_schedule, spec_of)
from pixel_terrain.engine.world.terrain import Terrain, check_size
from pixel_terrain.engine.ecs.transaction import StepCheckpoint, StepError

if TYPE_CHECKING:
    from pixel_terrain.engine.world.worldgen import WorldParams

Plugin = Callable[["Sandbox"], None]  # or a module with a `register(sandbox)` function
DEBRIS_MODES = ("ejecta", "radial")
TRAVERSALS = ("corner-safe", "bresenham")
INTEGRATORS = ("exact", "euler")
_world_names = itertools.count()


def _restore_in_place(current: Any, shallow: Any) -> None:
    """Put a list, dict or set back to its shallow copy, keeping its identity (others hold it)."""
    if isinstance(current, list):
        current[:] = shallow
    elif isinstance(current, (dict, set)):
        current.clear()
        current.update(shallow)


def _component_fields(component: object, rank: dict[int, int] | None, strict: bool = False) -> Any:
    if not dataclasses.is_dataclass(component):
        if strict:
            raise ValueError("components must be dataclasses to be saved")
        return repr(component)
    out: dict[str, Any] = {}
    for f in dataclasses.fields(component):
        value = getattr(component, f.name)
        if rank is not None and is_entity_field(f):
            if isinstance(value, (list, tuple)):
                value = [rank.get(v, -1) for v in value]
            else:
                value = rank.get(value, -1)
        try:
            out[f.name] = plain_data(value, f.name)
        except ValueError:
            if strict:
                raise
            out[f.name] = repr(value)  # not plain data (NaN, an object): hashed by repr, refused by save
    return out


def _release_world(name: str) -> None:
    if name not in esper.list_worlds():
        return
    if esper.current_world == name:
        esper.switch_world("default")
    esper.delete_world(name)


class Sandbox:
    """A destructible-terrain world; see the module docstring and README."""

    def __init__(self, width: int, height: int, *, seed: int = 0, gravity: float = 980.0,
                 dt: float = 1 / 60, destruction_resolution: int = 1,
                 normal_radius: int = DEFAULT_NORMAL_RADIUS, kernels: str = "auto",
                 max_steps_per_advance: int = 8, debris: str = "ejecta", traversal: str = "corner-safe",
                 materials: MaterialTable | None = None,
                 plugins: Sequence[Plugin] | None = None, integrator: str = "exact", settle: bool = True,
                 settle_rate: float = DEFAULT_SETTLE_RATE, normal_window: str = DEFAULT_NORMAL_WINDOW) -> None:
        width, height = check_size(width, height)
        seed = integer("seed", seed, 0)
        gravity = bounded("gravity", gravity, MAX_GRAVITY)
        dt = check_dt(dt)
        resolution = integer("destruction_resolution", destruction_resolution, 1, 8)
        normal_radius = check_radius(normal_radius, "normal_radius")
        chosen_kernels = kernels_for(kernels)
        max_steps = integer("max_steps_per_advance", max_steps_per_advance, 1, 10_000)
        if debris not in DEBRIS_MODES:
            raise ValueError(f"debris must be one of {DEBRIS_MODES}, got {debris!r}")
        if traversal not in TRAVERSALS:
            raise ValueError(f"traversal must be one of {TRAVERSALS}, got {traversal!r}")
        if integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {INTEGRATORS}, got {integrator!r}")
        if not isinstance(settle, (bool, np.bool_)):
            raise ValueError(f"settle must be True or False, got {settle!r}")
        settle_rate = check_settle_rate(settle_rate)
        if normal_window not in NORMAL_WINDOWS:
            raise ValueError(f"normal_window must be one of {NORMAL_WINDOWS}, got {normal_window!r}")

        self.seed = seed
        self.gravity = gravity
        self.destruction_resolution = resolution
        self.normal_radius = normal_radius
        self.kernels: Kernels = chosen_kernels
        self.debris = debris
        self.traversal = traversal
        self.integrator = integrator
        self.settle_enabled = bool(settle)
        self.settle_rate = settle_rate
        self.normal_window = normal_window
        self.bounce_enabled = True   # scenes without the "bounce" effect turn it off
        self.effects: tuple[str, ...] = ()
        self.scene_name = ""
        self.materials = materials if materials is not None else MaterialTable()
        self.terrain = Terrain(width, height)
        # Settling falls down (+y): a world without downward gravity has nothing to settle.
        self.terrain.track_settle = self.settle_enabled and gravity > 0
        self.kernels.account(self.terrain)
        self.pixels = PixelStore()
        self.ledger = Ledger()
        self.clock = FixedClock(dt=dt, max_steps=max_steps)
        self.rng = np.random.Generator(np.random.PCG64(seed))
        self.contacts: RayHits | None = None
        self._resources: dict[str, Resource] = {}
        self._specs: list[SystemSpec] = []
        self._sets: list[SetSpec] = list(SHIPPED_SETS)
        self._schedule: tuple[SystemSpec, ...] | None = None
        self.components: dict[str, type] = {}
        self._component_access: dict[str, str] = {}   # component name -> access name
        self._unsaved_components: set[type] = set()
        self._plugin_names: list[str] = []           # top-level plugins: what a save records
        self._plugin_configs: list[dict[str, Any]] = []
        self._all_plugin_names: list[str] = []
        self._applied: list[object] = []
        self._applying = 0
        # The core's own resources: blasts waiting for the explode phase, and events.
        self.add_resource("explosions", [], codec=FunctionCodec(self._encode_blasts, self._decode_blasts))
        events = EventQueue()
        events.declare(EXPLOSION)
        self.add_resource("event_queue", events, codec=EventCodec(events))

        self.world_name = f"sandbox-{next(_world_names)}"
        previous = esper.current_world
        esper.switch_world(self.world_name)
        esper.switch_world(previous)
        self._finalizer = weakref.finalize(self, _release_world, self.world_name)

        if plugins is None:
            from pixel_terrain.engine.physics import physics_plugin
            plugins = (physics_plugin,)
        try:
            for plugin in plugins:
                if isinstance(plugin, tuple) and len(plugin) == 2 and isinstance(plugin[1], dict):
                    self.use(plugin[0], **plugin[1])
                else:
                    self.use(plugin)
        except BaseException:
            self.close()  # a plugin that fails leaves no esper world behind
            raise

    # ----------------------------------------------------------- lifecycle
    def close(self) -> None:
        """Delete this sandbox's esper world; further steps raise."""
        self._finalizer()

    @property
    def closed(self) -> bool:
        return not self._finalizer.alive

    def __enter__(self) -> "Sandbox":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @contextlib.contextmanager
    def world(self) -> Iterator[None]:
        """Make this sandbox's esper world current for the block (restored after)."""
        if self.closed:
            raise RuntimeError("this sandbox is closed")
        previous = esper.current_world
        esper.switch_world(self.world_name)
        try:
            yield
        finally:
            esper.switch_world(previous)

    # ------------------------------------------------------------ systems
    @property
    def dt(self) -> float:
        return self.clock.dt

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

        Atomic: a plugin that raises leaves nothing registered (systems, sets,
        components, materials, resources, event kinds, entities), and can be fixed and
        applied again.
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
        checkpoint = self._checkpoint()
        nested = self._applying > 0
        self._applying += 1
        try:
            register(self, **config)
        except BaseException:
            self._rollback(checkpoint)
            raise
        finally:
            self._applying -= 1
        # Recorded once it succeeded, so a plugin that raised can be fixed and applied again.
        # A plugin another plugin applies is re-applied by that one: only top-level ones are
        # recorded for saving.
        self._applied.append(plugin)
        self._all_plugin_names.append(plugin_name)
        if not nested:
            self._plugin_names.append(plugin_name)
            self._plugin_configs.append(config)

    @property
    def plugins(self) -> tuple[str, ...]:
        """The registry names of every applied plugin (those applied by others too), in order."""
        return tuple(self._all_plugin_names)

    @property
    def plugin_configs(self) -> tuple[tuple[str, dict[str, Any]], ...]:
        """``(name, config)`` of every applied plugin, in order (what a save records)."""
        return tuple(zip(self._plugin_names, (copy.deepcopy(c) for c in self._plugin_configs)))

    def _checkpoint(self) -> dict[str, Any]:
        resources = {}
        for name, res in self._resources.items():
            value = res.value
            kept = value.snapshot() if hasattr(value, "restore_snapshot") else copy.copy(value)
            resources[name] = (res, value, kept, res.saved, res.hashed, res.codec)
        with self.world():
            entities = set(esper.get_entities())
        return {"plugins": (len(self._applied), len(self._all_plugin_names), len(self._plugin_names)),
                "specs": len(self._specs), "sets": len(self._sets), "components": dict(self.components),
                "access": dict(self._component_access), "unsaved": set(self._unsaved_components),
                "resources": resources, "materials": self.materials.snapshot(),
                "kinds": set(self.events.kinds), "entities": entities,
                "bounce": self.bounce_enabled, "effects": self.effects, "scene_name": self.scene_name}

    def _rollback(self, checkpoint: dict[str, Any]) -> None:
        applied, all_names, top = checkpoint["plugins"]
        del self._applied[applied:]
        del self._all_plugin_names[all_names:]
        del self._plugin_names[top:]
        del self._plugin_configs[top:]
        del self._specs[checkpoint["specs"]:]
        del self._sets[checkpoint["sets"]:]
        self.components = checkpoint["components"]
        self._component_access = checkpoint["access"]
        self._unsaved_components = checkpoint["unsaved"]
        old = checkpoint["resources"]
        for name in list(self._resources):
            if name not in old:
                del self._resources[name]
        for name, (res, value, kept, saved, hashed, codec) in old.items():
            res.saved, res.hashed, res.codec = saved, hashed, codec
            if hasattr(value, "restore_snapshot"):  # the event queue: restored in place
                value.restore_snapshot(kept)
                res.value = value
            else:  # the original value, containers put back to their contents
                res.value = value
                _restore_in_place(value, kept)
            self._resources[name] = res
        self.materials.restore(checkpoint["materials"])
        self.events.kinds.clear()
        self.events.kinds.update(checkpoint["kinds"])
        self.bounce_enabled = checkpoint["bounce"]
        self.effects = checkpoint["effects"]
        self.scene_name = checkpoint["scene_name"]
        if not self.closed:
            with self.world():
                for entity in sorted(set(esper.get_entities()) - checkpoint["entities"]):
                    esper.delete_entity(entity, immediate=True)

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

    def add_system(self, fn: SystemFn | SystemSpec) -> None:
        """Register a system (before the first step; the schedule is then fixed)."""
        if self._schedule is not None:
            raise ScheduleError("the schedule is already built; add systems before the first step")
        self._specs.append(spec_of(fn))

    def add_set(self, name: str, *, after: Sequence[str] = (), before: Sequence[str] = (), doc: str = "",
                chain: bool = False) -> None:
        """Declare a system set and order it (``after``/``before`` name systems or sets).

        Declaring a shipped set again adds an order to it; systems join sets with
        ``@system(in_sets=(...))``.  ``chain``: the members of one phase run in
        registration order.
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
    def add_resource(self, name: str, value: Any, *, saved: bool = True, hashed: bool = True,
                     codec: Codec | None = None) -> Any:
        """Register named state a plugin owns; returns ``value``.

        ``saved``: written by :meth:`save` and restored by :meth:`load`; ``hashed``:
        part of :meth:`state_hash`.  Either needs ``codec`` (see ``engine.ecs.resources``;
        default: plain JSON data).  A name already registered is a ``ValueError``
        (never a silent replacement).
        """
        check_resource_name(name)
        if name in self._resources or name in CORE_RESOURCES:
            raise ValueError(f"a resource named {name!r} is already registered")
        self._resources[name] = Resource(name, value, bool(saved), bool(hashed), codec or PLAIN)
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

    def __getattr__(self, name: str) -> Any:
        # Resources read as attributes too (``sandbox.explosions``); only reached when
        # normal lookup fails, so real attributes always win.
        resources = self.__dict__.get("_resources")
        if resources is not None and name in resources:
            return resources[name].value
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    @property
    def events(self) -> EventQueue:
        """The event queue (see ``engine.ecs.events``)."""
        return self._resources["event_queue"].value

    @property
    def schedule(self) -> tuple[SystemSpec, ...]:
        """The systems in run order (built once, on first use)."""
        if self._schedule is None:
            self._schedule = build_schedule(self._specs, sets=self._sets, known=self.known_access())
        return self._schedule

    @property
    def systems(self) -> tuple[str, ...]:
        return tuple(spec.name for spec in self.schedule)

    # --------------------------------------------------------------- time
    def step(self, n: int = 1) -> None:
        """Run ``n`` fixed steps of ``dt``.

        Each step is a transaction: if a system raises, that step is undone (the
        sandbox is exactly as before it, same ``state_hash``) and
        :class:`engine.ecs.transaction.StepError` names the system, the original error
        chained as its cause.  Steps of this call that completed stand.
        """
        n = integer("n", n, 0, MAX_STEPS_PER_CALL)
        if self.closed:
            raise RuntimeError("this sandbox is closed")
        schedule = self.schedule
        with self.world():
            for _ in range(n):
                checkpoint = StepCheckpoint(self)
                spec = None
                try:
                    self.events.start_step(self.clock.steps)
                    for spec in schedule:
                        spec.fn(self)
                    self.clock.steps += 1
                except BaseException as error:
                    checkpoint.rollback()
                    if spec is None or not isinstance(error, Exception):
                        raise  # KeyboardInterrupt and the like: undone, passed on as they are
                    raise StepError(spec, self.clock.steps, error) from error
                checkpoint.commit()

    def advance(self, seconds: float) -> int:
        """Feed wall time to the fixed-step accumulator; runs and returns the steps it buys.

        The leftover carries to the next call; at most ``max_steps_per_advance`` steps
        run per call and time beyond that is dropped (``clock.dropped_seconds``).
        """
        if self.closed:
            raise RuntimeError("this sandbox is closed")
        clock = self.clock
        before = (clock.leftover, clock.dropped_seconds, clock.steps)
        steps = clock.plan(seconds)
        try:
            self.step(steps)
        except StepError:
            if clock.steps == before[2]:
                # The first step failed: nothing ran, so the time is not spent either.
                clock.leftover, clock.dropped_seconds = before[:2]
            raise
        return steps

    # ------------------------------------------------------------ editing
    def paint_rect(self, x: int, y: int, w: int, h: int, material: int | str) -> int:
        """Fill a rectangle (clipped to the world) with ``material``; air erases.

        Returns the number of cells that changed from air to solid or back.  Moving
        pixels inside newly solid cells are pushed out (keeping their velocity) to the
        nearest free cell reachable through the painted cells and air -- never to the
        far side of solid that was there before (see ``physics.unbury``).
        """
        x = integer("x", x, -(1 << 40))
        y = integer("y", y, -(1 << 40))
        w = integer("w", w, 1)
        h = integer("h", h, 1)
        material_id = self.materials.resolve(material)
        terrain = self.terrain
        x0, y0 = max(x, 0), max(y, 0)
        x1, y1 = min(x + w, terrain.width), min(y + h, terrain.height)
        if x0 >= x1 or y0 >= y1:
            return 0
        fresh = self._fresh_cells(x0, y0, x1, y1) if material_id != AIR else None
        was_solid = terrain.fill_rect(x0, y0, x1, y1, material_id, self.materials)
        if material_id == AIR:
            self.ledger.destroyed += was_solid
            # A pixel waiting inside solid that the erase opened up leaves at once.
            self._unbury(fresh=np.zeros(0, dtype=np.int64))
            return was_solid
        created = (x1 - x0) * (y1 - y0) - was_solid
        self.ledger.created += created
        # The painted cells were air where a moving pixel was: it is pushed out through
        # them, never through solid that was there before.
        self._unbury(fresh=fresh)
        return created

    def _fresh_cells(self, x0: int, y0: int, x1: int, y1: int) -> np.ndarray:
        """The air cells of the rectangle a paint is about to fill that an unbury search
        can reach: those within the search radius of a moving pixel inside it (sorted
        flat indices; empty when no moving pixel is inside, so a huge paint costs nothing)."""
        from pixel_terrain.engine.kernels.deposit import UNBURY_RADII
        pixels, terrain = self.pixels, self.terrain
        if len(pixels) == 0:
            return np.zeros(0, dtype=np.int64)
        px = np.floor(pixels.x).astype(np.int64)
        py = np.floor(pixels.y).astype(np.int64)
        inside = (px >= x0) & (px < x1) & (py >= y0) & (py < y1)
        if not inside.any():
            return np.zeros(0, dtype=np.int64)
        reach = UNBURY_RADII[-1]
        bx0, bx1 = max(x0, int(px[inside].min()) - reach), min(x1, int(px[inside].max()) + reach + 1)
        by0, by1 = max(y0, int(py[inside].min()) - reach), min(y1, int(py[inside].max()) + reach + 1)
        ys, xs = np.mgrid[by0:by1, bx0:bx1]
        flat = (xs + ys * terrain.width).reshape(-1).astype(np.int64)
        return flat[terrain.material[flat] == AIR]

    def explode(self, x: float, y: float, radius: float, *,
                debris_speed: float = DEFAULT_DEBRIS_SPEED) -> int:
        """Blast now: carve a disc and launch the debris; returns debris pixels launched."""
        x, y, radius, debris_speed = self._check_blast(x, y, radius, debris_speed)
        from pixel_terrain.engine.physics import blast
        return blast(self, x, y, radius, debris_speed)

    def _encode_blasts(self, queue: list[tuple[float, float, float, float]]) -> Any:
        return plain_data([list(blast) for blast in queue], "explosions")

    def _decode_blasts(self, data: Any) -> list[tuple[float, float, float, float]]:
        if not isinstance(data, list) or len(data) > MAX_SPRAY:
            raise ValueError("explosions must be a list of [x, y, radius, debris_speed]")
        queue = []
        for item in data:
            if not isinstance(item, list) or len(item) != 4:
                raise ValueError(f"explosions: expected [x, y, radius, debris_speed], got {item!r}")
            queue.append(self._check_blast(*item))
        self._resources["explosions"].value[:] = queue
        return self._resources["explosions"].value

    @staticmethod
    def _check_blast(x: float, y: float, radius: float,
                     debris_speed: float) -> tuple[float, float, float, float]:
        x = bounded("x", x, MAX_COORDINATE)
        y = bounded("y", y, MAX_COORDINATE)
        radius = bounded("radius", radius, MAX_RADIUS)
        if radius < 0:
            raise ValueError(f"radius must be in 0..{MAX_RADIUS:g}, got {radius!r}")
        debris_speed = bounded("debris_speed", debris_speed, MAX_SPEED)
        if debris_speed < 0:
            raise ValueError(f"debris_speed must be in 0..{MAX_SPEED:g}, got {debris_speed!r}")
        return x, y, radius, debris_speed

    def queue_explosion(self, x: float, y: float, radius: float, *,
                        debris_speed: float = DEFAULT_DEBRIS_SPEED) -> None:
        """Blast during the next step's explode phase (what bullets do)."""
        self.explosions.append(self._check_blast(x, y, radius, debris_speed))

    def spray(self, x: float, y: float, vx: float, vy: float, count: int, material: int | str,
              spread: float = 0.0) -> int:
        """Emit ``count`` moving pixels at ``(x, y)`` with velocity ``(vx, vy)``.

        Each pixel's velocity is jittered by up to ``spread`` times the speed on each
        axis (seeded).  Pixels that start inside solid are moved to the nearest free cell.
        """
        x = finite("x", x)
        y = finite("y", y)
        if not (0 <= x < self.terrain.width):
            raise ValueError(f"x must be inside the world, 0 <= x < {self.terrain.width}, got {x!r}")
        if not (0 <= y < self.terrain.height):
            raise ValueError(f"y must be inside the world, 0 <= y < {self.terrain.height}, got {y!r}")
        vx = bounded("vx", vx, MAX_SPEED)
        vy = bounded("vy", vy, MAX_SPEED)
        count = integer("count", count, 0, MAX_SPRAY)
        material_id = self.materials.resolve(material)
        if material_id == AIR:
            raise ValueError("material must be solid to spray, got air")
        spread = finite("spread", spread)
        if not 0 <= spread <= MAX_SPREAD:
            raise ValueError(f"spread must be in 0..{MAX_SPREAD:g} (a fraction of the speed), got {spread!r}")
        if count == 0:
            return 0
        speed = math.sqrt(vx * vx + vy * vy)
        # Jitter uniform in a disc (not a square) of radius spread * speed.
        angle = self.rng.uniform(0.0, 2.0 * math.pi, count)
        reach = np.sqrt(self.rng.uniform(0.0, 1.0, count)) * (spread * speed)
        jitter = (np.cos(angle) * reach, np.sin(angle) * reach)
        colours = self.materials.pick_colours(material_id, count, self.rng)
        first_new = len(self.pixels)
        self.pixels.add(np.full(count, x), np.full(count, y), vx + jitter[0], vy + jitter[1],
                        material_id, colours, 1)
        self.ledger.created += count
        self._unbury(first_new)
        return count

    def _unbury(self, first: int = 0, fresh: np.ndarray | None = None) -> None:
        from pixel_terrain.engine.physics import unbury
        unbury(self, first, fresh)

    # ------------------------------------------------------------ queries
    def census(self) -> Census:
        return Census(static=self.terrain.solid_count(), dynamic=self.pixels.total_mass(),
                      created=self.ledger.created, destroyed=self.ledger.destroyed,
                      escaped=self.ledger.escaped)

    def state_hash(self) -> str:
        """A digest of everything that decides the future: same seed and calls, same hash.

        Covers the core state, every hashed resource (a scene's full definition among
        them) and every entity with every saved component, whichever plugins are loaded
        (entities by rank, so ids that differ only in the gaps hash the same).
        """
        digest = hashlib.blake2b(digest_size=16)
        header = (self.terrain.width, self.terrain.height, self.gravity, self.clock.dt, self.debris,
                  self.traversal,
                  self.bounce_enabled,
                  self.clock.max_steps, tuple(self.materials),
                  self.destruction_resolution, self.normal_radius, self.integrator, self.settle_enabled,
                  self.settle_rate, self.normal_window, self.clock.steps,
                  self.clock.leftover, self.ledger.created, self.ledger.destroyed,
                  self.ledger.escaped)
        digest.update(repr(header).encode())
        digest.update(repr(self.rng.bit_generator.state).encode())
        # the plugins and their configuration: a scene's is its whole definition
        # (configured plugins only: an observer such as a probe does not change the state)
        digest.update(json.dumps([pc for pc in self.plugin_configs if pc[1]], sort_keys=True).encode())
        digest.update(self.terrain.material.tobytes())
        digest.update(self.terrain.colour.tobytes())
        digest.update(self.terrain.loose.tobytes())
        digest.update(self.terrain.settle_dirty.ids().astype(np.int64).tobytes())
        for name, override in self.terrain.property_overrides().items():  # only when allocated
            digest.update(name.encode())
            digest.update(override.tobytes())
        for name, column in self.pixels.snapshot().items():
            digest.update(name.encode())
            digest.update(column.tobytes())
        for res in self.resource_entries():
            if res.hashed:
                digest.update(res.name.encode())
                digest.update(res.digest_bytes())
        if not self.closed:
            digest.update(json.dumps(self.entity_records(ranked=True), sort_keys=True,
                                     separators=(",", ":"), allow_nan=True).encode())
        return digest.hexdigest()

    def entity_records(self, *, ranked: bool = False, strict: bool = False) -> list[list[Any]]:
        """Every entity with its saved components: ``[id, [[kind, {field: value}], ...]]``.

        Components registered with ``saved=False`` are left out.  With ``ranked``,
        entity ids -- the entity's own and those in fields marked ``ENTITY_REF`` -- are
        replaced by the entity's rank in id order (-1 for a dead one): what the hash sees.
        With ``strict`` (saving), an unregistered component or a field that is not plain
        data is a ``ValueError``; otherwise such values are described by ``repr``.
        """
        records: list[list[Any]] = []
        with self.world():
            ids = entity_ids()
            rank = {e: i for i, e in enumerate(ids)}
            for entity in ids:
                components = []
                for component in esper.components_for_entity(entity):
                    kind = type(component)
                    if kind in self._unsaved_components:
                        continue
                    name = self._component_name(kind)
                    if strict and ":" in name:
                        raise ValueError(f"entity {entity} has a component {name} that no plugin registered "
                                         f"(sandbox.register_component)")
                    try:
                        fields = _component_fields(component, rank if ranked else None, strict)
                    except ValueError as error:
                        raise ValueError(f"entity {entity}, component {name}: {error}") from None
                    components.append([name, fields])
                components.sort(key=lambda c: c[0])
                records.append([rank[entity] if ranked else entity, components])
        return records

    def _component_name(self, kind: type) -> str:
        if self.components.get(kind.__name__) is kind:
            return kind.__name__
        return f"{kind.__module__}:{kind.__qualname__}"  # unregistered: hashed, but cannot be saved

    # ------------------------------------------------------------ files
    def save(self, path: str) -> None:
        """Write everything that decides the future to ``path`` (atomic; see engine.io.persist)."""
        from pixel_terrain.engine.io.persist import save
        save(self, path)

    @classmethod
    def load(cls, path: str, *, plugins: Sequence[object] | Mapping[str, object] = ()) -> "Sandbox":
        """The sandbox saved at ``path``: the same ``state_hash``, and it continues identically.

        The save names its plugins by registry name; each must be one of ``plugins``
        (objects, matched by their registry name, or a mapping name -> plugin) or a
        plugin an installed distribution declares (entry-point group
        ``pixel_terrain.plugins``).  Nothing else is imported or called.  A truncated,
        empty, foreign or corrupt file raises ``SaveError`` (a ``ValueError``) and
        loads nothing.
        """
        from pixel_terrain.engine.io.persist import load
        return load(path, cls, plugins=plugins)

    def __repr__(self) -> str:
        c = self.census()
        return (f"Sandbox({self.terrain.width}x{self.terrain.height}, step {self.clock.steps}, "
                f"static={c.static}, dynamic={c.dynamic})")

    # ------------------------------------------------------------ worlds
    def load_terrain(self, terrain: Terrain) -> None:
        """Replace the static pixels with those of ``terrain`` (same size).

        Solid pixels that appear count as created, ones that vanish as destroyed;
        moving pixels left inside solid are pushed out.
        """
        if not isinstance(terrain, Terrain):
            raise ValueError(f"terrain must be a Terrain, got {type(terrain).__name__}")
        if (terrain.width, terrain.height) != (self.terrain.width, self.terrain.height):
            raise ValueError(f"terrain must be {self.terrain.width}x{self.terrain.height} like the "
                             f"sandbox, got {terrain.width}x{terrain.height}")
        unknown = set(np.unique(terrain.material).tolist()) - set(self.materials.ids().tolist())
        if unknown:
            raise ValueError(f"terrain holds unknown material ids {sorted(unknown)}")
        before = self.terrain.solid_count()
        after = terrain.solid_count()
        self.terrain.load_arrays(terrain.material_grid(), terrain.colour_grid())
        self.terrain.source = terrain.source
        if after >= before:
            self.ledger.created += after - before
        else:
            self.ledger.destroyed += before - after
        self._unbury()

    @classmethod
    def from_terrain(cls, terrain: Terrain, **options: object) -> "Sandbox":
        """A sandbox the size of ``terrain`` holding its pixels (they count as created)."""
        if not isinstance(terrain, Terrain):
            raise ValueError(f"terrain must be a Terrain, got {type(terrain).__name__}")
        sandbox = cls(terrain.width, terrain.height, **options)  # type: ignore[arg-type]
        try:
            sandbox.load_terrain(terrain)
        except Exception:
            sandbox.close()
            raise
        return sandbox

    @classmethod
    def generated(cls, width: int, height: int, *, world_seed: int | None = None,
                  params: "WorldParams | None" = None, **options: object) -> "Sandbox":
        """A sandbox over the procedural default world (hills, caves, rock layers)."""
        from pixel_terrain.engine.world.worldgen import WorldParams, generate_world
        sandbox = cls(width, height, **options)  # type: ignore[arg-type]
        try:
            grid = generate_world(sandbox.terrain.width, sandbox.terrain.height,
                                  seed=sandbox.seed if world_seed is None else world_seed,
                                  params=params if params is not None else WorldParams())
            sandbox.load_terrain(Terrain.from_material_grid(grid, sandbox.materials))
        except Exception:
            sandbox.close()
            raise
        return sandbox

    @classmethod
    def from_png(cls, path: str, *, mask: str | None = None, material: int | str = "dirt",
                 air_colour: Sequence[int] | None = None, properties: str | None = None,
                 **options: object) -> "Sandbox":
        """A sandbox the size of a PNG image whose non-transparent pixels are solid.

        ``properties`` is an optional property-mask PNG of the same size (per-cell
        surface stickiness, bounciness and strength; see :meth:`load_property_mask`).
        """
        materials = options.get("materials")
        table = materials if isinstance(materials, MaterialTable) else MaterialTable()
        terrain = Terrain.from_png(path, table, mask=mask, material=material, air_colour=air_colour)
        from pixel_terrain.engine.io.imagemap import read_property_mask  # read and checked before a sandbox exists
        overrides = None if properties is None else \
            read_property_mask(properties, terrain.width, terrain.height, "properties")
        options["materials"] = table
        sandbox = cls.from_terrain(terrain, **options)
        if overrides is not None:
            sandbox.terrain.set_property_overrides(*overrides)
        return sandbox

    def load_property_mask(self, path: str) -> int:
        """Replace the per-cell overrides with a property-mask PNG of the world's size.

        Per pixel: alpha 0 = no override; R = surface stickiness (0..254 -> 0..2540 px/s,
        255 = infinite, like glue); G = surface bounciness (G/255); B = strength (B/255).
        Overrides on air cells are dropped, and any later write of a cell (paint, carve,
        deposit) resets it to its material's values.  Returns the solid cells overridden.
        A file that is not a PNG, or of another size, raises ``ValueError`` naming
        ``path`` and leaves the sandbox unchanged.
        """
        return self.terrain.load_property_mask(path, "path")
