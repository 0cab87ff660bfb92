"""Craters a player can see: hard material keeps a smaller, clean crater that stays open,
the debris leaves as an ejecta curtain and lands outside the rim, and a rock tower
falls to the rifle (the rules in docs/rules/craters.md, through the facade)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pixel_terrain.components import Intent
from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.systems.game import ScriptedController, game_plugin, spawn_player
from pixel_terrain.systems.projectiles import bullet_hits
from pixel_terrain.systems.weapons import rifle
from strategies import KERNELS

WIDTH, HEIGHT, GROUND = 1400, 500, 360
RADIUS = 60.0  # the rifle's blast


def blast_on_flat_ground(material: str, seconds: float = 3.0, **options) -> dict:
    """One radius-60 blast at the surface of flat ``material``; measured ``seconds`` later."""
    with Sandbox(WIDTH, HEIGHT, seed=3, **options) as sb:
        sb.paint_rect(0, GROUND, WIDTH, HEIGHT - GROUND, material)
        before = sb.terrain.material_grid() != 0
        sb.explode(WIDTH / 2, float(GROUND), RADIUS)
        carved = before & (sb.terrain.material_grid() == 0)
        n = len(sb.pixels)
        mass = sb.pixels.mass[:n].astype(np.float64)
        # Angle from straight up (y grows down).
        from_vertical = np.degrees(np.arctan2(np.abs(sb.pixels.vx[:n]), -sb.pixels.vy[:n]))
        sb.step(round(seconds / sb.dt))
        after = sb.terrain.material_grid() != 0
        columns = np.flatnonzero(carved.any(axis=0))
        landed = after & ~before
        landed_x = np.nonzero(landed)[1]
        outside = (landed_x < columns.min()) | (landed_x > columns.max())
        return {"carved": int(carved.sum()), "open": float((carved & ~after).sum() / carved.sum()),
                "near_vertical": float(mass[from_vertical <= 30.0].sum() / mass.sum()),
                "outside_rim": float(outside.sum() / carved.sum()),
                "width": int(columns.max() - columns.min() + 1), "census": sb.census(),
                "moving": len(sb.pixels)}


@pytest.fixture(scope="module")
def craters() -> dict[str, dict]:
    return {material: blast_on_flat_ground(material) for material in ("dirt", "sand", "rock")}


@pytest.mark.parametrize("material", ["dirt", "sand", "rock"])
def test_a_crater_is_still_open_three_seconds_after_the_blast(craters, material):
    found = craters[material]
    assert found["census"].balanced and found["moving"] == 0
    assert found["open"] >= 0.6, found


@pytest.mark.parametrize("material", ["dirt", "sand", "rock"])
def test_the_debris_leaves_as_a_curtain_and_lands_outside_the_rim(craters, material):
    found = craters[material]
    assert found["near_vertical"] <= 0.5, found     # no box: at most half within 30 degrees of vertical
    assert found["outside_rim"] > 0.5, found        # most of it lands beyond the crater's edge


def test_hard_rock_keeps_a_smaller_crater_of_radius_r_sqrt_of_one_minus_strength(craters):
    rock, dirt = craters["rock"], craters["dirt"]
    # Half discs of radius 60 (dirt, strength 0) and 60 * sqrt(0.4) = 37.9 (rock, 0.6).
    assert dirt["carved"] == pytest.approx(math.pi * RADIUS ** 2 / 2, rel=0.02)
    assert rock["carved"] == pytest.approx(0.4 * math.pi * RADIUS ** 2 / 2, rel=0.03)
    assert rock["width"] == pytest.approx(2 * RADIUS * math.sqrt(0.4), abs=2)


def test_the_seed_rules_stay_available_and_refill_their_crater():
    """crater="chance" with debris="radial" is the seed's porous crater, refilled at once."""
    seed_rules = blast_on_flat_ground("rock", seconds=0.5, crater="chance", debris="radial")
    assert seed_rules["open"] < 0.3, seed_rules
    with pytest.raises(ValueError, match="crater must be one of"):
        Sandbox(8, 8, crater="porous")


# ------------------------------------------------------------ the rock tower
TOWER_X, TOWER_W, TOWER_H, TOWER_GROUND = 600, 120, 300, 440


def shoot_the_tower(shots: int = 15) -> dict:
    """A player with the real rifle fires ``shots`` at a painted 120x300 rock tower's face,
    three at each of five heights, bottom to top; then 3 s for the debris to land."""
    with Sandbox(1000, 500, seed=5, plugins=[physics_plugin, game_plugin, rifle]) as sb:
        sb.paint_rect(0, TOWER_GROUND, 1000, 60, "dirt")
        top = TOWER_GROUND - TOWER_H
        sb.paint_rect(TOWER_X, top, TOWER_W, TOWER_H, "rock")
        footprint = (slice(top, TOWER_GROUND), slice(TOWER_X, TOWER_X + TOWER_W))
        tower = int((sb.terrain.material_grid()[footprint] != 0).sum())
        interval = round(0.15 / sb.dt) + 1  # the rifle fires every 150 ms

        def aim(step: int) -> Intent:
            shot = step // interval
            row = min(shot, shots - 1) // 3
            return Intent(aim_x=TOWER_X + TOWER_W / 2, aim_y=TOWER_GROUND - TOWER_H * (row + 0.5) / 5,
                          fire=shot < shots and step % interval == 0)

        spawn_player(sb, 200.0, TOWER_GROUND - 20.0, ScriptedController(aim))
        sb.step(shots * interval + round(3.0 / sb.dt))
        solid = sb.terrain.material_grid()[footprint] != 0
        rubble = sb.terrain.loose.reshape(sb.terrain.shape)[footprint] != 0
        return {"hits": len(bullet_hits(sb)), "standing": float((solid & ~rubble).sum() / tower),
                "occupied": float(solid.sum() / tower), "census": sb.census()}


def test_a_rock_tower_falls_to_fifteen_rifle_shots():
    """Below 30 % of the tower stands -- its own rock still in place (the rubble that
    landed on its foot, loose cells, is not tower) -- and below 30 % of its outline is
    solid at all: it fell (engine.kernels.support) and its rubble slid out as gravel.
    Shots fired after it fell fly over the heap: at least the three that felled it hit."""
    found = shoot_the_tower()
    assert 3 <= found["hits"] <= 15 and found["census"].balanced
    assert found["standing"] < 0.3, found
    assert found["occupied"] < 0.3, found


# ------------------------------------------------------------ every path, one rule
def cratered_hillside(kernels: str) -> str:
    """Blasts on a slope, a wall, under a ledge, buried and in mid-air, over rubble and
    a cell painted indestructible; the state hash after the debris has flown."""
    with Sandbox(160, 100, seed=11, kernels=kernels) as sb:
        for x in range(160):
            sb.paint_rect(x, 60 - x // 4, 1, 40 + x // 4, "rock" if x > 80 else "dirt")
        sb.paint_rect(100, 10, 12, 30, "metal")
        sb.paint_rect(40, 20, 30, 6, "rock")             # a ledge
        sb.terrain.override_cells(np.arange(58 * 160 + 20, 58 * 160 + 40), strength=1.0)
        sb.spray(60.0, 5.0, 0.0, 50.0, 200, "rock", spread=0.3)
        sb.step(40)                                      # rubble lands
        for x, y, radius in ((30.0, 52.0, 9.0), (99.5, 30.0, 8.0), (55.0, 27.0, 6.0), (140.0, 90.0, 5.0),
                             (20.0, 5.0, 4.0), (62.0, 44.0, 12.0)):
            sb.explode(x, y, radius)
        sb.step(60)
        assert sb.census().balanced
        return sb.state_hash()


def test_every_kernel_path_carves_and_launches_alike():
    hashes = {kernels: cratered_hillside(kernels) for kernels in KERNELS}
    assert len(set(hashes.values())) == 1, hashes


def test_a_scene_chooses_its_crater_rule(tmp_path):
    from pixel_terrain.systems.scenes import load_scene
    text = ('effects = ["gravity", "stick", "explosions"]\n[world]\nwidth = 40\nheight = 30\n'
            '[terrain]\nsource = "empty"\n[simulation]\ncrater = "{}"\n')
    for rule in ("chance", "hardness"):
        path = tmp_path / f"{rule}.toml"
        path.write_text(text.format(rule))
        with load_scene(str(path)) as sb:
            assert sb.crater == rule
    path = tmp_path / "bad.toml"
    path.write_text(text.format("porous"))
    with pytest.raises(ValueError, match="crater"):
        load_scene(str(path))
