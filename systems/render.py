"""Drawing a Sandbox with pygame: terrain, moving pixels and a HUD (one of the two pygame modules).

The terrain's colour array is packed B,G,R,A, the memory layout of a pygame
alpha surface, so a view of the world becomes an image by a plain copy -- no
per-pixel conversion.  Moving pixels are written into the same frame buffer by
one fancy-indexed assignment.
"""

from __future__ import annotations

import numpy as np
import pygame

from engine.sandbox import Sandbox

SKY_COLOUR = 0xFF1E1E30  # packed B,G,R,A: a dark blue night sky


class Renderer:
    """Composes a ``view_width`` × ``view_height`` window onto the world."""

    def __init__(self, view_width: int, view_height: int) -> None:
        self.view_width = view_width
        self.view_height = view_height
        self.frame = np.empty((view_height, view_width), dtype=np.uint32)
        self._font: pygame.font.Font | None = None

    def compose(self, sb: Sandbox, camera_x: int = 0, camera_y: int = 0) -> np.ndarray:
        """Fill ``self.frame`` (packed B,G,R,A) with the world seen from the camera."""
        terrain = sb.terrain
        frame = self.frame
        frame.fill(SKY_COLOUR)
        x0, y0 = max(camera_x, 0), max(camera_y, 0)
        x1 = min(camera_x + self.view_width, terrain.width)
        y1 = min(camera_y + self.view_height, terrain.height)
        if x0 < x1 and y0 < y1:
            colours = terrain.colour_grid()[y0:y1, x0:x1]
            target = frame[y0 - camera_y:y1 - camera_y, x0 - camera_x:x1 - camera_x]
            np.copyto(target, colours, where=colours != 0)
        pixels = sb.pixels
        if len(pixels):
            px = np.floor(pixels.x).astype(np.int64) - camera_x
            py = np.floor(pixels.y).astype(np.int64) - camera_y
            seen = (px >= 0) & (px < self.view_width) & (py >= 0) & (py < self.view_height)
            frame[py[seen], px[seen]] = pixels.colour[seen] | np.uint32(0xFF000000)
        return frame

    def draw(self, surface: pygame.Surface, sb: Sandbox, camera_x: int = 0, camera_y: int = 0) -> None:
        frame = self.compose(sb, camera_x, camera_y)
        image = pygame.image.frombuffer(frame, (self.view_width, self.view_height), "BGRA")
        surface.blit(image, (0, 0))

    def draw_hud(self, surface: pygame.Surface, lines: list[str]) -> None:
        if self._font is None:
            self._font = pygame.font.Font(None, 22)
        y = 6
        for line in lines:
            text = self._font.render(line, True, (240, 240, 240))
            shadow = self._font.render(line, True, (0, 0, 0))
            surface.blit(shadow, (9, y + 1))
            surface.blit(text, (8, y))
            y += 20
