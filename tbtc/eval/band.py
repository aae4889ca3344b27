"""Banded max-min products: nodes whose value on [s, s + d) stops changing at d = L.

A tree node has *reach* L when T[s, s + d] = T[s, s + L] for every d ≥ L (boundary
notation of :mod:`tbtc.eval.leaf`): timeout[t] has reach ≤ t, a bounded leaf H + 1,
par the largest of its children's.  Its products then need only its *band*
B[k, d − 1] = T[s_k, s_k + d], d ∈ [1, L] (−∞ where s_k + d > n), at the live starts
s_k, and the segments longer than L see the band's last column r[s] = B[s, L − 1]:

    forward(D)[b2]  = max( max_{d ≤ L} min(D[b2 − d], B[b2 − d, d − 1]),
                           max_{b1 < b2 − L} min(D[b1], r[b1]) )            a running max
    backward(W)[b1] = max( max_{d ≤ L} min(B[b1, d − 1], W[b1 + d]),
                           min(r[b1], max_{b2 > b1 + L} W[b2]) )           a reversed one

O(n·L·K) for K queries, memory one block of the band.  Rows (a node's values
T[s, ·] for given starts, what par[M] combines) are read off the band the same way.
"""
from __future__ import annotations

import functools
from collections.abc import Iterable

import numpy as np

from tbtc import ir
from tbtc.eval.stl import Grid, Signals, grid_robustness, horizon
from tbtc.eval.windows import revcummax

__all__ = ["reach", "leaf_band", "forward", "backward", "rows", "extend"]

INF = np.inf
_BLOCK = 1 << 22
Blocks = Iterable[tuple[np.ndarray, np.ndarray]]     # (starts, band at those starts)


@functools.singledispatch
def reach(node: ir.Tree) -> float:
    """L with ρ(T, [s, s + d)) = ρ(T, [s, s + L)) for every d ≥ L (see the module docstring)."""
    return INF


@reach.register
def _(node: ir.Leaf) -> float:
    return horizon(node.formula) + 1          # from there every window is inside the segment


@reach.register
def _(node: ir.Timeout) -> float:
    return min(node.t, reach(node.child))


@reach.register
def _(node: ir.Parallel) -> float:
    return max(reach(c) for c in node.children)


def leaf_band(phi: ir.Formula, sig: Signals, L: int, starts: np.ndarray) -> np.ndarray:
    """(K, L): [k, d − 1] = ρ(φ, σ^{[s_k, s_k + d − 1]}) from skewed grids over the ends."""
    out = np.empty((len(starts), L))
    step = max(1, _BLOCK // (L * L))
    d = np.arange(1, L + 1)[None, :]
    for k in range(0, len(starts), step):         # a skewed grid over the ends they need
        e = starts[k:k + step, None] + d - 1
        ends = np.unique(np.minimum(e, sig.n - 1))
        g = grid_robustness(phi, Grid.skewed(sig, ends, L))   # g[L − d, c]: [e_c − d + 1, e_c]
        got = g[L - d, np.searchsorted(ends, np.minimum(e, sig.n - 1))]
        out[k:k + step] = np.where(e < sig.n, got, -INF)
    return out


def forward(blocks: Blocks, D: np.ndarray, L: int) -> np.ndarray:
    """max_{b1 < b2} min(D[b1], T[b1, b2]) from the band blocks of the starts where D is live.

    >>> B = np.array([[1.0, 2.0], [3.0, -INF]])       # T[0, 1] = 1, T[0, 2] = 2, T[1, 2] = 3
    >>> forward([(np.array([0, 1]), B)], np.array([[INF], [0.5], [-INF]]), 2)[:, 0].tolist()
    [-inf, 1.0, 2.0]
    """
    n = D.shape[0] - 1
    out = np.full(D.shape, -INF)
    r = np.full(n, -INF)
    for starts, B in blocks:
        for d in range(1, L + 1):
            ok = starts + d <= n
            s = starts[ok]
            out[s + d] = np.maximum(out[s + d], np.minimum(D[s], B[ok, d - 1, None]))
        r[starts] = B[:, L - 1]
    if L < n:
        run = np.maximum.accumulate(np.minimum(D[:n], r[:, None]), axis=0)
        np.maximum(out[L + 1:], run[: n - L], out=out[L + 1:])
    return out


def backward(blocks: Blocks, W: np.ndarray, L: int) -> np.ndarray:
    """max_{b2 > b1} min(T[b1, b2], W[b2]) at the starts of the blocks (−∞ elsewhere).

    >>> B = np.array([[1.0, 2.0], [3.0, -INF]])
    >>> backward([(np.array([0, 1]), B)], np.array([[-INF], [-INF], [INF]]), 2)[:, 0].tolist()
    [2.0, 3.0, -inf]
    """
    n = W.shape[0] - 1
    out = np.full(W.shape, -INF)
    r = np.full(n, -INF)
    for starts, B in blocks:
        for d in range(1, L + 1):
            ok = starts + d <= n
            s = starts[ok]
            out[s] = np.maximum(out[s], np.minimum(B[ok, d - 1, None], W[s + d]))
        r[starts] = B[:, L - 1]
    if L < n:
        tail = revcummax(W)
        np.maximum(out[: n - L], np.minimum(r[: n - L, None], tail[L + 1:]), out=out[: n - L])
    return out


def rows(B: np.ndarray, starts: np.ndarray, n: int) -> np.ndarray:
    """(n + 1, K): column k is T[starts[k], b2] for b2 > starts[k], −∞ before.

    >>> rows(np.array([[1.0, 2.0]]), np.array([0]), 3)[:, 0].tolist()
    [-inf, 1.0, 2.0, 2.0]
    """
    L = B.shape[1]
    d = np.arange(n + 1)[:, None] - starts[None, :]
    out = B[np.arange(len(starts))[None, :], np.clip(d, 1, L) - 1]
    out[d <= 0] = -INF
    return out


def extend(B: np.ndarray, L: int, starts: np.ndarray, n: int) -> np.ndarray:
    """A band of reach B.shape[1] widened to L columns: the last column repeated, −∞ past n."""
    own = B.shape[1]
    if own >= L:
        return B
    out = np.concatenate([B, np.repeat(B[:, -1:], L - own, axis=1)], axis=1)
    out[starts[:, None] + np.arange(1, L + 1)[None, :] > n] = -INF
    return out
