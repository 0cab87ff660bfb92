"""The plugin registry: plugins are known by name, and only known plugins are loaded.

A plugin's *registry name* is, first found wins: the name it was applied under
(``Sandbox.use(plugin, name=...)``); the name of an entry point in the group
:data:`GROUP` whose value is the plugin (installed distributions declare theirs in
their metadata -- ours are in ``pyproject.toml``, which is also how ``engine/`` finds
``systems/`` plugins without importing them); else its identity ``module:qualname``
(``module`` for a module).

Saves and replays record registry names only.  :func:`resolve` turns a name back into
a plugin from the caller's own plugins or the installed entry points -- it imports
only the module an installed entry point names, and never anything a file names.
"""

from __future__ import annotations

import functools
import types
from importlib.metadata import EntryPoint, entry_points
from collections.abc import Mapping, Sequence

GROUP = "pixel_terrain.plugins"


class UnknownPlugin(ValueError):
    """A plugin name that no registry knows."""


def identity(plugin: object) -> str:
    """``module`` for a module, ``module:qualname`` for anything else."""
    if isinstance(plugin, types.ModuleType):
        return plugin.__name__
    module = getattr(plugin, "__module__", None) or "?"
    name = getattr(plugin, "__qualname__", None) or getattr(plugin, "__name__", None) or repr(plugin)
    return f"{module}:{name}"


@functools.lru_cache(maxsize=1)
def _installed() -> tuple[EntryPoint, ...]:
    return tuple(sorted(entry_points(group=GROUP), key=lambda ep: ep.name))


def installed() -> dict[str, str]:
    """Installed plugins: entry-point name -> value (``module`` or ``module:attr``), not imported."""
    found: dict[str, str] = {}
    for ep in _installed():
        found.setdefault(ep.name, ep.value)
    return found


def refresh() -> None:
    """Forget the cached entry points (after installing a distribution at run time)."""
    _installed.cache_clear()


def name_of(plugin: object) -> str:
    """The registry name of ``plugin`` (see the module docstring)."""
    own = identity(plugin)
    for name, value in installed().items():
        if value.replace(" ", "") == own:
            return name
    return own


def resolve(name: str, given: Sequence[object] | Mapping[str, object] = ()) -> object:
    """The plugin registered as ``name``: one of ``given`` or an installed entry point.

    ``UnknownPlugin`` (a ``ValueError``) for any other name: nothing is imported for it.
    """
    if isinstance(given, Mapping):
        if name in given:
            return given[name]
        candidates = list(given.values())
    else:
        candidates = list(given)
    for plugin in candidates:
        if name in (name_of(plugin), identity(plugin)):
            return plugin
    for ep in _installed():
        if ep.name == name:
            try:
                return ep.load()
            except Exception as error:  # an installed but broken distribution
                raise UnknownPlugin(f"plugin {name!r} is installed ({ep.value}) but cannot be loaded: "
                                    f"{error!r}") from None
    raise UnknownPlugin(f"plugin {name!r} is not a known plugin (installed: {sorted(installed())}); "
                        f"pass it to load(..., plugins=[...]) if you trust it")
