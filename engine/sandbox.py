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

import itertools
import weakref
from collections.abc import Callable, Sequence

import esper
import numpy as np

from pixel_terrain.engine.kernels.carve import DEFAULT_DEBRIS_SPEED
from pixel_terrain.engine.kernels.settle import DEFAULT_SETTLE_RATE, check_settle_rate
from pixel_terrain.engine.limits import (MAX_GRAVITY, MAX_SPEED, MAX_SPRAY, MAX_SPREAD,
                                          MAX_STEPS_PER_CALL, bounded, finite, flag, integer, one_of)
from pixel_terrain.engine.world.clock import FixedClock, check_dt
from pixel_terrain.engine.kernels.paths import KERNELS, Kernels, kernels_for, resolve_kernels  # noqa: F401 (re-exported)
from pixel_terrain.engine.ecs.events import EXPLOSION, EventCodec, EventQueue
from pixel_terrain.engine.ecs.host import PluginHost
from pixel_terrain.engine.ecs.state import StateRecords
from pixel_terrain.engine.io.worlds import WorldFiles
from pixel_terrain.engine.world.ledger import Census, Ledger
from pixel_terrain.engine.world.materials import AIR, MaterialTable
from pixel_terrain.engine.kernels.normals import (DEFAULT_NORMAL_RADIUS, DEFAULT_NORMAL_WINDOW, NORMAL_WINDOWS,
                                                  check_radius)
from pixel_terrain.engine.world.pixels import PixelStore
from pixel_terrain.engine.kernels.raycast import RayHits
from pixel_terrain.engine.world.edits import Blast, blast_codec, check_blast, fresh_cells, spray_velocities
from pixel_terrain.engine.world.terrain import Terrain, check_size
from pixel_terrain.engine.ecs.schedule import SystemSpec
from pixel_terrain.engine.ecs.queries import ESPER_WORLD_LOCK, WorldBlock
from pixel_terrain.engine.ecs.transaction import StepError, atomic, run_atomically

Plugin = Callable[["Sandbox"], None]  # or a module with a `register(sandbox)` function
DEBRIS_MODES = ("ejecta", "radial")
CRATER_RULES = ("hardness", "chance")
TRAVERSALS = ("corner-safe", "bresenham")
INTEGRATORS = ("exact", "euler")
CONTACT_RULES = ("impact", "cell")
_world_names = itertools.count()


def _release_world(name: str) -> None:
    with ESPER_WORLD_LOCK:
        if name not in esper.list_worlds():
            return
        if esper.current_world == name:
            esper.switch_world("default")
        esper.delete_world(name)


class Sandbox(PluginHost, StateRecords, WorldFiles):
    """A destructible-terrain world; see the module docstring and README.

    Plugins, registries and the schedule: ``engine.ecs.host.PluginHost``; the hash and
    entity records: ``engine.ecs.state.StateRecords``; files and generated worlds:
    ``engine.io.worlds.WorldFiles``.

    ``plugins``: omitted, the world gets the core physics (``physics_plugin``); an
    empty list is a bare world (no system at all).  Plugins that register no core
    physics system -- ``plugins=[ice]`` -- get the core physics applied after them
    (so pixels fall and queued blasts carve), unless one of them declares
    ``replaces_physics = True`` (it picks the core systems itself, as a scene does).
    """

    def __init__(self, width: int, height: int, *, seed: int = 0, gravity: float = 980.0,
                 dt: float = 1 / 60, destruction_resolution: int = 1,
                 normal_radius: int = DEFAULT_NORMAL_RADIUS, kernels: str = "auto",
                 max_steps_per_advance: int = 8, debris: str = "ejecta", crater: str = "hardness",
                 traversal: str = "corner-safe", contact: str = "impact",
                 materials: MaterialTable | None = None,
                 plugins: Sequence[Plugin] | None = None, integrator: str = "exact", settle: bool = True,
                 settle_rate: float = DEFAULT_SETTLE_RATE, normal_window: str = DEFAULT_NORMAL_WINDOW,
                 bounce: bool = True) -> None:
        width, height = check_size(width, height)
        seed = integer("seed", seed, 0)
        gravity = bounded("gravity", gravity, MAX_GRAVITY)
        dt = check_dt(dt)
        resolution = integer("destruction_resolution", destruction_resolution, 1, 8)
        normal_radius = check_radius(normal_radius, "normal_radius")
        for option, value, choices in (("kernels", kernels, KERNELS), ("debris", debris, DEBRIS_MODES),
                                       ("crater", crater, CRATER_RULES), ("traversal", traversal, TRAVERSALS),
                                       ("integrator", integrator, INTEGRATORS), ("contact", contact, CONTACT_RULES),
                                       ("normal_window", normal_window, NORMAL_WINDOWS)):
            one_of(option, value, choices)
        chosen_kernels = kernels_for(kernels)
        max_steps = integer("max_steps_per_advance", max_steps_per_advance, 1, 10_000)
        settle, bounce = flag("settle", settle), flag("bounce", bounce)
        settle_rate = check_settle_rate(settle_rate)
        if materials is not None and not isinstance(materials, MaterialTable):
            raise ValueError(f"materials must be None or a MaterialTable, got {materials!r}")
        if plugins is not None and not isinstance(plugins, (list, tuple)):
            raise ValueError(f"plugins must be None or a list or tuple of plugins, got {plugins!r}")

        self.seed = seed
        self.gravity = gravity
        self.destruction_resolution = resolution
        self.normal_radius = normal_radius
        self.kernels: Kernels = chosen_kernels
        self.debris = debris
        self.crater = crater
        self.traversal = traversal
        self.integrator = integrator
        self.contact = contact  # "impact": bounces at the time of impact (engine.physics); "cell": the seed's
        self.settle_enabled = bool(settle)
        self.settle_rate = settle_rate
        self.normal_window = normal_window
        self.bounce_enabled = bool(bounce)  # False: every hit sticks (a scene without the "bounce" effect)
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
        self._init_host()
        # The core's own resources: blasts waiting for the explode phase, and events.
        blasts: list[Blast] = []
        self.add_resource("explosions", blasts, codec=blast_codec(blasts))
        events = EventQueue()
        events.declare(EXPLOSION)
        self.add_resource("event_queue", events, codec=EventCodec(events))

        self.world_name = f"sandbox-{next(_world_names)}"
        with ESPER_WORLD_LOCK:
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
            if plugins and not self._schedules_physics():
                # Plugins that bring a material or a weapon do not make pixels fall:
                # the core physics comes with them unless one of them chose the physics.
                from pixel_terrain.engine.physics import physics_plugin
                self.use(physics_plugin)
        except BaseException:
            self.close()  # a plugin that fails leaves no esper world behind
            raise

    def _schedules_physics(self) -> bool:
        """Whether a core physics system is registered, or a plugin declared
        ``replaces_physics = True`` (it picks the core systems itself, like a scene)."""
        from pixel_terrain.engine.physics import PHYSICS_SYSTEMS
        core = {id(fn) for fn in PHYSICS_SYSTEMS}
        return (any(id(spec.fn) in core for spec in self._specs)
                or any(getattr(p, "replaces_physics", False) for p in self._applied))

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

    def world(self) -> WorldBlock:
        """Make this sandbox's esper world current for a ``with`` block (restored after).

        esper keeps one current world per process, so the block holds a process-wide
        lock: sandboxes used from different threads take turns (each runs its own
        entities), and one thread's nested blocks go on as before.
        """
        if self.closed:
            raise RuntimeError("this sandbox is closed")
        return WorldBlock(self.world_name)

    # ------------------------------------------------------------ systems
    @property
    def dt(self) -> float:
        return self.clock.dt

    # --------------------------------------------------------------- time
    def step(self, n: int = 1) -> None:
        """Run ``n`` fixed steps of ``dt``.

        Each step is a transaction (``engine.ecs.transaction.run_atomically``): if a
        system raises, that step is undone (the sandbox is exactly as before it, same
        ``state_hash``) and :class:`engine.ecs.transaction.StepError` names the system,
        the original error chained as its cause.  Steps of this call that completed stand.
        """
        n = integer("n", n, 0, MAX_STEPS_PER_CALL)
        if self.closed:
            raise RuntimeError("this sandbox is closed")
        schedule = self.step_plan  # the schedule, its core motion systems fused when they may be
        running: list[SystemSpec] = []

        def one_step() -> None:
            self.events.start_step(self.clock.steps)
            for spec in schedule:
                running[:] = (spec,)
                spec.fn(self)
            self.clock.steps += 1

        def wrap(error: Exception) -> Exception | None:
            return StepError(running[0], self.clock.steps, error) if running else None

        with self.world():
            for _ in range(n):
                running.clear()
                run_atomically(self, one_step, what="the step", wrap=wrap)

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
    @atomic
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
        fresh = fresh_cells(self.pixels, terrain, x0, y0, x1, y1) if material_id != AIR else None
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

    @atomic
    def explode(self, x: float, y: float, radius: float, *,
                debris_speed: float = DEFAULT_DEBRIS_SPEED) -> int:
        """Blast now: carve a crater and launch its debris (``crater`` and ``debris`` options,
        rules in ``engine.kernels.carve``); returns the moving pixels added (debris, what fell)."""
        x, y, radius, debris_speed = check_blast(x, y, radius, debris_speed)
        from pixel_terrain.engine.physics import blast
        return blast(self, x, y, radius, debris_speed)

    @atomic
    def queue_explosion(self, x: float, y: float, radius: float, *,
                        debris_speed: float = DEFAULT_DEBRIS_SPEED) -> None:
        """Blast during the next step's explode phase (what bullets do)."""
        self.resource("explosions").append(check_blast(x, y, radius, debris_speed))

    @atomic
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
        velocities = spray_velocities(self.rng, vx, vy, spread, count)
        colours = self.materials.pick_colours(material_id, count, self.rng)
        first_new = len(self.pixels)
        self.pixels.add(np.full(count, x), np.full(count, y), *velocities,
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

    def __repr__(self) -> str:
        c = self.census()
        return (f"Sandbox({self.terrain.width}x{self.terrain.height}, step {self.clock.steps}, "
                f"static={c.static}, dynamic={c.dynamic})")

    # ------------------------------------------------------------ worlds
    @atomic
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
