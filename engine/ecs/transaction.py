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

import contextlib
import signal
import threading
from collections.abc import Iterator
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


@contextlib.contextmanager
def interrupts_held() -> Iterator[None]:
    """Hold ``SIGINT`` for the block and deliver one that arrived as ``KeyboardInterrupt``
    when it ends (in the main thread with Python's own handler; elsewhere a no-op: only
    the main thread receives signals)."""
    if threading.current_thread() is not threading.main_thread() \
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        yield
        return
    arrived: list[int] = []

    def hold(signum: int, frame: Any) -> None:
        arrived.append(signum)

    try:
        signal.signal(signal.SIGINT, hold)
        yield
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if arrived:
        raise KeyboardInterrupt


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
