"""The README's Python examples run as written (so they cannot go stale)."""

from __future__ import annotations

import re
from pathlib import Path

import esper
import pytest

README = Path(__file__).resolve().parent.parent / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), re.S)


def test_readme_has_examples():
    assert len(BLOCKS) >= 3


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
