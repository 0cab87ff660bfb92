"""The tradeoffs report (benchmarks/tradeoffs/) and the endpoint-collision plugin.

Tiny scenarios only; no timing is asserted.  The measurements are checked against
what the physics says they must show, the noise-aware Pareto marking and the
recommendation rules on made-up points, one tiny end-to-end run for the files it
writes, the committed quick run's picks against the committed full run's, and the
tradeoffs section of docs/performance.md against docs/tradeoffs.md: every number it
quotes must be there, and its generated block must be the docs' block verbatim.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from benchmarks.tradeoffs import TINY, advice, common, integrator, normal_window, report
from benchmarks.tradeoffs import craters, resolution, settle, substeps, suite, traversal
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
    assert "## Convergence" in text or "Convergence (error against dt" in text
    assert "## The shared suite" in text
    picks = json.loads((table.parent / "tradeoffs-tiny.json").read_text(encoding="utf-8"))["picks"]
    assert set(picks) == set(advice.USES)


def _cells(line: str) -> int:
    return len(re.split(r"(?<!\\)\|", line.strip().strip("|")))


@pytest.mark.slow
def test_every_table_of_the_report_renders(tiny_run):
    """Each table's delimiter row has as many cells as its header and every row."""
    _check_tables(tiny_run[0].read_text(encoding="utf-8"))


def test_every_table_of_the_committed_report_renders():
    _check_tables((ROOT / "docs" / "tradeoffs.md").read_text(encoding="utf-8"))


def _check_tables(text: str) -> None:
    lines = text.splitlines()
    tables = 0
    for i, line in enumerate(lines):
        if re.fullmatch(r"\|(\s*-+:?\s*\|)+", line.strip()):
            tables += 1
            width = _cells(lines[i - 1])
            assert _cells(line) == width, (lines[i - 1], line)
            for row in lines[i + 1:]:
                if not row.startswith("|"):
                    break
                assert _cells(row) == width, row
    assert tables >= 8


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


def test_the_elastic_bounce_reference():
    drop = np.array([40.0, 100.0])
    assert integrator.elastic_y(480.0, drop, 0.0) == pytest.approx(480.0 - drop)
    period = 2 * np.sqrt(2 * drop / integrator.GRAVITY)
    assert integrator.elastic_y(480.0, drop, period / 2) == pytest.approx([480.0, 480.0])
    assert integrator.elastic_y(480.0, drop, 3 * period) == pytest.approx(480.0 - drop)


def test_euler_damps_a_bounce_and_exact_keeps_its_energy():
    euler = integrator.bounce_run(integrator.integrator_options("euler"), 1 / 60, 3, 1.0)
    assert euler["loss"] > 0.05 and euler["gain"] <= 1e-9 and euler["imbalance"] == 0
    exact_options = integrator.integrator_options("exact")
    if exact_options is not None:
        exact = integrator.bounce_run(exact_options, 1 / 60, 3, 1.0)
        assert exact["loss"] < 1e-9 and exact["gain"] < 1e-9
        # The bounce phase converges with dt.
        assert integrator.bounce_run(exact_options, 1 / 120, 3, 1.0)["phase"] < \
            integrator.bounce_run(exact_options, 1 / 30, 3, 1.0)["phase"]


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


def test_settle_error_is_against_the_slope_the_grid_holds():
    with Sandbox(8, 8) as sb:
        repose, grid = settle.grid_angle(sb)
        drop, reach = sb.materials["sand"].repose_steps
    assert grid == pytest.approx(math.degrees(math.atan2(drop, reach)))
    assert repose == 30 and grid == pytest.approx(26.565, abs=0.01)


def test_suite_scenes_balance_and_repeat():
    for scene in suite.scenes(TINY):
        first = suite.run_scene(scene, {}, 0.05)
        assert first["imbalance"] == 0, scene.name
        assert suite.run_scene(scene, {}, 0.05)["hash"] == first["hash"], scene.name
    assert suite.option_key({"dt": 1 / 60, "integrator": "exact"}) == suite.option_key({})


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


def test_dropped_time_is_the_clock_under_load():
    plain = substeps.frames_run(1 / 240, 4, TINY, None)     # 4 of 8 steps per 1/30 s frame
    assert plain["dropped"] == pytest.approx(0.5, abs=0.01)
    assert substeps.frames_run(1 / 60, 8, TINY, None)["dropped"] == 0
    # A step that costs less wall time than it simulates: the loop keeps up.
    light = substeps.frames_run(1 / 60, 8, TINY, step_ms=2.0)
    assert light["dropped"] == 0 and light["frame_ms"] < 20
    # One that costs 1.25 dt spirals up to the cap, which then drops time; a higher cap
    # drops less but its frames are longer.
    longer = dataclasses.replace(TINY, substep_frames=40)
    low = substeps.frames_run(1 / 60, 2, longer, step_ms=1.25e3 / 60)
    high = substeps.frames_run(1 / 60, 8, longer, step_ms=1.25e3 / 60)
    assert low["steps"] == 2 and high["steps"] > 2
    assert 0 < high["dropped"] < low["dropped"] and low["frame_ms"] < high["frame_ms"]
    assert low["imbalance"] == high["imbalance"] == 0


# ------------------------------------------------------------------ Pareto and advice
def _point(label: str, error: float, cost: float, spread: float = 0.0, **options) -> common.Point:
    """A point whose error and cost have the given relative spread over five samples."""
    def measure(v: float) -> common.Measure:
        return common.Measure([v * (1 + spread * k) for k in (-1, -0.5, 0, 0.5, 1)])
    return common.Point(label=label, setting=label, error=measure(error), cost=measure(cost), options=options)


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


def test_a_point_beaten_inside_the_spread_is_not_dominated():
    # 0.333 vs 0.331 px and 10 vs 10.2 ms with a spread of 10 %: no difference.
    near = [_point("a", 0.333, 10.0, spread=0.1), _point("b", 0.331, 10.2, spread=0.1)]
    common.mark_pareto(near)
    assert [p.dominated for p in near] == [False, False]
    # A gap beyond both spreads on one metric, none against it on the other: dominated.
    far = [_point("slow", 0.333, 20.0, spread=0.1), _point("fast", 0.331, 5.0, spread=0.1)]
    common.mark_pareto(far)
    assert [p.dominated for p in far] == [True, False]


def test_a_listed_objective_counts_for_dominance():
    cheap, dear = _point("cheap", 1.0, 5.0), _point("dear", 1.0, 10.0)
    cheap.extra["energy loss"], dear.extra["energy loss"] = 0.9, 0.0
    cheap.objectives = dear.objectives = ("energy loss",)
    common.mark_pareto([cheap, dear])
    assert not cheap.dominated and not dear.dominated


def test_advice_takes_the_cheapest_within_tolerance_and_ties_inside_the_spread_go_to_the_default():
    knob = common.Knob(key="traversal", title="t", scene="", error_name="", cost_unit="ms per simulated second")
    knob.points = [_point("leaky", 0.2, 1.0, traversal="a"), _point("safe", 0.0, 5.0, 0.1, traversal="b"),
                   _point("safer", 0.0, 5.2, 0.1, traversal="c")]
    knob.points[2].default = True
    assert advice.pick(knob, "60 fps game").points[0].label == "safer"      # inside the spread: the default
    knob.points[2].default = False
    assert advice.pick(knob, "60 fps game").points[0].label == "safe"
    assert advice.pick(knob, "replays and tests").points[0].label == "safe"
    knob.points[1] = _point("safe", 0.0, 2.0, 0.01, traversal="b")           # beyond the spread: cheaper wins
    knob.points[2].default = True
    assert advice.pick(knob, "60 fps game").points[0].label == "safe"


def test_thresholds_do_not_flip_on_the_last_digit():
    assert common.at_most(0.5000000000000007, 0.5) and common.at_most(0.5, 0.5)
    assert not common.at_most(0.5001, 0.5)
    knob = common.Knob(key="substeps", title="s", scene="", error_name="", cost_unit="ms per frame")
    half = _point("1/60×1", 0.5000000000000007, 50.0, dt=1 / 60, max_steps_per_advance=1)
    half.extra["dropped at 30 fps frames"] = 0.5
    knob.points = [half]
    assert advice.RULES["substeps"][2](half)          # "at most 60 % dropped" holds either way


def test_measures_and_their_spread():
    m = common.Measure([1.0, 2.0, 3.0, 4.0, 100.0])
    assert m.median == 3.0 and m.low == 2.0 and m.high == 4.0
    assert common.Measure([1.0] * 5).beats(common.Measure([2.0] * 5))
    assert not common.Measure([1.0, 3.0]).beats(common.Measure([2.0, 4.0]))
    assert not common.Measure([2.8e-14] * 5).beats(common.Measure([7.6e-14] * 5))     # round-off: equal
    jack = common.Measure.jackknife(1.0, [0.9, 1.0, 1.1])
    assert jack.median == 1.0 and jack.low < 1.0 < jack.high


def test_timings_compare_round_by_round():
    # Loaded rounds (bimodal CPU time) widen the intervals; the best rounds still differ.
    a = common.Measure.timings([10.0, 30.0, 12.0, 50.0, 11.0])
    b = common.Measure.timings([20.0, 61.0, 23.0, 99.0, 22.0])
    assert a.beats(b) and not b.beats(a)
    assert not common.Measure(a.samples).beats(common.Measure(b.samples))     # as errors: inside the spread
    same = common.Measure.timings([10.5, 12.0, 30.0, 11.0, 50.0])
    assert not a.beats(same) and not same.beats(a)                          # within a fifth: a tie


def test_observed_order_is_the_log_log_slope():
    dts = [1 / 30, 1 / 60, 1 / 120]
    assert common.Convergence("x", "s", dts, [d * d * 5 for d in dts]).order == pytest.approx(2.0)
    assert common.Convergence("x", "s", dts, [d * 3 for d in dts]).order == pytest.approx(1.0)
    assert common.Convergence("x", "s", dts, [1e-12, 2e-12, 4e-12]).order is None     # round-off


def test_tables_escape_pipes_and_keep_their_width():
    text = report.table(["setting", "|heap slope − grid slope| (°)", "cost"], [["a", "1", "2"]])
    header, delimiter, row = text.splitlines()
    assert _cells(header) == _cells(delimiter) == _cells(row) == 3
    with pytest.raises(ValueError):
        report.table(["a", "b"], [["1"]])


# ------------------------------------------------------------------ quick and full agree
def test_the_quick_run_picks_what_the_full_run_picks():
    full = json.loads((ROOT / "docs" / "tradeoffs-full.json").read_text(encoding="utf-8"))
    quick = json.loads((ROOT / "docs" / "tradeoffs-quick.json").read_text(encoding="utf-8"))
    assert (full["config"], quick["config"]) == ("full", "quick")
    assert quick["picks"] == full["picks"]


def test_the_committed_picks_are_the_report_picks():
    full = json.loads((ROOT / "docs" / "tradeoffs-full.json").read_text(encoding="utf-8"))["picks"]
    docs = (ROOT / "docs" / "tradeoffs.md").read_text(encoding="utf-8")
    for use, by_knob in full.items():
        for setting in by_knob.values():
            assert f"| {use} |" in docs and f"`{setting}`" in docs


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


def test_help_names_the_default_run_and_how_long_each_takes(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    assert "(no flag)  the full run" in text and "--quick    the quick run" in text
    assert text.count("minute") + text.count("second") >= 2
