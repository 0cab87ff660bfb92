"""Scenario sizes: ``FULL`` (the committed docs), ``QUICK`` (``--quick``) and the tests'
``TINY``.  Every size of every knob lives here, so that the three runs differ only in
how much they measure, never in what."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass


@dataclass(frozen=True)
class Config:
    name: str
    repeats: int                                  # interleaved timing rounds (>= 5 but in tests)
    # integrator x dt
    dts: tuple[float, ...]
    throw_pixels: int
    bounce_pixels: int
    bounce_seconds: float
    bounce_dts: tuple[float, ...]
    # traversal
    traversal_pixels: int
    traversal_world: int
    # normal window
    normal_radii: tuple[int, ...]
    slope_angles: tuple[float, ...]
    slope_length: int
    noise_fraction: float
    batch_sizes: tuple[int, ...]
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
    # substeps x max_steps_per_advance
    substep_dts: tuple[float, ...]
    step_caps: tuple[int, ...]
    substep_frames: int
    substep_pixels: int
    # kernels
    kernel_pixels: int
    kernel_steps: int
    # crater x debris
    ejecta_world: tuple[int, int]
    ejecta_radius: float
    ejecta_seconds: float


FULL = Config(
    name="full", repeats=9,
    dts=(1 / 30, 1 / 60, 1 / 120, 1 / 240, 1 / 480), throw_pixels=2000,
    bounce_pixels=64, bounce_seconds=6.0, bounce_dts=(1 / 240, 1 / 60, 1 / 15, 0.25, 1.0),
    traversal_pixels=6000, traversal_world=1024,
    normal_radii=(1, 2, 3, 4, 5, 6), slope_angles=tuple(float(a) for a in range(0, 50, 5)),
    slope_length=200, noise_fraction=0.2, batch_sizes=(1, 100, 10_000),
    resolutions=(1, 2, 3, 4), blast_radii=(16.0, 48.0), crater_world=(1024, 384), crater_blasts=6,
    crater_seeds=8, crater_settle_seconds=3.0,
    pour_pixels=2000, pour_seconds=4.0,
    substep_dts=(1 / 60, 1 / 120, 1 / 240, 1 / 480), step_caps=(1, 2, 4, 8, 16), substep_frames=60,
    substep_pixels=3000,
    kernel_pixels=20_000, kernel_steps=60,
    ejecta_world=(1400, 480), ejecta_radius=60.0, ejecta_seconds=3.0,
)

QUICK = dataclasses.replace(
    FULL, name="quick", repeats=5,
    dts=(1 / 30, 1 / 60, 1 / 120), throw_pixels=200,
    bounce_pixels=12, bounce_seconds=2.0,
    traversal_pixels=2000, traversal_world=512,
    slope_length=120, batch_sizes=(1, 100, 2000),
    blast_radii=(12.0, 32.0), crater_world=(320, 160), crater_blasts=3, crater_seeds=5,
    crater_settle_seconds=1.0,
    pour_pixels=600, pour_seconds=1.5,
    step_caps=(1, 4, 8, 16), substep_frames=20, substep_pixels=400,
    kernel_pixels=2000, kernel_steps=20,
    ejecta_world=(720, 240), ejecta_radius=30.0, ejecta_seconds=1.5,
)

# For the tests: every code path, in a second or two per knob.  Not for numbers.
TINY = dataclasses.replace(
    QUICK, name="tiny", repeats=2,
    dts=(1 / 30, 1 / 120), throw_pixels=24,
    bounce_pixels=4, bounce_seconds=1.0, bounce_dts=(1 / 60, 0.25),
    traversal_pixels=200, traversal_world=256,
    normal_radii=(1, 3), slope_angles=(0.0, 30.0, 45.0), slope_length=60, batch_sizes=(1, 50),
    resolutions=(1, 2), blast_radii=(8.0,), crater_world=(160, 96), crater_blasts=2, crater_seeds=2,
    crater_settle_seconds=0.6,
    pour_pixels=120, pour_seconds=0.5,
    substep_dts=(1 / 60, 1 / 240), step_caps=(1, 8), substep_frames=4, substep_pixels=50,
    kernel_pixels=200, kernel_steps=4,
    ejecta_world=(240, 96), ejecta_radius=10.0, ejecta_seconds=0.5,
)

CONFIGS = {c.name: c for c in (FULL, QUICK, TINY)}
