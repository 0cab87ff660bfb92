"""Scenario sizes: ``FULL`` (the committed docs), ``QUICK`` (``--quick``) and the tests'
``TINY``.  Every size of every knob lives here, so that the three runs differ only in
how much they measure, never in what: the same settings (so the same picks can win), the
same rules, smaller scenes and fewer repeats."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass


@dataclass(frozen=True)
class Config:
    name: str
    repeats: int                                  # interleaved timing rounds (>= 5 but in tests)
    seeds: int                                    # seeds / throw sets per error (>= 5 but in tests)
    # the shared suite (every setting's cost): simulated seconds of each scene and its sizes
    suite_seconds: float
    pour_rate: float                              # sand pixels per simulated second
    pour_world: tuple[int, int]
    box_world: tuple[int, int]
    box_pixels: int
    blast_world: tuple[int, int]
    blast_radius: float
    slope_world: tuple[int, int]
    slope_pixels: int
    huge_worlds: tuple[tuple[int, int], ...]      # three sizes, the same activity in each
    # integrator x dt
    dts: tuple[float, ...]
    throw_pixels: int
    bounce_pixels: int
    bounce_seconds: float
    bounce_dts: tuple[float, ...]                 # energy only, up to the largest dt accepted
    # traversal
    traversal_pixels: int
    traversal_world: int
    # normal window
    normal_radii: tuple[int, ...]
    slope_angles: tuple[float, ...]
    slope_length: int
    noise_fraction: float
    # destruction resolution
    resolutions: tuple[int, ...]
    blast_radii: tuple[float, ...]
    crater_world: tuple[int, int]
    crater_blasts: int
    crater_seeds: int                             # seeds per set (two sets at resolution 1)
    crater_settle_seconds: float
    # settle
    pour_pixels: int
    pour_seconds: float
    settle_dts: tuple[float, ...]                 # dt x settle: time to rest against dt
    column_height: int                            # the freed column (flow speed)
    # substeps x max_steps_per_advance on an overloaded clock
    substep_dts: tuple[float, ...]
    step_caps: tuple[int, ...]
    substep_frames: int
    # crater x debris
    ejecta_world: tuple[int, int]
    ejecta_radius: float
    ejecta_seconds: float


FULL = Config(
    name="full", repeats=7, seeds=6,
    suite_seconds=0.25, pour_rate=600.0, pour_world=(240, 160), box_world=(192, 144), box_pixels=240,
    blast_world=(448, 192), blast_radius=18.0, slope_world=(320, 180), slope_pixels=240,
    huge_worlds=((384, 192), (768, 384), (1536, 768)),
    dts=(1 / 30, 1 / 60, 1 / 120, 1 / 240, 1 / 480), throw_pixels=300,
    bounce_pixels=16, bounce_seconds=6.0, bounce_dts=(1 / 15, 0.25, 1.0),
    traversal_pixels=3000, traversal_world=768,
    normal_radii=(1, 2, 3, 4, 5, 6), slope_angles=tuple(float(a) for a in range(0, 50, 5)),
    slope_length=200, noise_fraction=0.2,
    resolutions=(1, 2, 3, 4), blast_radii=(16.0, 40.0), crater_world=(768, 320), crater_blasts=5,
    crater_seeds=8, crater_settle_seconds=2.0,
    pour_pixels=1200, pour_seconds=2.5, settle_dts=(1 / 30, 1 / 60, 1 / 120, 1 / 240),
    column_height=265,
    substep_dts=(1 / 60, 1 / 120, 1 / 240), step_caps=(1, 2, 4, 8, 16), substep_frames=48,
    ejecta_world=(1000, 360), ejecta_radius=45.0, ejecta_seconds=2.5,
)

QUICK = dataclasses.replace(
    FULL, name="quick", repeats=5, seeds=5,
    suite_seconds=0.1, pour_world=(160, 130), box_world=(128, 96), box_pixels=80,
    blast_world=(256, 128), blast_radius=12.0, slope_world=(192, 112), slope_pixels=80,
    huge_worlds=((160, 80), (320, 160), (640, 320)),
    dts=(1 / 30, 1 / 60, 1 / 120, 1 / 240), throw_pixels=48,
    bounce_pixels=6,
    traversal_pixels=800, traversal_world=384,
    slope_length=120,
    blast_radii=(16.0, 40.0), crater_world=(480, 224), crater_blasts=3, crater_seeds=5,
    crater_settle_seconds=1.2,
    pour_pixels=400, pour_seconds=1.2, settle_dts=(1 / 30, 1 / 60, 1 / 120), column_height=120,
    substep_frames=24,
    ejecta_world=(640, 240), ejecta_radius=28.0, ejecta_seconds=1.5,
)

# For the tests: every code path, in a second or two per knob.  Not for numbers.
TINY = dataclasses.replace(
    QUICK, name="tiny", repeats=2, seeds=2,
    suite_seconds=0.05, pour_world=(96, 80), box_world=(64, 64), box_pixels=20, blast_world=(128, 80),
    blast_radius=8.0, slope_world=(128, 80), slope_pixels=20, huge_worlds=((96, 64), (128, 96), (192, 128)),
    dts=(1 / 30, 1 / 120), throw_pixels=12,
    bounce_pixels=3, bounce_seconds=1.0, bounce_dts=(0.25,),
    traversal_pixels=200, traversal_world=256,
    normal_radii=(1, 3), slope_angles=(0.0, 30.0, 45.0), slope_length=60,
    resolutions=(1, 2), blast_radii=(8.0,), crater_world=(160, 96), crater_blasts=2, crater_seeds=2,
    crater_settle_seconds=0.6,
    pour_pixels=120, pour_seconds=0.5, settle_dts=(1 / 60, 1 / 120), column_height=40,
    substep_dts=(1 / 60, 1 / 240), step_caps=(1, 8), substep_frames=6,
    ejecta_world=(240, 96), ejecta_radius=10.0, ejecta_seconds=0.5,
)

CONFIGS = {c.name: c for c in (FULL, QUICK, TINY)}
