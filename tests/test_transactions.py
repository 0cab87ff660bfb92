"""Transactional steps: a system that raises mid-step leaves the sandbox as it was.

A failing system is registered in each phase; before it raises it changes everything
a system can reach (moving pixels, terrain cells and overrides, the ledger, the random
generator, the explosion queue, esper entities and components, a sandbox attribute).
The step must come out as a ``StepError`` naming the system with the original error
chained, the state hash must be the one before the step, and the next good step must
continue exactly as a twin sandbox that never failed (entity ids included).
"""

from __future__ import annotations

import math

import esper
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from strategies import KERNEL_PARAMS, KERNEL_PARAMS_SCALAR_SLOW, KERNELS

from pixel_terrain.components import Arsenal, Bullet, Intent, Position, Velocity
from pixel_terrain.engine import Phase, Sandbox, StepError, system
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.systems.emitters import Emitter, emitters_plugin, events_plugin
from pixel_terrain.systems.game import FixedController, entities_with, game_plugin, spawn_player

PHASES = [Phase.INPUT, Phase.INTEGRATE, Phase.COLLIDE, Phase.RESPOND, Phase.EXPLODE]


def _world_listing(sb: Sandbox) -> list[tuple[int, list[str]]]:
    """Every entity in esper's iteration order with its components' reprs, in order."""
    with sb.world():
        return [(entity, [repr(c) for c in esper.components_for_entity(entity)])
                for entity in esper.get_entities()]


class Boom(RuntimeError):
    pass


def _vandal(sb: Sandbox) -> None:
    """Change everything within reach, then raise (the test's failing system)."""
    if not sb.vandal_armed and sb.clock.steps != getattr(sb, "fail_at", None):
        return
    pixels = sb.pixels
    if len(pixels):
        pixels.column("x")[:] += 1.5
        pixels.column("mass")[0] += 3
        pixels.keep(np.arange(len(pixels)) % 2 == 0)
    pixels.clear()
    sb.spray(10, 10, 50, 0, 7, "sand")
    sb.terrain.write(np.arange(0, 400, 3), 1, 0xFF00FF00)
    sb.terrain.override_cells(np.arange(120 * 60, 120 * 61), bounciness=0.25)
    sb.ledger.created += 11
    sb.rng.random(5)
    sb.resource("explosions").append((5.0, 5.0, 3.0, 100.0))
    sb.resource("bullet_hits").append((1, 1))
    for _entity, (position,) in entities_with(sb, Position):
        position.x += 2
    for entity, (arsenal,) in entities_with(sb, Arsenal):
        arsenal.weapons.append(999)  # a container inside a component
        esper.remove_component(entity, Velocity)
    for entity, _ in entities_with(sb, Bullet):
        esper.delete_entity(entity, immediate=True)
    esper.create_entity(Position(1, 1), Emitter(3, 3))
    raise Boom("vandal strikes")


def _make(phase: Phase, kernels: str = "vector") -> Sandbox:
    failing = system(phase=phase, name="vandal")(_vandal)

    def vandal_plugin(sb: Sandbox) -> None:
        sb.vandal_armed = False
        sb.add_system(failing)

    sb = Sandbox(120, 80, seed=3, kernels=kernels, plugins=[physics_plugin, game_plugin, emitters_plugin, events_plugin,
                                            vandal_plugin])
    sb.paint_rect(0, 60, 120, 20, "dirt")
    sb.terrain.override_cells(np.arange(120 * 62, 120 * 63), stickiness=5.0)
    spawn_player(sb, 30, 40, FixedController(Intent(aim_x=100, aim_y=70, fire=True, spray=True)))
    with sb.world():
        esper.create_entity(Emitter(50, 5, 10, 2, rate=300, material="rock"))
    sb.step(12)  # bullets, sprayed and emitted pixels in flight, a crater or two
    return sb


@pytest.mark.parametrize("kernels", KERNEL_PARAMS_SCALAR_SLOW)
@pytest.mark.parametrize("phase", PHASES, ids=[p.name for p in PHASES])
def test_a_system_failing_in_each_phase_leaves_the_sandbox_as_before_the_step(phase, kernels):
    with _make(phase, kernels) as sb, _make(phase, kernels) as twin:
        assert sb.state_hash() == twin.state_hash()
        assert len(sb.pixels) and entities_with(sb, Bullet)
        before = sb.state_hash()
        census = sb.census()
        steps = sb.clock.steps
        world = _world_listing(sb)
        sb.vandal_armed = True
        with pytest.raises(StepError, match=r"system 'vandal' \(" + phase.name + r" phase\) failed in step 12") \
                as raised:
            sb.step()
        error = raised.value
        assert (error.system, error.phase, error.step) == ("vandal", phase.name, 12)
        assert isinstance(error.__cause__, Boom)
        assert sb.state_hash() == before
        assert sb.census() == census and sb.census().balanced
        assert sb.clock.steps == steps
        assert _world_listing(sb) == world  # same entities, components, values and order
        sb.terrain.check_consistency()
        # A retry fails the same way and changes nothing either (no pixel moves twice).
        with pytest.raises(StepError):
            sb.step()
        assert sb.state_hash() == before
        sb.vandal_armed = False
        for _ in range(20):
            sb.step()
            twin.step()
            assert sb.state_hash() == twin.state_hash()
        assert [e for e, _ in entities_with(sb, Position)] == [e for e, _ in entities_with(twin, Position)]


def test_a_failure_after_completed_steps_keeps_them_and_undoes_only_its_own():
    with _make(Phase.RESPOND) as sb, _make(Phase.RESPOND) as twin:
        sb.fail_at = 14
        with pytest.raises(StepError, match="failed in step 14"):
            sb.step(5)
        twin.step(2)
        assert sb.clock.steps == 14
        assert sb.state_hash() == twin.state_hash()


def test_advance_whose_first_step_fails_spends_no_time():
    with _make(Phase.INTEGRATE) as sb:
        sb.advance(0.004)
        before = sb.state_hash()
        sb.vandal_armed = True
        with pytest.raises(StepError):
            sb.advance(0.05)
        assert sb.state_hash() == before
        assert sb.clock.leftover == pytest.approx(0.004)


def test_keyboard_interrupt_mid_step_is_undone_and_passed_on_unwrapped():
    def interrupt(sb: Sandbox) -> None:
        if sb.interrupt:
            sb.pixels.column("y")[:] = -5.0
            raise KeyboardInterrupt

    def plugin(sb: Sandbox) -> None:
        sb.interrupt = False
        sb.add_system(system(phase=Phase.RESPOND, name="interrupt")(interrupt))

    with Sandbox(40, 30, seed=1, plugins=[physics_plugin, plugin]) as sb:
        sb.spray(5, 5, 100, 0, 20, "sand")
        sb.step()
        before = sb.state_hash()
        sb.interrupt = True
        with pytest.raises(KeyboardInterrupt):
            sb.step()
        assert sb.state_hash() == before


@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
def test_rolled_back_pixel_store_has_its_rows_and_grows_again(kernels):
    """Copy-on-write and spare buffers: a rollback after the store grew past its capacity."""
    def grow(sb: Sandbox) -> None:
        if sb.grow:
            sb.spray(20, 5, 0, 0, 5000, "sand")  # beyond the initial 1024 rows
            sb.pixels.column("vx")[:] = 7.0
            raise ValueError("after growing")

    def plugin(sb: Sandbox) -> None:
        sb.grow = False
        sb.add_system(system(phase=Phase.RESPOND, name="grow", after=("stick_or_bounce",),
                             writes=("pixels",))(grow))

    with Sandbox(40, 30, seed=1, kernels=kernels, plugins=[physics_plugin, plugin]) as sb:
        sb.spray(5, 5, 100, -50, 300, "sand", 0.5)
        for _ in range(3):
            sb.step()
        before, rows = sb.state_hash(), sb.pixels.snapshot()
        sb.grow = True
        with pytest.raises(StepError, match="ValueError: after growing"):
            sb.step()
        assert sb.state_hash() == before
        for name, column in sb.pixels.snapshot().items():
            assert np.array_equal(column, rows[name]), name
        sb.grow = False
        sb.spray(5, 5, 0, 0, 3000, "sand")
        sb.step(5)
        assert sb.census().balanced
        assert all(math.isfinite(v) for v in sb.pixels.x)


def test_a_step_inside_a_step_is_refused_not_silently_nested():
    def nested(sb: Sandbox) -> None:
        if sb.nest:
            sb.step()

    def plugin(sb: Sandbox) -> None:
        sb.nest = False
        sb.add_system(system(phase=Phase.INPUT, name="nested")(nested))

    with Sandbox(40, 30, seed=1, plugins=[physics_plugin, plugin]) as sb:
        sb.spray(5, 5, 100, 0, 20, "sand")
        sb.step()
        before = sb.state_hash()
        sb.nest = True
        with pytest.raises(StepError, match="already in a transaction"):
            sb.step()
        assert sb.state_hash() == before
        sb.nest = False
        sb.step()


@pytest.mark.slow
@settings(max_examples=12, deadline=None)
@given(phase=st.sampled_from(PHASES), fail_after=st.integers(0, 4), extra=st.integers(0, 3),
       kernels=st.sampled_from(KERNELS))
def test_any_failing_step_is_undone_and_the_run_continues_as_if_it_never_happened(phase, fail_after, extra,
                                                                                  kernels):
    with _make(phase, kernels) as sb, _make(phase, kernels) as twin:
        sb.fail_at = 12 + fail_after
        with pytest.raises(StepError):
            sb.step(fail_after + 1 + extra)
        assert sb.clock.steps == 12 + fail_after
        twin.step(fail_after)
        assert sb.state_hash() == twin.state_hash()
        sb.fail_at = None
        sb.step(extra + 2)
        twin.step(extra + 2)
        assert sb.state_hash() == twin.state_hash() and sb.census().balanced
        sb.terrain.check_consistency()


@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
def test_a_failed_step_puts_back_the_cells_and_colours_a_blast_carved(kernels):
    """The twin carve writes air in place and tells the terrain afterwards
    (``Terrain.record_written``); the undo journal must still hold each carved cell's
    material *and colour*, on every kernel path."""
    @system(phase=Phase.EXPLODE, name="after_blast", after=("detonation", "settle"), reads=("terrain",))
    def after_blast(sb: Sandbox) -> None:
        if sb.resource("fail_now"):
            raise Boom("after the blast")

    def plugin(sb: Sandbox) -> None:
        sb.add_resource("fail_now", False)
        sb.add_system(after_blast)

    with Sandbox(60, 40, seed=5, kernels=kernels, plugins=[physics_plugin, plugin]) as sb:
        sb.paint_rect(0, 20, 60, 20, "rock")
        sb.paint_rect(20, 15, 20, 5, "dirt")
        material, colour = sb.terrain.material.copy(), sb.terrain.colour.copy()
        assert len(np.unique(colour[material != 0])) > 1  # textured: colours are not implied
        sb.set_resource("fail_now", True)
        sb.resource("explosions").append((30.0, 22.0, 8.0, 200.0))
        before = sb.state_hash()
        with pytest.raises(StepError):
            sb.step()
        assert np.array_equal(sb.terrain.material, material)
        assert np.array_equal(sb.terrain.colour, colour)
        assert sb.state_hash() == before
        sb.terrain.check_consistency()


@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
def test_a_rollback_undoes_a_one_pass_compaction_of_columns_never_written(kernels):
    """``PixelStore.keep(mask, compact)`` compacts every column in one pass: inside a
    transaction a column not yet set aside is compacted from its original into the
    spare buffer (the original stays the snapshot), one already written in place."""
    from pixel_terrain.engine.kernels.compiled import compiled
    from pixel_terrain.engine.world.pixels import PixelStore, compact_scalar

    store = PixelStore()
    n = 50
    store.add(np.arange(n, dtype=float), np.arange(n, dtype=float) * 2, np.ones(n), np.zeros(n),
              np.full(n, 3, dtype=np.uint8), np.arange(n, dtype=np.uint32), np.arange(1, n + 1))
    before = store.snapshot()
    store.begin()
    compact = None if kernels == "vector" else compact_scalar if kernels == "scalar" else compiled(compact_scalar)
    store.column("vx")[3] = 99.0  # one column already set aside and written this step
    store.keep(np.arange(n) % 3 == 0, compact)
    assert len(store) == 17 and store.x.tolist() == list(range(0, n, 3))
    assert store.vx.tolist() == [1.0, 99.0] + [1.0] * 15
    assert store.mass.tolist() == list(range(1, n + 1, 3))
    assert store.colour.tolist() == list(range(0, n, 3))
    store.rollback()
    after = store.snapshot()
    assert len(store) == n
    assert all(np.array_equal(before[name], after[name]) for name in before)


# ------------------------------------------------------------ append-only logs
_LOG_OPS = st.lists(st.tuples(st.sampled_from(["append", "extend", "set", "del", "insert", "pop", "clear",
                                               "sort", "reverse", "snapshot", "restore"]),
                              st.integers(-3, 5)), max_size=40)


@settings(deadline=None)
@given(ops=_LOG_OPS, start=st.sampled_from([2, 31, 40]))
def test_an_append_log_restores_every_snapshot_exactly(ops, start):
    """``AppendLog`` (the bullet logs) snapshots a long log's length only (a short one is
    copied), yet every live snapshot restores it exactly whatever happened since:
    appends, and any other change."""
    from pixel_terrain.engine.ecs.resources import AppendLog

    log, shadow, taken = AppendLog(range(start)), list(range(start)), []
    for op, n in ops:
        if op == "append":
            log.append(n)
            shadow.append(n)
        elif op == "extend":
            log.extend([n, n])
            shadow.extend([n, n])
        elif op == "set" and shadow:
            log[n % len(shadow)] = 99
            shadow[n % len(shadow)] = 99
        elif op == "del" and shadow:
            del log[n % len(shadow):]
            del shadow[n % len(shadow):]
        elif op == "insert":
            log.insert(n, 42)
            shadow.insert(n, 42)
        elif op == "pop" and shadow:
            assert log.pop() == shadow.pop()
        elif op == "clear":
            log.clear()
            shadow.clear()
        elif op == "sort":
            log.sort()
            shadow.sort()
        elif op == "reverse":
            log.reverse()
            shadow.reverse()
        elif op == "snapshot":
            taken.append((log.snapshot(), list(shadow)))
        elif op == "restore" and taken:
            snapshot, items = taken[n % len(taken)]
            log.restore_snapshot(snapshot)
            shadow = list(items)
            del taken[n % len(taken):]  # later snapshots are of a future that did not happen
        assert list(log) == shadow


def test_a_failed_step_undoes_a_long_bullet_log_without_copying_it():
    """The bullet logs are AppendLogs: a step's undo keeps their length, not a copy of
    every burst so far, and a failed step still drops what it appended."""
    from pixel_terrain.engine.ecs.resources import AppendLog

    def boom(sb: Sandbox) -> None:
        sb.resource("bullet_hits").append((1, 1))
        if sb.clock.steps == 3:
            raise Boom("after a burst")

    with Sandbox(64, 32, plugins=[physics_plugin, game_plugin]) as sb:
        assert isinstance(sb.resource("bullet_hits"), AppendLog)
        sb.add_system(system(phase=Phase.RESPOND, name="boom")(boom))
        sb.resource("bullet_hits").extend([(i, i) for i in range(9_997)])
        sb.step(3)  # three bursts appended and kept
        with pytest.raises(StepError):
            sb.step()
        hits = sb.resource("bullet_hits")
        assert len(hits) == 10_000 and hits[-4:] == [(9_996, 9_996)] + [(1, 1)] * 3
