"""Procedural world generation for destructible pixel terrain.

This module owns turning ``(width, height, seed, WorldParams)`` into a fresh
``(height, width)`` ``uint8`` grid of material ids, plus the value-noise
helper it is built on.  It knows nothing about rendering, physics or how the
materials behave; it only decides which material starts where.

Coordinates: ``world[y, x]`` with ``y`` growing downward (row 0 is the top of
the sky, the last row is the bottom of the world).

Layering, top to bottom:

* AIR sky above a hilly surface (1D fractal noise).
* DIRT near the surface, with blobby SAND pockets inside it.
* ROCK below a wavy boundary ``rock_depth`` of the world height under the
  surface.
* AIR caves carved out of the ground (2D fractal noise, thresholded).
* A few indestructible METAL slabs buried underground.
* A solid ROCK floor band in the bottom rows.

Guarantees (for every size from 1x1 upward, every seed and valid params):

* Deterministic: identical inputs give identical arrays.  Each feature draws
  from its own child stream of ``numpy.random.default_rng(seed)``, so e.g.
  changing ``metal_slabs`` does not move the caves.
* Every cell is one of AIR, DIRT, SAND, ROCK, METAL.
* The bottom ``floor_rows(height)`` rows (at least one) are entirely ROCK, so
  no cave opens through the bottom of the world.
* Caves never break the surface: in every column the first
  ``cave_skin(height)`` (at least 2) cells of ground are never cave, so the
  topmost solid cell of a column always has a solid cell under it (if the
  world has a row under it).
* ``cave_density == 0``: there is no air below ground at all; every column is
  air from the top down to its first solid cell and solid from there down.
* ``cave_density > 0``: caves are carved so that roughly ``cave_density`` of
  the ground cells become air (estimated on a subsample, capped by the room
  available between the skin and the floor band).
* Metal slabs are axis-aligned rectangles (40-120 x 4-8 px in worlds of at
  least 480 x 128; proportionally smaller in small worlds) that never touch
  one another (at least one non-metal cell between any two, including
  diagonally) and lie entirely below the surface (at least
  ``cave_skin(height) + 2`` rows under the lowest surface point of their
  span) and above the floor band.  They go into solid ground where possible
  and only overwrite cave air when no buried spot was found.  Slabs only
  ever replace cells: all non-METAL cells are the same as with
  ``metal_slabs=0``.  At most ``metal_slabs`` are placed; slabs that don't
  fit after a bounded number of random tries (tiny worlds, absurd counts)
  are skipped.
* The surface (first ground row) of column ``x`` lies within
  ``(surface +/- hill_amplitude) * height`` (clipped to the world); the
  highest peak and deepest valley reach those bounds exactly.

Cost: everything is vectorised numpy; 2D noise is evaluated on a coarse grid
(about a quarter of the finest octave's lattice spacing) and upsampled, so
runtime is dominated by a few full-size float32 passes (~0.2 s for
4096x1024, ~2-3 s for 8192x4096 on a small machine).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from pixel_terrain.engine.limits import integer, number_in, positive

__all__ = [
    "AIR",
    "DIRT",
    "SAND",
    "ROCK",
    "METAL",
    "MATERIAL_IDS",
    "WorldParams",
    "generate_world",
    "value_noise",
    "floor_rows",
    "cave_skin",
]

# Material ids.  engine.world.materials will re-export these with the same values.
from pixel_terrain.engine.world.materials import AIR, DIRT, METAL, ROCK, SAND  # noqa: E402  (re-exported)
MATERIAL_IDS: tuple[int, ...] = (AIR, DIRT, SAND, ROCK, METAL)

# Threshold estimation on a strided subsample: exact quantiles of tens of
# millions of cells would dominate the runtime and the fields are smooth, so a
# ~250k-sample estimate is indistinguishable in the result.
_QUANTILE_SAMPLES = 250_000

# Tunnels: ridge values within _TUNNEL_WIDTH of the crest get up to
# _TUNNEL_BOOST added to the blob field, enough to push them over the cave
# threshold through most of the ground.
_TUNNEL_WIDTH = 0.12
_TUNNEL_BOOST = 0.25

# Lattice cells per axis before the noise lattice wraps around (see
# _fbm_points); 1024 cells is >= 20k px even for the finest default octave.
_LATTICE_PERIOD = 1024

# Metal slab sizes (px) for a big enough world; shrunk for small worlds.
_SLAB_W = (40, 120)
_SLAB_H = (4, 8)
# Candidate draws per requested slab before giving up on it.
_SLAB_TRIES = 16


# --------------------------------------------------------------------------
# validation helpers
# --------------------------------------------------------------------------


# --------------------------------------------------------------------------
# parameters
# --------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class WorldParams:
    """Knobs for :func:`generate_world`.  Validated on construction.

    ``surface`` is the centre of the hill range: the highest peak is
    ``hill_amplitude`` above it and the deepest valley ``hill_amplitude``
    below it (as fractions of the world height).
    """

    surface: float = 0.45  # mean height of the ground surface, as a fraction of world height from the top
    hill_amplitude: float = 0.12  # hill height as a fraction of world height (surface varies by up to +/- this)
    hill_wavelength: float = 600.0  # px, dominant wavelength of hills
    cave_density: float = 0.18  # fraction (0..0.6) of underground volume that is cave (air)
    cave_scale: float = 90.0  # px, typical cave size
    rock_depth: float = 0.25  # fraction of world height below the surface where rock layers begin
    sand_pockets: float = 0.08  # fraction (0..1) of dirt turned into sand pockets
    metal_slabs: int = 3  # number of indestructible metal slabs (small horizontal plates) buried in the world

    def __post_init__(self) -> None:
        # Checked, not converted: the fields keep the values given.
        number_in("surface", self.surface, 0.0, 1.0)
        number_in("hill_amplitude", self.hill_amplitude, 0.0, 1.0)
        positive("hill_wavelength", self.hill_wavelength)
        number_in("cave_density", self.cave_density, 0.0, 0.6)
        positive("cave_scale", self.cave_scale)
        number_in("rock_depth", self.rock_depth, 0.0, 1.0)
        number_in("sand_pockets", self.sand_pockets, 0.0, 1.0)
        integer("metal_slabs", self.metal_slabs, 0)


def floor_rows(height: int) -> int:
    """Rows of solid ROCK at the bottom of a world of this height (1..4)."""
    return max(1, min(4, height // 8))


def cave_skin(height: int) -> int:
    """Cells of ground under the surface that caves may never reach (>= 2)."""
    return max(2, height // 64)


# --------------------------------------------------------------------------
# noise
# --------------------------------------------------------------------------


def _smoothstep(t: np.ndarray) -> np.ndarray:
    """3t^2 - 2t^3, computed in place (callers pass a temporary)."""
    sq = t * t
    t *= -2.0
    t += 3.0
    t *= sq
    return t


def _lattice(n: int, scale: float, rng: np.random.Generator,
             dtype: type[np.floating[Any]]) -> tuple[np.ndarray, np.ndarray, int]:
    """Lattice cell index and smoothstep weight for ``n`` samples at ``scale`` px per cell."""
    # A random phase keeps octaves from sharing lattice lines, which would
    # otherwise stack into visible grid-aligned seams.
    pos = np.arange(n, dtype=np.float64) / scale + rng.random()
    idx = np.floor(pos).astype(np.intp)
    frac = _smoothstep(pos - idx).astype(dtype)
    return idx, frac, int(idx[-1]) + 2


def _octaves(scale: float, octaves: int) -> list[tuple[float, float]]:
    # Scale below 1 px only costs memory: it is already per-pixel white noise.
    return [(max(scale / 2.0**k, 1.0), 0.5**k) for k in range(octaves)]


def _fbm_points(
    x: np.ndarray,
    y: np.ndarray,
    scale: float,
    rng: np.random.Generator,
    octaves: int,
    dtype: type[np.floating[Any]] = np.float64,
) -> np.ndarray:
    """Fractal value noise at arbitrary points ``(x, y)`` (px), in [0, 1]."""
    out = np.zeros(np.broadcast_shapes(x.shape, y.shape), dtype=dtype)
    layers = _octaves(scale, octaves)
    total = sum(amp for _, amp in layers)
    for s, amp in layers:
        # A random rotation per octave hides the lattice axes that make plain
        # value noise look blocky; the random phase keeps octaves from sharing
        # lattice lines.
        theta = rng.random() * (2.0 * math.pi)
        c = dtype(math.cos(theta) / s)
        sn = dtype(math.sin(theta) / s)
        u = x * c - y * sn
        v = x * sn + y * c
        u -= u.min() - dtype(rng.random())
        v -= v.min() - dtype(rng.random())
        iu = u.astype(np.intp)  # u, v >= 0, so truncation is floor
        iv = v.astype(np.intp)
        fu = _smoothstep(u - iu)
        fv = _smoothstep(v - iv)
        # The rotated domain's bounding box grows with the square of the
        # world's long side, so past _LATTICE_PERIOD cells an axis wraps
        # around (classic tiled value noise); per-octave rotations and phases
        # keep the repeats from lining up.
        gu = min(int(iu.max()) + 2, _LATTICE_PERIOD)
        gv = min(int(iv.max()) + 2, _LATTICE_PERIOD)
        iu1 = iu + 1
        iv1 = iv + 1
        if gu == _LATTICE_PERIOD:
            iu %= gu
            iu1 %= gu
        if gv == _LATTICE_PERIOD:
            iv %= gv
            iv1 %= gv
        grid = rng.random(gv * gu).astype(dtype) * dtype(amp / total)
        iv *= gu
        iv1 *= gu
        g0 = grid[iv + iu]
        g1 = grid[iv + iu1]
        top = g0 + (g1 - g0) * fu
        g0 = grid[iv1 + iu]
        g1 = grid[iv1 + iu1]
        bot = g0 + (g1 - g0) * fu
        out += top + (bot - top) * fv
    return out


def _coarse_step(scale: float, octaves: int) -> int:
    # The finest octave has features of ~scale/2**(octaves-1) px; sampling
    # that at ~4 points per lattice cell and upsampling bilinearly is visually
    # identical to per-pixel evaluation and far cheaper for big worlds.
    finest = scale / 2.0 ** (octaves - 1)
    return max(1, int(finest / 4.0))


def _clamp_step(step: int, width: int, height: int) -> int:
    # A step beyond the world's size samples nothing new but would make the
    # upsampling buffer (up to one step past the edge) huge.
    return max(1, min(step, max(width, height)))


def _coarse_points(width: int, height: int, step: int, dtype: type[np.floating[Any]]) -> tuple[np.ndarray, np.ndarray]:
    """Sample coordinates every ``step`` px, one past the far edge on each axis."""
    cw = (width - 1) // step + 2
    ch = (height - 1) // step + 2
    x = (np.arange(cw, dtype=dtype) * dtype(step))[None, :]
    y = (np.arange(ch, dtype=dtype) * dtype(step))[:, None]
    return x, y


def _upsample(coarse: np.ndarray, step: int, width: int, height: int, dtype: type[np.floating[Any]]) -> np.ndarray:
    """Bilinear upsampling of samples taken every ``step`` px to full size."""
    c = coarse.astype(dtype, copy=False)
    if step == 1:
        return np.ascontiguousarray(c[:height, :width])
    # Pixel i*step + j lies between samples i and i+1 at weight j/step, so
    # both passes are pure broadcasting over a (cells, step) split of the
    # axis: no fancy-index gathers, which are several times slower here.
    frac = np.arange(step, dtype=dtype) / dtype(step)
    ch, cw = c.shape
    rows = c[:, :-1, None] + (c[:, 1:] - c[:, :-1])[:, :, None] * frac
    rows = rows.reshape(ch, (cw - 1) * step)[:, :width]
    out = np.empty((ch - 1, step, width), dtype=dtype)
    np.multiply((rows[1:] - rows[:-1])[:, None, :], frac[None, :, None], out=out)
    out += rows[:-1, None, :]
    return out.reshape((ch - 1) * step, width)[:height]


def _noise_2d(
    width: int,
    height: int,
    scale: float,
    rng: np.random.Generator,
    octaves: int,
    dtype: type[np.floating[Any]],
) -> np.ndarray:
    step = _clamp_step(_coarse_step(scale, octaves), width, height)
    x, y = _coarse_points(width, height, step, dtype)
    coarse = _fbm_points(x, y, scale, rng, octaves, dtype)
    return _upsample(coarse, step, width, height, dtype)


def _noise_1d(n: int, scale: float, rng: np.random.Generator, octaves: int) -> np.ndarray:
    out = np.zeros(n, dtype=np.float64)
    layers = _octaves(scale, octaves)
    total = sum(amp for _, amp in layers)
    for s, amp in layers:
        ix, fx, gn = _lattice(n, s, rng, np.float64)
        grid = rng.random(gn)
        out += (grid[ix] + (grid[ix + 1] - grid[ix]) * fx) * (amp / total)
    return out


def value_noise(
    width: int,
    height: int,
    scale: float,
    rng: np.random.Generator,
    octaves: int = 3,
) -> np.ndarray:
    """Fractal value noise, ``(height, width)`` float64 in ``[0, 1]``.

    Octave ``k`` is a randomly rotated and shifted lattice of uniform [0, 1)
    values with ``scale / 2**k`` px between lattice points (never below
    1 px), smoothstep-interpolated, weighted ``0.5**k``.  The octave sum is
    evaluated every ``~scale / 2**(octaves-1) / 4`` px and bilinearly
    upsampled.  Every step is a convex combination, so the result stays in
    [0, 1]; it clusters around 0.5, so threshold by quantile rather than by
    absolute value.
    """
    width = integer("width", width, 1)
    height = integer("height", height, 1)
    positive("scale", scale)
    integer("octaves", octaves, 1)
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    out = _noise_2d(width, height, float(scale), rng, int(octaves), np.float64)
    return np.clip(out, 0.0, 1.0, out=out)


# --------------------------------------------------------------------------
# world generation
# --------------------------------------------------------------------------


def _subsample(a: np.ndarray) -> np.ndarray:
    step = max(1, int(math.sqrt(a.size / _QUANTILE_SAMPLES)))
    return a[::step, ::step]


def _top_threshold(sample: np.ndarray, fraction: float) -> float:
    """Threshold ``t`` such that about ``fraction`` of ``sample`` is ``> t``."""
    flat = sample.ravel()
    if fraction <= 0.0 or flat.size == 0:
        return math.inf
    if fraction >= 1.0:
        return -math.inf
    k = min(flat.size - 1, max(0, int(round((1.0 - fraction) * flat.size))))
    return float(np.partition(flat, k)[k])


def _place_slabs(
    world: np.ndarray,
    surface_y: np.ndarray,
    count: int,
    floor: int,
    margin: int,
    rng: np.random.Generator,
) -> None:
    height, width = world.shape
    w_lo = max(1, min(_SLAB_W[0], width // 8))
    w_hi = max(w_lo, min(_SLAB_W[1], width // 4))
    h_lo = max(1, min(_SLAB_H[0], height // 32))
    h_hi = max(h_lo, min(_SLAB_H[1], height // 16))
    bottom = height - floor  # first row of the floor band
    # Deepest surface cell that a slab spanning [x0, x1) must stay below.
    surface_row = np.ceil(surface_y).astype(np.int64)
    # A slab plus a 1-cell ring may not overlap another one: they never touch.
    taken = np.zeros((height, width), dtype=bool)
    # More slabs than could ever fit is a request for "as many as fit"; cap
    # the candidate batch so a huge count can't allocate a huge batch.
    max_fit = (width * height) // ((w_lo + 1) * (h_lo + 1)) + 1
    tries = min(count, max_fit) * _SLAB_TRIES
    # Draw all candidates up front: one batch of rng calls regardless of which
    # ones get accepted, so the stream stays simple to reason about.
    sw = rng.integers(w_lo, w_hi + 1, size=tries)
    sh = rng.integers(h_lo, h_hi + 1, size=tries)
    ux = rng.random(tries)
    uy = rng.random(tries)
    boxes: list[tuple[int, int, int, int]] = []
    for i in range(tries):
        w = int(sw[i])
        h = min(int(sh[i]), w)  # plates stay horizontal even in tiny worlds
        if w > width:
            continue
        x0 = int(ux[i] * (width - w + 1))
        y_min = int(surface_row[x0 : x0 + w].max()) + margin
        y_max = bottom - h
        if y_min <= y_max:
            boxes.append((x0, y_min + int(uy[i] * (y_max - y_min + 1)), w, h))
    placed = 0
    used = [False] * len(boxes)
    # First pass: only spots fully inside solid ground, so slabs are buried
    # rather than floating in caves.  Second pass: anywhere below the surface,
    # so a very cavey world still gets its slabs.
    for buried_only in (True, False):
        for i, (x0, y0, w, h) in enumerate(boxes):
            if placed == count:
                return
            if used[i]:
                continue
            if taken[max(0, y0 - 1) : y0 + h + 1, max(0, x0 - 1) : x0 + w + 1].any():
                continue
            if buried_only and not world[y0 : y0 + h, x0 : x0 + w].all():
                continue
            used[i] = True
            taken[y0 : y0 + h, x0 : x0 + w] = True
            world[y0 : y0 + h, x0 : x0 + w] = METAL
            placed += 1


def generate_world(
    width: int,
    height: int,
    seed: int = 0,
    params: WorldParams = WorldParams(),
) -> np.ndarray:
    """(height, width) uint8 material ids: hills, caves, rock layers, sand pockets, metal slabs.

    ``seed`` must be a non-negative int (what ``numpy.random.default_rng``
    accepts).  See the module docstring for the exact guarantees.
    """
    width = integer("width", width, 1)
    height = integer("height", height, 1)
    integer("seed", seed, 0)
    if not isinstance(params, WorldParams):
        raise ValueError(f"params must be a WorldParams, got {type(params).__name__}")
    p = params
    f32 = np.float32

    # Independent streams per feature: tweaking one knob must not reshuffle
    # the others (e.g. adding slabs should not move the caves).
    hill_rng, rock_rng, cave_rng, slab_rng = np.random.default_rng(int(seed)).spawn(4)

    floor = floor_rows(height)
    skin = cave_skin(height)

    # --- surface: 1D fractal noise, mapped to surface +/- amplitude --------
    hills = _noise_1d(width, float(p.hill_wavelength), hill_rng, octaves=7)
    # Fractal sums bunch up around 0.5 and a world spans only a few hill
    # wavelengths, so stretch to the full [-1, 1]: the highest peak sits
    # exactly hill_amplitude above the mean surface, the deepest valley below.
    span = float(hills.max() - hills.min())
    hills = (hills - hills.min()) * (2.0 / span) - 1.0 if span > 1e-12 else np.zeros(width)
    surface_y = height * (p.surface - p.hill_amplitude * hills)
    surface_y = np.clip(surface_y, 0.0, float(height))

    # Cell centres: row y covers [y, y+1), so it is ground if y+0.5 >= surface.
    rows = np.arange(height, dtype=f32)[:, None] + f32(0.5)
    depth = rows - surface_y.astype(f32)[None, :]  # px below the surface, negative in the sky
    ground = depth >= 0

    world = np.where(ground, np.uint8(DIRT), np.uint8(AIR))

    # --- rock layers: wavy boundary following the surface ------------------
    wave = _noise_1d(width, max(float(p.hill_wavelength) * 0.5, 1.0), rock_rng, octaves=4)
    rock_top = surface_y + p.rock_depth * height + (wave - 0.5) * (0.12 * height)
    rock_top = np.maximum(rock_top, surface_y).astype(f32)
    # One "soil" field does double duty: it roughens the dirt/rock boundary
    # into a ragged edge and its peaks become the sand pockets.  Sharing it
    # saves a full-size noise field, and sand collecting where the rock dips
    # away looks natural.
    soil_scale = max(float(p.cave_scale) * 0.6, 1.0)
    soil = _noise_2d(width, height, soil_scale, rock_rng, 3, f32)
    # Capped by the world height so huge cave scales can't scramble the layers.
    rough = f32(max(1.0, min(0.35 * soil_scale, 0.05 * height)))
    boundary = soil - f32(0.5)
    boundary *= rough
    boundary += rows
    rock = boundary >= rock_top[None, :]
    del boundary
    rock &= ground
    world[rock] = ROCK

    # --- sand pockets in the dirt ------------------------------------------
    dirt = ground & ~rock
    del rock
    if p.sand_pockets >= 1.0:
        world[dirt] = SAND  # "all of the dirt" is exact, not an estimate
    elif p.sand_pockets > 0:
        sample = _subsample(soil)[_subsample(dirt)]
        t = _top_threshold(sample, float(p.sand_pockets))
        dirt &= soil > t
        world[dirt] = SAND
    del dirt, soil

    # --- caves ---------------------------------------------------------------
    n_ground = int(np.count_nonzero(ground))
    if p.cave_density > 0 and n_ground:
        scale = float(p.cave_scale)
        step = _clamp_step(_coarse_step(scale, 3), width, height)
        x, y = _coarse_points(width, height, step, f32)
        # Domain warping bends blobs and tunnels into winding, organic shapes;
        # one displacement field, applied at two strengths, serves both.
        dx = _fbm_points(x, y, scale * 1.5, cave_rng, 2, f32) - f32(0.5)
        dy = _fbm_points(x, y, scale * 1.5, cave_rng, 2, f32) - f32(0.5)
        blob_warp = f32(1.2 * scale)
        blobs = _fbm_points(x + dx * blob_warp, y + dy * blob_warp, scale, cave_rng, 3, f32)
        # Ridged noise (high along the 0.5 contour of a larger field) adds
        # winding tunnels.  It is added to the blobs rather than OR-ed in, so
        # a single threshold still controls the total cave volume.
        tunnel_warp = f32(4.0 * scale)
        ridge = _fbm_points(x + dx * tunnel_warp, y + dy * tunnel_warp, scale * 2.5, cave_rng, 2, f32)
        del dx, dy
        crest = np.clip((_TUNNEL_WIDTH - np.abs(2.0 * ridge - 1.0)) / _TUNNEL_WIDTH, 0.0, 1.0)
        # Parabolic crest profile: round-walled tunnels instead of jagged
        # streaks where the boost only just reaches the threshold.
        blobs += f32(_TUNNEL_BOOST) * (1.0 - (1.0 - crest) ** 2)
        del ridge, crest
        cave = _upsample(blobs, step, width, height, f32)
        del blobs
        # Fade caves in below the skin and out above the floor band: they
        # rarely come close to the surface and never sit flat on the floor.
        # Both fades are exactly 0 where caves are forbidden (sky, skin,
        # floor band), and the threshold below is >= 0, so no mask is needed.
        fade = depth  # depth is not needed after this: reuse its buffer
        fade -= f32(skin)
        fade *= f32(1.0 / max(scale * 0.75, 1.0))
        np.clip(fade, 0.0, 1.0, out=fade)
        cave *= fade
        bottom_ramp = max(min(scale * 0.5, 0.1 * height), 1.0)
        cave *= np.clip(((height - floor) - rows) / f32(bottom_ramp), 0.0, 1.0)
        frac = p.cave_density * n_ground / cave.size
        t = max(_top_threshold(_subsample(cave), frac), 0.0)
        world[cave > t] = AIR
        del cave, fade
    del depth, ground

    # --- metal slabs ---------------------------------------------------------
    if p.metal_slabs > 0:
        _place_slabs(world, surface_y, int(p.metal_slabs), floor, skin + 2, slab_rng)

    # --- floor band ----------------------------------------------------------
    world[height - floor :] = ROCK
    return world
