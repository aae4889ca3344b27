"""An operator shared by several parents (a macro used twice) steps once per sample.

Operators step their children before themselves, so a child with two parents
would be stepped twice for one sample, and operators append to their signal on
every step.  The builders (:func:`tbtc.dag.memo_walk`) hand a shared operator out
wrapped in :class:`Shared`, which steps it on the first call for a prefix length
and reads through to it otherwise.  Only shared operators pay for the wrapper.
"""
from __future__ import annotations

__all__ = ["Shared"]


class Shared:
    """Proxy of an operator: ``step(k, row)`` once per k, every other attribute its own."""

    def __init__(self, op) -> None:
        self.op, self.k = op, -1

    def step(self, k: int, row) -> object:
        if k != self.k:
            self.k = k
            self.value = self.op.step(k, row)
        return self.value

    def release(self, p: int) -> None:
        """Several operators read a shared one: it keeps every position (one reader
        cannot know what the others still need)."""

    def __getattr__(self, name: str):
        if name in ("op", "k", "value"):       # not set yet (copy, unpickling)
            raise AttributeError(name)
        return getattr(self.op, name)
