"""Start-up time of the headless demo: without numba, compiled with an empty cache, warm.

    python -m benchmarks.startup [--repeats 5] [--frames 1]

Each run is a fresh ``python -m pixel_terrain.demo --headless --frames N`` process,
timed from launch to exit (wall time):

* without numba -- numba made unimportable (``kernels="auto"`` runs the numpy path):
  the start-up before the compiled path existed;
* cold -- compiled path, ``PIXEL_TERRAIN_CACHE`` pointing at an empty directory, so
  every kernel the run calls is compiled (the first start after installing or
  changing a kernel);
* warm -- compiled path, the same cache directory again (every later start).

Medians of ``--repeats`` runs (the cold run gets a new empty directory each time) of
wall time and of CPU time (user + system, steadier on a shared machine); the output is
a markdown table, ready to paste.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

_NO_NUMBA = ("import runpy, sys; sys.modules['numba'] = None; sys.argv = ['demo'] + sys.argv[1:]; "
             "runpy.run_module('pixel_terrain.demo', run_name='__main__')")


def _time(command: list[str], env: dict[str, str], cwd: str) -> tuple[float, float]:
    """Wall seconds and CPU seconds (user + system) of one run of ``command``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(command, env=env, cwd=cwd, check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--frames", type=int, default=1)
    args = parser.parse_args(argv)
    demo_args = ["--headless", "--frames", str(args.frames)]
    base = dict(os.environ, SDL_VIDEODRIVER="dummy", SDL_AUDIODRIVER="dummy", PYGAME_HIDE_SUPPORT_PROMPT="1")
    times: dict[str, list[tuple[float, float]]] = {"without numba": [], "cold": [], "warm": []}
    with tempfile.TemporaryDirectory() as work:
        warm_cache = os.path.join(work, "warm-cache")
        env_warm = dict(base, PIXEL_TERRAIN_CACHE=warm_cache)
        _time([sys.executable, "-m", "pixel_terrain.demo", *demo_args], env_warm, work)  # fill it
        for i in range(args.repeats):
            times["without numba"].append(_time([sys.executable, "-c", _NO_NUMBA, *demo_args], base, work))
            env_cold = dict(base, PIXEL_TERRAIN_CACHE=os.path.join(work, f"cold-{i}"))
            times["cold"].append(_time([sys.executable, "-m", "pixel_terrain.demo", *demo_args], env_cold, work))
            times["warm"].append(_time([sys.executable, "-m", "pixel_terrain.demo", *demo_args], env_warm, work))
    today = statistics.median(wall for wall, _ in times["without numba"])
    today_cpu = statistics.median(cpu for _, cpu in times["without numba"])
    print(f"`python -m pixel_terrain.demo --headless --frames {args.frames}`, from launch to exit, "
          f"medians of {args.repeats} (CPU = user + system time of the process, steadier than "
          f"wall time on a busy machine):\n")
    print("| start | wall s | vs without numba | CPU s | vs without numba |")
    print("|---|---:|---:|---:|---:|")
    for name, label in (("without numba", "without numba (numpy path)"),
                        ("cold", "compiled, empty cache"), ("warm", "compiled, warm cache")):
        wall = statistics.median(w for w, _ in times[name])
        cpu = statistics.median(c for _, c in times[name])
        print(f"| {label} | {wall:.2f} | {wall - today:+.2f} | {cpu:.2f} | {cpu - today_cpu:+.2f} |")

if __name__ == "__main__":
    main()
