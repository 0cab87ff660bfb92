"""Keyboard and mouse to intents (one of the two pygame modules; the other is render).

:class:`PygameController` is an :class:`components.IntentSource`: each step the
input phase asks it for the player's :class:`components.Intent`.  It reads the held
keys and mouse buttons, so the game systems never see pygame.  Discrete keys (pause,
reset, material choice) are handled by the demo from the event queue.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Sequence

import pygame

from pixel_terrain.components import Intent


@dataclass
class PygameController:
    """WASD/space to move and jump, left mouse fires, right mouse sprays.

    ``screen_to_world`` maps the mouse position to world coordinates (the camera).
    """

    screen_to_world: Callable[[int, int], tuple[float, float]]
    spray_material: str = "sand"
    enabled: bool = True
    pending_switch: int = 0   # wheel / Q,E presses since the last step (events, not held keys)
    _last: Intent = field(default_factory=Intent)

    def handle_event(self, event: pygame.event.Event) -> None:
        """Feed discrete events that pick weapons: mouse wheel, Q (previous), E (next)."""
        if event.type == pygame.MOUSEWHEEL and event.y:
            self.pending_switch += -1 if event.y > 0 else 1
        elif event.type == pygame.KEYDOWN and event.key in (pygame.K_q, pygame.K_e):
            self.pending_switch += -1 if event.key == pygame.K_q else 1

    def intent(self, sandbox: object, entity: int) -> Intent:
        if not self.enabled:
            return Intent(aim_x=self._last.aim_x, aim_y=self._last.aim_y)
        keys = pygame.key.get_pressed()
        buttons = pygame.mouse.get_pressed()
        aim_x, aim_y = self.screen_to_world(*pygame.mouse.get_pos())
        move = int(keys[pygame.K_d] or keys[pygame.K_RIGHT]) - int(keys[pygame.K_a] or keys[pygame.K_LEFT])
        self._last = Intent(move=move, jump=bool(keys[pygame.K_w] or keys[pygame.K_SPACE] or keys[pygame.K_UP]),
                            aim_x=aim_x, aim_y=aim_y, fire=bool(buttons[0]), spray=bool(buttons[2]),
                            spray_material=self.spray_material, switch=self.pending_switch)
        self.pending_switch = 0
        return self._last


MATERIAL_KEYS = {pygame.K_1: 0, pygame.K_2: 1, pygame.K_3: 2, pygame.K_4: 3, pygame.K_5: 4, pygame.K_6: 5}


def material_for_key(key: int, available: Sequence[str], current: str) -> str:
    """The spray material a number key picks among the ``available`` ones (the world's);
    a key beyond them keeps ``current``, so the demo never offers a material the world lacks."""
    index = MATERIAL_KEYS.get(key)
    return available[index] if index is not None and index < len(available) else current
