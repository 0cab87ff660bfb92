"""Transactional steps: a system that raises leaves the sandbox as it was before the step.

:meth:`Sandbox.step` makes an ``engine.ecs.state.Checkpoint`` (the sandbox's one
undo, also used when a plugin is applied) before each step and commits it after the
last system; if a system raises, the checkpoint rolls back everything the sandbox
declares as state and the error comes out as :class:`StepError` naming the system
(the original exception is its ``__cause__``).  What is restored, and what that costs
a step that does not fail, is listed in ``engine.ecs.state``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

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
