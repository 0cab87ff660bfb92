"""PNG file reading and writing for the engine, without pygame.

This module owns the engine's image file format: decoding a PNG file into an
RGBA ``numpy`` array and encoding such an array back into a PNG file.  The
simulation core must never import pygame, so the codec is written with only
the standard library (``zlib`` for deflate, ``struct`` for the chunk layout)
and numpy for the per-pixel work.

Reading supports every colour type and bit depth the PNG specification
allows (grey, RGB, palette, grey+alpha and RGBA at 1/2/4/8/16 bits where
legal), ``tRNS`` transparency, all five row filters and Adam7 interlacing.
16-bit samples are reduced to their high byte.  Writing produces 8-bit RGBA
(colour type 6) or RGB (colour type 2) files.

Anything that is not a valid PNG raises :class:`PNGError`, whose message
starts with the file path and says what is wrong.
"""

from __future__ import annotations

import bisect
import math
import os
import struct
import zlib
from typing import Final

import numpy as np

from pixel_terrain.engine.files import atomic_write as _atomic_write
from numpy.lib.stride_tricks import as_strided
from numpy.typing import NDArray

__all__ = ["PNGError", "read_png", "write_png"]


class PNGError(ValueError):
    """A file is not a valid (or not a supported) PNG image.

    Subclasses ValueError so callers that validate input generically
    (``except ValueError``) also catch bad image files.
    """


_SIGNATURE: Final = b"\x89PNG\r\n\x1a\n"

# Samples per pixel for each PNG colour type.
_CHANNELS: Final = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}

# Bit depths the PNG specification allows for each colour type.
_LEGAL_DEPTHS: Final = {
    0: (1, 2, 4, 8, 16),
    2: (8, 16),
    3: (1, 2, 4, 8),
    4: (8, 16),
    6: (8, 16),
}

# Adam7 passes: (first row, first column, row step, column step).
_ADAM7: Final = (
    (0, 0, 8, 8),
    (0, 4, 8, 8),
    (4, 0, 8, 4),
    (0, 2, 4, 4),
    (2, 0, 4, 2),
    (0, 1, 2, 2),
    (1, 0, 2, 1),
)

_MAX_INT31: Final = 2**31 - 1  # PNG image sizes and chunk lengths are 31-bit.

# Deflate cannot expand data by more than about 1032:1, so an image whose
# declared size needs more than this many bytes per compressed byte cannot
# be backed by the IDAT data present.  Checking this before inflating keeps
# a forged IHDR (e.g. 2**31 x 2**31) from triggering a giant allocation.
_MAX_DEFLATE_RATIO: Final = 1100

# Written IDAT chunks are split at this size; readers do not care, but it
# keeps every chunk far below the 2**31-1 byte limit of the chunk length.
_IDAT_CHUNK_SIZE: Final = 1 << 20

# --- Average/Paeth unfiltering strategy -------------------------------------
# Average and Paeth rows depend on the byte to their left, so a row cannot be
# vectorised on its own.  Pixel (y, x) only depends on (y, x-1), (y-1, x) and
# (y-1, x-1), though, so every pixel on an anti-diagonal x + y = t can be
# reconstructed at once from diagonals t-1 and t-2 (a "wavefront").  That
# needs one numpy step per diagonal, i.e. (units per row + rows) steps, which
# beats a pure-Python byte loop by ~15x on large images but loses on a few
# isolated slow rows.  The constants below are a rough cost model (seconds),
# measured on CPython 3.11 / numpy 2.x, used only to pick the cheaper path.
_WAVE_STEP_COST: Final = 10e-6  # fixed numpy overhead per diagonal
_WAVE_BYTE_COST: Final = 10e-9  # skew copy + arithmetic + unskew, per byte
_PY_BYTE_COST: Final = 200e-9  # Python loop, per byte of a Paeth/Average row
_PY_ROW_COST: Final = 3e-6  # Python loop, fixed overhead per row
# Memory budget for one wavefront band (skewed int16 + uint8 buffers).
_WAVE_BAND_BYTES: Final = 64 << 20


# ---------------------------------------------------------------------------
# Reading
# ---------------------------------------------------------------------------


def read_png(path: str | os.PathLike[str]) -> tuple[NDArray[np.uint8], bool]:
    """Decode the PNG file at ``path``.

    Returns ``(rgba, has_alpha)``: ``rgba`` is a C-contiguous
    ``(height, width, 4)`` uint8 array in R, G, B, A order and ``has_alpha``
    tells whether the file carries alpha information (colour types 4 and 6,
    or a ``tRNS`` chunk).  Without alpha information A is 255 everywhere.

    Raises :class:`PNGError` if the file is not a valid PNG; errors opening
    or reading the file (e.g. FileNotFoundError) propagate as OSError.
    """
    name = os.fsdecode(path)
    with open(path, "rb") as f:
        data = f.read()
    return _decode(data, name)


class _Header:
    """The fields of an IHDR chunk that decoding needs."""

    __slots__ = ("width", "height", "depth", "colour_type", "interlaced")

    def __init__(self, width: int, height: int, depth: int, colour_type: int, interlaced: bool) -> None:
        self.width = width
        self.height = height
        self.depth = depth
        self.colour_type = colour_type
        self.interlaced = interlaced


def _decode(data: bytes, name: str) -> tuple[NDArray[np.uint8], bool]:
    """Decode a whole PNG file held in memory; ``name`` is used in errors."""
    if not data:
        raise PNGError(f"{name}: empty file (not a PNG)")
    if data[:8] != _SIGNATURE:
        if len(data) < 8 and _SIGNATURE.startswith(data):
            raise PNGError(f"{name}: truncated file (ends inside the PNG signature)")
        raise PNGError(f"{name}: not a PNG file (bad signature)")

    header: _Header | None = None
    palette: bytes | None = None
    trns: bytes | None = None
    idat: list[memoryview] = []
    seen_iend = False
    view = memoryview(data)
    pos = len(_SIGNATURE)
    size = len(data)

    while pos < size:
        if size - pos < 8:
            raise PNGError(f"{name}: truncated chunk header at offset {pos}")
        length, ctype = struct.unpack_from(">I4s", data, pos)
        if not all(65 <= c <= 90 or 97 <= c <= 122 for c in ctype):
            raise PNGError(f"{name}: corrupt chunk type {ctype!r} at offset {pos}")
        cname = ctype.decode("ascii")
        if length > _MAX_INT31:
            raise PNGError(f"{name}: chunk {cname} has invalid length {length}")
        end = pos + 12 + length
        if end > size:
            raise PNGError(f"{name}: truncated chunk {cname} (file ends at byte {size}, chunk needs {end})")
        body = view[pos + 8 : pos + 8 + length]
        (crc,) = struct.unpack_from(">I", data, pos + 8 + length)
        if zlib.crc32(body, zlib.crc32(ctype)) != crc:
            raise PNGError(f"{name}: CRC mismatch in {cname} chunk (file is corrupt)")
        pos = end

        if header is None:
            # The specification requires IHDR first; anything else means the
            # file is damaged or not really a PNG.
            if cname != "IHDR":
                raise PNGError(f"{name}: missing IHDR chunk (first chunk is {cname})")
            header = _parse_ihdr(body, name)
        elif cname == "IHDR":
            raise PNGError(f"{name}: duplicate IHDR chunk")
        elif cname == "PLTE":
            if palette is not None:
                raise PNGError(f"{name}: duplicate PLTE chunk")
            if idat:
                raise PNGError(f"{name}: PLTE chunk after IDAT")
            if header.colour_type in (0, 4):
                raise PNGError(f"{name}: PLTE chunk not allowed for colour type {header.colour_type}")
            if length == 0 or length % 3 or length > 768:
                raise PNGError(f"{name}: invalid PLTE chunk length {length}")
            palette = bytes(body)
        elif cname == "tRNS":
            if trns is not None:
                raise PNGError(f"{name}: duplicate tRNS chunk")
            if idat:
                raise PNGError(f"{name}: tRNS chunk after IDAT")
            trns = _check_trns(bytes(body), header, palette, name)
        elif cname == "IDAT":
            idat.append(body)
        elif cname == "IEND":
            seen_iend = True
            break  # Anything after IEND is not part of the image.
        elif not ctype[0] & 0x20:
            # Lower-case first letter = ancillary (safe to ignore); an unknown
            # critical chunk changes how the image must be read, so refuse.
            raise PNGError(f"{name}: unsupported critical chunk {cname}")

    if header is None:
        raise PNGError(f"{name}: missing IHDR chunk")
    if not idat:
        raise PNGError(f"{name}: missing IDAT chunk")
    if not seen_iend:
        raise PNGError(f"{name}: missing IEND chunk (file truncated?)")
    if header.colour_type == 3 and palette is None:
        raise PNGError(f"{name}: missing PLTE chunk for a palette image")
    if header.colour_type in (4, 6):
        # Colour types with an alpha channel may not have tRNS; libpng ignores
        # such a chunk too, and the alpha channel already says everything.
        trns = None

    rgba = _decode_image(b"".join(idat), header, palette, trns, name)
    has_alpha = header.colour_type in (4, 6) or trns is not None
    return rgba, has_alpha


def _parse_ihdr(body: memoryview, name: str) -> _Header:
    if len(body) != 13:
        raise PNGError(f"{name}: invalid IHDR chunk length {len(body)}")
    width, height, depth, ctype, compression, filter_method, interlace = struct.unpack(">IIBBBBB", body)
    if not (0 < width <= _MAX_INT31 and 0 < height <= _MAX_INT31):
        raise PNGError(f"{name}: invalid image size {width}x{height}")
    if ctype not in _CHANNELS:
        raise PNGError(f"{name}: invalid colour type {ctype}")
    if depth not in _LEGAL_DEPTHS[ctype]:
        raise PNGError(f"{name}: invalid bit depth {depth} for colour type {ctype}")
    if compression != 0:
        raise PNGError(f"{name}: unknown compression method {compression}")
    if filter_method != 0:
        raise PNGError(f"{name}: unknown filter method {filter_method}")
    if interlace not in (0, 1):
        raise PNGError(f"{name}: unknown interlace method {interlace}")
    return _Header(width, height, depth, ctype, interlace == 1)


def _check_trns(body: bytes, header: _Header, palette: bytes | None, name: str) -> bytes:
    ctype = header.colour_type
    if ctype == 3:
        if palette is None:
            raise PNGError(f"{name}: tRNS chunk before PLTE")
        if len(body) > len(palette) // 3:
            raise PNGError(
                f"{name}: tRNS chunk has {len(body)} entries but the palette only {len(palette) // 3}"
            )
    elif ctype == 0 and len(body) != 2:
        raise PNGError(f"{name}: invalid tRNS chunk length {len(body)} for a grey image")
    elif ctype == 2 and len(body) != 6:
        raise PNGError(f"{name}: invalid tRNS chunk length {len(body)} for an RGB image")
    return body


def _decode_image(
    compressed: bytes, header: _Header, palette: bytes | None, trns: bytes | None, name: str
) -> NDArray[np.uint8]:
    """Inflate, unfilter and convert the image data of every pass to RGBA."""
    width, height = header.width, header.height
    bits_per_pixel = header.depth * _CHANNELS[header.colour_type]
    # Filters work on whole bytes: "bpp" is the distance to the corresponding
    # byte of the pixel to the left, at least 1 for sub-byte pixels.
    bpp = max(1, bits_per_pixel // 8)

    passes = _ADAM7 if header.interlaced else ((0, 0, 1, 1),)
    layout: list[tuple[int, int, int, int, int, int, int]] = []
    total = 0
    for row0, col0, drow, dcol in passes:
        pass_w = (width - col0 + dcol - 1) // dcol if width > col0 else 0
        pass_h = (height - row0 + drow - 1) // drow if height > row0 else 0
        if pass_w == 0 or pass_h == 0:
            continue  # Empty passes contribute no bytes at all, not even filter bytes.
        rowbytes = (pass_w * bits_per_pixel + 7) // 8
        layout.append((row0, col0, drow, dcol, pass_w, pass_h, rowbytes))
        total += pass_h * (rowbytes + 1)

    if total > _MAX_DEFLATE_RATIO * len(compressed) + 64:
        raise PNGError(
            f"{name}: truncated image data: a {width}x{height} image needs {total} bytes, "
            f"more than {len(compressed)} compressed bytes can hold"
        )
    inflater = zlib.decompressobj()
    try:
        raw = inflater.decompress(compressed, total)
    except zlib.error as exc:
        raise PNGError(f"{name}: corrupt compressed data in IDAT ({exc})") from None
    if len(raw) < total:
        if inflater.eof:
            raise PNGError(f"{name}: image data too short: expected {total} bytes, got {len(raw)}")
        raise PNGError(f"{name}: truncated image data in IDAT (got {len(raw)} of {total} bytes)")

    buffer = np.frombuffer(raw, dtype=np.uint8)
    if not header.interlaced:
        (_, _, _, _, pass_w, pass_h, rowbytes) = layout[0]
        rows = _unfilter(buffer.reshape(pass_h, rowbytes + 1), bpp, name, "")
        return _to_rgba(rows, pass_w, header, palette, trns, name)

    # Adam7: each pass is an independent sub-image (its own filtering, with a
    # zero row above its first row) covering every drow-th row and dcol-th
    # column from (row0, col0); scatter each into the full image.
    rgba = np.empty((height, width, 4), dtype=np.uint8)
    offset = 0
    for row0, col0, drow, dcol, pass_w, pass_h, rowbytes in layout:
        size = pass_h * (rowbytes + 1)
        filtered = buffer[offset : offset + size].reshape(pass_h, rowbytes + 1)
        offset += size
        label = f" of Adam7 pass {_ADAM7.index((row0, col0, drow, dcol)) + 1}"
        rows = _unfilter(filtered, bpp, name, label)
        rgba[row0::drow, col0::dcol] = _to_rgba(rows, pass_w, header, palette, trns, name)
    return rgba


# ---------------------------------------------------------------------------
# Unfiltering
# ---------------------------------------------------------------------------


def _unfilter(filtered: NDArray[np.uint8], bpp: int, name: str, label: str) -> NDArray[np.uint8]:
    """Undo the per-row filters of one (sub-)image.

    ``filtered`` is (rows, 1 + rowbytes): a filter-type byte then the row.
    Returns the reconstructed (rows, rowbytes) bytes.
    """
    ftypes = filtered[:, 0]
    bad = np.flatnonzero(ftypes > 4)
    if bad.size:
        row = int(bad[0])
        raise PNGError(f"{name}: invalid filter type {int(ftypes[row])} on row {row}{label}")
    data = filtered[:, 1:]
    out = np.empty(data.shape, dtype=np.uint8)
    height, rowbytes = data.shape

    slow_rows = np.flatnonzero(ftypes >= 3).tolist()  # Average and Paeth rows.
    if not slow_rows:
        _unfilter_fast_rows(data, ftypes, out, 0, height, bpp)
        return out

    units = rowbytes // bpp  # Filter units ("pixels") per row; exact by construction.
    band_rows = _wave_band_rows(units, bpp)
    y = 0
    while y < height:
        k = bisect.bisect_left(slow_rows, y)
        first_slow = slow_rows[k] if k < len(slow_rows) else height
        _unfilter_fast_rows(data, ftypes, out, y, first_slow, bpp)
        if first_slow == height:
            break
        # A band runs from this slow row to the last slow row within reach;
        # None/Sub/Up rows inside it are handled by the band too.
        k_end = bisect.bisect_left(slow_rows, first_slow + band_rows) - 1
        band_end = slow_rows[k_end] + 1
        n_band = band_end - first_slow
        n_slow = k_end - k + 1
        wave_cost = (units + n_band) * _WAVE_STEP_COST + n_band * rowbytes * _WAVE_BYTE_COST
        python_cost = n_slow * (rowbytes * _PY_BYTE_COST + _PY_ROW_COST)
        if wave_cost < python_cost:
            _unfilter_wavefront(data, ftypes, out, first_slow, band_end, bpp)
        else:
            _unfilter_python_rows(data, ftypes, out, first_slow, band_end, bpp)
        y = band_end
    return out


def _previous_row(out: NDArray[np.uint8], y: int) -> NDArray[np.uint8]:
    """The reconstructed row above row ``y``; all zeros above the first row."""
    return out[y - 1] if y > 0 else np.zeros(out.shape[1], dtype=np.uint8)


def _unfilter_fast_rows(
    data: NDArray[np.uint8], ftypes: NDArray[np.uint8], out: NDArray[np.uint8], y0: int, y1: int, bpp: int
) -> None:
    """Rows y0..y1-1 whose filters are all None, Sub or Up (fully vectorised)."""
    for y in range(y0, y1):
        ftype = ftypes[y]
        if ftype == 0:
            out[y] = data[y]
        elif ftype == 1:
            # Sub: each byte adds the reconstructed byte bpp to its left, i.e.
            # a running sum per channel; uint8 accumulation wraps mod 256.
            np.cumsum(data[y].reshape(-1, bpp), axis=0, dtype=np.uint8, out=out[y].reshape(-1, bpp))
        else:
            np.add(data[y], _previous_row(out, y), out=out[y])  # Up; uint8 wraps mod 256.


def _unfilter_python_rows(
    data: NDArray[np.uint8], ftypes: NDArray[np.uint8], out: NDArray[np.uint8], y0: int, y1: int, bpp: int
) -> None:
    """Rows y0..y1-1 with Average/Paeth rows done by a plain byte loop.

    Cheaper than the wavefront when there are only a few such rows.
    """
    for y in range(y0, y1):
        ftype = ftypes[y]
        if ftype < 3:
            _unfilter_fast_rows(data, ftypes, out, y, y + 1, bpp)
            continue
        prev = _previous_row(out, y).tobytes()
        row = bytearray(data[y].tobytes())
        if ftype == 3:
            _average_row(row, prev, bpp)
        else:
            _paeth_row(row, prev, bpp)
        out[y] = np.frombuffer(row, dtype=np.uint8)


def _average_row(row: bytearray, prev: bytes, bpp: int) -> None:
    """Undo the Average filter in place (left neighbour is 0 for the first pixel)."""
    for i in range(bpp):
        row[i] = (row[i] + (prev[i] >> 1)) & 255
    for i in range(bpp, len(row)):
        row[i] = (row[i] + ((row[i - bpp] + prev[i]) >> 1)) & 255


def _paeth_row(row: bytearray, prev: bytes, bpp: int) -> None:
    """Undo the Paeth filter in place (left and upper-left are 0 for the first pixel)."""
    for i in range(bpp):
        # With a = c = 0 the Paeth predictor always picks b.
        row[i] = (row[i] + prev[i]) & 255
    for i in range(bpp, len(row)):
        a = row[i - bpp]
        b = prev[i]
        c = prev[i - bpp]
        # p = a + b - c, so |p - a| = |b - c|, |p - b| = |a - c| and
        # |p - c| = |(b - c) + (a - c)|.
        pa = b - c
        pb = a - c
        pc = pa + pb
        if pa < 0:
            pa = -pa
        if pb < 0:
            pb = -pb
        if pc < 0:
            pc = -pc
        if pa <= pb and pa <= pc:
            row[i] = (row[i] + a) & 255
        elif pb <= pc:
            row[i] = (row[i] + b) & 255
        else:
            row[i] = (row[i] + c) & 255


def _wave_band_rows(units: int, bpp: int) -> int:
    """Rows per wavefront band.

    A band of n rows takes units + n steps, so taller bands waste fewer steps
    per row, but the skewed buffers hold (units + n + 1) x (n + 1) x bpp
    entries (int16 result + uint8 input = 3 bytes each): solve that quadratic
    for the memory budget.  Beyond ~4 x units rows the step count per row is
    already near 1, and for narrow images the n**2 buffer would dwarf the
    image itself, so stop there.
    """
    limit = _WAVE_BAND_BYTES / (3 * bpp)
    by_memory = int((-units + math.sqrt(units * units + 4 * limit)) / 2)
    return max(16, min(by_memory, 4 * units + 64))


def _skewed(buffer: NDArray, n_rows: int, units: int, bpp: int) -> NDArray:
    """A (n_rows, units, bpp) view of a skewed buffer, addressed like the image.

    The buffer has shape (units + n_rows + 1, (n_rows + 1) * bpp): row t holds
    diagonal t, and image pixel (y, x) lives at [x + y + 2, (y + 1) * bpp].
    Index 0 of the second axis is the row above the band and diagonals 0 and 1
    are zero padding, so neighbours outside the image read as 0 without any
    edge special-casing.
    """
    row_len = (n_rows + 1) * bpp
    item = buffer.itemsize
    flat = buffer.reshape(-1)[2 * row_len + bpp :]
    return as_strided(flat, shape=(n_rows, units, bpp), strides=((row_len + bpp) * item, row_len * item, item))


def _unfilter_wavefront(
    data: NDArray[np.uint8], ftypes: NDArray[np.uint8], out: NDArray[np.uint8], y0: int, y1: int, bpp: int
) -> None:
    """Rows y0..y1-1 (any filters) reconstructed one anti-diagonal at a time.

    See the comment at _WAVE_STEP_COST.  The band is copied into a skewed
    layout where each diagonal is one contiguous buffer row, so each step is a
    handful of numpy operations on contiguous slices.
    """
    n_rows, rowbytes = y1 - y0, data.shape[1]
    units = rowbytes // bpp
    n_diag = units + n_rows + 1
    row_len = (n_rows + 1) * bpp
    # int16 so that a + b and the Paeth differences do not overflow.
    recon = np.zeros((n_diag, row_len), dtype=np.int16)
    source = np.zeros((n_diag, row_len), dtype=np.uint8)
    # Row y0-1 (the one above the band): its pixel x lies on diagonal x + 1.
    recon[1 : units + 1, :bpp] = _previous_row(out, y0).reshape(units, bpp)
    # Copy column by column (transposed) so writes walk the skewed buffer in order.
    _skewed(source, n_rows, units, bpp).transpose(1, 0, 2)[...] = (
        data[y0:y1].reshape(n_rows, units, bpp).transpose(1, 0, 2)
    )

    # Per-entry filter parameters along a diagonal (entry = band row * bpp).
    # None/Sub/Up/Average all predict (ka * a + kb * b) >> 1 with
    # (ka, kb) = (0, 0), (2, 0), (0, 2), (1, 1); Paeth is selected separately.
    band_types = np.zeros(n_rows + 1, dtype=np.uint8)
    band_types[1:] = ftypes[y0:y1]
    ka = np.repeat(np.array([0, 2, 0, 1, 0], dtype=np.int16)[band_types], bpp)
    kb = np.repeat(np.array([0, 0, 2, 1, 0], dtype=np.int16)[band_types], bpp)
    is_paeth = np.repeat(band_types == 4, bpp)
    any_paeth = bool(is_paeth[bpp:].any())
    all_paeth = bool(is_paeth[bpp:].all())
    absolute, minimum = np.abs, np.minimum

    for t in range(2, n_diag):
        # Band rows y (1-based in the buffer) on diagonal t have x = t - y - 1
        # in 0..units-1.
        lo = max(1, t - units) * bpp
        hi = min(n_rows, t - 1) * bpp + bpp
        a = recon[t - 1, lo:hi]  # left: same row, previous diagonal
        b = recon[t - 1, lo - bpp : hi - bpp]  # up: row above, previous diagonal
        c = recon[t - 2, lo - bpp : hi - bpp]  # upper-left: row above, two back
        if any_paeth:
            bc = b - c
            ac = a - c
            pa = absolute(bc)
            pb = absolute(ac)
            pc = absolute(bc + ac)
            pick_a = pa <= minimum(pb, pc)
            pick_b = pb <= pc
            pick_b &= ~pick_a
            # c + [a - c] + [b - c] selects a, b or c without np.where (slow).
            pred = c + pick_a * ac
            pred += pick_b * bc
            if not all_paeth:
                pred *= is_paeth[lo:hi]
                linear = ka[lo:hi] * a
                linear += kb[lo:hi] * b
                linear >>= 1
                pred += linear
        else:
            pred = ka[lo:hi] * a
            pred += kb[lo:hi] * b
            pred >>= 1
        pred += source[t, lo:hi]
        pred &= 255
        recon[t, lo:hi] = pred

    band = out[y0:y1].reshape(n_rows, units, bpp)
    band.transpose(1, 0, 2)[...] = _skewed(recon, n_rows, units, bpp).transpose(1, 0, 2)


# ---------------------------------------------------------------------------
# Sample conversion
# ---------------------------------------------------------------------------


def _unpack_bits(rows: NDArray[np.uint8], width: int, depth: int) -> NDArray[np.uint8]:
    """Split 1/2/4-bit samples (most significant first) into one byte each."""
    per_byte = 8 // depth
    shifts = np.arange(8 - depth, -1, -depth, dtype=np.uint8)
    mask = np.uint8((1 << depth) - 1)
    values = (rows[:, :, None] >> shifts) & mask
    return values.reshape(rows.shape[0], rows.shape[1] * per_byte)[:, :width]


def _to_rgba(
    rows: NDArray[np.uint8], width: int, header: _Header, palette: bytes | None, trns: bytes | None, name: str
) -> NDArray[np.uint8]:
    """Convert reconstructed scanlines of one (sub-)image to (h, width, 4) RGBA."""
    height = rows.shape[0]
    ctype, depth = header.colour_type, header.depth
    channels = _CHANNELS[ctype]
    if ctype == 6 and depth == 8:
        # The scanlines already are RGBA; _unfilter returned a fresh array, so
        # reuse it instead of copying 4 bytes per pixel again.
        return rows[:, : width * 4].reshape(height, width, 4)

    rgba = np.empty((height, width, 4), dtype=np.uint8)

    # samples: 8-bit values for output; exact: the values at file precision,
    # which the tRNS key colour must be compared against.
    if depth == 16:
        pairs = rows[:, : width * channels * 2].reshape(height, width, channels, 2)
        samples = pairs[..., 0]  # High byte; same as libpng's strip_16.
        exact = (pairs[..., 0].astype(np.uint16) << 8) | pairs[..., 1]
    elif depth == 8:
        samples = exact = rows[:, : width * channels].reshape(height, width, channels)
    else:
        exact = _unpack_bits(rows, width, depth)[:, :, None]
        # Scale 1/2/4-bit grey to 0..255 (x255, x85, x17); palette indices stay.
        samples = exact if ctype == 3 else exact * np.uint8(255 // ((1 << depth) - 1))

    if ctype == 3:
        assert palette is not None
        indices = samples[..., 0]
        n_entries = len(palette) // 3
        highest = int(indices.max())
        if highest >= n_entries:
            raise PNGError(f"{name}: palette index {highest} out of range (palette has {n_entries} entries)")
        table = np.full((n_entries, 4), 255, dtype=np.uint8)
        table[:, :3] = np.frombuffer(palette, dtype=np.uint8).reshape(n_entries, 3)
        if trns is not None:
            table[: len(trns), 3] = np.frombuffer(trns, dtype=np.uint8)
        np.take(table, indices, axis=0, out=rgba)
        return rgba

    if ctype in (0, 4):
        rgba[..., :3] = samples[..., :1]
    else:
        rgba[..., :3] = samples[..., :3]
    if ctype in (4, 6):
        rgba[..., 3] = samples[..., channels - 1]
    elif trns is not None:
        # Single transparent key colour, compared at full sample precision.
        key = np.array(struct.unpack(f">{len(trns) // 2}H", trns), dtype=np.uint16)
        transparent = np.all(exact[..., :channels] == key, axis=-1)
        rgba[..., 3] = np.where(transparent, 0, 255)
    else:
        rgba[..., 3] = 255
    return rgba


# ---------------------------------------------------------------------------
# Writing
# ---------------------------------------------------------------------------


def write_png(path: str | os.PathLike[str], rgba: NDArray[np.uint8]) -> None:
    """Write ``rgba`` to ``path`` as an 8-bit PNG.

    ``rgba`` must be a uint8 array of shape (h, w, 4) (written as colour type
    6, RGBA) or (h, w, 3) (colour type 2, RGB).  The file is written to a
    temporary file in the destination directory and then renamed over
    ``path``, so readers never see a half-written image.
    """
    image = _validate_image(rgba)
    _atomic_write(os.fsdecode(path), _encode(image))


def _validate_image(rgba: object) -> NDArray[np.uint8]:
    accepted = "a numpy uint8 array of shape (h, w, 4) or (h, w, 3)"
    if not isinstance(rgba, np.ndarray):
        raise ValueError(f"rgba: expected {accepted}, got {type(rgba).__name__}")
    if rgba.dtype != np.uint8 or rgba.ndim != 3 or rgba.shape[2] not in (3, 4):
        raise ValueError(f"rgba: expected {accepted}, got {rgba.dtype} array of shape {rgba.shape}")
    height, width = rgba.shape[:2]
    if height == 0 or width == 0:
        raise ValueError(f"rgba: image must be at least 1x1 pixels, got shape {rgba.shape}")
    if height > _MAX_INT31 or width > _MAX_INT31:
        raise ValueError(f"rgba: image too large for PNG, got shape {rgba.shape}")
    return np.ascontiguousarray(rgba)


def _encode(image: NDArray[np.uint8]) -> bytes:
    height, width, channels = image.shape
    rows = image.reshape(height, width * channels)

    # Choose None, Sub or Up per row.  All three are vectorised, and - unlike
    # Average/Paeth - cost nothing to undo, so the engine's own files always
    # load through the fast path of _unfilter.
    sub = rows.copy()
    np.subtract(rows[:, channels:], rows[:, :-channels], out=sub[:, channels:])
    up = rows.copy()
    np.subtract(rows[1:], rows[:-1], out=up[1:])
    candidates = (rows, sub, up)
    # Score each candidate row by the sum of its bytes' magnitudes as signed
    # bytes (libpng's "minimum sum of absolute differences" heuristic); in
    # uint8, min(v, -v) is that magnitude (-v wraps to 256 - v).
    scores = np.stack([np.minimum(c, -c).sum(axis=1, dtype=np.int64) for c in candidates], axis=1)
    choice = np.argmin(scores, axis=1).astype(np.uint8)  # Ties favour None, then Sub.

    filtered = np.empty((height, 1 + width * channels), dtype=np.uint8)
    filtered[:, 0] = choice
    for ftype, candidate in enumerate(candidates):
        selected = choice == ftype
        filtered[selected, 1:] = candidate[selected]
    compressed = zlib.compress(filtered.tobytes(), 6)

    colour_type = 6 if channels == 4 else 2
    parts = [_SIGNATURE, _chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, colour_type, 0, 0, 0))]
    for start in range(0, len(compressed), _IDAT_CHUNK_SIZE):
        parts.append(_chunk(b"IDAT", compressed[start : start + _IDAT_CHUNK_SIZE]))
    parts.append(_chunk(b"IEND", b""))
    return b"".join(parts)


def _chunk(ctype: bytes, body: bytes) -> bytes:
    crc = zlib.crc32(body, zlib.crc32(ctype))
    return struct.pack(">I", len(body)) + ctype + body + struct.pack(">I", crc)
