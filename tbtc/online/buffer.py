"""Growable float64 arrays with a trailing batch axis (amortized O(1) append)."""
from __future__ import annotations

import numpy as np

__all__ = ["Buffer", "Table"]


class Buffer:
    """Rows ``0 … len-1`` of shape ``(N,)``; ``a[:k]`` is the valid part."""

    def __init__(self, n: int, fill: float = np.nan, capacity: int = 16) -> None:
        self.fill = fill
        self.a = np.full((capacity, n), fill)

    def ensure(self, k: int) -> np.ndarray:
        """Make room for rows ``0 … k-1`` and return the backing array."""
        if k > self.a.shape[0]:
            cap = max(k, 2 * self.a.shape[0])
            grown = np.full((cap,) + self.a.shape[1:], self.fill)
            grown[: self.a.shape[0]] = self.a
            self.a = grown
        return self.a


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
