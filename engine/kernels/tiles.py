"""Dirty-tile upload: copy the terrain's colour tiles flagged dirty into a renderer's buffer.

:func:`upload_tiles_scalar` is the one-pass twin the renderer runs on the compiled path
(:class:`~pixel_terrain.systems.render.Renderer.sync`): for every flagged tile, in row-major
order, it copies the tile's colour rows into the buffer, records whether the tile holds
any opaque (non-zero) colour and clears the flag.  The numpy path does the same with one
slice copy per run of adjacent dirty tiles; the two leave the same buffer, flags and
opaque marks (tested through the frames they draw).
"""

from __future__ import annotations

import numpy as np

from pixel_terrain.engine.kernels.compiled import twin


@twin
def upload_tiles_scalar(colour: np.ndarray, width: int, height: int, tile: int, dirty: np.ndarray,
                        buffer: np.ndarray, opaque: np.ndarray) -> int:
    """Copy every tile flagged in ``dirty`` (``(tiles_high, tiles_wide)`` bool) from the flat
    ``colour`` grid (index ``x + y * width``) into the flat ``buffer`` of the same shape, set
    ``opaque[row, col]`` to whether the tile holds a non-zero colour and clear its flag;
    returns how many tiles were copied."""
    uploaded = 0
    for row in range(dirty.shape[0]):
        for col in range(dirty.shape[1]):
            if not dirty[row, col]:
                continue
            dirty[row, col] = False
            uploaded += 1
            x0 = col * tile
            x1 = min(x0 + tile, width)
            any_opaque = False
            for y in range(row * tile, min(row * tile + tile, height)):
                base = y * width
                for x in range(x0, x1):
                    value = colour[base + x]
                    buffer[base + x] = value
                    if value != 0:
                        any_opaque = True
            opaque[row, col] = any_opaque
    return uploaded
