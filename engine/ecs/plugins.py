"""The plugin registry: plugins are known by name, and only known plugins are loaded.

A plugin's *registry name* is, first found wins: the name it was applied under
(``Sandbox.use(plugin, name=...)``); the name of an entry point in the group
:data:`GROUP` whose value is the plugin (installed distributions declare theirs in
their metadata -- ours are in ``pyproject.toml``, which is also how ``engine/`` finds
``systems/`` plugins without importing them); else its identity ``module:qualname``
(``module`` for a module).

Entry-point names are one space shared by every installed distribution, so two rules
keep it from being hijacked:

* **A shipped name cannot be taken.**  A name the pixel-terrain distribution itself
  declares (:data:`SHIPPED`) always means the shipped plugin; another distribution
  declaring it is ignored, and resolving the name warns (:class:`PluginNameWarning`)
  naming that distribution -- a save naming ``tnt`` keeps running our ``tnt``.
* **Two distributions claiming one name is an error** (:class:`PluginNameClash`, an
  :class:`UnknownPlugin`) naming both, raised when the name is resolved or a plugin
  either declares under it is applied without ``name=...``.

Every plugin an installed distribution provides has a *provenance*: that
distribution's name and version (:func:`provenance`).  Saves record it, and loading
refuses a save whose plugin now comes from another distribution or version
(``engine.io.persist``).

Saves and replays record registry names only.  :func:`resolve` turns a name back into
a plugin from the caller's own plugins or the installed entry points -- it imports
only the module an installed entry point names, and never anything a file names.
"""

from __future__ import annotations

import functools
import re
import types
import warnings
from dataclasses import dataclass, field
from importlib.metadata import EntryPoint, entry_points
from collections.abc import Mapping, Sequence

GROUP = "pixel_terrain.plugins"
#: The distribution whose entry-point names no other distribution can take.
SHIPPED = "pixel-terrain"


class UnknownPlugin(ValueError):
    """A plugin name that no registry knows."""


class PluginNameClash(UnknownPlugin):
    """Two installed distributions declare one plugin name."""


class PluginNameWarning(UserWarning):
    """Another distribution declares a shipped plugin name (it is ignored)."""


def identity(plugin: object) -> str:
    """``module`` for a module, ``module:qualname`` for anything else."""
    if isinstance(plugin, types.ModuleType):
        return plugin.__name__
    module = getattr(plugin, "__module__", None) or "?"
    name = getattr(plugin, "__qualname__", None) or getattr(plugin, "__name__", None) or repr(plugin)
    return f"{module}:{name}"


def _distribution(ep: EntryPoint) -> tuple[str, str]:
    """(name, version) of the distribution declaring ``ep`` (``?`` when unknown)."""
    dist = getattr(ep, "dist", None)
    if dist is None:
        return "?", "?"
    return str(dist.metadata["Name"] or dist.name or "?"), str(dist.version or "?")


def _normal(distribution: str) -> str:
    return re.sub(r"[-_.]+", "-", distribution).lower()


def _value(ep: EntryPoint) -> str:
    return ep.value.replace(" ", "")


def _who(ep: EntryPoint) -> str:
    name, version = _distribution(ep)
    return f"{name} {version} ({ep.value})"


@dataclass(frozen=True)
class _Table:
    chosen: dict[str, EntryPoint] = field(default_factory=dict)
    ignored: dict[str, list[EntryPoint]] = field(default_factory=dict)   # outsiders on shipped names
    clashes: dict[str, list[EntryPoint]] = field(default_factory=dict)   # two outsiders on one name


@functools.lru_cache(maxsize=1)
def _table() -> _Table:
    claims: dict[str, dict[str, EntryPoint]] = {}
    for ep in sorted(entry_points(group=GROUP), key=lambda ep: (ep.name, _distribution(ep))):
        claims.setdefault(ep.name, {}).setdefault(_normal(_distribution(ep)[0]), ep)
    table = _Table()
    for name, by_distribution in claims.items():
        shipped = by_distribution.pop(SHIPPED, None)
        others = list(by_distribution.values())
        if shipped is not None:
            table.chosen[name] = shipped
            if others:
                table.ignored[name] = others
        elif len(others) == 1:
            table.chosen[name] = others[0]
        else:
            table.clashes[name] = others
    return table


def _clash(name: str, claims: Sequence[EntryPoint]) -> PluginNameClash:
    return PluginNameClash(
        f"plugin name {name!r} is declared by {len(claims)} installed distributions: "
        f"{' and '.join(_who(ep) for ep in claims)}; uninstall one of them, or apply the plugin "
        f"under a name of your own: Sandbox.use(plugin, name=...) (and load(..., plugins={{name: plugin}}))")


def installed() -> dict[str, str]:
    """Installed plugins: entry-point name -> value (``module`` or ``module:attr``), not imported.

    Names two distributions claim are left out (:func:`clashes`)."""
    return {name: ep.value for name, ep in sorted(_table().chosen.items())}


def clashes() -> dict[str, list[str]]:
    """Names two or more installed distributions claim -> ``"distribution version (value)"`` each."""
    return {name: [_who(ep) for ep in eps] for name, eps in _table().clashes.items()}


def ignored() -> dict[str, list[str]]:
    """Shipped names other distributions also declare (ignored) -> those distributions."""
    return {name: [_who(ep) for ep in eps] for name, eps in _table().ignored.items()}


def refresh() -> None:
    """Forget the cached entry points (after installing a distribution at run time)."""
    _table.cache_clear()
    _chosen_distribution.cache_clear()


@functools.cache
def _chosen_distribution(name: str) -> tuple[str, str]:
    """:func:`_distribution` of the entry point chosen for ``name`` (reading a
    distribution's metadata parses a file: every Sandbox asks for each of its plugins)."""
    return _distribution(_table().chosen[name])


def _name_of(plugin: object, strict: bool) -> str:
    own = identity(plugin)
    table = _table()
    for name, ep in table.chosen.items():
        if _value(ep) == own:
            return name
    if strict:
        for name, eps in table.clashes.items():
            if any(_value(ep) == own for ep in eps):
                raise _clash(name, eps)
    return own


def name_of(plugin: object) -> str:
    """The registry name of ``plugin`` (see the module docstring).

    :class:`PluginNameClash` if the name it is declared under is claimed twice."""
    return _name_of(plugin, strict=True)


def provenance(name: str, plugin: object) -> tuple[str, str] | None:
    """(distribution, version) that provides ``plugin`` under ``name``; None if no
    installed distribution declares that plugin under that name (a caller's own plugin)."""
    ep = _table().chosen.get(name)
    if ep is None or _value(ep) != identity(plugin):
        return None
    return _chosen_distribution(name)


def resolve(name: str, given: Sequence[object] | Mapping[str, object] = ()) -> object:
    """The plugin registered as ``name``: one of ``given`` or an installed entry point.

    ``UnknownPlugin`` (a ``ValueError``) for any other name: nothing is imported for it;
    :class:`PluginNameClash` for a name two installed distributions claim.
    """
    if isinstance(given, Mapping):
        if name in given:
            return given[name]
        candidates = list(given.values())
    else:
        candidates = list(given)
    for plugin in candidates:
        if name in (_name_of(plugin, strict=False), identity(plugin)):
            return plugin
    table = _table()
    if name in table.clashes:
        raise _clash(name, table.clashes[name])
    ep = table.chosen.get(name)
    if ep is not None:
        if name in table.ignored:
            warnings.warn(PluginNameWarning(
                f"plugin name {name!r} is also declared by {', '.join(_who(o) for o in table.ignored[name])}; "
                f"it is a name shipped with {SHIPPED}, which keeps it (the other declaration is ignored)"),
                stacklevel=2)
        try:
            return ep.load()
        except Exception as error:  # an installed but broken distribution
            raise UnknownPlugin(f"plugin {name!r} is installed ({ep.value}) but cannot be loaded: "
                                f"{error!r}") from None
    raise UnknownPlugin(f"plugin {name!r} is not a known plugin (installed: {sorted(installed())}); "
                        f"pass it to load(..., plugins=[...]) if you trust it (the demo: --plugin "
                        f"MODULE_OR_FILE; a scene: its `plugins = [...]` list)")
