"""Regression pins: the ``state_hash`` of a few scenarios, on every kernel path.

This is the one module where literal results are right.  The engine is being
restructured (kernels chosen once, a slimmer Sandbox, scene facts out of the core)
under the rule that no simulation result changes; these digests were computed on the
code before that restructuring and pinned here so that any change to what a step
computes -- or to what the state hash covers -- shows up as a failure.  If a change of
results is ever intended, re-pin the values in the same commit and say why.

Re-pinned once, on purpose, for granular flow at a speed in px/s
(``docs/rules/granular-flow.md``): settling runs ``settle_rate`` passes per simulated
second instead of one per step, a loose cell over a shaft of air falls as a pixel, and
``settle_rate`` joined the state hash's header.

Re-pinned for bounces at the time of impact (``Sandbox(contact="impact")``, the
default; ``docs/rules/physics.md``): a bouncing pixel is reflected where the step's
parabola entered the hit cell and flies the rest of the step, and ``contact`` joined
the header.  The fixture save loads with the seed's ``contact="cell"`` (it predates the
option), so only the header changed its digests.

Each scenario is checked at a few points of its run (pixels in flight, after impacts,
settled) and on the "scalar", "vector" and "compiled" paths, which must all give the
same digest.  The scenarios are small so the module stays fast.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from pixel_terrain.components import Intent
from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.systems.game import FixedController, game_plugin, spawn_player
from pixel_terrain.systems.scenes import load_scene
from pixel_terrain.systems.weapons import ALL_WEAPON_PLUGINS

from strategies import KERNEL_PARAMS, KERNEL_PARAMS_SCALAR_SLOW

FIXTURES = Path(__file__).resolve().parent / "fixtures"


def _blast_spray_settle(kernels: str, tmp_path: Path) -> Iterator[str]:
    """Dirt and a sand heap, a blast in them, sand sprayed over it, stepped until it settles."""
    with Sandbox(96, 64, seed=11, kernels=kernels) as sb:
        sb.paint_rect(0, 40, 96, 24, "dirt")
        sb.paint_rect(30, 30, 20, 10, "sand")
        sb.explode(40, 42, 9)
        sb.spray(20.5, 10.5, 150.0, -200.0, 60, "sand", spread=0.8)
        for steps in (5, 25, 60):
            sb.step(steps)
            yield sb.state_hash()


def _player_fires(kernels: str, tmp_path: Path) -> Iterator[str]:
    """The game with every shipped weapon: a player standing on dirt fires at the ground."""
    with Sandbox(240, 120, seed=3, kernels=kernels,
                 plugins=[physics_plugin, game_plugin, *ALL_WEAPON_PLUGINS]) as sb:
        sb.paint_rect(0, 70, 240, 50, "dirt")
        spawn_player(sb, 40, 50, FixedController(Intent(aim_x=110, aim_y=80, fire=True)))
        for steps in (10, 20, 30):
            sb.step(steps)
            yield sb.state_hash()


def _shipped_scene(kernels: str, tmp_path: Path) -> Iterator[str]:
    """The shipped "artillery" scene through its first scripted explosion."""
    with load_scene("artillery", kernels=kernels) as sb:
        yield sb.state_hash()
        for steps in (35, 10):
            sb.step(steps)
            yield sb.state_hash()


def _mid_flight(sb: Sandbox) -> None:
    sb.paint_rect(0, 44, 96, 20, "rock")
    sb.paint_rect(10, 36, 40, 8, "sand")
    sb.explode(30, 40, 7)
    sb.spray(70.5, 8.5, -120.0, 0.0, 40, "sand", spread=0.5)
    sb.step(8)


def _loaded_and_stepped(path: Path) -> Iterator[str]:
    with Sandbox.load(str(path)) as loaded:
        yield loaded.state_hash()
        loaded.step(30)
        yield loaded.state_hash()


def _saved_and_loaded(kernels: str, tmp_path: Path) -> Iterator[str]:
    """A run saved with 104 pixels in flight, loaded back and stepped on."""
    with Sandbox(96, 64, seed=7, kernels=kernels) as sb:
        _mid_flight(sb)
        sb.save(str(tmp_path / "mid-flight.save"))
    yield from _loaded_and_stepped(tmp_path / "mid-flight.save")


SCENARIOS: dict[str, tuple[Callable[[str, Path], Iterator[str]], list[str]]] = {
    # Every scenario re-pinned for structural support (engine.kernels.support): materials
    # gained ``bearing`` (the hash covers the table), rock's rubble a 40° repose, and what
    # a blast leaves unsupported falls.  All three kernel paths agree.
    # Every scenario re-pinned when strength became hardness and debris an ejecta curtain
    # (engine.kernels.carve): the craters, the debris and the hashed options changed on purpose.
    "blast, spray and settle": (_blast_spray_settle, [
        "2eea47ab83a7f7db6655500b8738c7f1", "3a5bb40a823abac9bdfdc214fa3d9adf", "d93035324196e79e4355eae78660bb43",
    ]),
    # Re-pinned when players learned to climb: the Player component gained the climb,
    # footprint and knockback fields (the hash covers them), the box rests on its
    # narrowed footprint and blasts push it.  All three kernel paths agree.
    "player fires": (_player_fires, [
        # with the Weapon (gravity_scale, debris_speed) and Intent (select) fields too (the simulation is main's)
        "f3495ef601c74bf9b832778562752c45", "78caade1cb4c11e731432a6cdab77067", "6a8bb0e67b73971356c018c26f57e432",
    ]),
    "shipped scene": (_shipped_scene, [
        "cf1c5dd590578a09aadaae15a3e6ef9b", "78f9bb5f0de4997e4f7350010da54004", "36455da4526512603d4c16011ce1a428",
    ]),
    "saved and loaded": (_saved_and_loaded, [
        "5379525e6f6840c3384c7f2d71254e7a", "5307d258c5adc499dd826173478722bf",
    ]),
}
#: ``fixtures/mid-flight.save`` loaded and stepped: it was written before hardness craters,
#: so it continues with the seed's chance rule it ran under (crater="chance"), and its
#: state (a porous crater) is not a fresh run's any more.
# (Its 8 steps ran under one settle pass a step: its digests are not the fresh run's.)
# Written before structural support, its rows load with today's bearing and repose
# (engine.io.persist): re-pinned, as the table the hash covers changed.
FIXTURE_PINS = ["914e43c730e14f59395c01a223c19e3b", "d8537b214c5e3beaf1b02377d5c33782"]


def _pinned_runs() -> Iterator[object]:
    """(scenario, kernels) pairs; the game and the shipped scene take seconds on the
    scalar path, which leaves them out of the fast loop there."""
    for scenario in SCENARIOS:
        heavy = scenario in ("player fires", "shipped scene")
        for param in KERNEL_PARAMS_SCALAR_SLOW if heavy else KERNEL_PARAMS:
            kernels, marks = (param, ()) if isinstance(param, str) else (param.values[0], param.marks)
            yield pytest.param(scenario, kernels, marks=marks, id=f"{scenario}-{kernels}")


@pytest.mark.parametrize("scenario, kernels", list(_pinned_runs()))
def test_state_hashes_are_unchanged(scenario: str, kernels: str, tmp_path: Path) -> None:
    run, pinned = SCENARIOS[scenario]
    assert list(run(kernels, tmp_path)) == pinned


def test_a_save_written_before_the_restructuring_loads_and_steps_on_identically() -> None:
    """``fixtures/mid-flight.save`` is the "saved and loaded" run's file as the code before
    the restructuring wrote it (kernels="vector"): it must still load, under the crater
    rule it was made with, and step on to the same digests every time."""
    with Sandbox.load(str(FIXTURES / "mid-flight.save")) as loaded:
        assert loaded.crater == "chance"
    assert list(_loaded_and_stepped(FIXTURES / "mid-flight.save")) == FIXTURE_PINS


def test_a_scene_hashes_alike_wherever_its_file_lies(tmp_path: Path) -> None:
    """The scene's folder is not state: a copy elsewhere is the same world (a replay
    recorded in one clone verifies in another)."""
    from pixel_terrain.systems.scenes import scene_path
    text = scene_path("artillery").read_text()
    hashes = []
    for folder in ("one", "two/deeper"):
        copy = tmp_path / folder / "artillery.toml"
        copy.parent.mkdir(parents=True)
        copy.write_text(text)
        with load_scene(str(copy), kernels="vector") as sb:
            sb.step(5)
            hashes.append(sb.state_hash())
    assert hashes[0] == hashes[1]
