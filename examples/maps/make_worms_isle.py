"""Make ``worms-isle.png``: a Worms-style 24-bit map (RGB, no alpha, black is air), 1500 x 700.

Islands from a smooth random density field plus a downward gradient (so it has
overhangs, arches and floating rocks), a striped earth texture with stones, and
grass on every top surface.  No solid pixel is pure black.  ``python
examples/maps/make_worms_isle.py`` rewrites the file (deterministic for the seed).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

WIDTH, HEIGHT, SEED = 1500, 700, 14


def smooth_noise(rng: np.random.Generator, cells: tuple[int, int]) -> np.ndarray:
    small = rng.random(cells).astype(np.float32)
    return np.asarray(Image.fromarray(small, "F").resize((WIDTH, HEIGHT), Image.BICUBIC))


def make(seed: int = SEED) -> np.ndarray:
    rng = np.random.default_rng(seed)
    y = np.arange(HEIGHT, dtype=np.float32)[:, None] / HEIGHT
    x = np.arange(WIDTH, dtype=np.float32)[None, :] / WIDTH
    density = smooth_noise(rng, (6, 14)) + 0.7 * smooth_noise(rng, (12, 26)) + 1.7 * (y - 0.55)
    density -= 0.9 * np.exp(-((x - 0.5) / 0.04) ** 2)           # a gap between two islands
    solid = (density > 0.75) & (y < 0.97)                         # open water line at the bottom
    stripes = ((np.arange(WIDTH)[None, :] + 2 * np.arange(HEIGHT)[:, None]) // 9) % 2
    stones = smooth_noise(rng, (40, 90)) > 0.78
    rgb = np.empty((HEIGHT, WIDTH, 3), dtype=np.uint8)
    rgb[...] = np.where(stripes[..., None] == 1, (146, 96, 52), (128, 82, 44))
    rgb[stones] = (150, 140, 128)
    air_above = np.zeros_like(solid)
    for dy in range(1, 6):                                         # grass: within 5 px under air
        air_above[dy:] |= ~solid[:-dy]
    rgb[solid & air_above] = (70, 170, 60)
    rgb[~solid] = 0
    return rgb


if __name__ == "__main__":
    out = Path(__file__).with_name("worms-isle.png")
    Image.fromarray(make(), "RGB").save(out, optimize=True)
    print(f"wrote {out} ({out.stat().st_size:,} bytes)")
