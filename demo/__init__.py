"""The pygame demo: the ``pixel-terrain`` command, ``python -m pixel_terrain`` or ``python -m pixel_terrain.demo``."""
