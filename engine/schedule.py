"""Documented import path, kept for plugins: the module lives in
:mod:`pixel_terrain.engine.ecs.schedule`."""

from pixel_terrain.engine.ecs.schedule import *  # noqa: F401,F403
