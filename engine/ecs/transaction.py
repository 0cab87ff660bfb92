"""Transactions: a step or an edit that raises leaves the sandbox as it was before it.

:func:`run_atomically` is the one transaction.  :meth:`Sandbox.step` runs each step in
it, and so does every editing call made between steps (``paint_rect``, ``explode``,
``spray``, ``queue_explosion``, ``load_terrain``, ``load_property_mask``,
``systems.game.spawn_player``: the :func:`atomic` decorator); an edit made inside a step
(or inside a plugin being applied) is covered by that transaction instead.  It makes an
``engine.ecs.state.Checkpoint`` (the sandbox's one undo, also used when a plugin is
applied) before the body and commits it after; if the body raises, the checkpoint
rolls back everything the sandbox declares as state.  A step's error comes out as
:class:`StepError` naming the system (the original exception is its ``__cause__``), an
edit's as it was raised.  What is restored, and what that costs a step that does not
fail, is listed in ``engine.ecs.state``.

Atomic against interrupts too: the checkpoint is made, committed and rolled back with
``SIGINT`` held (:func:`interrupts_held`: a Ctrl-C that arrives then is delivered just
after), so an interrupt lands either before the undo exists, inside the body (it is
undone) or after the commit (it stands); it always comes out as ``KeyboardInterrupt``
-- one that numba reports from compiled code as a ``SystemError`` included
(:func:`interrupt_behind`).

And against running out of memory: the undo's copies are all made before the body
writes anything (the checkpoint; a paint journals its rectangle before it paints), so
running out while making them refuses the call with nothing changed; running out in
the body is undone like any error; and the undo itself allocates next to nothing (it
writes saved values back in place), with an emergency reserve of address space
(:data:`RESERVE_BYTES`, never touched, so it costs no memory) released for it to
recount the terrain's books in.  Either way the caller gets a
:class:`TransactionMemoryError` (a ``MemoryError``; inside a step, the
:class:`StepError`'s cause) and a sandbox exactly as before.
"""

from __future__ import annotations

import functools
import signal
import threading
import traceback
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, TypeVar

if TYPE_CHECKING:
    from pixel_terrain.engine.ecs.schedule import SystemSpec
    from pixel_terrain.engine.ecs.state import Checkpoint
    from pixel_terrain.engine.sandbox import Sandbox

_T = TypeVar("_T")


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


class TransactionMemoryError(MemoryError):
    """A step or an edit ran out of memory and was refused or undone: the sandbox is
    exactly as it was before the call (``__cause__``: the original ``MemoryError``)."""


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


# ------------------------------------------------------------------ transactions
#: Address space kept in reserve for an undo to recount the terrain's books in (its
#: largest temporaries are bounded by ``engine.world.terrain.RECOUNT_CELLS``).  Never
#: written, so its pages are never faulted in: it costs address space, not memory.
RESERVE_BYTES = 32 << 20
_reserve: list[bytes] = []


def _keep_reserve() -> None:
    if not _reserve:
        try:
            _reserve.append(bytes(RESERVE_BYTES))  # (calloc: the pages stay untouched)
        except MemoryError:
            pass  # taken again after the next undo


def _undo(checkpoint: "Checkpoint", error: BaseException) -> None:
    """Roll ``checkpoint`` back (interrupts held) after ``error``; out of memory, first
    let go of what the failed call still holds (its frames' locals) and of the reserve."""
    with interrupts_held():
        if isinstance(error, MemoryError):
            traceback.clear_frames(error.__traceback__)  # (frames still running are left alone)
            _reserve.clear()
        checkpoint.rollback()
        _keep_reserve()


def run_atomically(sb: "Sandbox", body: Callable[[], _T], *, what: str,
                   wrap: Callable[[Exception], Exception | None] | None = None, nested: bool = False) -> _T:
    """Run ``body()`` as one transaction on ``sb`` (see the module docstring): it either
    wholly happens or, whatever it raises, the sandbox is as before.

    ``what`` names the call in errors; ``wrap`` turns the body's exception into the one
    raised (``StepError`` for a step; None: raised as it is, a ``MemoryError`` as a
    :class:`TransactionMemoryError`).  An interrupt always comes out as ``KeyboardInterrupt``.
    ``nested`` (applying a plugin): inside another transaction, journal no pixels or
    terrain (the outer one covers them; see ``engine.ecs.state.Checkpoint``).
    """
    holds = hold_depth()
    checkpoint: Checkpoint | None = None
    committed = False
    try:
        with interrupts_held():
            checkpoint = sb.checkpoint(what=what, nested=nested)
        result = body()
        with interrupts_held():
            checkpoint.commit()
            committed = True
    except BaseException as error:
        if checkpoint is not None and not committed:
            _undo(checkpoint, error)
        checkpoint = None
        # (No local of this frame may refer to the error raised from it, or its traceback
        # would hold this frame in a reference cycle: the failed call's frames -- and a
        # world block suspended in them -- would wait for the garbage collector, in
        # whichever thread it runs.)
        replacement = _failure(error, holds, committed, what, wrap)
        if replacement is None:
            raise
        try:
            raise replacement.with_traceback(None) from (None if isinstance(replacement, KeyboardInterrupt)
                                                         else error)
        finally:
            del replacement
    if release_holds(holds):  # (no hold outlives its transaction)
        raise KeyboardInterrupt  # the call stands
    return result


def _failure(error: BaseException, holds: int, committed: bool, what: str,
             wrap: Callable[[Exception], Exception | None] | None) -> BaseException | None:
    """What a failed transaction raises instead of ``error`` (None: ``error`` itself)."""
    interrupt = interrupt_behind(error)
    if release_holds(holds) and interrupt is None:
        interrupt = KeyboardInterrupt()  # one that arrived while held
    if interrupt is not None:
        return interrupt if interrupt is not error else None  # undone (or kept whole), passed on as it is
    if committed or not isinstance(error, Exception):
        return None
    wrapped = wrap(error) if wrap is not None else None
    if wrapped is not None:
        return wrapped
    if isinstance(error, MemoryError) and not isinstance(error, TransactionMemoryError):
        return TransactionMemoryError(f"{what} ran out of memory and was undone: the sandbox is unchanged")
    return None


_Edit = TypeVar("_Edit", bound=Callable[..., Any])


def atomic(edit: _Edit) -> _Edit:
    """Make ``edit(sandbox, ...)`` (a Sandbox method, or a function whose first argument
    is the sandbox) one transaction when called between steps; inside a step or a
    plugin's application it runs as it is, under that transaction."""
    what = edit.__name__

    @functools.wraps(edit)
    def transacted(sb: "Sandbox", *args: Any, **kwargs: Any) -> Any:
        if sb.pixels.in_transaction:
            return edit(sb, *args, **kwargs)
        return run_atomically(sb, lambda: edit(sb, *args, **kwargs), what=what)
    return transacted  # type: ignore[return-value]
