"""Granular flow at physical speed: a freed sand column collapses in a time set in
seconds (not steps), as fast as about twice a grain's fall, to the slope the grid holds
for sand's repose; the sand-rain scene builds heaps, not walls; a plugin's liquid
spreads sideways on every kernel path."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.world.materials import MIN_REPOSE, Material
from pixel_terrain.systems.materials import water

from strategies import KERNELS  # every kernel path (compiled when numba is installed)

WORLD = (700, 320)
FLOOR = 310
COLUMN = (40, 265)  # width, height of the freed column (px)


def freed_column(dt: float, kernels: str = "auto", material: str = "sand", **options: object) -> Sandbox:
    """A column of loose sand standing on rock, its walls just erased."""
    sb = Sandbox(*WORLD, seed=1, dt=dt, kernels=kernels, **options)
    sb.paint_rect(0, FLOOR, WORLD[0], WORLD[1] - FLOOR, "rock")
    width, height = COLUMN
    x0 = WORLD[0] // 2 - width // 2
    ys, xs = np.mgrid[FLOOR - height:FLOOR, x0:x0 + width]
    cells = (xs + ys * WORLD[0]).reshape(-1).astype(np.int64)
    row = sb.materials[material]
    sb.terrain.write(cells, row.id, row.palette[0], loose=True)
    sb.ledger.created += len(cells)
    return sb


def time_to_rest(sb: Sandbox, limit: float = 20.0) -> float:
    """Simulated seconds until the terrain last changed (nothing in flight after)."""
    last, steps = 0, 0
    while steps * sb.dt < limit:
        revision = sb.terrain.revision
        sb.step()
        steps += 1
        if sb.terrain.revision != revision or len(sb.pixels):
            last = steps
        elif (steps - last) * sb.dt > 0.5:
            return last * sb.dt
    raise AssertionError(f"still moving after {limit} s")


def surface(sb: Sandbox) -> np.ndarray:
    """Per column, the height of the topmost solid cell above the floor row."""
    solid = sb.terrain.material_grid()[:FLOOR] != 0
    return np.where(solid.any(axis=0), FLOOR - solid.argmax(axis=0), 0)


def flank_angles(height: np.ndarray) -> tuple[float, float]:
    """Slopes (°) of a heap's two flanks: least squares over 20 %..80 % of its peak."""
    peak, top = int(height.max()), int(height.argmax())
    angles = []
    for flank in (height[:top + 1], height[top:][::-1]):
        x = np.flatnonzero((flank >= 0.2 * peak) & (flank <= 0.8 * peak))
        angles.append(math.degrees(math.atan(abs(np.polyfit(x, flank[x], 1)[0]))))
    return angles[0], angles[1]


def grid_angle(sb: Sandbox, material: str = "sand") -> float:
    drop, reach = sb.materials[material].repose_steps
    return math.degrees(math.atan2(drop, reach))


@pytest.fixture(scope="module")
def collapse_times() -> dict[float, float]:
    times = {}
    for dt in (1 / 30, 1 / 240):
        with freed_column(dt) as sb:
            times[dt] = time_to_rest(sb)
            assert sb.census().balanced
    return times


def test_a_freed_column_comes_to_rest_in_the_same_time_at_dt_1_30_and_1_240(collapse_times):
    coarse, fine = collapse_times[1 / 30], collapse_times[1 / 240]
    assert abs(coarse - fine) <= 0.2 * min(coarse, fine), collapse_times


def test_a_freed_column_rests_within_twice_a_grains_fall_time(collapse_times):
    with Sandbox(8, 8) as sb:
        fall = math.sqrt(2 * COLUMN[1] / sb.gravity)  # 0.74 s under the default gravity
    assert max(collapse_times.values()) <= 2 * fall, (collapse_times, fall)


@pytest.mark.parametrize("material", ["sand", "dirt"])
def test_a_collapsed_column_keeps_the_steepest_slope_the_grid_holds_for_its_repose(material):
    """Sand's 30° is held as 26.57° = atan(1/2) (a cell of step per two columns), dirt's 45° as 45°."""
    with freed_column(1 / 60, material=material) as sb:
        time_to_rest(sb)
        left, right = flank_angles(surface(sb))
        grid = grid_angle(sb, material)
        assert abs(left - grid) <= 3.0 and abs(right - grid) <= 3.0, (left, right, grid)


def test_flow_speed_is_the_settle_rate_in_px_per_second():
    """Half the rate, twice the time (the collapse is all settle passes)."""
    with freed_column(1 / 60, settle_rate=1500.0) as slow, freed_column(1 / 60) as fast:
        ratio = time_to_rest(slow) / time_to_rest(fast)
    assert 1.8 <= ratio <= 2.2, ratio


def test_a_bad_settle_rate_is_refused():
    for bad in (0, -1.0, 1e5, float("nan"), "fast", True):
        with pytest.raises(ValueError, match="settle_rate"):
            Sandbox(8, 8, settle_rate=bad)


def test_a_repose_the_grid_cannot_hold_is_refused_not_clamped():
    with pytest.raises(ValueError, match=r"6\.710 < repose"):
        Material(9, "syrup", (1,), repose=5.0)
    assert Material(9, "thin", (1,), repose=6.8).repose_steps == (1, 8)
    assert MIN_REPOSE < water.PROPERTIES["repose"]


def water_drop(kernels: str) -> Sandbox:
    sb = Sandbox(160, 60, seed=2, kernels=kernels, plugins=None)
    sb.use(water)
    sb.paint_rect(0, 50, 160, 10, "rock")
    wet = sb.materials["water"]
    ys, xs = np.mgrid[20:50, 75:85]
    sb.terrain.write((xs + ys * 160).reshape(-1).astype(np.int64), wet.id, wet.palette[0], loose=True)
    sb.ledger.created += 300
    return sb


def test_water_from_a_plugin_spreads_sideways_alike_on_every_kernel_path():
    hashes = {}
    for kernels in KERNELS:
        with water_drop(kernels) as sb:
            sb.step(120)
            height = np.where((sb.terrain.material_grid()[:50] != 0).any(axis=0),
                              50 - (sb.terrain.material_grid()[:50] != 0).argmax(axis=0), 0)
            # 10×30 px of water -> a puddle one cell of step per 8 columns (sand: 1 per 2)
            assert height.max() <= 7 and np.count_nonzero(height) >= 80, height.max()
            assert sb.census().balanced
            hashes[kernels] = sb.state_hash()
    assert len(set(hashes.values())) == 1, hashes


def steep_sand_walls(grid: np.ndarray, sand: int, drop: int, reach: int) -> int:
    """The tallest rise (px) of sand surface beyond the repose line between two
    sand-topped columns with only sand-topped columns between them."""
    solid = grid != 0
    top = np.where(solid.any(axis=0), solid.argmax(axis=0), grid.shape[0])
    topped = grid[np.minimum(top, grid.shape[0] - 1), np.arange(grid.shape[1])] == sand
    height = grid.shape[0] - top
    worst = 0
    runs = np.flatnonzero(np.diff(np.concatenate(([0], topped.astype(np.int8), [0]))))
    for start, stop in zip(runs[::2], runs[1::2]):
        h = height[start:stop].astype(np.int64)
        for gap in range(1, min(len(h), 64)):
            excess = np.abs(h[gap:] - h[:-gap]) - (gap * drop) // reach
            worst = max(worst, int(excess.max(initial=0)))
    return worst


@pytest.mark.slow
def test_sand_rain_after_a_minute_has_no_sand_wall_steeper_than_repose_above_8_px():
    from pixel_terrain.systems.scenes import load_scene

    with load_scene("sand-rain") as sb:
        sb.step(round(60 / sb.dt))
        sand = sb.materials["sand"]
        drop, reach = sand.repose_steps
        assert steep_sand_walls(sb.terrain.material_grid(), sand.id, drop, reach) <= 8
        assert sb.census().balanced


@pytest.mark.parametrize("dt", [1 / 30, 1 / 240])
def test_unsupported_loose_sand_falls_under_gravity(dt):
    """A 40×40 block of loose sand with 210 px of air below reaches the floor when a
    free fall from rest would (0.655 s), not at the settle rate (0.07 s)."""
    with Sandbox(200, 320, seed=1, dt=dt) as sb:
        sb.paint_rect(0, 310, 200, 10, "rock")
        ys, xs = np.mgrid[60:100, 80:120]
        sb.terrain.write((xs + ys * 200).reshape(-1).astype(np.int64), 2, 1, loose=True)
        sb.ledger.created += 1600
        steps = 0
        while not (sb.terrain.material_grid()[309] != 0).any():
            sb.step()
            steps += 1
            assert sb.census().balanced
        fall = math.sqrt(2 * 210 / sb.gravity)
        assert fall <= steps * dt <= 1.1 * fall + dt, (steps * dt, fall)
