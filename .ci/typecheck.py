"""Run mypy over the *installed* ``pixel_terrain`` package.

An editable install maps ``pixel_terrain.engine`` to the folder ``engine/`` (and so on)
through an import hook, which mypy cannot follow (it reads ``sys.path`` and ``.pth``
files, never import hooks).  So this asks the interpreter where each installed
subpackage really lives, links those folders under ``build/mypy-shim/pixel_terrain/``,
puts that on ``MYPYPATH`` and runs mypy with the ``[tool.mypy]`` settings of
``pyproject.toml`` (which name the packages checked).  Reported paths are mapped back
to the real files.  Extra arguments pass through to mypy.
"""

from __future__ import annotations

import importlib
import os
import sys
import shutil
from pathlib import Path

from mypy import api

ROOT = Path(__file__).resolve().parent.parent
SUBPACKAGES = ("engine", "components", "systems", "demo")


def package_folder(name: str) -> Path:
    """The folder the installed package ``name`` is imported from."""
    location = importlib.import_module(name).__file__
    assert location is not None, f"{name} is not a regular package"
    return Path(location).resolve().parent


def build_shim(shim: Path) -> dict[str, str]:
    """Make ``shim/pixel_terrain`` of links to the installed package's real files and
    folders; returns each link's path prefix mapped to the real one."""
    target = shim / "pixel_terrain"
    target.mkdir()
    links: dict[str, str] = {}
    for name in SUBPACKAGES:
        real = package_folder(f"pixel_terrain.{name}")
        (target / name).symlink_to(real)
        links[f"{target / name}{os.sep}"] = f"{real}{os.sep}"
    real = package_folder("pixel_terrain")
    for entry in real.iterdir():
        if entry.name != "__pycache__" and entry.name not in SUBPACKAGES:
            (target / entry.name).symlink_to(entry)
    links[f"{target}{os.sep}"] = f"{real}{os.sep}"  # last: the longer prefixes go first
    return links


def main(argv: list[str]) -> int:
    # A fixed place (rebuilt every run), so mypy's incremental cache stays valid.
    shim = ROOT / "build" / "mypy-shim"
    shutil.rmtree(shim, ignore_errors=True)
    shim.mkdir(parents=True)
    links = build_shim(shim)
    os.environ["MYPYPATH"] = str(shim)
    stdout, stderr, status = api.run(["--config-file", str(ROOT / "pyproject.toml"), "--show-absolute-path",
                                      "--cache-dir", str(ROOT / ".mypy_cache"), *argv])
    for text, stream in ((stdout, sys.stdout), (stderr, sys.stderr)):
        for link, real in links.items():
            text = text.replace(link, real)
        stream.write(text)
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
