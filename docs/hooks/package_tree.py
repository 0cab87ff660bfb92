"""MkDocs hook: lay the installed package out for mkdocstrings, and keep the rules section whole.

The repository's top-level folders install as ``pixel_terrain.*`` (setup.py's ``FOLDERS``),
a mapping a static reader of the source tree cannot follow.  Before the build this hook
copies each folder to where the wheel puts it, under ``build/api-source/``, and the
mkdocstrings handler reads the package from there (``paths`` in mkdocs.yml).
"""

from __future__ import annotations

import ast
import re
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


def _copy_package_tree() -> None:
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


# ------------------------------------------------------------ the rules section
# Pages about the rules are written alongside the code they describe; one that lands in
# docs/rules/ before mkdocs.yml names it still gets into the nav and the rules index, so
# the site never hides a page and the nav needs no placeholder for one not written yet.
RULES = ROOT / "docs" / "rules"
RULES_MARKER = "<!-- rules: pages not yet in the nav are listed here -->"


def _title(page: Path) -> str:
    for line in page.read_text(encoding="utf-8").splitlines():
        if line.startswith("# "):
            return line[2:].strip()
    return page.stem.replace("-", " ").capitalize()


def _nav_files(nav: Any) -> set[str]:
    if isinstance(nav, str):
        return {nav}
    if isinstance(nav, dict):
        return set().union(*(_nav_files(v) for v in nav.values()))
    if isinstance(nav, list):
        return set().union(*(_nav_files(v) for v in nav))
    return set()


def unlisted_rules(nav: Any) -> list[Path]:
    """docs/rules/*.md pages the nav does not name, by file name."""
    listed = _nav_files(nav)
    return sorted(p for p in RULES.glob("*.md") if f"rules/{p.name}" not in listed)


@event_priority(100)  # before mkdocstrings reads its paths
def on_config(config: Any) -> Any:
    _copy_package_tree()
    for entry in config.nav or []:
        if isinstance(entry, dict) and "The rules" in entry:
            for page in unlisted_rules(config.nav):
                entry["The rules"].append({_title(page): f"rules/{page.name}"})
    return config


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    if page.file.src_uri != "rules/index.md" or RULES_MARKER not in markdown:
        return markdown
    listed = [f"| [{_title(p)}]({p.name}) | |" for p in sorted(RULES.glob("*.md"))
              if p.name != "index.md" and f"({p.name})" not in markdown]
    return markdown.replace(RULES_MARKER, "\n".join(listed))


# ------------------------------------------------------------ docstring roles
# The docstrings cross-reference in Sphinx style (:class:`Camera`); the rendered page keeps
# the name as code and drops the role, which means nothing to a reader.
SPHINX_ROLE = re.compile(r":(?:class|func|meth|mod|data|attr|exc|obj):(?=<code>)")


def on_page_content(html: str, page: Any, config: Any, files: Any) -> str:
    return SPHINX_ROLE.sub("", html)
