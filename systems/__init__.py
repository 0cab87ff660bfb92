"""Everything optional, one floor above the engine: the game layer, weapons, materials,
emitters, scenes, replays, and the two pygame modules (``render``, ``input``).

pygame prints a banner when it is first imported; a game built on these systems should not
(its players never asked for it), so it is turned off here, before either pygame module can
import pygame.  An explicit ``PYGAME_HIDE_SUPPORT_PROMPT`` in the environment still wins.
"""

import os

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
