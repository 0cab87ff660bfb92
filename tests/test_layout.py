"""The house's floor plan, checked: the kernel path is chosen in one place and the
Sandbox facade stays slim (the checks anyone can run by hand with grep and wc)."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LAYERS = ("engine", "components", "systems", "demo")
KERNEL_NAME_TEST = re.compile(r"kernels\s*[!=]=|[!=]=\s*\"(scalar|vector|compiled)\"")


def test_no_kernel_path_is_compared_by_name_outside_engine_kernels():
    found = [f"{path.relative_to(ROOT)}:{number}: {line.strip()}"
             for layer in LAYERS for path in sorted((ROOT / layer).rglob("*.py"))
             if "kernels" not in path.relative_to(ROOT).parts[1:2]
             for number, line in enumerate(path.read_text().splitlines(), 1) if KERNEL_NAME_TEST.search(line)]
    assert found == []


def test_the_sandbox_facade_stays_within_400_lines():
    assert len((ROOT / "engine" / "sandbox.py").read_text().splitlines()) <= 400
