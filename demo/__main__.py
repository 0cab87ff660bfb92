"""``python -m demo``: the seed's playable demo on a world larger than the screen.

WASD (or arrows) to run, W/space to jump, left click fires explosive bullets,
mouse wheel or Q/E picks the weapon, right click sprays pixels, 1–6 pick the
spray material (sand, dirt, rock, metal, rubber, glue: those the world has loaded,
in that order), N shows surface normals,
P pauses, R resets, Esc quits.  ``--terrain FILE.png`` plays on an image instead
of the procedural world.  With no display (or ``--headless``) a scripted player
walks, fires and sprays under SDL's dummy driver, a screenshot is written and the
census printed.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Sequence

MATERIALS = ("sand", "dirt", "rock", "metal", "rubber", "glue")


def _rgb(text: str) -> tuple[int, int, int]:
    try:
        parts = tuple(int(p) for p in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected R,G,B with each 0..255, got {text!r}") from None
    if len(parts) != 3 or not all(0 <= p <= 255 for p in parts):
        raise argparse.ArgumentTypeError(f"expected R,G,B with each 0..255, got {text!r}")
    return parts  # type: ignore[return-value]


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="python -m demo", description=__doc__.split("\n\n")[0].strip("`: "),
        epilog="Keys: WASD/arrows run, W/space jump, LMB fire, mouse wheel or Q/E weapon, RMB spray, "
               "1-6 spray material, "
               "N normals, P pause, R reset, Esc quit.")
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
                        help="key colour of air for images without alpha (default 0,0,0)")
    parser.add_argument("--scene", metavar="NAME",
                        help="build the world from a scene file (a path, or a name from --list-scenes): "
                             "only the effects it calls for are simulated")
    parser.add_argument("--list-scenes", action="store_true", help="list the shipped scenes and exit")
    parser.add_argument("--record", metavar="RUN.replay",
                        help="record the run's intents and per-frame state hashes to a replay file")
    parser.add_argument("--replay", metavar="RUN.replay",
                        help="play a recorded run back, verifying the state hash of every frame")
    parser.add_argument("--headless", action="store_true",
                        help="no window: a scripted player, the dummy video driver, a screenshot")
    parser.add_argument("--frames", type=int, default=180, help="frames to run headless (default 180)")
    parser.add_argument("--screenshot", default="demo-shot.png", metavar="OUT.png",
                        help="where the headless run writes its last frame (default demo-shot.png)")
    args = parser.parse_args(argv)
    if args.frames < 1:
        parser.error("--frames must be at least 1")
    if args.mask and not args.terrain:
        parser.error("--mask needs --terrain")
    if args.record and args.replay:
        parser.error("--record and --replay exclude each other")
    if args.replay and (args.scene or args.terrain):
        parser.error("--replay rebuilds the recorded world; drop --scene/--terrain")
    if args.scene and args.terrain:
        parser.error("--scene and --terrain exclude each other (a scene names its own terrain)")
    return args


def _no_display() -> bool:
    return (not os.environ.get("SDL_VIDEODRIVER") and not os.environ.get("DISPLAY")
            and not os.environ.get("WAYLAND_DISPLAY") and sys.platform.startswith("linux"))


def spray_materials(sb: "object") -> tuple[str, ...]:
    """The spray materials this world has loaded, in key order (a scene loads only some)."""
    return tuple(name for name in MATERIALS if name in sb.materials)  # type: ignore[attr-defined]


def headless_script(world_width: int, world_height: int, start_x: float,
                    materials: Sequence[str] = MATERIALS):
    """The scripted player: runs right then back, jumps, fires at the ground ahead, sprays
    (cycling through ``materials``: pass :func:`spray_materials` of the world)."""
    from pixel_terrain.components import Intent

    def script(step: int) -> Intent:
        phase = (step // 150) % 2
        direction = 1 if phase == 0 else -1
        ahead = start_x + direction * 260 + step * direction
        return Intent(move=direction, jump=step % 45 == 0, aim_x=ahead, aim_y=world_height * 0.9,
                      fire=step % 40 == 20, spray=(step // 20) % 3 == 0,
                      spray_material=materials[(step // 60) % len(materials)],
                      switch=1 if step % 40 == 39 else 0)

    return script


def build_world(args: argparse.Namespace, plugins: list) -> "object":
    from pixel_terrain.engine import Sandbox
    from pixel_terrain.systems.scenes import load_scene

    if args.scene:
        sb = load_scene(args.scene)
        print(f"demo: scene {sb.scene_name}: effects {', '.join(sb.effects)}; systems {', '.join(sb.systems)}")
        return sb
    if args.terrain:
        sb = Sandbox.from_png(args.terrain, mask=args.mask, air_colour=args.air_colour,
                              seed=args.seed, plugins=plugins)
        print(f"demo: terrain {sb.terrain.source}")
        return sb
    return Sandbox.generated(args.world_width, args.world_height, seed=args.seed, plugins=plugins)


def _print_scenes() -> None:
    import tomllib

    from pixel_terrain.systems.scenes import SCENE_DIR, list_scenes
    for name in list_scenes():
        data = tomllib.loads((SCENE_DIR / f"{name}.toml").read_text(encoding="utf-8"))
        print(f"{name:12s} {data.get('description', '')}")
        print(f"{'':12s} effects: {', '.join(data.get('effects', []))}")


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    if args.list_scenes:
        _print_scenes()
        return 0
    if not args.headless and _no_display():
        print("demo: no display found; running headless (see --help)")
        args.headless = True
    if args.headless:
        os.environ["SDL_VIDEODRIVER"] = "dummy"
        os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    import pygame

    import esper

    from pixel_terrain.components import Controlled, Player, Position
    from pixel_terrain.systems.game import ScriptedController, active_weapon, entities_with, game_plugin, spawn_player
    from pixel_terrain.systems.materials import ALL_MATERIAL_PLUGINS
    from pixel_terrain.systems.weapons import ALL_WEAPON_PLUGINS
    from pixel_terrain.systems.input import MATERIAL_KEYS, PygameController, material_for_key
    from pixel_terrain.engine.physics import physics_plugin
    from pixel_terrain.systems.render import Camera, Renderer, hud_lines

    pygame.init()
    screen = pygame.display.set_mode((args.width, args.height))
    pygame.display.set_caption("destructible pixel terrain")
    plugins = [physics_plugin, game_plugin, *ALL_WEAPON_PLUGINS, *ALL_MATERIAL_PLUGINS]
    from pixel_terrain.systems.replay import Replay, ReplayMismatch, ReplayRecorder
    replay = None
    try:
        if args.replay:
            replay = Replay.read(args.replay)
            sb = replay.sandbox()
            print(f"demo: replaying {len(replay.frames)} frames from {args.replay}")
        else:
            sb = build_world(args, plugins)
    except (ValueError, OSError) as error:
        print(f"demo: {error}", file=sys.stderr)
        pygame.quit()
        return 2
    camera = Camera(args.width, args.height, sb.terrain.width, sb.terrain.height)
    renderer = Renderer(sb, args.width, args.height)
    keyboard = PygameController(camera.screen_to_world)

    def reset(sandbox) -> int | None:
        """The player the keyboard (or, headless, the script) drives; None if the scene has none."""
        if sandbox.scene_name:
            players = entities_with(sandbox, Player, Position)
            if not players:
                return None
            entity, (_, position) = players[0]
        else:
            entity, position = None, Position(sandbox.terrain.width / 4, 8)
        available = spray_materials(sandbox)
        if keyboard.spray_material not in available:
            keyboard.spray_material = available[0]
        source = (ScriptedController(headless_script(sandbox.terrain.width, sandbox.terrain.height, position.x,
                                                     available))
                  if args.headless else keyboard)
        if entity is None:
            return spawn_player(sandbox, position.x, position.y, source)
        with sandbox.world():
            esper.add_component(entity, Controlled(source))
        return entity

    try:
        if replay is not None:
            player = replay.controlled[0] if replay.controlled else None
            args.frames = len(replay.frames)
        else:
            player = reset(sb)
        recorder = ReplayRecorder(sb) if args.record else None
        paused = False
        sim_ms = 0.0
        fps = 0.0
        frame = 0
        last = time.perf_counter()
        running = True
        while running:
            now = time.perf_counter()
            elapsed, last = now - last, now
            fps = 0.9 * fps + 0.1 / max(elapsed, 1e-6)
            for event in pygame.event.get():
                if event.type == pygame.QUIT or (event.type == pygame.KEYDOWN and event.key == pygame.K_ESCAPE):
                    running = False
                elif event.type == pygame.KEYDOWN:
                    if event.key == pygame.K_p:
                        paused = not paused
                    elif event.key == pygame.K_n:
                        renderer.show_normals = not renderer.show_normals
                    elif event.key == pygame.K_r and replay is None and recorder is None:
                        sb.close()
                        sb = build_world(args, plugins)
                        player = reset(sb)
                    elif event.key in MATERIAL_KEYS:
                        keyboard.spray_material = material_for_key(event.key, spray_materials(sb),
                                                                   keyboard.spray_material)
            keyboard.enabled = not paused
            if not paused:
                start = time.perf_counter()
                if replay is not None:
                    try:
                        replay.play_frame(sb, frame)
                    except ReplayMismatch as error:
                        print(f"demo: replay diverged: {error}", file=sys.stderr)
                        return 1
                else:
                    # Headless runs exactly one step per frame so they are reproducible.
                    feed = sb.dt if args.headless else elapsed
                    sb.advance(feed)
                    if recorder is not None:
                        recorder.frame(feed)
                sim_ms = (time.perf_counter() - start) * 1000
            players = entities_with(sb, Player, Position)
            if players:
                _, (_, position) = players[0]
                camera.follow(position.x, position.y)
            else:
                camera.follow(sb.terrain.width / 2, sb.terrain.height / 2)
            material = keyboard.spray_material if not args.headless else "scripted"
            weapon = active_weapon(sb, player) if player is not None else None
            weapon_text = "none" if weapon is None else weapon.name + (
                "" if not weapon.magazine else
                f" {weapon.rounds}/{weapon.magazine}" + (" reloading" if weapon.rounds == 0 else ""))
            scene = f"scene: {sb.scene_name}   " if sb.scene_name else ""
            hud = hud_lines(fps, sim_ms, renderer.render_ms, sb,
                            [f"{scene}weapon: {weapon_text} (wheel, Q/E)   spray: {material} (1-6)   "
                             f"N normals  P pause  R reset  Esc quit" + ("   [paused]" if paused else "")])
            renderer.draw(screen, sb, camera, hud=hud)
            pygame.display.flip()
            frame += 1
            if (args.headless or replay is not None) and frame >= args.frames:
                running = False
        if recorder is not None:
            recorder.write(args.record)
            print(f"recorded {len(recorder.frames)} frames to {args.record}")
        if replay is not None:
            print(f"replay verified: {frame} frames with identical state hashes")
        if args.headless:
            pygame.image.save(screen, args.screenshot)
            print(f"screenshot: {args.screenshot}")
            print(f"census after {frame} frames: {sb.census()}")
    finally:
        sb.close()
        pygame.quit()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
