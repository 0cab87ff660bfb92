"""Documented import path, kept for plugins: the module lives in
:mod:`pixel_terrain.engine.ecs.events`."""

from pixel_terrain.engine.ecs.events import *  # noqa: F401,F403
