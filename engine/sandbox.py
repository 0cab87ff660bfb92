"""The Sandbox facade: one world of destructible terrain and everything in it.

A Sandbox owns its resources -- terrain, materials, pixel store, ledger, clock,
random generator, explosion queue -- because esper has no resources; and it owns
one esper world context (a unique name) for its game objects, switched to while
its systems run and deleted by :meth:`Sandbox.close` (or leaving a ``with`` block,
or garbage collection).

Every public call validates all of its arguments before it changes anything: bad
input raises ``ValueError`` naming the argument and the accepted range, and the
sandbox is left exactly as it was.
"""

from __future__ import annotations

import contextlib
import hashlib
import itertools
import math
import weakref
from typing import TYPE_CHECKING, Callable, Iterator, Sequence

import esper
import numpy as np

from pixel_terrain.engine.carve import DEFAULT_DEBRIS_SPEED
from pixel_terrain.engine.clock import FixedClock, check_dt
from pixel_terrain.engine.compiled import available
from pixel_terrain.engine.ledger import Census, Ledger
from pixel_terrain.engine.materials import AIR, MaterialTable
from pixel_terrain.engine.normals import DEFAULT_NORMAL_RADIUS, DEFAULT_NORMAL_WINDOW, NORMAL_WINDOWS, check_radius
from pixel_terrain.engine.pixels import PixelStore
from pixel_terrain.engine.raycast import RayHits
from pixel_terrain.engine.schedule import ScheduleError, SystemFn, SystemSpec, build_schedule, spec_of
from pixel_terrain.engine.terrain import Terrain, check_size

if TYPE_CHECKING:
    from pixel_terrain.engine.worldgen import WorldParams

Plugin = Callable[["Sandbox"], None]  # or a module with a `register(sandbox)` function
KERNELS = ("auto", "compiled", "vector", "scalar")
DEBRIS_MODES = ("ejecta", "radial")
TRAVERSALS = ("corner-safe", "bresenham")
INTEGRATORS = ("exact", "euler")
MAX_STEPS_PER_CALL = 1_000_000
MAX_SPRAY = 10_000_000
# Bounds that keep every product in the physics finite in float64 (a speed squared,
# a coordinate plus a radius); far beyond any game (the world is at most 32768 px).
MAX_SPEED = 1e6          # px/s (issue catalogue: speeds up to 10^6 stay exact)
MAX_COORDINATE = 1e9     # px, for blast centres
MAX_RADIUS = 1e6         # px
MAX_GRAVITY = 1e6        # px/s²
MAX_SPREAD = 2.0         # jitter as a fraction of the speed: sprayed speeds stay <= 3 * MAX_SPEED

_world_names = itertools.count()


def _finite(name: str, value: object) -> float:
    try:
        number = float(value) if not isinstance(value, bool) and isinstance(
            value, (int, float, np.integer, np.floating)) else math.nan
    except OverflowError:  # an int beyond float range
        number = math.nan
    if not math.isfinite(number):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return number


def _bounded(name: str, value: object, limit: float) -> float:
    number = _finite(name, value)
    if abs(number) > limit:
        raise ValueError(f"{name} must be a finite number in -{limit:g}..{limit:g}, got {value!r}")
    return number


def _integer(name: str, value: object, low: int, high: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) \
            or int(value) < low or (high is not None and int(value) > high):
        bound = f"{low}..{high}" if high is not None else f">= {low}"
        raise ValueError(f"{name} must be an int {bound}, got {value!r}")
    return int(value)


def resolve_kernels(kernels: object) -> str:
    """The kernel path a Sandbox runs for ``kernels``: ``"auto"`` is ``"compiled"`` when
    numba is importable, else ``"vector"``; ``"compiled"`` without numba raises."""
    if kernels not in KERNELS:
        raise ValueError(f"kernels must be one of {KERNELS}, got {kernels!r}")
    if kernels == "auto":
        return "compiled" if available() else "vector"
    if kernels == "compiled" and not available():
        raise ValueError("kernels='compiled' needs numba (install the 'fast' extra); "
                         "use kernels='auto' to fall back to 'vector' without it")
    return str(kernels)


def _release_world(name: str) -> None:
    if name not in esper.list_worlds():
        return
    if esper.current_world == name:
        esper.switch_world("default")
    esper.delete_world(name)


class Sandbox:
    """A destructible-terrain world; see the module docstring and README."""

    def __init__(self, width: int, height: int, *, seed: int = 0, gravity: float = 980.0,
                 dt: float = 1 / 60, destruction_resolution: int = 2,
                 normal_radius: int = DEFAULT_NORMAL_RADIUS, kernels: str = "auto",
                 max_steps_per_advance: int = 8, debris: str = "ejecta", traversal: str = "corner-safe",
                 materials: MaterialTable | None = None,
                 plugins: Sequence[Plugin] | None = None, integrator: str = "exact", settle: bool = True,
                 normal_window: str = DEFAULT_NORMAL_WINDOW) -> None:
        width, height = check_size(width, height)
        seed = _integer("seed", seed, 0)
        gravity = _bounded("gravity", gravity, MAX_GRAVITY)
        dt = check_dt(dt)
        resolution = _integer("destruction_resolution", destruction_resolution, 1, 8)
        normal_radius = check_radius(normal_radius, "normal_radius")
        kernels = resolve_kernels(kernels)
        max_steps = _integer("max_steps_per_advance", max_steps_per_advance, 1, 10_000)
        if debris not in DEBRIS_MODES:
            raise ValueError(f"debris must be one of {DEBRIS_MODES}, got {debris!r}")
        if traversal not in TRAVERSALS:
            raise ValueError(f"traversal must be one of {TRAVERSALS}, got {traversal!r}")
        if integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {INTEGRATORS}, got {integrator!r}")
        if not isinstance(settle, (bool, np.bool_)):
            raise ValueError(f"settle must be True or False, got {settle!r}")
        if normal_window not in NORMAL_WINDOWS:
            raise ValueError(f"normal_window must be one of {NORMAL_WINDOWS}, got {normal_window!r}")

        self.seed = seed
        self.gravity = gravity
        self.destruction_resolution = resolution
        self.normal_radius = normal_radius
        self.kernels = kernels
        self.debris = debris
        self.traversal = traversal
        self.integrator = integrator
        self.settle_enabled = bool(settle)
        self.normal_window = normal_window
        self.bounce_enabled = True   # scenes without the "bounce" effect turn it off
        self.effects: tuple[str, ...] = ()
        self.scene_name = ""
        self.materials = materials if materials is not None else MaterialTable()
        self.terrain = Terrain(width, height)
        # Settling falls down (+y): a world without downward gravity has nothing to settle.
        self.terrain.track_settle = self.settle_enabled and gravity > 0
        self.pixels = PixelStore()
        self.ledger = Ledger()
        self.clock = FixedClock(dt=dt, max_steps=max_steps)
        self.rng = np.random.Generator(np.random.PCG64(seed))
        self.explosions: list[tuple[float, float, float, float]] = []
        self.contacts: RayHits | None = None
        # Plugins append functions returning bytes that decide the future (their
        # components); state_hash digests them after the core state.
        self.state_parts: list[Callable[[], bytes]] = []
        self._specs: list[SystemSpec] = []
        self._schedule: tuple[SystemSpec, ...] | None = None

        self.world_name = f"sandbox-{next(_world_names)}"
        previous = esper.current_world
        esper.switch_world(self.world_name)
        esper.switch_world(previous)
        self._finalizer = weakref.finalize(self, _release_world, self.world_name)

        if plugins is None:
            from pixel_terrain.engine.physics import physics_plugin
            plugins = (physics_plugin,)
        self.plugins: list[str] = []
        self._applied: list[object] = []
        self.components: dict[str, type] = {}
        try:
            for plugin in plugins:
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

    def use(self, plugin: object) -> None:
        """Apply a plugin: a function ``fn(sandbox)`` or a module with ``register(sandbox)``.

        A plugin registers what it brings -- components (:meth:`register_component`),
        systems (:meth:`add_system`), materials (``sandbox.materials.register``) -- and
        nothing under ``engine/`` needs to change for it.  Each plugin applies once.
        """
        register = getattr(plugin, "register", None) if not callable(plugin) else plugin
        if not callable(register):
            raise ValueError(f"plugins must be functions fn(sandbox) or modules with register(sandbox), "
                             f"got {plugin!r}")
        if any(applied is plugin for applied in self._applied):
            return
        register(self)
        # Recorded once it succeeded, so a plugin that raised can be fixed and applied again.
        self._applied.append(plugin)
        self.plugins.append(f"{getattr(register, '__module__', '?')}."
                            f"{getattr(register, '__qualname__', repr(register))}")

    def register_component(self, kind: type) -> type:
        """Declare a component type a plugin brings (listed in ``sandbox.components``)."""
        if not isinstance(kind, type):
            raise ValueError(f"kind must be a class, got {kind!r}")
        existing = self.components.get(kind.__name__)
        if existing is not None and existing is not kind:
            raise ValueError(f"a different component is already registered as {kind.__name__!r}")
        self.components[kind.__name__] = kind
        return kind

    def add_system(self, fn: SystemFn | SystemSpec) -> None:
        """Register a system (before the first step; the schedule is then fixed)."""
        if self._schedule is not None:
            raise ScheduleError("the schedule is already built; add systems before the first step")
        self._specs.append(spec_of(fn))

    @property
    def schedule(self) -> tuple[SystemSpec, ...]:
        """The systems in run order (built once, on first use)."""
        if self._schedule is None:
            self._schedule = build_schedule(self._specs)
        return self._schedule

    @property
    def systems(self) -> tuple[str, ...]:
        return tuple(spec.name for spec in self.schedule)

    # --------------------------------------------------------------- time
    def step(self, n: int = 1) -> None:
        """Run ``n`` fixed steps of ``dt``."""
        n = _integer("n", n, 0, MAX_STEPS_PER_CALL)
        if self.closed:
            raise RuntimeError("this sandbox is closed")
        schedule = self.schedule
        with self.world():
            for _ in range(n):
                for spec in schedule:
                    spec.fn(self)
                self.clock.steps += 1

    def advance(self, seconds: float) -> int:
        """Feed wall time to the fixed-step accumulator; runs and returns the steps it buys.

        The leftover carries to the next call; at most ``max_steps_per_advance`` steps
        run per call and time beyond that is dropped (``clock.dropped_seconds``).
        """
        if self.closed:
            raise RuntimeError("this sandbox is closed")
        steps = self.clock.plan(seconds)
        self.step(steps)
        return steps

    # ------------------------------------------------------------ editing
    def paint_rect(self, x: int, y: int, w: int, h: int, material: int | str) -> int:
        """Fill a rectangle (clipped to the world) with ``material``; air erases.

        Returns the number of cells that changed from air to solid or back.  Moving
        pixels inside newly solid cells are pushed out (keeping their velocity) to the
        nearest free cell reachable through the painted cells and air -- never to the
        far side of solid that was there before (see ``physics.unbury``).
        """
        x = _integer("x", x, -(1 << 40))
        y = _integer("y", y, -(1 << 40))
        w = _integer("w", w, 1)
        h = _integer("h", h, 1)
        material_id = self.materials.resolve(material)
        terrain = self.terrain
        x0, y0 = max(x, 0), max(y, 0)
        x1, y1 = min(x + w, terrain.width), min(y + h, terrain.height)
        if x0 >= x1 or y0 >= y1:
            return 0
        ys, xs = np.mgrid[y0:y1, x0:x1]
        flat = (xs + ys * terrain.width).reshape(-1).astype(np.int64)
        was_air = terrain.material[flat] == AIR
        was_solid = len(flat) - int(np.count_nonzero(was_air))
        ids = np.full(flat.shape, material_id, dtype=np.uint8)
        terrain.write(flat, ids, self.materials.colour_by_position(ids, flat))
        if material_id == AIR:
            self.ledger.destroyed += was_solid
            return was_solid
        created = len(flat) - was_solid
        self.ledger.created += created
        # The painted cells were air where a moving pixel was: it is pushed out through
        # them, never through solid that was there before (flat is sorted, row-major).
        self._unbury(fresh=flat[was_air])
        return created

    def explode(self, x: float, y: float, radius: float, *,
                debris_speed: float = DEFAULT_DEBRIS_SPEED) -> int:
        """Blast now: carve a disc and launch the debris; returns debris pixels launched."""
        x, y, radius, debris_speed = self._check_blast(x, y, radius, debris_speed)
        from pixel_terrain.engine.physics import blast
        return blast(self, x, y, radius, debris_speed)

    @staticmethod
    def _check_blast(x: float, y: float, radius: float,
                     debris_speed: float) -> tuple[float, float, float, float]:
        x = _bounded("x", x, MAX_COORDINATE)
        y = _bounded("y", y, MAX_COORDINATE)
        radius = _bounded("radius", radius, MAX_RADIUS)
        if radius < 0:
            raise ValueError(f"radius must be in 0..{MAX_RADIUS:g}, got {radius!r}")
        debris_speed = _bounded("debris_speed", debris_speed, MAX_SPEED)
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
        x = _finite("x", x)
        y = _finite("y", y)
        if not (0 <= x < self.terrain.width):
            raise ValueError(f"x must be inside the world, 0 <= x < {self.terrain.width}, got {x!r}")
        if not (0 <= y < self.terrain.height):
            raise ValueError(f"y must be inside the world, 0 <= y < {self.terrain.height}, got {y!r}")
        vx = _bounded("vx", vx, MAX_SPEED)
        vy = _bounded("vy", vy, MAX_SPEED)
        count = _integer("count", count, 0, MAX_SPRAY)
        material_id = self.materials.resolve(material)
        if material_id == AIR:
            raise ValueError("material must be solid to spray, got air")
        spread = _finite("spread", spread)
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
        """A digest of everything that decides the future: same seed and calls, same hash."""
        digest = hashlib.blake2b(digest_size=16)
        header = (self.terrain.width, self.terrain.height, self.gravity, self.clock.dt, self.debris,
                  self.traversal,
                  self.bounce_enabled,
                  self.clock.max_steps, tuple(self.materials),
                  self.destruction_resolution, self.normal_radius, self.integrator, self.settle_enabled,
                  self.normal_window, self.clock.steps,
                  self.clock.leftover, self.ledger.created, self.ledger.destroyed,
                  self.ledger.escaped, tuple(self.explosions))
        digest.update(repr(header).encode())
        digest.update(repr(self.rng.bit_generator.state).encode())
        digest.update(self.terrain.material.tobytes())
        digest.update(self.terrain.colour.tobytes())
        digest.update(self.terrain.loose.tobytes())
        digest.update(np.array(sorted(self.terrain.settle_dirty), dtype=np.int64).tobytes())
        for name, override in self.terrain.property_overrides().items():  # only when allocated
            digest.update(name.encode())
            digest.update(override.tobytes())
        for name, column in self.pixels.snapshot().items():
            digest.update(name.encode())
            digest.update(column.tobytes())
        if self.state_parts and not self.closed:
            with self.world():
                for part in self.state_parts:
                    digest.update(part())
        return digest.hexdigest()

    # ------------------------------------------------------------ files
    def save(self, path: str) -> None:
        """Write everything that decides the future to ``path`` (atomic; see engine.persist)."""
        from pixel_terrain.engine.persist import save
        save(self, path)

    @classmethod
    def load(cls, path: str) -> "Sandbox":
        """The sandbox saved at ``path``: the same ``state_hash``, and it continues identically.

        A truncated, empty or foreign file raises ``ValueError`` and loads nothing.
        """
        from pixel_terrain.engine.persist import load
        return load(path)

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
        from pixel_terrain.engine.worldgen import WorldParams, generate_world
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
        from pixel_terrain.engine.imagemap import read_property_mask  # read and checked before a sandbox exists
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
