"""Past-time windows along axis 0 (LANGUAGE.md §11), vectorized, O(R) per column.

A past operator at row r reads rows r − b … r − a and never a row before 0 (the first
position of the trace the grid evaluates on).  Each is its future twin run on the
reversed rows, where "before row 0" becomes "past the end" and holds the identity:

* :func:`previous` — ``out[r] = x[r − 1]``, −∞ at row 0;
* :func:`past_window` — ``out[r] = op(x[max(0, r − b)] … x[r − a])`` (``op`` max for O,
  min for H; the identity where no row is left), a reversed sliding window, or a running
  max/min when unbounded;
* :func:`since` — φ S[a,b] ψ as the reversed φ U[a,b] ψ: with r' = R − 1 − r,
  max_{k∈[r−b, r−a]} min(ψ[k], min φ[k+1..r]) is max_{k'∈[r'+a, r'+b]} min(ψ'[k'],
  min φ'[r'..k'−1]), the until of the reversed operands with ψ' = −∞ past their end.
"""
from __future__ import annotations

from collections.abc import Callable

import numpy as np

from tbtc.eval.windows import sliding

__all__ = ["previous", "past_window", "since"]

INF = np.inf

Until = Callable[[np.ndarray, np.ndarray, int, int | None, float, float], np.ndarray]


def previous(x: np.ndarray) -> np.ndarray:
    """``out[r] = x[r − 1]``; −∞ at row 0 (the first position has no previous one)."""
    out = np.full_like(x, -INF)
    out[1:] = x[:-1]
    return out


def past_window(x: np.ndarray, a: int, b: int | None, op: np.ufunc) -> np.ndarray:
    """``out[r] = op(x[k] for k ∈ [r − b, r − a], k ≥ 0)``; the identity of ``op`` (max ∅ = −∞,
    min ∅ = +∞) where no such k exists; ``b is None`` looks back to row 0."""
    identity = -INF if op is np.maximum else INF
    R = x.shape[0]
    if b is None:
        acc = op.accumulate(x, axis=0)
        out = np.full_like(x, identity)
        if a < R:
            out[a:] = acc[: R - a]
        return out
    return sliding(x[::-1], a, b, identity, op)[::-1]


def since(left: np.ndarray, right: np.ndarray, a: int, b: int | None,
          until: Until) -> np.ndarray:
    """φ S[a,b] ψ on rows, from ``until(left, right, a, b, e_left, e_right)``, the future
    engine's until with the fills it reads past the end (see the module docstring)."""
    return until(left[::-1], right[::-1], a, b, INF, -INF)[::-1]
