"""MkDocs hook: lay the installed package out for mkdocstrings.

The repository's top-level folders install as ``pixel_terrain.*`` (setup.py's ``FOLDERS``),
a mapping a static reader of the source tree cannot follow.  Before the build this hook
copies each folder to where the wheel puts it, under ``build/api-source/``, and the
mkdocstrings handler reads the package from there (``paths`` in mkdocs.yml).
"""

from __future__ import annotations

import ast
import shutil
from pathlib import Path
from typing import Any

from mkdocs.plugins import event_priority

ROOT = Path(__file__).resolve().parents[2]
TREE = ROOT / "build" / "api-source"


def package_folders() -> dict[str, str]:
    """setup.py's FOLDERS (package name -> folder), read without running setup()."""
    module = ast.parse((ROOT / "setup.py").read_text(encoding="utf-8"))
    for node in module.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "FOLDERS" for t in node.targets):
            folders = ast.literal_eval(node.value)
            assert isinstance(folders, dict)
            return folders
    raise RuntimeError("setup.py defines no FOLDERS mapping")


@event_priority(100)  # before mkdocstrings reads its paths
def on_config(config: Any) -> Any:
    if TREE.exists():
        shutil.rmtree(TREE)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    # Parents before children: pixel_terrain first, then pixel_terrain.engine, ...
    for package, folder in sorted(package_folders().items(), key=lambda item: item[0].count(".")):
        target = TREE.joinpath(*package.split("."))
        source = ROOT / folder
        if package.count(".") == 0:
            shutil.copytree(source, target, ignore=ignore)
        else:
            shutil.copytree(source, target, ignore=ignore, dirs_exist_ok=True)
    return config
