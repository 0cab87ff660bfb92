"""PNG files through Pillow (engine.io.imagemap): decoding rules and size checks from the header.

The codec itself is Pillow's; these tests pin what the engine relies on: RGBA out,
``has_alpha`` from an alpha channel or ``tRNS``, 16-bit samples reduced to their
high byte, and sizes refused from the header before a single pixel is decoded.
"""

from __future__ import annotations

import io
import struct
import zlib

import numpy as np
import pytest
from PIL import Image, ImageFile

from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.io.imagemap import (MAX_IMAGE_PIXELS, MAX_WORLD_SIDE, PNGError, read_png,
                                           read_property_mask, write_png)
from pixel_terrain.engine.world.materials import MaterialTable
from pixel_terrain.engine.world.terrain import MAX_WORLD_SIDE as TERRAIN_MAX_SIDE
from pixel_terrain.engine.world.terrain import Terrain


def _chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))


def claimed_png(width: int, height: int, colour_type: int = 6) -> bytes:
    """A tiny, valid-looking PNG whose header claims ``width`` x ``height`` (its data is one short row)."""
    header = struct.pack(">IIBBBBB", width, height, 8, colour_type, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", header)
            + _chunk(b"IDAT", zlib.compress(b"\x00" * 4096)) + _chunk(b"IEND", b""))


@pytest.fixture
def no_decoding(monkeypatch):
    """Fail the test if Pillow decodes any pixel data."""
    def refuse(self, *args, **kwargs):
        raise AssertionError("pixels were decoded")
    monkeypatch.setattr(ImageFile.ImageFile, "load", refuse)


def test_limits_agree_with_the_terrain():
    assert MAX_WORLD_SIDE == TERRAIN_MAX_SIDE
    assert MAX_IMAGE_PIXELS <= MAX_WORLD_SIDE ** 2


@pytest.mark.parametrize("shape", [(5, 7, 4), (5, 7, 3)])
def test_write_then_read_round_trips(tmp_path, shape):
    rng = np.random.default_rng(1)
    image = rng.integers(0, 256, size=shape, dtype=np.uint8)
    write_png(tmp_path / "a.png", image)
    rgba, has_alpha = read_png(tmp_path / "a.png")
    assert rgba.shape == (5, 7, 4) and rgba.dtype == np.uint8 and rgba.flags.c_contiguous
    assert np.array_equal(rgba[..., :3], image[..., :3])
    assert has_alpha == (shape[2] == 4)
    assert np.array_equal(rgba[..., 3], image[..., 3] if has_alpha else np.full((5, 7), 255))


def test_palette_with_trns_has_alpha_and_grey_has_none(tmp_path):
    palette = Image.new("P", (4, 2))
    palette.putpalette([0, 0, 0, 200, 100, 50] + [0] * 762)
    palette.putpixel((1, 0), 1)
    palette.save(tmp_path / "p.png", transparency=0)
    rgba, has_alpha = read_png(tmp_path / "p.png")
    assert has_alpha and rgba[0, 1].tolist() == [200, 100, 50, 255] and rgba[0, 0, 3] == 0
    Image.new("L", (3, 3), 77).save(tmp_path / "g.png")
    rgba, has_alpha = read_png(tmp_path / "g.png")
    assert not has_alpha and rgba[1, 1].tolist() == [77, 77, 77, 255]


def test_sixteen_bit_grey_keeps_the_high_byte(tmp_path):
    Image.fromarray(np.full((2, 3), 0xAB12, dtype=np.uint16)).save(tmp_path / "16.png")
    rgba, has_alpha = read_png(tmp_path / "16.png")
    assert not has_alpha and rgba[0, 0].tolist() == [0xAB, 0xAB, 0xAB, 255]


def test_write_png_refuses_bad_arrays(tmp_path):
    for bad in ([[1, 2]], np.zeros((2, 2), np.uint8), np.zeros((2, 2, 4), np.float32), np.zeros((0, 2, 3), np.uint8)):
        with pytest.raises(ValueError, match="rgba must be a numpy uint8 array"):
            write_png(tmp_path / "x.png", bad)
    assert not (tmp_path / "x.png").exists()


def test_not_a_png_and_truncated_and_corrupt(tmp_path):
    (tmp_path / "gif.png").write_bytes(b"GIF89a" + b"\x00" * 40)
    with pytest.raises(PNGError, match="not a PNG"):
        read_png(tmp_path / "gif.png")
    write_png(tmp_path / "whole.png", np.full((30, 20, 4), 200, np.uint8))
    whole = (tmp_path / "whole.png").read_bytes()
    for cut in (10, 30, 60, len(whole) - 13):
        (tmp_path / "cut.png").write_bytes(whole[:cut])
        with pytest.raises(PNGError, match="truncated|corrupt"):
            read_png(tmp_path / "cut.png")
    flipped = bytearray(whole)
    flipped[45] ^= 0xFF  # inside the compressed data: a CRC or zlib failure
    (tmp_path / "flip.png").write_bytes(bytes(flipped))
    with pytest.raises(PNGError):
        read_png(tmp_path / "flip.png")
    with pytest.raises(FileNotFoundError):
        read_png(tmp_path / "missing.png")


@pytest.mark.parametrize("width, height", [(100_000, 100_000), (MAX_WORLD_SIDE + 1, 4), (0, 5),
                                           (MAX_WORLD_SIDE, MAX_WORLD_SIDE), (1 << 31, 1)])
def test_sizes_out_of_range_are_refused_from_the_header(tmp_path, no_decoding, width, height):
    path = tmp_path / "huge.png"
    path.write_bytes(claimed_png(width, height))
    with pytest.raises(PNGError, match=f"{width}x{height}.*checked before decoding"):
        read_png(path)
    with pytest.raises(PNGError, match="checked before decoding"):
        Sandbox.from_png(str(path))


def test_pillows_bomb_error_is_wrapped(tmp_path, monkeypatch):
    # DecompressionBombError is not a ValueError; with Pillow's limit lowered it must still be a PNGError.
    monkeypatch.setattr(Image, "MAX_IMAGE_PIXELS", 10)
    write_png(tmp_path / "a.png", np.zeros((30, 30, 4), np.uint8))
    with pytest.raises(PNGError, match="too large"):
        read_png(tmp_path / "a.png")


def test_a_mask_of_another_size_is_refused_before_decoding(tmp_path, monkeypatch):
    write_png(tmp_path / "map.png", np.full((16, 32, 4), 255, np.uint8))
    (tmp_path / "mask.png").write_bytes(claimed_png(MAX_WORLD_SIDE, MAX_WORLD_SIDE, 2))
    decoded: list[tuple[int, int]] = []
    original = ImageFile.ImageFile.load

    def counting(self):
        decoded.append(self.size)
        return original(self)
    monkeypatch.setattr(ImageFile.ImageFile, "load", counting)
    with pytest.raises(ValueError, match="mask .* is 32768x32768 but the terrain is 32x16; they must match"):
        Terrain.from_png(tmp_path / "map.png", MaterialTable(), mask=tmp_path / "mask.png")
    with pytest.raises(ValueError, match="^properties .* is 32768x32768 but the terrain is 32x16"):
        Sandbox.from_png(str(tmp_path / "map.png"), properties=str(tmp_path / "mask.png"))
    with pytest.raises(ValueError, match="^props .* they must match"):
        read_property_mask(tmp_path / "mask.png", 32, 16, "props")
    assert (32768, 32768) not in decoded


def test_files_written_by_other_tools_load_the_same(tmp_path):
    # Files written by other tools (Pillow here) load the same as ours.
    buffer = io.BytesIO()
    Image.new("RGB", (6, 4), (9, 8, 7)).save(buffer, "PNG")
    (tmp_path / "o.png").write_bytes(buffer.getvalue())
    rgba, has_alpha = read_png(tmp_path / "o.png")
    assert rgba[3, 5].tolist() == [9, 8, 7, 255] and not has_alpha
