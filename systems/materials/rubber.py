"""Rubber: a bouncy surface (its id is assigned by the material table).

A pixel that hits static rubber sticks only when slower than ``surface_stickiness``
(50 px/s at the contact point) -- against 1500-2000 px/s on dirt or sand -- so almost
everything bounces, keeping ``surface_bounciness`` (90 %) of its contact speed.
Sprayed rubber pixels are bouncy on surfaces without a rule of their own too (the
same 50 px/s and 0.9).  Blasts leave 30 % of it.  No system is needed: the core
respond reads the surface rules from the material table.

Why 50 px/s: it is what the bounciness implies.  A bounce gains nothing (the pixel is
put back where it met the surface with the speed it has there), so each bounce on a
floor keeps ``b`` of the speed and ``b²`` of the kinetic energy, and a pixel bounces
until it is slower than the threshold.  A rebound lower than one pixel cannot be
seen on the grid: ``(b·v)² / (2g) < 1 px`` for ``v < sqrt(2g)/b`` = 49 px/s at the
default gravity (980 px/s²) and ``b = 0.9``, hence 50.  (The seed's rule put bounced
pixels at the cell centre with their end-of-step speed, gaining up to a pixel of
height per bounce, and needed 200 px/s to hide the resulting floor cycle.)
"""

from __future__ import annotations

from pixel_terrain.engine.world.materials import pack_bgra

NAME = "rubber"
PALETTE = (pack_bgra(46, 44, 52), pack_bgra(38, 36, 44), pack_bgra(56, 52, 62))
PROPERTIES = dict(stickiness=50.0, bounciness=0.9, strength=0.3, surface_stickiness=50.0, surface_bounciness=0.9)


def register(sandbox) -> None:
    """Add rubber to ``sandbox.materials`` (the table assigns its id)."""
    sandbox.materials.add(NAME, PALETTE, **PROPERTIES)
