"""Sandboxes from files and generators, and back to files: the Sandbox's constructors
beyond ``Sandbox(width, height)`` (:class:`WorldFiles`, mixed into ``engine.sandbox.Sandbox``).

Saving and loading are ``engine.io.persist``; terrain from images is
``engine.io.imagemap``; procedural worlds are ``engine.world.worldgen``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, cast
from collections.abc import Mapping, Sequence

from pixel_terrain.engine.ecs.transaction import atomic
from pixel_terrain.engine.world.materials import MaterialTable
from pixel_terrain.engine.world.terrain import Terrain

if TYPE_CHECKING:
    from pixel_terrain.engine.sandbox import Sandbox
    from pixel_terrain.engine.world.worldgen import WorldParams


class WorldFiles:
    """Files and generated worlds; mixed into ``engine.sandbox.Sandbox``."""

    terrain: Terrain

    def save(self, path: str) -> None:
        """Write everything that decides the future to ``path`` (atomic; see engine.io.persist)."""
        from pixel_terrain.engine.io.persist import save
        save(self, path)  # type: ignore[arg-type]

    @classmethod
    def load(cls, path: str, *, plugins: Sequence[object] | Mapping[str, object] = ()) -> "Sandbox":
        """The sandbox saved at ``path``: the same ``state_hash``, and it continues identically.

        The save names its plugins by registry name; each must be one of ``plugins``
        (objects, matched by their registry name, or a mapping name -> plugin) or a
        plugin an installed distribution declares (entry-point group
        ``pixel_terrain.plugins``).  Nothing else is imported or called.  A truncated,
        empty, foreign or corrupt file raises ``SaveError`` (a ``ValueError``) and
        loads nothing.
        """
        from pixel_terrain.engine.io.persist import load
        return load(path, cast("type[Sandbox]", cls), plugins=plugins)

    @classmethod
    def from_terrain(cls, terrain: Terrain, **options: object) -> "Sandbox":
        """A sandbox the size of ``terrain`` holding its pixels (they count as created)."""
        if not isinstance(terrain, Terrain):
            raise ValueError(f"terrain must be a Terrain, got {type(terrain).__name__}")
        sandbox = cast("type[Sandbox]", cls)(terrain.width, terrain.height, **options)  # type: ignore[arg-type]
        try:
            sandbox.load_terrain(terrain)
        except Exception:
            sandbox.close()
            raise
        return sandbox

    @classmethod
    def generated(cls, width: int, height: int, *, world_seed: int | None = None,
                  params: "WorldParams | None" = None, **options: object) -> "Sandbox":
        """A sandbox over the procedural default world (hills, caves, rock layers)."""
        from pixel_terrain.engine.world.worldgen import WorldParams, generate_world
        sandbox = cast("type[Sandbox]", cls)(width, height, **options)  # type: ignore[arg-type]
        try:
            grid = generate_world(sandbox.terrain.width, sandbox.terrain.height,
                                  seed=sandbox.seed if world_seed is None else world_seed,
                                  params=params if params is not None else WorldParams())
            sandbox.load_terrain(Terrain.from_material_grid(grid, sandbox.materials))
        except Exception:
            sandbox.close()
            raise
        return sandbox

    @classmethod
    def from_png(cls, path: str, *, mask: str | None = None, material: int | str = "dirt",
                 air_colour: Sequence[int] | None = None, properties: str | None = None,
                 air_tolerance: int = 0, **options: object) -> "Sandbox":
        """A sandbox the size of a PNG image whose non-transparent pixels are solid.

        Without alpha, ``air_colour`` is the key colour of air and ``air_tolerance``
        (0..254) how far each channel may be from it (see ``Terrain.from_png``).

        ``properties`` is an optional property-mask PNG of the same size (per-cell
        surface stickiness, bounciness and strength; see :meth:`load_property_mask`).
        """
        materials = options.get("materials")
        table = materials if isinstance(materials, MaterialTable) else MaterialTable()
        terrain = Terrain.from_png(path, table, mask=mask, material=material, air_colour=air_colour,
                                   air_tolerance=air_tolerance)
        from pixel_terrain.engine.io.imagemap import read_property_mask  # read and checked before a sandbox exists
        overrides = None if properties is None else \
            read_property_mask(properties, terrain.width, terrain.height, "properties")
        options["materials"] = table
        sandbox = cls.from_terrain(terrain, **options)
        if overrides is not None:
            sandbox.terrain.set_property_overrides(*overrides)
        return sandbox

    @atomic
    def load_property_mask(self, path: str) -> int:
        """Replace the per-cell overrides with a property-mask PNG of the world's size.

        Per pixel: alpha 0 = no override; R = surface stickiness (0..254 -> 0..2540 px/s,
        255 = infinite, like glue); G = surface bounciness (G/255); B = strength (B/255).
        Overrides on air cells are dropped, and any later write of a cell (paint, carve,
        deposit) resets it to its material's values.  Returns the solid cells overridden.
        A file that is not a PNG, or of another size, raises ``ValueError`` naming
        ``path`` and leaves the sandbox unchanged.
        """
        return self.terrain.load_property_mask(path, "path")
