"""An operator shared by several parents (a macro used twice) steps once per sample.

Operators step their children before themselves, so a child with two parents
would be stepped twice for one sample, and operators append to their signal on
every step.  The builders (:func:`tbtc.dag.memo_walk`) hand a shared operator out
wrapped in :class:`Shared`, which steps it on the first call for a prefix length
and reads through to it otherwise.  Only shared operators pay for the wrapper.

A :class:`Shared` keeps every position, as one reader cannot know what the others still
read.  Where the builder knows every reader (the parts of a bounded since,
:mod:`tbtc.online.past`), :func:`taps` gives each its own :class:`Tap` instead, and the
operator drops what all of them have released.
"""
from __future__ import annotations

__all__ = ["Shared", "Tap", "taps"]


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


class Tap(Shared):
    """One of the ``len(marks)`` readers of a shared operator, all known: a position is
    dropped once every reader has released it (``marks``: each reader's release)."""

    def __init__(self, shared: Shared, marks: list[int], i: int, target) -> None:
        self.op, self.shared, self.marks, self.i, self.target = shared.op, shared, marks, i, target

    def step(self, k: int, row) -> object:
        return self.shared.step(k, row)

    def release(self, p: int) -> None:
        self.marks[self.i] = p
        self.target.release(min(self.marks))


def taps(op, readers: int) -> list:
    """A handle on ``op`` for each of its ``readers`` (``op`` itself for one); an ``op``
    already :class:`Shared` by readers elsewhere keeps every position still."""
    if readers == 1:
        return [op]
    shared = op if isinstance(op, Shared) else Shared(op)
    marks = [0] * readers
    return [Tap(shared, marks, i, shared if shared is op else op) for i in range(readers)]
