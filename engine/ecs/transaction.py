"""Transactional steps: a system that raises leaves the sandbox as it was before the step.

:meth:`Sandbox.step` opens a :class:`StepCheckpoint` before each step and commits
it after the last system; if a system raises, the checkpoint rolls everything back
and the error comes out as :class:`StepError` naming the system (the original
exception is its ``__cause__``).  What is restored, and what it costs a step that
does not fail:

* the pixel store -- copy-on-write per column into a second buffer kept beside each
  column (:meth:`engine.world.pixels.PixelStore.begin`); columns a step rewrites whole copy
  nothing (a pixel-heavy step costs 12-22 % more with the undo: see docs/saves.md, "Failed steps");
* the terrain -- an undo journal of the cells written (:meth:`engine.world.terrain.Terrain.begin`);
* the ledger, the clock and the random generator's state -- a few numbers;
* every attribute of the sandbox (rebinding), with lists, dicts, sets and numpy
  arrays held in them (the explosion queue, plugin queues) copied one level deep;
* every registered resource (containers copied one level deep, the event queue by
  its own snapshot);
* the esper world -- every entity and its components' attribute values
  (:class:`engine.ecs.queries.WorldSnapshot`), for the few game objects there are.

The material table and the schedule are not restored: systems do not change them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from pixel_terrain.engine.ecs.queries import WorldSnapshot

if TYPE_CHECKING:
    from pixel_terrain.engine.sandbox import Sandbox
    from pixel_terrain.engine.ecs.schedule import SystemSpec

_CONTAINERS = (list, dict, set, np.ndarray)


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


class StepCheckpoint:
    """The sandbox as it was when the checkpoint was made; see the module docstring.

    Make it inside the sandbox's esper world (``with sandbox.world():``).
    """

    __slots__ = ("sandbox", "ledger", "clock", "rng", "attributes", "containers", "world", "resources")

    def __init__(self, sandbox: "Sandbox") -> None:
        self.sandbox = sandbox
        sandbox.pixels.begin()
        sandbox.terrain.begin()
        ledger, clock = sandbox.ledger, sandbox.clock
        self.ledger = (ledger.created, ledger.destroyed, ledger.escaped)
        self.clock = (clock.steps, clock.leftover, clock.dropped_seconds)
        self.rng = sandbox.rng.bit_generator.state
        self.attributes = dict(vars(sandbox))
        self.containers = [(value, value.copy()) for value in self.attributes.values()
                           if isinstance(value, _CONTAINERS)]
        self.world = WorldSnapshot()
        # registered resources: their values, containers copied one level deep, and the
        # event queue through its own snapshot
        self.resources = [(res, res.value, _snapshot(res.value)) for res in sandbox.resource_entries()]

    def commit(self) -> None:
        self.sandbox.pixels.commit()
        self.sandbox.terrain.commit()

    def rollback(self) -> None:
        sandbox = self.sandbox
        state: dict[str, Any] = vars(sandbox)
        state.clear()
        state.update(self.attributes)
        for container, contents in self.containers:
            if isinstance(container, np.ndarray):
                container[...] = contents
                continue
            container.clear()
            if isinstance(container, list):
                container.extend(contents)
            else:
                container.update(contents)
        sandbox.pixels.rollback()
        sandbox.terrain.rollback()
        ledger, clock = sandbox.ledger, sandbox.clock
        ledger.created, ledger.destroyed, ledger.escaped = self.ledger
        clock.steps, clock.leftover, clock.dropped_seconds = self.clock
        sandbox.rng.bit_generator.state = self.rng
        for res, value, snapshot in self.resources:
            res.value = value
            _restore(value, snapshot)
        self.world.restore()


def _snapshot(value: Any) -> Any:
    if hasattr(value, "snapshot") and hasattr(value, "restore_snapshot"):
        return value.snapshot()
    if isinstance(value, _CONTAINERS):
        return value.copy()
    return None


def _restore(value: Any, snapshot: Any) -> None:
    if snapshot is None:
        return
    if hasattr(value, "restore_snapshot"):
        value.restore_snapshot(snapshot)
    elif isinstance(value, np.ndarray):
        value[...] = snapshot
    else:
        value.clear()
        if isinstance(value, list):
            value.extend(snapshot)
        else:
            value.update(snapshot)
