"""The compiled kernel path: it is the scalar twins compiled, "auto" picks it, and the
engine runs without numba.

Bit-for-bit agreement of all three paths on random scenes is tested beside the other
twin tests (test_sandbox, test_materials, test_numerical_stability, test_property_mask all run
every path in ``strategies.KERNELS``).
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest
from strategies import NO_NUMBA

from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.kernels import compiled as compiled_module
from pixel_terrain.engine.kernels.carve import (blast_cells_scalar, blast_surface_scalar, debris_motion_scalar,
                                                remove_cells_scalar)
from pixel_terrain.engine.kernels.deposit import deposit_cells, nearest_free_cell
from pixel_terrain.engine.kernels.normals import normal_scalar
from pixel_terrain.engine.physics import integrate_scalar, respond_scalar, unbury_scalar
from pixel_terrain.engine.kernels.raycast import clip_steps_scalar, raycast_first_hit_scalar, raycast_pixels_scalar
from pixel_terrain.engine.sandbox import resolve_kernels
from pixel_terrain.engine.world.terrain import account_written_scalar, summed_area_rows_scalar


def test_the_batch_twins_are_registered():
    registered = compiled_module.twins()
    for fn in (integrate_scalar, raycast_pixels_scalar, respond_scalar, unbury_scalar,
               blast_cells_scalar, blast_surface_scalar, remove_cells_scalar, debris_motion_scalar,
               account_written_scalar,
               summed_area_rows_scalar):
        assert fn in registered, fn.__name__


@NO_NUMBA
def test_compiled_kernels_are_the_scalar_twins_themselves():
    """One code: each compiled kernel wraps the twin's own code object (no second copy),
    and the functions a twin calls are compiled along with it."""
    with Sandbox(32, 16, kernels="compiled") as sb:
        sb.paint_rect(0, 10, 32, 6, "dirt")
        sb.spray(16, 2, 300, 900, 30, "sand", spread=0.5)
        sb.explode(8, 10, 4)
        sb.step(30)
    for fn in (integrate_scalar, raycast_pixels_scalar, respond_scalar, unbury_scalar,
               raycast_first_hit_scalar, clip_steps_scalar, normal_scalar, deposit_cells, nearest_free_cell,
               blast_cells_scalar, blast_surface_scalar, remove_cells_scalar, debris_motion_scalar):
        kernel = compiled_module.compiled(fn)
        assert kernel.py_func.__code__ is fn.__code__, fn.__name__
        assert kernel.targetoptions.get("fastmath", False) is False
    assert sb.terrain.accounting is compiled_module.compiled(account_written_scalar)
    assert sb.terrain.summed_area_rows is compiled_module.compiled(summed_area_rows_scalar)
    respond = compiled_module.compiled(respond_scalar)
    assert respond.py_func.__globals__["normal_scalar"] is compiled_module.compiled(normal_scalar)


@NO_NUMBA
def test_auto_picks_compiled_when_numba_imports():
    assert resolve_kernels("auto") == "compiled"
    with Sandbox(8, 8) as sb:
        assert sb.kernels.name == "compiled"


def test_unknown_kernels_name_the_choices():
    with pytest.raises(ValueError, match="kernels must be one of .*'compiled'"):
        Sandbox(8, 8, kernels="numba")


@pytest.mark.slow
def test_the_engine_works_without_numba(tmp_path):
    """With numba unimportable, "auto" is "vector", "compiled" raises a clear error, the
    scalar and vector paths agree, and a save made with compiled kernels loads."""
    script = textwrap.dedent(f"""
        import sys
        sys.modules["numba"] = None  # import numba now raises ImportError
        from pixel_terrain.engine import Sandbox
        from pixel_terrain.engine.kernels.compiled import available
        assert not available()
        hashes = []
        for kernels in ("auto", "vector", "scalar"):
            with Sandbox(48, 32, seed=5, kernels=kernels) as sb:
                assert sb.kernels.name == ("vector" if kernels == "auto" else kernels)
                sb.paint_rect(0, 20, 48, 12, "dirt")
                sb.spray(24, 4, 400, -300, 40, "sand", spread=0.8)
                sb.explode(12, 20, 6)
                sb.step(40)
                hashes.append(sb.state_hash())
        assert len(set(hashes)) == 1, hashes
        try:
            Sandbox(8, 8, kernels="compiled")
        except ValueError as error:
            assert "numba" in str(error) and "fast" in str(error), error
        else:
            raise AssertionError("kernels='compiled' without numba must raise")
        from pixel_terrain.engine.kernels.paths import CompiledKernels
        with Sandbox(8, 8, kernels="vector") as sb:
            sb.kernels = CompiledKernels()  # as if saved on a machine with numba (never run here)
            sb.save({str(tmp_path / "game.save")!r})
        with Sandbox.load({str(tmp_path / "game.save")!r}) as loaded:
            assert loaded.kernels.name == "vector"
        assert "numba" not in [name for name, module in sys.modules.items() if module is not None]
        print("ok")
    """)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().endswith("ok")


@NO_NUMBA
def test_the_cache_directory_follows_the_code(tmp_path, monkeypatch):
    """The cache lives under a fingerprint of the twins' code and constants: a change to
    any function a kernel calls moves it (numba alone would load a stale kernel)."""
    closure = compiled_module._closure([respond_scalar])
    assert normal_scalar in closure and nearest_free_cell in closure and deposit_cells in closure
    before = compiled_module._fingerprint(closure)
    assert compiled_module._fingerprint(closure) == before
    changed = [fn if fn is not normal_scalar else clip_steps_scalar for fn in closure]
    assert compiled_module._fingerprint(changed) != before
    monkeypatch.setenv("PIXEL_TERRAIN_CACHE", str(tmp_path))
    assert compiled_module.cache_root() == tmp_path


def test_prange_is_range_in_plain_python():
    """The scalar path runs the parallel twins' loops as plain ``range`` loops."""
    assert compiled_module.prange is range
    assert compiled_module.is_parallel(integrate_scalar)
    assert compiled_module.is_parallel(raycast_pixels_scalar)
    assert not compiled_module.is_parallel(respond_scalar)


def _thread_scene(seed: int, kernels: str = "compiled") -> Sandbox:
    sb = Sandbox(256, 128, seed=seed, destruction_resolution=1, kernels=kernels)
    sb.paint_rect(0, 64, 256, 64, "dirt")
    sb.paint_rect(100, 40, 30, 24, "rock")
    for x in (30, 90, 170, 230):
        sb.explode(float(x + seed), 64.0, 14.0)
    sb.spray(60, 10, 400, -150, 400, "sand", spread=0.6)
    return sb


@NO_NUMBA
@pytest.mark.parametrize("fuse", [True, False], ids=["fused", "per-phase"])
@pytest.mark.parametrize("seed", [0, 5])
def test_the_parallel_phases_do_not_depend_on_the_thread_count(seed, fuse, monkeypatch):
    """integrate and the ray walk run on every core (numba.prange) over enough pixels
    (here over any number), fused or per phase: the state after many steps is the same
    with 1 and with 2 threads, and the same as on the numpy path."""
    import numba

    monkeypatch.setattr(compiled_module, "PARALLEL_MIN_ROWS", 0)
    for fn in (integrate_scalar, raycast_pixels_scalar):
        assert compiled_module.compiled_for(fn, 0).targetoptions.get("parallel") is True
        assert compiled_module.compiled_for(fn, 0).py_func.__code__ is fn.__code__
        assert not compiled_module.compiled(fn).targetoptions.get("parallel")
    before = numba.get_num_threads()
    hashes = {}
    try:
        for threads in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
            numba.set_num_threads(threads)
            with _thread_scene(seed) as sb:
                sb.kernels.fuses = fuse
                sb.step(90)
                assert sb.census().balanced
                hashes[threads] = sb.state_hash()
    finally:
        numba.set_num_threads(before)
    with _thread_scene(seed, "vector") as sb:
        sb.step(90)
        hashes["vector"] = sb.state_hash()
    assert len(set(hashes.values())) == 1, hashes


@NO_NUMBA
def test_leaves_are_compiled_without_reference_counts_and_return_no_array():
    """A leaf helper (``compiled.leaf``) is compiled with numba's reference counting off:
    sound only while it returns no array (its caller would drop a count it never took)."""
    from numba.core import types

    def holds_array(kind: object) -> bool:
        if isinstance(kind, types.Optional):
            return holds_array(kind.type)
        if isinstance(kind, types.BaseTuple):
            return any(holds_array(part) for part in kind.types)
        return isinstance(kind, types.Buffer)

    assert holds_array(types.Optional(types.UniTuple(types.int64[:], 2)))  # the check can fail
    with Sandbox(48, 24, kernels="compiled") as sb:
        sb.paint_rect(0, 14, 48, 10, "dirt")
        sb.spray(24, 2, 300, 900, 60, "sand", spread=0.5)
        sb.explode(10, 14, 5)
        sb.paint_rect(20, 0, 4, 24, "dirt")  # buries pixels in flight: unbury searches
        sb.step(40)
    signatures = compiled_module.leaf_signatures()
    for fn in (raycast_first_hit_scalar, normal_scalar):
        assert compiled_module.is_leaf(fn) and fn in signatures, fn.__name__
    for fn, found in signatures.items():
        kernel = compiled_module.compiled(fn)
        assert kernel.targetoptions.get("_nrt") is False or not compiled_module._leaves_supported(), fn.__name__
        for _, returned in found:
            assert not holds_array(returned), (fn.__name__, returned)
