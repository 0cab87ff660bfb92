"""The kernel path is chosen once: ``Sandbox.kernels`` is a ``Kernels`` object whose
operations the systems call, with the broad phase only where the path has one."""

from __future__ import annotations

import numpy as np
import pytest
from strategies import KERNEL_PARAMS, NO_NUMBA, make_terrain

from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.io.persist import read_bytes
from pixel_terrain.engine.kernels import Kernels, kernels_for
from pixel_terrain.engine.kernels.compiled import compiled
from pixel_terrain.engine.kernels.raycast import NO_BROAD_PHASE
from pixel_terrain.engine.world.materials import ROCK
from pixel_terrain.engine.world.pixels import compact_scalar, splat_scalar
from pixel_terrain.engine.world.terrain import account_written_scalar


@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
def test_a_sandbox_holds_the_kernels_it_was_given_and_saves_their_name(kernels, tmp_path):
    with Sandbox(16, 16, kernels=kernels) as sb:
        assert isinstance(sb.kernels, Kernels)
        assert sb.kernels.name == kernels
        sb.save(tmp_path / "world.save")
    header, _ = read_bytes((tmp_path / "world.save").read_bytes(), "world.save")
    assert header["options"]["kernels"] == kernels  # the save format is the path's name


def test_the_reference_path_has_no_broad_phase_and_plain_python_twins():
    grid = np.zeros((24, 24), dtype=np.uint8)
    grid[16:] = ROCK
    terrain = make_terrain(grid)
    for kernels in (kernels_for("scalar"), kernels_for("vector")):
        assert kernels.occupancy_table(terrain) is NO_BROAD_PHASE
        assert kernels.first_solid_row(terrain) == 0
        assert len(kernels.block_solid_counts(terrain)) == 0
        assert kernels.compact is None and kernels.splat is None
    assert kernels_for("scalar").run(compact_scalar) is compact_scalar


@NO_NUMBA
def test_the_compiled_path_brings_the_broad_phase_and_its_compiled_loops():
    grid = np.zeros((24, 24), dtype=np.uint8)
    grid[16:] = ROCK
    terrain = make_terrain(grid)
    kernels = kernels_for("compiled")
    np.testing.assert_array_equal(kernels.occupancy_table(terrain), terrain.occupancy_table())
    assert kernels.first_solid_row(terrain) == 16
    np.testing.assert_array_equal(kernels.block_solid_counts(terrain), terrain.block_solid_counts())
    assert kernels.compact is compiled(compact_scalar)
    assert kernels.splat is compiled(splat_scalar)
    kernels.account(terrain)
    assert terrain.accounting is compiled(account_written_scalar)


def test_unknown_kernels_are_refused_by_name():
    with pytest.raises(ValueError, match="kernels must be one of"):
        kernels_for("fast")
