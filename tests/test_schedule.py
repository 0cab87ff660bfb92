"""Tests for engine.ecs.schedule: phase order, `after` edges, ambiguity detection, plugins."""

from __future__ import annotations

import esper
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pixel_terrain.engine import Phase, Sandbox, ScheduleError, SystemSpec, build_schedule, system
from pixel_terrain.engine.physics import physics_plugin
from helpers import schedule_names as names, spec


# ------------------------------------------------------------------ ordering
def test_phases_run_in_phase_order_regardless_of_registration_order():
    specs = [spec(p.name.lower(), p) for p in reversed(list(Phase))]
    assert names(specs) == [p.name.lower() for p in Phase]


@given(st.permutations(list(Phase)), st.integers(1, 3))
@settings(deadline=None)
def test_any_registration_order_gives_phase_order(phases, per_phase):
    specs = [spec(f"{p.name}-{i}", p) for p in phases for i in range(per_phase)]
    order = build_schedule(specs)
    phase_seq = [s.phase for s in order]
    assert phase_seq == sorted(phase_seq)
    # Inside a phase with no edges: registration order.
    for p in Phase:
        assert [s.name for s in order if s.phase == p] == [f"{p.name}-{i}" for i in range(per_phase)]


def test_after_orders_systems_within_a_phase():
    specs = [spec("c", after=("b",)), spec("b", after=("a",)), spec("a")]
    assert names(specs) == ["a", "b", "c"]


def test_ties_are_broken_by_registration_order():
    # x and y are both free once root ran; x was registered first.
    specs = [spec("x", after=("root",)), spec("y", after=("root",)), spec("root")]
    assert names(specs) == ["root", "x", "y"]
    specs = [spec("y", after=("root",)), spec("x", after=("root",)), spec("root")]
    assert names(specs) == ["root", "y", "x"]


@pytest.mark.slow
@given(st.data())
@settings(deadline=None)
def test_random_dags_respect_edges_and_are_deterministic(data):
    count = data.draw(st.integers(1, 8))
    # Edges only from earlier to later index in a hidden topological order => acyclic.
    hidden = data.draw(st.permutations(range(count)))
    deps = {i: data.draw(st.sets(st.sampled_from(hidden[:hidden.index(i)]))) if hidden.index(i) else set()
            for i in range(count)}
    registration = data.draw(st.permutations(range(count)))
    specs = [spec(f"s{i}", after=sorted(f"s{d}" for d in deps[i])) for i in registration]
    order = names(specs)
    assert sorted(order) == sorted(f"s{i}" for i in range(count))
    position = {n: k for k, n in enumerate(order)}
    for i, ds in deps.items():
        for d in ds:
            assert position[f"s{d}"] < position[f"s{i}"]
    assert names(list(specs)) == order  # same input, same order
    # Greedy rule: each chosen system is the earliest-registered one whose deps are done.
    done: set[str] = set()
    reg_index = {s.name: k for k, s in enumerate(specs)}
    for n in order:
        ready = [s.name for s in specs if s.name not in done and set(s.after) <= done]
        assert n == min(ready, key=reg_index.__getitem__)
        done.add(n)


def test_after_across_earlier_phase_is_allowed_and_ignored_for_ordering():
    specs = [spec("late", Phase.RESPOND, after=("early",)), spec("early", Phase.INTEGRATE)]
    assert names(specs) == ["early", "late"]


# -------------------------------------------------------------------- errors
def test_cycle_raises():
    specs = [spec("a", after=("c",)), spec("b", after=("a",)), spec("c", after=("b",))]
    with pytest.raises(ScheduleError, match="cycle"):
        build_schedule(specs)


def test_self_cycle_raises():
    with pytest.raises(ScheduleError, match="cycle"):
        build_schedule([spec("a", after=("a",))])


def test_after_unknown_system_raises_naming_it():
    with pytest.raises(ScheduleError, match="'ghost'"):
        build_schedule([spec("a", after=("ghost",))])


def test_after_later_phase_system_raises():
    specs = [spec("early", Phase.INTEGRATE, after=("late",)), spec("late", Phase.RENDER)]
    with pytest.raises(ScheduleError, match="later phase") as info:
        build_schedule(specs)
    assert "late" in str(info.value) and "early" in str(info.value)


def test_write_write_conflict_without_order_raises():
    specs = [spec("a", writes=("pixels",)), spec("b", writes=("pixels",))]
    with pytest.raises(ScheduleError, match="pixels"):
        build_schedule(specs)


@pytest.mark.parametrize("writer_first", [True, False])
def test_write_read_conflict_without_order_raises(writer_first):
    pair = [spec("w", writes=("terrain",)), spec("r", reads=("terrain",))]
    with pytest.raises(ScheduleError, match="terrain"):
        build_schedule(pair if writer_first else pair[::-1])


def test_after_resolves_conflicts():
    assert names([spec("a", writes=("pixels",)), spec("b", writes=("pixels",), after=("a",))]) == ["a", "b"]
    assert names([spec("r", reads=("terrain",), after=("w",)), spec("w", writes=("terrain",))]) == ["w", "r"]
    # A chain of edges also orders them (transitively).
    chain = [spec("a", writes=("x",)), spec("m", after=("a",)), spec("b", writes=("x",), after=("m",))]
    assert names(chain) == ["a", "m", "b"]


def test_readers_only_do_not_conflict_and_phases_do_not_conflict():
    assert names([spec("a", reads=("t",)), spec("b", reads=("t",))]) == ["a", "b"]
    assert names([spec("a", Phase.INTEGRATE, writes=("t",)),
                  spec("b", Phase.COLLIDE, writes=("t",))]) == ["a", "b"]


def test_duplicate_names_raise():
    with pytest.raises(ScheduleError, match="'a'"):
        build_schedule([spec("a"), spec("a", Phase.RENDER)])


def test_schedule_error_is_a_value_error():
    assert issubclass(ScheduleError, ValueError)
    with pytest.raises(ValueError):
        build_schedule([spec("a", after=("nope",))])


def test_undecorated_function_is_rejected():
    with Sandbox(4, 4, plugins=[]) as sb:
        with pytest.raises(ScheduleError):
            sb.add_system(lambda sb: None)


def test_system_decorator_builds_spec():
    @system(phase=Phase.RENDER, reads=("terrain",), writes=("screen",), after=("x",))
    def draw(sb):
        """Draw the world.

        More text."""

    assert draw.spec == SystemSpec(name="draw", phase=Phase.RENDER, fn=draw, reads=("terrain",),
                                   writes=("screen",), after=("x",))
    assert draw.spec.doc == "Draw the world."


# ------------------------------------------------------------------ sandbox
def test_add_system_after_first_step_raises():
    @system(phase=Phase.RENDER)
    def late(sb):
        pass

    with Sandbox(8, 8) as sb:
        sb.step()
        with pytest.raises(ScheduleError):
            sb.add_system(late)
        assert "late" not in sb.systems


def test_schedule_error_surfaces_on_first_step():
    @system(phase=Phase.RESPOND, writes=("pixels",))
    def clash(sb):
        pass

    with Sandbox(8, 8, plugins=[physics_plugin, lambda sb: sb.add_system(clash)]) as sb:
        with pytest.raises(ScheduleError, match="stick_or_bounce"):
            sb.step()


def test_user_plugin_systems_run_each_step_in_their_phase():
    log: list[tuple] = []

    @system(phase=Phase.RENDER, reads=("pixels",))
    def render_counter(sb):
        # Render runs last: explosions were carved, contacts consumed, clock not yet advanced.
        log.append(("render", sb.clock.steps, len(sb.resource("explosions")), sb.contacts is None,
                    esper.current_world == sb.world_name))

    @system(phase=Phase.INPUT, writes=("explosions",))
    def input_probe(sb):
        log.append(("input", sb.clock.steps, len(sb.resource("explosions")), esper.current_world == sb.world_name))

    def my_plugin(sb):
        sb.add_system(render_counter)
        sb.add_system(input_probe)

    outside = esper.current_world
    # The user plugin is registered *before* physics: phases still decide the order.
    with Sandbox(32, 32, plugins=[my_plugin, physics_plugin]) as sb:
        assert sb.systems == ("input_probe", "integrate", "raycast_collide", "stick_or_bounce",
                              "detonate", "settle", "render_counter")
        sb.paint_rect(0, 20, 32, 12, "dirt")
        sb.queue_explosion(16, 20, 5)
        sb.step(3)
        assert esper.current_world == outside
    assert log == [
        ("input", 0, 1, True), ("render", 0, 0, True, True),
        ("input", 1, 0, True), ("render", 1, 0, True, True),
        ("input", 2, 0, True), ("render", 2, 0, True, True),
    ]


def test_input_phase_system_effects_are_integrated_in_the_same_step():
    @system(phase=Phase.INPUT, writes=("pixels",))
    def emitter(sb):
        if sb.clock.steps == 0:
            sb.spray(5.5, 5.5, 20.0, 0.0, 1, "sand")

    with Sandbox(32, 32, gravity=0.0, dt=0.5, plugins=[physics_plugin, lambda sb: sb.add_system(emitter)]) as sb:
        sb.step()
        assert len(sb.pixels) == 1
        assert sb.pixels.x[0] == pytest.approx(5.5 + 20.0 * 0.5)
