"""The system schedule: named phases, declared access, one deterministic order.

A system is a function ``fn(sandbox) -> None`` with a :class:`SystemSpec` saying
its phase, the resources it reads and writes, and the systems (by name) it must
run after.  Phases run in the order of :class:`Phase`; inside a phase systems are
ordered by their ``after`` edges, ties broken by registration order.

:func:`build_schedule` fails loudly (:class:`ScheduleError`, a ``ValueError``):

* an ``after`` that names no registered system in the same or an earlier phase
  (a name ending in ``?`` is optional: it orders only if that system is registered,
  which lets two plugins that may or may not be used together agree on an order);
* a cycle of ``after`` edges;
* an *ambiguity*: two systems in one phase, one writing what the other reads or
  writes, with no chain of ``after`` edges between them.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable, Iterable, Sequence

if TYPE_CHECKING:
    from pixel_terrain.engine.sandbox import Sandbox


class Phase(enum.IntEnum):
    """The phases of one step, in order."""

    INPUT = 0
    INTEGRATE = 1
    COLLIDE = 2
    RESPOND = 3
    EXPLODE = 4
    RENDER = 5


class ScheduleError(ValueError):
    """The systems cannot be put in one unambiguous order."""


SystemFn = Callable[["Sandbox"], None]


@dataclass(frozen=True, slots=True)
class SystemSpec:
    """What a system is and what it touches."""

    name: str
    phase: Phase
    fn: SystemFn
    reads: tuple[str, ...] = ()
    writes: tuple[str, ...] = ()
    after: tuple[str, ...] = ()
    doc: str = field(default="", compare=False)


def system(*, phase: Phase, reads: Iterable[str] = (), writes: Iterable[str] = (),
           after: Iterable[str] = (), name: str | None = None) -> Callable[[SystemFn], SystemFn]:
    """Decorator that attaches a :class:`SystemSpec` to a function as ``fn.spec``."""

    def decorate(fn: SystemFn) -> SystemFn:
        fn.spec = SystemSpec(name=name or fn.__name__, phase=Phase(phase), fn=fn,  # type: ignore[attr-defined]
                             reads=tuple(reads), writes=tuple(writes), after=tuple(after),
                             doc=(fn.__doc__ or "").strip().split("\n")[0])
        return fn

    return decorate


def spec_of(item: SystemSpec | SystemFn) -> SystemSpec:
    if isinstance(item, SystemSpec):
        return item
    spec = getattr(item, "spec", None)
    if not isinstance(spec, SystemSpec):
        raise ScheduleError(f"{item!r} is not a system: decorate it with @system(...) or pass a SystemSpec")
    return spec


def _reachable(graph: dict[str, set[str]], start: str) -> set[str]:
    seen: set[str] = set()
    stack = [start]
    while stack:
        for nxt in graph[stack.pop()]:
            if nxt not in seen:
                seen.add(nxt)
                stack.append(nxt)
    return seen


def build_schedule(systems: Sequence[SystemSpec | SystemFn]) -> tuple[SystemSpec, ...]:
    """Order ``systems`` deterministically; raise :class:`ScheduleError` on any ambiguity."""
    specs = [spec_of(s) for s in systems]
    by_name: dict[str, SystemSpec] = {}
    for spec in specs:
        if spec.name in by_name:
            raise ScheduleError(f"two systems are named {spec.name!r}")
        by_name[spec.name] = spec
    registration = {spec.name: i for i, spec in enumerate(specs)}
    ordered: list[SystemSpec] = []
    for phase in Phase:
        members = [s for s in specs if s.phase == phase]
        names = {s.name for s in members}
        # edges: dependency -> dependant, inside this phase
        graph: dict[str, set[str]] = {s.name: set() for s in members}
        for spec in members:
            for dep in spec.after:
                if dep.endswith("?"):
                    dep = dep[:-1]
                    if dep not in by_name:
                        continue
                if dep not in by_name:
                    raise ScheduleError(f"system {spec.name!r} runs after {dep!r}, which is not registered; "
                                        f"registered systems: {sorted(by_name)}")
                if by_name[dep].phase > phase:
                    raise ScheduleError(f"system {spec.name!r} ({phase.name}) cannot run after {dep!r} "
                                        f"({by_name[dep].phase.name}), a later phase")
                if dep in names:
                    graph[dep].add(spec.name)
        # Kahn's algorithm, always taking the earliest registered ready system.
        indegree = {n: 0 for n in graph}
        for deps in graph.values():
            for n in deps:
                indegree[n] += 1
        ready = sorted((n for n, d in indegree.items() if d == 0), key=registration.__getitem__)
        phase_order: list[str] = []
        while ready:
            current = ready.pop(0)
            phase_order.append(current)
            for n in graph[current]:
                indegree[n] -= 1
                if indegree[n] == 0:
                    ready.append(n)
            ready.sort(key=registration.__getitem__)
        if len(phase_order) != len(members):
            stuck = sorted(n for n, d in indegree.items() if d > 0)
            raise ScheduleError(f"systems {stuck} in phase {phase.name} form a cycle of 'after' edges")
        descendants = {n: _reachable(graph, n) for n in graph}
        for i, a in enumerate(phase_order):
            for b in phase_order[i + 1:]:
                if b in descendants[a] or a in descendants[b]:
                    continue
                sa, sb = by_name[a], by_name[b]
                conflict = (set(sa.writes) & (set(sb.writes) | set(sb.reads))) | \
                           (set(sb.writes) & set(sa.reads))
                if conflict:
                    raise ScheduleError(
                        f"systems {a!r} and {b!r} in phase {phase.name} both touch {sorted(conflict)} "
                        f"(at least one writes) with no order between them; add after=({a!r},) "
                        f"to {b!r} or the reverse")
        ordered.extend(by_name[n] for n in phase_order)
    return tuple(ordered)
