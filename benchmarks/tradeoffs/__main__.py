"""``python -m benchmarks.tradeoffs``: see the package docstring."""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from collections.abc import Sequence

from benchmarks.tradeoffs import CONFIGS, FULL, KNOB_KEYS, PHASES, QUICK, build, kernel_path, tasks
from benchmarks.tradeoffs import advice, chart, report
from benchmarks.tradeoffs.common import Progress

# Measured on the 2-core development machine, shared by eight sessions (load average 6-9).
DURATIONS = {"full": "about 2 minutes of CPU time, 9-10 minutes on the shared machine",
             "quick": "about 25-50 s of CPU time, 1-2 minutes on the shared machine"}

EPILOG = f"""\
runs:
  (no flag)  the full run ({FULL.repeats} repeats, {FULL.seeds} seeds; {DURATIONS['full']}): what docs/ commits
  --quick    the quick run ({QUICK.repeats} repeats, {QUICK.seeds} seeds, smaller scenes; {DURATIONS['quick']}):
             the same settings and rules, so the same picks (a test holds it to the full run's)
the committed docs: python -m benchmarks.tradeoffs --out docs --readme docs/performance.md
  and the quick run's picks: python -m benchmarks.tradeoffs --quick --out out/quick --picks docs/tradeoffs-quick.json
"""


def load_note() -> str:
    try:
        one, five, _ = os.getloadavg()
    except OSError:
        return ""
    return f"load average {one:.1f} / {five:.1f} (1 / 5 min) at the end on {os.cpu_count()} cores"


def main(argv: Sequence[str] | None = None) -> tuple[Path, Path]:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.tradeoffs", description=__doc__.split("\n")[0]
                                     + " What accuracy costs, per knob.", epilog=EPILOG,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help=f"the quick run ({DURATIONS['quick']})")
    parser.add_argument("--config", choices=sorted(CONFIGS), help=argparse.SUPPRESS)
    parser.add_argument("--out", default="out/tradeoffs", help="folder for tradeoffs.md, .png and .json")
    parser.add_argument("--only", default="", help=f"comma-separated knobs out of {', '.join(KNOB_KEYS)}")
    parser.add_argument("--readme", default=None, help="also rewrite the generated block of this page")
    parser.add_argument("--picks", default=None,
                        help="where to write the picks as JSON (default OUT/tradeoffs-<run>.json)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    config = CONFIGS[args.config] if args.config else QUICK if args.quick else FULL
    keys = tuple(k.strip() for k in args.only.split(",") if k.strip()) or KNOB_KEYS
    unknown = [k for k in keys if k not in KNOB_KEYS]
    if unknown:
        parser.error(f"--only: unknown knob(s) {unknown}; choose from {', '.join(KNOB_KEYS)}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    progress = Progress(tasks(config, keys), quiet=args.quiet)
    try:
        knobs = build(config, keys, progress)
    finally:
        progress.close()
    picks = advice.recommendations(knobs)
    rows = advice.defaults(knobs, picks)
    given = list(sys.argv[1:] if argv is None else argv)
    command = " ".join(["python -m benchmarks.tradeoffs"] + [a for a in given if a != "--quiet"])
    image = chart.draw(knobs, out / "tradeoffs.png", f"What accuracy costs ({config.name} run)")
    table = report.write(knobs, picks, rows, out, config, time.perf_counter() - start, command,
                         kernel_path(), load_note(), Path(args.picks) if args.picks else None)
    if args.readme:
        report.update_readme(Path(args.readme), report.readme_block(picks, rows, knobs))
    parts = ", ".join(f"{k} {v:.1f}" for k, v in PHASES.items())
    print(f"wrote {table} and {image} in {time.perf_counter() - start:.1f} s (CPU s: {parts})", file=sys.stderr)
    return table, image


if __name__ == "__main__":
    main()
