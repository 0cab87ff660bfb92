"""A stateful hypothesis test over the Sandbox facade.

Random sequences of paint / explode / spray / step / advance calls on a small world;
after every call the ledger balances (counted afresh from the arrays), every pixel
column is finite, no moving pixel is inside solid, the terrain's derived counts are
consistent and every mass is >= 1.  At teardown the logged calls are replayed on a
fresh sandbox (same kernels: determinism) and on a scalar-kernel sandbox (the
reference twin); both must reproduce the state hash after every call.
"""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, precondition, rule

from strategies import buried_but_not_waiting
from pixel_terrain.engine import Sandbox

W, H = 64, 48
MATERIALS = ("dirt", "sand", "rock", "metal", 1, 3)
SPEED = st.floats(-3000, 3000, allow_nan=False)


def _call(sb: Sandbox, name: str, args: tuple, kwargs: dict):
    return getattr(sb, name)(*args, **kwargs)


class SandboxMachine(RuleBasedStateMachine):
    def __init__(self) -> None:
        super().__init__()
        self.sb: Sandbox | None = None
        self.options: dict = {}
        self.log: list[tuple[str, tuple, dict, object, str]] = []

    # --------------------------------------------------------------- setup
    @initialize(seed=st.integers(0, 2**63 - 1), resolution=st.integers(1, 3),
                debris=st.sampled_from(["ejecta", "radial"]), floor=st.integers(0, H))
    def create(self, seed, resolution, debris, floor):
        self.options = dict(seed=seed, destruction_resolution=resolution, debris=debris)
        self.sb = Sandbox(W, H, **self.options)
        if floor < H:
            self.do("paint_rect", 0, floor, W, H - floor, "dirt")

    def do(self, name: str, *args, **kwargs):
        result = _call(self.sb, name, args, kwargs)
        self.log.append((name, args, kwargs, result, self.sb.state_hash()))
        return result

    # --------------------------------------------------------------- rules
    @rule(x=st.integers(-20, W + 5), y=st.integers(-20, H + 5), w=st.integers(1, W + 20),
          h=st.integers(1, H + 20), material=st.sampled_from(MATERIALS + ("air", 0)))
    def paint_rect(self, x, y, w, h, material):
        grid = np.asarray(self.sb.terrain.material_grid())
        block = grid[max(y, 0):max(min(y + h, H), 0), max(x, 0):max(min(x + w, W), 0)]
        erasing = material in ("air", 0)
        expected = int((block != 0).sum()) if erasing else int((block == 0).sum())
        assert self.do("paint_rect", x, y, w, h, material) == expected

    @rule(x=st.floats(-40, W + 40), y=st.floats(-40, H + 40), radius=st.floats(0, 30),
          debris_speed=st.sampled_from([800.0, 0.0, 3000.0]))
    def explode(self, x, y, radius, debris_speed):
        before = self.sb.census()
        pixels = len(self.sb.pixels)
        launched = self.do("explode", x, y, radius, debris_speed=debris_speed)
        after = self.sb.census()
        assert len(self.sb.pixels) == pixels + launched
        # Carved cells become debris one for one; each debris pixel carries >= 1 of them.
        assert before.static - after.static == after.dynamic - before.dynamic >= launched

    @rule(x=st.floats(-40, W + 40), y=st.floats(-40, H + 40), radius=st.floats(0, 30))
    def queue_explosion(self, x, y, radius):
        self.do("queue_explosion", x, y, radius)

    @rule(x=st.floats(0, W, exclude_max=True), y=st.floats(0, H, exclude_max=True), vx=SPEED, vy=SPEED,
          count=st.integers(0, 50), material=st.sampled_from(MATERIALS), spread=st.floats(0, 2))
    def spray(self, x, y, vx, vy, count, material, spread):
        created = self.sb.ledger.created
        assert self.do("spray", x, y, vx, vy, count, material, spread=spread) == count
        assert self.sb.ledger.created == created + count

    @rule(n=st.integers(1, 5))
    def step(self, n):
        steps = self.sb.clock.steps
        self.do("step", n)
        assert self.sb.clock.steps == steps + n

    @rule(seconds=st.floats(0, 0.2))
    def advance(self, seconds):
        steps = self.sb.clock.steps
        ran = self.do("advance", seconds)
        assert 0 <= ran <= self.sb.clock.max_steps
        assert self.sb.clock.steps == steps + ran

    @precondition(lambda self: self.sb is not None and len(self.sb.pixels) > 0)
    @rule(data=st.data())
    def paint_over_a_moving_pixel(self, data):
        i = data.draw(st.integers(0, len(self.sb.pixels) - 1))
        cx, cy = int(np.floor(self.sb.pixels.x[i])), int(np.floor(self.sb.pixels.y[i]))
        r = data.draw(st.integers(0, 6))
        self.do("paint_rect", cx - r, cy - r, 2 * r + 1, 2 * r + 1, data.draw(st.sampled_from(MATERIALS)))

    # ---------------------------------------------------------- invariants
    @invariant()
    def ledger_balances(self):
        if self.sb is None:
            return
        static = int(np.count_nonzero(self.sb.terrain.material))
        dynamic = int(np.asarray(self.sb.pixels.mass).sum())
        ledger = self.sb.ledger
        assert static + dynamic == ledger.created - ledger.destroyed - ledger.escaped, (
            static, dynamic, ledger)
        assert self.sb.census().balanced

    @invariant()
    def pixels_are_finite_and_massive(self):
        if self.sb is None:
            return
        p = self.sb.pixels
        for name in ("x", "y", "vx", "vy", "prev_x", "prev_y"):
            assert np.isfinite(getattr(p, name)).all(), name
        assert (np.asarray(p.mass) >= 1).all()

    @invariant()
    def no_moving_pixel_inside_solid(self):
        if self.sb is None or len(self.sb.pixels) == 0:
            return
        # Only a waiting pixel (at rest, no free cell within the unbury search) may be.
        assert not buried_but_not_waiting(self.sb)

    @invariant()
    def pixels_are_in_the_live_region(self):
        if self.sb is None or len(self.sb.pixels) == 0:
            return
        p = self.sb.pixels
        # Escaped pixels are dropped at the end of each step; fresh ones are in the world.
        assert ((p.x >= 0) & (p.x < W) & (p.y >= -H) & (p.y < H)).all()

    @invariant()
    def terrain_is_consistent(self):
        if self.sb is None:
            return
        self.sb.terrain.check_consistency()

    # ------------------------------------------------------------ teardown
    def teardown(self):
        if self.sb is None:
            return
        try:
            for kernels in (self.sb.kernels.name, "scalar"):
                with Sandbox(W, H, kernels=kernels, **self.options) as replay:
                    for k, (name, args, kwargs, result, digest) in enumerate(self.log):
                        again = _call(replay, name, args, kwargs)
                        assert again == result, (kernels, k, name, args)
                        assert replay.state_hash() == digest, (
                            f"{kernels} replay diverged at call {k}: {name}{args}{kwargs}")
        finally:
            self.sb.close()
            self.sb = None


SandboxMachine.TestCase.settings = settings(
    deadline=None, stateful_step_count=30,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
TestSandboxMachine = SandboxMachine.TestCase
