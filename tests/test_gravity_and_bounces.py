"""Physical fidelity: exact gravity, bounces that never add energy, the round
normal window.  Settling has its own file (test_settle.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.world.materials import Material, MaterialTable, pack_bgra
from pixel_terrain.engine.kernels.normals import normal_scalar, normals
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.systems.materials import glue, rubber

from strategies import KERNELS  # every kernel path (compiled when numba is installed)
G = 980.0


# ------------------------------------------------------------ exact gravity
@pytest.mark.parametrize("kernels", KERNELS)
@pytest.mark.parametrize("dt", [1 / 240, 1 / 60, 0.1, 1.0])
def test_exact_gravity_follows_the_parabola_at_any_dt(kernels, dt):
    """``integrator="exact"`` (the default): after k steps a pixel is on its ballistic
    path ``p0 + v0 t + g t²/2`` to rounding, whatever dt is."""
    with Sandbox(64, 1 << 15, kernels=kernels, dt=dt) as sb:
        assert sb.integrator == "exact"
        sb.spray(10.5, 20000.5, 15.0, -2000.0, 1, "sand")
        for k in range(1, 1 + int(round(3.0 / dt))):
            sb.step()
            t = k * dt
            assert sb.pixels.x[0] == pytest.approx(10.5 + 15.0 * t, abs=1e-7)
            assert sb.pixels.y[0] == pytest.approx(20000.5 - 2000.0 * t + 0.5 * G * t * t, abs=1e-7)
            assert sb.pixels.vy[0] == pytest.approx(-2000.0 + G * t, abs=1e-9)


def test_euler_keeps_the_seeds_recurrence_bit_for_bit_and_errs_by_its_known_amount():
    """``integrator="euler"``: ``v += g dt; p += v dt`` exactly; after 1.4 s at dt = 1/60
    it is ``g·dt·t/2`` = 11.4 px below the ballistic path, the exact one 0."""
    paths = {}
    for integrator in ("euler", "exact"):
        with Sandbox(64, 4096, dt=1 / 60, integrator=integrator) as sb:
            sb.spray(10.5, 100.5, 0.0, 0.0, 1, "sand")
            y, vy = 100.5, 0.0
            for _ in range(84):  # 1.4 s
                sb.step()
                vy = vy + G * (1 / 60)
                y = y + vy * (1 / 60)
                if integrator == "euler":
                    assert sb.pixels.y[0] == y and sb.pixels.vy[0] == vy
            paths[integrator] = float(sb.pixels.y[0])
    ballistic = 100.5 + 0.5 * G * 1.4 ** 2
    assert paths["euler"] - ballistic == pytest.approx(G * (1 / 60) * 1.4 / 2, rel=1e-9)  # 11.43 px
    assert abs(paths["exact"] - ballistic) < 1e-9


@pytest.mark.slow
@settings(deadline=None, max_examples=25)
@given(seed=st.integers(0, 2**16), dt=st.sampled_from([1 / 120, 1 / 60, 1 / 30, 0.25, 1.0]),
       integrator=st.sampled_from(["exact", "euler"]))
def test_integrators_agree_across_twins(seed, dt, integrator):
    hashes = []
    for kernels in KERNELS:
        with Sandbox(96, 256, seed=seed, dt=dt, kernels=kernels, integrator=integrator, settle=False) as sb:
            sb.paint_rect(0, 200, 96, 56, "dirt")
            sb.spray(48.5, 50.5, 120.0, -300.0, 30, "metal", spread=1.0)
            for _ in range(12):
                sb.step()
                hashes.append((kernels, sb.state_hash()))
    runs = {kernels: [h for k, h in hashes if k == kernels] for kernels in KERNELS}
    assert all(run == runs["vector"] for run in runs.values()), list(runs)


# ------------------------------------------------------------ energy
def _elastic_table(bounciness: float, stickiness: float) -> MaterialTable:
    table = MaterialTable()
    table.register(Material(9, "probe", (pack_bgra(1, 2, 3),), stickiness=stickiness, bounciness=bounciness))
    return table


def _energy(sb: Sandbox, floor_y: float) -> np.ndarray:
    """Kinetic + potential energy per unit mass, heights measured up from ``floor_y``."""
    vx, vy, y = np.asarray(sb.pixels.vx), np.asarray(sb.pixels.vy), np.asarray(sb.pixels.y)
    return 0.5 * (vx * vx + vy * vy) + sb.gravity * (floor_y - y)


@pytest.mark.slow
@settings(deadline=None, max_examples=40)
@given(dt=st.one_of(st.floats(1e-3, 1.0), st.sampled_from([1 / 60, 0.25, 1.0])),
       bounciness=st.one_of(st.floats(0.0, 1.0), st.just(1.0)),
       surface=st.sampled_from(["metal", "dirt", "rubber", "rock"]),
       drop=st.floats(0.0, 400.0), vx=st.floats(-800.0, 800.0), vy=st.floats(-800.0, 800.0),
       integrator=st.sampled_from(["exact", "euler"]), bumpy=st.booleans(), seed=st.integers(0, 1000))
def test_a_bounce_never_adds_energy(dt, bounciness, surface, drop, vx, vy, integrator, bumpy, seed):
    """Over any accepted dt (up to 1 s), any bounciness and any surface (flat or bumpy), a
    bouncing pixel's kinetic + potential energy after a step is never above what it had
    before it (free flight conserves it exactly with the exact integrator and loses
    some with Euler; a bounce keeps at most the energy it had at the contact point)."""
    floor = 3800
    table = _elastic_table(bounciness, 0.0)  # never sticks: keeps bouncing
    with Sandbox(64, 4000, dt=dt, materials=table, integrator=integrator, settle=False,
                 plugins=[physics_plugin, rubber]) as sb:
        sb.paint_rect(0, floor, 64, 200, surface)
        sb.paint_rect(0, 0, 2, 4000, "metal")
        sb.paint_rect(62, 0, 2, 4000, "metal")
        if bumpy:
            rng = np.random.default_rng(seed)
            for x in range(2, 62):
                sb.paint_rect(x, floor - int(rng.integers(0, 6)), 1, 6, surface)
        sb.spray(32.5, floor - 8 - drop, vx, vy, 1, "probe")
        before = _energy(sb, floor)
        scale = max(1.0, float(abs(before[0])), G * 8)
        for _ in range(60):
            sb.step()
            if len(sb.pixels) == 0:
                break
            after = _energy(sb, floor)
            assert after[0] <= before[0] + 1e-9 * scale, (after[0], before[0])
            before = after


@pytest.mark.parametrize("dt", [1 / 60, 0.25, 1.0])
def test_a_pixel_on_a_floor_never_gains_energy_measured(dt):
    """A pixel dropped from rest onto metal (here perfectly elastic, b = 1, so
    nothing hides a gain), its energy stays at most its starting energy (the seed's rule
    reached 1.23x at dt = 0.25 s and 4.9x at 1 s for a 100 px drop; 1.3x at 1/60 s,
    16x at 0.25 s and 245x at 1 s for a 2 px drop).  The time-of-impact bounce keeps
    the energy exactly, so it may differ from the start by the rounding of y: ulps of
    8092 px (1.8e-12 px each) times g, a few 1e-9."""
    for contact in ("impact", "cell"):
        for drop in (2.0, 10.0, 37.0, 100.0, 300.0):
            with Sandbox(64, 8192, dt=dt, materials=_elastic_table(1.0, 0.0), settle=False, contact=contact) as sb:
                floor = 8092
                sb.paint_rect(0, floor, 64, 100, "metal")
                sb.spray(32.5, floor - drop, 0.0, 0.0, 1, "probe")
                start = _energy(sb, floor)[0]
                rounding = 8 * G * math.ulp(float(floor))
                for _ in range(200):
                    sb.step()
                    assert _energy(sb, floor)[0] <= start * (1 + 1e-12) + rounding


@pytest.mark.parametrize("dt", [1 / 120, 1 / 60, 1 / 30, 0.1, 0.25, 1.0])
@pytest.mark.parametrize("kernels", KERNELS)
def test_rubber_on_rubber_comes_to_rest_at_every_dt(dt, kernels):
    """With no floor cycle left, rubber's 50 px/s threshold brings a dropped rubber pixel
    to rest at every dt (about 26 bounces from 700 px/s at small dt)."""
    with Sandbox(32, 4000, dt=dt, kernels=kernels, plugins=[physics_plugin, rubber, glue]) as sb:
        sb.paint_rect(0, 3900, 32, 100, "rubber")
        sb.spray(16.5, 3800.5, 0.0, 600.0, 1, "rubber")
        for _ in range(int(40 / dt)):
            sb.step()
            if len(sb.pixels) == 0:
                break
        assert len(sb.pixels) == 0
        assert sb.terrain.material[16 + 3899 * 32] == sb.materials.resolve("rubber")


def test_a_cell_rule_bounce_is_put_at_its_contact_point_not_above_it():
    """With ``contact="cell"`` the bounced pixel is inside the last air cell and never
    higher than the span of the step it took (the seed put it at the cell centre, up to
    half a pixel higher).  The time-of-impact rule: tests/test_bounce_timing.py."""
    with Sandbox(32, 64, gravity=G, materials=_elastic_table(1.0, 0.0), settle=False, contact="cell") as sb:
        sb.paint_rect(0, 40, 32, 24, "metal")
        sb.spray(16.5, 39.9, 0.0, 0.0, 1, "probe")  # 0.1 px above the floor, at rest
        sb.step()
        assert sb.pixels.y[0] == 39.9 and math.floor(sb.pixels.y[0]) == 39
        assert abs(sb.pixels.vy[0]) < 1e-6  # the speed at 39.9 is ~0 by energy


# ------------------------------------------------------------ normal windows
def _slope_cells(angle: float, size: int = 120) -> tuple[np.ndarray, int, int, np.ndarray, np.ndarray]:
    """Solid below a line rising at ``angle`` degrees; the solid cells with air above."""
    tan = math.tan(math.radians(angle))
    height = int(size * tan) + 60
    ys, xs = np.mgrid[0:height, 0:size]
    line = (height - 30) - tan * (xs + 0.5)
    solid = (ys + 0.5) > line
    surface = solid & ~np.roll(solid, 1, axis=0)
    inner = surface & (xs >= 16) & (xs < size - 16)
    return solid.astype(np.uint8).reshape(-1), size, height, xs[inner], ys[inner]


def _slope_error(angle: float, radius: int, window: str) -> float:
    material, width, height, xs, ys = _slope_cells(angle)
    nx, ny, _ = normals(material, width, height, xs, ys, radius, window)
    true = (-math.sin(math.radians(angle)), -math.cos(math.radians(angle)))
    return float(np.degrees(np.arccos(np.clip(nx * true[0] + ny * true[1], -1, 1))).mean())


def test_the_round_window_is_the_default_because_it_errs_less_on_slopes():
    """Mean angle error at the surface cells of clean slopes 0°..45°: the round window
    errs less than the square one at radius 3 and 4, about half overall."""
    for radius in (3, 4):
        square = [_slope_error(a, radius, "square") for a in range(0, 46, 5)]
        round_ = [_slope_error(a, radius, "round") for a in range(0, 46, 5)]
        assert sum(round_) < 0.75 * sum(square), (radius, round_, square)
        assert max(round_) < max(square)
    with Sandbox(8, 8) as sb:
        assert sb.normal_window == "round"


@settings(deadline=None, max_examples=30)
@given(seed=st.integers(0, 2**16), radius=st.integers(1, 8), window=st.sampled_from(["round", "square"]))
def test_round_and_square_windows_agree_across_twins(seed, radius, window):
    rng = np.random.default_rng(seed)
    material = (rng.random(24 * 20) < 0.45).astype(np.uint8)
    xs = rng.integers(-3, 27, 30)
    ys = rng.integers(-3, 23, 30)
    nx, ny, degenerate = normals(material, 24, 20, xs, ys, radius, window)
    for i in range(30):
        sx, sy, sd = normal_scalar(material, 24, 20, int(xs[i]), int(ys[i]), radius, window)
        assert (nx[i], ny[i], bool(degenerate[i])) == (sx, sy, sd)


@pytest.mark.parametrize("window", ["round", "square"])
def test_sandbox_twins_agree_with_either_window(window):
    hashes = {}
    for kernels in KERNELS:
        with Sandbox.generated(160, 96, seed=4, kernels=kernels, normal_window=window) as sb:
            sb.explode(80, 60, 14)
            sb.spray(40.5, 5.5, 300.0, 100.0, 40, "metal", spread=0.5)
            for _ in range(40):
                sb.step()
            hashes[kernels] = sb.state_hash()
    assert len(set(map(str, hashes.values()))) == 1, list(hashes)


def test_bad_integrator_and_window_are_refused():
    with pytest.raises(ValueError, match="integrator must be one of"):
        Sandbox(8, 8, integrator="verlet")
    with pytest.raises(ValueError, match="normal_window must be one of"):
        Sandbox(8, 8, normal_window="hex")
    with Sandbox(8, 8) as sb, pytest.raises(ValueError, match="window must be one of"):
        sb.terrain.normal(1, 1, 3, "hex")
