"""Keyboard and mouse to intents (one of the two pygame modules; the other is render).

:class:`PygameController` is an :class:`components.IntentSource`: each step the
input phase asks it for the player's :class:`components.Intent`.  The demo feeds it
*every* pygame event (:meth:`PygameController.handle_event`); it keeps the held
keys and buttons from those events, so the game systems never see pygame and a
test can drive it with posted events.

Presses are *latched*: a key tap or a click that starts and ends between two steps
(shorter than a frame) still jumps or fires once, in the next step.  Q/E and the
mouse wheel pick the previous / next weapon; 1..n pick the spray material among
``materials`` (the ones the world loads).  Discrete demo keys (pause, reset,
normals, quit) are the demo's.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from collections.abc import Callable, Sequence

import pygame

from pixel_terrain.components import Intent

LEFT_KEYS = (pygame.K_a, pygame.K_LEFT)
RIGHT_KEYS = (pygame.K_d, pygame.K_RIGHT)
JUMP_KEYS = (pygame.K_w, pygame.K_SPACE, pygame.K_UP)
MATERIAL_KEYS = {pygame.K_1: 0, pygame.K_2: 1, pygame.K_3: 2, pygame.K_4: 3, pygame.K_5: 4, pygame.K_6: 5,
                 pygame.K_7: 6, pygame.K_8: 7, pygame.K_9: 8}
FIRE_BUTTON = 1
SPRAY_BUTTON = 3


@dataclass
class PygameController:
    """WASD/arrows to move, W/space/up to jump, left mouse fires, right mouse sprays.

    ``screen_to_world`` maps the mouse position to world coordinates (the camera).
    ``materials`` are the spray materials keys 1..n pick (the first is the default).
    """

    screen_to_world: Callable[[int, int], tuple[float, float]]
    materials: Sequence[str] = ("sand",)
    spray_material: str = ""
    enabled: bool = True
    pending_switch: int = 0   # wheel / Q,E presses since the last step
    held_keys: set[int] = field(default_factory=set)
    held_buttons: set[int] = field(default_factory=set)
    mouse: tuple[int, int] = (0, 0)
    # Presses seen since the last step, so a press released before that step still counts once.
    _tapped_keys: set[int] = field(default_factory=set)
    _tapped_buttons: set[int] = field(default_factory=set)
    _last: Intent = field(default_factory=Intent)

    def __post_init__(self) -> None:
        self.materials = tuple(self.materials)
        if not self.materials:
            raise ValueError("materials must name at least one spray material")
        if not self.spray_material:
            self.spray_material = self.materials[0]
        elif self.spray_material not in self.materials:
            raise ValueError(f"spray_material must be one of {list(self.materials)}, got {self.spray_material!r}")

    def handle_event(self, event: pygame.event.Event) -> None:
        """Feed one pygame event (the demo passes every event of its queue)."""
        kind = event.type
        if kind == pygame.KEYDOWN:
            self.held_keys.add(event.key)
            self._tapped_keys.add(event.key)
            if event.key in (pygame.K_q, pygame.K_e):
                self.pending_switch += -1 if event.key == pygame.K_q else 1
            elif event.key in MATERIAL_KEYS and MATERIAL_KEYS[event.key] < len(self.materials):
                self.spray_material = self.materials[MATERIAL_KEYS[event.key]]
        elif kind == pygame.KEYUP:
            self.held_keys.discard(event.key)
        elif kind == pygame.MOUSEBUTTONDOWN:
            self.mouse = tuple(event.pos)
            self.held_buttons.add(event.button)
            self._tapped_buttons.add(event.button)
        elif kind == pygame.MOUSEBUTTONUP:
            self.mouse = tuple(event.pos)
            self.held_buttons.discard(event.button)
        elif kind == pygame.MOUSEMOTION:
            self.mouse = tuple(event.pos)
        elif kind == pygame.MOUSEWHEEL and event.y:
            self.pending_switch += -1 if event.y > 0 else 1
        elif kind == pygame.WINDOWFOCUSLOST:
            # Releases that happen while another window has focus never arrive.
            self.held_keys.clear()
            self.held_buttons.clear()

    def clear_presses(self, *, keep_switch: bool = False) -> None:
        """Forget presses not yet consumed by a step (the demo calls it while paused).

        ``keep_switch``: weapon picks (Q/E, wheel) are kept for the next step that runs,
        so a weapon chosen while paused is in hand when play resumes.
        """
        self._tapped_keys.clear()
        self._tapped_buttons.clear()
        if not keep_switch:
            self.pending_switch = 0

    def take_over(self, previous: "PygameController") -> None:
        """Continue from ``previous`` (the demo's reset): the mouse where it is, held keys and
        buttons held, the spray material if this world offers it."""
        self.mouse = previous.mouse
        self.held_keys = set(previous.held_keys)
        self.held_buttons = set(previous.held_buttons)
        if previous.spray_material in self.materials:
            self.spray_material = previous.spray_material

    def _down(self, keys: Sequence[int]) -> bool:
        return any(k in self.held_keys or k in self._tapped_keys for k in keys)

    def intent(self, sandbox: object, entity: int) -> Intent:
        """This step's intent from the held keys and buttons and the latched presses (then forgotten)."""
        if not self.enabled:
            self.clear_presses(keep_switch=True)
            return Intent(aim_x=self._last.aim_x, aim_y=self._last.aim_y)
        aim_x, aim_y = self.screen_to_world(*self.mouse)
        move = int(self._down(RIGHT_KEYS)) - int(self._down(LEFT_KEYS))
        buttons = self.held_buttons | self._tapped_buttons
        self._last = Intent(move=move, jump=self._down(JUMP_KEYS), aim_x=float(aim_x), aim_y=float(aim_y),
                            fire=FIRE_BUTTON in buttons, spray=SPRAY_BUTTON in buttons,
                            spray_material=self.spray_material, switch=self.pending_switch)
        self.clear_presses()
        return self._last


__all__ = ["MATERIAL_KEYS", "PygameController"]
