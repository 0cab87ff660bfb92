"""A stateful hypothesis test over the whole facade with the game layer.

``Sandbox(64, 48, plugins=EVERYTHING)`` -- every shipped plugin (physics, game, emitters,
events, every weapon and material) and every docs example in ONE sandbox -- with one
player driven by a :class:`FixedController` whose :class:`Intent` the rules change
(fire, aim, weapon switch, run, jump, spray).  Rules:
paint (also right over the player), explode, queue an explosion, spray, fire (anywhere,
or at a solid cell), control, drop a row of slow bullets, step, advance (including a
10^6 s frame) and save/load -- save to a temporary file, load it, check the hash
matches, replace the machine's sandbox with the loaded one and re-attach the controller
(controllers are not state).

After every rule: the ledger balances (counted afresh from the arrays), every pixel
column and every game object's position and velocity is finite, no moving pixel is
inside solid, the terrain is consistent, the player is still there -- and a twin sandbox
on ``kernels="scalar"``, given every rule too but never saved and loaded, has the same
state hash: the numpy kernels equal the scalar reference through the whole game layer,
and a loaded game continues exactly as the one it was saved from.

Examples follow the active hypothesis profile ("dev": 50 machines of up to 25 rules;
``--hypothesis-profile=thorough``: 1000).
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile

import esper
import numpy as np
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, precondition, rule

from strategies import buried_but_not_waiting
from pixel_terrain.components import Bullet, Controlled, Intent, Player, Position, Velocity
from pixel_terrain.engine import Sandbox
from pixel_terrain.systems.game import (FixedController, entities_with, fire_bullet, game_plugin, player_box,
                                        spawn_player)
from pixel_terrain.systems.materials import ALL_MATERIAL_PLUGINS
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.systems.emitters import emitters_plugin, events_plugin
from pixel_terrain.systems.weapons import ALL_WEAPON_PLUGINS
from docs.examples import ash, cluster_bomb, glass, wind

DOCS_EXAMPLES = [cluster_bomb, ash, glass, wind]

W, H = 64, 48
# Every shipped plugin and every docs example, in one sandbox (issue 10: they compose).
EVERYTHING = [physics_plugin, game_plugin, emitters_plugin, events_plugin, *ALL_WEAPON_PLUGINS,
              *ALL_MATERIAL_PLUGINS, *DOCS_EXAMPLES]
MATERIALS = ("dirt", "sand", "rock", "metal", "rubber", "glue", "tnt", "ash", "glass")
SPEED = st.floats(-3000, 3000, allow_nan=False)
COLUMNS = ("x", "y", "prev_x", "prev_y", "vx", "vy")


def _sandbox(seed: int, kernels: str) -> Sandbox:
    return Sandbox(W, H, seed=seed, kernels=kernels, plugins=EVERYTHING)


def _save_and_load(sb: Sandbox, path: str, player: int, controller: FixedController) -> Sandbox:
    """Save, load, check the hash, close the original; the loaded one gets the controller."""
    sb.save(path)
    loaded = Sandbox.load(path, plugins=EVERYTHING)  # the docs examples are not installed plugins
    try:
        assert loaded.state_hash() == sb.state_hash()
        assert loaded.census() == sb.census() and loaded.systems == sb.systems
        with loaded.world():
            esper.add_component(player, Controlled(controller))
        assert loaded.state_hash() == sb.state_hash()  # a controller is not state
    except BaseException:
        loaded.close()
        raise
    sb.close()
    return loaded


class FullGameMachine(RuleBasedStateMachine):
    def __init__(self) -> None:
        super().__init__()
        self.sb: Sandbox | None = None
        self.twin: Sandbox | None = None  # the same rules on the scalar kernels
        self.player = 0
        # One controller drives the player in both sandboxes (its Intent is copied each step).
        self.controller = FixedController(Intent())
        self.folder = tempfile.mkdtemp(prefix="state-machine-full-")
        self.saves = 0

    # --------------------------------------------------------------- setup
    @initialize(seed=st.integers(0, 2**63 - 1), floor=st.integers(12, H),
                x=st.floats(8, W - 8), y=st.floats(0, H - 8),
                metal=st.booleans())
    def create(self, seed, floor, x, y, metal):
        self.sb = _sandbox(seed, "vector")
        self.twin = _sandbox(seed, "scalar")
        if floor < H:
            self.call("paint_rect", 0, floor, W, H - floor, "dirt")
        if metal:  # something for the bouncer to ricochet off
            self.call("paint_rect", 40, floor - 6, 10, 3, "metal")
        self.player = spawn_player(self.sb, x, y, self.controller)
        assert spawn_player(self.twin, x, y, self.controller) == self.player

    def call(self, name: str, *args, **kwargs):
        result = getattr(self.sb, name)(*args, **kwargs)
        assert getattr(self.twin, name)(*args, **kwargs) == result, "the scalar twin returned another result"
        return result

    def set_intent(self, **fields) -> None:
        for name, value in fields.items():
            setattr(self.controller.fixed, name, value)

    # --------------------------------------------------------------- rules
    @rule(x=st.integers(-20, W + 5), y=st.integers(-20, H + 5), w=st.integers(1, W + 20),
          h=st.integers(1, H + 20), material=st.sampled_from(MATERIALS + ("air",)))
    def paint_rect(self, x, y, w, h, material):
        self.call("paint_rect", x, y, w, h, material)

    @rule(grow=st.integers(0, 4), material=st.sampled_from(MATERIALS))
    def paint_over_the_player(self, grow, material):
        with self.sb.world():
            player = esper.component_for_entity(self.player, Player)
            position = esper.component_for_entity(self.player, Position)
            left, top, width, height = player_box(player, position)
        self.call("paint_rect", left - grow, top - grow, width + 2 * grow, height + 2 * grow, material)

    @rule(x=st.floats(-40, W + 40), y=st.floats(-40, H + 40), radius=st.floats(0, 30),
          debris_speed=st.sampled_from([800.0, 0.0, 3000.0]))
    def explode(self, x, y, radius, debris_speed):
        before = self.sb.census()
        launched = self.call("explode", x, y, radius, debris_speed=debris_speed)
        after = self.sb.census()
        assert before.static - after.static == after.dynamic - before.dynamic >= launched

    @rule(x=st.floats(-40, W + 40), y=st.floats(-40, H + 40), radius=st.floats(0, 30))
    def queue_explosion(self, x, y, radius):
        self.call("queue_explosion", x, y, radius)

    @rule(x=st.floats(0, W, exclude_max=True), y=st.floats(0, H, exclude_max=True), vx=SPEED, vy=SPEED,
          count=st.integers(0, 40), material=st.sampled_from(MATERIALS), spread=st.floats(0, 2))
    def spray(self, x, y, vx, vy, count, material, spread):
        assert self.call("spray", x, y, vx, vy, count, material, spread=spread) == count

    @rule(fire=st.sampled_from([True, True, False]), aim_x=st.floats(-100, W + 100),
          aim_y=st.floats(-100, H + 100), switch=st.sampled_from([0, 0, 1, -1]))
    def fire(self, fire, aim_x, aim_y, switch):
        self.set_intent(fire=fire, aim_x=aim_x, aim_y=aim_y, switch=switch)

    @precondition(lambda self: self.sb is not None and np.count_nonzero(self.sb.terrain.material) > 0)
    @rule(data=st.data(), switch=st.sampled_from([0, 1, -1]))
    def fire_at_the_terrain(self, data, switch):
        """Fire at a solid cell (so bullets hit something): the rifle, shotgun,
        penetrator or bouncer, whichever ``switch`` leaves in hand."""
        solid = np.flatnonzero(self.sb.terrain.material)
        cell = int(solid[data.draw(st.integers(0, len(solid) - 1), label="cell")])
        self.set_intent(fire=True, aim_x=cell % W + 0.5, aim_y=cell // W + 0.5, switch=switch)

    @rule(y=st.floats(-H, H / 2), vy=st.floats(-300, 300),
          bullets=st.lists(st.tuples(st.floats(0, W, exclude_max=True), st.floats(1, 12)), min_size=1, max_size=12),
          keep=st.sets(st.integers(0, 11), max_size=4))
    def drop_bullets(self, y, vy, bullets, keep):
        """A row of slow bullets (``fire_bullet``) at one height: they stay in the world for
        a while and land in the same step.  All but ``keep`` may be removed at once, leaving gaps in the
        entity ids -- where the order in which systems visit entities would show."""
        for sb in (self.sb, self.twin):
            with sb.world():
                made = [fire_bullet(sb, x, y, 0.0, vy, radius) for x, radius in bullets]
                for index, entity in enumerate(made):
                    if keep and index not in keep:
                        esper.delete_entity(entity, immediate=True)

    @rule(move=st.sampled_from([-1, 0, 1]), jump=st.booleans(), spray=st.booleans(),
          spray_material=st.sampled_from(MATERIALS))
    def control(self, move, jump, spray, spray_material):
        self.set_intent(move=move, jump=jump, spray=spray, spray_material=spray_material)

    @rule(n=st.integers(1, 8))
    def step(self, n):
        steps = self.sb.clock.steps
        self.call("step", n)
        assert self.sb.clock.steps == steps + n

    @rule(seconds=st.one_of(st.floats(0, 0.2), st.just(1e6)))
    def advance(self, seconds):
        steps = self.sb.clock.steps
        ran = self.call("advance", seconds)
        assert 0 <= ran <= self.sb.clock.max_steps and self.sb.clock.steps == steps + ran
        assert 0 <= self.sb.clock.leftover < self.sb.dt

    @rule()
    def save_and_load(self):
        # Only the vector sandbox is saved and loaded; the scalar twin runs on unbroken, so
        # the hash invariant also checks that the loaded copy continues identically.
        self.saves += 1
        self.sb = _save_and_load(self.sb, os.path.join(self.folder, f"{self.saves}.save"),
                                 self.player, self.controller)

    # ---------------------------------------------------------- invariants
    @invariant()
    def ledger_balances(self):
        if self.sb is None:
            return
        static = int(np.count_nonzero(self.sb.terrain.material))
        dynamic = int(np.asarray(self.sb.pixels.mass).sum())
        ledger = self.sb.ledger
        assert static + dynamic == ledger.created - ledger.destroyed - ledger.escaped, (static, dynamic, ledger)
        assert self.sb.census().balanced

    @invariant()
    def everything_is_finite(self):
        if self.sb is None:
            return
        pixels = self.sb.pixels
        for name in COLUMNS:
            assert np.isfinite(getattr(pixels, name)).all(), name
        assert (np.asarray(pixels.mass) >= 1).all()
        for entity, (position,) in entities_with(self.sb, Position):
            assert math.isfinite(position.x) and math.isfinite(position.y), (entity, position)
        for entity, (velocity,) in entities_with(self.sb, Velocity):
            assert math.isfinite(velocity.vx) and math.isfinite(velocity.vy), (entity, velocity)

    @invariant()
    def no_moving_pixel_inside_solid(self):
        if self.sb is None or len(self.sb.pixels) == 0:
            return
        # Only a waiting pixel (at rest, no free cell within the unbury search) may be.
        assert not buried_but_not_waiting(self.sb)

    @invariant()
    def terrain_is_consistent(self):
        if self.sb is not None:
            self.sb.terrain.check_consistency()

    @invariant()
    def the_player_is_still_there(self):
        if self.sb is None:
            return
        players = entities_with(self.sb, Player, Position)
        assert [entity for entity, _ in players] == [self.player]

    @invariant()
    def the_scalar_twin_agrees(self):
        if self.sb is not None:
            assert self.twin.state_hash() == self.sb.state_hash(), (
                "the scalar twin (never saved) and the vector sandbox (saved and loaded) diverged")

    # ------------------------------------------------------------ teardown
    def teardown(self):
        for sb in (self.sb, self.twin):
            if sb is not None:
                sb.close()
        self.sb = self.twin = None
        shutil.rmtree(self.folder, ignore_errors=True)


FullGameMachine.TestCase.settings = settings(
    settings.default, deadline=None, stateful_step_count=25,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
TestFullGameMachine = FullGameMachine.TestCase


# ------------------------------------------- regressions: entity order after a load
def test_a_loaded_game_resolves_simultaneous_bullet_hits_in_the_same_order(tmp_path):
    """Nine bullets (entities 1..9) are fired and all but 7 and 8 removed: the original
    Bullet set keeps its grown 32-slot table (7 before 8), the loaded copy's fresh 8-slot
    table holds 8 in slot 0 and 7 in slot 7.  Both bullets land in the same step, and their
    explosions must be queued in the same order in both (systems query entities sorted by
    id, ``engine.ecs.queries``; iterating esper's sets directly made the copy diverge)."""
    with Sandbox(W, H, plugins=[physics_plugin, game_plugin]) as sb:
        sb.paint_rect(0, 40, W, 8, "dirt")
        with sb.world():
            bullets = [fire_bullet(sb, 4.5 + 6 * k, 30.0, 0.0, 0.0, 4.0) for k in range(9)]
            for entity in bullets:
                if entity not in (7, 8):
                    esper.delete_entity(entity, immediate=True)
        path = tmp_path / "two-bullets.save"
        sb.save(path)
        with Sandbox.load(path) as copy:
            assert copy.state_hash() == sb.state_hash()
            for k in range(12):
                sb.step()
                copy.step()
                assert copy.state_hash() == sb.state_hash(), (
                    f"diverged after {k + 1} steps: hits {sb.bullet_hits} vs {copy.bullet_hits}")


SHOTGUN_RANGE = [(223, 0, 4, 36), (143, 64, 1, 26), (161, 56, 2, 29), (209, 86, 8, 15), (108, 15, 3, 30),
                 (233, 43, 6, 35)]


def test_a_loaded_shotgun_fight_continues_identically(tmp_path):
    """The same order dependence in play: a shotgun fired at a wall, saved with four
    pellets in flight (entities 12, 13, 15, 16); with esper's set order the loaded copy
    queued the pellets' explosions in another order on the very next step."""
    from pixel_terrain.systems.weapons import shotgun

    def build() -> tuple[Sandbox, Intent]:
        # The regression's own rules (the defaults it was found under): 2×2 debris blocks, radius-3 normals.
        sb = Sandbox(256, 128, seed=22, destruction_resolution=2, normal_radius=3,
                     plugins=[physics_plugin, game_plugin, shotgun])
        sb.paint_rect(0, 110, 256, 18, "dirt")
        for rect in SHOTGUN_RANGE:
            sb.paint_rect(*rect, "dirt")
        intent = Intent(aim_x=220.5, aim_y=74.5, fire=True)
        spawn_player(sb, 48.0, 60.0, FixedController(intent))
        return sb, intent

    sb, intent = build()
    with sb:
        sb.step(43)
        assert len(entities_with(sb, Bullet)) == 4
        path = tmp_path / "shotgun.save"
        sb.save(path)
        with Sandbox.load(path) as copy:
            with copy.world():
                esper.add_component(1, Controlled(FixedController(intent)))
            assert copy.state_hash() == sb.state_hash()
            for k in range(10):
                sb.step()
                copy.step()
                assert copy.state_hash() == sb.state_hash(), (
                    f"diverged after {k + 1} steps: hits {sb.bullet_hits[-4:]} vs {copy.bullet_hits[-4:]}")
