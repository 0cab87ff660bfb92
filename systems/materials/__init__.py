"""Materials shipped as plugins: each module is data (a ``Material``) plus, if it needs
them, systems, applied with ``Sandbox(..., plugins=[physics_plugin, rubber, glue])``
or ``sandbox.use(rubber)``.

* :mod:`systems.materials.rubber` -- id 5: pixels that hit rubber bounce (keeping
  90 % of their speed) and only come to rest below 50 px/s;
* :mod:`systems.materials.glue` -- id 6: every pixel that hits glue sticks, at any
  speed, and sprayed glue sticks to anything without a surface rule of its own.

Neither needs a system: the core respond reads the surface rules from the material
table.  The base materials (air, dirt, sand, rock, metal) stay in the default table.
"""

from __future__ import annotations

from pixel_terrain.engine.materials import Material

from pixel_terrain.systems.materials import glue, rubber

ALL_MATERIAL_PLUGINS = (rubber, glue)

__all__ = ["ALL_MATERIAL_PLUGINS", "glue", "install_material", "rubber"]


def install_material(sandbox, material: Material) -> Material:
    """Register ``material`` in ``sandbox.materials``, refusing to replace a different one.

    Registering the same material again is fine (a shared table, or a plugin applied to
    two sandboxes); an id or name already held by another material is a ``ValueError``.
    """
    table = sandbox.materials
    if material.id in table and table[material.id].name != material.name:
        raise ValueError(f"material id {material.id} is already {table[material.id].name!r}; "
                         f"cannot install {material.name!r} there")
    return table.register(material)
