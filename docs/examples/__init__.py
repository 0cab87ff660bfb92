"""The extending guide's plugins moved to ``examples.plugins``; this alias keeps the import
``from docs.examples import ash, cluster_bomb, glass, wind`` (and ``docs.examples.ash``) working."""

import sys

from examples.plugins import ash, cluster_bomb, glass, wind

for _module in (ash, cluster_bomb, glass, wind):
    sys.modules[f"{__name__}.{_module.__name__.rsplit('.', 1)[1]}"] = _module

__all__ = ["ash", "cluster_bomb", "glass", "wind"]
