"""The open core: ordering that composes, resources, events, atomic plugins, the registry."""

from __future__ import annotations

from dataclasses import dataclass

import esper
import pytest

from pixel_terrain.components import Intent
from pixel_terrain.engine import Phase, Sandbox, ScheduleError, build_schedule, system
from pixel_terrain.engine.ecs import plugins as registry
from pixel_terrain.engine.ecs.events import EXPLOSION
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.engine.ecs.schedule import BULLET_COLLISION, SetSpec
from pixel_terrain.systems.game import FixedController, game_plugin, register_weapon, spawn_player
from pixel_terrain.systems.materials import tnt
from pixel_terrain.systems.weapons import ALL_WEAPON_PLUGINS
from helpers import schedule_names as names, spec


# ------------------------------------------------------------------ ordering
def test_before_orders_like_after_from_the_other_side():
    assert names([spec("b"), spec("a", before=("b",))]) == ["a", "b"]
    with pytest.raises(ScheduleError, match="later phase"):
        build_schedule([spec("late", Phase.COLLIDE), spec("early", Phase.INTEGRATE, after=("late",))])
    with pytest.raises(ScheduleError, match="later phase"):
        build_schedule([spec("early", Phase.INTEGRATE), spec("late", Phase.COLLIDE, before=("early",))])


def test_after_and_before_may_name_a_set_and_sets_order_against_each_other():
    specs = [spec("reactor", after=("hitters",)), spec("hit1", in_sets=("hitters",)),
             spec("hit2", in_sets=("hitters",)), spec("setup", before=("hitters",))]
    order = names(specs)
    assert order.index("setup") < order.index("hit1") < order.index("reactor")
    assert order.index("hit2") < order.index("reactor")
    # a whole set ordered after another set
    specs = [spec("b1", in_sets=("B",)), spec("a1", in_sets=("A",)), spec("b2", in_sets=("B",)),
             spec("a2", in_sets=("A",))]
    assert names(specs, sets=[SetSpec("B", after=("A",))]) == ["a1", "a2", "b1", "b2"]


def test_ordering_against_an_unknown_system_or_set_is_refused_unless_optional():
    with pytest.raises(ScheduleError, match="'ghosts'"):
        build_schedule([spec("a", after=("ghosts",))])
    assert names([spec("a", after=("ghosts?",), before=("spooks?",))]) == ["a"]
    with pytest.raises(ScheduleError, match="both a system and a set"):
        build_schedule([spec("a", in_sets=("a",))])


def test_set_members_that_conflict_still_need_an_order():
    pair = [spec("w1", writes=("x",), in_sets=("s",)), spec("w2", writes=("x",), in_sets=("s",))]
    with pytest.raises(ScheduleError, match="'x'"):
        build_schedule(pair)


def test_emitters_do_not_conflict_but_readers_must_be_ordered():
    emitters = [spec("e1", emits=("boom",)), spec("e2", emits=("boom",))]
    assert names(emitters) == ["e1", "e2"]
    with pytest.raises(ScheduleError, match="boom"):
        build_schedule([*emitters, spec("listener", reads=("boom",))])
    assert names([*emitters, spec("listener", reads=("boom",), after=("e1", "e2"))])[-1] == "listener"
    with pytest.raises(ScheduleError, match="boom"):
        build_schedule([*emitters, spec("owner", writes=("boom",))])


def test_a_misspelt_access_name_is_refused_when_the_schedule_is_built():
    with pytest.raises(ScheduleError, match="'pixles'"):
        build_schedule([spec("a", writes=("pixles",))], known={"pixels"})

    @system(phase=Phase.RESPOND, reads=("terain",))
    def typo(sb):
        pass

    with Sandbox(8, 8, plugins=[physics_plugin, lambda sb: sb.add_system(typo)]) as sb:
        with pytest.raises(ScheduleError, match="typo.*'terain'"):
            sb.step()


def test_every_shipped_weapon_joins_the_bullet_collision_set_without_naming_another():
    with Sandbox(64, 64, plugins=[physics_plugin, game_plugin, *ALL_WEAPON_PLUGINS]) as sb:
        collide = [s for s in sb.schedule if s.phase == Phase.COLLIDE and BULLET_COLLISION in s.in_sets]
        # The shipped weapons are data for the projectile toolkit: its collide_bullets is the member.
        assert {s.name for s in collide} == {"collide_bullets"}
        for s in collide:
            others = {o.name for o in collide} - {s.name}
            assert not (set(s.after) | set(s.before)) & others, s.name


# ------------------------------------------------------------------ resources
def test_resources_are_named_state_saved_and_hashed_as_declared(tmp_path):
    with Sandbox(8, 8) as sb:
        before = sb.state_hash()
        sb.add_resource("score", {"red": 0}, saved=True, hashed=True)
        sb.add_resource("log", [], saved=True, hashed=False)
        sb.add_resource("cache", object(), saved=False, hashed=False)
        assert sb.resource("score") == {"red": 0}
        assert not hasattr(sb, "score")  # resources are read through sb.resource only
        hashed = sb.state_hash()
        assert hashed != before
        sb.resource("log").append("not state")
        assert sb.state_hash() == hashed
        sb.resource("score")["red"] = 3
        assert sb.state_hash() != hashed
        with pytest.raises(ValueError, match="already registered"):
            sb.add_resource("score", {})
        with pytest.raises(ValueError, match="registered resource"):
            sb.resource("scroe")
        assert {"score", "log", "cache", "explosions", "event_queue"} <= set(sb.resources)


# ------------------------------------------------------------------ events
def test_two_systems_emit_one_kind_unordered_and_readers_see_each_event_once():
    seen: dict[str, list] = {"early": [], "late": []}

    @system(phase=Phase.COLLIDE, emits=("ping",))
    def ping_a(sb):
        sb.events.emit("ping", {"from": "a", "step": sb.clock.steps})

    @system(phase=Phase.COLLIDE, emits=("ping",))
    def ping_b(sb):
        sb.events.emit("ping", {"from": "b", "step": sb.clock.steps})

    @system(phase=Phase.INPUT, reads=("ping",))
    def early(sb):  # runs before the emitters: sees last step's events
        seen["early"].append([e["from"] + str(e["step"]) for e in sb.events.read("ping", "early")])

    @system(phase=Phase.RENDER, reads=("ping",))
    def late(sb):  # runs after: sees this step's
        seen["late"].append([e["from"] + str(e["step"]) for e in sb.events.read("ping", "late")])

    def plugin(sb):
        sb.events.declare("ping")
        for fn in (ping_a, ping_b, early, late):
            sb.add_system(fn)

    with Sandbox(8, 8, plugins=[plugin]) as sb:
        sb.step(3)
    assert seen["late"] == [["a0", "b0"], ["a1", "b1"], ["a2", "b2"]]
    assert seen["early"] == [[], ["a0", "b0"], ["a1", "b1"]]


def test_every_explosion_goes_through_one_path_and_emits_its_event():
    with Sandbox(64, 64, plugins=[physics_plugin]) as sb:
        sb.paint_rect(0, 40, 64, 24, "dirt")
        sb.paint_rect(30, 40, 4, 4, "rock")
        sb.explode(32, 42, 6)                 # now
        sb.queue_explosion(10, 42, 4)         # in the next explode phase
        sb.step()
        events = sb.events.emitted(EXPLOSION)
        assert [(e["x"], e["radius"]) for e in events] == [(32.0, 6.0), (10.0, 4.0)]
        carved = events[0]["carved"]
        assert set(carved) <= {"dirt", "rock"} and sum(carved.values()) > 0
        assert events[0]["debris"] > 0 and sb.census().balanced


def test_tnt_sets_off_a_chain_of_secondary_blasts_without_losing_a_pixel(tmp_path):
    with Sandbox(200, 60, seed=1, plugins=[physics_plugin, tnt]) as sb:
        sb.paint_rect(0, 50, 200, 10, "rock")
        for x in range(20, 180, 20):          # a fuse of TNT blocks, each within reach of the last
            sb.paint_rect(x, 44, 12, 6, "tnt")
        assert sb.systems[-2:] == ("react_tnt", "settle")  # settle runs after every reaction
        sb.explode(18, 47, 5)                 # light the first one
        blasts = []
        for _ in range(40):
            sb.step()
            blasts.extend(sb.events.read(EXPLOSION, "the test"))
            assert sb.census().balanced
            if _ == 5:
                sb.save(tmp_path / "tnt.save")  # mid-chain: the queue and the events are saved
                with Sandbox.load(tmp_path / "tnt.save") as copy:
                    assert copy.state_hash() == sb.state_hash()
        grid = sb.terrain.material_grid()
        tnt_id = sb.materials.resolve("tnt")
        assert (grid == tnt_id).sum() == 0   # every block went off
        assert len(blasts) >= 4 and sum(b["carved"].get("tnt", 0) for b in blasts) >= 8 * 12 * 6


def test_tnt_reacts_to_a_bullet_the_same_way():
    with Sandbox(200, 80, seed=2, plugins=[physics_plugin, game_plugin, tnt]) as sb:
        sb.paint_rect(0, 60, 200, 20, "rock")
        sb.paint_rect(120, 40, 20, 20, "tnt")
        spawn_player(sb, 30, 50, FixedController(Intent(aim_x=130, aim_y=50, fire=True)))
        for _ in range(40):
            sb.step()
        assert (sb.terrain.material_grid() == sb.materials.resolve("tnt")).sum() == 0


# ------------------------------------------------------------------ atomic use
@dataclass(slots=True)
class Marker:
    value: int = 0


@system(phase=Phase.RENDER, reads=("markers",))
def watch_markers(sb):
    pass


class Flaky:
    """A plugin that registers one of everything, then fails until fixed."""

    def __init__(self) -> None:
        self.broken = True

    def register(self, sb) -> None:
        sb.register_component(Marker, access="markers")
        sb.add_system(watch_markers)
        sb.add_set("marking", after=("movement",))
        sb.add_resource("marks", [1, 2])
        sb.resource("explosions").append((1.0, 1.0, 1.0, 800.0))  # touches a core resource too
        sb.materials.add("goo", (0xFF00FF00,))
        sb.events.declare("marked")
        register_weapon(sb, "marker gun", lambda: [Marker()])
        with sb.world():
            esper.create_entity(Marker(5))
        if self.broken:
            raise RuntimeError("plugin bug")


def test_a_plugin_that_raises_leaves_nothing_registered_and_can_be_applied_again():
    flaky = Flaky()
    with Sandbox(16, 16, plugins=[physics_plugin, game_plugin]) as sb:
        before = (sb.state_hash(), sb.resources, dict(sb.components), sb.materials.snapshot(), sb.plugins,
                  set(sb.events.kinds), dict(sb.resource("weapon_kinds")), len(sb._specs))
        with pytest.raises(RuntimeError, match="plugin bug"):
            sb.use(flaky)
        after = (sb.state_hash(), sb.resources, dict(sb.components), sb.materials.snapshot(), sb.plugins,
                 set(sb.events.kinds), dict(sb.resource("weapon_kinds")), len(sb._specs))
        assert after == before
        assert "goo" not in sb.materials and "marker gun" not in sb.resource("weapon_kinds")
        flaky.broken = False
        sb.use(flaky)  # fixed: applies cleanly, nothing doubled
        assert "watch_markers" in sb.systems and sb.resource("marks") == [1, 2]
        assert "goo" in sb.materials and "marker gun" in sb.resource("weapon_kinds")


# ------------------------------------------------------------------ registry
def test_every_shipped_plugin_is_in_the_entry_point_registry():
    from pixel_terrain.engine.physics import physics_plugin as physics
    from pixel_terrain.systems import emitters, game, materials, scenes, weapons
    shipped = [physics, game.game_plugin, emitters.emitters_plugin, emitters.events_plugin, scenes.scene_plugin,
               *weapons.ALL_WEAPON_PLUGINS, *materials.ALL_MATERIAL_PLUGINS]
    installed = registry.installed()
    for plugin in shipped:
        name = registry.name_of(plugin)
        assert name in installed, f"{registry.identity(plugin)} is not declared in pyproject's entry points"
        assert registry.resolve(name) is plugin
    with pytest.raises(registry.UnknownPlugin):
        registry.resolve("sys:exit")


def test_a_failed_step_undoes_the_resources_and_events_it_touched():
    from pixel_terrain.engine.ecs.transaction import StepError

    @system(phase=Phase.COLLIDE, writes=("tally",), emits=("ping",))
    def tally_then_fail(sb):
        sb.resource("tally").append(sb.clock.steps)
        sb.events.emit("ping", {"n": 1})
        sb.queue_explosion(4.0, 4.0, 2.0)
        if sb.clock.steps == 2:
            raise RuntimeError("boom")

    def plugin(sb):
        sb.events.declare("ping")
        sb.add_resource("tally", [])
        sb.add_system(tally_then_fail)

    with Sandbox(16, 16, plugins=[physics_plugin, plugin]) as sb:
        sb.step(2)
        before = (sb.state_hash(), list(sb.resource("tally")), len(sb.events), list(sb.resource("explosions")))
        with pytest.raises(StepError, match="tally_then_fail"):
            sb.step()
        assert (sb.state_hash(), list(sb.resource("tally")), len(sb.events), list(sb.resource("explosions"))) == before


def test_a_failed_plugin_leaves_the_event_queue_itself_in_place(tmp_path):
    def declares_then_fails(sb):
        sb.events.declare("never")
        sb.events.emit("explosion", {"x": 0.0})
        raise RuntimeError("no")

    with Sandbox(8, 8) as sb:
        queue = sb.events
        with pytest.raises(RuntimeError):
            sb.use(declares_then_fails)
        assert sb.events is queue and "never" not in queue.kinds and len(queue) == 0
        sb.save(tmp_path / "q.save")
        with Sandbox.load(tmp_path / "q.save") as copy:
            assert copy.state_hash() == sb.state_hash()


def test_a_plugin_that_raises_is_undone_like_a_failed_step_pixels_terrain_and_ledger_too():
    def painter(sb):
        sb.paint_rect(0, 10, 16, 6, "dirt")
        sb.spray(4, 4, 10, 0, 5, "sand")
        raise RuntimeError("painter bug")

    with Sandbox(16, 16, plugins=[physics_plugin]) as sb:
        sb.paint_rect(0, 14, 16, 2, "rock")
        before, census = sb.state_hash(), sb.census()
        with pytest.raises(RuntimeError, match="painter bug"):
            sb.use(painter)
        assert sb.state_hash() == before and sb.census() == census and len(sb.pixels) == 0
        sb.step(3)  # and the journals are closed: steps still undo and commit
        assert sb.census().balanced


def test_the_game_sets_are_declared_by_the_game_plugin_not_the_core():
    from pixel_terrain.engine.ecs.schedule import CORE_SETS
    from pixel_terrain.systems.game import GAME_SETS

    core = {s.name for s in CORE_SETS}
    assert {"movement", "detonation", "explosion_reactions"} == core
    assert not core & {s.name for s in GAME_SETS}
    with Sandbox(8, 8, plugins=[physics_plugin]) as bare, Sandbox(8, 8, plugins=[physics_plugin, game_plugin]) as game:
        assert not {s.name for s in bare._sets} & {"controls", "firing", "bullet_collision"}
        assert {"controls", "firing", "bullet_collision"} <= {s.name for s in game._sets}


def test_a_nested_plugin_that_raises_and_is_caught_leaves_a_balanced_ledger():
    """A plugin applied by another plugin has no journal of its own (the outer one's
    covers it): when it raises and the outer plugin carries on, its terrain and pixels
    stay, and so must the ledger that counts them."""
    def painter(sb):
        sb.paint_rect(0, 10, 16, 1, "dirt")
        raise RuntimeError("painter bug")

    def outer(sb):
        with pytest.raises(RuntimeError, match="painter bug"):
            sb.use(painter)

    with Sandbox(16, 16, plugins=[physics_plugin]) as sb:
        sb.use(outer)
        assert sb.census().balanced
        sb.terrain.check_consistency()
        sb.step(2)
