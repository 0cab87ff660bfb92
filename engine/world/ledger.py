"""The pixel ledger: where every terrain pixel's worth of mass came from and went.

Invariant, after every public call, from an empty world::

    static + dynamic == created - destroyed - escaped

``static`` is the terrain's solid count, ``dynamic`` the total mass in flight.
``created`` counts pixels painted onto air and pixels sprayed; ``destroyed``
counts pixels painted over with air and mass crushed because the world had no
free cell left; ``escaped`` counts mass that left the world.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Census:
    """A snapshot of the ledger, all counted in terrain pixels."""

    static: int
    dynamic: int
    created: int
    destroyed: int
    escaped: int

    @property
    def balanced(self) -> bool:
        """True when ``static + dynamic == created - destroyed - escaped``."""
        return self.static + self.dynamic == self.created - self.destroyed - self.escaped

    @property
    def imbalance(self) -> int:
        """``static + dynamic - (created - destroyed - escaped)``: 0 when every pixel is accounted for."""
        return self.static + self.dynamic - (self.created - self.destroyed - self.escaped)


@dataclass(slots=True)
class Ledger:
    """Running totals; systems add to them as they create, destroy or lose mass."""

    created: int = 0
    destroyed: int = 0
    escaped: int = 0
