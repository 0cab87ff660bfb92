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
import itertools
import math
import weakref
from typing import TYPE_CHECKING, Any, Callable, Iterator, Mapping, Sequence

import esper
import numpy as np

from pixel_terrain.engine.kernels.carve import DEFAULT_DEBRIS_SPEED
from pixel_terrain.engine.limits import (MAX_COORDINATE, MAX_GRAVITY, MAX_RADIUS, MAX_SPEED, MAX_SPRAY, MAX_SPREAD,
                                          MAX_STEPS_PER_CALL, bounded, finite, integer)
from pixel_terrain.engine.world.clock import FixedClock, check_dt
from pixel_terrain.engine.kernels.compiled import available, compiled
from pixel_terrain.engine.ecs import state
from pixel_terrain.engine.ecs.events import EXPLOSION, EventCodec, EventQueue
from pixel_terrain.engine.ecs.host import PluginHost
from pixel_terrain.engine.world.ledger import Census, Ledger
from pixel_terrain.engine.world.materials import AIR, MaterialTable
from pixel_terrain.engine.kernels.normals import DEFAULT_NORMAL_RADIUS, DEFAULT_NORMAL_WINDOW, NORMAL_WINDOWS, check_radius
from pixel_terrain.engine.world.pixels import PixelStore
from pixel_terrain.engine.kernels.raycast import RayHits
from pixel_terrain.engine.ecs.resources import FunctionCodec, plain_data
from pixel_terrain.engine.world.terrain import Terrain, account_written_scalar, check_size, summed_area_rows_scalar
from pixel_terrain.engine.ecs.transaction import StepError

if TYPE_CHECKING:
    from pixel_terrain.engine.world.worldgen import WorldParams

Plugin = Callable[["Sandbox"], None]  # or a module with a `register(sandbox)` function
KERNELS = ("auto", "compiled", "vector", "scalar")
DEBRIS_MODES = ("ejecta", "radial")
TRAVERSALS = ("corner-safe", "bresenham")
INTEGRATORS = ("exact", "euler")
_world_names = itertools.count()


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


class Sandbox(PluginHost):
    """A destructible-terrain world; see the module docstring and README."""

    def __init__(self, width: int, height: int, *, seed: int = 0, gravity: float = 980.0,
                 dt: float = 1 / 60, destruction_resolution: int = 1,
                 normal_radius: int = DEFAULT_NORMAL_RADIUS, kernels: str = "auto",
                 max_steps_per_advance: int = 8, debris: str = "ejecta", traversal: str = "corner-safe",
                 materials: MaterialTable | None = None,
                 plugins: Sequence[Plugin] | None = None, integrator: str = "exact", settle: bool = True,
                 normal_window: str = DEFAULT_NORMAL_WINDOW, bounce: bool = True) -> None:
        width, height = check_size(width, height)
        seed = integer("seed", seed, 0)
        gravity = bounded("gravity", gravity, MAX_GRAVITY)
        dt = check_dt(dt)
        resolution = integer("destruction_resolution", destruction_resolution, 1, 8)
        normal_radius = check_radius(normal_radius, "normal_radius")
        kernels = resolve_kernels(kernels)
        max_steps = integer("max_steps_per_advance", max_steps_per_advance, 1, 10_000)
        if debris not in DEBRIS_MODES:
            raise ValueError(f"debris must be one of {DEBRIS_MODES}, got {debris!r}")
        if traversal not in TRAVERSALS:
            raise ValueError(f"traversal must be one of {TRAVERSALS}, got {traversal!r}")
        if integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {INTEGRATORS}, got {integrator!r}")
        for option, value in (("settle", settle), ("bounce", bounce)):
            if not isinstance(value, (bool, np.bool_)):
                raise ValueError(f"{option} must be True or False, got {value!r}")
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
        self.bounce_enabled = bool(bounce)  # False: every hit sticks (a scene without the "bounce" effect)
        self.materials = materials if materials is not None else MaterialTable()
        self.terrain = Terrain(width, height)
        # Settling falls down (+y): a world without downward gravity has nothing to settle.
        self.terrain.track_settle = self.settle_enabled and gravity > 0
        if kernels == "compiled":
            self.terrain.accounting = compiled(account_written_scalar)
            self.terrain.summed_area_rows = compiled(summed_area_rows_scalar)
        self.pixels = PixelStore()
        self.ledger = Ledger()
        self.clock = FixedClock(dt=dt, max_steps=max_steps)
        self.rng = np.random.Generator(np.random.PCG64(seed))
        self.contacts: RayHits | None = None
        self._init_host()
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
                checkpoint = state.Checkpoint(self)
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
        self._resources["explosions"].value.append(self._check_blast(x, y, radius, debris_speed))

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
        return state.state_hash(self)

    def entity_records(self, *, ranked: bool = False, strict: bool = False) -> list[list[Any]]:
        """Every entity with its saved components: ``[id, [[kind, {field: value}], ...]]``.

        Components registered with ``saved=False`` are left out.  With ``ranked``,
        entity ids -- the entity's own and those in fields marked ``ENTITY_REF`` -- are
        replaced by the entity's rank in id order (-1 for a dead one): what the hash sees.
        With ``strict`` (saving), an unregistered component or a field that is not plain
        data is a ``ValueError``; otherwise such values are described by ``repr``.
        """
        return state.entity_records(self, ranked=ranked, strict=strict)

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
