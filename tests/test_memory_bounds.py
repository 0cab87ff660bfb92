"""Bounded memory: whole-world paint and big explosions of an 8192² world (the
documented maximum is 2^26 cells) run under a 1 GiB address-space limit.

Each check runs in a subprocess under ``resource.setrlimit(RLIMIT_AS)``, so a
regression shows as a MemoryError there rather than a machine out of memory.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.kernels import carve as carve_module
from pixel_terrain.engine.world import terrain as terrain_module

resource = pytest.importorskip("resource")

LIMIT = 1 << 30  # bytes of address space for the whole interpreter


def _run_limited(body: str) -> subprocess.CompletedProcess:
    script = textwrap.dedent(f"""
        import resource
        resource.setrlimit(resource.RLIMIT_AS, ({LIMIT}, {LIMIT}))
        from pixel_terrain.engine import Sandbox
    """) + textwrap.dedent(body)
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    return subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=300)


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="RLIMIT_AS is enforced as documented on Linux")
def test_whole_world_paint_and_a_big_explosion_of_an_8192_world_fit_in_1_gib():
    """Whole-world paint used to build int64 index grids over the world (5.6 GB peak
    for 8192²); now it works a band of rows at a time."""
    result = _run_limited("""
        sb = Sandbox(8192, 8192, seed=1)
        sb.paint_rect(0, 7936, 8192, 256, "dirt")
        assert sb.paint_rect(-5, -5, 9000, 9000, "air") == 8192 * 256   # the whole world
        sb.paint_rect(0, 7936, 8192, 256, "rock")
        launched = sb.explode(4096.0, 7936.0, 700.0)  # a 1400² box
        assert launched > 0 and sb.census().balanced
        print("ok")
    """)
    assert result.returncode == 0 and result.stdout.strip() == "ok", result.stderr[-2000:]


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="RLIMIT_AS is enforced as documented on Linux")
def test_the_limit_is_real_an_unbanded_whole_world_grid_does_not_fit():
    """The guard of the test above: building one int64 index grid over the world fails."""
    result = _run_limited("""
        import numpy as np
        sb = Sandbox(8192, 8192)
        try:
            ys, xs = np.mgrid[0:8192, 0:8192]
            flat = (xs + ys * 8192).astype(np.int64)
        except MemoryError:
            print("refused")
    """)
    assert result.stdout.strip() == "refused", result.stderr[-2000:]


@pytest.mark.parametrize("kernels", ["vector", "scalar"])
def test_banded_paint_and_carve_equal_one_band(monkeypatch, kernels):
    """Band boundaries change nothing: tiny bands give the same state as one band, and
    painting slices gives the same state as the generic journaled write path."""
    def run(generic: bool = False) -> str:
        with Sandbox(70, 50, seed=4, kernels=kernels, destruction_resolution=2) as sb:
            if generic:
                sb.terrain.begin()  # inside a transaction fill_rect goes through Terrain.write
            sb.paint_rect(3, 20, 60, 30, "dirt")
            sb.paint_rect(10, 25, 13, 7, "rock")
            sb.terrain.override_cells(np.arange(70 * 30, 70 * 31), stickiness=3.0)
            sb.paint_rect(0, 30, 70, 3, "sand")
            sb.explode(30.3, 30.7, 12.5)
            sb.paint_rect(40, 0, 9, 45, "air")
            if generic:
                sb.terrain.commit()
            sb.step(5)
            sb.terrain.check_consistency()
            return sb.state_hash()

    whole = run()
    assert run(generic=True) == whole
    monkeypatch.setattr(terrain_module, "WRITE_CELLS", 7)
    monkeypatch.setattr(carve_module, "SCAN_CELLS", 5)
    assert run() == whole


# A blast on a 2048×1024 world of dirt (and a step that carves the same queued blast)
# under address-space caps a little above what the process holds, rising until the
# call fits: every call that runs out must be undone exactly (same hash, consistent
# terrain, balanced census) and come out as a TransactionMemoryError (a StepError whose
# cause is a MemoryError, for a step) -- never a bare MemoryError from the undo.  In
# "undo" mode the cap is lowered again as the undo starts, below what the process
# holds: the undo must manage with the memory the failed call let go of.
_SWEEP = """
    import resource, sys
    from pixel_terrain.engine import Sandbox, StepError
    from pixel_terrain.engine.ecs import state
    from pixel_terrain.engine.ecs.transaction import TransactionMemoryError
    from pixel_terrain.engine.physics import physics_plugin
    from pixel_terrain.engine.world import edits
    edits.free_memory = lambda: None  # the blast's own check off: memory runs out for real
    mode, kernels = sys.argv[1], sys.argv[2]
    INFINITE = (resource.RLIM_INFINITY, resource.RLIM_INFINITY)

    def cap(extra_mb):
        size = next(int(l.split()[1]) * 1024 for l in open("/proc/self/status") if l.startswith("VmSize:"))
        resource.setrlimit(resource.RLIMIT_AS, (size + (extra_mb << 20), resource.RLIM_INFINITY))

    with Sandbox(64, 64, seed=1, kernels=kernels, plugins=[physics_plugin]) as warm:  # compile before any cap
        warm.paint_rect(0, 0, 64, 64, "dirt"); warm.spray(10, 10, 0, 0, 50, "sand"); warm.step()
        warm.explode(32, 32, 10); warm.queue_explosion(20, 20, 5); warm.step(3)
    sb = Sandbox(2048, 1024, seed=1, kernels=kernels, plugins=[physics_plugin])
    sb.paint_rect(0, 0, 2048, 1024, "dirt")
    sb.spray(10, 10, 0, 0, 500, "sand")
    sb.step()
    if mode == "step":
        sb.queue_explosion(1024, 512, 400)
    undo_cap = []
    real_rollback = state.Checkpoint.rollback
    def tight_rollback(self):
        if undo_cap:
            cap(undo_cap[0])
        return real_rollback(self)
    state.Checkpoint.rollback = tight_rollback
    before = sb.state_hash()
    ran_out = inexact = bare = 0
    for extra_mb in (range(-32, 48, 8) if mode == "undo" else range(0, 400, 12)):
        if mode == "undo":
            undo_cap[:] = [extra_mb]
        try:
            cap(24 if mode == "undo" else extra_mb)  # (undo: the blast runs out part way)
            if mode == "step":
                sb.step()
            else:
                sb.explode(1024, 512, 400)
            done = True
        except (TransactionMemoryError, StepError) as error:
            done = False
            if isinstance(error, StepError) and not isinstance(error.__cause__, MemoryError):
                raise
        except MemoryError:
            done, bare = False, bare + 1
        finally:
            resource.setrlimit(resource.RLIMIT_AS, INFINITE)
        if done:
            break
        ran_out += 1
        sb.terrain.check_consistency()
        if sb.state_hash() != before or not sb.census().balanced or sb.pixels.in_transaction:
            inexact += 1
    print("ran_out", ran_out, "inexact", inexact, "bare", bare, "done", done)
"""


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="RLIMIT_AS is enforced as documented on Linux")
@pytest.mark.parametrize("mode", ["explode", "step", "undo"])
@pytest.mark.parametrize("kernels", ["vector", pytest.param("compiled", marks=pytest.mark.skipif(
    not __import__("pixel_terrain.engine.kernels.compiled", fromlist=["available"]).available(),
    reason="numba is not installed (the 'fast' extra)"))])
def test_running_out_of_memory_in_a_blast_or_its_undo_leaves_the_world_as_it_was(mode, kernels):
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    result = subprocess.run([sys.executable, "-c", textwrap.dedent(_SWEEP), mode, kernels], capture_output=True,
                            text=True, env=env, timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    words = result.stdout.split()
    counts = dict(zip(words[::2], words[1::2]))
    assert counts["inexact"] == "0" and counts["bare"] == "0", result.stdout
    assert int(counts["ran_out"]) >= 3, result.stdout  # the caps did bite
    if mode != "undo":
        assert counts["done"] == "True", result.stdout  # and the call fits once there is room
