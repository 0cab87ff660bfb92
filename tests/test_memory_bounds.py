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
