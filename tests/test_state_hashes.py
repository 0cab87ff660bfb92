"""Regression pins: the ``state_hash`` of a few scenarios, on every kernel path.

This is the one module where literal results are right.  The engine is being
restructured (kernels chosen once, a slimmer Sandbox, scene facts out of the core)
under the rule that no simulation result changes; these digests were computed on the
code before that restructuring and pinned here so that any change to what a step
computes -- or to what the state hash covers -- shows up as a failure.  If a change of
results is ever intended, re-pin the values in the same commit and say why.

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
    "blast, spray and settle": (_blast_spray_settle, [
        "d3e5ab9925db518f2b0eee5988e0fa7b", "0d0f54283b92c5b5fe4086e4093ecd30", "91abd940e16e8a5ff9930cc09911c0f8",
    ]),
    "player fires": (_player_fires, [
        "d1c03f80a92f7d309501388bb505b2fa", "dacf30904602dcc2ae6f8050fa4bf81a", "097bfa016adc8a0147179f34c1c963f5",
    ]),
    "shipped scene": (_shipped_scene, [
        "037f51d7c4dd1f061fd9b035451188b2", "c67f198c9ac7fd1c4c136b8611ae3021", "470581d2d64840e01e6a74c4b73e2137",
    ]),
    "saved and loaded": (_saved_and_loaded, [
        "e4a99410d6ee362062d7da06e1bfa40a", "54d5d4c54f1343011b510c9b2d42f726",
    ]),
}


def _pinned_runs() -> Iterator[object]:
    """(scenario, kernels) pairs; the game and the shipped scene take seconds on the
    scalar path, which leaves them out of the fast loop there."""
    for scenario in SCENARIOS:
        heavy = scenario in ("player fires", "shipped scene")
        for param in KERNEL_PARAMS_SCALAR_SLOW if heavy else KERNEL_PARAMS:
            kernels, marks = (param, ()) if isinstance(param, str) else (param.values[0], param.marks)
            yield pytest.param(scenario, kernels, marks=marks, id=f"{scenario}-{kernels}")


@pytest.mark.parametrize("scenario, kernels", _pinned_runs())
def test_state_hashes_are_unchanged(scenario: str, kernels: str, tmp_path: Path) -> None:
    run, pinned = SCENARIOS[scenario]
    assert list(run(kernels, tmp_path)) == pinned


def test_a_save_written_before_the_restructuring_loads_to_the_same_hashes() -> None:
    """``fixtures/mid-flight.save`` is the "saved and loaded" run's file as the code before
    the restructuring wrote it (kernels="vector"): it must still load, and load to the
    same state, stepping on to the same digests as a fresh save."""
    _, pinned = SCENARIOS["saved and loaded"]
    assert list(_loaded_and_stepped(FIXTURES / "mid-flight.save")) == pinned
