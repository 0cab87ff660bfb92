"""The state hash covers every component of the state: a change to any one of them --
made past the API, so that nothing else changes with it -- changes the hash."""

from __future__ import annotations

from collections.abc import Callable

import esper
import numpy as np
import pytest

from pixel_terrain.components import Intent, Position
from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.systems.game import FixedController, game_plugin, spawn_player


def _sandbox() -> Sandbox:
    sb = Sandbox(96, 64, seed=4, settle=True, plugins=[physics_plugin, game_plugin])
    sb.paint_rect(0, 40, 96, 24, "dirt")
    sb.spray(30, 10, 0, 50, 40, "sand")
    spawn_player(sb, 20, 30, FixedController(Intent()))
    sb.add_resource("score", {"points": [1, 2]})
    sb.step(5)
    return sb


def _solid_cell(sb: Sandbox) -> int:
    return int(np.flatnonzero(sb.terrain.material)[0])


def _first_position(sb: Sandbox) -> None:
    with sb.world():
        for _entity, position in sorted(esper.get_component(Position)):
            position.x += 1.0
            return


def _bump_pixel(name: str) -> Callable[[Sandbox], None]:
    def bump(sb: Sandbox) -> None:
        column = sb.pixels.column(name)
        column[0] = column[0] + 1
    return bump


def _new_entity(sb: Sandbox) -> None:
    with sb.world():
        esper.create_entity(Position(1, 1))


CHANGES: dict[str, Callable[[Sandbox], None]] = {
    "terrain material": lambda sb: sb.terrain.kernel_arrays().material.__setitem__(_solid_cell(sb), 3),
    "terrain colour": lambda sb: sb.terrain.kernel_arrays().colour.__setitem__(_solid_cell(sb), 0xFF123456),
    "loose marks": lambda sb: sb.terrain.kernel_arrays().loose.__setitem__(_solid_cell(sb), 1),
    "settle chunks": lambda sb: sb.terrain.settle_dirty.add(
        next(c for c in range(sb.terrain.chunks_wide * sb.terrain.chunks_high) if c not in sb.terrain.settle_dirty)),
    "cell overrides": lambda sb: sb.terrain.override_cells(np.array([_solid_cell(sb)]), bounciness=0.3),
    **{f"pixels {name}": _bump_pixel(name) for name in ("x", "y", "prev_x", "prev_y", "vx", "vy",
                                                           "material", "colour", "mass")},
    "entities": _first_position,
    "a new entity": lambda sb: _new_entity(sb),
    "resources": lambda sb: sb.resource("score")["points"].append(3),
    "clock steps": lambda sb: setattr(sb.clock, "steps", sb.clock.steps + 1),
    "clock leftover": lambda sb: setattr(sb.clock, "leftover", sb.clock.leftover + 1e-4),
    "rng": lambda sb: sb.rng.random(),
    "contact rule": lambda sb: setattr(sb, "contact", "cell"),
    "ledger": lambda sb: setattr(sb.ledger, "created", sb.ledger.created + 1),
    "materials": lambda sb: sb.materials.add("glass", (0xFF00FFFF,), stickiness=1.0, bounciness=0.1,
                                             strength=0.1),
}


@pytest.mark.parametrize("what", sorted(CHANGES))
def test_each_component_of_the_state_changes_the_hash(what):
    with _sandbox() as sb:
        assert len(sb.pixels) > 0 and sb.terrain.settle_dirty is not None
        before = sb.state_hash()
        assert sb.state_hash() == before  # the hash itself changes nothing
        CHANGES[what](sb)
        assert sb.state_hash() != before, f"the hash misses {what}"
