"""Documented import path, kept for plugins: the module lives in
:mod:`pixel_terrain.engine.world.materials`."""

from pixel_terrain.engine.world.materials import *  # noqa: F401,F403
