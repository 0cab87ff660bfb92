"""The tradeoffs report (benchmarks/tradeoffs/) and the endpoint-collision plugin.

Tiny scenarios only; no timing is asserted.  The measurements are checked against
what the physics says they must show, the Pareto marking and the recommendation
rules on made-up points, one tiny end-to-end run for the files it writes, and the
tradeoffs section of docs/performance.md against docs/tradeoffs.md: every number it quotes must be
there, and its generated block must be the docs' block verbatim.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from benchmarks.tradeoffs import TINY, advice, common, integrator, normal_window, report
from benchmarks.tradeoffs import craters, resolution, settle, substeps, traversal
from benchmarks.tradeoffs.__main__ import main
from pixel_terrain.engine import Sandbox
from pixel_terrain.systems.collision_endpoint import endpoint_hits, endpoint_plugin

ROOT = Path(__file__).resolve().parents[1]


# ------------------------------------------------------------------ the run
@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("tradeoffs")
    table, image = main(["--config", "tiny", "--quiet", "--out", str(out)])
    return table, image


@pytest.mark.slow
def test_tiny_run_writes_every_knob_and_a_chart(tiny_run):
    table, image = tiny_run
    text = table.read_text(encoding="utf-8")
    for title in ("integrator × dt", "ray traversal", "normal window × radius", "destruction resolution",
                  "settle", "substeps × max_steps_per_advance", "kernels", "crater × debris", "float32"):
        assert f"## {title}" in text
    assert "dropped" in text.split("## float32")[1]
    assert "60 fps game" in text and "replays and tests" in text and "huge worlds" in text
    assert report.README_BEGIN in text and report.README_END in text
    # The ledger balanced in every Sandbox run.
    rows = [line for line in text.splitlines() if re.search(r"\| (frontier|dominated) \|", line)]
    assert len(rows) >= 10
    for line in rows:
        assert line.rstrip(" |").rsplit("|", 1)[1].strip() in ("0", "n/a (no Sandbox)"), line
    import matplotlib.image
    picture = matplotlib.image.imread(str(image))
    assert picture.shape[0] > 500 and picture.shape[1] > 1000
    assert picture[..., :3].std() > 0.05        # not blank


@pytest.mark.slow
def test_missing_options_are_named_not_fatal(tiny_run):
    text = tiny_run[0].read_text(encoding="utf-8")
    for option, value in (("integrator", "exact"), ("traversal", "corner-safe"), ("normal_window", "round"),
                          ("settle", True), ("kernels", "compiled"), ("crater", "hardness")):
        if not common.sandbox_accepts(**{option: value}):
            assert f"`{option}={value!r}` -- {common.NOT_AVAILABLE}" in text


# ------------------------------------------------------------------ integrator
def test_landing_error_shrinks_with_dt_and_euler_lands_short():
    throws = integrator.launch_set(16)
    options = integrator.integrator_options("euler")
    coarse = integrator.throw_run(options, 1 / 30, throws, probe=True)
    fine = integrator.throw_run(options, 1 / 120, throws, probe=True)
    assert coarse["landed"] == fine["landed"] == 16
    assert fine["landing"] < coarse["landing"]
    assert coarse["signed"] < 0                      # semi-implicit Euler lands short
    # Its path error is g·dt·t/2: linear in dt.
    assert 3.0 < coarse["trajectory"] / fine["trajectory"] < 5.0
    assert coarse["imbalance"] == fine["imbalance"] == 0


@pytest.mark.skipif(integrator.integrator_options("exact") is None, reason="integrator='exact' not in this build")
def test_exact_integrator_lands_within_a_cell():
    throws = integrator.launch_set(16)
    exact = integrator.throw_run(integrator.integrator_options("exact"), 1 / 30, throws, probe=True)
    assert exact["trajectory"] < 1e-6
    assert exact["landing"] <= 1.0


def test_probe_does_not_change_the_run():
    throws = integrator.launch_set(8)
    options = integrator.integrator_options("euler")
    assert integrator.throw_run(options, 1 / 60, throws, True)["hash"] == \
        integrator.throw_run(options, 1 / 60, throws, False)["hash"]


def test_flight_time_is_the_parabola():
    t = integrator.flight_time(-300.0)
    assert integrator.HEIGHT - 300.0 * t + 490.0 * t * t == pytest.approx(integrator.GROUND)


# ------------------------------------------------------------------ traversal
def test_endpoint_leaks_more_than_the_raycast():
    pixels = traversal.fire_set(150, 256)
    x, y = pixels[0], pixels[1]
    assert (np.floor(x) + np.floor(y) < 255).all()
    endpoint = traversal.leak_run(traversal.traversal_options("endpoint"), pixels, 256)
    walk = traversal.leak_run(traversal.traversal_options("bresenham"), pixels, 256)
    assert endpoint["far"] > walk["far"]
    assert endpoint["imbalance"] == walk["imbalance"] == 0
    safe = traversal.traversal_options("corner-safe")
    if safe is not None:
        assert traversal.leak_run(safe, pixels, 256)["far"] == 0


def test_endpoint_plugin_replaces_the_raycast():
    with Sandbox(64, 32, plugins=[endpoint_plugin]) as sb:
        assert "endpoint_collide" in sb.systems and "raycast_collide" not in sb.systems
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


# ------------------------------------------------------------------ normal window
def test_slopes_sample_solid_surface_cells_only():
    for angle in (0.0, 20.0, 45.0):
        slope = normal_window.Slope(80, angle, noise=0.2)
        cells = slope.material[slope.xs + slope.ys * slope.width]
        assert len(cells) > 20 and (cells != 0).all()


def test_square_window_is_exact_on_symmetric_slopes_and_averages_noise():
    square = normal_window.normal_function("square")
    for angle in (0.0, 45.0):
        # 1e-5°: arccos of a cosine one ulp below 1 is already ~1e-6°.
        assert normal_window.Slope(80, angle).errors(square, 3).max() < 1e-5
    noisy = normal_window.Slope(120, 30.0, noise=0.2)
    assert noisy.errors(square, 6).mean() < noisy.errors(square, 1).mean() / 2


# ------------------------------------------------------------------ resolution, settle, substeps
def test_resolution_profiles_and_the_noise_floor():
    first = resolution.crater_run(1, 8.0, 1, TINY)
    again = resolution.crater_run(1, 8.0, 1, TINY)
    coarse = resolution.crater_run(2, 8.0, 1, TINY)
    assert np.array_equal(first["profile"], again["profile"])
    assert first["imbalance"] == coarse["imbalance"] == 0
    assert resolution.region(TINY, 8.0).any()


def test_heap_angle():
    solid = np.zeros((60, 60), dtype=bool)
    solid[50:] = True
    for x in range(60):                             # a 45° triangle, peak 20 px at x = 30
        solid[50 - max(0, 20 - abs(x - 30)):50, x] = True
    angle, peak = settle.heap_angle(solid, 50)
    assert peak == 20 and angle == pytest.approx(45.0, abs=3.0)
    tower = np.zeros((60, 60), dtype=bool)
    tower[10:, 30] = True
    assert settle.heap_angle(tower, 50)[0] > 85


def test_dropped_time_follows_the_clock_rule():
    run = substeps.frames_run(1 / 240, 4, TINY)     # 4 of 8 steps per 1/30 s frame
    assert run["dropped"] / run["fed"] == pytest.approx(0.5, abs=0.01)
    assert substeps.frames_run(1 / 60, 8, TINY)["dropped"] == 0


# ------------------------------------------------------------------ Pareto and advice
def _point(label: str, error: float, cost: float, **options) -> common.Point:
    return common.Point(label=label, setting=label, error=error, cost=common.Cost([cost, cost]), options=options)


# ------------------------------------------------------------------ crater
def test_the_hardness_crater_stays_open_where_the_seed_rules_refill_it():
    config = TINY
    hard = craters.setting_run(craters.crater_options("hardness", "ejecta"), config)["runs"]
    seed = craters.setting_run(craters.crater_options("chance", "radial"), config)["runs"]
    for material in craters.MATERIALS:
        assert hard[material]["refilled"] < 0.4 < seed[material]["refilled"], material
        assert hard[material]["near_vertical"] <= 0.5
        assert hard[material]["imbalance"] == seed[material]["imbalance"] == 0


def test_pareto_marks_dominated_points():
    points = [_point("a", 1.0, 10.0), _point("b", 0.5, 20.0), _point("c", 1.0, 30.0), _point("d", 0.5, 20.0)]
    common.mark_pareto(points)
    assert [p.dominated for p in points] == [False, False, True, False]   # equal points do not dominate


def test_advice_takes_the_cheapest_within_tolerance_and_ties_go_to_the_default():
    knob = common.Knob(key="traversal", title="t", scene="", error_name="", cost_unit="ms per simulated second")
    knob.points = [_point("leaky", 0.2, 1.0, traversal="a"), _point("safe", 0.0, 5.0, traversal="b"),
                   _point("safer", 0.0, 5.2, traversal="c")]
    knob.points[2].default = True
    assert advice.pick(knob, "60 fps game").points[0].label == "safer"      # within 10 %: the default
    knob.points[2].default = False
    assert advice.pick(knob, "60 fps game").points[0].label == "safe"
    assert advice.pick(knob, "replays and tests").points[0].label == "safe"


def test_fmt():
    assert common.fmt(0) == "0" and common.fmt(1234.5) == "1,234" and common.fmt(3.14159) == "3.14"
    assert common.fmt(0.012345) == "0.0123" and common.fmt(12.0) == "12"


# ------------------------------------------------------------------ the performance page vs the report
PERFORMANCE = ROOT / "docs" / "performance.md"   # where --readme writes the generated block


def _readme_section() -> str:
    text = PERFORMANCE.read_text(encoding="utf-8")
    start = text.index("## Tradeoffs")
    end = text.find("\n## ", start + 5)   # the section runs to the next one, or to the page's end
    return text[start:] if end < 0 else text[start:end]


NUMBER = re.compile(r"(?<![\w./])\d[\d,]*(?:\.\d+)?(?:e-?\d+)?")


def test_every_number_the_performance_page_quotes_is_in_the_report():
    docs = (ROOT / "docs" / "tradeoffs.md").read_text(encoding="utf-8")
    section = _readme_section()
    section = re.sub(r"`[^`]*`", "", section)             # commands and option names
    missing = [n for n in NUMBER.findall(section) if n not in docs]
    assert not missing, f"docs/performance.md quotes numbers that docs/tradeoffs.md does not have: {missing}"


def test_the_performance_page_block_is_the_report_block():
    docs = (ROOT / "docs" / "tradeoffs.md").read_text(encoding="utf-8")
    readme = PERFORMANCE.read_text(encoding="utf-8")

    def block(text: str) -> str:
        return text[text.index(report.README_BEGIN):text.index(report.README_END)]
    assert block(readme) == block(docs)
