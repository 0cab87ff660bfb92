"""Tests for engine.png, the pygame-free PNG reader/writer.

Expected pixels never come from engine.png itself: they come from the
arrays the files were made from, from pygame (libpng / SDL_image), or from
a deliberately naive reference encoder in this file that builds PNGs
byte by byte (any colour type, bit depth, per-row filter, Adam7).
"""

from __future__ import annotations

import os
import struct
import zlib
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # Must precede the pygame import.

import numpy as np
import pygame
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from pixel_terrain.engine import png
from pixel_terrain.engine.png import PNGError, read_png, write_png

SETTINGS = settings(deadline=None, max_examples=40, suppress_health_check=[HealthCheck.function_scoped_fixture])
FEW = settings(deadline=None, max_examples=15, suppress_health_check=[HealthCheck.function_scoped_fixture])

CHANNELS = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}
ADAM7 = ((0, 0, 8, 8), (0, 4, 8, 8), (4, 0, 8, 4), (0, 2, 4, 4), (2, 0, 4, 2), (0, 1, 2, 2), (1, 0, 2, 1))


# ---------------------------------------------------------------------------
# Reference encoder (deliberately simple, straight from the specification)
# ---------------------------------------------------------------------------


def chunk(ctype: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + ctype + body + struct.pack(">I", zlib.crc32(ctype + body))


def pack_row(samples: list[int], depth: int) -> bytes:
    """Pack one row of samples (already flattened over channels) at ``depth`` bits."""
    if depth == 16:
        return b"".join(struct.pack(">H", v) for v in samples)
    if depth == 8:
        return bytes(samples)
    out = bytearray()
    per_byte = 8 // depth
    for start in range(0, len(samples), per_byte):
        byte = 0
        group = samples[start : start + per_byte]
        for i in range(per_byte):
            value = group[i] if i < len(group) else 0
            byte |= value << (8 - depth * (i + 1))
        out.append(byte)
    return bytes(out)


def paeth(a: int, b: int, c: int) -> int:
    p = a + b - c
    pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
    if pa <= pb and pa <= pc:
        return a
    if pb <= pc:
        return b
    return c


def filter_row(ftype: int, row: bytes, prev: bytes, bpp: int) -> bytes:
    """Apply PNG filter ``ftype`` to one scanline (reference, byte by byte)."""
    out = bytearray()
    for i, x in enumerate(row):
        a = row[i - bpp] if i >= bpp else 0
        b = prev[i]
        c = prev[i - bpp] if i >= bpp else 0
        predictor = (0, a, b, (a + b) // 2, paeth(a, b, c))[ftype]
        out.append((x - predictor) % 256)
    return bytes([ftype]) + bytes(out)


def filtered_stream(samples: np.ndarray, depth: int, filters) -> bytes:
    """Scanlines of a (h, w, channels) sample array, filtered row by row."""
    height, width, channels = samples.shape
    bpp = max(1, depth * channels // 8)
    rows = [pack_row([int(v) for v in samples[y].reshape(-1)], depth) for y in range(height)]
    prev = bytes(len(rows[0]))
    out = bytearray()
    for y, row in enumerate(rows):
        ftype = filters(y) if callable(filters) else filters
        out += filter_row(ftype, row, prev, bpp)
        prev = row
    return bytes(out)


def encode_png(
    samples: np.ndarray,
    colour_type: int,
    depth: int,
    filters=0,
    palette: np.ndarray | None = None,
    trns: bytes | None = None,
    interlace: bool = False,
    idat_pieces: int = 1,
    extra_chunks: tuple[bytes, ...] = (),
) -> bytes:
    """Build a PNG file from raw samples, shape (h, w, channels)."""
    height, width, channels = samples.shape
    assert channels == CHANNELS[colour_type]
    if interlace:
        data = b""
        for row0, col0, drow, dcol in ADAM7:
            sub = samples[row0::drow, col0::dcol]
            if sub.size:
                data += filtered_stream(sub, depth, filters)
    else:
        data = filtered_stream(samples, depth, filters)
    compressed = zlib.compress(data, 9)
    out = b"\x89PNG\r\n\x1a\n" + chunk(
        b"IHDR", struct.pack(">IIBBBBB", width, height, depth, colour_type, 0, 0, int(interlace))
    )
    out += b"".join(extra_chunks)
    if palette is not None:
        out += chunk(b"PLTE", palette.astype(np.uint8).tobytes())
    if trns is not None:
        out += chunk(b"tRNS", trns)
    step = max(1, -(-len(compressed) // idat_pieces))
    for start in range(0, len(compressed), step):
        out += chunk(b"IDAT", compressed[start : start + step])
    return out + chunk(b"IEND", b"")


def chunks_of(data: bytes) -> list[tuple[int, bytes]]:
    """(offset, type) of every chunk in a PNG file."""
    found, pos = [], 8
    while pos < len(data):
        length, ctype = struct.unpack_from(">I4s", data, pos)
        found.append((pos, ctype))
        pos += 12 + length
    return found


def filter_types_in(path: Path) -> set[int]:
    """The set of filter types used by a non-interlaced PNG file (via zlib)."""
    data = path.read_bytes()
    width, height, depth, ctype = struct.unpack_from(">IIBB", data, 16)
    idat = b"".join(data[p + 8 : p + 8 + struct.unpack_from(">I", data, p)[0]] for p, t in chunks_of(data) if t == b"IDAT")
    raw = np.frombuffer(zlib.decompress(idat), np.uint8)
    rowbytes = (width * depth * CHANNELS[ctype] + 7) // 8
    return set(raw.reshape(height, rowbytes + 1)[:, 0].tolist())


def write(tmp_path: Path, data: bytes, name: str = "image.png") -> Path:
    path = tmp_path / name
    path.write_bytes(data)
    return path


# ---------------------------------------------------------------------------
# pygame helpers
# ---------------------------------------------------------------------------


def pygame_save(tmp_path: Path, image: np.ndarray, name: str = "pg.png") -> tuple[Path, pygame.Surface]:
    height, width, channels = image.shape
    surf = pygame.image.frombytes(image.tobytes(), (width, height), "RGBA" if channels == 4 else "RGB")
    path = tmp_path / name
    pygame.image.save(surf, str(path))
    return path, surf


def surface_rgba(surf: pygame.Surface) -> np.ndarray:
    """(h, w, 4) RGBA of a surface via surfarray (which indexes [x, y])."""
    rgb = pygame.surfarray.array3d(surf).transpose(1, 0, 2)
    if surf.get_flags() & pygame.SRCALPHA:
        alpha = pygame.surfarray.array_alpha(surf).T
    else:
        alpha = np.full(rgb.shape[:2], 255, np.uint8)
    return np.dstack([rgb, alpha])


def pygame_load_rgba(path: Path) -> np.ndarray:
    surf = pygame.image.load(str(path))
    width, height = surf.get_size()
    return np.frombuffer(pygame.image.tobytes(surf, "RGBA"), np.uint8).reshape(height, width, 4)


images_rgba = hnp.arrays(np.uint8, st.tuples(st.integers(1, 17), st.integers(1, 17), st.just(4)))
images_rgb = hnp.arrays(np.uint8, st.tuples(st.integers(1, 17), st.integers(1, 17), st.just(3)))


# ---------------------------------------------------------------------------
# Round trips and pygame cross-checks
# ---------------------------------------------------------------------------


@SETTINGS
@given(image=st.one_of(images_rgba, images_rgb))
def test_write_read_round_trip(tmp_path: Path, image: np.ndarray) -> None:
    path = tmp_path / "rt.png"
    write_png(path, image)
    rgba, has_alpha = read_png(path)
    assert rgba.dtype == np.uint8 and rgba.shape == image.shape[:2] + (4,)
    assert np.array_equal(rgba[..., : image.shape[2]], image)
    if image.shape[2] == 3:
        assert not has_alpha
        assert (rgba[..., 3] == 255).all()
    else:
        assert has_alpha


@FEW
@given(image=st.one_of(images_rgba, images_rgb))
def test_written_files_load_in_pygame(tmp_path: Path, image: np.ndarray) -> None:
    path = tmp_path / "w.png"
    write_png(path, image)
    expected = image if image.shape[2] == 4 else np.dstack([image, np.full(image.shape[:2], 255, np.uint8)])
    assert np.array_equal(pygame_load_rgba(path), expected)


def test_writer_uses_the_declared_colour_type_and_valid_chunks(tmp_path: Path) -> None:
    for channels, ctype in ((4, 6), (3, 2)):
        path = tmp_path / f"c{channels}.png"
        write_png(path, np.zeros((3, 5, channels), np.uint8))
        data = path.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
        assert struct.unpack_from(">IIBBBBB", data, 16) == (5, 3, 8, ctype, 0, 0, 0)
        types = [t for _, t in chunks_of(data)]
        assert types[0] == b"IHDR" and types[-1] == b"IEND" and b"IDAT" in types
        for pos, ctype_ in chunks_of(data):
            length = struct.unpack_from(">I", data, pos)[0]
            body = data[pos + 8 : pos + 8 + length]
            assert struct.unpack_from(">I", data, pos + 8 + length)[0] == zlib.crc32(ctype_ + body)


def test_writer_accepts_non_contiguous_arrays(tmp_path: Path) -> None:
    base = np.random.default_rng(3).integers(0, 256, (9, 20, 4), dtype=np.uint8)
    view = base[::2, ::3]
    write_png(tmp_path / "v.png", view)
    assert np.array_equal(read_png(tmp_path / "v.png")[0], view)


@FEW
@given(image=images_rgba)
def test_pygame_saved_rgba(tmp_path: Path, image: np.ndarray) -> None:
    path, surf = pygame_save(tmp_path, image)
    rgba, has_alpha = read_png(path)
    assert has_alpha
    assert np.array_equal(rgba, surface_rgba(surf))
    assert np.array_equal(rgba, image)


@FEW
@given(image=images_rgb)
def test_pygame_saved_rgb_has_no_alpha(tmp_path: Path, image: np.ndarray) -> None:
    path, surf = pygame_save(tmp_path, image)
    rgba, has_alpha = read_png(path)
    assert has_alpha is False
    assert np.array_equal(rgba, surface_rgba(surf))
    assert (rgba[..., 3] == 255).all()


def test_large_pygame_image_with_average_and_paeth_rows(tmp_path: Path) -> None:
    # libpng's adaptive filtering picks all five filters on noisy images;
    # check that this file really exercises Average and Paeth.
    image = np.random.default_rng(7).integers(0, 256, (240, 320, 4), dtype=np.uint8)
    path, surf = pygame_save(tmp_path, image)
    assert {3, 4} <= filter_types_in(path)
    rgba, _ = read_png(path)
    assert np.array_equal(rgba, surface_rgba(surf))


def test_read_accepts_str_and_pathlike(tmp_path: Path) -> None:
    image = np.random.default_rng(1).integers(0, 256, (4, 6, 4), dtype=np.uint8)
    path = tmp_path / "p.png"
    write_png(str(path), image)
    assert np.array_equal(read_png(path)[0], read_png(str(path))[0])
    assert np.array_equal(read_png(str(path))[0], image)


# ---------------------------------------------------------------------------
# Filters (reference encoder) and both Average/Paeth strategies
# ---------------------------------------------------------------------------

# (colour type, bit depth): bpp 1 (sub-byte and 8-bit grey), 2, 3, 4, 6, 8.
FORMATS = [(0, 1), (0, 4), (0, 8), (4, 8), (2, 8), (6, 8), (2, 16), (6, 16)]


def random_samples(rng: np.random.Generator, height: int, width: int, ctype: int, depth: int) -> np.ndarray:
    return rng.integers(0, 1 << depth, (height, width, CHANNELS[ctype]), dtype=np.int64)


def expected_rgba(samples: np.ndarray, ctype: int, depth: int) -> np.ndarray:
    """RGBA from raw samples for colour types 0/2/4/6 (no tRNS)."""
    if depth == 16:
        eight = samples >> 8
    else:
        eight = samples * (255 // ((1 << depth) - 1))
    eight = eight.astype(np.uint8)
    height, width = samples.shape[:2]
    opaque = np.full((height, width, 1), 255, np.uint8)
    if ctype == 0:
        return np.concatenate([eight] * 3 + [opaque], axis=2)
    if ctype == 4:
        return np.concatenate([eight[..., :1]] * 3 + [eight[..., 1:]], axis=2)
    if ctype == 2:
        return np.concatenate([eight, opaque], axis=2)
    return eight


@pytest.mark.parametrize("ftype", [0, 1, 2, 3, 4])
@pytest.mark.parametrize("ctype,depth", FORMATS)
def test_every_filter_type(tmp_path: Path, ftype: int, ctype: int, depth: int) -> None:
    rng = np.random.default_rng(ftype * 100 + ctype * 10 + depth)
    samples = random_samples(rng, 7, 13, ctype, depth)
    path = write(tmp_path, encode_png(samples, ctype, depth, filters=ftype))
    rgba, has_alpha = read_png(path)
    assert np.array_equal(rgba, expected_rgba(samples, ctype, depth))
    assert has_alpha == (ctype in (4, 6))


@pytest.fixture(params=["auto", "python", "wavefront", "wavefront-small-bands"])
def strategy(request, monkeypatch) -> dict[str, int]:
    """Force the Average/Paeth strategy; counts calls so the test sees it ran."""
    calls: dict = {"python": 0, "wavefront": 0, "mode": request.param}
    if request.param == "python":
        monkeypatch.setattr(png, "_WAVE_STEP_COST", 1e9)
    elif request.param.startswith("wavefront"):
        monkeypatch.setattr(png, "_PY_BYTE_COST", 1e9)
        if request.param == "wavefront-small-bands":
            monkeypatch.setattr(png, "_WAVE_BAND_BYTES", 1)  # -> 16-row bands
    for key, attr in (("python", "_unfilter_python_rows"), ("wavefront", "_unfilter_wavefront")):
        original = getattr(png, attr)

        def counted(*args, _original=original, _key=key):
            calls[_key] += 1
            return _original(*args)

        monkeypatch.setattr(png, attr, counted)
    return calls


@settings(deadline=None, max_examples=25, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    fmt=st.sampled_from(FORMATS),
    height=st.integers(1, 40),
    width=st.integers(1, 24),
    seed=st.integers(0, 2**32 - 1),
    slow_only=st.booleans(),
)
def test_mixed_row_filters(tmp_path: Path, strategy, fmt, height, width, seed, slow_only) -> None:
    ctype, depth = fmt
    rng = np.random.default_rng(seed)
    samples = random_samples(rng, height, width, ctype, depth)
    choices = [3, 4] if slow_only else [0, 1, 2, 3, 4]
    filters = rng.choice(choices, size=height)
    filters[0] = 4 if slow_only else filters[0]
    path = write(tmp_path, encode_png(samples, ctype, depth, filters=lambda y: int(filters[y])))
    before = dict(strategy)
    rgba, _ = read_png(path)
    assert np.array_equal(rgba, expected_rgba(samples, ctype, depth))
    mode = strategy["mode"]
    if not (filters >= 3).any():
        assert strategy["python"] == before["python"] and strategy["wavefront"] == before["wavefront"]
    elif mode == "python":
        assert strategy["python"] > before["python"] and strategy["wavefront"] == before["wavefront"]
    elif mode.startswith("wavefront"):
        assert strategy["wavefront"] > before["wavefront"] and strategy["python"] == before["python"]
        if mode == "wavefront-small-bands" and height > 16 and (filters >= 3).all():
            assert strategy["wavefront"] - before["wavefront"] >= 2


def test_wavefront_on_pygame_saved_image(tmp_path: Path, monkeypatch) -> None:
    # Real libpng output through the forced wavefront, with several bands.
    monkeypatch.setattr(png, "_PY_BYTE_COST", 1e9)
    monkeypatch.setattr(png, "_WAVE_BAND_BYTES", 200_000)
    image = np.random.default_rng(11).integers(0, 256, (150, 97, 4), dtype=np.uint8)
    path, surf = pygame_save(tmp_path, image)
    assert {3, 4} <= filter_types_in(path)
    assert np.array_equal(read_png(path)[0], surface_rgba(surf))


# ---------------------------------------------------------------------------
# Palette, grey, 16-bit, tRNS, interlace
# ---------------------------------------------------------------------------


@SETTINGS
@given(
    depth=st.sampled_from([1, 2, 4, 8]),
    height=st.integers(1, 12),
    width=st.integers(1, 21),
    seed=st.integers(0, 2**32 - 1),
    with_trns=st.booleans(),
    ftype=st.integers(0, 4),
)
def test_palette_images(tmp_path: Path, depth, height, width, seed, with_trns, ftype) -> None:
    rng = np.random.default_rng(seed)
    n_entries = int(rng.integers(1, (1 << depth) + 1))
    palette = rng.integers(0, 256, (n_entries, 3), dtype=np.uint8)
    indices = rng.integers(0, n_entries, (height, width, 1))
    trns = rng.integers(0, 256, int(rng.integers(0, n_entries + 1)), dtype=np.uint8) if with_trns else None
    path = write(
        tmp_path,
        encode_png(indices, 3, depth, filters=ftype, palette=palette,
                   trns=None if trns is None else trns.tobytes()),
    )
    rgba, has_alpha = read_png(path)
    alpha = np.full(n_entries, 255, np.uint8)
    if trns is not None:
        alpha[: len(trns)] = trns
    table = np.column_stack([palette, alpha])
    assert np.array_equal(rgba, table[indices[..., 0]])
    assert has_alpha == with_trns


@pytest.mark.parametrize("depth", [1, 2, 4, 8])
def test_palette_images_match_pygame(tmp_path: Path, depth: int) -> None:
    rng = np.random.default_rng(depth)
    palette = rng.integers(0, 256, (1 << depth, 3), dtype=np.uint8)
    indices = rng.integers(0, 1 << depth, (9, 19, 1))
    path = write(tmp_path, encode_png(indices, 3, depth, filters=lambda y: y % 5, palette=palette))
    assert np.array_equal(read_png(path)[0], pygame_load_rgba(path))


@pytest.mark.parametrize("depth", [1, 2, 4, 8, 16])
def test_grey_images_scale_to_8_bit(tmp_path: Path, depth: int) -> None:
    rng = np.random.default_rng(depth)
    samples = random_samples(rng, 6, 11, 0, depth)
    samples[0, :2, 0] = [0, (1 << depth) - 1]  # Both extremes present.
    path = write(tmp_path, encode_png(samples, 0, depth, filters=lambda y: y % 5))
    rgba, has_alpha = read_png(path)
    assert not has_alpha
    assert rgba[0, 0, 0] == 0 and rgba[0, 1, 0] == 255
    assert np.array_equal(rgba, expected_rgba(samples, 0, depth))
    assert np.array_equal(rgba, pygame_load_rgba(path))


@pytest.mark.parametrize("depth", [1, 2, 4, 8, 16])
def test_grey_trns_key(tmp_path: Path, depth: int) -> None:
    rng = np.random.default_rng(depth + 50)
    samples = random_samples(rng, 8, 9, 0, depth)
    key = int(samples[0, 0, 0])
    path = write(tmp_path, encode_png(samples, 0, depth, filters=2, trns=struct.pack(">H", key)))
    rgba, has_alpha = read_png(path)
    assert has_alpha
    expected = expected_rgba(samples, 0, depth)
    expected[..., 3] = np.where(samples[..., 0] == key, 0, 255)
    assert np.array_equal(rgba, expected)


@pytest.mark.parametrize("depth", [8, 16])
def test_rgb_trns_key_compares_full_precision(tmp_path: Path, depth: int) -> None:
    rng = np.random.default_rng(depth)
    samples = random_samples(rng, 5, 8, 2, depth)
    key = samples[0, 0].copy()
    samples[1, 1] = key  # A second transparent pixel.
    samples[2, 2] = key
    samples[2, 2, 1] ^= 1  # Differs only in the lowest bit: must stay opaque.
    path = write(tmp_path, encode_png(samples, 2, depth, filters=4, trns=struct.pack(">3H", *key.tolist())))
    rgba, has_alpha = read_png(path)
    assert has_alpha
    transparent = np.all(samples == key, axis=2)
    assert transparent.sum() == 2 and not transparent[2, 2]
    expected = expected_rgba(samples, 2, depth)
    expected[..., 3] = np.where(transparent, 0, 255)
    assert np.array_equal(rgba, expected)


@pytest.mark.parametrize("ctype", [0, 2, 4, 6])
def test_16_bit_takes_high_byte(tmp_path: Path, ctype: int) -> None:
    rng = np.random.default_rng(ctype)
    samples = random_samples(rng, 6, 10, ctype, 16)
    path = write(tmp_path, encode_png(samples, ctype, 16, filters=lambda y: (y + 1) % 5))
    rgba, has_alpha = read_png(path)
    assert np.array_equal(rgba, expected_rgba(samples, ctype, 16))
    assert has_alpha == (ctype in (4, 6))
    assert np.array_equal(rgba, pygame_load_rgba(path))


def test_trns_is_ignored_for_colour_types_with_alpha(tmp_path: Path) -> None:
    samples = random_samples(np.random.default_rng(0), 4, 4, 6, 8)
    path = write(tmp_path, encode_png(samples, 6, 8, trns=bytes(6)))
    rgba, has_alpha = read_png(path)
    assert has_alpha and np.array_equal(rgba, expected_rgba(samples, 6, 8))


@SETTINGS
@given(
    fmt=st.sampled_from(FORMATS + [(3, 2), (3, 8)]),
    height=st.integers(1, 19),
    width=st.integers(1, 19),
    seed=st.integers(0, 2**32 - 1),
)
def test_adam7_interlace(tmp_path: Path, fmt, height, width, seed) -> None:
    ctype, depth = fmt
    rng = np.random.default_rng(seed)
    palette = None
    if ctype == 3:
        palette = rng.integers(0, 256, (1 << depth, 3), dtype=np.uint8)
        samples = rng.integers(0, 1 << depth, (height, width, 1))
        expected = np.column_stack([palette, np.full(1 << depth, 255, np.uint8)])[samples[..., 0]]
    else:
        samples = random_samples(rng, height, width, ctype, depth)
        expected = expected_rgba(samples, ctype, depth)
    filters = rng.integers(0, 5, 64)
    data = encode_png(samples, ctype, depth, filters=lambda y: int(filters[y % 64]), palette=palette, interlace=True)
    rgba, _ = read_png(write(tmp_path, data))
    assert np.array_equal(rgba, expected)


def test_adam7_matches_pygame(tmp_path: Path) -> None:
    samples = random_samples(np.random.default_rng(9), 37, 29, 6, 8)
    path = write(tmp_path, encode_png(samples, 6, 8, filters=lambda y: y % 5, interlace=True))
    assert np.array_equal(read_png(path)[0], pygame_load_rgba(path))
    assert np.array_equal(read_png(path)[0], samples.astype(np.uint8))


def test_split_idat_ancillary_chunks_and_trailing_data(tmp_path: Path) -> None:
    samples = random_samples(np.random.default_rng(2), 9, 7, 6, 8)
    data = encode_png(samples, 6, 8, filters=4, idat_pieces=5, extra_chunks=(chunk(b"tEXt", b"k\x00v"), chunk(b"abCd", b"x")))
    assert [t for _, t in chunks_of(data)].count(b"IDAT") == 5
    rgba, _ = read_png(write(tmp_path, data + b"trailing garbage"))
    assert np.array_equal(rgba, samples.astype(np.uint8))


# ---------------------------------------------------------------------------
# Errors
# ---------------------------------------------------------------------------


def small_png() -> bytes:
    samples = random_samples(np.random.default_rng(4), 5, 6, 6, 8)
    return encode_png(samples, 6, 8, filters=lambda y: y % 5, idat_pieces=2)


def assert_png_error(path: Path, *fragments: str) -> PNGError:
    with pytest.raises(PNGError) as info:
        read_png(path)
    message = str(info.value)
    assert message.startswith(f"{path}: "), message
    for fragment in fragments:
        assert fragment in message, message
    return info.value


def test_png_error_is_value_error() -> None:
    assert issubclass(PNGError, ValueError)


def test_empty_file(tmp_path: Path) -> None:
    assert_png_error(write(tmp_path, b""), "empty")


def test_text_file(tmp_path: Path) -> None:
    path = write(tmp_path, b"this is a text file, not an image\n", "terrain.png")
    error = assert_png_error(path, "not a PNG file (bad signature)")
    assert isinstance(error, ValueError)


def test_missing_file_is_an_os_error(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError):
        read_png(tmp_path / "nope.png")


def test_truncated_at_every_byte(tmp_path: Path) -> None:
    data = small_png()
    path = tmp_path / "cut.png"
    for cut in range(len(data)):
        path.write_bytes(data[:cut])
        with pytest.raises(PNGError) as info:
            read_png(path)
        assert str(info.value).startswith(f"{path}: ")
    # Cut inside a chunk names that chunk.
    idat_pos = next(p for p, t in chunks_of(data) if t == b"IDAT")
    path.write_bytes(data[: idat_pos + 10])
    assert_png_error(path, "truncated chunk IDAT")
    path.write_bytes(data[: chunks_of(data)[-1][0]])  # Everything but IEND.
    assert_png_error(path, "missing IEND")


def test_bad_crc_names_the_chunk(tmp_path: Path) -> None:
    data = small_png()
    for pos, ctype in chunks_of(data):
        corrupt = bytearray(data)
        corrupt[pos + 8] ^= 0x40  # First body byte; the CRC itself for empty IEND.
        assert_png_error(write(tmp_path, bytes(corrupt)), f"CRC mismatch in {ctype.decode()}")


def test_missing_critical_chunks(tmp_path: Path) -> None:
    data = small_png()
    parts = chunks_of(data)
    body = {t: [] for _, t in parts}
    for i, (pos, ctype) in enumerate(parts):
        end = parts[i + 1][0] if i + 1 < len(parts) else len(data)
        body[ctype].append(data[pos:end])
    sig = data[:8]
    ihdr, idat, iend = b"".join(body[b"IHDR"]), b"".join(body[b"IDAT"]), b"".join(body[b"IEND"])
    assert_png_error(write(tmp_path, sig + idat + iend), "missing IHDR")
    assert_png_error(write(tmp_path, sig), "missing IHDR")
    assert_png_error(write(tmp_path, sig + ihdr + iend), "missing IDAT")
    assert_png_error(write(tmp_path, sig + ihdr + idat), "missing IEND")
    assert_png_error(write(tmp_path, sig + ihdr + ihdr + idat + iend), "duplicate IHDR")
    indices = np.zeros((2, 2, 1), np.int64)
    no_plte = encode_png(indices, 3, 8)
    assert_png_error(write(tmp_path, no_plte), "missing PLTE")


def replace_chunk(data: bytes, ctype: bytes, new_body: bytes) -> bytes:
    for pos, t in chunks_of(data):
        if t == ctype:
            length = struct.unpack_from(">I", data, pos)[0]
            return data[:pos] + chunk(ctype, new_body) + data[pos + 12 + length :]
    raise AssertionError(ctype)


@pytest.mark.parametrize(
    "ihdr,fragment",
    [
        ((0, 5, 8, 6, 0, 0, 0), "invalid image size 0x5"),
        ((5, 5, 16, 3, 0, 0, 0), "invalid bit depth 16 for colour type 3"),
        ((5, 5, 4, 2, 0, 0, 0), "invalid bit depth 4 for colour type 2"),
        ((5, 5, 8, 5, 0, 0, 0), "invalid colour type 5"),
        ((5, 5, 8, 6, 1, 0, 0), "compression method"),
        ((5, 5, 8, 6, 0, 1, 0), "filter method"),
        ((5, 5, 8, 6, 0, 0, 2), "interlace method"),
    ],
)
def test_invalid_header(tmp_path: Path, ihdr, fragment) -> None:
    data = replace_chunk(small_png(), b"IHDR", struct.pack(">IIBBBBB", *ihdr))
    assert_png_error(write(tmp_path, data), fragment)


def test_bad_image_data(tmp_path: Path) -> None:
    samples = random_samples(np.random.default_rng(5), 4, 4, 6, 8)
    good_stream = filtered_stream(samples, 8, 0)
    base = encode_png(samples, 6, 8)

    def with_stream(stream: bytes) -> bytes:
        return replace_chunk(base, b"IDAT", stream)

    assert_png_error(write(tmp_path, with_stream(b"\x00garbage that is not zlib")), "corrupt compressed data in IDAT")
    assert_png_error(write(tmp_path, with_stream(zlib.compress(good_stream[:-3]))), "image data too short")
    assert_png_error(write(tmp_path, with_stream(zlib.compress(good_stream)[:-9])), "truncated image data")
    bad_filter = bytes([7]) + good_stream[1:]
    assert_png_error(write(tmp_path, with_stream(zlib.compress(bad_filter))), "invalid filter type 7 on row 0")
    # A forged huge size must fail cleanly, without trying to allocate it.
    huge = replace_chunk(base, b"IHDR", struct.pack(">IIBBBBB", 2**31 - 1, 2**31 - 1, 8, 6, 0, 0, 0))
    assert_png_error(write(tmp_path, huge), "truncated image data")


def test_bad_palette_data(tmp_path: Path) -> None:
    indices = np.array([[[0], [3]]])
    palette = np.zeros((3, 3), np.uint8)
    assert_png_error(write(tmp_path, encode_png(indices, 3, 8, palette=palette)), "palette index 3 out of range")
    ok = np.array([[[0], [1]]])
    data = encode_png(ok, 3, 8, palette=palette, trns=bytes(4))
    assert_png_error(write(tmp_path, data), "tRNS chunk has 4 entries")
    data = encode_png(random_samples(np.random.default_rng(0), 2, 2, 0, 8), 0, 8, palette=palette)
    assert_png_error(write(tmp_path, data), "PLTE chunk not allowed")
    data = encode_png(random_samples(np.random.default_rng(0), 2, 2, 2, 8), 2, 8, trns=bytes(2))
    assert_png_error(write(tmp_path, data), "invalid tRNS chunk length 2")


def test_unknown_critical_chunk(tmp_path: Path) -> None:
    samples = random_samples(np.random.default_rng(0), 2, 2, 6, 8)
    data = encode_png(samples, 6, 8, extra_chunks=(chunk(b"ZZZZ", b""),))
    assert_png_error(write(tmp_path, data), "unsupported critical chunk ZZZZ")


@settings(deadline=None, max_examples=150, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data(), fix_crc=st.booleans())
def test_corruption_only_ever_raises_png_error(tmp_path: Path, data, fix_crc: bool) -> None:
    original = bytearray(small_png())
    flips = data.draw(st.lists(st.tuples(st.integers(8, len(original) - 1), st.integers(1, 255)), min_size=1, max_size=4))
    for pos, xor in flips:
        original[pos] ^= xor
    corrupt = bytes(original)
    if fix_crc:
        # Recompute CRCs where the layout still parses, so the damage reaches
        # IHDR / zlib / filter / palette handling instead of the CRC check.
        out, pos = bytearray(corrupt[:8]), 8
        while pos + 12 <= len(corrupt):
            length = struct.unpack_from(">I", corrupt, pos)[0]
            if pos + 12 + length > len(corrupt):
                break
            ctype, body = corrupt[pos + 4 : pos + 8], corrupt[pos + 8 : pos + 8 + length]
            out += chunk(ctype, body)
            pos += 12 + length
        corrupt = bytes(out + corrupt[pos:])
    path = write(tmp_path, corrupt)
    try:
        rgba, _ = read_png(path)
    except PNGError as error:
        assert str(error).startswith(f"{path}: ")
    else:
        assert rgba.dtype == np.uint8 and rgba.ndim == 3 and rgba.shape[2] == 4


# ---------------------------------------------------------------------------
# write_png validation and atomicity
# ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "bad",
    [
        np.zeros((4, 4, 4), np.float64),
        np.zeros((4, 4, 4), np.uint16),
        np.zeros((4, 4, 4), bool),
        np.zeros((4, 4), np.uint8),
        np.zeros((4, 4, 2), np.uint8),
        np.zeros((4, 4, 5), np.uint8),
        np.zeros((2, 4, 4, 4), np.uint8),
        np.zeros((0, 4, 4), np.uint8),
        np.zeros((4, 0, 3), np.uint8),
        [[[0, 0, 0, 0]]],
    ],
)
def test_write_rejects_bad_arrays(tmp_path: Path, bad) -> None:
    path = tmp_path / "bad.png"
    with pytest.raises(ValueError) as info:
        write_png(path, bad)
    message = str(info.value)
    assert message.startswith("rgba:")
    assert "(h, w, 4)" in message or "1x1" in message
    assert not path.exists()
    assert list(tmp_path.iterdir()) == []


def test_write_replaces_atomically_via_same_directory(tmp_path: Path, monkeypatch) -> None:
    dest = tmp_path / "t.png"
    dest.write_bytes(b"old")
    seen = []
    real_replace = os.replace

    def spy(src, dst):
        seen.append((src, dst, Path(src).read_bytes()[:8]))
        assert dest.read_bytes() == b"old"  # Destination untouched until the rename.
        real_replace(src, dst)

    monkeypatch.setattr(os, "replace", spy)
    image = np.random.default_rng(0).integers(0, 256, (3, 3, 4), dtype=np.uint8)
    write_png(dest, image)
    assert len(seen) == 1
    src, dst, head = seen[0]
    assert Path(src).parent == tmp_path and Path(dst) == dest and Path(src) != dest
    assert head == b"\x89PNG\r\n\x1a\n"
    assert np.array_equal(read_png(dest)[0], image)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.png"]


def test_failed_write_keeps_old_file_and_leaves_no_temp(tmp_path: Path, monkeypatch) -> None:
    dest = tmp_path / "t.png"
    dest.write_bytes(b"old")

    def failing_replace(src, dst):
        raise OSError("disk on fire")

    monkeypatch.setattr(os, "replace", failing_replace)
    with pytest.raises(OSError, match="disk on fire"):
        write_png(dest, np.zeros((2, 2, 3), np.uint8))
    assert dest.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.png"]


def test_written_file_permissions_follow_umask(tmp_path: Path) -> None:
    if os.name != "posix":
        pytest.skip("POSIX permissions")
    old = os.umask(0o022)
    try:
        write_png(tmp_path / "m.png", np.zeros((1, 1, 4), np.uint8))
    finally:
        os.umask(old)
    assert (tmp_path / "m.png").stat().st_mode & 0o777 == 0o644


def test_engine_png_does_not_import_pygame(tmp_path: Path) -> None:
    # Fresh interpreter, module loaded straight from its file, then use it.
    import subprocess
    import sys

    script = (
        "import importlib.util, sys\n"
        f"spec = importlib.util.spec_from_file_location('png_under_test', {png.__file__!r})\n"
        "m = importlib.util.module_from_spec(spec); spec.loader.exec_module(m)\n"
        "import numpy as np\n"
        f"m.write_png({str(tmp_path / 'x.png')!r}, np.zeros((2, 3, 4), np.uint8))\n"
        f"assert m.read_png({str(tmp_path / 'x.png')!r})[0].shape == (2, 3, 4)\n"
        "print(sorted(n for n in sys.modules if n.split('.')[0] in ('pygame', 'PIL')))\n"
    )
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "[]"
