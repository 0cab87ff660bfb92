"""The README is short, starts with the two Quick start commands (the demo first), shows the
demo's GIF, links only to files that exist, and its Python example runs as written."""

from __future__ import annotations

import re
from pathlib import Path

import esper
import pytest
from PIL import Image

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
TEXT = README.read_text(encoding="utf-8")
BLOCKS = re.findall(r"```python\n(.*?)```", TEXT, re.S)
DEMO = "python -m pip install -e . && python -m pixel_terrain"
TESTS = "python -m pip install -e '.[test]' && python -m pytest"


def test_the_readme_is_at_most_12_kb():
    assert len(README.read_bytes()) <= 12 * 1024


def test_the_readme_starts_with_the_gif_then_a_quick_start_of_two_commands_demo_first():
    sections = re.split(r"^## ", TEXT, flags=re.M)
    head, first = sections[0], sections[1]
    assert head.startswith("# pixel-terrain\n") and "docs/images/demo.gif" in head
    assert first.startswith("Quick start\n")
    commands = re.findall(r"```\n(.*?)```", first, re.S)[0].strip().splitlines()
    assert commands == [DEMO, TESTS]
    assert re.search(r"tests?\b.*\babout \d+ minutes", first.replace("\n", " "))  # how long the tests take
    assert 'pytest -m "not slow"' in first                                        # and the fast loop


def test_the_readme_gif_is_an_animation_of_the_demo():
    with Image.open(ROOT / "docs" / "images" / "demo.gif") as gif:
        assert gif.format == "GIF" and gif.n_frames >= 20 and gif.is_animated
    assert (ROOT / "docs" / "make_images.py").exists()  # the script that makes it from headless frames


def test_every_relative_link_in_the_readme_names_a_file_in_the_repository():
    links = [target for target in re.findall(r"\]\(([^)#]+)\)", TEXT) if "://" not in target]
    assert links
    missing = [target for target in links if not (ROOT / target).exists()]
    assert not missing


def test_the_readme_has_the_facade_example():
    assert len(BLOCKS) >= 1 and "Sandbox(" in BLOCKS[0]


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_readme_example_runs(index, capsys):
    namespace: dict[str, object] = {}
    worlds = set(esper.list_worlds())
    exec(compile(BLOCKS[index], f"README.md block {index}", "exec"), namespace)
    # Examples that leave a sandbox open (no `with`) are closed here.
    for value in namespace.values():
        close = getattr(value, "close", None)
        if callable(close) and type(value).__name__ == "Sandbox":
            close()
    assert set(esper.list_worlds()) <= worlds
