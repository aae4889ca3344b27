"""Trees in context: max-min products of a node's segment table with boundary vectors.

With the boundary notation of :mod:`tbtc.eval.leaf` ([b1, b2) is σ_{b1} … σ_{b2−1})
and T the node's table, every node answers, for (n + 1, K) arrays D and W,

    forward(T, D)[b2]  = max_{b1 < b2} min(D[b1], T[b1, b2])     (non-empty segments)
    backward(T, W)[b1] = max_{b2 > b1} min(T[b1, b2], W[b2])

and has one value on every empty segment, :func:`tbtc.semantics.tree_empty` (LANGUAGE.md §6).  A
prefix family [l, ·] is ``forward`` of the unit vector at l, a suffix family
[·, u] ``backward`` of the unit vector at u + 1.  Max distributes over min,
max_l min(A[l, i], B) = min(max_l A[l, i], B), so the distributive operators
never build a table:

* seq(T1, T2):  forward = forward'(T2, forward(T1, D)), backward likewise, where
  the primed product also lets T2 take the empty segment (min(F, ρ(T2, ∅))); an
  n-ary seq is the right-nested chain, a left-to-right DP over end positions.
* fallback:     forward = max_j forward(Tj, running max of D);
  backward = reversed running max of max_j backward(Tj, W).
* repeat[a,b]:  F_k = forward(T, F_{k−1}), the max of F_k over k ∈ [max(a,1), b],
  stopped as soon as F_k ≤ max_{j<k} F_j everywhere (then no later k can raise it).
* par[1]:       max_j of the children's products.
* par[M], M > 1, and timeout are not distributive, but timeout[t] has *reach*
  ≤ t — its value on [s, s + d) no longer changes for d ≥ t — and par[M] the
  largest of its children's (a bounded leaf: H + 1).  A node of reach L < n is
  multiplied through its band, ρ on the segments of length ≤ L
  (:mod:`tbtc.eval.band`), which a subtree gives in windows of G + L − 1 samples
  (a segment reads only its own samples); timeout[t] with t ≥ n is its child.
  Only par[M] over a child of unbounded reach still combines the rows of its
  finite starts in blocks — O(n) rows of the children, O(n · block) memory.

Cost: a node costs the sum of its children's products, so a tree of leaves of
horizon ≤ H costs O(|T| · n · H) per query, with timeout[t] O(n · (G + t)) per
node below it (G = ``_GROUP``), and O(|T| · n² · H) only for par[M > 1] over an
unbounded child under a context with a free start; leaves with nested unbounded
operators cost O(n²) per product.
"""
from __future__ import annotations

import functools

import numpy as np

from tbtc import ir
from tbtc.eval import band as bd
from tbtc.eval import leaf
from tbtc.eval.stl import Signals, horizon
from tbtc.semantics import tree_empty

__all__ = ["forward", "backward", "forward_incl_empty", "backward_incl_empty",
           "rows", "band", "unit", "chain"]

INF = np.inf
_BLOCK = 1 << 22
_GROUP = 128              # starts per window of a band (each window costs (G + L)·G)
_MEMO = 1 << 10           # products and bands up to this size are kept on the trace
_LEAF_BAND = 64           # up to this reach a leaf's band is one skewed grid


def unit(n: int, where: int | np.ndarray, value: float = INF) -> np.ndarray:
    """(n + 1, K) vectors that are ``value`` at the boundaries ``where`` and −∞ elsewhere."""
    where = np.atleast_1d(np.asarray(where, dtype=np.int64))
    out = np.full((n + 1, len(where)), -INF)
    out[where, np.arange(len(where))] = value
    return out


def chain(children: tuple[ir.Tree, ...]) -> ir.Tree:
    """The right-nested remainder seq(T_k, ..., T_n) as one node (itself when k = n)."""
    return children[0] if len(children) == 1 else ir.Sequence(children)


# --------------------------------------------------------------------- products
def forward(node: ir.Tree, sig: Signals, D: np.ndarray) -> np.ndarray:
    """max_{b1 < b2} min(D[b1], ρ(T, [b1, b2−1])) for every end boundary b2."""
    return _kept(_forward, "forward", node, sig, D)


def backward(node: ir.Tree, sig: Signals, W: np.ndarray) -> np.ndarray:
    """max_{b2 > b1} min(ρ(T, [b1, b2−1]), W[b2]) for every start boundary b1."""
    return _kept(_backward, "backward", node, sig, W)


def _kept(product, name: str, node: ir.Tree, sig: Signals, V: np.ndarray) -> np.ndarray:
    """Small products are kept on the trace (read-only): the witness walk asks a nest of
    timeouts on one short window for the same deeper products once per level."""
    if V.size > _MEMO:
        return product(node, sig, V)
    key = (name, id(node), V.shape, V.tobytes())
    if key not in sig.memo:
        out = product(node, sig, V)
        out.flags.writeable = False
        sig.memo[key] = (node, out)
    return sig.memo[key][1]


@functools.singledispatch
def _forward(node: ir.Tree, sig: Signals, D: np.ndarray) -> np.ndarray:
    raise TypeError(f"not a tree node: {type(node).__name__}")


@functools.singledispatch
def _backward(node: ir.Tree, sig: Signals, W: np.ndarray) -> np.ndarray:
    raise TypeError(f"not a tree node: {type(node).__name__}")


def forward_incl_empty(node: ir.Tree, sig: Signals, D: np.ndarray) -> np.ndarray:
    """``forward`` that also lets the node take the empty segment [b2, b2)."""
    return np.maximum(forward(node, sig, D), np.minimum(D, tree_empty(node)))


def backward_incl_empty(node: ir.Tree, sig: Signals, W: np.ndarray) -> np.ndarray:
    """``backward`` that also lets the node take the empty segment [b1, b1)."""
    return np.maximum(backward(node, sig, W), np.minimum(W, tree_empty(node)))


@_forward.register
def _(node: ir.Leaf, sig: Signals, D: np.ndarray) -> np.ndarray:
    return leaf.forward(node.formula, sig, D)


@_backward.register
def _(node: ir.Leaf, sig: Signals, W: np.ndarray) -> np.ndarray:
    return leaf.backward(node.formula, sig, W)


@_forward.register
def _(node: ir.Sequence, sig: Signals, D: np.ndarray) -> np.ndarray:
    *init, last = node.children
    for child in init:
        D = forward(child, sig, D)
    return forward_incl_empty(last, sig, D)


@_backward.register
def _(node: ir.Sequence, sig: Signals, W: np.ndarray) -> np.ndarray:
    *init, last = node.children
    W = backward_incl_empty(last, sig, W)
    for child in reversed(init):
        W = backward(child, sig, W)
    return W


@_forward.register
def _(node: ir.Fallback, sig: Signals, D: np.ndarray) -> np.ndarray:
    start = np.maximum.accumulate(D, axis=0)      # any start at or after the segment's
    return functools.reduce(np.maximum, (forward(c, sig, start) for c in node.children))


@_backward.register
def _(node: ir.Fallback, sig: Signals, W: np.ndarray) -> np.ndarray:
    best = functools.reduce(np.maximum, (backward(c, sig, W) for c in node.children))
    return np.maximum.accumulate(best[::-1], axis=0)[::-1]


def repeat_counts(node: ir.Repeat) -> tuple[int, int | None]:
    """The counts k ≥ 1 of repeat[a, b] that can fit a non-empty segment: [max(a, 1), b]."""
    return max(node.lo, 1), node.hi


def flat_counts(node: ir.Repeat) -> tuple[int, int | None, ir.Tree]:
    """(lo, hi, T): directly nested repeats as one, when the counts form an interval.

    A non-empty piece of repeat[c, d](T) is T^m, m ∈ [max(c, 1), d], so j such pieces
    are T^m for m ∈ [j·c', j·d] and repeat[a, b](repeat[c, d](T)) is T^m for m in the
    union over j ∈ [max(a, 1), b] — one interval when consecutive ones touch,
    (j + 1)·c' ≤ j·d + 1, which holds for every j from the first on when it holds
    there.  Evaluating the nest as one repeat costs one power per count instead of a
    power of the inner repeat per power of the outer (2^depth for depth nested
    ``repeat[0, 2]``).
    """
    lo, hi = repeat_counts(node)
    child = node.child
    while isinstance(child, ir.Repeat) and (hi is None or lo <= hi):   # hi = 0: only ∅
        c, d = repeat_counts(child)
        if d is not None and hi != lo and lo * (d - c) < c - 1:
            break                                     # gaps between the counts
        lo, hi = lo * c, (None if d is None or hi is None else hi * d)
        child = child.child
    return lo, hi, child


def _iterate(step, node: ir.Repeat, sig: Signals, V: np.ndarray) -> np.ndarray:
    lo, hi, child = flat_counts(node)
    acc = None
    k = 0
    while (hi is None or k < hi) and k < sig.n:
        k += 1
        V = step(child, sig, V)
        if k >= lo:
            if acc is not None and np.all(V <= acc):
                break                             # later powers cannot exceed acc
            acc = V if acc is None else np.maximum(acc, V)
        if not np.any(V > -INF):
            break
    return acc if acc is not None else np.full(V.shape, -INF)


@_forward.register
def _(node: ir.Repeat, sig: Signals, D: np.ndarray) -> np.ndarray:
    return _iterate(forward, node, sig, D)


@_backward.register
def _(node: ir.Repeat, sig: Signals, W: np.ndarray) -> np.ndarray:
    return _iterate(backward, node, sig, W)


# --------------------------------------------------------------------- reach and bands
def band(node: ir.Tree, sig: Signals, L: int, starts: np.ndarray) -> np.ndarray:
    """(K, L): entry [k, d − 1] is ρ(T, [starts[k], starts[k] + d − 1]), −∞ past the trace."""
    if not len(starts):                           # every start was at n (just above)
        return np.empty((0, L))
    inside = starts < sig.n
    if not inside.all():                          # a start at n has no non-empty segment
        out = np.full((len(starts), L), -INF)
        out[inside] = band(node, sig, L, starts[inside])
        return out
    own = int(min(L, bd.reach(node)))
    if len(starts) * own > _MEMO:
        return bd.extend(_band(node, sig, own, starts), L, starts, sig.n)
    key = (id(node), own, starts.tobytes())       # small: a window's, asked once per level
    if key not in sig.memo:                       # of a nest of timeouts in the walk
        sig.memo[key] = (node, _band(node, sig, own, starts))
    return bd.extend(sig.memo[key][1], L, starts, sig.n)


@functools.singledispatch
def _band(node: ir.Tree, sig: Signals, L: int, starts: np.ndarray) -> np.ndarray:
    """In windows: ρ(T, [s, s + d)) reads only σ_s … σ_{s+d−1}, so the starts of one bin
    of G share a window of G + L − 1 samples where their prefix families are forward
    products of unit vectors: O(n·(G + L)) in all.  Where a window would not be much
    shorter than the trace (the windows of a nested timeout) the trace is the window."""
    n = sig.n
    out = np.full((len(starts), L), -INF)
    group = max(1, min(max(_GROUP, L), _BLOCK // (L + _GROUP)))
    if n <= 2 * (group + L):
        step = max(1, _BLOCK // (n + 1))
        for k in range(0, len(starts), step):
            part = starts[k:k + step]
            out[k:k + step] = _read(forward(node, sig, unit(n, part)), part, L)
        return out
    order = np.argsort(starts, kind="stable")
    bins = starts[order] // group
    for which in np.split(order, np.flatnonzero(np.diff(bins)) + 1):
        lo = int(starts[which[0]]) // group * group
        hi = min(n, lo + group + L - 1)
        local = starts[which] - lo
        out[which] = _read(forward(node, sig.window(lo, hi), unit(hi - lo, local)), local, L)
    return out


def _read(R: np.ndarray, local: np.ndarray, L: int) -> np.ndarray:
    """B[k, d − 1] = R[local[k] + d, k] (−∞ past R's end) from prefix families R."""
    idx = local[:, None] + np.arange(1, L + 1)[None, :]
    got = R[np.minimum(idx, R.shape[0] - 1), np.arange(len(local))[:, None]]
    return np.where(idx < R.shape[0], got, -INF)


@_band.register
def _(node: ir.Leaf, sig: Signals, L: int, starts: np.ndarray) -> np.ndarray:
    phi = node.formula
    if L == 1 and horizon(phi) == 0:
        return sig.signal(phi)[starts][:, None]
    if L > _LEAF_BAND:
        return _band.dispatch(object)(node, sig, L, starts)
    return bd.leaf_band(phi, sig, L, starts)


@_band.register
def _(node: ir.Timeout, sig: Signals, L: int, starts: np.ndarray) -> np.ndarray:
    return band(node.child, sig, L, starts)       # L ≤ t: the child's own band


@_band.register
def _(node: ir.Parallel, sig: Signals, L: int, starts: np.ndarray) -> np.ndarray:
    return _mth(node, [band(c, sig, L, starts) for c in node.children])


def _blocks(node: ir.Tree, sig: Signals, L: int, starts: np.ndarray):
    step = max(1, _BLOCK // (8 * L))
    for k in range(0, len(starts), step):
        part = starts[k:k + step]
        yield part, band(node, sig, L, part)


def _banded(node: ir.Tree, sig: Signals) -> int | None:
    """The node's reach when it is shorter than the trace (else its band is its table)."""
    L = bd.reach(node)
    return int(L) if L < sig.n else None


def _band_forward(node: ir.Tree, sig: Signals, D: np.ndarray, L: int) -> np.ndarray:
    live = np.nonzero((D[:sig.n] > -INF).any(axis=1))[0]
    return bd.forward(_blocks(node, sig, L, live), D, L)


def _band_backward(node: ir.Tree, sig: Signals, W: np.ndarray, L: int) -> np.ndarray:
    ends = np.nonzero((W[1:] > -INF).any(axis=1))[0]
    starts = np.arange(int(ends[-1]) + 1 if len(ends) else 0)
    return bd.backward(_blocks(node, sig, L, starts), W, L)


# --------------------------------------------------------------------- par and timeout: rows
@functools.singledispatch
def rows(node: ir.Tree, sig: Signals, starts: np.ndarray) -> np.ndarray:
    """(n + 1, K): column k is ρ(T, [starts[k], b2 − 1]) for b2 > starts[k], −∞ before."""
    return forward(node, sig, unit(sig.n, starts))


@rows.register(ir.Parallel)
@rows.register(ir.Timeout)
def _(node: ir.Parallel | ir.Timeout, sig: Signals, starts: np.ndarray) -> np.ndarray:
    starts = np.asarray(starts, dtype=np.int64)
    L = _banded(node, sig)
    if L is not None:
        return bd.rows(band(node, sig, L, starts), starts, sig.n)
    if isinstance(node, ir.Timeout):              # t ≥ n: every segment fits the timeout
        return rows(node.child, sig, starts)
    return _mth(node, [rows(c, sig, starts) for c in node.children])


def _mth(node: ir.Parallel, values: list[np.ndarray]) -> np.ndarray:
    if node.m == 1:
        return functools.reduce(np.maximum, values)
    if node.m == len(values):
        return functools.reduce(np.minimum, values)
    return -np.sort(-np.stack(values), axis=0)[node.m - 1]


def _via_rows_forward(node: ir.Tree, sig: Signals, D: np.ndarray) -> np.ndarray:
    pts = leaf.points(D)
    if pts is not None:
        idx, vals = pts
        return np.minimum(rows(node, sig, idx), vals[None, :])
    n = sig.n
    out = np.full(D.shape, -INF)
    live = np.nonzero((D[:n] > -INF).any(axis=1))[0]
    step = max(1, _BLOCK // ((n + 1) * D.shape[1]))
    for k in range(0, len(live), step):
        block = live[k:k + step]
        r = rows(node, sig, block)                # (n + 1, B)
        part = np.max(np.minimum(r[:, :, None], D[block][None, :, :]), axis=1)
        np.maximum(out, part, out=out)
    return out


def _via_rows_backward(node: ir.Tree, sig: Signals, W: np.ndarray) -> np.ndarray:
    n = sig.n
    out = np.full(W.shape, -INF)
    step = max(1, _BLOCK // ((n + 1) * W.shape[1]))
    for s in range(0, n, step):
        block = np.arange(s, min(n, s + step))
        r = rows(node, sig, block)                # (n + 1, B)
        out[block] = np.max(np.minimum(r[:, :, None], W[:, None, :]), axis=0)
    return out


@_forward.register
def _(node: ir.Parallel, sig: Signals, D: np.ndarray) -> np.ndarray:
    if node.m == 1:
        return functools.reduce(np.maximum, (forward(c, sig, D) for c in node.children))
    L = _banded(node, sig)
    return _via_rows_forward(node, sig, D) if L is None else _band_forward(node, sig, D, L)


@_backward.register
def _(node: ir.Parallel, sig: Signals, W: np.ndarray) -> np.ndarray:
    if node.m == 1:
        return functools.reduce(np.maximum, (backward(c, sig, W) for c in node.children))
    pts = leaf.points(W)
    if pts is not None:                           # suffix families: the M-th of the children's
        idx, vals = pts
        cols = [backward(c, sig, unit(sig.n, idx)) for c in node.children]
        return np.minimum(_mth(node, cols), vals[None, :])
    L = _banded(node, sig)
    return _via_rows_backward(node, sig, W) if L is None else _band_backward(node, sig, W, L)


@_forward.register
def _(node: ir.Timeout, sig: Signals, D: np.ndarray) -> np.ndarray:
    L = _banded(node, sig)                        # None: t ≥ n, the timeout never cuts
    return forward(node.child, sig, D) if L is None else _band_forward(node, sig, D, L)


@_backward.register
def _(node: ir.Timeout, sig: Signals, W: np.ndarray) -> np.ndarray:
    L = _banded(node, sig)
    return backward(node.child, sig, W) if L is None else _band_backward(node, sig, W, L)
