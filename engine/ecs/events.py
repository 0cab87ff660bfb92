"""Events: what happened this step (or the last), for any system that cares.

esper's own event registry holds its handlers weakly and calls them at once; the
Sandbox keeps this queue instead (the ``"event_queue"`` resource, ``sandbox.events``).
Several systems may ``emit`` one kind without ordering each other: events are
numbered in emission order, and the schedule's order is deterministic, so the order
within a step is too.  A system reads with ``read(kind, reader)`` and gets every event
of that kind it has not seen yet -- emitted earlier in this step or during the last
one (double buffered, like Bevy's events): an event lives until the end of the step
after the one it was emitted in.  Each reader keeps its own cursor, so it sees an
event exactly once, whether it runs before or after the emitter.

Payloads are plain JSON data (a dict), so the queue is saved and hashed like any
resource.  Kinds must be declared (``declare``) before systems emit them; a system
lists the kinds it emits in ``emits=`` and the kinds it reads in ``reads=``.

The core emits one kind, :data:`EXPLOSION`: every blast -- ``Sandbox.explode``, the
queue bullets and scripted events fill, chain reactions -- goes through one function
(``engine.physics.blast``), which emits ``{"x", "y", "radius", "debris_speed",
"debris", "carved": {material: cells}, "centroids": {material: [x, y]}}``.
"""

from __future__ import annotations

import copy
from typing import Any

from pixel_terrain.engine.ecs.resources import plain_data

EXPLOSION = "explosion"
#: Events kept at most this many (a runaway emitter fails loudly instead of eating memory).
MAX_EVENTS = 1_000_000


class EventQueue:
    """Numbered events of declared kinds, with one read cursor per (reader, kind)."""

    def __init__(self) -> None:
        self.kinds: set[str] = set()
        self._events: list[tuple[int, int, str, dict[str, Any]]] = []  # (seq, step, kind, payload)
        self._next = 0
        self._cursors: dict[str, int] = {}
        self._step = 0

    def declare(self, kind: str) -> str:
        """Make ``kind`` an event kind systems may emit and read (idempotent)."""
        if not isinstance(kind, str) or not kind:
            raise ValueError(f"kind must be a non-empty string, got {kind!r}")
        self.kinds.add(kind)
        return kind

    def _check_kind(self, kind: str) -> None:
        if kind not in self.kinds:
            raise ValueError(f"kind must be a declared event kind {sorted(self.kinds)}, got {kind!r}")

    def emit(self, kind: str, payload: dict[str, Any]) -> None:
        """Record one event of ``kind`` (``payload``: plain JSON data)."""
        self._check_kind(kind)
        if not isinstance(payload, dict):
            raise ValueError(f"payload must be a dict of plain data, got {type(payload).__name__}")
        if len(self._events) >= MAX_EVENTS:
            raise ValueError(f"more than {MAX_EVENTS} events in two steps: an emitter runs away")
        self._events.append((self._next, self._step, kind, plain_data(payload, "payload")))
        self._next += 1

    def read(self, kind: str, reader: str) -> list[dict[str, Any]]:
        """The events of ``kind`` that ``reader`` has not read yet, oldest first."""
        self._check_kind(kind)
        key = f"{reader}\x00{kind}"
        cursor = self._cursors.get(key, 0)
        found = [payload for seq, _, k, payload in self._events if k == kind and seq >= cursor]
        self._cursors[key] = self._next
        return found

    def emitted(self, kind: str) -> list[dict[str, Any]]:
        """Every retained event of ``kind`` (this step's and the last), oldest first."""
        self._check_kind(kind)
        return [payload for _, _, k, payload in self._events if k == kind]

    def start_step(self, step: int) -> None:
        """Called by the Sandbox before each step: drop events older than the last step."""
        self._step = step
        if self._events and self._events[0][1] < step - 1:
            self._events = [e for e in self._events if e[1] >= step - 1]

    def __len__(self) -> int:
        return len(self._events)

    def snapshot(self) -> tuple[Any, ...]:
        """The queue's contents, for :meth:`restore_snapshot` (a failed step is undone)."""
        # payloads are handed to readers, who may edit them: copied deep (they are small)
        events = [(seq, step, kind, copy.deepcopy(payload)) for seq, step, kind, payload in self._events]
        return (events, self._next, dict(self._cursors), self._step, set(self.kinds))

    def restore_snapshot(self, snapshot: tuple[Any, ...]) -> None:
        events, self._next, cursors, self._step, kinds = snapshot
        self._events = list(events)
        self._cursors = dict(cursors)
        self.kinds = set(kinds)

    # ------------------------------------------------------------ codec
    def encode(self) -> dict[str, Any]:
        return {"next": self._next, "step": self._step,
                "events": [[seq, step, kind, payload] for seq, step, kind, payload in self._events],
                "cursors": dict(sorted(self._cursors.items()))}

    def restore(self, data: Any) -> None:
        """Replace the contents with encoded ``data``; ``ValueError`` naming what is wrong."""
        if not isinstance(data, dict) or set(data) != {"next", "step", "events", "cursors"}:
            raise ValueError("event queue: expected keys next, step, events, cursors")
        next_seq, step = data["next"], data["step"]
        for name, value in (("next", next_seq), ("step", step)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"event queue: {name} must be an int >= 0, got {value!r}")
        events = []
        last = -1
        if not isinstance(data["events"], list) or len(data["events"]) > MAX_EVENTS:
            raise ValueError("event queue: events must be a list")
        for item in data["events"]:
            if not (isinstance(item, list) and len(item) == 4):
                raise ValueError(f"event queue: bad event {item!r}")
            seq, at, kind, payload = item
            if isinstance(seq, bool) or not isinstance(seq, int) or not last < seq < next_seq:
                raise ValueError(f"event queue: event numbers must increase below {next_seq}, got {seq!r}")
            if isinstance(at, bool) or not isinstance(at, int) or not step - 1 <= at <= step:
                raise ValueError(f"event queue: event step must be {step - 1}..{step}, got {at!r}")
            if kind not in self.kinds:
                raise ValueError(f"event queue: unknown event kind {kind!r}; declared: {sorted(self.kinds)}")
            if not isinstance(payload, dict):
                raise ValueError("event queue: payloads must be dicts")
            events.append((seq, at, kind, plain_data(payload, "event payload")))
            last = seq
        cursors = data["cursors"]
        if not isinstance(cursors, dict) or not all(
                isinstance(k, str) and isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= next_seq
                for k, v in cursors.items()):
            raise ValueError("event queue: cursors must map strings to ints in 0..next")
        self._events, self._next, self._step, self._cursors = events, next_seq, step, dict(cursors)


class EventCodec:
    """Saves the Sandbox's event queue in place (decode fills the existing queue)."""

    def __init__(self, queue: EventQueue) -> None:
        self.queue = queue

    def encode(self, value: EventQueue) -> Any:
        return value.encode()

    def decode(self, data: Any) -> EventQueue:
        self.queue.restore(data)
        return self.queue
