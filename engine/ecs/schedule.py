"""The system schedule: named phases, system sets, declared access, one deterministic order.

A system is a function ``fn(sandbox) -> None`` with a :class:`SystemSpec` saying its
phase, what it reads, writes and emits, the *sets* it joins, and what it must run
``after`` or ``before``.  Phases run in the order of :class:`Phase`; inside a phase
systems are ordered by those edges, ties broken by registration order.

**Sets** name a role instead of a system, so that no plugin ever names another
plugin's system: every weapon's collision system joins :data:`BULLET_COLLISION`, a
material that reacts to blasts joins :data:`EXPLOSION_REACTIONS` (which runs after
:data:`DETONATION`), and so on.  ``after``/``before`` may name a system or a set
(ordering against every member of the set in the same phase); a :class:`SetSpec`
orders a whole set against other sets or systems.  The core declares
:data:`CORE_SETS`; plugins declare theirs (the game layer's: ``systems.game.GAME_SETS``).

**Access.** ``reads`` and ``writes`` name resources (``Sandbox.add_resource``), the
core state (:data:`CORE_RESOURCES`) or component stores (``register_component(kind,
access=...)``).  ``emits`` names append-only targets -- event kinds and queues such
as ``"explosions"``: several systems may emit into one without ordering each other
(the schedule's deterministic order decides the order within a step), while a
system that reads or writes it must be ordered against every emitter.  When the
schedule is built with ``known`` names, an undeclared name is a :class:`ScheduleError`
naming it (a typo never silently disables the conflict check).

:func:`build_schedule` fails loudly (:class:`ScheduleError`, a ``ValueError``):

* an ``after``/``before`` that names no registered system or set (a name ending in
  ``?`` is optional: it orders only if that system or set exists), or a system in a
  later (for ``after``) or earlier (for ``before``) phase;
* a cycle of edges;
* an *ambiguity*: two systems in one phase, one writing what the other reads, writes
  or emits (or one emitting what the other reads), with no chain of edges between them;
* an access name that is not known.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import TYPE_CHECKING
from collections.abc import Callable, Iterable, Sequence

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

# ---------------------------------------------------------------- core sets
#: INTEGRATE: systems that move things (``integrate``; the game's ``move_players``, ``move_bullets``).
MOVEMENT = "movement"
#: EXPLODE: systems that carve queued explosions (``detonate``).
DETONATION = "detonation"
#: EXPLODE, after :data:`DETONATION`, *chained* (members run in registration order, so
#: several material behaviours that each rewrite the terrain compose without naming each
#: other): systems that react to this step's explosion events (reactive materials such as
#: TNT queue secondary blasts here: they carve next step) and other material behaviours.
EXPLOSION_REACTIONS = "explosion_reactions"

#: Names of the game layer's sets, importable from here for plugins written against
#: them; the sets themselves (their order and chaining) are declared by the game plugin
#: (``systems.game.GAME_SETS``): ``controls`` (INPUT: controllers become intents),
#: ``firing`` (INTEGRATE, after movement: weapons, sprayers and emitters fire from where
#: things are) and ``bullet_collision`` (COLLIDE, chained: every projectile collision).
CONTROLS = "controls"
FIRING = "firing"
BULLET_COLLISION = "bullet_collision"


@dataclass(frozen=True, slots=True)
class SetSpec:
    """A named set of systems and how the whole set is ordered."""

    name: str
    after: tuple[str, ...] = ()
    before: tuple[str, ...] = ()
    doc: str = field(default="", compare=False)
    chain: bool = False  # members of one phase run in registration order (an explicit order)


#: The sets every Sandbox declares (the core systems join them); plugins add their own
#: with ``Sandbox.add_set``.
CORE_SETS: tuple[SetSpec, ...] = (
    SetSpec(MOVEMENT, doc="integrate: everything moves"),
    SetSpec(DETONATION, doc="explode: queued explosions are carved"),
    SetSpec(EXPLOSION_REACTIONS, after=(DETONATION,), chain=True,
            doc="explode: reactions to explosion events and material behaviours, in registration order"),
)

#: Access names of the core state every Sandbox has (persisted by the core itself).
CORE_RESOURCES: tuple[str, ...] = ("terrain", "pixels", "materials", "ledger", "clock", "rng", "gravity",
                                   "contacts")


@dataclass(frozen=True, slots=True)
class SystemSpec:
    """What a system is, what it touches and where it goes."""

    name: str
    phase: Phase
    fn: SystemFn
    reads: tuple[str, ...] = ()
    writes: tuple[str, ...] = ()
    after: tuple[str, ...] = ()
    doc: str = field(default="", compare=False)
    before: tuple[str, ...] = ()
    in_sets: tuple[str, ...] = ()
    emits: tuple[str, ...] = ()


def system(*, phase: Phase, reads: Iterable[str] = (), writes: Iterable[str] = (),
           emits: Iterable[str] = (), after: Iterable[str] = (), before: Iterable[str] = (),
           in_sets: Iterable[str] = (), name: str | None = None) -> Callable[[SystemFn], SystemFn]:
    """Decorator that attaches a :class:`SystemSpec` to a function as ``fn.spec``."""

    def decorate(fn: SystemFn) -> SystemFn:
        fn.spec = SystemSpec(name=name or fn.__name__, phase=Phase(phase), fn=fn,  # type: ignore[attr-defined]
                             reads=tuple(reads), writes=tuple(writes), after=tuple(after),
                             doc=(fn.__doc__ or "").strip().split("\n")[0], before=tuple(before),
                             in_sets=tuple(in_sets), emits=tuple(emits))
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


def _conflict(a: SystemSpec, b: SystemSpec) -> set[str]:
    wa, wb = set(a.writes), set(b.writes)
    ra, rb = set(a.reads), set(b.reads)
    ea, eb = set(a.emits), set(b.emits)
    return (wa & (wb | rb | eb)) | (wb & (ra | ea)) | (ea & rb) | (eb & ra)


def commutes(a: SystemSpec, b: SystemSpec) -> bool:
    """Whether ``a`` and ``b`` may run in either order with the same result, by their
    declared access: both declare some, and neither writes what the other reads, writes
    or emits, nor emits what the other reads.  (A system that declares no access at all
    is taken to touch anything.)"""
    declared = all(spec.reads or spec.writes or spec.emits for spec in (a, b))
    return declared and not _conflict(a, b)


def build_schedule(systems: Sequence[SystemSpec | SystemFn], *, sets: Iterable[SetSpec] = CORE_SETS,
                   known: Iterable[str] | None = None) -> tuple[SystemSpec, ...]:
    """Order ``systems`` deterministically; raise :class:`ScheduleError` on any ambiguity.

    ``sets`` declares named sets (with their order); a set a system joins through
    ``in_sets`` exists even if undeclared.  ``known``, if given, is every access name
    a system may read, write or emit.
    """
    specs = [spec_of(s) for s in systems]
    by_name: dict[str, SystemSpec] = {}
    for spec in specs:
        if spec.name in by_name:
            raise ScheduleError(f"two systems are named {spec.name!r}")
        by_name[spec.name] = spec
    set_specs: dict[str, SetSpec] = {}
    for set_spec in sets:
        if set_spec.name in set_specs and set_specs[set_spec.name] != set_spec:
            raise ScheduleError(f"set {set_spec.name!r} is declared twice with different orders")
        set_specs[set_spec.name] = set_spec
    members: dict[str, list[str]] = {name: [] for name in set_specs}
    for spec in specs:
        for set_name in spec.in_sets:
            members.setdefault(set_name, []).append(spec.name)
    clash = sorted(set(members) & set(by_name))
    if clash:
        raise ScheduleError(f"{clash[0]!r} names both a system and a set")
    if known is not None:
        known_names = set(known)
        for spec in specs:
            for kind, names in (("reads", spec.reads), ("writes", spec.writes), ("emits", spec.emits)):
                for access in names:
                    if access not in known_names:
                        raise ScheduleError(
                            f"system {spec.name!r} {kind} {access!r}, which is no known resource, event or "
                            f"component store; known names: {sorted(known_names)}")

    def targets(owner: str, target: str) -> list[str]:
        optional = target.endswith("?")
        name = target[:-1] if optional else target
        if name in by_name:
            return [name]
        if name in members:
            return members[name]
        if optional:
            return []
        raise ScheduleError(f"{owner} is ordered against {name!r}, which is no registered system or set; "
                            f"registered systems: {sorted(by_name)}; sets: {sorted(members)}")

    # All edges (dependency, dependant), each checked for phase direction.
    edges: set[tuple[str, str]] = set()

    def order(first: str, then: str, named: str) -> None:
        if first == then:
            return
        a, b = by_name[first], by_name[then]
        if a.phase > b.phase:
            raise ScheduleError(f"system {then!r} ({b.phase.name}) cannot run after {first!r} "
                                f"({a.phase.name}), a later phase (ordered through {named!r})")
        if a.phase == b.phase:
            edges.add((first, then))

    for spec in specs:
        owner = f"system {spec.name!r}"
        if spec.name in {d.rstrip("?") for d in (*spec.after, *spec.before)}:
            raise ScheduleError(f"system {spec.name!r} is ordered against itself: a cycle of 'after' edges")
        for dep in spec.after:
            for other in targets(owner, dep):
                order(other, spec.name, dep)
        for dep in spec.before:
            for other in targets(owner, dep):
                order(spec.name, other, dep)
    for set_spec in set_specs.values():
        if set_spec.chain:
            for phase in Phase:
                chained = [m for m in members[set_spec.name] if by_name[m].phase == phase]
                edges.update(zip(chained, chained[1:]))
        owner = f"set {set_spec.name!r}"
        for dep in set_spec.after:
            for other in targets(owner, dep):
                for member in members[set_spec.name]:
                    order(other, member, dep)
        for dep in set_spec.before:
            for other in targets(owner, dep):
                for member in members[set_spec.name]:
                    order(member, other, dep)

    registration = {spec.name: i for i, spec in enumerate(specs)}
    ordered: list[SystemSpec] = []
    for phase in Phase:
        phase_members = [s for s in specs if s.phase == phase]
        # edges: dependency -> dependant, inside this phase
        graph: dict[str, set[str]] = {s.name: set() for s in phase_members}
        for first, then in edges:
            if first in graph:
                graph[first].add(then)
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
        if len(phase_order) != len(phase_members):
            stuck = sorted(n for n, d in indegree.items() if d > 0)
            raise ScheduleError(f"systems {stuck} in phase {phase.name} form a cycle of 'after'/'before' edges")
        descendants = {n: _reachable(graph, n) for n in graph}
        for i, a in enumerate(phase_order):
            for b in phase_order[i + 1:]:
                if b in descendants[a] or a in descendants[b]:
                    continue
                conflict = _conflict(by_name[a], by_name[b])
                if conflict:
                    raise ScheduleError(
                        f"systems {a!r} and {b!r} in phase {phase.name} both touch {sorted(conflict)} "
                        f"(at least one writes, or one reads what the other emits) with no order between "
                        f"them; add after=({a!r},) to {b!r} or the reverse, or order their sets")
        ordered.extend(by_name[n] for n in phase_order)
    return tuple(ordered)
