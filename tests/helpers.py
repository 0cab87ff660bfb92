"""Shared test helpers: the checks and small builders more than one test module needs.

Hypothesis strategies live in ``strategies.py``; this module holds plain functions:

* the accounting and sanity checks every sandbox must pass (``ledger_balances``,
  ``assert_ledger_balances``, ``assert_pixels_sane``, ``assert_sane``);
* lockstep comparison of a sandbox and its loaded copy (``assert_continue_alike``);
* schedule specs for ordering tests (``noop_system``, ``spec``, ``schedule_names``);
* writing a small file into a test's temporary folder (``write_file``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.ecs.schedule import Phase, SystemSpec, build_schedule

from strategies import buried_but_not_waiting

PIXEL_COLUMNS = ("x", "y", "prev_x", "prev_y", "vx", "vy")


# ------------------------------------------------------------ accounting and sanity
def solid_cells(sb: Sandbox) -> int:
    """Solid terrain cells, counted afresh from the material grid."""
    return int(np.count_nonzero(sb.terrain.material_grid()))


def ledger_balances(sb: Sandbox) -> bool:
    """static + dynamic == created - destroyed - escaped, static and dynamic counted afresh
    (not taken from the census, whose own counters are what is being checked)."""
    static = int(np.count_nonzero(sb.terrain.material))
    dynamic = int(np.asarray(sb.pixels.mass, dtype=np.int64).sum())
    return static + dynamic == sb.ledger.created - sb.ledger.destroyed - sb.ledger.escaped


def assert_ledger_balances(sb: Sandbox) -> None:
    """The ledger balances, counted afresh, and the census agrees with the fresh counts."""
    static = solid_cells(sb)
    dynamic = int(np.asarray(sb.pixels.mass, dtype=np.int64).sum())
    ledger = sb.ledger
    assert static + dynamic == ledger.created - ledger.destroyed - ledger.escaped, (
        f"ledger imbalance: static={static} dynamic={dynamic} created={ledger.created} "
        f"destroyed={ledger.destroyed} escaped={ledger.escaped}")
    census = sb.census()
    assert (census.static, census.dynamic) == (static, dynamic)
    assert census.balanced and census.imbalance == 0
    assert min(ledger.created, ledger.destroyed, ledger.escaped) >= 0


def assert_pixels_sane(sb: Sandbox) -> None:
    """Every pixel column finite, every mass at least 1, no moving pixel inside solid."""
    pixels = sb.pixels
    for name in PIXEL_COLUMNS:
        column = np.asarray(getattr(pixels, name))
        assert np.isfinite(column).all(), (f"non-finite {name}", column[~np.isfinite(column)])
    if len(pixels):
        assert (np.asarray(pixels.mass) >= 1).all()
        assert not buried_but_not_waiting(sb), "moving pixels inside solid (and not waiting)"


def assert_sane(sb: Sandbox) -> None:
    """The invariants every sandbox keeps after every call: the census balances and
    matches fresh counts, the pixels are sane, the terrain's derived tables are consistent."""
    census = sb.census()
    assert census.balanced, census
    assert census.static == int(np.count_nonzero(sb.terrain.material)), census
    assert census.dynamic == int(np.asarray(sb.pixels.mass).sum()), census
    assert_pixels_sane(sb)
    sb.terrain.check_consistency()


def assert_continue_alike(sb: Sandbox, copy: Sandbox, steps: int) -> None:
    """``copy`` (a loaded save of ``sb``) has ``sb``'s state hash now and after each of
    ``steps`` steps taken by both."""
    assert copy.state_hash() == sb.state_hash()
    for k in range(steps):
        sb.step()
        copy.step()
        assert copy.state_hash() == sb.state_hash(), f"diverged after {k + 1} steps"


# ------------------------------------------------------------ schedule specs
def noop_system(sb: Sandbox) -> None:  # pragma: no cover - never run
    pass


def spec(name: str, phase: Phase = Phase.INTEGRATE, **ordering: Any) -> SystemSpec:
    """A spec of a system that does nothing; ``reads``/``writes``/``after``/... as iterables."""
    return SystemSpec(name=name, phase=phase, fn=noop_system, **{k: tuple(v) for k, v in ordering.items()})


def schedule_names(specs: Any, **options: Any) -> list[str]:
    """The system names of the schedule built from ``specs``, in running order."""
    return [s.name for s in build_schedule(specs, **options)]


# ------------------------------------------------------------ files
def write_file(folder: Path, text: str | bytes, name: str = "scene.toml") -> Path:
    """Write ``text`` (UTF-8) or bytes to ``folder / name``; returns the path."""
    path = Path(folder) / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return path
