"""pixel-terrain: fully destructible pixel terrain as an ECS on esper, numpy and pygame-ce.

The distribution installs one import namespace, ``pixel_terrain``; the repository's
card folders map onto it (``engine/`` is ``pixel_terrain.engine``, ``systems/`` is
``pixel_terrain.systems`` and so on), so a game's own ``engine/``, ``components.py``
or ``demo.py`` never shadows ours, nor ours theirs.

``from pixel_terrain import Sandbox`` is the facade; ``load_scene`` builds one from a
scene file.  Nothing imported here pulls in pygame.
"""

from __future__ import annotations

from typing import Any

from pixel_terrain.engine import Census, Material, MaterialTable, Phase, Sandbox, ScheduleError, system

__version__ = "0.2.0"


def load_scene(scene: str, **options: Any) -> Sandbox:
    """The sandbox a scene file (a path, or a shipped scene's name) describes."""
    from pixel_terrain.systems.scenes import load_scene as _load_scene
    return _load_scene(scene, **options)


__all__ = ["Census", "Material", "MaterialTable", "Phase", "Sandbox", "ScheduleError", "__version__",
           "load_scene", "system"]
