"""Terrain from image files: which pixels of a PNG are solid, and of what material.

The seed's rule: the terrain and its texture are one image, and a pixel is solid
when it is not transparent (alpha > 0).  Images without an alpha channel -- most
Worms-style maps -- use a key colour for air instead (black unless told).  An
optional material mask of the same size names each solid pixel's material by
colour (the seed's Step 1 mask approach).

A *property mask* (:func:`read_property_mask`) is the same idea for the physics
numbers: an RGBA image of the terrain's size whose pixels override, per cell, how
the static pixel there treats hits and blasts.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Sequence

import numpy as np

from pixel_terrain.engine.materials import AIR, MaterialTable, unpack_bgra
from pixel_terrain.engine.png import PNGError, read_png

if TYPE_CHECKING:
    from pixel_terrain.engine.terrain import Terrain

DEFAULT_AIR_COLOUR = (0, 0, 0)
PROPERTY_STICKINESS_STEP = 10.0  # px/s per unit of the red channel (0..254 -> 0..2540 px/s)
PROPERTY_STICKINESS_INFINITE = 255  # red 255: infinite stickiness (everything sticks, glue)


def _check_rgb(name: str, value: Sequence[int]) -> tuple[int, int, int]:
    try:
        rgb = tuple(int(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be three ints R,G,B in 0..255, got {value!r}") from None
    if len(rgb) != 3 or not all(0 <= v <= 255 for v in rgb):
        raise ValueError(f"{name} must be three ints R,G,B in 0..255, got {value!r}")
    return rgb  # type: ignore[return-value]


def default_mask_colours(materials: MaterialTable) -> dict[tuple[int, int, int], int]:
    """Each material's first palette colour names it in a mask; black is air."""
    colours: dict[tuple[int, int, int], int] = {DEFAULT_AIR_COLOUR: AIR}
    for material in materials:
        if material.id != AIR and material.palette:
            colours[unpack_bgra(material.palette[0])[:3]] = material.id
    return colours


def solid_rule(has_alpha: bool, air_colour: Sequence[int] | None) -> str:
    if has_alpha:
        return "alpha: pixels with alpha > 0 are solid"
    rgb = DEFAULT_AIR_COLOUR if air_colour is None else tuple(air_colour)
    return f"key colour: the image has no alpha, so pixels of colour {','.join(map(str, rgb))} are air"


def load_terrain_png(cls: type["Terrain"], path: str | os.PathLike[str], materials: MaterialTable, *,
                     mask: str | os.PathLike[str] | None = None, material: int | str = "dirt",
                     air_colour: Sequence[int] | None = None,
                     mask_colours: dict[tuple[int, int, int], int | str] | None = None) -> "Terrain":
    """See :meth:`engine.terrain.Terrain.from_png`; sets ``terrain.source`` to the rule used."""
    default_id = materials.resolve(material, "material")
    if default_id == AIR:
        raise ValueError("material must be a solid material, got air")
    key = _check_rgb("air_colour", air_colour if air_colour is not None else DEFAULT_AIR_COLOUR)
    rgba, has_alpha = read_png(path)
    if has_alpha:
        solid = rgba[..., 3] > 0
    else:
        solid = ~np.all(rgba[..., :3] == np.array(key, dtype=np.uint8), axis=-1)
    ids: np.ndarray | int = default_id
    if mask is not None:
        mask_rgba, _ = read_png(mask)
        if mask_rgba.shape[:2] != rgba.shape[:2]:
            raise ValueError(f"mask {os.fspath(mask)!r} is {mask_rgba.shape[1]}x{mask_rgba.shape[0]} but "
                             f"the terrain image is {rgba.shape[1]}x{rgba.shape[0]}; they must match")
        table = {_check_rgb("mask_colours key", k): materials.resolve(v, "mask_colours value")
                 for k, v in (mask_colours or default_mask_colours(materials)).items()}
        packed = (mask_rgba[..., 0].astype(np.uint32) << 16) | (mask_rgba[..., 1].astype(np.uint32) << 8) \
            | mask_rgba[..., 2]
        lookup_keys = np.array([(r << 16) | (g << 8) | b for r, g, b in table], dtype=np.uint32)
        lookup_ids = np.array(list(table.values()), dtype=np.uint8)
        order = np.argsort(lookup_keys)
        lookup_keys, lookup_ids = lookup_keys[order], lookup_ids[order]
        where = np.clip(np.searchsorted(lookup_keys, packed), 0, len(lookup_keys) - 1)
        known = lookup_keys[where] == packed
        unknown = solid & ~known
        if unknown.any():
            found = sorted({unpack_bgra(int(c))[:3] for c in np.unique(packed[unknown])[:5]})
            raise ValueError(f"mask {os.fspath(mask)!r} has colours that name no material, e.g. {found}; "
                             f"known mask colours: {sorted(table)}")
        mask_ids = lookup_ids[where]
        ids = np.where(mask_ids == AIR, default_id, mask_ids)
    terrain = cls.from_rgba(rgba, materials, solid=solid, material=ids)
    terrain.source = f"{os.fspath(path)}: {solid_rule(has_alpha, key)}"
    return terrain


def decode_property_mask(rgba: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Flat float32 (stickiness, bounciness, strength) overrides of an (h, w, 4) RGBA image.

    The encoding, per pixel (NaN = no override):

    * alpha 0: no override of any property for that pixel (an image without alpha
      overrides every pixel);
    * R: surface stickiness, ``R * 10`` px/s for 0..254 (0..2540 px/s), 255 = infinite
      (every pixel that hits the cell sticks, as on glue);
    * G: surface bounciness ``G / 255`` (0..1);
    * B: strength ``B / 255`` (0..1; 255 is indestructible).
    """
    rgba = np.asarray(rgba, dtype=np.uint8)
    if rgba.ndim != 3 or rgba.shape[2] != 4:
        raise ValueError(f"rgba must have shape (height, width, 4), got {rgba.shape}")
    flat = rgba.reshape(-1, 4)
    none = flat[:, 3] == 0
    red = flat[:, 0].astype(np.float64)
    stickiness = np.where(flat[:, 0] == PROPERTY_STICKINESS_INFINITE, np.inf, red * PROPERTY_STICKINESS_STEP)
    bounciness = flat[:, 1] / 255.0
    strength = flat[:, 2] / 255.0
    out = []
    for values in (stickiness, bounciness, strength):
        values = values.astype(np.float32)
        values[none] = np.nan
        out.append(values)
    return out[0], out[1], out[2]


def read_property_mask(path: str | os.PathLike[str], width: int, height: int,
                       argument: str = "path") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read a property-mask PNG for a ``width`` x ``height`` terrain (see :func:`decode_property_mask`).

    Raises ``ValueError`` naming ``argument`` if the file is not a valid PNG or its
    size is not the terrain's; errors opening the file propagate as ``OSError``.
    """
    try:
        rgba, _ = read_png(path)
    except PNGError as error:
        raise ValueError(f"{argument} must be a property-mask PNG, but {error}") from error
    if rgba.shape[:2] != (height, width):
        raise ValueError(f"{argument} {os.fspath(path)!r} is {rgba.shape[1]}x{rgba.shape[0]} but the "
                         f"terrain is {width}x{height}; a property mask must match the terrain's size")
    return decode_property_mask(rgba)
