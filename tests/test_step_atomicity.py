"""Steps atomic against any exception at any point, interrupts included.

An interrupt (``KeyboardInterrupt``) may land anywhere in ``Sandbox.step``: while the
undo is set up, inside a system, inside a compiled kernel, while the step commits.
Whatever it hits, the sandbox comes out either as before the step or as after it --
same hash as one of the two, consistent terrain, a balanced census -- the next step
runs, and the interrupt surfaces as ``KeyboardInterrupt``.
"""

from __future__ import annotations

import threading
import time
import _thread

import numpy as np
import pytest
from strategies import KERNELS

from pixel_terrain.engine import Phase, Sandbox, StepError, system
from pixel_terrain.engine.ecs import state
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.systems.game import game_plugin


def _busy(kernels: str = "vector", extra=()) -> Sandbox:
    sb = Sandbox(96, 64, seed=7, kernels=kernels, plugins=[physics_plugin, game_plugin, *extra])
    sb.paint_rect(0, 40, 96, 24, "dirt")
    sb.spray(10, 10, 300, 0, 200, "sand", spread=0.3)
    sb.step(3)
    return sb


def _sound(sb: Sandbox, allowed: set[str]) -> None:
    assert sb.state_hash() in allowed
    sb.terrain.check_consistency()
    assert sb.census().balanced
    assert not sb.pixels.in_transaction
    sb.step()  # the next step runs


@pytest.mark.parametrize("where", ["pixels.begin", "terrain.begin", "snapshot"])
def test_an_interrupt_while_the_undo_is_set_up_leaves_a_sandbox_that_steps(monkeypatch, where):
    with _busy() as sb:
        before = sb.state_hash()
        real = {"terrain.begin": type(sb.terrain).begin, "pixels.begin": type(sb.pixels).begin}

        def interrupted(*args, **kwargs):
            raise KeyboardInterrupt

        if where == "snapshot":
            monkeypatch.setattr(state, "WorldSnapshot", interrupted)
        elif where == "terrain.begin":
            monkeypatch.setattr(type(sb.terrain), "begin", interrupted)
        else:
            def begin_then_interrupt(self):
                real["pixels.begin"](self)
                raise KeyboardInterrupt
            monkeypatch.setattr(type(sb.pixels), "begin", begin_then_interrupt)
        with pytest.raises(KeyboardInterrupt):
            sb.step()
        monkeypatch.undo()
        _sound(sb, {before})


def test_an_interrupt_while_the_step_commits_keeps_the_whole_step(monkeypatch):
    with _busy() as sb:
        with Sandbox(96, 64, seed=7, kernels="vector", plugins=[physics_plugin, game_plugin]) as twin:
            twin.paint_rect(0, 40, 96, 24, "dirt")
            twin.spray(10, 10, 300, 0, 200, "sand", spread=0.3)
            twin.step(4)
            after = twin.state_hash()
        real_commit = type(sb.terrain).commit

        def commit_then_interrupt(self):  # a Ctrl-C arrives while the step commits
            _thread.interrupt_main()
            real_commit(self)

        monkeypatch.setattr(type(sb.terrain), "commit", commit_then_interrupt)
        with pytest.raises(KeyboardInterrupt):
            sb.step()
        monkeypatch.undo()
        _sound(sb, {after})


def test_an_interrupt_inside_a_compiled_kernel_surfaces_as_keyboard_interrupt():
    """numba reports an interrupt that lands in compiled code as a SystemError whose
    context is the KeyboardInterrupt: the step passes the interrupt on, not a StepError."""
    def compiled_like(sb: Sandbox) -> None:
        if sb.clock.steps == 4:
            try:
                raise KeyboardInterrupt
            except KeyboardInterrupt:
                # (numba's way: the interrupt stays the context, not the cause)
                raise SystemError("<built-in function> returned a result with an exception set")  # noqa: B904

    def plugin(sb: Sandbox) -> None:
        sb.add_system(system(phase=Phase.RESPOND, name="compiled_like")(compiled_like))

    with _busy(extra=[plugin]) as sb:
        sb.step()
        before = sb.state_hash()
        with pytest.raises(KeyboardInterrupt):
            sb.step()
        assert sb.state_hash() == before


@pytest.mark.slow
@pytest.mark.parametrize("kernels", KERNELS)
def test_a_timer_interrupt_anywhere_in_a_step_is_undone_or_the_step_stands(kernels):
    """Hundreds of interrupts at random moments in ``step()``: each leaves the sandbox as
    a twin that never was interrupted, before or after the step (the hash, consistent
    terrain, a balanced census), and it steps on: 0 inexact rollbacks."""
    rng = np.random.default_rng(11)
    with _busy(kernels) as sb, _busy(kernels) as twin:
        start = time.perf_counter()
        sb.step()
        twin.step()
        duration = max(time.perf_counter() - start, 1e-4)
        inexact, interrupted, surfaced_wrong = [], 0, 0
        for attempt in range(300):
            steps = sb.clock.steps
            timer = threading.Timer(float(rng.uniform(0.0, 1.3 * duration)), _thread.interrupt_main)
            try:
                timer.start()  # (a short delay lands in here)
                sb.step()
                timer.join()  # the interrupt may land here, after the step
                time.sleep(0.002)
            except KeyboardInterrupt:
                interrupted += 1
            except StepError:
                surfaced_wrong += 1
            timer.join()
            if sb.clock.steps != steps:
                twin.step()
            try:
                sb.terrain.check_consistency()
                exact = (sb.state_hash() == twin.state_hash() and sb.census().balanced
                         and not sb.pixels.in_transaction)
            except AssertionError:
                exact = False
            if not exact:
                inexact.append(attempt)
                break
        assert surfaced_wrong == 0
        assert inexact == []
        assert interrupted > 20  # the timer did land inside steps
        sb.step()
        twin.step()
        assert sb.state_hash() == twin.state_hash()


# ------------------------------------------------------------------ threads
def _game_world(seed: int) -> Sandbox:
    from pixel_terrain.components import Intent
    from pixel_terrain.systems.game import FixedController, spawn_player
    sb = Sandbox(120, 80, seed=seed, kernels="vector", plugins=[physics_plugin, game_plugin])
    sb.paint_rect(0, 50, 120, 30, "dirt")
    spawn_player(sb, 20 + seed, 40, FixedController(Intent(aim_x=100, aim_y=70, fire=True, spray=True)))
    return sb


def test_sandboxes_stepped_in_two_threads_each_run_their_own_entities():
    """esper keeps one current world per process: steps in different threads take turns
    with it, so each sandbox ends exactly as when stepped alone."""
    alone = []
    for seed in (1, 2):
        with _game_world(seed) as sb:
            sb.step(40)
            alone.append(sb.state_hash())
    worlds = [_game_world(1), _game_world(2)]
    errors: list[BaseException] = []

    def run(sb: Sandbox) -> None:
        try:
            for _ in range(40):
                sb.step()
                time.sleep(0)  # hand over between steps
        except BaseException as error:  # pragma: no cover - reported below
            errors.append(error)

    threads = [threading.Thread(target=run, args=(sb,)) for sb in worlds]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    try:
        assert errors == []
        assert [sb.state_hash() for sb in worlds] == alone
    finally:
        for sb in worlds:
            sb.close()


# ------------------------------------------------------------------ memory
def test_a_blast_that_cannot_fit_in_memory_is_refused_before_it_carves(monkeypatch):
    from pixel_terrain.engine.world import edits
    monkeypatch.setattr(edits, "free_memory", lambda: 32 << 20)  # 32 MiB left
    with Sandbox(1024, 1024, seed=3, plugins=[physics_plugin]) as sb:
        sb.paint_rect(0, 0, 1024, 1024, "dirt")
        before = sb.state_hash()
        with pytest.raises(ValueError, match="radius.*MiB"):
            sb.explode(512, 512, 2000)
        assert sb.state_hash() == before
        sb.terrain.check_consistency()
        assert sb.census().balanced
        sb.explode(512, 512, 30)  # a blast that fits goes ahead
        assert sb.census().balanced


@pytest.mark.slow
def test_a_maximal_blast_under_an_address_space_cap_is_a_clear_error(tmp_path):
    """In a child process capped a little above what the world needs: the blast is refused
    with a ValueError, nothing carved, the census balanced (not MemoryError after carving)."""
    import subprocess
    import sys
    import textwrap
    script = textwrap.dedent("""
        import resource
        from pixel_terrain.engine import Sandbox
        from pixel_terrain.engine.physics import physics_plugin
        sb = Sandbox(4096, 2048, seed=1, kernels="vector", plugins=[physics_plugin])
        sb.paint_rect(0, 0, 4096, 2048, "dirt")
        size = next(int(l.split()[1]) * 1024 for l in open("/proc/self/status") if l.startswith("VmSize:"))
        resource.setrlimit(resource.RLIMIT_AS, (size + (400 << 20), resource.RLIM_INFINITY))
        before = sb.census()
        try:
            sb.explode(2048, 1024, 5000)
        except ValueError as error:
            print("refused", sb.census() == before and sb.census().balanced, error)
        else:
            print("carved", sb.census().balanced)
    """)
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert result.stdout.startswith("refused True"), (result.stdout, result.stderr[-2000:])


def test_a_failed_step_undoes_a_systems_change_of_gravity():
    """Gravity is core state a system may write (``writes=("gravity",)``): the undo of a
    failed step puts it back, so the hash is as before the step."""

    @system(phase=Phase.INPUT, writes=("gravity",))
    def flip_gravity(sb: Sandbox) -> None:
        sb.gravity = -sb.gravity

    @system(phase=Phase.EXPLODE, reads=("gravity",))
    def then_fail(sb: Sandbox) -> None:
        raise RuntimeError("a later system fails")

    def plugin(sb: Sandbox) -> None:
        sb.add_system(flip_gravity)
        sb.add_system(then_fail)

    with Sandbox(32, 32, seed=1, kernels="vector", plugins=[physics_plugin, plugin]) as sb:
        before, gravity = sb.state_hash(), sb.gravity
        with pytest.raises(StepError):
            sb.step()
        assert sb.gravity == gravity
        assert sb.state_hash() == before
