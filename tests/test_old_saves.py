"""Saves written before ``bounce`` became a Sandbox option (it sat beside the options as
``bounce_enabled``) still load: same state hash, same bounce rule, and they save anew
with ``bounce`` among the options."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pixel_terrain.engine import Sandbox

SAVES = Path(__file__).parent / "fixtures" / "saves"

#: name -> (state hash, bounce): written by the code before the option existed.  Both
#: are scenes: their digests are the ones without the scene file's folder, which the hash
#: stopped covering, and with the crater rule, which it began to cover (these saves,
#: older than hardness craters, load as the seed's "chance"); the state itself is as saved.
#: bounce_players' also covers the fields Player gained since (the climb, footprint and
#: knockback ones, loaded at their defaults).  Both load with the seed's bounce timing,
#: ``contact="cell"`` (they predate the option), which the hash's header now names.
#: Both are older than structural support: their rows load with today's ``bearing`` and
#: ``repose``, which the hash covers.
OLD_SAVES = {
    "no_bounce": ("a6747131d482cd7c4cddea9182d5f0df", False),
    # with the Weapon and Intent fields added since too (their defaults)
    "bounce_players": ("04a712827d6ceda9dea2365c2377e72a", True),
}


def _header(path: Path) -> dict:
    with np.load(path) as arrays:
        return json.loads(arrays["header"].tobytes().decode("utf-8"))


@pytest.mark.parametrize("name", sorted(OLD_SAVES))
def test_a_save_with_the_old_bounce_key_loads_to_the_same_state(name, tmp_path):
    digest, bounce = OLD_SAVES[name]
    path = SAVES / f"{name}.sav"
    old = _header(path)
    assert "bounce" not in old["options"] and old["bounce_enabled"] is bounce  # truly the old layout
    with Sandbox.load(str(path)) as sb:
        assert sb.state_hash() == digest
        assert sb.bounce_enabled is bounce and sb.crater == "chance" and sb.contact == "cell"
        sb.step(10)
        assert sb.census().balanced
        again = tmp_path / "again.sav"
        sb.save(str(again))
        new = _header(again)
        assert new["options"]["bounce"] is bounce and "bounce_enabled" not in new
        with Sandbox.load(str(again)) as copy:
            assert copy.state_hash() == sb.state_hash()


def test_bounce_is_a_constructor_option_checked_like_the_others():
    with Sandbox(8, 8, bounce=False) as sb:
        assert sb.bounce_enabled is False
    with pytest.raises(ValueError, match="bounce must be True or False"):
        Sandbox(8, 8, bounce="no")
