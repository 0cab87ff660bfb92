"""The tradeoffs report (benchmarks/tradeoffs.py) and the endpoint-collision plugin.

Small scenarios only; no timing is asserted.  The measurements are checked against
what the physics says they must show (Euler error shrinks with dt, the raycast never
tunnels, wider normal windows average noise away, coarser blasts change the craters),
and ``--quick`` is run once to check the files it writes.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from benchmarks import tradeoffs
from pixel_terrain.engine import Sandbox
from pixel_terrain.systems.collision_endpoint import endpoint_hits, endpoint_plugin

TINY = tradeoffs.Config(
    name="tiny", repeats=1, timestep_frames=((60, 1), (60, 4)), throw_pixels=16,
    resolutions=(1, 2), crater_world=(256, 128), crater_blasts=2, crater_radius=16.0,
    settle_seconds=1.5, normal_radii=(1, 6), disc_radius=25, slope_length=120, noise_fraction=0.2,
    tunnel_bands=((5e3, 2e4),), tunnel_pixels=60, precision_pixels=2000, precision_seconds=(1.0, 2.0),
)
SMALL_WORLD = (1024, 1024)
SMALL_WALL = 500


# ------------------------------------------------------------------ timestep
def test_exact_gravity_has_no_trajectory_error_at_any_dt():
    throws = tradeoffs.launch_set(16)
    for dt in (1 / 30, 1 / 120):
        result = tradeoffs.throw_run(dt, throws, integrator="exact")
        assert result.landed == result.thrown == 16 and result.imbalance == 0
        assert result.max_trajectory_error < 1e-9


def test_smaller_dt_gives_smaller_trajectory_and_landing_error():
    """The seed's semi-implicit Euler (``integrator="euler"``)."""
    throws = tradeoffs.launch_set(16)
    coarse = tradeoffs.throw_run(1 / 30, throws, integrator="euler")
    fine = tradeoffs.throw_run(1 / 120, throws, integrator="euler")
    for result in (coarse, fine):
        assert result.landed == result.thrown == 16   # every pixel reached the ground row
        assert result.imbalance == 0
    assert fine.max_trajectory_error < coarse.max_trajectory_error
    assert fine.mean_landing_error < coarse.mean_landing_error
    # Semi-implicit Euler: error = g dt t / 2, linear in dt (4x smaller dt -> ~4x smaller).
    assert 3.0 < coarse.max_trajectory_error / fine.max_trajectory_error < 5.0
    assert coarse.max_trajectory_error == pytest.approx(980 * (1 / 30) * 1.35 / 2, rel=0.25)


def test_probe_does_not_change_the_run():
    throws = tradeoffs.launch_set(8)
    probed = tradeoffs.throw_run(1 / 60, throws, probe=True)
    plain = tradeoffs.throw_run(1 / 60, throws, probe=False)
    assert probed.state_hash == plain.state_hash
    assert probed.steps == plain.steps and probed.particle_steps == plain.particle_steps


def test_exact_landing_matches_the_closed_form():
    x0, vx, vy = np.array([10.0]), np.array([100.0]), np.array([-300.0])
    x = tradeoffs.exact_landing_x(x0, vx, vy, y0=400.0, ground=460.0, g=980.0)
    t = (x[0] - 10.0) / 100.0
    assert 400.0 - 300.0 * t + 490.0 * t * t == pytest.approx(460.0)


# ------------------------------------------------------------------ collision
def test_endpoint_plugin_replaces_the_raycast():
    with Sandbox(64, 32, plugins=[endpoint_plugin]) as sb:
        assert sb.systems == ("integrate", "endpoint_collide", "stick_or_bounce", "detonate")
    with Sandbox(64, 32) as sb:
        assert "raycast_collide" in sb.systems and "endpoint_collide" not in sb.systems


def test_endpoint_hits_only_at_the_end_cell():
    width, height = 10, 4
    material = np.zeros(width * height, dtype=np.uint8)
    material[5::width] = 1                          # a wall at x = 5
    hits = endpoint_hits(material, width, height, np.array([2, 2, 2, 2]), np.array([1, 1, 1, 1]),
                         np.array([5, 8, 4, 12]), np.array([1, 1, 1, 2]))
    assert hits.hit.tolist() == [True, False, False, False]   # through the wall to 8: missed
    assert (hits.hit_x[0], hits.hit_y[0], hits.prev_x[0], hits.prev_y[0], hits.step[0]) == (5, 1, 2, 1, 3)
    assert hits.hit_x[1] == hits.prev_x[1] == hits.step[1] == -1


def test_endpoint_tunnels_at_high_speed_and_the_raycast_never_does():
    pixels = tradeoffs.tunnel_pixels(5e3, 2e4, 80, world=SMALL_WORLD, wall_x=SMALL_WALL)
    endpoint = tradeoffs.tunnel_run("endpoint", pixels, world=SMALL_WORLD, wall_x=SMALL_WALL)
    raycast = tradeoffs.tunnel_run("raycast", pixels, world=SMALL_WORLD, wall_x=SMALL_WALL)
    assert endpoint.fired == raycast.fired == 80
    assert endpoint.tunnelled >= 70                 # ~99 %: a step of 80..330 px rarely ends in the wall
    assert raycast.tunnelled == 0
    assert endpoint.imbalance == raycast.imbalance == 0


def test_slow_pixels_do_not_tunnel_either_way():
    # Less than a pixel per step: the end cell of the step that reaches the wall is the wall.
    pixels = tradeoffs.tunnel_pixels(20.0, 50.0, 40, world=SMALL_WORLD, wall_x=SMALL_WALL)
    for kind in ("endpoint", "raycast"):
        assert tradeoffs.tunnel_run(kind, pixels, world=SMALL_WORLD, wall_x=SMALL_WALL).tunnelled == 0


# ------------------------------------------------------------------ normal
def test_larger_normal_radius_gives_smaller_error_on_noisy_surfaces():
    for surface in (tradeoffs.disc_surface(25, noise=0.2), tradeoffs.slope_surface(120, noise=0.2)):
        small = tradeoffs.angle_errors(surface, 1).mean()
        large = tradeoffs.angle_errors(surface, 6).mean()
        assert large < small / 2


def test_normals_are_exact_on_symmetric_clean_surfaces():
    for angle in (0.0, 45.0):
        # 1e-5°: arccos of a cosine one ulp below 1 is already ~1e-6°.
        assert tradeoffs.angle_errors(tradeoffs.slope_surface(120, angle), 3).max() < 1e-5


# ------------------------------------------------------------------ resolution
def test_resolution_one_matches_itself_and_resolution_two_does_not():
    first = tradeoffs.crater_run(1, TINY)
    again = tradeoffs.crater_run(1, TINY)
    coarse = tradeoffs.crater_run(2, TINY)
    assert tradeoffs.iou(again.solid, first.solid, first.region) == 1.0
    assert tradeoffs.iou(coarse.solid, first.solid, first.region) < 1.0
    assert coarse.moving_after_blasts < first.moving_after_blasts
    assert first.imbalance == again.imbalance == coarse.imbalance == 0


def test_iou():
    a = np.array([True, True, False, False])
    b = np.array([True, False, True, False])
    assert tradeoffs.iou(a, b) == pytest.approx(1 / 3)
    assert tradeoffs.iou(a, a) == 1.0
    assert tradeoffs.iou(a, b, np.array([True, False, False, True])) == 1.0


# ------------------------------------------------------------------ precision
def test_float32_state_drifts_and_float64_does_not():
    f32 = tradeoffs.precision_run(np.float32, 2000, (1.0, 4.0))
    f64 = tradeoffs.precision_run(np.float64, 2000, (1.0, 4.0))
    assert f64.errors[4.0][0] < 1e-6
    assert f32.errors[4.0][0] > 0.05                 # ulp(30,000) in float32 is 0.002 px
    assert f32.errors[4.0][0] > f32.errors[1.0][0]   # it grows with time


def test_exact_euler_is_the_recurrence():
    x0, y0, vx, vy = (np.array([v]) for v in (1.0, 2.0, 3.0, -4.0))
    x, y, v = 1.0, 2.0, -4.0
    for _ in range(7):
        v += 980.0 / 60
        x += 3.0 / 60
        y += v / 60
    ex, ey = tradeoffs.exact_euler(x0, y0, vx, vy, 7)
    assert float(ex[0]) == pytest.approx(x, abs=1e-12) and float(ey[0]) == pytest.approx(y, abs=1e-12)


# ------------------------------------------------------------------ the report
def _table_rows(markdown: str) -> list[str]:
    lines = [line for line in markdown.splitlines() if line.startswith("|")]
    return [line for line in lines[2:]]              # past the header and the separator


def _knob_words(line: str) -> set[str]:
    return {w for w in tradeoffs.KNOB_WORDS if re.search(rf"\b{w}\b", line, re.IGNORECASE)}


def test_tiny_rows_and_writer(tmp_path):
    rows = tradeoffs.build_rows(TINY)
    table, image = tradeoffs.write_report(rows, tmp_path, TINY)
    lines = _table_rows(table.read_text(encoding="utf-8"))
    assert len(lines) == len(tradeoffs.table_rows(rows)) == 2 + 2 + 2 + 2 + 2
    for line in lines:
        assert len(_knob_words(line)) == 1, line
    assert image.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("tradeoffs")
    table, image = tradeoffs.main(["--quick", "--out", str(out)])
    return out, table, image


def test_quick_writes_both_files_covering_every_knob(quick_report, capsys):
    out, table, image = quick_report
    assert table == Path(out) / "tradeoffs.md" and image == Path(out) / "tradeoffs.png"
    lines = _table_rows(table.read_text(encoding="utf-8"))
    seen = set()
    for line in lines:
        words = _knob_words(line)
        assert len(words) == 1, f"row names {sorted(words)}: {line}"
        seen |= words
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert cells[0] in tradeoffs.KNOB_WORDS
        assert cells[-1] in ("0", "n/a (no Sandbox)"), line   # the ledger balances everywhere
    assert seen == set(tradeoffs.KNOB_WORDS)
    assert len([line for line in lines if line.startswith("| timestep ")]) == 5
    assert len([line for line in lines if line.startswith("| normal ")]) == 6
    raycast = [line for line in lines if line.startswith("| raycast ")]
    assert raycast and all(line.split("|")[4].strip() == "0" for line in raycast)   # never tunnels

    import pygame
    picture = pygame.image.load(str(image))
    assert picture.get_size() == (1860, 1160)
    # Not blank: the series colours are drawn.
    pixels = pygame.surfarray.array3d(picture).reshape(-1, 3)
    for colour in (tradeoffs.COLOURS["timestep"], tradeoffs.COLOURS["endpoint"]):
        assert (pixels == colour).all(axis=1).any()


def test_progress_bar_goes_to_the_stream():
    import io
    stream = io.StringIO()
    progress = tradeoffs.Progress(4, stream)
    progress.step("one")
    progress.step("two")
    progress.finish()
    text = stream.getvalue()
    assert "[" in text and " 2/4" in text and "100%" in text
