"""The house runs one way: imports between the framework's modules, read with ``ast``.

* nothing under ``engine/`` imports ``systems/`` or ``demo/``;
* nothing under ``systems/`` (or ``components/``) imports ``demo/``;
* ``engine/`` and ``components/`` never import pygame;
* no import circle spans files (imports under ``if TYPE_CHECKING:`` are for the type
  checker only and do not count; imports inside functions do);
* every import of the framework goes through the one namespace, ``pixel_terrain``;
* every name the README, the docs pages and the examples import (or name as
  ``pixel_terrain.a.b``) still imports from where they say.
"""

from __future__ import annotations

import ast
import functools
import importlib
import re
import textwrap
from collections.abc import Iterator
from pathlib import Path

import pytest


ROOT = Path(__file__).resolve().parent.parent
PACKAGE = "pixel_terrain"
# The card's folders and the name each has once installed.
FOLDERS = {"pixel_terrain": PACKAGE, "engine": f"{PACKAGE}.engine", "components": f"{PACKAGE}.components",
           "systems": f"{PACKAGE}.systems", "demo": f"{PACKAGE}.demo"}
GENERIC = {"engine", "components", "systems", "demo"}


def _module_files() -> dict[str, Path]:
    modules: dict[str, Path] = {}
    for folder, dotted in FOLDERS.items():
        for path in sorted((ROOT / folder).rglob("*.py")):
            parts = list(path.relative_to(ROOT / folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            modules[".".join([dotted, *parts])] = path
    return modules


MODULES = _module_files()


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or \
        (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


@functools.cache  # each file parsed once for all the tests that read it
def _tree(path: Path) -> ast.Module:
    return ast.parse(path.read_text(encoding="utf-8"))


def _imports(path: Path, module: str) -> list[tuple[str, int]]:
    """(imported module, line) for every import in ``path`` outside TYPE_CHECKING blocks."""
    tree = _tree(path)
    is_package = path.name == "__init__.py"
    found: list[tuple[str, int]] = []

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.Import):
            found.extend((alias.name, node.lineno) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = module.split(".")
                anchor = anchor[:len(anchor) - node.level + (1 if is_package else 0)]
                base = ".".join(anchor + ([base] if base else []))
            for alias in node.names:
                candidate = f"{base}.{alias.name}"
                found.append((candidate if candidate in MODULES else base, node.lineno))
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    return found


@functools.cache
def _graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    for module, path in MODULES.items():
        edges = set()
        for name, _ in _imports(path, module):
            # importing a.b.c runs a and a.b too; the edge that matters is to the deepest known module
            while name and name not in MODULES:
                name = name.rpartition(".")[0]
            if name and name != module and not module.startswith(name + "."):
                edges.add(name)
        graph[module] = edges
    return graph


def test_engine_never_imports_systems_or_demo() -> None:
    bad = [f"{MODULES[m].relative_to(ROOT)} imports {d}" for m, deps in _graph().items()
           if m.startswith(f"{PACKAGE}.engine") for d in deps
           if d.startswith((f"{PACKAGE}.systems", f"{PACKAGE}.demo"))]
    assert not bad, bad


def test_systems_and_components_never_import_demo() -> None:
    bad = [f"{MODULES[m].relative_to(ROOT)} imports {d}" for m, deps in _graph().items()
           if m.startswith((f"{PACKAGE}.systems", f"{PACKAGE}.components")) for d in deps
           if d.startswith(f"{PACKAGE}.demo")]
    assert not bad, bad


def test_simulation_core_never_imports_pygame() -> None:
    bad = [f"{path.relative_to(ROOT)}:{line}" for module, path in MODULES.items()
           if module.startswith((f"{PACKAGE}.engine", f"{PACKAGE}.components"))
           for name, line in _imports(path, module) if name.split(".")[0] == "pygame"]
    assert not bad, bad


def test_every_framework_import_uses_the_one_namespace() -> None:
    bad = [f"{path.relative_to(ROOT)}:{line} imports {name}" for module, path in MODULES.items()
           for name, line in _imports(path, module) if name.split(".")[0] in GENERIC]
    assert not bad, bad


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    counter = 0
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            advanced = False
            for child in children:
                if child not in graph:
                    continue
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                    advanced = True
                    break
                if child in on_stack:
                    low[node] = min(low[node], index[child])
            if advanced:
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return found


def test_no_import_circle_spans_files() -> None:
    assert _cycles(_graph()) == []


def test_the_cycle_finder_finds_a_cycle() -> None:
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_esper_is_used_through_its_public_api_only() -> None:
    bad = []
    for _module, path in MODULES.items():
        for node in ast.walk(_tree(path)):
            if isinstance(node, ast.Attribute) and node.attr.startswith("_") and \
                    isinstance(node.value, ast.Name) and node.value.id == "esper":
                bad.append(f"{path.relative_to(ROOT)}:{node.lineno} esper.{node.attr}")
    assert not bad, bad


# ------------------------------------------------------------ documented names
# Where a plugin author learns the names to import.  Each name imported there must still
# import from where it is documented (re-exported where it moved).
DOCUMENTS = ("README.md", "CHANGELOG.md",
             *sorted(str(path.relative_to(ROOT)) for path in (ROOT / "docs").rglob("*.md")))
EXAMPLE_FILES = ("docs/examples/*.py", "examples/*.py", "examples/**/*.py")
# Dotted names in the documents' prose that are not importable by design.
NOT_IMPORTABLE = {
    "pixel_terrain.plugins": "the entry-point group plugins are declared in",
}
FENCE = re.compile(r"^```[^\n]*\n(.*?)^```", re.MULTILINE | re.DOTALL)
IMPORT_LINE = re.compile(r"^[ \t]*(?:from[ \t]+pixel_terrain\b|import[ \t]+pixel_terrain\b)[^\n]*"
                         r"(?:\([^)]*\))?", re.MULTILINE)
DOTTED = re.compile(r"`(pixel_terrain(?:\.[A-Za-z_]\w*)+)")


def _framework_imports(source: str) -> Iterator[tuple[str, str | None]]:
    """(module, name or None) for every absolute ``pixel_terrain`` import in ``source``."""
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom) and not node.level and node.module and \
                node.module.split(".")[0] == PACKAGE:
            yield from ((node.module, alias.name) for alias in node.names)
        elif isinstance(node, ast.Import):
            yield from ((alias.name, None) for alias in node.names if alias.name.split(".")[0] == PACKAGE)


def _code_of(document: str) -> Iterator[str]:
    """Every piece of Python a document shows: whole fenced blocks that parse, and the
    import statements of those that do not (a shell session, a fragment)."""
    for block in FENCE.findall(document):
        try:
            ast.parse(block)
        except SyntaxError:
            yield from (textwrap.dedent(line) for line in IMPORT_LINE.findall(block))
        else:
            yield block


def _documented_imports() -> dict[str, set[tuple[str, str | None]]]:
    found: dict[str, set[tuple[str, str | None]]] = {}
    for name in DOCUMENTS:
        text = (ROOT / name).read_text(encoding="utf-8")
        imports = {pair for code in _code_of(text) for pair in _framework_imports(code)}
        for dotted in DOTTED.findall(text):
            if dotted not in NOT_IMPORTABLE:
                imports.add((dotted, "*"))  # a module, or a module's attribute
        found[name] = imports
    for pattern in EXAMPLE_FILES:
        for path in sorted(ROOT.glob(pattern)):
            found[str(path.relative_to(ROOT))] = set(_framework_imports(path.read_text(encoding="utf-8")))
    return found


DOCUMENTED = _documented_imports()


def _resolve(module: str, name: str | None) -> None:
    """Import ``from module import name`` (``name`` None: ``import module``; "*": ``module``
    is a module or an attribute of one)."""
    if name == "*":
        try:
            importlib.import_module(module)
        except ModuleNotFoundError as error:
            parent, _, attribute = module.rpartition(".")
            if error.name != module or not parent:
                raise
            _resolve(parent, attribute)
        return
    imported = importlib.import_module(module)
    if name is not None and not hasattr(imported, name):
        importlib.import_module(f"{module}.{name}")  # a submodule, or ModuleNotFoundError


def test_the_documents_and_examples_import_framework_names() -> None:
    """The parser finds what it must (else the import test below would pass vacuously)."""
    assert ("pixel_terrain.engine", "Sandbox") in DOCUMENTED["README.md"] | DOCUMENTED["docs/extending.md"]
    assert ("pixel_terrain.engine.schedule", "system") in DOCUMENTED["docs/extending.md"]
    assert ("pixel_terrain.systems.game", "spawn_player") in DOCUMENTED["examples/game.py"]
    assert ("pixel_terrain.systems.render", "Camera") in DOCUMENTED["docs/tutorial.md"]
    plugins = [path for path in (ROOT / "examples" / "plugins").glob("[!_]*.py")]
    assert plugins and all(DOCUMENTED[str(path.relative_to(ROOT))] for path in plugins)


@pytest.mark.parametrize("source, module, name", sorted(
    (source, module, name or "") for source, pairs in DOCUMENTED.items() for module, name in pairs))
def test_every_documented_name_imports_from_where_it_is_documented(source: str, module: str, name: str) -> None:
    _resolve(module, name or None)
