"""Walls are walls: matter never ends on the far side of solid it did not
carve through -- not by the ray walk, a deposit, an unbury or a debris block -- and
the costs that used to grow with a ray's full length or a burial's depth are bounded.

Each known way through a wall is one named test here; the hypothesis tests build closed metal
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
from pixel_terrain.engine.world.materials import METAL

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
    h, w = label.shape
    outside = (cx < 0) | (cx >= w) | (cy < 0) | (cy >= h)  # out of a closed box: through it
    moving = int(np.count_nonzero(outside)) + int(np.count_nonzero(
        label[np.clip(cy, 0, h - 1), np.clip(cx, 0, w - 1)][~outside] != home))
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


@pytest.mark.slow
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


# ------------------------------------------------------------------ deposits
@pytest.mark.parametrize("kernels", ["vector", "scalar"])
@pytest.mark.parametrize("thickness", [1, 2])
def test_pile_up_never_deposits_behind_a_thin_wall(kernels, thickness):
    """A 50-pixel spray piling up against a 1-2 px metal wall on a floor: the 7×7 deposit
    window reaches past the wall, but nothing lands behind it (today ~12 % of the mass
    behind a 1-px wall); what finds no room waits and lands on the pile later."""
    with Sandbox(40, 30, kernels=kernels) as sb:
        boxed(sb)
        sb.paint_rect(20, 1, thickness, 28, "metal")
        label = regions(sb.terrain.material_grid())
        home = label[20, 10]
        sb.spray(18.5, 20.5, 300.0, 0.0, 50, "sand", spread=0.2)
        sb.step(120)
        assert far_side(sb, label, home) == (0, 0)
        grid = sb.terrain.material_grid()
        assert int(np.count_nonzero(grid[:, :20] == 2)) + sb.census().dynamic == 50  # sand, all near


# -------------------------------------------------------------------- unbury
@pytest.mark.parametrize("kernels", ["vector", "scalar"])
def test_paint_over_a_pixel_next_to_a_10_px_wall_keeps_it_on_its_side(kernels):
    """Dirt painted over a pixel resting against a 10-px metal wall: the nearest air by
    distance is behind the wall (11 px), but the pixel is pushed out through the new dirt
    to the left (16 px) -- it used to land on the far side."""
    with Sandbox(64, 40, gravity=0.0, kernels=kernels) as sb:
        sb.paint_rect(30, 0, 10, 40, "metal")
        sb.spray(29.5, 20.5, 0.0, 0.0, 1, "sand")
        sb.paint_rect(14, 0, 16, 40, "dirt")
        assert (float(sb.pixels.x[0]), float(sb.pixels.y[0])) == (13.5, 20.5)


@pytest.mark.parametrize("kernels", ["vector", "scalar"])
def test_a_deeply_buried_pixel_costs_a_local_search(kernels):
    """Painting a 400×400 block over a pixel 200 px deep: the search looks only at squares
    of radius 3, 8 and 32 around it (no whole-world scan exists any more), finds nothing,
    and the pixel waits at rest, its mass still in flight (the ledger stays exact).  It
    never jumps through the rock to an air pocket; once a shaft reaches it, it is freed."""
    from pixel_terrain.engine.kernels import deposit as module
    assert not hasattr(module, "nearest_free_cell_global")
    with Sandbox(600, 600, kernels=kernels) as sb:
        sb.spray(300.5, 300.5, 0.0, 0.0, 1, "sand")
        sb.paint_rect(100, 100, 400, 400, "rock")
        assert (float(sb.pixels.x[0]), float(sb.pixels.y[0])) == (300.5, 300.5)
        assert (float(sb.pixels.vx[0]), float(sb.pixels.vy[0])) == (0.0, 0.0)
        c = sb.census()
        assert c.dynamic == 1 and c.static + c.dynamic == c.created - c.destroyed - c.escaped
        sb.step(3)  # waits: its ray starts inside solid, the bounded search finds nothing
        assert (float(sb.pixels.x[0]), float(sb.pixels.y[0])) == (300.5, 300.5)
        sb.paint_rect(300, 280, 1, 10, "air")  # a pocket 11 px above it: not through the rock
        sb.step()
        assert (float(sb.pixels.x[0]), float(sb.pixels.y[0])) == (300.5, 300.5)
        sb.paint_rect(300, 290, 1, 10, "air")  # dug down to it: it leaves through the air
        sb.step()
        assert float(sb.pixels.y[0]) < 300 and sb.census().dynamic + sb.census().static \
            == sb.ledger.created - sb.ledger.destroyed - sb.ledger.escaped


# -------------------------------------------------------------------- debris
@pytest.mark.parametrize("kernels", ["vector", "scalar"])
def test_debris_never_merges_across_a_wall_at_resolution_3(kernels):
    """Resolution 3: the blocks x 0..2 straddle a metal wall at x = 1.  Each side's
    removed dirt becomes its own debris, launched from its own cells."""
    with Sandbox(12, 12, destruction_resolution=3, kernels=kernels, gravity=0.0) as sb:
        sb.paint_rect(0, 0, 12, 12, "dirt")
        sb.paint_rect(1, 0, 1, 12, "metal")
        before = sb.terrain.material_grid().copy()
        sb.explode(1.5, 6.0, 4.0, debris_speed=0.0)
        removed = (before != 0) & (sb.terrain.material_grid() == 0)
        x, mass = np.asarray(sb.pixels.x), np.asarray(sb.pixels.mass)
        assert int(mass[x < 1].sum()) == int(removed[:, :1].sum()) > 0
        assert int(mass[x > 2].sum()) == int(removed[:, 2:].sum()) > 0
        assert int(mass.sum()) == int(removed.sum())


@pytest.mark.parametrize("kernels", ["vector", "scalar"])
def test_debris_never_merges_across_a_diagonal_wall_at_resolution_2(kernels):
    """Resolution 2, a 2×2 block with metal on one diagonal and dirt on the other: the two
    dirt cells touch only at a corner, so they are two debris of mass 1, each at its cell."""
    with Sandbox(8, 8, destruction_resolution=2, kernels=kernels, gravity=0.0) as sb:
        sb.paint_rect(2, 2, 2, 2, "dirt")
        sb.paint_rect(3, 2, 1, 1, "metal")
        sb.paint_rect(2, 3, 1, 1, "metal")
        sb.explode(3.0, 3.0, 2.0, debris_speed=0.0)
        cells = sorted(zip(np.asarray(sb.pixels.x).tolist(), np.asarray(sb.pixels.y).tolist(),
                           np.asarray(sb.pixels.mass).tolist()))
        assert cells == [(2.5, 2.5, 1), (3.5, 3.5, 1)]


def _pour_into_a_well(width: int) -> tuple[int, int, int, str]:
    """Pour 5 sand pixels a step into an 8-px rock well until it is full and the pour
    buries itself; the rest of the world (``width`` wide) is rock."""
    from pixel_terrain.engine.kernels import deposit as module
    # The work counters count the numpy twins' work.
    with Sandbox(width, 40, seed=5, kernels="vector") as sb:
        sb.paint_rect(0, 0, width, 40, "rock")
        sb.paint_rect(2, 0, 8, 39, "air")
        raycast.WORK.reset()
        module.WORK.reset()
        for _ in range(120):
            sb.spray(5.5, 0.5, 0.0, 50.0, 5, "sand", spread=0.5)
            sb.step()
        c = sb.census()
        assert c.static + c.dynamic == c.created - c.destroyed - c.escaped
        assert c.destroyed == 8 * 39  # the well dug by painting air; nothing else
        pixels = sb.pixels
        state = repr((np.asarray(pixels.x).tolist(), np.asarray(pixels.y).tolist(), c.created - c.static))
        return raycast.WORK.points, module.WORK.cells, len(pixels), state


def test_a_buried_pour_costs_the_same_in_any_world_width():
    """The pour fills its well (312 cells) and then spawns inside its own pile: the
    unbury search and the ray walks do the same work, cell for cell, in a 64-px and a
    2048-px wide world -- the cost follows the burial, never the world (the old
    whole-world scan looked at every cell once the search passed radius 48)."""
    narrow, wide = _pour_into_a_well(64), _pour_into_a_well(2048)
    assert narrow == wide
    points, cells, moving, _ = narrow
    assert cells > 0 and moving > 0  # the pour did bury itself and pixels wait above the well
