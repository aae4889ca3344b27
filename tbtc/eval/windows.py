"""Vectorized window primitives along axis 0 of float64 arrays (no per-sample loops).

Every function treats the rows past the end of the array as holding a constant
``fill`` (the value of an operand on the empty suffix), so a window that runs
past the end is exact.  Robustness values are only combined by min, max and
negation, so no ``inf - inf`` can arise here.

* :func:`sliding` — ``out[r] = op(x[r+a], ..., x[r+b])`` in O(R) per column
  (van Herk / Gil-Werman: prefix and suffix accumulations inside blocks of the
  window's width).
* :func:`clamp_scan` — the prefix composition of ``f_i(x) = max(a_i, min(b_i, x))``,
  a work-efficient O(R) scan in O(log R) vectorized rounds; it solves the
  max-min recurrences of unbounded until and of unbounded G in a tree context.
* :func:`shift` — ``out[r] = x[r+k]`` with the fill past the end.
"""
from __future__ import annotations

import numpy as np

__all__ = ["shift", "sliding", "clamp_scan", "reverse_clamp_scan", "cummax", "revcummax"]

INF = np.inf


def shift(x: np.ndarray, k: int, fill: float) -> np.ndarray:
    """``out[r] = x[r + k]`` for ``r + k < R``, else ``fill`` (k ≥ 0)."""
    if k == 0:
        return x
    out = np.full_like(x, fill)
    if k < x.shape[0]:
        out[: x.shape[0] - k] = x[k:]
    return out


def sliding(x: np.ndarray, a: int, b: int, fill: float, op: np.ufunc) -> np.ndarray:
    """``out[r] = op.reduce(x[r+a .. r+b])`` with rows ≥ R equal to ``fill``.

    ``op`` is ``np.maximum`` or ``np.minimum``.  Windows longer than the array
    are clamped: once a window reaches past the end, more rows of ``fill``
    change nothing.  Windows of up to 16 rows are reduced directly (w passes);
    longer ones by van Herk/Gil-Werman: with blocks of w rows, prefix and
    suffix accumulations inside each block give
    out[t] = op(suffix[t], prefix[t + w − 1]) — three passes whatever w is.
    """
    R = x.shape[0]
    b = min(b, R)
    a = min(a, b)
    w = b - a + 1
    if w == 1:
        return shift(x, a, fill)
    total = R + w - 1
    blocks = -(-total // w)
    y = np.full((blocks * w,) + x.shape[1:], fill)
    m = max(0, R - a)
    y[:m] = x[a:a + m]
    if w <= 16:
        out = y[:R].copy()
        for k in range(1, w):
            op(out, y[k:k + R], out=out)
        return out
    y = y.reshape((blocks, w) + x.shape[1:])
    prefix, suffix = _block_scans(y, op)
    flat = (blocks * w,) + x.shape[1:]
    return op(suffix.reshape(flat)[:R], prefix.reshape(flat)[w - 1:w - 1 + R])


def _block_scans(y: np.ndarray, op: np.ufunc) -> tuple[np.ndarray, np.ndarray]:
    """Prefix and suffix accumulations along axis 1 (the rows inside each block).

    numpy's accumulate is slow along a short axis, so blocks that are short
    relative to their count are scanned by a loop over the w rows of a block
    (each step vectorized over all blocks); long blocks use accumulate.
    """
    w = y.shape[1]
    if w > 256:
        return op.accumulate(y, axis=1), op.accumulate(y[:, ::-1], axis=1)[:, ::-1]
    prefix = np.empty_like(y)
    suffix = np.empty_like(y)
    prefix[:, 0] = y[:, 0]
    suffix[:, w - 1] = y[:, w - 1]
    for k in range(1, w):
        op(prefix[:, k - 1], y[:, k], out=prefix[:, k])
        op(suffix[:, w - k], y[:, w - k - 1], out=suffix[:, w - k - 1])
    return prefix, suffix


def clamp_scan(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``x_i = max(a_i, min(b_i, x_{i-1}))`` along axis 0 with ``x_{-1} = -inf``.

    The maps ``f(x) = max(a, min(b, x))`` are closed under composition,
    ``f2∘f1 = (max(a2, min(b2, a1)), min(b2, b1))``, so the recurrence is a
    prefix scan; pairs are composed, the half-length problem is solved
    recursively and the odd positions filled in (Blelloch), O(R) work.
    """
    A, _ = _compose_prefix(a, b)
    return A


def reverse_clamp_scan(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``x_i = max(a_i, min(b_i, x_{i+1}))`` along axis 0 with ``x_R = -inf``."""
    return clamp_scan(a[::-1], b[::-1])[::-1]


def _compose_prefix(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = a.shape[0]
    if n <= 1:
        return a.copy(), b.copy()
    m = n // 2
    a0, b0 = a[0:2 * m:2], b[0:2 * m:2]
    a1, b1 = a[1:2 * m:2], b[1:2 * m:2]
    pa, pb = _compose_prefix(np.maximum(a1, np.minimum(b1, a0)), np.minimum(b1, b0))
    A = np.empty_like(a)
    B = np.empty_like(b)
    A[1:2 * m:2], B[1:2 * m:2] = pa, pb
    A[0], B[0] = a[0], b[0]
    ea, eb = a[2::2], b[2::2]
    k = ea.shape[0]
    A[2::2] = np.maximum(ea, np.minimum(eb, pa[:k]))
    B[2::2] = np.minimum(eb, pb[:k])
    return A, B


def cummax(x: np.ndarray, axis: int = 0) -> np.ndarray:
    """Running maximum along ``axis``."""
    return np.maximum.accumulate(x, axis=axis)


def revcummax(x: np.ndarray, axis: int = 0) -> np.ndarray:
    """``out[i] = max(x[i:])`` along ``axis``."""
    return np.flip(np.maximum.accumulate(np.flip(x, axis), axis=axis), axis)
