"""A two-player hot-seat duel: turns, health, knockback.  The last one standing wins.

``python examples/duel.py [--frames N] [--screenshot OUT.png]``: on your turn A/D run, W jumps, the mouse aims, a
click fires once (Q/E switch); the turn passes 2.5 s after it, or after 15 s.  Headless, a bot plays both."""

import argparse
import os
import time

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")  # no banner on import

import esper  # noqa: E402
import pygame  # noqa: E402

from pixel_terrain import Sandbox  # noqa: E402
from pixel_terrain.components import Intent, Position  # noqa: E402
from pixel_terrain.engine.physics import physics_plugin  # noqa: E402
from pixel_terrain.systems.game import game_plugin, spawn_player  # noqa: E402
from pixel_terrain.systems.health import alive_players, health_plugin, hud_text  # noqa: E402
from pixel_terrain.systems.input import PygameController  # noqa: E402
from pixel_terrain.systems.render import Renderer, hud_lines  # noqa: E402
from pixel_terrain.systems.weapons import grenade, rifle  # noqa: E402

W, H, TURN, AFTER_SHOT = 960, 540, 15.0, 2.5   # world and window size (px), a turn and the wait after its shot (s)


class HotSeat:
    """Both players' intent source: the hand (keyboard or bot) drives whoever's turn it is, one shot a turn."""
    def __init__(self, hand) -> None:
        self.hand, self.players, self.turn, self.clock, self.shot = hand, [], 0, 0.0, None

    def intent(self, sb: Sandbox, entity: int) -> Intent:
        if entity != self.players[self.turn % 2]:
            return Intent()                                   # the other player waits
        intent = self.hand(sb, entity) if self.hand else self.bot(sb, entity)
        intent.fire = intent.fire and self.shot is None
        self.shot = self.clock if intent.fire else self.shot
        return intent

    def bot(self, sb: Sandbox, entity: int) -> Intent:   # the headless hand: lob a shot at the other player
        with sb.world():
            me, target = (esper.component_for_entity(p, Position) for p in (entity, self.players[self.turn % 2 - 1]))
        return Intent(aim_x=target.x, aim_y=target.y - 0.1 * abs(target.x - me.x), fire=True)  # bullets fall


def main(argv: list[str] | None = None) -> str:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--frames", type=int, default=900, help="frames to run without a display")
    parser.add_argument("--screenshot", help="write the last frame to this PNG")
    args, headless = parser.parse_args(argv), os.environ.get("SDL_VIDEODRIVER") == "dummy"
    pygame.display.init()  # only the display (the HUD starts its fonts): no audio device is opened
    screen = pygame.display.set_mode((W, H))
    with Sandbox(W, H, seed=3, plugins=[physics_plugin, game_plugin, health_plugin, rifle, grenade]) as sb:
        sb.paint_rect(0, 430, W, 110, "dirt")                  # a dirt field (blasts dig craters) ...
        sb.paint_rect(0, 520, W, 20, "rock")                   # ... on rock
        renderer, clock, running = Renderer(sb, W, H), pygame.time.Clock(), True
        keyboard = PygameController(lambda x, y: (x, y))      # the window shows the whole world at (0, 0)
        seat = HotSeat(None if headless else keyboard.intent)
        seat.players = [spawn_player(sb, x, 422, seat) for x in (120, W - 120)]
        while running and len(alive_players(sb)) > 1 and not (headless and sb.clock.steps >= args.frames):
            for event in pygame.event.get():
                running &= not (event.type == pygame.QUIT or getattr(event, "key", None) == pygame.K_ESCAPE)
                keyboard.handle_event(event)
            start = time.perf_counter()
            seat.clock += sb.advance(sb.dt if headless else clock.tick(60) / 1000) * sb.dt
            sim_ms = (time.perf_counter() - start) * 1000
            if seat.clock > TURN or (seat.shot is not None and seat.clock - seat.shot > AFTER_SHOT):
                seat.turn, seat.clock, seat.shot = seat.turn + 1, 0.0, None   # the next player's turn
            hud = [f"turn {seat.turn + 1}: P{seat.turn % 2 + 1}'s, {TURN - seat.clock:4.1f} s left"]   # + health
            renderer.draw(screen, sb, hud=hud_lines(clock.get_fps() or None, sim_ms, renderer.render_ms, sb, hud))
            pygame.display.flip()
        line = f"duel: turn {seat.turn + 1}, {hud_text(sb)}"  # "health: P1 40  P2 out": P1 won
    if args.screenshot:
        pygame.image.save(screen, args.screenshot)
    pygame.quit()
    return line


if __name__ == "__main__":
    print(main())
