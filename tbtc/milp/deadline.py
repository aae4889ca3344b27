"""The deadline of a repair: :class:`TimeUp`, raised by whatever runs past it (the finite-state
search, the encoder's build, the convexification loop) and turned into the status
"time limit" by the strategies (:mod:`tbtc.milp.strategies`)."""
from __future__ import annotations

__all__ = ["TimeUp"]


class TimeUp(Exception):
    """The deadline passed (no partial result is a repair)."""
