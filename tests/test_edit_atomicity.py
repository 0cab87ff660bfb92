"""Editing calls made between steps are atomic: whatever they raise, wherever.

``paint_rect``, ``explode``, ``spray``, ``load_terrain``, ``load_property_mask`` and
``systems.game.spawn_player`` each run as one transaction (the step's own,
``engine.ecs.transaction.run_atomically``).  An exception, a ``KeyboardInterrupt`` or a
``MemoryError`` anywhere inside one leaves the sandbox exactly as before the call: the
same hash, consistent terrain, a balanced census, and the same call made again gives
what it gives in a twin that never failed.  Running out of memory -- while the undo is
set up, in the call, or in the undo itself -- comes out as a ``TransactionMemoryError``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from strategies import KERNEL_PARAMS

from pixel_terrain.components import Intent
from pixel_terrain.engine import Sandbox, StepError
from pixel_terrain.engine import physics
from pixel_terrain.engine.ecs import state
from pixel_terrain.engine.ecs.transaction import TransactionMemoryError
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.engine.world.terrain import Terrain
from pixel_terrain.systems import game
from pixel_terrain.systems.game import FixedController, game_plugin, spawn_player


class Injected(RuntimeError):
    pass


def make_world(kernels: str = "vector", width: int = 96, height: int = 64) -> Sandbox:
    """Terrain with loose deposits, moving and resting pixels, a player: every edit has
    something to change and something to push out."""
    sb = Sandbox(width, height, seed=5, kernels=kernels, plugins=[physics_plugin, game_plugin])
    sb.paint_rect(0, height * 5 // 8, width, height, "dirt")
    sb.paint_rect(width // 3, height // 2, width // 6, height // 8, "rock")
    spawn_player(sb, width // 5, height // 2, FixedController(Intent(aim_x=width, aim_y=height)))
    sb.spray(width / 2, 4, 0, 150, 80, "sand", spread=0.4)
    sb.step(4)  # sand under way, some of it deposited (loose)
    return sb


#: Each editing call, as ``name -> fn(sandbox)``: a paint over moving pixels (they are
#: pushed out), an erase, a blast, a spray into solid, a player spawned inside terrain.
EDITS: dict[str, Callable[[Sandbox], object]] = {
    "paint_rect": lambda sb: sb.paint_rect(40, 6, 16, 8, "rock"),
    "erase": lambda sb: sb.paint_rect(10, 30, 40, 30, "air"),
    "explode": lambda sb: sb.explode(48.0, 44.0, 14.0),
    "spray": lambda sb: sb.spray(30.0, 50.0, 120.0, -200.0, 40, "sand", spread=0.5),
    "spawn_player": lambda sb: spawn_player(sb, 60.0, 45.0),
}


def assert_unchanged(sb: Sandbox, before: str) -> None:
    assert sb.state_hash() == before
    sb.terrain.check_consistency()
    assert sb.census().balanced
    assert not sb.pixels.in_transaction and not sb.terrain.in_transaction


def assert_as_twin(sb: Sandbox, edit: Callable[[Sandbox], object], kernels: str = "vector") -> None:
    """The edit made again, and a step after it, give what they give in a twin."""
    with make_world(kernels) as twin:
        assert edit(sb) == edit(twin)
        assert sb.state_hash() == twin.state_hash()
        sb.step()
        twin.step()
        assert sb.state_hash() == twin.state_hash()


# ------------------------------------------------------------ raised midway
# The last thing each edit does before it returns, made to raise: everything else it
# does has happened by then.
LATE = {"paint_rect": (physics, "unbury"), "erase": (physics, "unbury"), "spray": (physics, "unbury"),
        "explode": (None, "emit"), "spawn_player": (game, "Arsenal")}


def _raise_late(monkeypatch, sb: Sandbox, name: str, error: BaseException) -> None:
    module, attribute = LATE[name]

    def fail(*args, **kwargs):
        raise error

    if attribute == "emit":
        monkeypatch.setattr(type(sb.events), "emit", fail)
    else:
        monkeypatch.setattr(module, attribute, fail)


@pytest.mark.parametrize("name", EDITS)
def test_an_exception_late_in_an_edit_leaves_the_sandbox_unchanged(monkeypatch, name):
    with make_world() as sb:
        before = sb.state_hash()
        _raise_late(monkeypatch, sb, name, Injected("late"))
        with pytest.raises(Injected):
            EDITS[name](sb)
        monkeypatch.undo()
        assert_unchanged(sb, before)
        assert_as_twin(sb, EDITS[name])


@pytest.mark.parametrize("name", EDITS)
def test_an_interrupt_late_in_an_edit_is_undone_and_surfaces_as_keyboard_interrupt(monkeypatch, name):
    with make_world() as sb:
        before = sb.state_hash()
        _raise_late(monkeypatch, sb, name, KeyboardInterrupt())
        with pytest.raises(KeyboardInterrupt):
            EDITS[name](sb)
        monkeypatch.undo()
        assert_unchanged(sb, before)
        assert_as_twin(sb, EDITS[name])


def test_an_edit_inside_a_step_is_undone_with_the_step():
    """Inside a step an edit is no transaction of its own: the step's undo covers it."""
    from pixel_terrain.engine import Phase, system

    @system(phase=Phase.INPUT, writes=("terrain", "pixels", "rng"))
    def paint_then_fail(sb: Sandbox) -> None:
        sb.paint_rect(0, 0, 30, 30, "rock")
        sb.spray(50.0, 5.0, 0.0, 0.0, 10, "sand")
        raise Injected("after the edits")

    def plugin(sb: Sandbox) -> None:
        sb.add_system(paint_then_fail)

    with Sandbox(64, 48, seed=2, kernels="vector", plugins=[physics_plugin, plugin]) as sb:
        before = sb.state_hash()
        with pytest.raises(StepError):
            sb.step()
        assert_unchanged(sb, before)


# ------------------------------------------------------------ out of memory
@pytest.mark.parametrize("name", EDITS)
def test_running_out_of_memory_while_the_undo_is_set_up_refuses_the_edit(monkeypatch, name):
    """The undo's copies are made before anything is written: out of memory while
    making them, the edit is refused with a TransactionMemoryError and nothing changed."""
    with make_world() as sb:
        before = sb.state_hash()

        def no_memory(*args, **kwargs):
            raise MemoryError

        monkeypatch.setattr(state, "WorldSnapshot", no_memory)
        with pytest.raises(TransactionMemoryError, match="refused"):
            EDITS[name](sb)
        monkeypatch.undo()
        assert_unchanged(sb, before)
        assert_as_twin(sb, EDITS[name])


@pytest.mark.parametrize("name", EDITS)
def test_an_interrupt_while_the_undo_is_set_up_leaves_the_sandbox_as_it_was(monkeypatch, name):
    with make_world() as sb:
        before = sb.state_hash()

        def interrupted(*args, **kwargs):
            raise KeyboardInterrupt

        monkeypatch.setattr(state, "WorldSnapshot", interrupted)
        with pytest.raises(KeyboardInterrupt):
            EDITS[name](sb)
        monkeypatch.undo()
        assert_unchanged(sb, before)
        assert_as_twin(sb, EDITS[name])


def _undo_runs_out(monkeypatch) -> list[int]:
    """Make every bookkeeping write outside a transaction (the undo's replay) run out of
    memory; returns a list that counts the failures."""
    failures: list[int] = []
    real_write = Terrain.write

    def write(self, *args, **kwargs):
        if self._journal is None:
            failures.append(1)
            raise MemoryError("the undo's replay ran out")
        return real_write(self, *args, **kwargs)

    monkeypatch.setattr(Terrain, "write", write)
    return failures


@pytest.mark.parametrize("name", ["paint_rect", "erase", "explode"])
def test_running_out_of_memory_in_an_edit_and_again_in_its_undo_leaves_it_undone(monkeypatch, name):
    """A MemoryError late in the edit, and the undo's replay runs out too: the undo puts
    the cells back in place and recounts the books in bands; the caller gets a
    TransactionMemoryError (a MemoryError), never a half-restored sandbox."""
    with make_world() as sb:
        before = sb.state_hash()
        _raise_late(monkeypatch, sb, name, MemoryError("the edit ran out"))
        failures = _undo_runs_out(monkeypatch)
        with pytest.raises(TransactionMemoryError) as raised:
            EDITS[name](sb)
        assert isinstance(raised.value, MemoryError)
        assert failures, "the undo's replay was made to run out"
        monkeypatch.undo()
        assert_unchanged(sb, before)
        assert_as_twin(sb, EDITS[name])


def test_a_step_whose_undo_runs_out_of_memory_is_still_undone_exactly(monkeypatch):
    """A queued blast carves, a later system runs out of memory, and so does the undo's
    replay: the step is undone exactly and a StepError (cause: the MemoryError) comes out,
    not a bare MemoryError from the undo."""
    from pixel_terrain.engine import Phase, system

    @system(phase=Phase.RENDER)
    def out_of_memory(sb: Sandbox) -> None:
        if sb.clock.steps == 5:
            raise MemoryError("a system ran out")

    def plugin(sb: Sandbox) -> None:
        sb.add_system(out_of_memory)

    with Sandbox(96, 64, seed=5, kernels="vector", plugins=[physics_plugin, plugin]) as sb, \
            Sandbox(96, 64, seed=5, kernels="vector", plugins=[physics_plugin]) as twin:
        for world in (sb, twin):
            world.paint_rect(0, 30, 96, 34, "dirt")
            world.spray(40, 5, 0, 100, 50, "sand")
            world.step(5)
            world.queue_explosion(48, 40, 15)
        before = sb.state_hash()
        failures = _undo_runs_out(monkeypatch)
        with pytest.raises(StepError) as raised:
            sb.step()
        assert isinstance(raised.value.__cause__, MemoryError)
        assert failures
        monkeypatch.undo()
        assert_unchanged(sb, before)
        assert sb.resource("explosions") == twin.resource("explosions")


def test_the_pixel_undo_allocates_nothing():
    """The pixel store's rollback swaps buffers back (no copy, no growth): here a column
    written before the store grew is restored shorter than the others, and stays so."""
    import tracemalloc
    with make_world() as sb:
        sb.pixels.begin()
        sb.pixels.column("vx")[:] = 1.0
        sb.pixels.add(np.zeros(50_000), np.zeros(50_000), np.zeros(50_000), np.zeros(50_000), 2, 0, 1)
        tracemalloc.start()
        try:
            sb.pixels.rollback()
            _, peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
        assert peak < 4096
        assert sb.pixels.capacity < 50_000 and len(sb.pixels.vx) == len(sb.pixels.x)
        sb.pixels.add(np.zeros(50_000), np.zeros(50_000), np.zeros(50_000), np.zeros(50_000), 2, 0, 1)
        assert len(sb.pixels.vx) == len(sb.pixels.mass) == len(sb.pixels)  # the next growth evens them out


@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
def test_a_paint_over_the_whole_world_journals_only_what_was_solid(kernels):
    """Inside a transaction a paint journals the solid cells of its rectangle (not one
    index per cell), so an erase of a mostly empty world costs the undo little."""
    with Sandbox(512, 512, seed=1, kernels=kernels) as sb:
        sb.paint_rect(0, 480, 512, 32, "dirt")
        sb.terrain.begin()
        sb.terrain.fill_rect(0, 0, 512, 512, 0, sb.materials)
        journaled = sum(entry.cells.nbytes + entry.colour.nbytes + entry.material.nbytes + entry.loose.nbytes
                        for entry in sb.terrain._journal)
        assert journaled <= 512 * 32 * 14
        sb.terrain.rollback()
        assert sb.terrain.solid_count() == 512 * 32
        sb.terrain.check_consistency()


# ------------------------------------------------------------ timer interrupts
def _interrupt_edits(kernels: str, name: str, tries: int) -> tuple[list[int], int, int]:
    """``tries`` timer interrupts at random moments of one edit, each on a fresh world:
    each leaves the world as before the edit or as after it (consistent, balanced), and
    from there the edit (if undone) and a step give what they give untouched."""
    import threading
    import time
    import _thread
    edit = EDITS[name]
    durations = []
    for _ in range(3):  # (the first call fills caches: the median is the edit's time)
        with make_world(kernels) as sb:
            start = time.perf_counter()
            edit(sb)
            durations.append(time.perf_counter() - start)
    duration = max(sorted(durations)[1], 1e-4)
    with make_world(kernels) as sb:
        before = sb.state_hash()
        edit(sb)
        after = sb.state_hash()
        sb.step()
        after_step = sb.state_hash()
    rng = np.random.default_rng(len(name) + len(kernels))
    inexact, interrupted, undone = [], 0, 0
    for attempt in range(tries):
        with make_world(kernels) as sb:
            timer = threading.Timer(float(rng.uniform(0.0, 1.3 * duration)), _thread.interrupt_main)
            try:
                timer.start()  # (a short delay lands in here)
                edit(sb)
                timer.join()  # the interrupt may land here, after the edit
                time.sleep(0.002)
            except KeyboardInterrupt:
                interrupted += 1
            timer.join()
            try:
                sb.terrain.check_consistency()
                state = sb.state_hash()
                exact = state in (before, after) and sb.census().balanced and not sb.pixels.in_transaction
                if exact and state == before:
                    undone += 1
                    edit(sb)  # undone: the edit runs again, as it would have
                    exact = sb.state_hash() == after
                if exact:
                    sb.step()
                    exact = sb.state_hash() == after_step
            except AssertionError:
                exact = False
            if not exact:
                inexact.append(attempt)
    return inexact, interrupted, undone


TIMED_EDITS = ("explode", "spray", "paint_rect")


@pytest.mark.parametrize("name", TIMED_EDITS)
@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
def test_a_timer_interrupt_in_an_edit_undoes_it_or_it_stands(kernels, name):
    inexact, interrupted, undone = _interrupt_edits(kernels, name, 20)
    assert inexact == []
    assert interrupted >= 10  # (every interrupt surfaces as KeyboardInterrupt: the edit's own or later)


@pytest.mark.slow
@pytest.mark.parametrize("name", TIMED_EDITS)
@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
def test_hundreds_of_timer_interrupts_in_an_edit_each_undo_it_or_it_stands(kernels, name):
    inexact, interrupted, undone = _interrupt_edits(kernels, name, 300)
    assert inexact == [], f"{len(inexact)} inexact of 300 ({undone} interrupts undid the edit)"
    assert interrupted >= 150
    # How many land where the edit is undone rather than held to its end is the machine's
    # timing (1 to 20 of 300 on a loaded 2-core machine), so it is not asserted here; that
    # an interrupt inside an edit undoes it exactly is pinned without timers by
    # test_an_interrupt_late_in_an_edit_is_undone_and_surfaces_as_keyboard_interrupt.


# ------------------------------------------------------------ the material table
@pytest.mark.parametrize("error", [Injected("a column write failed"), KeyboardInterrupt()])
def test_a_material_added_between_steps_is_added_wholly_or_not_at_all(error):
    """``materials.add`` writes a row into the name and id maps and seven property columns:
    interrupted partway it leaves none of them (so no half-registered material)."""
    with make_world() as sb:
        before, rows = sb.state_hash(), sb.materials.snapshot()
        columns = sb.materials.repose_reach_column

        class Failing(np.ndarray):
            def __setitem__(self, key, value):
                raise error

        sb.materials.repose_reach_column = columns.view(Failing)  # the last column written
        with pytest.raises(type(error)):
            sb.materials.add("glass", (200, 230, 255), strength=0.5, repose=40.0)
        sb.materials.repose_reach_column = columns
        assert "glass" not in sb.materials and sb.materials.snapshot() == rows
        would_be = next(i for i in range(1, 256) if i not in sb.materials.ids())
        assert sb.materials.strength_column[would_be] == 0.0  # no stray property either
        assert_unchanged(sb, before)
        glass = sb.materials.add("glass", (200, 230, 255), strength=0.5, repose=40.0)
        assert sb.materials.repose_reach_column[glass.id] == glass.repose_steps[1]


# ------------------------------------------------------------ applying a plugin
def _busy_plugin(sb: Sandbox) -> None:
    """A plugin that touches a little of everything: a material, a resource, a system,
    terrain, pixels and an entity."""
    from pixel_terrain.engine import Phase, system

    @system(phase=Phase.INPUT, name="busy_tick", writes=("busy",))
    def tick(sb: Sandbox) -> None:
        sb.resource("busy").append(sb.clock.steps)

    sb.materials.add("busy_glass", (200, 230, 255), strength=0.5)
    sb.add_resource("busy", [])
    sb.add_system(tick)
    sb.paint_rect(5, 5, 10, 10, "busy_glass")
    sb.spray(50.0, 5.0, 10.0, 0.0, 5, "sand")
    spawn_player(sb, 70.0, 20.0)


def unstepped_world() -> Sandbox:
    """A world not yet stepped (systems may still be added), with terrain, pixels, a player."""
    sb = Sandbox(96, 64, seed=5, kernels="vector", plugins=[physics_plugin, game_plugin])
    sb.paint_rect(0, 40, 96, 24, "dirt")
    sb.spray(48.0, 4.0, 0.0, 150.0, 30, "sand", spread=0.4)
    spawn_player(sb, 20.0, 30.0)
    return sb


def test_an_exception_at_any_line_of_applying_a_plugin_leaves_nothing_of_it():
    """Raised at every executed line of ``use`` applying a plugin (its registrations, its
    edits and the recording of it as applied), the plugin leaves nothing behind, and
    applied again it gives what it gives in a twin."""
    import sys

    from test_exception_injection import Injected as LineInjected
    from test_exception_injection import _EditTrap

    apply_code = next(c for c in Sandbox.use.__code__.co_consts if getattr(c, "co_name", "") == "apply")

    class UseTrap(_EditTrap):
        def __init__(self, at=None):
            self.codes, self.at, self.count = {apply_code}, at, 0

    def traced(sb, trap):
        sys.settrace(trap)
        try:
            sb.use(_busy_plugin)
        finally:
            sys.settrace(None)

    with unstepped_world() as sb:
        traced(sb, UseTrap())  # warm
    with unstepped_world() as sb:
        before = sb.state_hash()
        counter = UseTrap()
        traced(sb, counter)
        after, systems = sb.state_hash(), sb.systems
    inexact, raised = [], 0
    for at in sorted(set(np.linspace(1, counter.count, 60).astype(int).tolist())):
        with unstepped_world() as sb:
            try:
                traced(sb, UseTrap(at))
            except LineInjected:
                raised += 1
            except BaseException as error:  # pragma: no cover - reported below
                inexact.append((at, repr(error)))
                continue
            else:
                continue
            if sb.state_hash() != before or "busy" in sb.resources or "busy_glass" in sb.materials \
                    or not sb.census().balanced or sb.pixels.in_transaction:
                inexact.append((at, "not undone"))
                continue
            sb.use(_busy_plugin)
            if sb.state_hash() != after or sb.systems != systems:
                inexact.append((at, "applied again differs"))
    assert inexact == []
    assert raised > 40
