"""Shared test configuration: hypothesis profiles, headless SDL, esper-world leak check.

Profiles:

* ``dev`` (the default): ``max_examples=50``, no deadline -- quick enough for every run;
* ``thorough``: ``max_examples=1000``, no deadline -- ``pytest --hypothesis-profile=thorough``;
* ``ci``: hypothesis' built-in profile, which hypothesis itself activates when the
  ``CI`` environment variable (or a vendor CI variable) is set; it is left alone.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

# Headless pygame, before anything can import it.
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

# The project is not installed as a package: make `import engine` work from any cwd.
_ROOT = str(Path(__file__).resolve().parent.parent)
if _ROOT not in sys.path:
    sys.path.insert(0, _ROOT)

import esper  # noqa: E402
import pytest  # noqa: E402
from hypothesis import settings  # noqa: E402

settings.register_profile("dev", max_examples=50, deadline=None)
settings.register_profile("thorough", max_examples=1000, deadline=None)


def _profile_requested_on_command_line() -> bool:
    return any(arg == "--hypothesis-profile" or arg.startswith("--hypothesis-profile=")
               for arg in sys.argv)


# Hypothesis auto-loads its built-in "ci" profile when CI is set; keep it then.  An
# explicit --hypothesis-profile is loaded by hypothesis' pytest plugin in
# pytest_configure, after this module is imported, so it wins over "dev" anyway; we
# skip loading "dev" in that case only to keep the intent obvious.
if not (os.environ.get("CI") or settings.get_current_profile_name() == "ci"
        or _profile_requested_on_command_line()):
    settings.load_profile("dev")


@pytest.fixture(autouse=True)
def _no_leaked_esper_worlds():
    """Every test must close the sandboxes it opens (``with Sandbox(...) as sb:``)."""
    before = len(esper.list_worlds())
    yield
    after = esper.list_worlds()
    assert len(after) <= before + 0, (
        f"test leaked {len(after) - before} esper world(s): {after!r}; "
        f"close sandboxes with `with Sandbox(...) as sb:` or sb.close()")
