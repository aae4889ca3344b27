"""Growable float64 arrays with a trailing batch axis (amortized O(1) append).

A :class:`Buffer` holds rows ``base … top − 1`` of a signal indexed by position: its one
reader may :meth:`~Buffer.release` the positions it will not read again, and once those
are over half of the rows (and more than :data:`SLACK`) they are dropped, so a buffer
whose reader keeps a bounded look-back holds O(look-back) rows however long the stream.
Code that reads a buffer nobody releases may index ``a`` by position (``base`` stays 0);
:meth:`~Buffer.get`, :meth:`~Buffer.at`, :meth:`~Buffer.put` work either way.
"""
from __future__ import annotations

import numpy as np

__all__ = ["Buffer", "Table", "SLACK"]

SLACK = 32          # released rows kept before a buffer is compacted (tests set 0)
EVERY = 16          # operators release every EVERY-th step (k % EVERY == 0; tests set 1)


class Buffer:
    """Rows of shape ``(N,)`` by position; ``a[p - base]`` is position p."""

    def __init__(self, n: int, fill: float = np.nan, capacity: int = 16) -> None:
        self.fill = fill
        self.a = np.full((capacity, n), fill)
        self.cap = capacity          # rows of a
        self.base = 0
        self.top = 0                 # one past the highest position written

    def ensure(self, k: int) -> np.ndarray:
        """Make room for positions ``base … k-1`` and return the backing array."""
        need = k - self.base
        if need > self.cap:
            cap = max(need, 2 * self.cap)
            grown = np.full((cap,) + self.a.shape[1:], self.fill)
            grown[: self.cap] = self.a
            self.a, self.cap = grown, cap
        if k > self.top:
            self.top = k
        return self.a

    def put(self, lo: int, hi: int, rows) -> None:
        """Positions ``lo … hi − 1`` (those below ``base`` are dropped, unread)."""
        a, base = self.ensure(hi), self.base
        if lo < base:
            rows = rows[base - lo:]
            lo = base
        a[lo - base:hi - base] = rows

    def set(self, p: int, row) -> None:
        if p >= self.top:
            if p - self.base >= self.cap:
                self.ensure(p + 1)
            self.top = p + 1
        self.a[p - self.base] = row

    def get(self, lo: int, hi: int) -> np.ndarray:
        """Positions ``lo … hi − 1`` (a view; lo ≥ ``base``)."""
        return self.a[lo - self.base:hi - self.base]

    def at(self, p: int) -> np.ndarray:
        return self.a[p - self.base]

    def release(self, p: int) -> None:
        """Positions below ``p`` will not be read again."""
        dead = min(p, self.top) - self.base
        if dead > SLACK and 2 * dead > self.top - self.base:
            keep = self.top - self.base - dead
            a = self.a
            a[:keep] = a[dead:dead + keep]
            a[keep:keep + dead] = self.fill
            self.base += dead


class Table:
    """A square table ``t[l, i]`` (``l, i < k``) of shape ``(k, k, N)``, grown by doubling."""

    def __init__(self, n: int, fill: float, capacity: int = 8) -> None:
        self.fill = fill
        self.a = np.full((capacity, capacity, n), fill)

    def ensure(self, k: int) -> np.ndarray:
        if k > self.a.shape[0]:
            cap = max(k, 2 * self.a.shape[0])
            grown = np.full((cap, cap) + self.a.shape[2:], self.fill)
            old = self.a.shape[0]
            grown[:old, :old] = self.a
            self.a = grown
        return self.a
