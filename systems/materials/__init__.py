"""Materials shipped as plugins: each module is data (name, palette, properties) plus,
if it needs them, systems, applied with ``Sandbox(..., plugins=[physics_plugin, rubber, glue])``
or ``sandbox.use(rubber)``.  The material table assigns ids (``MaterialTable.add``):
never pick one by hand; look a material up by name (``sb.materials.resolve("glue")``).

* :mod:`systems.materials.rubber` -- pixels that hit rubber bounce (keeping 90 % of
  their speed) and only come to rest below 50 px/s;
* :mod:`systems.materials.glue` -- every pixel that hits glue sticks, at any speed,
  and sprayed glue sticks to anything without a surface rule of its own;
* :mod:`systems.materials.tnt` -- reactive: carved TNT sets off a secondary blast
  (a system on the explosion events).

Rubber and glue need no system: the core respond reads the surface rules from the
material table.  The base materials (air, dirt, sand, rock, metal) stay in the default table.
"""

from __future__ import annotations

from pixel_terrain.systems.materials import glue, rubber, tnt

ALL_MATERIAL_PLUGINS = (rubber, glue, tnt)

__all__ = ["ALL_MATERIAL_PLUGINS", "glue", "rubber", "tnt"]
