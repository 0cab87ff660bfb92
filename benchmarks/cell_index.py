"""Finding one material's cells: ``Terrain.cells_of`` against a scan of the world.

    python -m benchmarks.cell_index [--width 4096] [--height 2048] [--cells 96] [--repeat 200]

A world whose lower quarter is dirt holds a small patch of sand (``--cells`` of it, a
per-step material such as acid would be as few).  It prints the time of a full scan
(``np.flatnonzero(material == sand)``), of ``cells_of(sand)`` (the index the write
bookkeeping keeps), and of a small write (8 cells out and back) with and without the
index watching, which is what the index costs every write.  Timings are printed, never
asserted (tests/test_plugin_api.py holds the index to a full scan on every kernel path).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np

from pixel_terrain.engine.sandbox import Sandbox


def per_call_ms(fn: Callable[[], object], repeat: int) -> float:
    start = time.perf_counter()
    for _ in range(repeat):
        fn()
    return 1e3 * (time.perf_counter() - start) / repeat


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--width", type=int, default=4096)
    parser.add_argument("--height", type=int, default=2048)
    parser.add_argument("--cells", type=int, default=96)
    parser.add_argument("--repeat", type=int, default=200)
    args = parser.parse_args(argv)
    wide = max(1, min(args.cells, 12))
    high = -(-args.cells // wide)
    with Sandbox(args.width, args.height, plugins=[], kernels="vector") as sb:
        terrain = sb.terrain
        sb.paint_rect(0, args.height * 3 // 4, args.width, args.height // 4, "dirt")
        sand = sb.materials.resolve("sand")
        sb.paint_rect(100, args.height * 3 // 4 - high, wide, high, "sand")
        probe = np.flatnonzero(terrain.material == sand)[:8]

        def write_back() -> None:
            terrain.write(probe, 0, 0)
            terrain.write(probe, sand, 1)

        unwatched = per_call_ms(write_back, args.repeat)
        terrain.cells_of(sand)  # watched from here on
        scan = per_call_ms(lambda: np.flatnonzero(terrain.material == sand), args.repeat)
        indexed = per_call_ms(lambda: terrain.cells_of(sand), args.repeat)
        watched = per_call_ms(write_back, args.repeat)
        print(f"{args.width}x{args.height}, {len(terrain.cells_of(sand))} sand cells")
        print(f"  full scan          {scan:9.4f} ms")
        print(f"  cells_of           {indexed:9.4f} ms   ({scan / indexed:,.0f}x faster)")
        print(f"  8-cell write twice {unwatched:9.4f} ms unwatched, {watched:.4f} ms watched")


if __name__ == "__main__":
    main()
