"""Documented import path, kept for plugins: the module lives in
:mod:`pixel_terrain.engine.kernels.raycast`."""

from pixel_terrain.engine.kernels.raycast import *  # noqa: F401,F403
