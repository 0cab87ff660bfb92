"""Terrain from image files: which pixels of a PNG are solid, and of what material.

PNG files are decoded by Pillow (the engine imports no pygame).  :func:`read_png`
reads the header first and refuses an image whose size is out of range (or, for
a mask, not the terrain's) *before* any pixel is decoded, so a small file that
claims a huge size costs nothing; :func:`write_png` writes RGBA or RGB arrays
atomically.  Anything that is not a readable PNG raises :class:`PNGError`.

The seed's rule: the terrain and its texture are one image, and a pixel is solid
when it is not transparent (alpha > 0).  Images without an alpha channel -- most
Worms-style maps -- use a key colour for air instead (black unless told); an air
tolerance also makes air of pixels near the key (the dark anti-aliasing halo such
maps draw around their shapes) or, with alpha, of nearly transparent pixels.  An
optional material mask of the same size names each solid pixel's material by
colour (the seed's Step 1 mask approach).

A *property mask* (:func:`read_property_mask`) is the same idea for the physics
numbers: an RGBA image of the terrain's size whose pixels override, per cell, how
the static pixel there treats hits and blasts.
"""

from __future__ import annotations

import io
import os
import struct
import warnings
import zlib
from typing import TYPE_CHECKING
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray
from PIL import Image, UnidentifiedImageError

from pixel_terrain.engine.io.files import atomic_write
from pixel_terrain.engine.limits import MAX_WORLD_SIDE, rgb_triple
from pixel_terrain.engine.world.materials import AIR, MaterialTable, unpack_bgra

if TYPE_CHECKING:
    from pixel_terrain.engine.world.terrain import Terrain

DEFAULT_AIR_COLOUR = (0, 0, 0)
#: Largest air tolerance: how far (per channel, 0..255) a pixel may be from the air key.
MAX_AIR_TOLERANCE = 254
# Largest image decoded, in pixels (1 GiB as RGBA, e.g. 16384 x 8192); each side at
# most MAX_WORLD_SIDE.  Both are checked from the header, before decoding.
MAX_IMAGE_PIXELS = 1 << 28


class PNGError(ValueError):
    """A file is not a readable PNG image (or claims a size out of range).

    A ValueError, so callers that validate input generically also catch it.
    """


def _image_error(name: str, error: BaseException) -> PNGError:
    text = str(error) or type(error).__name__
    if isinstance(error, (EOFError, zlib.error)) or "truncated" in text.lower() or "broken" in text.lower():
        return PNGError(f"{name}: the PNG is truncated or corrupt ({text})")
    return PNGError(f"{name}: the PNG is corrupt ({text})")


def read_png(path: str | os.PathLike[str], *, size: tuple[int, int] | None = None,
             argument: str = "path") -> tuple[NDArray[np.uint8], bool]:
    """Decode the PNG file at ``path`` into ``(rgba, has_alpha)``.

    ``rgba`` is a C-contiguous ``(height, width, 4)`` uint8 array (R, G, B, A);
    ``has_alpha`` says whether the file carries alpha (an alpha channel or a
    ``tRNS`` chunk); without it A is 255 everywhere.  16-bit samples keep their
    high byte.  The size is read from the header and checked before decoding:
    each side in 1..MAX_WORLD_SIDE, at most MAX_IMAGE_PIXELS pixels, and, if
    ``size=(width, height)`` is given, exactly that size (a ``ValueError`` naming
    ``argument`` that says they must match).  Anything unreadable is a
    :class:`PNGError`; errors opening the file propagate as ``OSError``.
    """
    name = os.fsdecode(path)
    with open(path, "rb") as f:
        data = f.read()
    if not data.startswith(b"\x89PNG\r\n\x1a\n"):
        raise PNGError(f"{name}: not a PNG (the file does not start with the PNG signature)")
    if len(data) < 24 or data[12:16] != b"IHDR":
        raise PNGError(f"{name}: the PNG is truncated or corrupt (no IHDR header chunk)")
    # The size from the header (IHDR's first two fields), checked before Pillow sees the file.
    width, height = struct.unpack(">II", data[16:24])
    if size is not None and (width, height) != tuple(size):
        raise ValueError(f"{argument} {name!r} is {width}x{height} but the terrain is {size[0]}x{size[1]}; "
                         f"they must match")
    if not (1 <= width <= MAX_WORLD_SIDE and 1 <= height <= MAX_WORLD_SIDE) or width * height > MAX_IMAGE_PIXELS:
        raise PNGError(f"{name}: the PNG is {width}x{height}; images must be 1..{MAX_WORLD_SIDE} px a side "
                       f"and at most {MAX_IMAGE_PIXELS:,} pixels (checked before decoding)")
    try:
        with warnings.catch_warnings():
            # Our own limits above replace Pillow's bomb heuristics (its warning is a RuntimeWarning).
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            # verify() walks every chunk's CRC up to IEND without decoding: a cut or
            # damaged file is refused even where the pixels would still inflate.
            Image.open(io.BytesIO(data), formats=["PNG"]).verify()
            image = Image.open(io.BytesIO(data), formats=["PNG"])  # reads the header only
    except Image.DecompressionBombError as error:  # not a ValueError: wrap it
        raise PNGError(f"{name}: the PNG claims a size too large to decode ({error})") from None
    except (UnidentifiedImageError, SyntaxError, OSError, ValueError, EOFError, zlib.error) as error:
        raise _image_error(name, error) from None
    with image:
        if image.size != (width, height):
            raise PNGError(f"{name}: the PNG is corrupt (header size {width}x{height}, decoder {image.size})")
        has_alpha = image.mode in ("RGBA", "LA", "PA", "La", "RGBa") or "transparency" in image.info
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", Image.DecompressionBombWarning)
                image.load()
                if image.mode.startswith("I"):
                    # 16-bit grey: keep the high byte (Pillow's convert would clip instead).
                    grey = (np.asarray(image).astype(np.uint32) >> 8).astype(np.uint8)
                    rgba = np.empty((height, width, 4), dtype=np.uint8)
                    rgba[..., :3] = grey[..., None]
                    rgba[..., 3] = 255
                    return rgba, False
                rgba = np.array(image.convert("RGBA"), dtype=np.uint8, order="C")
        except Image.DecompressionBombError as error:
            raise PNGError(f"{name}: the PNG claims a size too large to decode ({error})") from None
        except (SyntaxError, OSError, ValueError, EOFError, zlib.error, MemoryError) as error:
            raise _image_error(name, error) from None
    if not has_alpha:
        rgba[..., 3] = 255
    return rgba, has_alpha


def write_png(path: str | os.PathLike[str], rgba: NDArray[np.uint8]) -> None:
    """Write a uint8 ``(h, w, 4)`` RGBA or ``(h, w, 3)`` RGB array to ``path`` as a PNG, atomically."""
    accepted = "a numpy uint8 array of shape (h, w, 4) or (h, w, 3)"
    if not isinstance(rgba, np.ndarray):
        raise ValueError(f"rgba must be {accepted}, got {type(rgba).__name__}")
    if rgba.dtype != np.uint8 or rgba.ndim != 3 or rgba.shape[2] not in (3, 4) or 0 in rgba.shape:
        raise ValueError(f"rgba must be {accepted}, got a {rgba.dtype} array of shape {rgba.shape}")
    buffer = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(rgba), "RGBA" if rgba.shape[2] == 4 else "RGB").save(buffer, "PNG")
    atomic_write(path, buffer.getvalue())


PROPERTY_STICKINESS_STEP = 10.0  # px/s per unit of the red channel (0..254 -> 0..2540 px/s)
PROPERTY_STICKINESS_INFINITE = 255  # red 255: infinite stickiness (everything sticks, glue)


def default_mask_colours(materials: MaterialTable) -> dict[tuple[int, int, int], int]:
    """Each material's first palette colour names it in a mask; black is air."""
    colours: dict[tuple[int, int, int], int] = {DEFAULT_AIR_COLOUR: AIR}
    for material in materials:
        if material.id != AIR and material.palette:
            colours[unpack_bgra(material.palette[0])[:3]] = material.id
    return colours


def check_air_tolerance(value: object) -> int:
    """``air_tolerance`` as an int in ``0..MAX_AIR_TOLERANCE`` (``ValueError`` naming it otherwise)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) \
            or not 0 <= int(value) <= MAX_AIR_TOLERANCE:
        raise ValueError(f"air_tolerance must be an int in 0..{MAX_AIR_TOLERANCE}, got {value!r}")
    return int(value)


def air_pixels(rgba: np.ndarray, has_alpha: bool, key: Sequence[int], tolerance: int = 0) -> np.ndarray:
    """Which pixels of an image are air: alpha at most ``tolerance`` (images with alpha),
    else every channel within ``tolerance`` of the ``key`` colour (near-black
    anti-aliasing halos around a Worms-style map's shapes are air with a tolerance)."""
    if has_alpha:
        return rgba[..., 3] <= tolerance
    distance = np.abs(rgba[..., :3].astype(np.int16) - np.array(key, dtype=np.int16)).max(axis=-1)
    return distance <= tolerance


def solid_rule(has_alpha: bool, air_colour: Sequence[int] | None, tolerance: int = 0) -> str:
    if has_alpha:
        return f"alpha: pixels with alpha > {tolerance} are solid"
    rgb = DEFAULT_AIR_COLOUR if air_colour is None else tuple(air_colour)
    within = f" (each channel within {tolerance})" if tolerance else ""
    return f"key colour: the image has no alpha, so pixels of colour {','.join(map(str, rgb))}{within} are air"


def load_terrain_png(cls: type["Terrain"], path: str | os.PathLike[str], materials: MaterialTable, *,
                     mask: str | os.PathLike[str] | None = None, material: int | str = "dirt",
                     air_colour: Sequence[int] | None = None,
                     mask_colours: dict[tuple[int, int, int], int | str] | None = None,
                     air_tolerance: int = 0) -> "Terrain":
    """See :meth:`engine.world.terrain.Terrain.from_png`; sets ``terrain.source`` to the rule used."""
    default_id = materials.resolve(material, "material")
    if default_id == AIR:
        raise ValueError("material must be a solid material, got air")
    key = rgb_triple("air_colour", air_colour if air_colour is not None else DEFAULT_AIR_COLOUR)
    tolerance = check_air_tolerance(air_tolerance)
    rgba, has_alpha = read_png(path)
    solid = ~air_pixels(rgba, has_alpha, key, tolerance)
    ids: np.ndarray | int = default_id
    if mask is not None:
        # The mask's header is checked against the image's size before the mask is decoded.
        mask_rgba, _ = read_png(mask, size=(rgba.shape[1], rgba.shape[0]), argument="mask")
        table = {rgb_triple("mask_colours key", k): materials.resolve(v, "mask_colours value")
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
    terrain.source = f"{os.fspath(path)}: {solid_rule(has_alpha, key, tolerance)}"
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
        # The header is checked against the terrain's size before any pixel is decoded.
        rgba, _ = read_png(path, size=(width, height), argument=argument)
    except PNGError as error:
        raise ValueError(f"{argument} must be a property-mask PNG, but {error}") from error
    return decode_property_mask(rgba)
