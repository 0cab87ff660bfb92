"""Rubber: a bouncy surface (its id is assigned by the material table).

A pixel that hits static rubber sticks only when slower than ``surface_stickiness``
(200 px/s) -- against 1500-2000 px/s on dirt or sand -- so almost everything bounces,
keeping ``surface_bounciness`` (90 %) of its reflected speed.  Sprayed rubber pixels
are bouncy on surfaces without a rule of their own too (the same 200 px/s and 0.9).
Blasts leave 30 % of it.  No system is needed: the core respond reads the surface
rules from the material table.

Why these numbers (and not a lower threshold such as 60 px/s): a bounce puts the
pixel at the centre of the last air cell, which can lift it by up to about a pixel,
so with gravity ``g`` and bounciness ``b`` a pixel bouncing on a floor settles into a
cycle (its impact speed stays below about ``sqrt(g / (1 - b*b))``) instead of slowing
forever: 69 px/s measured here, 92 px/s for ``b = 0.95``.  And a hit whose surface
normal does not face the pixel (the edge of a 1-2 px thin feature) keeps its
velocity, so the pixel re-hits that cell every step, hitting at the fixed point
``g * dt / (1 - b)``: 163 px/s here, 327 px/s for ``b = 0.95``.  A pixel comes to rest
only if the threshold is above both, which 200 px/s is at the default gravity and
timestep (980 px/s², 1/60 s).  Much stronger gravity or longer steps need a higher
threshold (or a lower bounciness).
"""

from __future__ import annotations

from pixel_terrain.engine.materials import pack_bgra

NAME = "rubber"
PALETTE = (pack_bgra(46, 44, 52), pack_bgra(38, 36, 44), pack_bgra(56, 52, 62))
PROPERTIES = dict(stickiness=200.0, bounciness=0.9, strength=0.3, surface_stickiness=200.0, surface_bounciness=0.9)


def register(sandbox) -> None:
    """Add rubber to ``sandbox.materials`` (the table assigns its id)."""
    sandbox.materials.add(NAME, PALETTE, **PROPERTIES)
