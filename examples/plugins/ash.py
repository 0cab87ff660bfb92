"""A material plugin: ash, which crumbles and falls when nothing holds it from below."""

import numpy as np

from pixel_terrain.engine.materials import pack_bgra
from pixel_terrain.engine.schedule import EXPLOSION_REACTIONS, Phase, system


@system(phase=Phase.EXPLODE, reads=("materials",), writes=("terrain", "pixels"), in_sets=(EXPLOSION_REACTIONS,))
def crumble_ash(sb) -> None:
    """Every 10th step, ash with air right below it becomes a falling pixel."""
    ash = sb.materials.resolve("ash")
    if sb.clock.steps % 10 or not sb.terrain.solid_count_by_material()[ash]:
        return  # cost nothing while there is no ash
    t = sb.terrain
    cells = np.flatnonzero(t.material == ash)
    below = cells + t.width
    loose = cells[(below < t.material.size) & (t.material[np.minimum(below, t.material.size - 1)] == 0)]
    colours = t.colour[loose]
    t.write(loose, 0, 0)  # static -> moving: the ledger's total does not change
    sb.pixels.add(loose % t.width + 0.5, loose // t.width + 0.5, 0.0, 0.0, ash, colours, 1)


def register(sandbox) -> None:
    sandbox.materials.add("ash", (pack_bgra(90, 90, 96), pack_bgra(70, 70, 76)),
                          stickiness=600.0, bounciness=0.2, strength=0.0)  # the table assigns the id
    sandbox.add_system(crumble_ash)
