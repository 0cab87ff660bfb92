"""The pictures beside docs/rules/craters.md: a rock crater 3 s after a radius-60 blast,
the debris of a dirt blast mid-flight, a 120×300 rock tower after 15 rifle shots (and
the same tower as it falls, and a 240-wide one), and an arch cut at its crown.

    python -m benchmarks.crater_pictures [--out docs/images] [--tag after]

Each picture is the terrain's own colours on a dark sky, moving pixels in yellow; the
figures it prints (the share of the crater still open, of the debris launched within
30° of vertical, of the tower still standing and of its outline still solid) are
those the pictures show.  The committed ``*-before.png`` were made by this script on
the code before hardness craters and the ejecta curtain (strength as a survival
chance); ``tower-fall.png`` shows the tower every 0.25 s from the first shot, moving
pixels in yellow (structural support, ``engine.kernels.support``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from pixel_terrain.components import Intent
from pixel_terrain.engine import Sandbox
from pixel_terrain.engine.io.imagemap import write_png
from pixel_terrain.engine.physics import physics_plugin
from pixel_terrain.systems.game import ScriptedController, game_plugin, spawn_player
from pixel_terrain.systems.weapons import rifle

SKY = (24, 28, 40, 255)
MOVING = (255, 220, 80, 255)
WIDTH, HEIGHT, GROUND, RADIUS = 1600, 600, 400, 60.0


def picture(sb: Sandbox) -> np.ndarray:
    """RGBA of the terrain (its colours; air is the sky) with the moving pixels on top."""
    colour = sb.terrain.colour_grid().astype(np.uint32)
    rgba = np.zeros((sb.terrain.height, sb.terrain.width, 4), dtype=np.uint8)
    rgba[..., 0], rgba[..., 1], rgba[..., 2] = (colour >> 16) & 255, (colour >> 8) & 255, colour & 255
    rgba[..., 3] = 255
    rgba[sb.terrain.material_grid() == 0] = SKY
    n = len(sb.pixels)
    x, y = np.floor(sb.pixels.x[:n]).astype(np.int64), np.floor(sb.pixels.y[:n]).astype(np.int64)
    inside = (x >= 0) & (x < sb.terrain.width) & (y >= 0) & (y < sb.terrain.height)
    rgba[y[inside], x[inside]] = MOVING
    return rgba


def flat_blast(material: str, seconds: float, out: Path, crop: tuple[int, int, int, int]) -> dict:
    """One radius-60 blast at the surface of flat ``material``; the picture ``seconds`` later."""
    with Sandbox(WIDTH, HEIGHT, seed=3) as sb:
        sb.paint_rect(0, GROUND, WIDTH, HEIGHT - GROUND, material)
        before = sb.terrain.material_grid() != 0
        sb.explode(WIDTH / 2, float(GROUND), RADIUS)
        carved = before & (sb.terrain.material_grid() == 0)
        n = len(sb.pixels)
        mass = sb.pixels.mass[:n].astype(np.float64)
        from_vertical = np.degrees(np.arctan2(np.abs(sb.pixels.vx[:n]), -sb.pixels.vy[:n]))
        sb.step(round(seconds / sb.dt))
        top, bottom, left, right = crop
        write_png(out, picture(sb)[GROUND + top:GROUND + bottom, WIDTH // 2 + left:WIDTH // 2 + right])
        return {"open": float((carved & (sb.terrain.material_grid() == 0)).sum() / carved.sum()),
                "near_vertical": float(mass[from_vertical <= 30.0].sum() / mass.sum())}


def tower(out: Path, shots: int = 15, width: int = 120, frames: Path | None = None) -> dict:
    """A player with the rifle fires three shots at each of five heights of a painted
    ``width``×300 rock tower's face, bottom to top; the picture 3 s after the last (and,
    with ``frames``, a strip of the first 2 s every 0.25 s)."""
    x0, height, ground = 600, 300, 440
    with Sandbox(1000, 500, seed=5, plugins=[physics_plugin, game_plugin, rifle]) as sb:
        sb.paint_rect(0, ground, 1000, 60, "dirt")
        sb.paint_rect(x0, ground - height, width, height, "rock")
        footprint = (slice(ground - height, ground), slice(x0, x0 + width))
        cells = int((sb.terrain.material_grid()[footprint] != 0).sum())
        interval = round(0.15 / sb.dt) + 1

        def aim(step: int) -> Intent:
            shot = step // interval
            row = min(shot, shots - 1) // 3
            return Intent(aim_x=x0 + width / 2, aim_y=ground - height * (row + 0.5) / 5,
                          fire=shot < shots and step % interval == 0)

        spawn_player(sb, 200.0, ground - 20.0, ScriptedController(aim))
        total = shots * interval + round(3.0 / sb.dt)
        if frames is not None:
            strip = []
            for _ in range(8):
                sb.step(round(0.25 / sb.dt))
                strip.append(picture(sb)[100:470, 140:900])
            total -= 8 * round(0.25 / sb.dt)
            write_png(frames, np.concatenate([np.concatenate(strip[:4], axis=1),
                                              np.concatenate(strip[4:], axis=1)], axis=0)[::2, ::2])
        sb.step(total)
        write_png(out, picture(sb)[60:500, 140:900 + width - 120])
        solid = sb.terrain.material_grid()[footprint] != 0
        rubble = sb.terrain.loose.reshape(sb.terrain.shape)[footprint] != 0
        return {"standing": float((solid & ~rubble).sum() / cells), "occupied": float(solid.sum() / cells)}


def arch(out: Path) -> None:
    """A rock arch on two legs with a stone hung under its crown: the pictures before, just
    after and 0.5 s after a blast through the crown (the halves stand on their legs, the
    stone falls)."""
    with Sandbox(400, 240, seed=4) as sb:
        sb.paint_rect(0, 220, 400, 20, "dirt")
        sb.paint_rect(80, 80, 40, 140, "rock")
        sb.paint_rect(280, 80, 40, 140, "rock")
        sb.paint_rect(80, 60, 240, 20, "rock")
        sb.paint_rect(196, 80, 8, 50, "rock")
        before = picture(sb)
        sb.explode(200.0, 70.0, 24.0)
        falling = picture(sb)
        sb.step(round(0.5 / sb.dt))
        write_png(out, np.concatenate([before, falling, picture(sb)], axis=1))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="docs/images")
    parser.add_argument("--tag", default="after")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rock = flat_blast("rock", 3.0, out / f"crater-rock-{args.tag}.png", (-150, 100, -300, 300))
    dirt = flat_blast("dirt", 0.15, out / f"ejecta-dirt-{args.tag}.png", (-300, 100, -450, 450))
    print(f"rock crater 3 s after: {rock['open']:.1%} open; dirt debris within 30° of vertical: "
          f"{dirt['near_vertical']:.1%}")
    print("tower after 15 rifle shots: {standing:.1%} standing, {occupied:.1%} of its footprint solid".format(
        **tower(out / f"tower-{args.tag}.png", frames=out / "tower-fall.png")))
    print("240-wide tower after 15 rifle shots: {standing:.1%} standing, {occupied:.1%} of its footprint "
          "solid".format(**tower(out / f"tower-wide-{args.tag}.png", width=240)))
    arch(out / "arch.png")


if __name__ == "__main__":
    main()
