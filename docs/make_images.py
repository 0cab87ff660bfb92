"""Make the documentation's pictures from headless runs: the demo GIF and the gallery's screenshots.

    python docs/make_images.py [--only gif,examples] [--frames 240] [--every 3]

* ``docs/images/demo.gif``: the demo's scripted headless session (the same scripted player
  as ``python -m pixel_terrain --headless``), every ``--every``-th frame of ``--frames``,
  drawn at 960×540, scaled to 480×270 and assembled with Pillow (one shared palette, looping).
* ``docs/images/examples/NAME.png``: each gallery example run headless with ``--screenshot``.

Everything runs under SDL's dummy video driver, so no window opens and no display is needed.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
IMAGES = ROOT / "docs" / "images"
GALLERY = {  # example script -> its arguments for the screenshot
    "game.py": ["--frames", "120"],
    "sand_toy.py": ["--frames", "300"],
    "map_viewer.py": ["--frames", "120"],
    "duel.py": ["--frames", "185"],
}


def demo_gif(frames: int, every: int, size: tuple[int, int] = (960, 540), scale: float = 0.5) -> Path:
    """Run the demo's headless session in-process and write every ``every``-th frame to a GIF."""
    os.environ["SDL_VIDEODRIVER"] = "dummy"
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    import pygame
    from PIL import Image

    from pixel_terrain.demo.__main__ import Demo, demo_plugins, parse_args

    args = parse_args(["--headless", "--frames", str(frames), "--width", str(size[0]), "--height", str(size[1])])
    pygame.display.init()
    pygame.font.init()
    screen = pygame.display.set_mode(size)
    demo = Demo(args, screen, demo_plugins())
    pictures = []
    try:
        while demo.running:
            demo.frame(None)   # None: no wall time measured, so the HUD shows no made-up FPS
            if demo.frames % every == 0:
                picture = Image.frombytes("RGB", size, pygame.image.tobytes(screen, "RGB"))
                pictures.append(picture.resize((round(size[0] * scale), round(size[1] * scale)), Image.LANCZOS))
    finally:
        demo.sb.close()
        pygame.quit()
    # One palette for every frame (taken from a busy one) keeps colours steady between frames.
    palette = pictures[len(pictures) // 2].quantize(colors=48, method=Image.Quantize.MEDIANCUT)
    frames_p = [picture.quantize(palette=palette, dither=Image.Dither.NONE) for picture in pictures]
    out = IMAGES / "demo.gif"
    out.parent.mkdir(parents=True, exist_ok=True)
    frames_p[0].save(out, save_all=True, append_images=frames_p[1:], duration=round(1000 * every / 60),
                     loop=0, optimize=True, disposal=1)
    return out


def example_screenshots() -> list[Path]:
    """Each gallery example, headless, writing its last frame into docs/images/examples/."""
    env = dict(os.environ, SDL_VIDEODRIVER="dummy")
    written = []
    for script, arguments in GALLERY.items():
        if not (ROOT / "examples" / script).exists():
            print(f"make_images: examples/{script} is not here; skipped", file=sys.stderr)
            continue
        out = IMAGES / "examples" / script.replace(".py", ".png")
        out.parent.mkdir(parents=True, exist_ok=True)
        subprocess.run([sys.executable, str(ROOT / "examples" / script), *arguments, "--screenshot", str(out)],
                       check=True, env=env, cwd=ROOT)
        written.append(out)
    return written


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--only", default="gif,examples", help="comma-separated: gif, examples")
    parser.add_argument("--frames", type=int, default=180, help="demo frames for the GIF (default 180)")
    parser.add_argument("--every", type=int, default=4, help="keep every N-th frame (default 4)")
    args = parser.parse_args(argv)
    wanted = set(args.only.split(","))
    if "gif" in wanted:
        out = demo_gif(args.frames, args.every)
        print(f"make_images: {out.relative_to(ROOT)} ({out.stat().st_size / 1024:.0f} KiB)")
    if "examples" in wanted:
        for out in example_screenshots():
            print(f"make_images: {out.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
