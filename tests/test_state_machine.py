"""A stateful hypothesis test over the Sandbox facade, one machine run per plugin set.

``SandboxMachine`` is parameterised by a :class:`PluginSet` and runs as two test cases:

* **core physics** -- ``Sandbox(64, 48, plugins=[physics_plugin])`` and the core materials;
* **full game** -- every shipped plugin (physics, game, emitters, events, every weapon and
  material) and every docs example in ONE sandbox, with one player driven by a
  :class:`FixedController` whose :class:`Intent` the rules change (fire, aim, weapon
  switch, run, jump, spray).

Rules (the game ones only with the game loaded): paint (also right over a moving pixel or
the player), explode, queue an explosion, spray, fire (anywhere, or at a solid cell),
control, drop a row of slow bullets, step, advance (including a 10^6 s frame with the
game) and save/load -- save to a temporary file, load it, check the hash matches, replace
the machine's sandbox with the loaded one (and re-attach the controller: controllers are
not state).  Each rule also checks what its call returned (cells painted, pixels
launched, pixels created, steps run).

After every rule: the ledger balances (counted afresh from the arrays), every pixel
column and every game object's position and velocity is finite, no moving pixel is
inside solid, every pixel is in the live region, the terrain is consistent, the player is
still there -- and a twin sandbox on ``kernels="scalar"``, given every rule too but never
saved and loaded, returned the same results and has the same state hash: the default
kernels equal the scalar reference, a second sandbox given the same seed and calls
reproduces the first (determinism), and a loaded sandbox continues exactly as the one it
was saved from.

Examples follow the active hypothesis profile ("dev": 50 machines per plugin set;
``--hypothesis-profile=thorough``: 1000).
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
from dataclasses import dataclass
from typing import Any, ClassVar

import esper
import numpy as np
import pytest
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, precondition, rule

from strategies import buried_but_not_waiting
from helpers import PIXEL_COLUMNS, assert_ledger_balances
from pixel_terrain.components import Controlled, Intent, Player, Position, Velocity
from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.systems.emitters import emitters_plugin, events_plugin
from pixel_terrain.systems.game import (FixedController, entities_with, fire_bullet, game_plugin, player_box,
                                        spawn_player)
from pixel_terrain.systems.materials import ALL_MATERIAL_PLUGINS
from pixel_terrain.systems.weapons import ALL_WEAPON_PLUGINS
from examples.plugins import ash, cluster_bomb, glass, wind

W, H = 64, 48
SPEED = st.floats(-3000, 3000, allow_nan=False)


@dataclass(frozen=True)
class PluginSet:
    """What one run of the machine loads, and what its rules may use."""

    plugins: tuple[Any, ...]
    materials: tuple[str | int, ...]  # what paint and spray draw from (ids as well as names)
    game: bool  # a player, bullets and the game's rules
    steps: int  # rules per machine


CORE_PHYSICS = PluginSet(plugins=(physics_plugin,), materials=("dirt", "sand", "rock", "metal", 1, 3),
                         game=False, steps=30)
# Every shipped plugin and every docs example, in one sandbox (they compose).
FULL_GAME = PluginSet(
    plugins=(physics_plugin, game_plugin, emitters_plugin, events_plugin, *ALL_WEAPON_PLUGINS,
             *ALL_MATERIAL_PLUGINS, cluster_bomb, ash, glass, wind),
    materials=("dirt", "sand", "rock", "metal", "rubber", "glue", "tnt", "ash", "glass"),
    game=True, steps=25)

# A material of the running machine's plugin set.
MATERIAL = st.runner().flatmap(lambda machine: st.sampled_from(machine.plugin_set.materials))
PAINT = st.one_of(MATERIAL, st.sampled_from(["air", 0]))


def _playing(machine: "SandboxMachine") -> bool:
    return machine.plugin_set.game and machine.sb is not None


class SandboxMachine(RuleBasedStateMachine):
    plugin_set: ClassVar[PluginSet]

    def __init__(self) -> None:
        super().__init__()
        self.sb: Sandbox | None = None
        self.twin: Sandbox | None = None  # the same rules on the scalar kernels
        self.options: dict[str, Any] = {}
        self.player = 0
        # One controller drives the player in both sandboxes (its Intent is read each step).
        self.controller = FixedController(Intent())
        self.folder = tempfile.mkdtemp(prefix="state-machine-")
        self.saves = 0

    # --------------------------------------------------------------- setup
    @initialize(seed=st.integers(0, 2**63 - 1), resolution=st.integers(1, 3),
                debris=st.sampled_from(["ejecta", "radial"]), floor=st.integers(0, H),
                x=st.floats(8, W - 8), y=st.floats(0, H - 8), metal=st.booleans())
    def create(self, seed, resolution, debris, floor, x, y, metal):
        self.options = dict(seed=seed, destruction_resolution=resolution, debris=debris,
                            plugins=list(self.plugin_set.plugins))
        if self.plugin_set.game:
            floor = max(floor, 12)  # room for the player above the ground
        self.sb = Sandbox(W, H, **self.options)
        self.twin = Sandbox(W, H, kernels="scalar", **self.options)
        if floor < H:
            self.call("paint_rect", 0, floor, W, H - floor, "dirt")
        if self.plugin_set.game:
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
          h=st.integers(1, H + 20), material=PAINT)
    def paint_rect(self, x, y, w, h, material):
        grid = np.asarray(self.sb.terrain.material_grid())
        block = grid[max(y, 0):max(min(y + h, H), 0), max(x, 0):max(min(x + w, W), 0)]
        erasing = material in ("air", 0)
        expected = int((block != 0).sum()) if erasing else int((block == 0).sum())
        assert self.call("paint_rect", x, y, w, h, material) == expected

    @precondition(lambda self: self.sb is not None and len(self.sb.pixels) > 0)
    @rule(data=st.data())
    def paint_over_a_moving_pixel(self, data):
        i = data.draw(st.integers(0, len(self.sb.pixels) - 1))
        cx, cy = int(np.floor(self.sb.pixels.x[i])), int(np.floor(self.sb.pixels.y[i]))
        r = data.draw(st.integers(0, 6))
        self.call("paint_rect", cx - r, cy - r, 2 * r + 1, 2 * r + 1,
                  data.draw(st.sampled_from(self.plugin_set.materials)))

    @precondition(_playing)
    @rule(grow=st.integers(0, 4), material=MATERIAL)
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
        pixels = len(self.sb.pixels)
        launched = self.call("explode", x, y, radius, debris_speed=debris_speed)
        after = self.sb.census()
        assert len(self.sb.pixels) == pixels + launched
        # Carved cells become debris one for one; each debris pixel carries >= 1 of them.
        assert before.static - after.static == after.dynamic - before.dynamic >= launched

    @rule(x=st.floats(-40, W + 40), y=st.floats(-40, H + 40), radius=st.floats(0, 30))
    def queue_explosion(self, x, y, radius):
        self.call("queue_explosion", x, y, radius)

    @rule(x=st.floats(0, W, exclude_max=True), y=st.floats(0, H, exclude_max=True), vx=SPEED, vy=SPEED,
          count=st.integers(0, 50), material=MATERIAL, spread=st.floats(0, 2))
    def spray(self, x, y, vx, vy, count, material, spread):
        created = self.sb.ledger.created
        assert self.call("spray", x, y, vx, vy, count, material, spread=spread) == count
        assert self.sb.ledger.created == created + count

    @precondition(_playing)
    @rule(fire=st.sampled_from([True, True, False]), aim_x=st.floats(-100, W + 100),
          aim_y=st.floats(-100, H + 100), switch=st.sampled_from([0, 0, 1, -1]))
    def fire(self, fire, aim_x, aim_y, switch):
        self.set_intent(fire=fire, aim_x=aim_x, aim_y=aim_y, switch=switch)

    @precondition(lambda self: _playing(self) and np.count_nonzero(self.sb.terrain.material) > 0)
    @rule(data=st.data(), switch=st.sampled_from([0, 1, -1]))
    def fire_at_the_terrain(self, data, switch):
        """Fire at a solid cell (so bullets hit something): the rifle, shotgun,
        penetrator or bouncer, whichever ``switch`` leaves in hand."""
        solid = np.flatnonzero(self.sb.terrain.material)
        cell = int(solid[data.draw(st.integers(0, len(solid) - 1), label="cell")])
        self.set_intent(fire=True, aim_x=cell % W + 0.5, aim_y=cell // W + 0.5, switch=switch)

    @precondition(_playing)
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

    @precondition(_playing)
    @rule(move=st.sampled_from([-1, 0, 1]), jump=st.booleans(), spray=st.booleans(), spray_material=MATERIAL)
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
        # Only the machine's sandbox is saved and loaded; the scalar twin runs on unbroken,
        # so the hash invariant also checks that the loaded copy continues identically.
        self.saves += 1
        path = os.path.join(self.folder, f"{self.saves}.save")
        self.sb.save(path)
        # the docs examples are not installed plugins: the loader is given them
        loaded = Sandbox.load(path, plugins=list(self.plugin_set.plugins))
        try:
            assert loaded.state_hash() == self.sb.state_hash()
            assert loaded.census() == self.sb.census() and loaded.systems == self.sb.systems
            if self.plugin_set.game:
                with loaded.world():
                    esper.add_component(self.player, Controlled(self.controller))
                assert loaded.state_hash() == self.sb.state_hash()  # a controller is not state
        except BaseException:
            loaded.close()
            raise
        self.sb.close()
        self.sb = loaded

    # ---------------------------------------------------------- invariants
    @invariant()
    def ledger_balances(self):
        if self.sb is not None:
            assert_ledger_balances(self.sb)

    @invariant()
    def everything_is_finite(self):
        if self.sb is None:
            return
        pixels = self.sb.pixels
        for name in PIXEL_COLUMNS:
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
    def pixels_are_in_the_live_region(self):
        if self.sb is None or len(self.sb.pixels) == 0:
            return
        p = self.sb.pixels
        # Escaped pixels are dropped at the end of each step; fresh ones are in the world.
        assert ((p.x >= 0) & (p.x < W) & (p.y >= -H) & (p.y < H)).all()

    @invariant()
    def terrain_is_consistent(self):
        if self.sb is not None:
            self.sb.terrain.check_consistency()

    @invariant()
    def the_player_is_still_there(self):
        if _playing(self):
            players = entities_with(self.sb, Player, Position)
            assert [entity for entity, _ in players] == [self.player]

    @invariant()
    def the_scalar_twin_agrees(self):
        if self.sb is not None:
            assert self.twin.state_hash() == self.sb.state_hash(), (
                "the scalar twin (never saved) and the machine's sandbox diverged")

    # ------------------------------------------------------------ teardown
    def teardown(self):
        for sb in (self.sb, self.twin):
            if sb is not None:
                sb.close()
        self.sb = self.twin = None
        shutil.rmtree(self.folder, ignore_errors=True)


def machine_for(name: str, plugin_set: PluginSet) -> type[SandboxMachine]:
    """The machine over ``plugin_set``, with its hypothesis settings."""
    machine = type(f"SandboxMachine_{name}", (SandboxMachine,), {"plugin_set": plugin_set})
    machine.TestCase.settings = settings(
        settings.default, deadline=None, stateful_step_count=plugin_set.steps,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
    return machine


TestCorePhysicsMachine = pytest.mark.slow(machine_for("core_physics", CORE_PHYSICS).TestCase)
TestFullGameMachine = pytest.mark.slow(machine_for("full_game", FULL_GAME).TestCase)
