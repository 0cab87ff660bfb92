"""A reactive material plugin: glass shatters around any blast that touches it."""

import numpy as np

from pixel_terrain.engine.events import EXPLOSION
from pixel_terrain.engine.materials import pack_bgra
from pixel_terrain.engine.schedule import EXPLOSION_REACTIONS, Phase, system

REACH = 2.0  # glass within REACH x the blast radius shatters


@system(phase=Phase.EXPLODE, reads=(EXPLOSION, "materials"), writes=("terrain", "pixels"),
        in_sets=(EXPLOSION_REACTIONS,))
def shatter_glass(sb) -> None:
    """Every blast that carved glass turns the glass around it into falling shards."""
    glass = sb.materials.resolve("glass")
    t = sb.terrain
    for blast in sb.events.read(EXPLOSION, "glass"):
        if not blast["carved"].get("glass"):
            continue
        reach = REACH * blast["radius"]
        x0, x1 = max(int(blast["x"] - reach), 0), min(int(blast["x"] + reach) + 1, t.width)
        y0, y1 = max(int(blast["y"] - reach), 0), min(int(blast["y"] + reach) + 1, t.height)
        if x0 >= x1 or y0 >= y1:
            continue
        ys, xs = np.mgrid[y0:y1, x0:x1]
        cells = (xs + ys * t.width).reshape(-1)
        cells = cells[t.material[cells] == glass]
        colours = t.colour[cells]
        t.write(cells, 0, 0)  # static -> moving: the ledger's total does not change
        sb.pixels.add(cells % t.width + 0.5, cells // t.width + 0.5, 0.0, 0.0, glass, colours, 1)


def register(sandbox) -> None:
    sandbox.materials.add("glass", (pack_bgra(180, 220, 230), pack_bgra(200, 236, 244)),
                          stickiness=300.0, bounciness=0.6, strength=0.0)
    sandbox.add_system(shatter_glass)
