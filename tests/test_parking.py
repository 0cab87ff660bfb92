"""Parked waiting pixels: a moving pixel inside solid that found no free cell waits
without searching again until terrain within the search's reach is written.

A small world whose lower part is a loose sand pile (as deposits leave it) holds
pixels sprayed more than the search's reach (32 cells) below its surface: they find
no way out and park.  The tests check that they wake and leave when terrain near them
is erased or blasted, that a change far away does not wake them, that the three
kernel paths agree bit for bit with parked pixels present, that a save and load keeps
the run identical, and that an undone step puts their parking back.  (Parking
changes no result: the state hashes of tests/test_state_hashes.py are those from
before it; its cost is measured by benchmarks/waiting.py.)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pixel_terrain.engine import Sandbox, StepError, system
from pixel_terrain.engine.ecs.schedule import Phase
from pixel_terrain.engine.kernels import deposit
from pixel_terrain.engine.physics import UNBURY_REACH, parking_grid, physics_plugin, woken, woken_scalar
from pixel_terrain.engine.world.terrain import SETTLE_CHUNK, WAKE_CHUNKS, Terrain, account_written_scalar

from helpers import assert_sane
from strategies import KERNEL_PARAMS, KERNEL_PARAMS_SCALAR_SLOW, KERNELS

WIDTH, HEIGHT, SURFACE = 192, 128, 32


def _buried_pile(kernels: str = "vector", plugins: tuple = (), **options: object) -> Sandbox:
    """A loose sand pile from y = SURFACE down, with 40 pixels 56..63 cells deep in it
    around x = 64..71 (more than the search's reach from any air), parked after a step."""
    sb = Sandbox(WIDTH, HEIGHT, seed=5, kernels=kernels, plugins=(physics_plugin, *plugins), **options)
    sb.paint_rect(0, SURFACE, WIDTH, HEIGHT - SURFACE, "sand")
    sb.terrain.set_loose(sb.terrain.material != 0)
    for k in range(8):
        sb.spray(64 + k + 0.5, SURFACE + 56 + k + 0.5, 0.0, 0.0, 5, "sand")
    sb.step()
    return sb


def _inside_solid(sb: Sandbox) -> np.ndarray:
    cx = np.floor(sb.pixels.x).astype(np.int64)
    cy = np.floor(sb.pixels.y).astype(np.int64)
    return sb.terrain.are_solid(cx, cy)


def test_pixels_with_no_way_out_park_and_stay_put():
    with _buried_pile() as sb:
        assert len(sb.pixels) == 40
        assert (sb.pixels.parked != 0).all()
        assert _inside_solid(sb).all()
        before = {name: np.array(getattr(sb.pixels, name)) for name in ("x", "y", "vx", "vy", "parked")}
        sb.step(5)
        for name, column in before.items():
            np.testing.assert_array_equal(getattr(sb.pixels, name), column, err_msg=name)
        assert_sane(sb)


@pytest.mark.parametrize("kernels", KERNEL_PARAMS_SCALAR_SLOW)
def test_parked_pixels_wake_when_terrain_near_them_is_erased_and_leave(kernels):
    with _buried_pile(kernels) as sb:
        sb.paint_rect(60, 0, 16, SURFACE + 54, "air")  # a shaft from the sky down to just above them
        sb.step(40)
        assert len(sb.pixels) == 0  # out into the shaft, down it, and deposited at its foot
        assert_sane(sb)


@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
def test_parked_pixels_wake_when_a_blast_opens_the_pile_near_them_and_leave(kernels):
    with _buried_pile(kernels) as sb:
        sb.explode(68, SURFACE + 40, 24)
        assert not _inside_solid(sb).any()   # the blast's own unburial frees them at once
        assert (sb.pixels.parked == 0).all()
        assert_sane(sb)


@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
def test_parked_pixels_do_not_wake_for_changes_beyond_the_search_reach(kernels):
    # One settle pass a step: at the default rate the pile slides into the far hole
    # within these steps, and a slope retreating towards the pixels is a change near them.
    with _buried_pile(kernels, settle_rate=60.0) as sb:
        parked = np.array(sb.pixels.parked)
        # Far to the right (x >= 71 + reach, rounded out to whole chunks): erased and painted.
        # (Two chunks more: the pile's sand topples a few cells into the hole, towards them.)
        far = (71 // SETTLE_CHUNK + UNBURY_REACH // SETTLE_CHUNK + 3) * SETTLE_CHUNK
        assert far - 71 > UNBURY_REACH
        sb.paint_rect(far, SURFACE, 24, 60, "air")
        sb.paint_rect(far + 30, SURFACE + 10, 8, 8, "rock")
        assert far + 38 <= WIDTH
        deposit.WORK.reset()
        sb.step(3)
        np.testing.assert_array_equal(sb.pixels.parked, parked)  # no search ran (it would re-stamp)
        assert deposit.WORK.cells == 0
        # A change within reach that opens no way out: they search again and park again.
        sb.paint_rect(40, SURFACE + 70, 4, 4, "rock")
        sb.step()
        assert (sb.pixels.parked > parked).all()
        assert _inside_solid(sb).all()
        assert_sane(sb)


@settings(max_examples=40, deadline=None)
@given(width=st.integers(1, 150), height=st.integers(1, 150), data=st.data())
def test_a_write_wakes_exactly_the_chunks_within_reach_on_both_accountings(width, height, data):
    """A cell written stamps the near stamps of every chunk within the search's reach
    (rounded out to whole chunks), on the numpy and the compiled-loop accounting alike,
    and the vector and scalar wake tests agree."""
    x = data.draw(st.integers(0, width - 1))
    y = data.draw(st.integers(0, height - 1))
    for accounting in (None, account_written_scalar):
        terrain = Terrain(width, height)
        terrain.accounting = accounting
        parked_at = terrain.revision + 1
        terrain.write(np.array([x + y * width]), 2, 0xFF000000)
        cells_y, cells_x = np.divmod(np.arange(width * height), width)
        woke = woken(terrain, cells_x, cells_y, np.full(width * height, parked_at))
        grid = parking_grid(terrain)
        assert woke.tolist() == [woken_scalar(grid, int(cx), int(cy), parked_at)
                                 for cx, cy in zip(cells_x, cells_y)]
        # Every cell whose search square holds the written cell is woken; none whose
        # chunk is more than the reach (in chunks) away.
        reads_it = (np.abs(cells_x - x) <= UNBURY_REACH) & (np.abs(cells_y - y) <= UNBURY_REACH)
        assert woke[reads_it].all()
        far = (np.abs(cells_x // SETTLE_CHUNK - x // SETTLE_CHUNK) > WAKE_CHUNKS) | \
            (np.abs(cells_y // SETTLE_CHUNK - y // SETTLE_CHUNK) > WAKE_CHUNKS)
        assert not woke[far].any()
        assert not woken(terrain, cells_x, cells_y, np.full(width * height, terrain.revision + 1)).any()


def _scripted_run(kernels: str) -> list[tuple[str, np.ndarray]]:
    """Parked pixels through far changes, near changes, a blast and an erase: the state
    hash and the parked column after each."""
    out = []
    with _buried_pile(kernels) as sb:
        for act in (lambda: None,
                    lambda: sb.paint_rect(160, SURFACE, 20, 40, "air"),
                    lambda: sb.paint_rect(40, SURFACE + 70, 4, 4, "rock"),
                    lambda: sb.explode(20, SURFACE + 50, 14),
                    lambda: sb.paint_rect(62, SURFACE + 20, 6, 36, "air")):
            act()
            sb.step(4)
            out.append((sb.state_hash(), np.array(sb.pixels.parked)))
    return out


@pytest.mark.slow
def test_kernel_paths_agree_bit_for_bit_with_parked_pixels_present():
    runs = {kernels: _scripted_run(kernels) for kernels in ("scalar", "vector")}
    try:
        runs["compiled"] = _scripted_run("compiled")
    except ValueError:  # no numba: the two other paths still agree
        pass
    reference = runs["scalar"]
    assert (reference[0][1] != 0).all() and len(reference[0][1]) == 40
    for kernels, run in runs.items():
        for (hash_, parked), (ref_hash, ref_parked) in zip(run, reference):
            assert hash_ == ref_hash, kernels
            np.testing.assert_array_equal(parked != 0, ref_parked != 0, err_msg=kernels)


@pytest.mark.parametrize("kernels", KERNEL_PARAMS_SCALAR_SLOW)
def test_a_save_with_parked_pixels_loads_and_runs_on_identically(kernels, tmp_path: Path):
    with _buried_pile(kernels) as sb:
        path = str(tmp_path / "parked.npz")
        sb.save(path)
        with Sandbox.load(path, plugins=(physics_plugin,)) as copy:
            assert copy.state_hash() == sb.state_hash()   # the parked cache is not state
            assert (copy.pixels.parked == 0).all()        # a loaded pixel starts unparked...
            for twin in (sb, copy):
                twin.step()
            assert (copy.pixels.parked != 0).all()        # ... and parks at its first search
            assert copy.state_hash() == sb.state_hash()
            for twin in (sb, copy):
                twin.paint_rect(60, 0, 16, SURFACE + 54, "air")
                twin.step(20)
            assert copy.state_hash() == sb.state_hash()


@pytest.mark.parametrize("kernels", KERNEL_PARAMS_SCALAR_SLOW)
def test_undo_of_a_failed_step_restores_parking(kernels):
    seen = []  # (outside the sandbox: the undo puts back its attributes)

    @system(phase=Phase.EXPLODE, name="saboteur")
    def saboteur(sb: Sandbox) -> None:
        if getattr(sb, "sabotage", False):
            seen.append(np.array(sb.pixels.parked))
            raise RuntimeError("after the pixels woke")

    def saboteur_plugin(sb: Sandbox) -> None:
        sb.add_system(saboteur)

    with _buried_pile(kernels, plugins=(saboteur_plugin,)) as sb:
        parked = np.array(sb.pixels.parked)
        # A rock cell written near them (outside any step, with no unburial): the next
        # step's respond phase wakes them, they search, find nothing and park again.
        sb.terrain.write(np.array([42 + (SURFACE + 72) * WIDTH]), sb.materials.resolve("rock"), 0xFF808080)
        before = sb.state_hash()
        sb.sabotage = True
        with pytest.raises(StepError, match="saboteur"):
            sb.step()
        assert (seen[0] > parked).all()               # the failed step had re-parked them ...
        np.testing.assert_array_equal(sb.pixels.parked, parked)  # ... and its undo put that back
        assert sb.state_hash() == before
        sb.sabotage = False
        sb.step()
        assert (sb.pixels.parked > parked).all()  # the write still wakes them
        assert _inside_solid(sb).all()
        assert_sane(sb)


def _random_parked_run(kernels: str, seed: int, buried: list[tuple[int, int]], flying: list[tuple[int, int, int]],
                       acts: list[tuple[int, int, int]]) -> list[str]:
    """A pile with pixels poured deep in it (``buried``: cells, most of them too deep to
    find air) and some thrown over it (``flying``: x, vx, vy), through random terrain
    writes near and far (``acts``: kind, x, y); the state hash after every step."""
    hashes = []
    sb = Sandbox(WIDTH, HEIGHT, seed=seed, kernels=kernels, plugins=(physics_plugin,))
    with sb:
        sb.paint_rect(0, SURFACE, WIDTH, HEIGHT - SURFACE, "sand")
        sb.terrain.set_loose(sb.terrain.material != 0)
        for x, y in buried:
            sb.spray(x + 0.5, y + 0.5, 0.0, 0.0, 2, "sand")
        for x, vx, vy in flying:
            sb.spray(x + 0.5, SURFACE - 10.5, float(vx), float(vy), 3, "dirt")
        for kind, x, y in acts:
            if kind == 1:
                sb.paint_rect(x, y, 5, 5, "air")
            elif kind == 2:
                sb.paint_rect(x, y, 3, 3, "rock")
            elif kind == 3:
                sb.explode(float(x), float(y), 8.0)
            for _ in range(2):
                sb.step()
                hashes.append(sb.state_hash())
    return hashes


@pytest.mark.slow
@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 2**16),
       buried=st.lists(st.tuples(st.integers(20, WIDTH - 21), st.integers(SURFACE + 30, HEIGHT - 2)),
                       min_size=1, max_size=12),
       flying=st.lists(st.tuples(st.integers(0, WIDTH - 1), st.integers(-40, 40), st.integers(-20, 60)),
                       max_size=4),
       acts=st.lists(st.tuples(st.integers(0, 3), st.integers(0, WIDTH - 6), st.integers(SURFACE, HEIGHT - 6)),
                     min_size=1, max_size=4))
def test_passing_over_asleep_parked_pixels_changes_no_state(seed, buried, flying, acts):
    # The scalar path passes its twins over the rows of asleep parked pixels (their step
    # leaves them as they are); the same run with every row through the twins, and the
    # other paths, give the same hash after every step.
    from pixel_terrain.engine.kernels.paths import ScalarKernels

    assert ScalarKernels.passes_parked
    passing = _random_parked_run("scalar", seed, buried, flying, acts)
    ScalarKernels.passes_parked = False
    try:
        every_row = _random_parked_run("scalar", seed, buried, flying, acts)
    finally:
        ScalarKernels.passes_parked = True
    assert passing == every_row
    for kernels in KERNELS:
        if kernels != "scalar":
            assert _random_parked_run(kernels, seed, buried, flying, acts) == passing, kernels
