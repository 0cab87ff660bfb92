"""The shared validators of engine.limits: what each accepts, converts and refuses."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pixel_terrain.engine.limits import (MAX_WORLD_SIDE, as_real, bounded, finite, flag, integer, is_int,
                                         number_in, one_of, positive, rgb_triple)


@pytest.mark.parametrize("value", [0, -3, 2**70, np.int64(5), np.uint8(3)])
def test_is_int_accepts_ints_and_numpy_ints(value: object) -> None:
    assert is_int(value)


@pytest.mark.parametrize("value", [True, np.bool_(False), 1.0, np.float64(2.0), "1", None])
def test_is_int_refuses_bools_floats_and_the_rest(value: object) -> None:
    assert not is_int(value)


def test_as_real_converts_numbers_and_gives_nan_for_the_rest() -> None:
    assert as_real(3) == 3.0 and isinstance(as_real(np.float32(0.5)), float)
    for value in (True, "1", None, 10**400, [1.0]):
        assert math.isnan(as_real(value)), value


def test_number_in_names_the_argument_and_the_range() -> None:
    assert number_in("speed", 2, 0.0, 5.0) == 2.0
    with pytest.raises(ValueError, match=r"speed must be a finite number in 0\.\.5, got 6"):
        number_in("speed", 6, 0.0, 5.0)
    with pytest.raises(ValueError, match=r"interval must be a finite number in \(0, 1\], got 0"):
        number_in("interval", 0, 0.0, 1.0, low_open=True)
    for bad in (math.nan, math.inf, True, "2", 10**400):
        with pytest.raises(ValueError, match="speed must be a finite number"):
            number_in("speed", bad, -1e9, 1e9)


def test_finite_bounded_and_positive() -> None:
    assert finite("x", np.int64(-4)) == -4.0
    assert bounded("vx", -7.5, 10.0) == -7.5
    assert positive("scale", 0.25) == 0.25
    with pytest.raises(ValueError, match="x must be a finite number, got nan"):
        finite("x", math.nan)
    with pytest.raises(ValueError, match=r"vx must be a finite number in -10\.\.10"):
        bounded("vx", 11, 10.0)
    with pytest.raises(ValueError, match="scale must be a finite number > 0, got 0"):
        positive("scale", 0)


def test_integer_spells_its_range() -> None:
    assert integer("n", np.int32(3), 0) == 3 and type(integer("n", np.int32(3), 0)) is int
    assert integer("width", MAX_WORLD_SIDE, 1, MAX_WORLD_SIDE) == MAX_WORLD_SIDE
    with pytest.raises(ValueError, match="w must be an int >= 1, got 0"):
        integer("w", 0, 1)
    with pytest.raises(ValueError, match=r"resolution must be an int in 1\.\.8, got 9"):
        integer("resolution", 9, 1, 8)
    with pytest.raises(ValueError, match=r"width must be an int in 1\.\.32768, got True"):
        integer("width", True, 1, MAX_WORLD_SIDE)
    with pytest.raises(ValueError, match=r"width must be an int in 1\.\.32768, got 2\.0"):
        integer("width", 2.0, 1, MAX_WORLD_SIDE)


def test_flag_rgb_triple_and_one_of() -> None:
    assert flag("fire", np.bool_(True)) is True
    with pytest.raises(ValueError, match="fire must be True or False, got 1"):
        flag("fire", 1)
    assert rgb_triple("air_colour", [0, 128, 255]) == (0, 128, 255)
    for bad in ((0, 0), (0, 0, 256), "abc", None, (1, 2, "x")):
        with pytest.raises(ValueError, match="air_colour must be three ints R,G,B in 0..255"):
            rgb_triple("air_colour", bad)
    assert one_of("window", "round", ("round", "square")) == "round"
    with pytest.raises(ValueError, match=r"window must be one of \('round', 'square'\), got 'hex'"):
        one_of("window", "hex", ("round", "square"))
