"""Leaves in a tree context: max-min products of a formula's segment table with vectors.

Segments are written with *boundaries*: [b1, b2) is σ_{b1} … σ_{b2−1}, with
0 ≤ b1 ≤ b2 ≤ n (empty when b1 = b2).  A leaf's table is
T[b1, b2] = ρ(φ, σ^{[b1, b2−1]}).  Vectors are (n + 1, K) arrays (K queries
side by side, boundary on axis 0); only non-empty segments are used:

    forward(φ, D)[b2]  = max_{b1 < b2} min(D[b1], T[b1, b2])
    backward(φ, W)[b1] = max_{b2 > b1} min(T[b1, b2], W[b2])

A prefix family is ``forward`` of a unit vector (+∞ at b1, −∞ elsewhere), a
suffix family ``backward`` of one.  Cost per call (n samples, K queries, H the
formula's horizon, h the horizon of an unbounded G's operand):

* bounded φ: O(K·n·H) — T[b1, b2] = r[b1] for b2 − b1 > H (a running max of
  min(D, r)), and only a band of H diagonals is evaluated truncated;
* φ1 or φ2 (and →): the max of both sides, since max distributes over min;
* F[a,∞) ψ: ψ's product with the running max of D shifted by a (a fallback);
* G[a,∞) ψ with ψ bounded: O(K·n·h) plus a max-min scan
  V[c] = min(r[c−1], max(D[c−a−1], V[c−1]));
* anything else unbounded: the table, built in blocks of ends, O(K·n²).
"""
from __future__ import annotations

import numpy as np

from tbtc import ir
from tbtc.deep import deep_if
from tbtc.eval.stl import Grid, Signals, grid_robustness, horizon
from tbtc.semantics import has_past
from tbtc.eval.windows import clamp_scan, reverse_clamp_scan, revcummax, shift, sliding

__all__ = ["forward", "backward", "points"]

INF = np.inf
_BLOCK = 1 << 21


def points(V: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(index, value) per column when every column of V has at most one finite entry."""
    finite = V > -INF
    counts = finite.sum(axis=0)
    if np.any(counts > 1):
        return None
    idx = np.argmax(finite, axis=0)
    vals = np.where(counts == 1, V[idx, np.arange(V.shape[1])], -INF)
    return idx, vals


def _delay(D: np.ndarray, a: int) -> np.ndarray:
    """out[j] = D[j − a] (−∞ for j < a)."""
    if a == 0:
        return D
    out = np.full_like(D, -INF)
    if a < D.shape[0]:
        out[a:] = D[:-a]
    return out


def forward(phi: ir.Formula, sig: Signals, D: np.ndarray) -> np.ndarray:
    """max_{b1 < b2} min(D[b1], ρ(φ, σ^{[b1, b2−1]})) for every b2 (see the module docstring)."""
    return deep_if(phi.depth, _product, phi, sig, D, True, {})


def backward(phi: ir.Formula, sig: Signals, W: np.ndarray) -> np.ndarray:
    """max_{b2 > b1} min(ρ(φ, σ^{[b1, b2−1]}), W[b2]) for every b1."""
    return deep_if(phi.depth, _product, phi, sig, W, False, {})


def _product(phi: ir.Formula, sig: Signals, V: np.ndarray, fwd: bool, memo: dict) -> np.ndarray:
    """forward (``fwd``) or backward; ``memo`` holds each (subformula, vector) done once,
    and the vector itself so that its id stays its own."""
    key = (id(phi), id(V))
    if key not in memo:
        memo[key] = (V, _directed(phi, sig, V, fwd, memo))
    return memo[key][1]


def _directed(phi: ir.Formula, sig: Signals, V: np.ndarray, fwd: bool, memo: dict
              ) -> np.ndarray:
    h = horizon(phi)
    match phi:
        # max distributes over min: split a disjunction when a side is unbounded (a bounded
        # one is cheaper as one band than as one band per disjunct: a 10⁵-term `or` chain)
        case ir.Or(left=l, right=r) if h == INF:
            return np.maximum(_product(l, sig, V, fwd, memo), _product(r, sig, V, fwd, memo))
        case ir.Implies(left=l, right=r) if h == INF:
            return np.maximum(_product(ir.Not(l), sig, V, fwd, memo),
                              _product(r, sig, V, fwd, memo))
        # a suffix of the segment is a trace of its own only without past operators
        case ir.Eventually(lo=a, hi=None, arg=psi) if not has_past(psi):
            if fwd:
                return _product(psi, sig, _delay(np.maximum.accumulate(V, axis=0), a), True,
                                memo)
            return shift(revcummax(_product(psi, sig, V, False, memo)), a, -INF)
        case ir.Always(lo=a, hi=None, arg=psi) if horizon(psi) < INF and not has_past(psi):
            return (_always_forward if fwd else _always_backward)(a, psi, sig, V)
    if h < INF:
        return (_band_forward if fwd else _band_backward)(phi, sig, V, min(h, sig.n))
    return (_table_forward if fwd else _table_backward)(phi, sig, V)


# --------------------------------------------------------------------- bounded formulas
def _band(phi: ir.Formula, sig: Signals, rows: int):
    """Blocks (e0, e1, G) with G[rows − d, c] = ρ(φ, σ^{[e − d + 1, e]}), e = e0 + c."""
    step = max(1, _BLOCK // rows)
    for e0 in range(0, sig.n, step):
        e1 = min(sig.n, e0 + step)
        yield e0, e1, grid_robustness(phi, Grid.skewed(sig, np.arange(e0, e1), rows))


def _band_columns(d: int, e0: int, e1: int) -> tuple[int, int]:
    """First column of a block whose segment of length d starts at ≥ 0, and the start there."""
    c0 = max(0, d - 1 - e0)
    return c0, e0 + c0 + 1 - d


def _band_runs(phi: ir.Formula, sig: Signals, h: int):
    """Per block and segment length d in [1, h], the cnt > 0 segments [s0 + c, end − 1 + c]
    (c < cnt) that start at ≥ 0: (end, s0, cnt, their ρ as a column)."""
    for e0, e1, g in _band(phi, sig, h):
        for d in range(1, h + 1):
            c0, s0 = _band_columns(d, e0, e1)
            if e1 - e0 - c0 > 0:
                yield e0 + c0 + 1, s0, e1 - e0 - c0, g[h - d, c0:, None]


def _band_forward(phi: ir.Formula, sig: Signals, D: np.ndarray, h: int) -> np.ndarray:
    n = sig.n
    out = np.full(D.shape, -INF)
    if n == 0:
        return out
    r = sig.signal(phi)
    if h + 1 <= n:                       # segments of length > h: T = r[b1]
        run = np.maximum.accumulate(np.minimum(D[:n], r[:, None]), axis=0)
        out[h + 1:] = run[: n - h]
    if h == 0:
        return out
    for end, s0, cnt, rho in _band_runs(phi, sig, h):
        seg = out[end:end + cnt]
        np.maximum(seg, np.minimum(D[s0:s0 + cnt], rho), out=seg)
    return out


def _band_backward(phi: ir.Formula, sig: Signals, W: np.ndarray, h: int) -> np.ndarray:
    n = sig.n
    out = np.full(W.shape, -INF)
    if n == 0:
        return out
    r = sig.signal(phi)
    if h + 1 <= n:
        out[: n - h] = np.minimum(r[: n - h, None], revcummax(W)[h + 1:])
    if h == 0:
        return out
    for end, s0, cnt, rho in _band_runs(phi, sig, h):
        seg = out[s0:s0 + cnt]
        np.maximum(seg, np.minimum(rho, W[end:end + cnt]), out=seg)
    return out


# --------------------------------------------------------------------- G[a,∞) over bounded ψ
def _suffix_band_min(psi: ir.Formula, sig: Signals, h: int):
    """Blocks (e0, e1, S) with S[d'−1, c] = min_{d ≤ d'} ρ(ψ, σ^{[e−d+1, e]}), e = e0 + c."""
    for e0, e1, g in _band(psi, sig, h):
        yield e0, e1, np.minimum.accumulate(g[::-1], axis=0)


def _window_runs(a: int, h: int, e0: int, e1: int, s: np.ndarray):
    """Per dd in [1, h] (b2 = b1 + a + dd), the cnt > 0 runs of block [e0, e1) of
    :func:`_suffix_band_min` whose b1 is ≥ 0: (end, s0 = b1, cnt, S[dd − 1] as a column), as
    :func:`_band_runs` for segments of length a + dd."""
    for dd in range(1, h + 1):
        c0, s0 = _band_columns(a + dd, e0, e1)
        if e1 - e0 - c0 > 0:
            yield e0 + c0 + 1, s0, e1 - e0 - c0, s[dd - 1, c0:, None]


def _always_forward(a: int, psi: ir.Formula, sig: Signals, D: np.ndarray) -> np.ndarray:
    n = sig.n
    out = np.full(D.shape, -INF)
    if n == 0:
        return out
    h = min(horizon(psi), n)
    r = sig.signal(psi)[:, None]
    if a >= 1:                           # b1 + a ≥ b2: the window is empty, G = +∞
        trailing = sliding(D[:n][::-1], 0, a - 1, -INF, np.maximum)[::-1]
        out[1:] = trailing
    v = np.full(D.shape, -INF)           # V[c] = max_{j<c} min(D[j−a], min r[j..c−1])
    v[1:] = clamp_scan(np.minimum(r, _delay(D, a)[:n]), np.broadcast_to(r, (n, D.shape[1])))
    if h == 0:
        return np.maximum(out, v)
    part = np.full(D.shape, -INF)
    part[h + 1:] = v[1:n + 1 - h]
    for e0, e1, s in _suffix_band_min(psi, sig, h):
        b2 = slice(e0 + 1, e1 + 1)
        part[b2] = np.minimum(part[b2], s[h - 1, :, None])
        for end, s0, cnt, rho in _window_runs(a, h, e0, e1, s):   # all of the window in the band
            seg = part[end:end + cnt]
            np.maximum(seg, np.minimum(D[s0:s0 + cnt], rho), out=seg)
    return np.maximum(out, part)


def _always_backward(a: int, psi: ir.Formula, sig: Signals, W: np.ndarray) -> np.ndarray:
    n = sig.n
    out = np.full(W.shape, -INF)
    if n == 0:
        return out
    h = min(horizon(psi), n)
    r = sig.signal(psi)[:, None]
    if a >= 1:                           # b2 ≤ b1 + a: the window is empty
        out[:n] = sliding(W, 1, a, -INF, np.maximum)[:n]
    wt = np.full(W.shape, -INF)          # Wt[c] = min(W[c+h], min band at c+h), c ≤ n−h
    wt[: n + 1 - h] = W[h:]
    band_parts = []
    for e0, e1, s in _suffix_band_min(psi, sig, h) if h else ():
        band_parts.append((e0, e1, s))
        k = max(0, h - 1 - e0)           # columns whose c = e + 1 − h is negative
        c0, c1 = e0 + k + 1 - h, e1 + 1 - h
        if c1 > c0:
            wt[c0:c1] = np.minimum(wt[c0:c1], s[h - 1, k:, None])
    y = reverse_clamp_scan(np.minimum(r, wt[1:n + 1]), np.broadcast_to(r, (n, W.shape[1])))
    out = np.maximum(out, shift(np.concatenate([y, np.full((1, W.shape[1]), -INF)]), a, -INF))
    for e0, e1, s in band_parts:
        for end, s0, cnt, rho in _window_runs(a, h, e0, e1, s):
            seg = out[s0:s0 + cnt]
            np.maximum(seg, np.minimum(rho, W[end:end + cnt]), out=seg)
    return out


# --------------------------------------------------------------------- unbounded: the table
def _table_blocks(phi: ir.Formula, sig: Signals, first: int, ends: np.ndarray):
    """Aligned blocks (ends, G) with G[p − first, c] = ρ(φ, σ^{[p, ends[c]]}), −∞ past the end."""
    if len(ends) == 0:
        return
    step = max(1, _BLOCK // max(1, int(ends.max()) + 1 - first))
    for k in range(0, len(ends), step):
        block = ends[k:k + step]
        grid = Grid.aligned(sig, first, block)
        yield block, grid.masked(grid_robustness(phi, grid), -INF)


def _table_forward(phi: ir.Formula, sig: Signals, D: np.ndarray) -> np.ndarray:
    n = sig.n
    out = np.full(D.shape, -INF)
    live = np.nonzero((D[:n] > -INF).any(axis=1))[0]
    if len(live) == 0:
        return out
    first = int(live[0])
    pts = points(D)
    for ends, g in _table_blocks(phi, sig, first, np.arange(first, n)):
        cols = ends + 1
        if pts is not None:
            idx, vals = pts
            rows = idx - first
            ok = (rows >= 0) & (rows < g.shape[0])
            picked = g[np.clip(rows, 0, g.shape[0] - 1)].T
            out[cols] = np.minimum(picked, np.where(ok, vals, -INF)[None, :])
            continue
        for k in range(D.shape[1]):      # a general vector per query: O(n²) each
            out[cols, k] = np.max(np.minimum(D[first:first + g.shape[0], k, None], g), axis=0)
    return out


def _table_backward(phi: ir.Formula, sig: Signals, W: np.ndarray) -> np.ndarray:
    out = np.full(W.shape, -INF)
    live = np.nonzero((W[1:] > -INF).any(axis=1))[0]   # ends e with W[e + 1] finite
    pts = points(W)
    for ends, g in _table_blocks(phi, sig, 0, live):
        rows = g.shape[0]
        if pts is not None:
            idx, vals = pts
            where = {int(e): c for c, e in enumerate(ends)}
            for k in range(W.shape[1]):  # one column per query: it is the suffix family
                c = where.get(int(idx[k]) - 1)
                if c is not None:
                    out[:rows, k] = np.minimum(g[:, c], vals[k])
            continue
        for k in range(W.shape[1]):
            part = np.max(np.minimum(g, W[ends + 1, k][None, :]), axis=1)
            np.maximum(out[:rows, k], part, out=out[:rows, k])
    return out
