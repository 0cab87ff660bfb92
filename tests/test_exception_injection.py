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
from pixel_terrain.engine.ecs.queries import WorldBlock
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
    """A ``with`` line that holds interrupts (or switches esper's world, which takes and
    gives back its lock with interrupts held): the tracer reports it again between the
    block's end and its ``__exit__`` call, where no real exception can arise, so an
    injection there would only test the tracer."""
    line = linecache.getline(frame.f_code.co_filename, frame.f_lineno).strip()
    return line.startswith("with ") and ("interrupts_held" in line or "kernel_writes" in line
                                         or ".world()" in line)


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


# ------------------------------------------------------------------ editing calls
# The same at every executed line of an editing call made between steps (``explode``,
# ``spray``, ``paint_rect`` painting and erasing, ``spawn_player``), the undo's set-up
# (the checkpoint's copies) included: each injection must come out as raised, with the
# sandbox as before the call, and the call made again must give what it gives untouched.
EDIT_INJECTIONS_FAST = 12   # per call and path, in the fast loop
EDIT_INJECTIONS_SLOW = 120  # per call and path, marked slow
_EDITS = ("explode", "spray", "paint_rect", "erase", "spawn_player")


def _edit_world(kernels: str) -> Sandbox:
    from test_edit_atomicity import make_world
    return make_world(kernels)


def _edit(name: str):
    from test_edit_atomicity import EDITS
    return EDITS[name]


def _edit_code(name: str):
    from pixel_terrain.systems import game
    function = game.spawn_player if name == "spawn_player" else \
        getattr(Sandbox, "paint_rect" if name == "erase" else name)
    return function.__wrapped__.__code__


_WORLD_BLOCK = {WorldBlock.__enter__.__code__, WorldBlock.__exit__.__code__}


class _EditTrap(_LineTrap):
    """Counts line events inside one editing call's body and the undo's copying."""

    def __init__(self, name: str, at: int | None = None) -> None:
        from pixel_terrain.engine.ecs.state import Checkpoint
        self.codes = {_edit_code(name), Checkpoint._take.__code__}
        self.at = at
        self.count = 0

    def __call__(self, frame, event, arg):
        # Switching esper's world (Sandbox.world: WorldBlock, esper's switch_world) takes
        # a lock and swaps globals one by one, with interrupts held: nothing can raise there.
        if frame.f_code.co_name == "switch_world" or frame.f_code in _WORLD_BLOCK:
            return None
        return super().__call__(frame, event, arg)


def _traced(trap, call) -> None:
    sys.settrace(trap)
    try:
        call()
    finally:
        sys.settrace(None)


def _injected_behind(error: BaseException | None) -> Injected | None:
    """The injection that ``error`` is or was caused by (numba reports an exception raised
    in a Python function compiled code calls as a ``SystemError`` whose context it is)."""
    seen = set()
    while error is not None and id(error) not in seen:
        if isinstance(error, Injected):
            return error
        seen.add(id(error))
        error = error.__cause__ or error.__context__
    return None


def _inject_into_edits(kernels: str, name: str, injections: int) -> tuple[list, int, int]:
    edit = _edit(name)
    with _edit_world(kernels) as sb:
        _traced(_EditTrap(name), lambda: edit(sb))  # warm: first calls fill caches, import lazily
    with _edit_world(kernels) as sb:
        before = sb.state_hash()
        counter = _EditTrap(name)
        result = _traced(counter, lambda: edit(sb))
        after = sb.state_hash()
        sb.step()
        after_step = sb.state_hash()
    lines = counter.count
    assert lines > 20
    rng = np.random.default_rng(len(name))
    points = np.unique(np.concatenate([np.linspace(1, lines, injections // 2).astype(int),
                                       rng.integers(1, lines + 1, injections - injections // 2)]))
    inexact, raised = [], 0
    for at in points.tolist():
        with _edit_world(kernels) as sb:
            trap = _EditTrap(name, at)
            try:
                _traced(trap, lambda: edit(sb))
            except Exception as error:
                injected = _injected_behind(error)
                if injected is None:
                    raise
                raised += 1
                where = str(injected)
            else:
                continue  # swallowed where it was raised, or past the last line
            problems = []
            if sb.state_hash() != before:
                problems.append("hash")
            try:
                sb.terrain.check_consistency()
            except AssertionError as error:
                problems.append(f"terrain: {error}")
            if not sb.census().balanced:
                problems.append("census")
            if sb.pixels.in_transaction or sb.terrain.in_transaction:
                problems.append("left in a transaction")
            if not problems:
                assert edit(sb) == result or result is None
                if sb.state_hash() != after:
                    problems.append("the call made again differs")
                sb.step()
                if sb.state_hash() != after_step:
                    problems.append("the step after differs")
            if problems:
                inexact.append((at, where, problems))
    return inexact, raised, len(points)


@pytest.mark.parametrize("name", _EDITS)
@pytest.mark.parametrize("kernels", KERNELS)
def test_an_exception_at_lines_of_an_edit_is_undone_exactly(kernels, name):
    inexact, raised, tried = _inject_into_edits(kernels, name, EDIT_INJECTIONS_FAST)
    assert inexact == [], f"{len(inexact)} of {tried} injections not undone exactly: {inexact[:10]}"
    assert raised > tried // 2


@pytest.mark.slow
@pytest.mark.parametrize("name", _EDITS)
@pytest.mark.parametrize("kernels", KERNELS)
def test_an_exception_at_any_line_of_an_edit_is_undone_exactly(kernels, name):
    inexact, raised, tried = _inject_into_edits(kernels, name, EDIT_INJECTIONS_SLOW)
    assert inexact == [], f"{len(inexact)} of {tried} injections not undone exactly: {inexact[:10]}"
    assert raised > tried * 9 // 10
