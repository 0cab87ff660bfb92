"""The fused physics step (``engine.fusion``): when the core motion systems run as one,
and that it gives the state the per-phase systems give, bit for bit.

The plan is checked by name for the schedules that matter (the core alone, the game,
a foreign system between two phases that cuts the run or that commutes and is moved);
the states by a hypothesis test over random scenes and plugin sets, fused against per
phase, on the compiled path (and on the scalar path, where the fused twin runs as
plain Python, so the rule is held without numba too).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pixel_terrain.components import Intent
from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.ecs.schedule import Phase, system
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.systems.game import FixedController, game_plugin, spawn_player

from strategies import NO_NUMBA, compiled_available

FUSED_CORE = "integrate+raycast_collide+stick_or_bounce"


# ------------------------------------------------------------- foreign systems
@system(phase=Phase.INTEGRATE, reads=("clock",), writes=("pixels",), after=("integrate",))
def nudge(sb: Sandbox) -> None:
    """Between integrate and the ray walk, writes pixels: the run is cut after integrate."""
    if len(sb.pixels):
        sb.pixels.column("vx")[::3] += 7.0
        sb.pixels.column("x")[1::5] += 0.75


@system(phase=Phase.COLLIDE, reads=("clock",), writes=("terrain", "pixels"), after=("raycast_collide",))
def vandal(sb: Sandbox) -> None:
    """Between the ray walk and respond, writes terrain: the run is cut before respond."""
    step = sb.clock.steps
    sb.paint_rect(3 + (step * 7) % max(1, sb.terrain.width - 6), sb.terrain.height // 2 - 2, 3, 2,
                  "dirt" if step % 2 else "air")


@system(phase=Phase.COLLIDE, reads=("gravity",), writes=("tally",))
def tally(sb: Sandbox) -> None:
    """Touches nothing the core motion systems touch: moved ahead of the fused run."""
    sb.resource("tally").append(len(sb.resource("tally")))


@system(phase=Phase.COLLIDE)
def undeclared(sb: Sandbox) -> None:
    """Declares no access: never moved, so it cuts the run."""


def nudge_plugin(sb: Sandbox) -> None:
    sb.add_system(nudge)


def vandal_plugin(sb: Sandbox) -> None:
    sb.add_system(vandal)


def tally_plugin(sb: Sandbox) -> None:
    sb.add_resource("tally", [])
    sb.add_system(tally)


def undeclared_plugin(sb: Sandbox) -> None:
    sb.add_system(undeclared)


PLUGIN_SETS = {
    "core": [physics_plugin],
    "game": [physics_plugin, game_plugin],
    "nudge": [physics_plugin, nudge_plugin],
    "vandal": [physics_plugin, vandal_plugin],
    "tally": [physics_plugin, tally_plugin],
    "undeclared": [physics_plugin, undeclared_plugin],
    "nudge+vandal": [physics_plugin, nudge_plugin, vandal_plugin],
}

PATHS = ["scalar", pytest.param("compiled", marks=NO_NUMBA)]


def _plan(plugins: str, fuse: bool = True) -> list[str]:
    with Sandbox(32, 16, kernels="scalar", plugins=PLUGIN_SETS[plugins]) as sb:
        sb.kernels.fuses = fuse
        return [spec.name for spec in sb.step_plan]


# -------------------------------------------------------------------- the plan
def test_the_core_motion_systems_run_as_one_system():
    assert _plan("core") == [FUSED_CORE, "detonate", "settle"]
    assert _plan("core", fuse=False) == ["integrate", "raycast_collide", "stick_or_bounce", "detonate", "settle"]


def test_the_declared_schedule_is_unchanged_by_fusion():
    with Sandbox(32, 16, kernels="scalar") as sb:
        sb.kernels.fuses = True
        assert sb.systems == ("integrate", "raycast_collide", "stick_or_bounce", "detonate", "settle")


def test_a_system_that_writes_pixels_after_integrate_cuts_the_run_there():
    assert _plan("nudge")[:3] == ["integrate", "nudge", "raycast_collide+stick_or_bounce"]


def test_a_system_that_writes_terrain_before_respond_cuts_the_run_there():
    assert _plan("vandal")[:3] == ["integrate+raycast_collide", "vandal", "stick_or_bounce"]


def test_two_cuts_leave_every_phase_on_its_own():
    assert _plan("nudge+vandal")[:5] == ["integrate", "nudge", "raycast_collide", "vandal", "stick_or_bounce"]


def test_a_system_that_commutes_with_the_run_is_moved_ahead_of_it():
    assert _plan("tally")[:2] == ["tally", FUSED_CORE]


def test_a_system_that_declares_no_access_is_never_moved():
    plan = _plan("undeclared")
    assert plan.index("undeclared") < plan.index("stick_or_bounce")
    assert "integrate+raycast_collide" in plan


def test_the_game_keeps_the_ray_walk_and_respond_fused():
    # The game's sprayers write pixels after integrate; its bullet systems commute with the walk.
    plan = _plan("game")
    assert "raycast_collide+stick_or_bounce" in plan
    assert plan.index("integrate") < plan.index("fire_sprayers") < plan.index("raycast_collide+stick_or_bounce")


# ------------------------------------------------------------------ the states
def _scene(kernels: str, plugins: str, fuse: bool, seed: int, width: int, height: int, sprays: int,
           blasts: int, corner_safe: bool, euler: bool = False, bounce: bool = True, settle: bool = True) -> Sandbox:
    sb = Sandbox(width, height, seed=seed, kernels=kernels, plugins=PLUGIN_SETS[plugins],
                 traversal="corner-safe" if corner_safe else "bresenham", integrator="euler" if euler else "exact",
                 bounce=bounce, settle=settle)
    sb.kernels.fuses = fuse
    rng = np.random.default_rng(seed)
    sb.paint_rect(0, height // 2, width, height - height // 2, "dirt")
    sb.paint_rect(int(rng.integers(0, width)), int(rng.integers(0, height // 2)), 4, 3, "rock")
    for _ in range(sprays):
        sb.spray(float(rng.uniform(0, width)), float(rng.uniform(0, height / 3)), float(rng.uniform(-400, 400)),
                 float(rng.uniform(-300, 600)), int(rng.integers(5, 40)), "sand" if rng.random() < 0.7 else "dirt",
                 spread=float(rng.uniform(0.1, 0.6)))
    for _ in range(blasts):
        sb.explode(float(rng.uniform(0, width)), float(height / 2 + rng.uniform(-3, 3)), float(rng.uniform(2, 6)))
    if plugins == "game":
        spawn_player(sb, width / 3, 1, FixedController(Intent(aim_x=width * 0.8, aim_y=height * 0.6, fire=True,
                                                                spray=True)))
    return sb


def _hashes(kernels: str, plugins: str, fuse: bool, steps: int, **scene: object) -> list[str]:
    with _scene(kernels, plugins, fuse, **scene) as sb:  # type: ignore[arg-type]
        hashes = []
        for _ in range(steps):
            sb.step()
            hashes.append(sb.state_hash())
        census = sb.census()
        assert census.balanced, census
        return hashes


scene_parameters = st.fixed_dictionaries({
    "seed": st.integers(0, 2**31 - 1),
    "width": st.integers(24, 72),
    "height": st.integers(16, 40),
    "sprays": st.integers(0, 6),
    "blasts": st.integers(0, 3),
    "corner_safe": st.booleans(),
    "euler": st.booleans(),
    "bounce": st.booleans(),
    "settle": st.booleans(),
})


@pytest.mark.parametrize("kernels", PATHS)
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scene=scene_parameters, plugins=st.sampled_from(sorted(PLUGIN_SETS)), steps=st.integers(1, 14))
def test_fused_and_per_phase_steps_give_the_same_state_hashes(kernels, scene, plugins, steps):
    fused = _hashes(kernels, plugins, True, steps, **scene)
    per_phase = _hashes(kernels, plugins, False, steps, **scene)
    assert fused == per_phase


@NO_NUMBA
def test_a_large_fused_step_integrates_on_every_core_with_the_same_result(monkeypatch):
    """Over PARALLEL_MIN_ROWS rows the fused step runs the parallel integrator and ray walk on their own."""
    from pixel_terrain.engine.kernels import compiled as compiled_module

    monkeypatch.setattr(compiled_module, "PARALLEL_MIN_ROWS", 50)
    scene = dict(seed=3, width=64, height=32, sprays=5, blasts=1, corner_safe=False)
    assert _hashes("compiled", "core", True, 10, **scene) == _hashes("compiled", "core", False, 10, **scene)


def test_the_fused_step_is_undone_with_a_failed_step():
    """A system after the fused run raises: the step is undone, the fused writes too."""
    boom = {"on": False}

    @system(phase=Phase.EXPLODE, reads=("pixels",), writes=("tally",), after=("settle",))
    def late(sb: Sandbox) -> None:
        if boom["on"]:
            raise RuntimeError("late failure")

    def plugin(sb: Sandbox) -> None:
        sb.add_resource("tally", [])
        sb.add_system(late)

    kernels = "compiled" if compiled_available() else "scalar"
    with Sandbox(48, 24, seed=2, kernels=kernels, plugins=[physics_plugin, plugin]) as sb:
        assert FUSED_CORE in [spec.name for spec in sb.step_plan]
        sb.paint_rect(0, 12, 48, 12, "dirt")
        sb.spray(20, 4, 100, 500, 40, "sand", spread=0.4)
        sb.step(3)
        before = sb.state_hash()
        boom["on"] = True
        with pytest.raises(Exception, match="late failure"):
            sb.step()
        assert sb.state_hash() == before
        boom["on"] = False
        sb.step(5)
        assert sb.census().balanced


@pytest.mark.parametrize("fuse", [True, False], ids=["fused", "per-phase"])
def test_deposits_that_fail_midway_leave_air_where_they_wrote(fuse, monkeypatch):
    """The respond phase's deposits write air cells only, so a failure after they wrote
    and before they were recorded is undone by writing air back (nothing is copied first)."""
    from pixel_terrain.engine import physics
    from pixel_terrain.engine.ecs.transaction import StepError

    real = physics.deposit_cells
    failing = {"on": False}

    def deposit_then_fail(*args):
        result = real(*args)
        if failing["on"] and len(result[1]):
            raise MemoryError("after the deposit wrote")
        return result

    monkeypatch.setattr(physics, "deposit_cells", deposit_then_fail)
    with Sandbox(48, 24, seed=4, kernels="scalar") as sb:
        sb.kernels.fuses = fuse
        sb.paint_rect(0, 14, 48, 10, "dirt")
        sb.spray(20, 8, 0, 300, 40, "sand", spread=0.2)
        sb.step(2)
        before = sb.state_hash()
        failing["on"] = True
        for _ in range(30):
            try:
                sb.step()
            except StepError:
                break
            before = sb.state_hash()
        else:
            pytest.fail("no deposit happened")
        assert sb.state_hash() == before
        sb.terrain.check_consistency()
        failing["on"] = False
        sb.step(20)
        assert sb.census().balanced
