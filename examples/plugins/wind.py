"""An effect plugin: wind, which scenes turn on by listing "wind" in their effects."""

from pixel_terrain.engine.schedule import Phase, system
from pixel_terrain.systems.scenes import register_effect

GUST = 40.0  # px/s added to every moving pixel's horizontal speed per second


@system(phase=Phase.INPUT, reads=("clock",), writes=("pixels",))
def blow(sb) -> None:
    """Push every moving pixel to the right (before the integrate phase moves it)."""
    if len(sb.pixels):
        sb.pixels.column("vx")[:] += GUST * sb.dt


def register(sandbox) -> None:
    register_effect(sandbox, "wind", systems=(blow,), requires=("stick",),
                    doc="a steady wind pushes moving pixels to the right")
