"""The physics rules as kernels: each rule written once as a scalar twin, run as is,
compiled by numba, or as its numpy fallback held to the twin by tests.

:class:`Kernels` (``engine.kernels.paths``) is the path a Sandbox runs them on, chosen once.
"""

from __future__ import annotations

from typing import Any

__all__ = ["KERNELS", "Kernels", "kernels_for", "resolve_kernels"]


def __getattr__(name: str) -> Any:
    # Exported lazily: the kernel modules are imported by the world modules the paths
    # themselves import, so importing the paths here would run them half-initialised.
    if name in __all__:
        from pixel_terrain.engine.kernels import paths
        return getattr(paths, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
