"""Where a step's time goes: milliseconds per step in each system, fused and per phase, from one run.

    python -m benchmarks.step_profile [--only blast-small,rain-small] [--steps 200] [--repeats 3]

Runs the scenes of :mod:`benchmarks.throughput` on the compiled path twice -- the step
plan fused (``engine.fusion``) and per phase (``sb.kernels.fuses = False``) -- with
every system of the plan timed (``time.perf_counter`` around its call).  ``step glue``
is the rest of ``Sandbox.step``: the undo checkpoint, its commit, the event queue.
Steps with moving pixels and steps without (only the settling and the undo) are
averaged apart, since a scene spends most of its steps in one or the other.  Medians
of ``--repeats`` runs per row; markdown out.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time
from collections import defaultdict
from collections.abc import Callable
from unittest import mock

from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.ecs.schedule import SystemSpec
from benchmarks.throughput import SCENARIOS, run


def _timed(spec: SystemSpec, totals: dict[str, float]) -> SystemSpec:
    fn = spec.fn

    def timed(sb: Sandbox) -> None:
        start = time.perf_counter()
        try:
            fn(sb)
        finally:
            totals[spec.name] += time.perf_counter() - start

    return dataclasses.replace(spec, fn=timed)


def profile(make: Callable[[str], Sandbox], fuse: bool, steps: int) -> dict[str, float]:
    """Milliseconds per step of each system, the step glue, busy and idle steps (one run)."""
    totals: dict[str, float] = defaultdict(float)
    with make("compiled") as sb:
        sb.kernels.fuses = fuse
        plan = tuple(_timed(spec, totals) for spec in sb.step_plan)
        busy = idle = 0.0
        busy_steps = 0
        with mock.patch.object(type(sb), "step_plan", property(lambda self: plan)):
            for _ in range(steps):
                moving = len(sb.pixels)
                start = time.perf_counter()
                sb.step()
                elapsed = time.perf_counter() - start
                if moving:
                    busy += elapsed
                    busy_steps += 1
                else:
                    idle += elapsed
        total = busy + idle
        row = {name: seconds * 1e3 / steps for name, seconds in totals.items()}
        row["step glue"] = (total - sum(totals.values())) * 1e3 / steps
        row["whole step"] = total * 1e3 / steps
        row["busy step"] = busy * 1e3 / max(busy_steps, 1)
        row["idle step"] = idle * 1e3 / max(steps - busy_steps, 1)
        row["busy steps"] = busy_steps
        return row


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--only", default="blast-small,rain-small", help="comma-separated scenarios")
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    for name in [n for n in args.only.split(",") if n]:
        if name not in SCENARIOS:
            parser.error(f"unknown scenario {name!r}; choose from {list(SCENARIOS)}")
        label, make = SCENARIOS[name]
        run(make, "fused", 5)  # load the kernels before timing
        run(make, "per phase", 5)
        rows = {}
        for fuse, column in ((False, "per phase"), (True, "fused")):
            runs = [profile(make, fuse, args.steps) for _ in range(args.repeats)]
            rows[column] = {key: statistics.median(r.get(key, 0.0) for r in runs) for key in runs[0]}
        keys = list(dict.fromkeys([*rows["per phase"], *rows["fused"]]))
        print(f"\n{name} ({label}), {args.steps} steps, ms per step (medians of {args.repeats}):\n")
        print("| | per phase | fused |")
        print("|---|---:|---:|")
        for key in keys:
            cells = [f"{rows[c][key]:.3f}" if key in rows[c] else "—" for c in ("per phase", "fused")]
            if key == "busy steps":
                cells = [f"{rows[c][key]:.0f}" for c in ("per phase", "fused")]
            print(f"| {key} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
