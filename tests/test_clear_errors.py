"""Clear errors: a bad value fails where it is made or fails only its own step (the sandbox
recovers), and a query out of range is a ValueError, never an overflow or index error.
Scene-file cases are in test_scene_bad_input.py, replay cases in test_replay_corruption.py,
memory bounds in test_memory_bounds.py."""

from __future__ import annotations

import math

import esper
import numpy as np
import pytest

from pixel_terrain.components import Bullet, Controlled, Intent, Player, Position, Sprayer, Velocity, Weapon
from pixel_terrain.engine import Sandbox, StepError
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.engine.world.terrain import Terrain
from pixel_terrain.systems.emitters import Emitter, ScriptedExplosion, emitters_plugin
from pixel_terrain.systems.game import FixedController, entities_with, game_plugin, spawn_player
from pixel_terrain.systems.scenes import load_scene


def _pixels_state(sb: Sandbox) -> dict[str, np.ndarray]:
    return sb.pixels.snapshot()


# ------------------------------------------------------------ mid-step failures
def test_a_sprayer_set_to_a_material_the_scene_lacks_fails_the_step_cleanly_and_retries_move_nothing():
    """Before: pixels were integrated, then the sprayer raised before collision, and every
    retry moved them again (through a wall).  Now the intent is refused in the input
    phase, the step is undone, and retries change nothing."""
    with load_scene("bounce-lab") as sb:
        (player, _), = entities_with(sb, Player, Position)
        sb.step(30)  # the hose has pixels in flight
        assert len(sb.pixels) > 0
        with sb.world():
            esper.add_component(player, Controlled(FixedController(
                Intent(aim_x=600, aim_y=400, spray=True, spray_material="glue"))))
        before, pixels = sb.state_hash(), _pixels_state(sb)
        for _ in range(3):
            with pytest.raises(StepError, match="system 'read_intents' .*intent.spray_material must be one of") \
                    as raised:
                sb.step()
            assert isinstance(raised.value.__cause__, ValueError)
            assert sb.state_hash() == before
            assert all(np.array_equal(pixels[k], v) for k, v in _pixels_state(sb).items())
        assert sb.census().balanced


def test_a_nan_aim_is_refused_where_the_intent_is_made():
    for field in ("aim_x", "aim_y"):
        with pytest.raises(ValueError, match=f"Intent.{field} must be a finite number"):
            Intent(**{field: math.nan})
    with pytest.raises(ValueError, match="Intent.move must be an int in -1..1"):
        Intent(move=2)
    with pytest.raises(ValueError, match="Intent.fire must be True or False"):
        Intent(fire="yes")


class _NanController:
    """A controller handing over an intent whose aim was set to NaN after it was made."""

    bad = False

    def intent(self, sandbox: object, entity: int) -> Intent:
        intent = Intent(fire=True, aim_x=70, aim_y=50)
        if self.bad:
            intent.aim_x = math.nan  # assignment is not re-checked, the input phase is
        return intent


def test_a_nan_aim_from_a_controller_fails_the_step_and_the_sandbox_recovers():
    """Before: a NaN aim fired a NaN bullet and every later step failed for good."""
    with Sandbox(80, 60, seed=2, plugins=[physics_plugin, game_plugin]) as sb:
        sb.paint_rect(0, 45, 80, 15, "dirt")
        controller = _NanController()
        player = spawn_player(sb, 20, 30, controller)
        sb.step(2)
        controller.bad = True
        before = sb.state_hash()
        with pytest.raises(StepError, match="read_intents.*Intent.aim_x must be a finite number"):
            sb.step()
        assert sb.state_hash() == before
        with sb.world():
            esper.add_component(player, Controlled(FixedController(Intent(aim_x=70, aim_y=50, fire=True))))
        sb.step(30)
        assert sb.census().balanced and sb.clock.steps == 32


def test_a_nan_aim_assigned_to_an_uncontrolled_intent_fails_only_its_step():
    with Sandbox(80, 60, seed=2, plugins=[physics_plugin, game_plugin]) as sb:
        sb.paint_rect(0, 45, 80, 15, "dirt")
        player = spawn_player(sb, 20, 30)
        with sb.world():
            intent = esper.component_for_entity(player, Intent)
        intent.fire, intent.aim_x = True, math.nan
        before = sb.state_hash()
        with pytest.raises(StepError, match="fire_weapons.*intent aim must be finite"):
            sb.step()
        assert sb.state_hash() == before
        intent.aim_x = 70.0
        sb.step(5)
        assert entities_with(sb, Bullet) or sb.resource("explosions") or sb.census().balanced


def test_an_emitter_of_air_in_the_world_fails_its_step_instead_of_breaking_the_ledger():
    """Before: emitting air counted pixels as created that never existed."""
    with Sandbox(40, 30, seed=1, plugins=[physics_plugin, emitters_plugin]) as sb:
        with sb.world():
            esper.create_entity(Emitter(5, 5, rate=600, material="air"))
        with pytest.raises(StepError, match="system 'emit' .*emitter material must be solid, got air"):
            sb.step()
        assert sb.census().balanced and sb.census().created == 0


@pytest.mark.parametrize("make, message", [
    (lambda: Weapon(fire_interval=0), "Weapon.fire_interval"),
    (lambda: Weapon(pellets=0), "Weapon.pellets must be an int in 1..1000"),
    (lambda: Weapon(muzzle_speed=math.inf), "Weapon.muzzle_speed"),
    (lambda: Sprayer(interval=0), "Sprayer.interval"),
    (lambda: Sprayer(min_speed=3000, max_speed=2000), "Sprayer.min_speed must be <= max_speed"),
    (lambda: Sprayer(count=-1), "Sprayer.count"),
    (lambda: Bullet(radius=math.nan), "Bullet.radius"),
    (lambda: Position(math.nan, 0), "Position.x"),
    (lambda: Velocity(0, 1e300), "Velocity.vy"),
    (lambda: Emitter(0, 0, rate=-5), "Emitter.rate"),
    (lambda: Emitter(0, 0, material=None), "Emitter.material must be a material name or id"),
    (lambda: ScriptedExplosion(at=math.nan, x=0, y=0, radius=1), "ScriptedExplosion.at"),
], ids=["interval-0", "pellets-0", "inf-muzzle", "spray-interval-0", "min-over-max", "count", "nan-radius",
        "nan-position", "huge-velocity", "negative-rate", "material-none", "nan-time"])
def test_components_refuse_bad_parameters_when_made(make, message):
    with pytest.raises(ValueError, match=message.replace(".", r"\.").replace("(", r"\(")):
        make()


def test_components_accept_numpy_scalars_and_store_plain_numbers():
    weapon = Weapon(fire_interval=np.float32(0.25), pellets=np.int64(3))
    assert weapon.fire_interval == 0.25 and type(weapon.pellets) is int
    assert Position(np.int32(3), np.float64(4.5)) == Position(3.0, 4.5)


def test_spawn_player_refuses_a_nan_position_and_a_source_without_intent():
    with Sandbox(40, 30, plugins=[physics_plugin, game_plugin]) as sb:
        before = sb.state_hash()
        with pytest.raises(ValueError, match="Position.x must be a finite number"):
            spawn_player(sb, math.nan, 5)
        with pytest.raises(ValueError, match="source must have an intent"):
            spawn_player(sb, 5, 5, object())
        assert sb.state_hash() == before and not entities_with(sb, Position)


# ------------------------------------------------------------ unclear errors
def test_dt_beyond_float_range_is_a_value_error_not_overflow():
    with pytest.raises(ValueError, match="dt must be a finite number of seconds"):
        Sandbox(10, 10, dt=10 ** 400)


def test_dt_as_a_numpy_scalar_is_accepted():
    with Sandbox(10, 10, dt=np.float32(0.01)) as sb:
        assert sb.dt == float(np.float32(0.01))
    with Sandbox(10, 10, dt=np.float64(0.02), gravity=np.float32(500)) as sb:
        assert sb.advance(np.float64(0.05)) == 2


def test_terrain_normal_at_infinity_is_a_value_error_not_overflow():
    with pytest.raises(ValueError, match="x must be an integer cell coordinate, got inf"):
        Terrain(20, 20).normal(math.inf, 5)


def test_terrain_normal_of_a_string_is_refused():
    with pytest.raises(ValueError, match="x must be an integer cell coordinate, got '5'"):
        Terrain(20, 20).normal("5", 5)


def test_terrain_is_solid_at_a_fractional_cell_is_a_value_error_not_index_error():
    terrain = Terrain(20, 20)
    with pytest.raises(ValueError, match="x must be an integer cell coordinate, got 1.5"):
        terrain.is_solid(1.5, 5)
    with pytest.raises(ValueError, match="y must be an integer cell coordinate"):
        terrain.is_solid(1, None)
    with pytest.raises(ValueError, match="xs must be integer cell coordinates"):
        terrain.are_solid([0.5], [1])


def test_terrain_normals_at_1e30_is_a_value_error_not_overflow():
    with pytest.raises(ValueError, match="xs must be integer cell coordinates in -2\\*\\*40..2\\*\\*40"):
        Terrain(20, 20).normals([1e30], [5])
    with pytest.raises(ValueError, match="ys must be integer cell coordinates"):
        Terrain(20, 20).normals([1], [math.nan])


def test_terrain_queries_accept_numpy_scalars_and_integral_floats():
    terrain = Terrain(20, 20)
    terrain.write(np.array([5 + 5 * 20]), 1, 0xFF00FF00)
    assert terrain.is_solid(np.int64(5), np.uint8(5)) and terrain.is_solid(5.0, np.float32(5))
    assert terrain.normal(np.int32(5), 6.0) == terrain.normal(5, 6)
    nx, ny = terrain.normals(np.array([5.0, 4.0]), np.array([6, 5], dtype=np.int16))
    assert nx.shape == (2,) and np.isfinite(nx).all() and np.isfinite(ny).all()
    assert terrain.are_solid(np.array([5], dtype=np.uint64), [5]).tolist() == [True]
    assert not terrain.is_solid(-(1 << 40), 1 << 40)  # far outside is air, not an error
