"""Transactional steps: a system that raises leaves the sandbox as it was before the step.

:meth:`Sandbox.step` makes an ``engine.ecs.state.Checkpoint`` (the sandbox's one
undo, also used when a plugin is applied) before each step and commits it after the
last system; if a system raises, the checkpoint rolls back everything the sandbox
declares as state and the error comes out as :class:`StepError` naming the system
(the original exception is its ``__cause__``).  What is restored, and what that costs
a step that does not fail, is listed in ``engine.ecs.state``.

Atomic against interrupts too: the checkpoint is made, committed and rolled back with
``SIGINT`` held (:func:`interrupts_held`: a Ctrl-C that arrives then is delivered just
after), so an interrupt lands either before the undo exists, inside the systems (the
step is undone) or after the commit (the step stands); it always comes out as
``KeyboardInterrupt`` -- one that numba reports from compiled code as a ``SystemError``
included (:func:`interrupt_behind`).
"""

from __future__ import annotations

import signal
import threading
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from pixel_terrain.engine.ecs.schedule import SystemSpec


class StepError(RuntimeError):
    """A system raised during a step; the step was undone.

    ``system`` and ``phase`` name the system, ``step`` is the step number it failed
    in (``clock.steps``, unchanged), and ``__cause__`` is the original exception.
    """

    def __init__(self, spec: "SystemSpec", step: int, cause: BaseException) -> None:
        self.system = spec.name
        self.phase = spec.phase.name
        self.step = step
        super().__init__(f"system {spec.name!r} ({spec.phase.name} phase) failed in step {step}: "
                         f"{type(cause).__name__}: {cause}; the step was undone")


_MAIN_THREAD = threading.main_thread().ident


class _InterruptHold:
    """The context manager behind :func:`interrupts_held`: one shared object and a
    counter, so a hold costs next to nothing (the handler is installed once, on first use)."""

    installed = False  # on_sigint is the SIGINT handler
    depth = 0          # holds open in the main thread
    pending = False    # a SIGINT arrived while held

    @staticmethod
    def on_sigint(signum: int, frame: Any) -> None:
        if _InterruptHold.depth:
            _InterruptHold.pending = True
            return
        raise KeyboardInterrupt  # as Python's own handler does

    def __enter__(self) -> None:
        if threading.get_ident() != _MAIN_THREAD:
            return  # only the main thread receives signals
        if not _InterruptHold.installed:  # (signal.getsignal costs microseconds: asked once)
            if signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
                return  # a handler of the program's own: left alone
            signal.signal(signal.SIGINT, _InterruptHold.on_sigint)  # behaves as the default when not held
            _InterruptHold.installed = True
        _InterruptHold.depth += 1

    def __exit__(self, *exc: object) -> None:
        if not _InterruptHold.installed or threading.get_ident() != _MAIN_THREAD:
            return
        _InterruptHold.depth -= 1
        if _InterruptHold.depth == 0 and _InterruptHold.pending:
            _InterruptHold.pending = False
            raise KeyboardInterrupt


_HOLD = _InterruptHold()


def hold_depth() -> int:
    """How many interrupt holds are open (for :func:`release_holds`)."""
    return _InterruptHold.depth


def release_holds(depth: int) -> bool:
    """Close any holds a failed block left open, back to ``depth`` (a transaction's
    boundary: nothing inside it may leave Ctrl-C held after it); True if an interrupt
    arrived while held and is now due (the caller raises it)."""
    if threading.get_ident() != _MAIN_THREAD or not _InterruptHold.installed:
        return False
    _InterruptHold.depth = depth
    if depth == 0 and _InterruptHold.pending:
        _InterruptHold.pending = False
        return True
    return False


def interrupts_held() -> _InterruptHold:
    """Hold ``SIGINT`` for the block and deliver one that arrived as ``KeyboardInterrupt``
    when the outermost hold ends (in the main thread, with Python's own handler -- which
    is swapped once for one that behaves alike when nothing is held; a program's own
    handler is left alone, and then nothing is held)."""
    return _HOLD


def interrupt_behind(error: BaseException) -> KeyboardInterrupt | None:
    """The ``KeyboardInterrupt`` that ``error`` is, or that caused it (numba turns an
    interrupt inside compiled code into a ``SystemError`` whose context is the
    interrupt); None if there is none."""
    seen: set[int] = set()
    current: BaseException | None = error
    while current is not None and id(current) not in seen:
        if isinstance(current, KeyboardInterrupt):
            return current
        if not isinstance(current, SystemError) and current is not error:
            return None
        seen.add(id(current))
        current = current.__cause__ or current.__context__
    return None
