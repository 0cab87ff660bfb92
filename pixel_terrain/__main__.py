"""``python -m pixel_terrain``: the demo (the same as the ``pixel-terrain`` command)."""

from pixel_terrain.demo.__main__ import main

if __name__ == "__main__":
    raise SystemExit(main())
