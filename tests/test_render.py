"""The renderer and camera, drawn headless (SDL's dummy video driver) and read back."""

from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

pygame = pytest.importorskip("pygame")

import esper  # noqa: E402

from pixel_terrain.components import Intent, Player, Position  # noqa: E402
from pixel_terrain.engine import Sandbox  # noqa: E402
from pixel_terrain.engine.world.terrain import TILE_SIZE  # noqa: E402
from pixel_terrain.systems.game import fire_bullet, footprint, player_box, spawn_player  # noqa: E402
from pixel_terrain.systems.render import (AIM_COLOUR, BACKDROP_LAYERS, BACKDROP_PERIOD,  # noqa: E402
                                          BEDROCK_COLOUR, BULLET_COLOUR, NORMAL_BASE_COLOUR, NORMAL_COLOUR,
                                          NORMAL_LENGTH, NORMAL_SPACING, PLAYER_COLOUR, Camera, Renderer,
                                          backdrop_heights, draw_hud, hud_lines)

from pixel_terrain.engine.kernels.compiled import available as compiled_available  # noqa: E402

POISON = 0xFF13579B


@pytest.fixture(scope="module", autouse=True)
def _display():
    pygame.display.init()
    yield
    pygame.display.quit()


def screen(width: int, height: int) -> pygame.Surface:
    return pygame.display.set_mode((width, height))


def rgb_of(packed: int) -> tuple[int, int, int]:
    packed = int(packed)
    return (packed >> 16) & 255, (packed >> 8) & 255, packed & 255


def packed_frame(surface: pygame.Surface) -> np.ndarray:
    """(height, width) packed 0xFFRRGGBB of a surface, whatever its pixel format."""
    rgb = pygame.surfarray.array3d(surface).astype(np.uint32)  # indexed (x, y)
    packed = 0xFF000000 | (rgb[..., 0] << 16) | (rgb[..., 1] << 8) | rgb[..., 2]
    return packed.T.astype(np.uint32)


def at(surface: pygame.Surface, x: int, y: int) -> tuple[int, int, int]:
    return tuple(surface.get_at((int(x), int(y))))[:3]


# ------------------------------------------------------------------ camera
def test_camera_clamps_at_every_world_edge():
    camera = Camera(200, 100, 1000, 500)
    camera.follow(500, 250)
    assert (camera.x, camera.y) == (400, 200)  # centred on the point
    for point, expected in [((0, 0), (0, 0)), ((-1e6, 250), (0, 200)), ((1e6, 250), (800, 200)),
                            ((500, -1e6), (400, 0)), ((500, 1e6), (400, 400)),
                            ((1e6, 1e6), (800, 400)), ((-1e6, 1e6), (0, 400)),
                            ((1e6, -1e6), (800, 0)), ((150, 60), (50, 10)), ((899, 449), (799, 399))]:
        camera.follow(*point)
        assert (camera.x, camera.y) == expected, point
        assert isinstance(camera.x, int) and isinstance(camera.y, int)


def test_camera_centres_a_world_smaller_than_the_view():
    camera = Camera(200, 100, 100, 50)
    for point in [(0, 0), (50, 25), (1e6, -1e6)]:
        camera.follow(*point)
        assert (camera.x, camera.y) == (-50, -25)
    mixed = Camera(200, 100, 1000, 40)  # wide but short: x clamps, y centres
    mixed.follow(10, 10)
    assert (mixed.x, mixed.y) == (0, -30)
    mixed.follow(990, 1e6)
    assert (mixed.x, mixed.y) == (800, -30)


def test_camera_conversions_are_inverse_and_follow_rejects_nan():
    camera = Camera(200, 100, 1000, 500)
    camera.follow(1e6, 1e6)
    assert camera.world_to_screen(850, 420) == (50, 20)
    assert camera.screen_to_world(50, 20) == (850, 420)
    xs, ys = camera.screen_to_world(np.array([0, 199]), np.array([0, 99]))
    assert xs.tolist() == [800, 999] and ys.tolist() == [400, 499]
    assert camera.world_to_screen(*camera.screen_to_world(13.5, 7.25)) == (13.5, 7.25)
    with pytest.raises(ValueError, match="x"):
        camera.follow(float("nan"), 0)
    camera.set_world(100, 50)
    assert (camera.x, camera.y) == (-50, -25)


# ----------------------------------------------------------------- terrain
def test_known_solid_pixels_show_their_terrain_colour():
    with Sandbox(200, 120, seed=3) as sb:
        sb.paint_rect(0, 70, 200, 50, "dirt")
        sb.paint_rect(90, 80, 30, 10, "rock")
        camera = Camera(80, 60, 200, 120)
        camera.follow(100, 90)
        assert (camera.x, camera.y) == (60, 60)
        surface = screen(80, 60)
        Renderer(sb, 80, 60).draw(surface, sb, camera)
        assert at(surface, 100 - 60, 85 - 60) == rgb_of(sb.terrain.colour[100 + 85 * 200])
        frame = packed_frame(surface)
        view = sb.terrain.colour_grid()[60:120, 60:140]
        solid = view != 0
        assert solid.sum() > 1000
        assert (frame[solid] == view[solid]).all()  # every solid cell, at its screen place


def test_a_small_world_is_drawn_centred():
    with Sandbox(40, 20, seed=1) as sb:
        sb.paint_rect(0, 0, 1, 1, "metal")
        camera = Camera(100, 60, 40, 20)
        camera.follow(0, 0)
        surface = screen(100, 60)
        Renderer(sb, 100, 60).draw(surface, sb, camera)
        assert at(surface, 30, 20) == rgb_of(sb.terrain.colour[0])
        assert at(surface, 0, 0) != rgb_of(sb.terrain.colour[0])


@pytest.mark.parametrize("parallax", [True, False])
def test_a_carved_crater_shows_the_background_not_terrain(parallax):
    with Sandbox(160, 100, seed=2) as sb:
        sb.paint_rect(0, 40, 160, 60, "dirt")
        renderer = Renderer(sb, 160, 100, parallax=parallax)
        surface = screen(160, 100)
        renderer.draw(surface, sb)
        before = sb.terrain.colour_grid().copy()
        sb.explode(80, 42, 10)  # at the surface: the ejecta leave the crater
        sb.step(3)  # let the debris fly out of the crater
        renderer.draw(surface, sb)
        frame = packed_frame(surface)
        background = renderer.compose_background(sb)
        covered = np.zeros((100, 160), dtype=bool)
        big = sb.pixels.mass > 1
        for dx, dy, which in [(0, 0, slice(None)), (1, 0, big), (0, 1, big), (1, 1, big)]:
            xs = np.floor(sb.pixels.x[which]).astype(int) + dx
            ys = np.floor(sb.pixels.y[which]).astype(int) + dy
            ok = (xs >= 0) & (xs < 160) & (ys >= 0) & (ys < 100)
            covered[ys[ok], xs[ok]] = True
        crater = (before != 0) & (sb.terrain.colour_grid() == 0) & ~covered
        assert crater.sum() > 50, "the blast carved cells that no debris covers"
        assert (frame[crater] == background[crater]).all()
        assert (frame[crater] != before[crater]).all()
        if not parallax:  # then the background is the sky: a vertical gradient
            assert all(frame[y, x] == renderer.sky_colour(y) for y, x in zip(*np.nonzero(crater)))
            assert renderer.sky_colour(0) != renderer.sky_colour(99)
            assert (background == background[:, :1]).all()


def test_only_the_tiles_an_explosion_touched_are_uploaded():
    width, height = 4 * TILE_SIZE, 3 * TILE_SIZE
    with Sandbox(width, height, seed=4) as sb:
        sb.paint_rect(0, 64, width, height - 64, "dirt")
        renderer = Renderer(sb, 200, 150)
        surface = screen(200, 150)
        renderer.draw(surface, sb)
        assert renderer.tiles_uploaded_last_frame == 12  # the first draw uploads everything
        assert not sb.terrain.dirty_tiles.any()  # and consumes the flags
        renderer.draw(surface, sb)
        assert renderer.tiles_uploaded_last_frame == 0

        before = sb.terrain.material_grid().copy()
        sb.explode(128, 128, 5)  # a tile corner: four tiles
        changed = before != sb.terrain.material_grid()
        ty, tx = np.nonzero(changed)
        touched = set(zip((ty // TILE_SIZE).tolist(), (tx // TILE_SIZE).tolist()))
        assert touched == {(1, 1), (1, 2), (2, 1), (2, 2)}
        flagged = set(zip(*[a.tolist() for a in np.nonzero(sb.terrain.dirty_tiles)]))
        assert touched <= flagged

        renderer.buffer[:] = POISON  # anything not re-uploaded stays poisoned
        renderer.draw(surface, sb)
        assert renderer.tiles_uploaded_last_frame == len(flagged) == 4
        assert renderer.tiles_uploaded_total == 12 + 4
        assert not sb.terrain.dirty_tiles.any()
        colour = sb.terrain.colour_grid()
        for row in range(3):
            for col in range(4):
                tile = np.s_[row * TILE_SIZE:(row + 1) * TILE_SIZE, col * TILE_SIZE:(col + 1) * TILE_SIZE]
                if (row, col) in flagged:
                    assert (renderer.buffer[tile] == colour[tile]).all(), (row, col)
                else:
                    assert (renderer.buffer[tile] == POISON).all(), (row, col)


def test_a_new_terrain_object_or_size_is_uploaded_whole():
    with Sandbox(100, 80, seed=1) as first, Sandbox(100, 80, seed=2) as same_size, \
            Sandbox(150, 70, seed=3) as other_size:
        first.paint_rect(0, 40, 100, 40, "dirt")
        same_size.paint_rect(0, 20, 100, 60, "rock")
        other_size.paint_rect(0, 10, 150, 60, "sand")
        renderer = Renderer(first, 100, 80)
        surface = screen(100, 80)
        renderer.draw(surface, first)
        same_size.terrain.dirty_tiles[:] = False  # only the identity says it is new
        renderer.draw(surface, same_size)
        assert renderer.full_uploads == 2
        assert renderer.tiles_uploaded_last_frame == same_size.terrain.dirty_tiles.size
        assert (renderer.buffer == same_size.terrain.colour_grid()).all()
        assert at(surface, 50, 30) == rgb_of(same_size.terrain.colour[50 + 30 * 100])
        renderer.draw(surface, other_size)
        assert renderer.buffer.shape == (70, 150)
        assert renderer.tiles_uploaded_last_frame == 3 * 2
        assert (renderer.buffer == other_size.terrain.colour_grid()).all()
        assert at(surface, 50, 30) == rgb_of(other_size.terrain.colour[50 + 30 * 150])
        assert renderer.surface.get_size() == (150, 70)


def test_terrain_painted_into_an_empty_tile_row_appears():
    with Sandbox(300, 200, seed=3) as sb:
        sb.paint_rect(0, 150, 300, 50, "dirt")
        renderer = Renderer(sb, 300, 200)
        surface = screen(300, 200)
        renderer.draw(surface, sb)
        sb.paint_rect(10, 5, 3, 3, "metal")  # tile row 0 held no terrain until now
        renderer.draw(surface, sb)
        assert renderer.tiles_uploaded_last_frame == 1
        assert at(surface, 11, 6) == rgb_of(sb.terrain.colour[11 + 6 * 300])
        sb.paint_rect(10, 5, 3, 3, "air")
        renderer.draw(surface, sb)
        assert at(surface, 11, 6) != rgb_of(renderer.buffer[150, 11])


def test_the_backdrop_ignores_the_terrain_and_scrolls_slower_than_the_camera():
    with Sandbox(600, 200, seed=3) as comb, Sandbox(600, 200, seed=3) as flat:
        for x in range(0, 600, 50):  # a comb of pillars: a copy of it would show in the backdrop
            comb.paint_rect(x, 60 + x % 70, 20, 140 - x % 70, "rock")
        flat.paint_rect(0, 190, 600, 10, "dirt")
        camera = Camera(200, 200, 600, 200)
        camera.x = 0
        still = Renderer(comb, 200, 200).compose_background(comb, camera)
        assert (Renderer(flat, 200, 200).compose_background(flat, camera) == still).all()
        camera.x = 100
        moved = Renderer(comb, 200, 200).compose_background(comb, camera)
        assert (moved != still).any()
        near = BACKDROP_LAYERS[-1][0]
        # Nothing scrolls as fast as the camera (the terrain does): no column moved by the full 100 px.
        assert not (moved[:, :100] == still[:, 100:]).all()
        assert 0 < near < 1
        no_layer = Renderer(comb, 200, 200, parallax=False).compose_background(comb, camera)
        assert (no_layer != moved).any() and (no_layer == still)[:20].all()  # sky above the hills
        assert (no_layer == no_layer[:, :1]).all()  # --no-parallax: the plain gradient


def test_the_backdrop_tiles_without_a_seam():
    for tops in backdrop_heights(2 * BACKDROP_PERIOD, 720):
        step = np.abs(np.diff(tops)).max()
        assert np.allclose(tops[:BACKDROP_PERIOD], tops[BACKDROP_PERIOD:])   # exactly periodic
        assert abs(tops[BACKDROP_PERIOD] - tops[BACKDROP_PERIOD - 1]) <= step  # the wrap is an ordinary step
    with Sandbox(4000, 100, seed=1) as sb:
        renderer = Renderer(sb, 300, 100)
        camera = Camera(300, 100, 4000, 100)
        for x in (0, 1000, 3000, 3700):
            camera.x = x
            background = renderer.compose_background(sb, camera)
            # Hill tops per column move by at most a few rows between neighbours: no cut edge anywhere.
            sky = np.array([renderer.sky_colour(y) for y in range(100)], dtype=np.uint32)[:, None]
            first = np.where((background != sky).any(axis=0), (background != sky).argmax(axis=0), 100)
            assert np.abs(np.diff(first)).max() <= 3


def test_below_a_short_world_is_bedrock_not_sky():
    with Sandbox(100, 40, seed=1) as sb:
        sb.paint_rect(0, 30, 100, 10, "dirt")
        camera = Camera(100, 80, 100, 40)
        camera.follow(50, 20)
        frame = Renderer(sb, 100, 80).compose(sb, camera)
        top = -camera.y
        assert (frame[top + 40:] == (0xFF000000 | (BEDROCK_COLOUR[0] << 16) | (BEDROCK_COLOUR[1] << 8)
                                     | BEDROCK_COLOUR[2])).all()
        assert frame[top + 35, 50] == sb.terrain.colour[50 + 35 * 100]


# ----------------------------------------------------------- moving pixels
def test_moving_pixels_appear_at_their_screen_positions_and_are_cleared():
    with Sandbox(400, 300, seed=5) as sb:
        points = [(210, 160), (215, 161), (300, 250), (399, 299), (10, 10)]  # the last is off-view
        for x, y in points:
            sb.spray(x + 0.5, y + 0.5, 0.0, 0.0, 1, "sand")
        camera = Camera(200, 150, 400, 300)
        camera.follow(300, 225)
        assert (camera.x, camera.y) == (200, 150)
        surface = screen(200, 150)
        renderer = Renderer(sb, 200, 150, parallax=False)
        renderer.draw(surface, sb, camera)
        sky = renderer.compose_background(sb, camera)
        for (x, y), colour in zip(points[:4], sb.pixels.colour):
            sx, sy = camera.world_to_screen(x, y)
            assert at(surface, sx, sy) == rgb_of(colour), (x, y)
            assert sx + 1 >= 200 or at(surface, sx + 1, sy) == rgb_of(sky[sy, sx + 1])
        drawn = packed_frame(surface) != sky
        assert drawn.sum() == 4  # the off-view pixel is nowhere
        sb.pixels.keep(np.array([True, True, False, True, True]))  # (300, 250) is gone
        renderer.draw(surface, sb, camera)
        assert at(surface, 100, 100) == rgb_of(sky[100, 100])  # not left over from the last frame
        assert (packed_frame(surface) != sky).sum() == 3
        sb.pixels.keep(np.zeros(len(sb.pixels), dtype=bool))
        renderer.draw(surface, sb, camera)
        assert (packed_frame(surface) == sky).all()


def test_heavy_moving_pixels_are_drawn_two_by_two():
    with Sandbox(100, 80, seed=5) as sb:
        sand = sb.materials.resolve("sand")
        sb.pixels.add(np.array([20.2, 60.7]), np.array([30.5, 40.1]), np.zeros(2), np.zeros(2), sand,
                      np.array([0xFFFF0000, 0xFF00FF00], dtype=np.uint32), np.array([1, 4]))
        sb.ledger.created += 5
        surface = screen(100, 80)
        renderer = Renderer(sb, 100, 80, parallax=False)
        renderer.draw(surface, sb)
        sky = renderer.compose_background(sb)
        frame = packed_frame(surface)
        assert np.argwhere(frame != sky).tolist() == [[30, 20], [40, 60], [40, 61], [41, 60], [41, 61]]
        assert frame[30, 20] == 0xFFFF0000 and frame[41, 61] == 0xFF00FF00


# ---------------------------------------------------------------- entities
def test_players_their_aim_and_bullets_are_drawn():
    with Sandbox(200, 150, seed=6) as sb:
        surface = screen(200, 150)
        renderer = Renderer(sb, 200, 150, parallax=False)
        renderer.draw(surface, sb)
        empty = packed_frame(surface)
        entity = spawn_player(sb, 100, 60)
        with sb.world():
            intent = esper.component_for_entity(entity, Intent)
            intent.aim_x, intent.aim_y = 160.0, 60.0  # aim right
            fire_bullet(sb, 150.5, 30.5, 0.0, 0.0, 10.0)
            left, top, w, h = player_box(esper.component_for_entity(entity, Player),
                                         esper.component_for_entity(entity, Position))
        assert (left, top, w, h) == (92, 52, 15, 15)
        renderer.draw(surface, sb)
        frame = packed_frame(surface)
        ys, xs = np.mgrid[0:150, 0:200]
        # The player is drawn as its collision footprint: the box narrowing to the feet.
        shape = footprint(Player())
        box = np.zeros((150, 200), dtype=bool)
        box[top:top + h, left:left + w] = shape
        inner = shape.copy()
        inner[1:-1, 1:-1] = shape[:-2, 1:-1] & shape[2:, 1:-1] & shape[1:-1, :-2] & shape[1:-1, 2:]
        inner[[0, -1], :] = False
        inner[:, [0, -1]] = False
        interior = np.zeros_like(box)
        interior[top:top + h, left:left + w] = inner
        interior &= abs(ys - 60) > 1
        aim = ~box & (abs(ys - 60) <= 1) & (xs <= 100 + 25)
        bullet = (abs(xs - 150) <= 1) & (abs(ys - 30) <= 1)
        player_colour = 0xFF000000 | (PLAYER_COLOUR[0] << 16) | (PLAYER_COLOUR[1] << 8) | PLAYER_COLOUR[2]
        assert (frame[interior] == player_colour).all()
        assert (frame[box] != empty[box]).all()
        line = aim & (frame != empty)
        assert line.sum() >= 10 and all(rgb_of(v) == AIM_COLOUR for v in frame[line])
        assert all(rgb_of(v) == BULLET_COLOUR for v in frame[bullet])
        assert (frame[~(box | aim | bullet)] == empty[~(box | aim | bullet)]).all()


# ----------------------------------------------------------------- normals
def test_the_normals_overlay_draws_short_lines_above_a_floor():
    with Sandbox(240, 160, seed=7) as sb:
        sb.paint_rect(0, 100, 240, 60, "dirt")
        surface = screen(240, 160)
        renderer = Renderer(sb, 240, 160)
        renderer.draw(surface, sb)
        plain = packed_frame(surface)
        renderer.show_normals = True
        renderer.draw(surface, sb)
        marked = packed_frame(surface)
        diff = np.argwhere(marked != plain)
        assert len(diff) > 100
        assert renderer.normals_drawn == 240 // NORMAL_SPACING
        # The floor's normals point up: everything new is on or just above its surface row.
        assert diff[:, 0].max() == 100 and diff[:, 0].min() >= 100 - NORMAL_LENGTH - 1
        assert {int(v) for v in marked[marked != plain]} <= {NORMAL_COLOUR, NORMAL_BASE_COLOUR}
        assert (marked[100, ::NORMAL_SPACING] == NORMAL_BASE_COLOUR).all()
        assert (marked[100 - NORMAL_LENGTH // 2, NORMAL_SPACING::NORMAL_SPACING][:-1] == NORMAL_COLOUR).all()
        renderer.show_normals = False
        renderer.draw(surface, sb)
        assert (packed_frame(surface) == plain).all()


def test_the_normals_of_a_wall_point_into_the_air():
    with Sandbox(200, 120, seed=8) as sb:
        sb.paint_rect(150, 0, 50, 120, "rock")  # a wall facing left
        surface = screen(200, 120)
        renderer = Renderer(sb, 200, 120, show_normals=True)
        renderer.draw(surface, sb)
        marked = packed_frame(surface)
        renderer.show_normals = False
        renderer.draw(surface, sb)
        diff = np.argwhere(marked != packed_frame(surface))
        assert len(diff) > 50
        assert diff[:, 1].max() == 150 and diff[:, 1].min() >= 150 - NORMAL_LENGTH - 1


# --------------------------------------------------------------------- HUD
def test_hud_lines_carry_the_timings_and_the_census():
    with Sandbox(120, 80, seed=9) as sb:
        sb.paint_rect(0, 40, 120, 40, "dirt")
        sb.explode(60, 40, 10)
        sb.step(5)
        c = sb.census()
        lines = hud_lines(59.94, 4.25, 1.5, sb, extra=["spray: sand"])
        text = "\n".join(lines)
        for part in (f"static {c.static:,}", f"dynamic {c.dynamic:,}", f"created {c.created:,}",
                     f"destroyed {c.destroyed:,}", f"escaped {c.escaped:,}", f"moving {len(sb.pixels):,}",
                     "FPS  59.9", "sim  4.25 ms", "render  1.50 ms"):
            assert part in text, part
        assert c.static > 0 and c.dynamic > 0
        assert lines[-1] == "spray: sand"


def test_hud_text_is_drawn_top_left_and_render_ms_is_recorded():
    with Sandbox(300, 200, seed=9) as sb:
        surface = screen(300, 200)
        renderer = Renderer(sb, 300, 200)
        renderer.draw(surface, sb)
        plain = packed_frame(surface)
        assert renderer.render_ms > 0
        renderer.draw(surface, sb, hud=hud_lines(60.0, 1.0, renderer.render_ms, sb))
        with_hud = packed_frame(surface)
        changed = np.argwhere(with_hud != plain)
        assert len(changed) > 200
        assert changed[:, 0].max() < 60 and changed[:, 1].min() < 20  # two lines, top left
        draw_hud(surface, ["x"], x=200, y=150)
        assert (packed_frame(surface)[150:170, 200:215] != with_hud[150:170, 200:215]).any()


def test_the_first_frame_shows_no_fps_and_the_hud_has_a_dark_backdrop():
    with Sandbox(300, 200, seed=9) as sb:
        assert hud_lines(None, 0.0, 0.0, sb)[0].startswith("FPS    --")
        sb.paint_rect(0, 0, 300, 200, "sand")   # a bright map
        surface = screen(300, 200)
        renderer = Renderer(sb, 300, 200)
        renderer.draw(surface, sb)
        plain = packed_frame(surface)
        renderer.draw(surface, sb, hud=["x"])
        hud = packed_frame(surface)
        brightness = lambda p: ((p >> 16) & 255) + ((p >> 8) & 255) + (p & 255)  # noqa: E731
        corner = (slice(2, 5), slice(4, 7))   # inside the backdrop, left of and above the text
        assert (brightness(hud[corner]) < brightness(plain[corner]) * 0.6).all()


@pytest.mark.skipif(not compiled_available(), reason="numba is not installed (the 'fast' extra)")
def test_the_compiled_overlay_draws_what_numpy_draws():
    """On the compiled path the moving pixels are drawn by one compiled pass
    (engine.world.pixels.splat_scalar): the same frames as the numpy drawing, 1×1 and 2×2
    debris, pixels off the view and overlapping ones included, frame after frame."""
    frames = {}
    for kernels in ("vector", "compiled"):
        with Sandbox.generated(160, 120, seed=4, kernels=kernels, destruction_resolution=2) as sb:
            sb.explode(80, 70, 12)
            sb.spray(20, 10, 600, -200, 80, "sand", spread=0.8)
            surface = pygame.Surface((100, 70))
            camera = Camera(100, 70, 160, 120)
            camera.follow(90, 60)
            renderer = Renderer(sb, 100, 70)
            shots = []
            for _ in range(12):
                sb.step()
                renderer.draw(surface, sb, camera)
                shots.append(packed_frame(surface).copy())
            frames[kernels] = shots
    for a, b in zip(frames["vector"], frames["compiled"], strict=True):
        assert np.array_equal(a, b)


@pytest.mark.skipif(not compiled_available(), reason="numba is not installed (the 'fast' extra)")
def test_the_compiled_overlay_leaves_nothing_behind():
    """The compiled splat's band of rows is cleared the next frame: once the moving pixels
    are gone (and with the normals overlay on, whose marks are cleared cell by cell) the
    frame is the one a fresh renderer draws of the same world."""
    with Sandbox.generated(160, 120, seed=4, kernels="compiled", destruction_resolution=2) as sb:
        sb.explode(80, 70, 12)
        sb.spray(20, 10, 600, -200, 80, "sand", spread=0.8)
        surface = pygame.Surface((100, 70))
        camera = Camera(100, 70, 160, 120)
        camera.follow(90, 60)
        renderer = Renderer(sb, 100, 70, show_normals=True)
        for _ in range(3):
            sb.step()
            renderer.draw(surface, sb, camera)
        assert renderer.overlay.any()
        sb.pixels.clear()
        renderer.draw(surface, sb, camera)
        after = packed_frame(surface).copy()
        fresh = Renderer(sb, 100, 70, show_normals=True)
        fresh.draw(surface, sb, camera)
        assert np.array_equal(after, packed_frame(surface))


@pytest.mark.skipif(not compiled_available(), reason="numba is not installed (the 'fast' extra)")
def test_the_compiled_tile_upload_matches_the_numpy_one():
    """The compiled dirty-tile upload (engine.kernels.tiles) leaves the same buffer, the
    same opaque-tile marks and the same cleared flags as the numpy slice copies, on a
    world whose sides are not multiples of the tile size."""
    from pixel_terrain.engine.kernels.compiled import compiled
    from pixel_terrain.engine.kernels.tiles import upload_tiles_scalar

    upload = compiled(upload_tiles_scalar)
    with Sandbox.generated(300, 150, seed=2, kernels="vector") as sb:
        plain, fast = Renderer(sb, 100, 70), Renderer(sb, 100, 70)
        plain.sync(sb.terrain)
        fast.sync(sb.terrain)  # the first sync copies everything
        rng = np.random.default_rng(3)
        for _ in range(4):
            sb.explode(float(rng.uniform(0, 300)), float(rng.uniform(60, 150)), 18.0)
            sb.step(5)
            dirty = sb.terrain.dirty_tiles.copy()
            assert dirty.any()
            uploaded = plain.sync(sb.terrain)
            sb.terrain.dirty_tiles[...] = dirty
            assert fast.sync(sb.terrain, upload) == uploaded
            assert not sb.terrain.dirty_tiles.any()
            assert np.array_equal(plain.buffer, fast.buffer)
            assert np.array_equal(plain._tile_opaque, fast._tile_opaque)
