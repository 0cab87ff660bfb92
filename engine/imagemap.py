"""Documented import path, kept for plugins: the module lives in
:mod:`pixel_terrain.engine.io.imagemap`."""

from pixel_terrain.engine.io.imagemap import *  # noqa: F401,F403
