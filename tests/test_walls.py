"""Walls are walls (issue 11): matter never ends on the far side of solid it did not
carve through -- not by the ray walk, a deposit, an unbury or a debris block -- and
the costs that used to grow with a ray's full length or a burial's depth are bounded.

Each case of the issue is one named test here; the hypothesis tests build closed metal
boxes split by a wall (1-3 px, straight or an 8-connected diagonal at a random angle)
and check, after random sprays at random speeds, that every deposited cell and every
moving pixel lies in the 4-connected air region the spray started in.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pixel_terrain.engine import Sandbox, raycast
from pixel_terrain.engine.materials import METAL

CHEAP = settings(deadline=None, max_examples=25, suppress_health_check=[HealthCheck.too_slow])


def regions(material_grid: np.ndarray) -> np.ndarray:
    """Label the 4-connected air regions of a (height, width) grid (0 = solid)."""
    height, width = material_grid.shape
    label = np.zeros((height, width), dtype=np.int64)
    current = 0
    for sy in range(height):
        for sx in range(width):
            if material_grid[sy, sx] or label[sy, sx]:
                continue
            current += 1
            label[sy, sx] = current
            stack = [(sx, sy)]
            while stack:
                x, y = stack.pop()
                for nx, ny in ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)):
                    if 0 <= nx < width and 0 <= ny < height and not material_grid[ny, nx] \
                            and not label[ny, nx]:
                        label[ny, nx] = current
                        stack.append((nx, ny))
    return label


def boxed(sb: Sandbox) -> None:
    """A 1-px metal border: nothing leaves the world, nothing goes over a wall."""
    w, h = sb.terrain.width, sb.terrain.height
    for rect in ((0, 0, w, 1), (0, h - 1, w, 1), (0, 0, 1, h), (w - 1, 0, 1, h)):
        sb.paint_rect(*rect, "metal")


def diagonal_wall(sb: Sandbox, x0: int, x1: int, thickness: int) -> None:
    """An 8-connected line (the seed's Bresenham points) from (x0, 0) to (x1, h-1),
    thickened by ``thickness`` cells along x."""
    h = sb.terrain.height
    _, _, xs, ys = raycast.bresenham_points(np.array([x0]), np.array([0]), np.array([x1]), np.array([h - 1]))
    for x, y in zip(xs.tolist(), ys.tolist()):
        sb.paint_rect(x, y, thickness, 1, "metal")


def far_side(sb: Sandbox, label: np.ndarray, home: int) -> tuple[int, int]:
    """(deposited cells, moving pixels) that are not in air region ``home``."""
    grid = sb.terrain.material_grid()
    placed = (grid != 0) & (grid != METAL)
    yy, xx = np.nonzero(placed)
    deposited = int(np.count_nonzero(label[yy, xx] != home))
    cx = np.floor(sb.pixels.x).astype(np.int64)
    cy = np.floor(sb.pixels.y).astype(np.int64)
    moving = int(np.count_nonzero(label[cy, cx] != home))
    return deposited, moving


def spray_run(sb: Sandbox, x: float, y: float, speed: float, angle: float, count: int, steps: int,
              material: str = "sand") -> None:
    sb.spray(x, y, speed * math.cos(angle), speed * math.sin(angle), count, material, spread=0.3)
    sb.step(steps)


# ------------------------------------------------------------------- ray walk
def test_45_degree_metal_line_does_not_leak():
    """A 1-px 45° metal line (8-connected): the seed's walk let 14.5 % of single pixels
    fired at it through the corner gaps; the corner-safe walk lets none."""
    leaked = {}
    for traversal in ("bresenham", "corner-safe"):
        with Sandbox(96, 96, gravity=0.0, traversal=traversal) as sb:
            boxed(sb)
            for i in range(1, 95):
                sb.paint_rect(i, 95 - i, 1, 1, "metal")  # from (1, 94) up to (94, 1)
            label = regions(sb.terrain.material_grid())
            home = label[20, 20]
            rng = np.random.default_rng(3)
            for _ in range(200):
                angle = rng.uniform(-math.pi / 2, math.pi)  # towards the line (down-right half)
                sb.spray(20.5, 20.5, 3000 * math.cos(angle) + 3000, 3000 * math.sin(angle) + 3000, 1, "sand")
            sb.step(30)
            leaked[traversal] = sum(far_side(sb, label, home))
    assert leaked["bresenham"] > 0  # the seed's walk does leak here
    assert leaked["corner-safe"] == 0


@CHEAP
@given(thickness=st.integers(1, 3), diagonal=st.booleans(), x0=st.integers(12, 36), x1=st.integers(12, 36),
       speed=st.floats(20.0, 20000.0), angle=st.floats(-math.pi, math.pi), gravity=st.sampled_from([0.0, 980.0]),
       count=st.integers(1, 60), kernels=st.sampled_from(["vector", "scalar"]))
def test_nothing_crosses_a_wall(thickness, diagonal, x0, x1, speed, angle, gravity, count, kernels):
    """Walls of 1-3 px, straight or diagonal at a random angle, pixels at random speeds
    and angles: nothing ends on the far side, moving or deposited."""
    with Sandbox(48, 40, gravity=gravity, kernels=kernels) as sb:
        boxed(sb)
        if diagonal:
            diagonal_wall(sb, x0, x1, thickness)
        else:
            sb.paint_rect(x0, 0, thickness, 40, "metal")
        label = regions(sb.terrain.material_grid())
        start_x = 4
        home = label[20, start_x]
        spray_run(sb, start_x + 0.5, 20.5, speed, angle, count, 40)
        assert far_side(sb, label, home) == (0, 0)
        c = sb.census()
        assert c.static + c.dynamic == c.created - c.destroyed - c.escaped


# -------------------------------------------------------------------- costs
@pytest.mark.parametrize("kernels", ["vector", "scalar"])
def test_fast_pixels_cost_their_in_world_length(kernels):
    """400 pixels at 10^6 px/s with dt = 1 s in a 64×64 world: each ray is 10^6 cells
    long, but only its in-world part is walked (used to take 16 s for one step)."""
    with Sandbox(64, 64, dt=1.0, gravity=0.0, kernels=kernels) as sb:
        sb.paint_rect(0, 60, 64, 4, "rock")
        rng = np.random.default_rng(0)
        for angle in rng.uniform(0, 2 * math.pi, 400):
            sb.spray(32.0, 30.0, 1e6 * math.cos(angle), 1e6 * math.sin(angle), 1, "sand")
        pixels = sb.pixels
        raycast.WORK.reset()
        x1 = np.floor(pixels.x + pixels.vx * sb.dt).astype(np.int64)
        y1 = np.floor(pixels.y + pixels.vy * sb.dt).astype(np.int64)
        x0 = np.floor(pixels.x).astype(np.int64)
        y0 = np.floor(pixels.y).astype(np.int64)
        assert int(raycast.ray_lengths(x0, y0, x1, y1).sum()) > 400 * 500_000
        assert int(raycast.clipped_lengths(64, 64, x0, y0, x1, y1).sum()) <= 400 * 64
        sb.step()
        if kernels == "vector":
            assert 0 < raycast.WORK.points <= 400 * 64
        c = sb.census()
        assert c.static + c.dynamic == c.created - c.destroyed - c.escaped
