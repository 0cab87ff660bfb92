"""When a bounce happens: ``Sandbox(contact="impact")`` (the default) bounces a pixel at
its time of impact on the exact step's parabola and flies the rest of the step;
``contact="cell"`` is the seed's rule (the last air cell, the rest of the step dropped).
Convergence against analytic elastic bounces, the three kernel paths, the option's
life (validated, saved, a scene key, in the hash) and the corner-diagonal rule."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from benchmarks.tradeoffs import bounce
from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.world.materials import Material, MaterialTable, pack_bgra
from pixel_terrain.systems.scenes import load_scene

from helpers import assert_sane, write_file
from strategies import KERNEL_PARAMS, KERNELS

G = 980.0


def _probe_table(bounciness: float = 1.0) -> MaterialTable:
    table = MaterialTable()
    table.register(Material(9, "probe", (pack_bgra(1, 2, 3),), stickiness=0.0, bounciness=bounciness))
    return table


# ------------------------------------------------------------ convergence
def test_the_exact_integrator_bounces_on_the_analytic_path_on_a_floor():
    """A 40 px drop onto a flat floor, restitution 1: after 6 s the pixel is within a
    pixel of the analytic elastic bounce at every dt from 1/30 to 1/240 (the time of
    impact is exact, so it is at rounding level); the seed's cell rule errs by pixels
    and converges below order 2."""
    impact = bounce.convergence("floor")
    cell = bounce.convergence("floor", contact="cell")
    print("\n" + bounce.table([impact, cell]))
    assert max(impact.errors) <= 1.0, impact
    assert max(impact.max_errors) <= 1.0, impact
    assert impact.errors[bounce.DTS.index(1 / 60)] <= 1.0
    # The seed's rule, still there: pixels off, and dt buys it less than order 2.
    assert cell.errors[bounce.DTS.index(1 / 60)] > 1.0
    assert cell.order is not None and cell.order < 2.0


def test_on_a_45_degree_slope_the_bounce_is_exact_against_the_cells():
    """A 90° valley of two 45° staircases, restitution 1: against the exact path among
    the cells (reflected about the terrain's normal where it enters solid) the pixel is
    within a pixel after 6 s at every dt, to rounding from 1/60 on.  Against the 45°
    line the staircase was drawn along the error does not depend on dt at all: it is the
    staircase's (each bounce is up to 0.35 px early or late on its step)."""
    grid = bounce.convergence("slope", reference="grid")
    line = bounce.convergence("slope", reference="line")
    cell = bounce.convergence("slope", reference="grid", contact="cell")
    print("\n" + bounce.table([grid, line, cell]))
    assert max(grid.errors) <= 1.0, grid
    assert max(grid.errors[1:]) < 1e-6, grid
    fine = line.errors[1:]   # 1/60 .. 1/240
    assert max(fine) - min(fine) < 0.05, line
    assert cell.errors[bounce.DTS.index(1 / 60)] > 1.0


@pytest.mark.parametrize("scene", bounce.SCENES)
def test_the_bounce_scenes_give_the_same_path_on_every_kernel_path(scene):
    runs = {kernels: bounce.bounce_error(scene, 1 / 60, 2.0, kernels=kernels) for kernels in KERNELS}
    assert len(set(runs.values())) == 1, runs


def test_convergence_orders_are_measured_between_dts():
    result = bounce.convergence("floor", dts=(1 / 30, 1 / 60), seconds=1.0, contact="cell")
    assert len(result.orders) == 1 and result.orders[0] == pytest.approx(
        math.log(result.errors[0] / result.errors[1]) / math.log(2.0))
    with pytest.raises(ValueError, match="reference must be one of"):
        bounce.bounce_error("floor", 1 / 60, reference="plane")
    with pytest.raises(ValueError, match="scene must be one of"):
        bounce.convergence("ramp")


# ------------------------------------------------------------ the rule
@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
def test_a_drop_from_rest_bounces_at_the_floor_and_flies_the_rest_of_the_step(kernels):
    """0.1 px above the floor, at rest: the pixel reaches the floor after √(2·0.1/g),
    comes back up at the speed it hit with and flies the rest of the 1/60 s step."""
    dt = 1 / 60
    with Sandbox(32, 64, gravity=G, dt=dt, materials=_probe_table(), settle=False, kernels=kernels) as sb:
        sb.paint_rect(0, 40, 32, 24, "metal")
        sb.spray(16.5, 39.9, 0.0, 0.0, 1, "probe")
        sb.step()
        t_hit = math.sqrt(2 * 0.1 / G)
        rest = dt - t_hit
        speed = G * t_hit
        assert float(sb.pixels.y[0]) == pytest.approx(40.0 - speed * rest + 0.5 * G * rest * rest, abs=1e-9)
        assert float(sb.pixels.vy[0]) == pytest.approx(-speed + G * rest, abs=1e-9)
        assert float(sb.pixels.x[0]) == 16.5
        assert_sane(sb)


@pytest.mark.parametrize("kernels", KERNEL_PARAMS)
def test_the_rest_of_a_bounce_may_fly_the_pixel_out_of_the_world(kernels):
    """A fast pixel grazing a floor by the world's right edge: the rest of its step after
    the bounce ends outside, and it is counted escaped in that step."""
    with Sandbox(40, 40, gravity=0.0, dt=1 / 60, materials=_probe_table(), settle=False, kernels=kernels) as sb:
        sb.paint_rect(0, 30, 40, 10, "metal")
        sb.spray(25.5, 29.5, 1200.0, 60.0, 1, "probe")  # 20 px right and 1 px down in a step
        sb.step()
        assert len(sb.pixels) == 0 and sb.ledger.escaped == 1
        assert_sane(sb)
    with Sandbox(40, 40, gravity=0.0, dt=1 / 60, materials=_probe_table(), settle=False, kernels=kernels,
                 contact="cell") as sb:
        sb.paint_rect(0, 30, 40, 10, "metal")
        sb.spray(25.5, 29.5, 1200.0, 60.0, 1, "probe")
        sb.step()
        assert len(sb.pixels) == 1 and sb.ledger.escaped == 0  # the seed's rule drops the rest
        assert_sane(sb)


def test_euler_steps_keep_the_cell_rule():
    """An Euler step has no parabola to find the impact on: both contact rules agree."""
    states = []
    for contact in ("impact", "cell"):
        with Sandbox(64, 64, seed=2, integrator="euler", contact=contact, materials=_probe_table(),
                     settle=False) as sb:
            sb.paint_rect(0, 50, 64, 14, "metal")
            sb.spray(32.5, 10.5, 90.0, 0.0, 20, "probe", spread=1.0)
            sb.step(60)
            states.append({name: column.tolist() for name, column in sb.pixels.snapshot().items()})
    assert states[0] == states[1]


def test_a_wall_in_the_rest_of_the_step_leaves_the_bounce_to_the_cell_rule():
    """The rest of the step is walked from the air cell before the hit: a pixel whose
    rest would end past a 1-px wall stays on this side (the cell rule places it)."""
    with Sandbox(40, 40, gravity=0.0, materials=_probe_table(), settle=False, kernels="scalar") as sb:
        sb.paint_rect(0, 30, 40, 10, "metal")
        sb.paint_rect(25, 20, 1, 10, "metal")  # a wall standing on the floor
        sb.spray(10.5, 27.5, 900.0, 600.0, 1, "probe")  # hits the floor, then the rest crosses x = 25
        sb.step()
        assert float(sb.pixels.x[0]) < 25
        assert_sane(sb)


@pytest.mark.slow
@settings(deadline=None, max_examples=30)
@given(seed=st.integers(0, 2**16), dt=st.sampled_from([1 / 240, 1 / 60, 1 / 30, 0.25, 1.0]),
       gravity=st.sampled_from([0.0, 980.0, -980.0, 1e6, -1e6]), speed=st.sampled_from([50.0, 900.0, 1e5, 1e6]),
       bumpy=st.booleans(), traversal=st.sampled_from(["corner-safe", "bresenham"]))
@example(seed=1, dt=1.0, gravity=1e6, speed=1e6, bumpy=True, traversal="corner-safe")
def test_impact_bounces_agree_on_every_kernel_path(seed, dt, gravity, speed, bumpy, traversal):
    """Bouncing pixels (restitution 1, and 0.85 dirt) in a box with bumps, at dt up to
    1 s, speeds up to 10^6 px/s and gravity ±10^6: every kernel path gives the same
    state after every step, nothing is inside solid, nothing is NaN, the ledger balances."""
    hashes: dict[str, list[str]] = {}
    for kernels in KERNELS:
        rng = np.random.default_rng(seed)
        with Sandbox(64, 64, seed=seed, dt=dt, gravity=gravity, materials=_probe_table(), settle=False,
                     kernels=kernels, traversal=traversal) as sb:
            sb.paint_rect(0, 56, 64, 8, "metal")
            sb.paint_rect(0, 0, 64, 4, "metal")
            sb.paint_rect(0, 0, 3, 64, "metal")
            sb.paint_rect(61, 0, 3, 64, "metal")
            if bumpy:
                local = np.random.default_rng(seed)
                for x in range(3, 61, 2):
                    sb.paint_rect(x, 56 - int(local.integers(0, 5)), 1, 5, "metal")
            sb.spray(32.5, 30.5, float(rng.uniform(-1, 1)) * speed, float(rng.uniform(-1, 1)) * speed, 40,
                     "probe", spread=1.0)
            hashes[kernels] = []
            for _ in range(12):
                sb.step()
                assert_sane(sb)
                hashes[kernels].append(sb.state_hash())
    assert all(run == hashes["vector"] for run in hashes.values())


# ------------------------------------------------------------ the option
def test_contact_is_a_checked_option_saved_and_hashed(tmp_path):
    with Sandbox(8, 8) as sb:
        assert sb.contact == "impact"
    with pytest.raises(ValueError, match=r"contact must be one of \('impact', 'cell'\), got 'exact'"):
        Sandbox(8, 8, contact="exact")
    hashes = []
    for contact in ("impact", "cell"):
        with Sandbox(32, 32, contact=contact) as sb:
            hashes.append(sb.state_hash())
            path = tmp_path / f"{contact}.sav"
            sb.save(str(path))
            with Sandbox.load(str(path)) as copy:
                assert copy.contact == contact and copy.state_hash() == sb.state_hash()
    assert hashes[0] != hashes[1]


def test_a_scene_picks_the_contact_rule(tmp_path):
    base = 'effects = ["gravity", "bounce"]\n[world]\nwidth = 32\nheight = 32\n[terrain]\nsource = "empty"\n'
    with load_scene(write_file(tmp_path, base)) as sb:
        assert sb.contact == "impact"
    with load_scene(write_file(tmp_path, base + '[simulation]\ncontact = "cell"\n', "cell.toml")) as sb:
        assert sb.contact == "cell"
    with pytest.raises(ValueError, match="contact"):
        load_scene(write_file(tmp_path, base + '[simulation]\ncontact = "late"\n', "bad.toml"))


# ------------------------------------------------------------ the corner-diagonal rule
def _corner_bounce(corner: str, distance: float, contact: str) -> float:
    """Degrees off straight back of a probe sent along the 45° diagonal into ``corner`` of
    a 10×10 metal block, starting ``distance`` px from the corner point on each axis."""
    right, bottom = corner.endswith("right"), corner.startswith("bottom")
    sign_x, sign_y = (-1 if right else 1), (-1 if bottom else 1)
    corner_x, corner_y = (30.0 if right else 20.0), (30.0 if bottom else 20.0)
    with Sandbox(50, 50, gravity=0.0, materials=_probe_table(), settle=False, contact=contact) as sb:
        sb.paint_rect(20, 20, 10, 10, "metal")
        sb.spray(corner_x - sign_x * distance, corner_y - sign_y * distance, sign_x * 600.0, sign_y * 600.0,
                 1, "probe")
        for _ in range(5):  # 10 px a step: it hits within two
            sb.step()
            assert_sane(sb)
            vx, vy = float(sb.pixels.vx[0]), float(sb.pixels.vy[0])
            if sign_x * vx < 0 or sign_y * vy < 0:
                break
    cosine = -(sign_x * vx + sign_y * vy) / (math.sqrt(2) * math.hypot(vx, vy))
    return math.degrees(math.acos(min(1.0, cosine)))


@pytest.mark.parametrize("contact", ["impact", "cell"])
@pytest.mark.parametrize("corner", ["top-left", "top-right", "bottom-left", "bottom-right"])
def test_the_corner_diagonal_rule(corner, contact):
    """A 45° hit at a block's exact corner comes straight back when the walk enters the
    corner cell.  Off the lattice (a path through cell interiors) it always does.  A
    path through lattice points (integer x and y: cell corners) walks the cells to the
    lower right of those points (floor), so into a top-left or bottom-right corner it
    still walks the corner cell's diagonal, but into a top-right or bottom-left one it
    walks the diagonal beside it and hits the edge cell next to the corner, whose
    normal (round window, radius 4) is 10.25° off the diagonal: it leaves 20.5° off."""
    assert _corner_bounce(corner, 9.5, contact) < 1e-5  # degrees (acos of a rounded cosine)
    on_lattice = _corner_bounce(corner, 9.0, contact)
    if corner in ("top-left", "bottom-right"):
        assert on_lattice < 1e-5
    else:
        assert on_lattice == pytest.approx(20.5, abs=0.05)
