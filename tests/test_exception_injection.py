"""An exception raised at any executed line of any system leaves the step undone exactly.

``sys.settrace`` counts the lines a step executes inside its systems (and everything
they call: kernels on the scalar and vector paths, a plugin's own systems), then each
of a spread of those lines is made to raise in a fresh copy of the same sandbox.  Every
injection must come out as a ``StepError`` with the sandbox as before the step: the same
hash, consistent terrain, a balanced census, and a next step equal to a twin's.
"""

from __future__ import annotations

import linecache
import sys

import numpy as np
import pytest
from strategies import KERNELS

from pixel_terrain.components import Intent
from pixel_terrain.engine import Sandbox, StepError
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.systems.game import FixedController, game_plugin, spawn_player

INJECTIONS_PER_PATH = 120
_MACHINERY = ("engine/ecs/transaction.py", "/signal.py", "/contextlib.py")


class Injected(RuntimeError):
    pass


def _make(kernels: str) -> Sandbox:
    sb = Sandbox(96, 64, seed=9, kernels=kernels, settle=True, plugins=[physics_plugin, game_plugin])
    sb.paint_rect(0, 40, 96, 24, "dirt")
    spawn_player(sb, 20, 30, FixedController(Intent(aim_x=80, aim_y=45, fire=True, spray=True)))
    sb.spray(40, 10, 0, 200, 60, "sand", spread=0.3)
    sb.step(6)  # bullets, blasts, deposits and settling under way
    return sb


def _holds_interrupts(frame) -> bool:
    """A ``with`` line that holds interrupts: the tracer reports it again between the
    block's end and its ``__exit__`` call, where no real exception can arise (a Ctrl-C
    is held), so an injection there would only test the tracer."""
    line = linecache.getline(frame.f_code.co_filename, frame.f_lineno).strip()
    return line.startswith("with ") and ("interrupts_held" in line or "kernel_writes" in line)


class _LineTrap:
    """Counts line events inside the systems of ``sb``'s schedule; raises at line ``at``."""

    def __init__(self, sb: Sandbox, at: int | None = None) -> None:
        self.codes = {spec.fn.__code__ for spec in sb.step_plan if hasattr(spec.fn, "__code__")}  # as run: fused too
        self.at = at
        self.count = 0

    def _inside_a_system(self, frame) -> bool:
        while frame is not None:
            if frame.f_code in self.codes:
                return True
            frame = frame.f_back
        return False

    def __call__(self, frame, event, arg):
        # Not inside the undo's own machinery (the interrupt hold around writes and the
        # stdlib's signal.signal and with-statement helpers): an exception there is no system's.
        if event == "call" and not frame.f_code.co_filename.endswith(_MACHINERY) \
                and self._inside_a_system(frame):
            return self._line
        return None

    def _line(self, frame, event, arg):
        if event == "line" and not _holds_interrupts(frame):
            self.count += 1
            if self.count == self.at:
                raise Injected(f"injected at {frame.f_code.co_filename}:{frame.f_lineno}")
        return self._line


def _traced_step(sb: Sandbox, trap: _LineTrap) -> None:
    sys.settrace(trap)
    try:
        sb.step()
    finally:
        sys.settrace(None)


@pytest.mark.slow
@pytest.mark.parametrize("kernels", KERNELS)
def test_an_exception_at_any_line_of_any_system_is_undone_exactly(kernels):
    with _make(kernels) as sb:
        counter = _LineTrap(sb)
        before = sb.state_hash()
        _traced_step(sb, counter)
        after_one = sb.state_hash()
        sb.step()
        after_two = sb.state_hash()
    lines = counter.count
    assert lines > 100
    rng = np.random.default_rng(5)
    points = np.unique(np.concatenate([np.linspace(1, lines, INJECTIONS_PER_PATH // 2).astype(int),
                                       rng.integers(1, lines + 1, INJECTIONS_PER_PATH // 2)]))
    inexact, swallowed = [], []
    for at in points.tolist():
        with _make(kernels) as sb:
            assert sb.state_hash() == before
            trap = _LineTrap(sb, at)
            try:
                _traced_step(sb, trap)
            except StepError as error:
                where = str(error.__cause__)
            else:
                if trap.count >= at:  # raised, and swallowed where it was raised (numpy's
                    swallowed.append(at)  # array_equal catches every Exception): no undo to judge
                continue  # (else past the last line: a warm cache made this step shorter)
            problems = []
            if sb.state_hash() != before:
                problems.append("hash")
            try:
                sb.terrain.check_consistency()
            except AssertionError as error:
                problems.append(f"terrain: {error}")
            if not sb.census().balanced:
                problems.append("census")
            if not problems:
                sb.step()
                if sb.state_hash() != after_one:
                    problems.append("next step differs")
                sb.step()
                if sb.state_hash() != after_two:
                    problems.append("second step differs")
            if problems:
                inexact.append((at, where, problems))
    assert inexact == [], f"{len(inexact)} of {len(points)} injections not undone exactly: {inexact[:10]}"
    assert len(swallowed) < len(points) // 10, f"most injections must raise: {swallowed} were swallowed"
