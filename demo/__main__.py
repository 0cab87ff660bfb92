"""pixel-terrain: a playable demo of fully destructible pixel terrain on a world larger than the screen.

WASD (or arrows) to run, W/space to jump, left click fires, mouse wheel or Q/E
picks the weapon, right click sprays pixels, 1-6 pick the spray material (only
the materials the world loads), N shows surface normals, P pauses, R resets, Esc
quits.  --terrain FILE.png plays on an image instead of the procedural world.
With no display, under SDL's dummy video driver, or with --headless, a scripted
player walks, fires and sprays for --frames frames, a screenshot is written and
the run ends by itself.  Every run ends with one summary line: frames, the
census and the weapon held.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any
from collections.abc import Callable, Sequence

from pixel_terrain.systems.spawn import standing_spot

if TYPE_CHECKING:
    import pygame

    from pixel_terrain.engine.sandbox import Sandbox

PROG = "pixel-terrain"
MATERIALS = ("sand", "dirt", "rock", "metal", "rubber", "glue")  # spray materials, in key order
WINDOW_FPS = 240    # frame cap of a real window (headless runs are not paced)


def _rgb(text: str) -> tuple[int, int, int]:
    try:
        parts = tuple(int(p) for p in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected R,G,B with each 0..255, got {text!r}") from None
    if len(parts) != 3 or not all(0 <= p <= 255 for p in parts):
        raise argparse.ArgumentTypeError(f"expected R,G,B with each 0..255, got {text!r}")
    return parts[0], parts[1], parts[2]


def _description() -> str:
    first = (__doc__ or "").split("\n\n")[0].split(": ", 1)[-1].strip()
    return first[:1].upper() + first[1:]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG, description=_description(),
        epilog="Keys: WASD/arrows run, W/space jump, LMB fire, mouse wheel or Q/E weapon, RMB spray, "
               "1-6 spray material, N normals, P pause, R reset, Esc quit.  Also: python -m pixel_terrain.")
    parser.add_argument("--width", type=int, default=1280, help="window width (px), default 1280")
    parser.add_argument("--height", type=int, default=720, help="window height (px), default 720")
    parser.add_argument("--world-width", type=int, default=3072, help="procedural world width, default 3072")
    parser.add_argument("--world-height", type=int, default=1024, help="procedural world height, default 1024")
    parser.add_argument("--seed", type=int, default=0, help="world and simulation seed")
    parser.add_argument("--terrain", metavar="FILE.png",
                        help="play on this image (the world takes its size); alpha decides solid where "
                             "the image has it, else the --air-colour key marks air")
    parser.add_argument("--mask", metavar="FILE.png",
                        help="material mask image of the same size (colours name materials)")
    parser.add_argument("--air-colour", type=_rgb, default=None, metavar="R,G,B",
                        help="key colour of air for images without alpha (default 0,0,0: black is air, "
                             "as on Worms-style 24-bit maps)")
    parser.add_argument("--air-tolerance", type=int, default=0, metavar="N",
                        help="with --terrain: pixels whose every channel is within N (0-254) of the air "
                             "colour are air too (the dark anti-aliasing halo of Worms-style maps); with "
                             "alpha, pixels of alpha <= N; default 0")
    parser.add_argument("--scene", metavar="NAME",
                        help="build the world from a scene file (a path, or a name from --list-scenes): "
                             "only the effects it calls for are simulated")
    parser.add_argument("--list-scenes", action="store_true", help="list the shipped scenes and exit")
    parser.add_argument("--plugin", action="append", default=[], metavar="MODULE",
                        help="also apply this plugin (an installed plugin such as health, a module path "
                             "such as mypkg.weapons, or a FILE.py); "
                             "repeatable; it runs with the demo's rights: name only code you trust")
    parser.add_argument("--record", metavar="RUN.replay",
                        help="record the run's intents and per-frame state hashes to a replay file")
    parser.add_argument("--replay", metavar="RUN.replay",
                        help="play a recorded run back, verifying the state hash of every frame")
    parser.add_argument("--no-parallax", action="store_true",
                        help="plain sky gradient: no distant hills behind the terrain")
    parser.add_argument("--headless", action="store_true",
                        help="no window: a scripted player, the dummy video driver, a screenshot")
    parser.add_argument("--frames", type=int, default=180, help="frames to run headless (default 180)")
    parser.add_argument("--screenshot", default=None, metavar="OUT.png",
                        help="where the headless run writes its last frame (default: demo-shot.png in a "
                             "new temporary folder, never the current one; the path is printed)")
    parser.add_argument("--version", action="version", version=f"{PROG} {_version()}")
    return parser


def _version() -> str:
    """The installed distribution's version (the package's own when run from a source tree)."""
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version(PROG)
    except PackageNotFoundError:
        from pixel_terrain import __version__
        return __version__


def screenshot_path(requested: str | None) -> Path:
    """Where the headless run writes its last frame: the path asked for, else a fresh temporary folder."""
    if requested:
        return Path(requested)
    import tempfile
    return Path(tempfile.mkdtemp(prefix="pixel-terrain-")) / "demo-shot.png"


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.frames < 1:
        parser.error("--frames must be at least 1")
    if args.mask and not args.terrain:
        parser.error("--mask needs --terrain")
    from pixel_terrain.engine.io.imagemap import MAX_AIR_TOLERANCE
    if not 0 <= args.air_tolerance <= MAX_AIR_TOLERANCE:
        parser.error(f"--air-tolerance must be in 0..{MAX_AIR_TOLERANCE}, got {args.air_tolerance}")
    if args.air_tolerance and not args.terrain:
        parser.error("--air-tolerance needs --terrain")
    if args.record and args.replay:
        parser.error("--record and --replay exclude each other")
    if args.replay and (args.scene or args.terrain):
        parser.error("--replay rebuilds the recorded world; drop --scene/--terrain")
    if args.scene and args.terrain:
        parser.error("--scene and --terrain exclude each other (a scene names its own terrain)")
    for option in ("screenshot", "record"):
        target = getattr(args, option)
        if target and not Path(target).resolve().parent.is_dir():
            parser.error(f"--{option}: the folder of {target!r} does not exist")
    return args


def no_display() -> bool:
    """True when no real window can be shown: SDL's dummy/offscreen driver, or Linux with no display."""
    driver = os.environ.get("SDL_VIDEODRIVER", "").lower()
    if driver in ("dummy", "offscreen"):
        return True
    return (not driver and not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY")
            and sys.platform.startswith("linux"))


def offered_materials(sb: "Sandbox") -> tuple[str, ...]:
    """The spray materials (of :data:`MATERIALS`) the world loads, in key order."""
    offered = tuple(name for name in MATERIALS if name in sb.materials)
    return offered or tuple(m.name for m in sb.materials if m.id != 0)[:1]


def headless_script(world_width: int, world_height: int, start_x: float,
                    materials: Sequence[str] = MATERIALS) -> Callable[[int], Any]:
    """The scripted player: runs right then back, jumps, fires at the ground ahead, sprays."""
    from pixel_terrain.components import Intent
    materials = tuple(materials)

    def script(step: int) -> Intent:
        phase = (step // 150) % 2
        direction = 1 if phase == 0 else -1
        ahead = start_x + direction * 260 + step * direction
        return Intent(move=direction, jump=step % 45 == 0, aim_x=ahead, aim_y=world_height * 0.9,
                      fire=step % 40 == 20, spray=(step // 20) % 3 == 0,
                      spray_material=materials[(step // 60) % len(materials)],
                      switch=1 if step % 40 == 39 else 0)

    return script


def demo_plugins(extra: Sequence[str] = ()) -> list[Any]:
    """The plugins the demo builds a world with: physics, the game, every shipped weapon and
    material, then the ``--plugin`` ones (installed plugin names such as ``health``, module
    paths or files)."""
    from pixel_terrain.engine.physics import physics_plugin
    from pixel_terrain.systems.game import game_plugin
    from pixel_terrain.systems.materials import ALL_MATERIAL_PLUGINS
    from pixel_terrain.systems.weapons import ALL_WEAPON_PLUGINS
    return [physics_plugin, game_plugin, *ALL_WEAPON_PLUGINS, *ALL_MATERIAL_PLUGINS, *import_plugins(extra)]


def import_plugins(names: Sequence[str]) -> list[Any]:
    """The plugins ``--plugin`` names: an installed plugin's registry name (``health``), else a
    module path or a file (``ValueError`` naming one that cannot be imported)."""
    from pixel_terrain.engine.ecs.plugins import installed, resolve
    from pixel_terrain.systems.scenes import import_plugin
    return [resolve(name) if name in installed() else import_plugin(name, Path.cwd(), "--plugin")
            for name in names]


def build_world(args: argparse.Namespace, plugins: list[Any]) -> "Sandbox":
    from pixel_terrain.engine import Sandbox
    from pixel_terrain.systems.scenes import load_scene

    if args.scene:
        sb = load_scene(args.scene, plugins=import_plugins(args.plugin))
        scene = sb.resource("scene")
        print(f"demo: scene {scene['name']}: effects {', '.join(scene['effects'])}; systems {', '.join(sb.systems)}")
        return sb
    if args.terrain:
        sb = Sandbox.from_png(args.terrain, mask=args.mask, air_colour=args.air_colour,
                              air_tolerance=args.air_tolerance, seed=args.seed, plugins=plugins)
        print(f"demo: terrain {sb.terrain.source}")
        return sb
    return Sandbox.generated(args.world_width, args.world_height, seed=args.seed, plugins=plugins)


def spawn_spot(sb: "Sandbox", x: float | None = None) -> tuple[float, float]:
    """Where the demo's player starts: standing on the ground near column ``x``
    (default: a quarter of the way across the world)."""
    from pixel_terrain.components import Player
    player = Player()
    return standing_spot(sb.terrain, sb.terrain.width / 4 if x is None else x, player.width, player.height)


def _print_scenes() -> None:
    import tomllib

    from pixel_terrain.systems.scenes import SCENE_DIR, list_scenes
    for name in list_scenes():
        data = tomllib.loads((SCENE_DIR / f"{name}.toml").read_text(encoding="utf-8"))
        print(f"{name:12s} {data.get('description', '')}")
        print(f"{'':12s} effects: {', '.join(data.get('effects', []))}")


class Demo:
    """One demo session: the world, the player, the camera and renderer, one frame at a time.

    ``handle(event)`` takes every pygame event (quit, demo keys, and the keyboard
    controller's keys, clicks and wheel); ``frame(elapsed)`` steps the world and
    draws; ``summary()`` is the exit line.
    """

    def __init__(self, args: argparse.Namespace, screen: "pygame.Surface", plugins: list[Any],
                 replay: Any = None) -> None:
        from pixel_terrain.systems.render import Camera, Renderer
        from pixel_terrain.systems.replay import ReplayRecorder

        self.args = args
        self.screen = screen
        self.plugins = plugins
        self.replay = replay
        self.sb: Sandbox = replay.sandbox(plugins=plugins) if replay is not None else build_world(args, plugins)
        self.camera = Camera(args.width, args.height, self.sb.terrain.width, self.sb.terrain.height)
        self.renderer = Renderer(self.sb, args.width, args.height, parallax=not args.no_parallax)
        self.keyboard: Any = None
        self.player: int | None = None
        self.running = True
        self.paused = False
        self.frames = 0
        self.said_weapon: str | None = None
        self.fps: float | None = None   # None until a whole frame has been timed
        self.sim_ms = 0.0
        if replay is not None:
            self.player = replay.controlled[0] if replay.controlled else None
        else:
            self.reset_player()
        self.recorder = ReplayRecorder(self.sb) if args.record else None

    # ------------------------------------------------------------ world
    def reset_player(self) -> None:
        """Attach the keyboard (or, headless, the script) to a player standing on the ground."""
        import esper

        from pixel_terrain.components import Controlled, Player, Position
        from pixel_terrain.systems.game import ScriptedController, entities_with, spawn_player
        from pixel_terrain.systems.input import PygameController

        sb = self.sb
        materials = offered_materials(sb)
        previous = self.keyboard
        self.keyboard = PygameController(self.camera.screen_to_world, materials=materials)
        if previous is not None:
            # A reset keeps the hand on the mouse: the aim follows it at once, held keys stay held.
            self.keyboard.take_over(previous)
        if sb.has_resource("scene"):
            players = entities_with(sb, Player, Position)
            if not players:
                self.player = None
                return
            entity, (player, position) = players[0]
            x, y = standing_spot(sb.terrain, position.x, player.width, player.height)
        else:
            entity = None
            x, y = spawn_spot(sb)
        source = (ScriptedController(headless_script(sb.terrain.width, sb.terrain.height, x, materials))
                  if self.args.headless else self.keyboard)
        if entity is None:
            self.player = spawn_player(sb, x, y, source)
            return
        with sb.world():
            position.x, position.y = x, y
            esper.add_component(entity, Controlled(source))
        self.player = entity

    def reset(self) -> None:
        self.sb.close()
        self.sb = build_world(self.args, self.plugins)
        self.camera.set_world(self.sb.terrain.width, self.sb.terrain.height)
        self.reset_player()

    # ----------------------------------------------------------- events
    def handle(self, event: "pygame.event.Event") -> None:
        import pygame

        if event.type == pygame.QUIT or (event.type == pygame.KEYDOWN and event.key == pygame.K_ESCAPE):
            self.running = False
            return
        if event.type == pygame.KEYDOWN:
            if event.key == pygame.K_p:
                self.paused = not self.paused
            elif event.key == pygame.K_n:
                self.renderer.show_normals = not self.renderer.show_normals
            elif event.key == pygame.K_r and self.replay is None and self.recorder is None:
                self.reset()
                return
        if self.keyboard is not None:
            self.keyboard.handle_event(event)

    # ------------------------------------------------------------ frame
    def say_weapon(self) -> None:
        """Print the weapon in hand when it changes (and after the first frame, which can
        take seconds while kernels compile): the console follows the HUD."""
        name = self.weapon_text().split()[0]
        if name != self.said_weapon:
            self.said_weapon = name
            print(f"demo: holding {name}", flush=True)

    def weapon_text(self) -> str:
        """The weapon in the player's hand ("none" where the world fires no weapons)."""
        from pixel_terrain.systems.game import active_weapon, fires_weapons

        weapon = active_weapon(self.sb, self.player) if self.player is not None else None
        if weapon is None or not fires_weapons(self.sb):
            return "none"
        if not weapon.magazine:
            return weapon.name
        return f"{weapon.name} {weapon.rounds}/{weapon.magazine}" + (" reloading" if weapon.rounds == 0 else "")

    def frame(self, elapsed: float | None) -> int:
        """Step (unless paused) and draw one frame; ``elapsed`` wall seconds since the last (None: first).

        Returns an exit code if the run must stop with one (a diverged replay), else 0.
        """
        from pixel_terrain.components import Player, Position
        from pixel_terrain.systems.game import entities_with
        from pixel_terrain.systems.replay import ReplayMismatch

        sb = self.sb
        if elapsed is not None and elapsed > 0:
            self.fps = 1 / elapsed if self.fps is None else 0.9 * self.fps + 0.1 / elapsed
        if self.keyboard is not None:
            self.keyboard.enabled = not self.paused
            if self.paused:
                # A click on a paused game fires nothing later; a weapon picked meanwhile stays picked.
                self.keyboard.clear_presses(keep_switch=True)
        if not self.paused:
            start = time.perf_counter()
            if self.replay is not None:
                try:
                    self.replay.play_frame(sb, self.frames)
                except ReplayMismatch as error:
                    print(f"demo: replay diverged: {error}", file=sys.stderr)
                    self.running = False
                    return 1
            else:
                # Headless runs exactly one step per frame so they are reproducible.
                feed = sb.dt if self.args.headless or elapsed is None else elapsed
                sb.advance(feed)
                if self.recorder is not None:
                    self.recorder.frame(feed)
            self.sim_ms = (time.perf_counter() - start) * 1000
        players = entities_with(sb, Player, Position)
        if players:
            _, (_, position) = players[0]
            self.camera.follow(position.x, position.y)
        else:
            self.camera.follow(sb.terrain.width / 2, sb.terrain.height / 2)
        hud = self.hud_lines()
        self.renderer.draw(self.screen, sb, self.camera, hud=hud)
        self.frames += 1
        if (self.args.headless or self.replay is not None) and self.frames >= self.args.frames:
            self.running = False
        return 0

    def hud_lines(self) -> list[str]:
        """The HUD: the standard lines, then the scene, what the player holds, and the keys.

        The weapon is named only where the world fires weapons, the spray only where it sprays.
        """
        from pixel_terrain.systems.game import fires_weapons, sprays, player_exists
        from pixel_terrain.systems.render import hud_lines

        sb = self.sb
        scene = f"scene: {sb.resource('scene')['name']}   " if sb.has_resource("scene") else ""
        if self.player is None:
            held = "no player   "
        elif not player_exists(sb, self.player):
            held = "player out (R resets)   "
        else:
            held = f"weapon: {self.weapon_text()} (wheel, Q/E)   " if fires_weapons(sb) else ""
            if sprays(sb):
                material = ("scripted" if self.args.headless or self.keyboard is None
                            else self.keyboard.spray_material)
                count = len(self.keyboard.materials) if self.keyboard is not None else 1
                keys = "1" if count == 1 else f"1-{count}"
                held += f"spray: {material} ({keys})   "
        return hud_lines(self.fps, self.sim_ms, self.renderer.render_ms, sb,
                         [f"{scene}{held}N normals  P pause  R reset  Esc quit"
                          + ("   [paused]" if self.paused else "")])

    def summary(self) -> str:
        """The exit line: frames, the census and the weapon held."""
        c = self.sb.census()
        return (f"summary: frames {self.frames}; census static {c.static} dynamic {c.dynamic} "
                f"created {c.created} destroyed {c.destroyed} escaped {c.escaped} "
                f"({'balanced' if c.balanced else 'UNBALANCED'}); weapon {self.weapon_text()}")

    def tick(self, elapsed: float | None) -> int:
        """One turn of the main loop: every queued pygame event to :meth:`handle`, then :meth:`frame`."""
        import pygame

        for event in pygame.event.get():
            self.handle(event)
            if not self.running:
                return 0
        code = self.frame(elapsed)
        pygame.display.flip()
        return code

    def run(self) -> int:
        """Frames until Esc / window close (a real window) or ``--frames`` (headless, replays)."""
        import pygame

        clock = pygame.time.Clock()
        last: float | None = None
        code = 0
        while self.running and not code:
            now = time.perf_counter()
            elapsed, last = (None if last is None else now - last), now
            code = self.tick(elapsed)
            if not self.args.headless:
                self.say_weapon()
                clock.tick(WINDOW_FPS)
        return code


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    if args.list_scenes:
        _print_scenes()
        return 0
    if not args.headless and no_display():
        print("demo: no display (or SDL's dummy video driver): running the scripted headless session "
              f"for {args.frames} frames (see --help)")
        args.headless = True
    if args.headless:
        os.environ["SDL_VIDEODRIVER"] = "dummy"
        os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    import pygame

    from pixel_terrain.systems.replay import Replay

    # Only what the demo uses: no audio device is opened (a desktop without sound stays quiet).
    pygame.display.init()
    pygame.font.init()
    screen = pygame.display.set_mode((args.width, args.height))
    pygame.display.set_caption(PROG)
    replay = None
    try:
        if args.replay:
            replay = Replay.read(args.replay)
            args.frames = len(replay.frames)
            print(f"demo: replaying {len(replay.frames)} frames from {args.replay}")
        demo = Demo(args, screen, demo_plugins(args.plugin), replay)
    except (ValueError, OSError) as error:
        print(f"demo: {error}", file=sys.stderr)
        pygame.quit()
        return 2
    if not args.headless:
        print(f"demo: window {args.width}x{args.height} open; Esc quits", flush=True)
    try:
        code = demo.run()
        if code:
            return code
        if demo.recorder is not None:
            demo.recorder.write(args.record)
            print(f"recorded {len(demo.recorder.frames)} frames to {args.record}")
        if replay is not None:
            print(f"replay verified: {demo.frames} frames with identical state hashes")
        if args.headless:
            shot = screenshot_path(args.screenshot)
            pygame.image.save(screen, str(shot))
            print(f"screenshot: {shot}")
        print(demo.summary(), flush=True)
    finally:
        demo.sb.close()
        pygame.quit()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
