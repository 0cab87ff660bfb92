"""Drawing a Sandbox with pygame: camera, terrain, moving pixels, game objects, HUD.

One of the two pygame modules (with :mod:`systems.input`); the simulation core
never imports it.

* :class:`Camera` -- an integer top-left ``(x, y)`` into the world, ``follow``
  centres it on a point clamped to the world (a world smaller than the view on an
  axis is centred on that axis), ``world_to_screen`` / ``screen_to_world``.
* :class:`Renderer` -- owns a persistent world-sized uint32 buffer packed B,G,R,A
  (the layout of ``Terrain.colour``) and a pygame surface that *shares memory* with
  it (``pygame.image.frombuffer(..., "BGRA")``).  The first draw copies the whole
  colour array; afterwards only the 64x64 tiles flagged in ``terrain.dirty_tiles``
  are copied (a plain numpy slice copy per run of adjacent tiles) and their flags
  are cleared.  A different terrain object, or a different size, means a full copy.
  ``tiles_uploaded_last_frame`` / ``tiles_uploaded_total`` count tiles.

Each frame, in order: a vertical sky gradient (precomputed per view size); the
*backdrop*: three stylised ranges of distant hills (flat hazy silhouettes, lighter
with distance) generated from fixed sine harmonics, independent of the playable
terrain so nothing behind it ever reads as terrain, periodic in
``BACKDROP_PERIOD`` px so they tile without a seam, scrolling at 0.15, 0.3 and
0.5 of the camera (``parallax=False`` leaves the plain gradient); below the
world's bottom (a world shorter than the view, centred) a dark bedrock band; the
visible part of the terrain surface (air has alpha 0); moving pixels, written by
one fancy-indexed assignment into a view-sized uint32 overlay (mass > 1 as 2x2;
only what was drawn last frame is cleared: the compiled splat's band of rows with one
fill, other marks cell by cell) blitted once; the normals overlay
(``show_normals``) into the same overlay; players (box rectangles and an aim
line) and bullets (small bright squares); the HUD lines on a translucent dark
backdrop, so they read over any map.  ``render_ms`` is the wall time of the last
:meth:`Renderer.draw`.

The renderer consumes ``terrain.dirty_tiles``: one renderer per terrain.
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING
from collections.abc import Callable, Iterable, Sequence

import numpy as np
import pygame

from pixel_terrain.components import Bullet, Intent, Player, Position
from pixel_terrain.engine.limits import MAX_WORLD_SIDE, finite, integer
from pixel_terrain.engine.world.terrain import TILE_SIZE, Terrain
from pixel_terrain.systems.game import footprint, entities_with, player_box

if TYPE_CHECKING:
    from pixel_terrain.engine.sandbox import Sandbox

# Colours packed B,G,R,A as uint32 (0xAARRGGBB), like Terrain.colour.
SKY_COLOUR = 0xFF1E1E30          # top of the sky gradient (dark blue night sky)
SKY_HORIZON = 0xFF4A5878         # bottom of the sky gradient
PLAYER_COLOUR = (90, 220, 255)
PLAYER_OUTLINE = (10, 40, 60)
AIM_COLOUR = (255, 90, 90)
BULLET_COLOUR = (255, 255, 160)
NORMAL_COLOUR = 0xFFF8F8F8       # normal lines
NORMAL_BASE_COLOUR = 0xFFFF3030  # the surface cell a normal starts at
HUD_COLOUR = (240, 240, 240)
HUD_SHADOW = (0, 0, 0)

BEDROCK_COLOUR = (24, 20, 22)    # below the world's bottom edge
HUD_BACKDROP = (0, 0, 0, 150)    # RGBA behind the HUD text
HUD_PADDING = 5                  # px around the HUD text block

# The backdrop: (scroll factor, horizon as a fraction of the view height, hill height
# as a fraction of the view height, RGB), far to near.  Colours sit between the sky's
# horizon and its top: hazy, flat, darker than any terrain palette is light.
BACKDROP_LAYERS = ((0.15, 0.52, 0.16, (62, 74, 104)),
                   (0.30, 0.64, 0.14, (50, 59, 86)),
                   (0.50, 0.76, 0.12, (39, 46, 68)))
BACKDROP_PERIOD = 1536   # px: each range repeats exactly (integer harmonics), so it tiles seamlessly
BACKDROP_HARMONICS = ((1, 0.50, 0.3), (3, 0.28, 1.7), (7, 0.14, 4.1), (13, 0.08, 2.2))  # (k, weight, phase)
NORMAL_SPACING = 12      # one normal per NORMAL_SPACING² block of the world (at most); a multiple of 4
NORMAL_LENGTH = 8        # px
AIM_LENGTH = 24          # px
BULLET_SIZE = 3          # px
_OPAQUE = np.uint32(0xFF000000)


def _check_side(name: str, value: object) -> int:
    return integer(name, value, 1, MAX_WORLD_SIDE)


def _rgb(packed: int) -> tuple[int, int, int]:
    return (packed >> 16) & 255, (packed >> 8) & 255, packed & 255


# ------------------------------------------------------------------ camera
class Camera:
    """Integer top-left ``(x, y)`` of a ``view_width`` × ``view_height`` view of the world."""

    def __init__(self, view_width: int, view_height: int, world_width: int, world_height: int) -> None:
        self.view_width = _check_side("view_width", view_width)
        self.view_height = _check_side("view_height", view_height)
        self.world_width = _check_side("world_width", world_width)
        self.world_height = _check_side("world_height", world_height)
        self.x = 0
        self.y = 0
        self.clamp()

    @staticmethod
    def _axis(centre: float, view: int, world: int) -> int:
        if world <= view:
            return -((view - world) // 2)  # centre the world in the view
        return min(max(math.floor(centre - view / 2), 0), world - view)

    def follow(self, x: float, y: float) -> None:
        """Centre the view on world point ``(x, y)``, clamped to the world."""
        centre_x, centre_y = finite("x", x), finite("y", y)
        self.x = self._axis(centre_x, self.view_width, self.world_width)
        self.y = self._axis(centre_y, self.view_height, self.world_height)

    def clamp(self) -> None:
        """Pull the current ``(x, y)`` back inside the world (or centre a small world)."""
        self.x = self._axis(self.x + self.view_width / 2, self.view_width, self.world_width)
        self.y = self._axis(self.y + self.view_height / 2, self.view_height, self.world_height)

    def set_world(self, world_width: int, world_height: int) -> None:
        """New world size (after loading another world); re-clamps."""
        self.world_width = _check_side("world_width", world_width)
        self.world_height = _check_side("world_height", world_height)
        self.clamp()

    def world_to_screen(self, x, y):
        """Screen position of world ``(x, y)`` (scalars or numpy arrays)."""
        return x - self.x, y - self.y

    def screen_to_world(self, sx, sy):
        """World position under screen ``(sx, sy)``; the exact inverse of :meth:`world_to_screen`."""
        return sx + self.x, sy + self.y

    @property
    def rect(self) -> tuple[int, int, int, int]:
        """(x, y, width, height) of the view in world coordinates."""
        return self.x, self.y, self.view_width, self.view_height

    def __repr__(self) -> str:
        return (f"Camera(x={self.x}, y={self.y}, view={self.view_width}x{self.view_height}, "
                f"world={self.world_width}x{self.world_height})")


# --------------------------------------------------------------------- HUD
_fonts: dict[int, pygame.font.Font] = {}
_text_cache: dict[tuple[str, int, tuple[int, int, int]], pygame.Surface] = {}


def _font(size: int) -> pygame.font.Font:
    if not pygame.font.get_init():
        # Fonts made before a pygame.quit() are dead; start the cache afresh.
        _fonts.clear()
        pygame.font.init()
    font = _fonts.get(size)
    if font is None:
        font = _fonts[size] = pygame.font.Font(None, size)
    return font


def _text(line: str, size: int, colour: tuple[int, int, int]) -> pygame.Surface:
    key = (line, size, colour)
    image = _text_cache.get(key)
    if image is None:
        if len(_text_cache) > 256:
            _text_cache.clear()
        try:
            image = _font(size).render(line, True, colour)
        except pygame.error:
            # pygame.quit() + pygame.init() leaves cached fonts dead: make them again.
            _fonts.clear()
            image = _font(size).render(line, True, colour)
        _text_cache[key] = image
    return image


_backdrops: dict[tuple[int, int], pygame.Surface] = {}


def draw_hud(surface: pygame.Surface, lines: Iterable[str], *, x: int = 8, y: int = 6,
             size: int = 22, spacing: int = 20) -> None:
    """Text lines at the top left on a translucent dark backdrop, each with a drop shadow."""
    images = [(_text(line, size, HUD_SHADOW), _text(line, size, HUD_COLOUR)) for line in lines]
    if not images:
        return
    width = max(image.get_width() for _, image in images) + 2 * HUD_PADDING
    height = spacing * (len(images) - 1) + images[-1][1].get_height() + 2 * HUD_PADDING
    key = (width, height)
    backdrop = _backdrops.get(key)
    if backdrop is None:
        if len(_backdrops) > 32:
            _backdrops.clear()
        backdrop = _backdrops[key] = pygame.Surface(key, pygame.SRCALPHA, 32)
        backdrop.fill(HUD_BACKDROP)
    surface.blit(backdrop, (x - HUD_PADDING, y - HUD_PADDING))
    for shadow, image in images:
        surface.blit(shadow, (x + 1, y + 1))
        surface.blit(image, (x, y))
        y += spacing


def hud_lines(fps: float | None, sim_ms: float, render_ms: float, sandbox: "Sandbox",
              extra: Sequence[str] = ()) -> list[str]:
    """The standard HUD: FPS (``--`` before a frame was timed), sim and render ms, moving
    pixels, the census, each player's health (with the health plugin), then ``extra``."""
    from pixel_terrain.systems.health import hud_text

    c = sandbox.census()
    shown = "   --" if fps is None or not math.isfinite(fps) else f"{fps:5.1f}"
    health = hud_text(sandbox)  # only with the health plugin
    return [f"FPS {shown}   sim {sim_ms:5.2f} ms   render {render_ms:5.2f} ms   "
            f"moving {len(sandbox.pixels):,}",
            f"static {c.static:,}  dynamic {c.dynamic:,}  created {c.created:,}  "
            f"destroyed {c.destroyed:,}  escaped {c.escaped:,}",
            *([health] if health else []),
            *extra]


def footprint_outline(player: Player, left: float, top: float) -> list[tuple[float, float]]:
    """The player's collision footprint (:func:`systems.game.footprint`) as a polygon with
    its top-left cell at ``(left, top)``: the box, narrowing to the feet."""
    shape = footprint(player)
    right_side: list[tuple[float, float]] = []
    left_side: list[tuple[float, float]] = []
    for row in range(shape.shape[0]):
        columns = np.flatnonzero(shape[row])
        if not columns.size:
            continue
        # pygame fills a polygon's edges too: the vertices sit on the outer cells themselves.
        right_side.append((left + int(columns[-1]), top + row))
        left_side.append((left + int(columns[0]), top + row))
    return right_side + left_side[::-1]


def backdrop_heights(width: int, view_height: int) -> list[np.ndarray]:
    """Hill-top rows (screen rows, float) of each backdrop range over ``width`` columns of one period.

    Pure functions of the column and the view height: the playable terrain plays no part.
    """
    x = np.arange(width, dtype=np.float64) * (2 * math.pi / BACKDROP_PERIOD)
    out = []
    for index, (_, horizon, amplitude, _) in enumerate(BACKDROP_LAYERS):
        wave = np.zeros(width)
        for k, weight, phase in BACKDROP_HARMONICS:
            wave += weight * np.sin((k + index) * x + phase * (index + 1))  # integer frequency: periodic
        out.append(view_height * (horizon - amplitude * (0.5 + 0.5 * wave / 1.0)))
    return out


# ---------------------------------------------------------------- renderer
def _parse_sizes(args: tuple[object, ...]) -> tuple[tuple[int, int] | None, int, int]:
    """``(view_w, view_h)``, ``(world, view_w, view_h)`` or ``(world_w, world_h, view_w, view_h)``."""
    view: Sequence[object]
    if len(args) == 2:
        world = None
        view = args
    elif len(args) == 3:
        source, *view = args
        if isinstance(source, Terrain):
            world = (source.width, source.height)
        elif hasattr(source, "terrain"):
            world = (source.terrain.width, source.terrain.height)  # a Sandbox
        elif isinstance(source, (tuple, list)) and len(source) == 2:
            world = (_check_side("world_width", source[0]), _check_side("world_height", source[1]))
        else:
            raise ValueError(f"world must be a Sandbox, a Terrain or a (width, height) pair, got {source!r}")
    elif len(args) == 4:
        world = (_check_side("world_width", args[0]), _check_side("world_height", args[1]))
        view = args[2:]
    else:
        raise TypeError("Renderer(view_width, view_height), Renderer(world, view_width, view_height) "
                        "or Renderer(world_width, world_height, view_width, view_height)")
    return world, _check_side("view_width", view[0]), _check_side("view_height", view[1])


class Renderer:
    """Draws a Sandbox through a :class:`Camera`; see the module docstring.

    ``Renderer(view_width, view_height)``, ``Renderer(world, view_width, view_height)``
    (``world`` a Sandbox, a Terrain or a ``(width, height)`` pair, to allocate the
    world buffer up front) or ``Renderer(world_width, world_height, view_width,
    view_height)``.  The world buffer follows whatever terrain is drawn.
    """

    def __init__(self, *sizes: object, show_normals: bool = False, parallax: bool = True) -> None:
        world, self.view_width, self.view_height = _parse_sizes(sizes)
        self.show_normals = show_normals
        self.parallax = parallax
        self.render_ms = 0.0
        self.tiles_uploaded_last_frame = 0
        self.tiles_uploaded_total = 0
        self.full_uploads = 0
        self._terrain: Terrain | None = None
        self.buffer = np.zeros((0, 0), dtype=np.uint32)
        self.surface: pygame.Surface | None = None
        if world is not None:
            self._allocate(*world)
        self._backdrop = self._make_backdrop(self.view_width, self.view_height)
        self._tile_opaque = np.zeros((0, 0), dtype=bool)
        view = (self.view_height, self.view_width)
        self.overlay = np.zeros(view, dtype=np.uint32)
        self._overlay_flat = self.overlay.reshape(-1)
        # An ndarray is a buffer, but numpy's stubs declare its __buffer__ only for Python >= 3.12.
        self._overlay_surface = pygame.image.frombuffer(self.overlay, (self.view_width, self.view_height),  # type: ignore[arg-type]
                                                        "BGRA")
        self._written = np.zeros(0, dtype=np.int64)
        self._splat_rows = (0, 0)  # overlay rows [top, bottom) the compiled splat drew last frame
        self._splat_bounds = np.zeros(2, dtype=np.int64)
        self._sky = self._make_sky(self.view_width, self.view_height)
        self._normals_key: tuple[object, ...] | None = None
        self._normals_cache: tuple[np.ndarray, np.ndarray] = (np.zeros(0, np.int64), np.zeros(0, np.uint32))
        self._compose_surface: pygame.Surface | None = None
        self.normals_drawn = 0

    # ------------------------------------------------------------ buffers
    def _allocate(self, width: int, height: int) -> None:
        self.buffer = np.zeros((height, width), dtype=np.uint32)
        self.surface = pygame.image.frombuffer(self.buffer, (width, height), "BGRA")  # type: ignore[arg-type]  # as above

    @staticmethod
    def _make_sky(width: int, height: int) -> pygame.Surface:
        t = np.linspace(0.0, 1.0, height)[:, None]
        top = np.array(_rgb(SKY_COLOUR), dtype=np.float64)
        bottom = np.array(_rgb(SKY_HORIZON), dtype=np.float64)
        rows = np.rint(top + (bottom - top) * t ** 1.5).astype(np.uint32)
        packed = (rows[:, 0] << 16) | (rows[:, 1] << 8) | rows[:, 2] | _OPAQUE
        sky = pygame.Surface((width, height), 0, 32, (0xFF0000, 0xFF00, 0xFF, 0))
        for y, colour in enumerate(packed.tolist()):
            sky.fill(sky.unmap_rgb(colour & 0xFFFFFF), (0, y, width, 1))
        return sky

    def sky_colour(self, y: int) -> int:
        """Packed B,G,R,A colour of the sky gradient at screen row ``y``."""
        r, g, b, _ = self._sky.get_at((0, int(y)))
        return 0xFF000000 | (r << 16) | (g << 8) | b

    @staticmethod
    def _make_backdrop(width: int, height: int) -> list[tuple[float, pygame.Surface, int]]:
        """(scroll factor, surface one period wide, top row) per hill range, far to near."""
        layers = []
        key = (255, 0, 255)
        horizon = np.array(_rgb(SKY_HORIZON), dtype=np.float64)
        for (factor, _, _, colour), tops in zip(BACKDROP_LAYERS, backdrop_heights(BACKDROP_PERIOD, height)):
            top = max(0, int(math.floor(tops.min())))
            rows = np.arange(top, height, dtype=np.float64)[:, None]
            solid = rows >= tops[None, :]                                  # (rows, period)
            # Mist gathers low in each range: blend towards the horizon colour downwards.
            mist = np.clip((rows - tops[None, :]) / max(1.0, height * 0.35), 0.0, 1.0)[..., None] * 0.35
            rgb = np.asarray(colour, dtype=np.float64) * (1 - mist) + horizon * mist
            rgb = np.where(solid[..., None], rgb, np.asarray(key, dtype=np.float64))
            surface = pygame.Surface((BACKDROP_PERIOD, height - top), 0, 32)
            pygame.surfarray.blit_array(surface, np.rint(rgb).astype(np.uint8).transpose(1, 0, 2))
            surface.set_colorkey(key, pygame.RLEACCEL)
            layers.append((factor, surface, top))
        return layers

    def sync(self, terrain: Terrain, upload: Callable[..., int] | None = None) -> int:
        """Bring the world buffer up to date with ``terrain``; returns tiles uploaded.

        ``upload`` is the compiled :func:`~pixel_terrain.engine.kernels.tiles.upload_tiles_scalar`
        (``draw`` passes it on the compiled path): the dirty tiles in one pass; without it,
        one numpy slice copy per run of adjacent dirty tiles."""
        grid = terrain.colour.reshape(terrain.height, terrain.width)
        dirty = terrain.dirty_tiles
        if terrain is not self._terrain or self.buffer.shape != grid.shape:
            if self.buffer.shape != grid.shape:
                self._allocate(terrain.width, terrain.height)
            np.copyto(self.buffer, grid)
            dirty[...] = False
            self._tile_opaque = self._opaque_tiles(0, 0, terrain.width, terrain.height)
            self._terrain = terrain
            self.full_uploads += 1
            uploaded = dirty.size
        elif upload is not None:
            uploaded = upload(terrain.colour, terrain.width, terrain.height, TILE_SIZE, dirty,
                              self.buffer.reshape(-1), self._tile_opaque)
        else:
            rows, cols = np.nonzero(dirty)
            uploaded = int(rows.size)
            if uploaded:
                dirty[rows, cols] = False  # consume exactly the flags read
                # One slice copy per horizontal run of adjacent dirty tiles.
                breaks = np.flatnonzero((np.diff(cols) != 1) | (np.diff(rows) != 0)) + 1
                starts = np.concatenate(([0], breaks)).tolist()
                ends = np.concatenate((breaks, [uploaded])).tolist()
                height, width = grid.shape
                buffer = self.buffer
                for start, end in zip(starts, ends):
                    y0 = int(rows[start]) * TILE_SIZE
                    y1 = min(y0 + TILE_SIZE, height)
                    x0 = int(cols[start]) * TILE_SIZE
                    x1 = min((int(cols[end - 1]) + 1) * TILE_SIZE, width)
                    buffer[y0:y1, x0:x1] = grid[y0:y1, x0:x1]
                    self._tile_opaque[y0 // TILE_SIZE, x0 // TILE_SIZE:-(-x1 // TILE_SIZE)] = \
                        self._opaque_tiles(x0, y0, x1, y1)[0]
        self.tiles_uploaded_last_frame = uploaded
        self.tiles_uploaded_total += uploaded
        return uploaded

    def _opaque_tiles(self, x0: int, y0: int, x1: int, y1: int) -> np.ndarray:
        """Which tiles of the tile-aligned buffer region hold any opaque (terrain) pixel."""
        columns = (self.buffer[y0:y1, x0:x1] != 0)
        starts = np.arange(0, y1 - y0, TILE_SIZE)
        rows = np.logical_or.reduceat(columns, starts, axis=0)          # (tile rows, x1 - x0)
        return np.logical_or.reduceat(rows, np.arange(0, x1 - x0, TILE_SIZE), axis=1)

    # ------------------------------------------------------------- layers
    def _camera(self, sb: "Sandbox", camera: Camera | None) -> Camera:
        if camera is not None:
            if (camera.view_width, camera.view_height) != (self.view_width, self.view_height):
                raise ValueError(f"camera view {camera.view_width}x{camera.view_height} must match the "
                                 f"renderer's {self.view_width}x{self.view_height}")
            return camera
        fixed = Camera(self.view_width, self.view_height, sb.terrain.width, sb.terrain.height)
        fixed.x = fixed.y = 0  # no camera: the world's top-left corner at the view's
        return fixed

    def draw_background(self, surface: pygame.Surface, camera: Camera) -> None:
        """Sky gradient, the backdrop's hill ranges (if ``parallax``), bedrock below the world."""
        surface.blit(self._sky, (0, 0))
        if self.parallax:
            for factor, layer, top in self._backdrop:
                offset = math.floor(camera.x * factor) % BACKDROP_PERIOD
                for x in range(-offset, self.view_width, BACKDROP_PERIOD):
                    surface.blit(layer, (x, top))
        below = camera.world_height - camera.y  # first screen row under the world
        if below < self.view_height:
            surface.fill(BEDROCK_COLOUR, (0, max(below, 0), self.view_width, self.view_height - max(below, 0)))

    def _draw_terrain(self, surface: pygame.Surface, camera: Camera) -> None:
        assert self.surface is not None
        height, width = self.buffer.shape
        x0, y0 = max(camera.x, 0), max(camera.y, 0)
        x1 = min(camera.x + self.view_width, width)
        y1 = min(camera.y + self.view_height, height)
        if x0 < x1 and y0 < y1:
            # Rows above the first tile row holding terrain in the view are all air: skip them.
            occupied = self._tile_opaque[y0 // TILE_SIZE:-(-y1 // TILE_SIZE),
                                         x0 // TILE_SIZE:-(-x1 // TILE_SIZE)].any(axis=1)
            if not occupied.any():
                return
            y0 = max(y0, (y0 // TILE_SIZE + int(occupied.argmax())) * TILE_SIZE)
            surface.blit(self.surface, (x0 - camera.x, y0 - camera.y), (x0, y0, x1 - x0, y1 - y0))

    def _normal_marks(self, sb: "Sandbox", camera: Camera) -> tuple[np.ndarray, np.ndarray]:
        """Flat overlay indices and colours of the normal lines inside the view."""
        terrain = sb.terrain
        key = (terrain, terrain.revision, camera.x, camera.y, sb.normal_radius, getattr(sb, "normal_window", "round"))
        if key == self._normals_key:
            return self._normals_cache
        s = NORMAL_SPACING
        width, height = terrain.width, terrain.height
        # Blocks aligned to the world grid, so the samples do not swim as the view scrolls.
        bx0 = max(camera.x, 0) // s * s
        by0 = max(camera.y, 0) // s * s
        x1 = min(camera.x + self.view_width, width)
        y1 = min(camera.y + self.view_height, height)
        marks = (np.zeros(0, np.int64), np.zeros(0, np.uint32))
        if bx0 < x1 and by0 < y1:
            grid = terrain.material.reshape(height, width)
            # Solid cells with at least one 4-neighbour of air (edge cells copy the edge).
            ya, yb = max(by0 - 1, 0), min(y1 + 1, height)
            xa, xb = max(bx0 - 1, 0), min(x1 + 1, width)
            window = grid[ya:yb, xa:xb] != 0
            window = np.pad(window, ((1 - (by0 - ya), 1 - (yb - y1)), (1 - (bx0 - xa), 1 - (xb - x1))),
                            mode="edge")
            centre = window[1:-1, 1:-1]
            surface_cells = centre & ~(window[:-2, 1:-1] & window[2:, 1:-1]
                                       & window[1:-1, :-2] & window[1:-1, 2:])
            rows, cols = surface_cells.shape
            nby, nbx = -(-rows // s), -(-cols // s)
            padded = np.zeros((nby * s, nbx * s), dtype=bool)
            padded[:rows, :cols] = surface_cells
            # First surface row of each block, then the first surface cell of that row.
            # (A row of a block is s bytes; numpy reductions over such short axes are
            # slow, so OR the row's 32-bit words elementwise: s = 12 is three words.)
            words = padded.view(np.uint32).reshape(nby * s, nbx, s // 4)
            merged = words[..., 0].copy()
            for k in range(1, s // 4):
                merged |= words[..., k]
            row_has = merged.reshape(nby, s, nbx) != 0
            by, bx = np.nonzero(row_has.any(axis=1))
            row = row_has.argmax(axis=1)[by, bx]
            col = padded.reshape(nby, s, nbx, s)[by, row, bx, :].argmax(axis=1)
            xs = bx0 + bx * s + col
            ys = by0 + by * s + row
            nx, ny = terrain.normals(xs, ys, sb.normal_radius, getattr(sb, "normal_window", "round"))
            steps = np.arange(NORMAL_LENGTH + 1, dtype=np.float64)
            lx = np.floor(xs[:, None] + 0.5 + nx[:, None] * steps).astype(np.int64) - camera.x
            ly = np.floor(ys[:, None] + 0.5 + ny[:, None] * steps).astype(np.int64) - camera.y
            inside = (lx >= 0) & (lx < self.view_width) & (ly >= 0) & (ly < self.view_height)
            flat = ly * self.view_width + lx
            lines, bases = flat[:, 1:][inside[:, 1:]], flat[:, 0][inside[:, 0]]
            # Base cells last, so they stay visible where another line crosses them.
            marks = (np.concatenate((lines, bases)),
                     np.concatenate((np.full(lines.size, NORMAL_COLOUR, dtype=np.uint32),
                                     np.full(bases.size, NORMAL_BASE_COLOUR, dtype=np.uint32))))
            self.normals_drawn = int(len(xs))
        else:
            self.normals_drawn = 0
        self._normals_key = key
        self._normals_cache = marks
        return marks

    def _draw_overlay(self, surface: pygame.Surface, sb: "Sandbox", camera: Camera) -> None:
        """Moving pixels (and normal lines) into the view-sized overlay, blitted once."""
        flat_overlay = self._overlay_flat
        # Clear what was drawn last frame: the compiled splat's band of rows with one
        # fill (a memset beats scattering up to 4 million zeros), the rest cell by cell.
        band_top, band_bottom = self._splat_rows
        if band_bottom > band_top:
            self.overlay[band_top:band_bottom] = 0
        if self._written.size:
            flat_overlay[self._written] = 0
        vw, vh = self.view_width, self.view_height
        parts: list[np.ndarray] = []
        pixels = sb.pixels
        splat = sb.kernels.splat
        self._splat_rows = (0, 0)
        if len(pixels) and splat is not None:
            # The same drawing, one compiled pass (engine.world.pixels.splat_scalar).
            bounds = self._splat_bounds
            if splat(pixels.x, pixels.y, pixels.colour, pixels.mass, int(camera.x),
                     int(camera.y), vw, vh, _OPAQUE, flat_overlay, bounds):
                self._splat_rows = (int(bounds[0]) // vw, int(bounds[1]) // vw + 1)
        elif len(pixels):
            px = np.floor(pixels.x).astype(np.int64) - camera.x
            py = np.floor(pixels.y).astype(np.int64) - camera.y
            colour = pixels.colour | _OPAQUE
            big = pixels.mass > 1
            if big.any():
                bx, by, bc = px[big], py[big], colour[big]
                px = np.concatenate((px, bx + 1, bx, bx + 1))
                py = np.concatenate((py, by, by + 1, by + 1))
                colour = np.concatenate((colour, bc, bc, bc))
            seen = (px >= 0) & (px < vw) & (py >= 0) & (py < vh)
            flat = py[seen] * vw + px[seen]
            flat_overlay[flat] = colour[seen]
            parts.append(flat)
        if self.show_normals:
            flat, colours = self._normal_marks(sb, camera)
            if flat.size:
                flat_overlay[flat] = colours
                parts.append(flat)
        self._written = np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)
        top, bottom = self._splat_rows
        if self._written.size:
            lo, hi = int(self._written.min()), int(self._written.max())
            if bottom > top:
                top, bottom = min(top, lo // vw), max(bottom, hi // vw + 1)
            else:
                top, bottom = lo // vw, hi // vw + 1
        if bottom > top:  # blit only the rows that hold marks
            surface.blit(self._overlay_surface, (0, top), (0, top, vw, bottom - top))

    def _draw_entities(self, surface: pygame.Surface, sb: "Sandbox", camera: Camera) -> None:
        if sb.closed:
            return
        players = entities_with(sb, Player, Position)
        if players:
            intents = {entity: components[0] for entity, components in entities_with(sb, Intent)}
            for entity, (player, position) in players:
                left, top, _, _ = player_box(player, position)
                outline = footprint_outline(player, left - camera.x, top - camera.y)
                pygame.draw.polygon(surface, PLAYER_COLOUR, outline)
                pygame.draw.polygon(surface, PLAYER_OUTLINE, outline, 1)
                intent = intents.get(entity)
                if intent is not None:
                    dx, dy = intent.aim_x - position.x, intent.aim_y - position.y
                    length = math.hypot(dx, dy)
                    if length > 0 and math.isfinite(length):
                        cx, cy = position.x - camera.x, position.y - camera.y
                        end = (cx + dx / length * AIM_LENGTH, cy + dy / length * AIM_LENGTH)
                        pygame.draw.line(surface, AIM_COLOUR, (cx, cy), end, 2)
        half = BULLET_SIZE // 2
        for _, (_, position) in entities_with(sb, Bullet, Position):
            if math.isfinite(position.x) and math.isfinite(position.y):
                surface.fill(BULLET_COLOUR, (math.floor(position.x) - camera.x - half,
                                             math.floor(position.y) - camera.y - half, BULLET_SIZE, BULLET_SIZE))

    # --------------------------------------------------------------- draw
    def draw(self, screen: pygame.Surface, sb: "Sandbox", camera: Camera | None = None,
             hud: Sequence[str] | None = None) -> None:
        """Draw the frame onto ``screen`` at (0, 0); ``camera=None`` is the world's top-left corner.

        ``hud`` lines, if given, are drawn last (see :func:`hud_lines`).
        """
        start = time.perf_counter()
        view = self._camera(sb, camera)
        self.sync(sb.terrain, sb.kernels.upload_tiles)
        self.draw_background(screen, view)
        self._draw_terrain(screen, view)
        self._draw_overlay(screen, sb, view)
        self._draw_entities(screen, sb, view)
        if hud:
            draw_hud(screen, hud)
        self.render_ms = (time.perf_counter() - start) * 1000

    def draw_hud(self, surface: pygame.Surface, lines: Iterable[str]) -> None:
        """:func:`draw_hud` (kept as a method for callers of the old renderer)."""
        draw_hud(surface, lines)

    # ------------------------------------------------ frames as arrays
    def _offscreen(self) -> pygame.Surface:
        if self._compose_surface is None:
            self._compose_surface = pygame.Surface((self.view_width, self.view_height), 0, 32,
                                                   (0xFF0000, 0xFF00, 0xFF, 0))
        return self._compose_surface

    def _packed(self, surface: pygame.Surface) -> np.ndarray:
        pixels = pygame.surfarray.pixels2d(surface)
        try:
            return (pixels.T | _OPAQUE).astype(np.uint32)
        finally:
            del pixels

    def compose(self, sb: "Sandbox", camera: Camera | None = None) -> np.ndarray:
        """The frame :meth:`draw` would draw (no HUD), as a (view_height, view_width) packed B,G,R,A array."""
        surface = self._offscreen()
        self.draw(surface, sb, camera)
        return self._packed(surface)

    def compose_background(self, sb: "Sandbox", camera: Camera | None = None) -> np.ndarray:
        """Only the background (sky, backdrop, bedrock) :meth:`draw` would draw, as a packed array."""
        surface = self._offscreen()
        self.sync(sb.terrain, sb.kernels.upload_tiles)
        self.draw_background(surface, self._camera(sb, camera))
        return self._packed(surface)


__all__ = ["AIM_COLOUR", "BACKDROP_LAYERS", "BACKDROP_PERIOD", "BEDROCK_COLOUR", "BULLET_COLOUR", "Camera",
           "NORMAL_BASE_COLOUR", "NORMAL_COLOUR", "PLAYER_COLOUR", "Renderer", "SKY_COLOUR", "SKY_HORIZON",
           "backdrop_heights", "draw_hud", "hud_lines"]
