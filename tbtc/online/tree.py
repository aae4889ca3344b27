"""Incremental TBT operators over the family of segments that end at the newest sample.

After k samples a tree operator holds, for every stream of its cohort, either

* *first mode* (``out`` of shape ``(n,)``): ρ(T, [0, k−1]), the root's segment, or
* *all mode* (``out`` of shape ``(k+1, n)``): ``out[s] = ρ(T, [s, k−1])`` for every
  start s, ``out[k]`` being the empty segment.

What each operator asks of its children (LANGUAGE.md §6)::

    leaf φ            the formula's prefix signal: ρ(φ, σ^{[s,k−1]}) = sig[s]; with past
                      operators a history per start (:mod:`tbtc.online.clipped`)
    par[M]            the children in the same mode, M-th largest    O(c) first, O(c·k) all
    timeout[t]        the child, each start frozen once its t samples are in  O(1) / O(k)
    seq(T1, T2)       ρ = max_{i ≥ s} min(ρ(T1, [s,i]), ρ(T2, [i+1,k−1])):
                      first mode: T1 in first mode, T2 an *ends* stream of
                      :mod:`tbtc.online.chain` (O(d) for leaves of bounded STL);
                      all mode: T1's values are final once i < k, kept as a table
                      H[s,i], O(k²); T2 in all mode
    fallback          first mode: the chain's ends stream (O(Σ children));
                      all mode: max_{i ≥ s} max_j ρ(Tj, [i,k−1]), a reversed running max  O(c·k)
    repeat[a,b]       first mode: the chain's ends stream, one copy of T per count, O(b·T);
                      all mode: powers T^j = seq(T, T^{j−1}) on the child's history
                      table, O(b·k²); b = ∞: the star S = max(T^0, seq(T, S)), O(k²)
                      with a loop over starts, then a copies of seq

Every cost is per sample, vectorized over the n streams, plus the children's.  All mode
is only built where an ends stream has no cheaper form (below a seq/fallback/repeat:
par[M > 1], timeout, or a leaf with an unbounded operator below its top, see
:class:`tbtc.online.chain.AllModeEnds`).  ``settle`` is the prefix
length from which a first-mode value is final (bounded leaves under par/timeout/not/
and/or); the monitor stops stepping a tree once it has settled.
"""
from __future__ import annotations

import functools
import math

import numpy as np

from tbtc import ir
from tbtc.online.chain import build_ends
from tbtc.online.formula import Row
from tbtc.online.tree_ops import (FallbackOp, LeafOp, ParallelOp, RepeatOp, SequenceOp,
                                  TimeoutOp, TreeOp, build_all)

__all__ = ["TreeOp", "LeafOp", "ParallelOp", "TimeoutOp", "SequenceOp", "FallbackOp", "RepeatOp",
           "SequenceFirst", "EndsFirst", "build_tree"]

INF = math.inf


class SequenceFirst(TreeOp):
    """First mode: max(E2[k−1], min(ρ(T1, [0,k−1]), ρ(T2, ∅))), E2 on w2[s] = ρ(T1, [0,s−1])."""

    def __init__(self, node: ir.Sequence, n: int) -> None:
        kids = node.children
        super().__init__(node, n, True, (build_tree(kids[0], n, True),))
        self.rest = build_ends(kids[1] if len(kids) == 2 else ir.Sequence(kids[1:]), n)
        self.last = np.full(n, -INF)

    def step(self, k: int, row: Row) -> None:
        t1 = self.children[0]
        t1.step(k, row)
        e2 = self.rest.step(k, row, self.last)
        self.last = t1.out.copy()
        self.out = np.maximum(e2, np.minimum(self.last, self.rest.empty))

    def compute(self, k: int) -> np.ndarray:
        return np.full(self.n, -INF)            # k = 0: no split point


class EndsFirst(TreeOp):
    """First mode of any tree as its ends stream on w = (+∞, −∞, −∞, …): E[k−1] = ρ(T, [0, k−1])."""

    def __init__(self, node: ir.Tree, n: int) -> None:
        super().__init__(node, n, True)
        self.ends = build_ends(node, n)
        self.top, self.bottom = np.full(n, INF), np.full(n, -INF)

    def step(self, k: int, row: Row) -> None:
        self.out = self.ends.step(k, row, self.top if k == 1 else self.bottom)

    def compute(self, k: int) -> np.ndarray:
        return np.full(self.n, self.ends.empty)


# --------------------------------------------------------------------- construction
@functools.singledispatch
def build_tree(node: ir.Tree, n: int, first: bool = True) -> TreeOp:
    """The incremental operator for ``node`` over ``n`` streams (started at k = 0)."""
    raise TypeError(f"not a tree node: {type(node).__name__}")


@build_tree.register
def _(node: ir.Leaf, n: int, first: bool = True) -> TreeOp:
    return LeafOp(node, n, True).start() if first else build_all(node, n)


@build_tree.register
def _(node: ir.Parallel, n: int, first: bool = True) -> TreeOp:
    if not first:
        return build_all(node, n)
    kids = tuple(build_tree(c, n, True) for c in node.children)
    return ParallelOp(node, n, True, kids).start()


@build_tree.register
def _(node: ir.Timeout, n: int, first: bool = True) -> TreeOp:
    if not first:
        return build_all(node, n)
    return TimeoutOp(node, n, True, build_tree(node.child, n, True)).start()


@build_tree.register
def _(node: ir.Sequence, n: int, first: bool = True) -> TreeOp:
    return SequenceFirst(node, n).start() if first else build_all(node, n)


@build_tree.register
def _(node: ir.Fallback, n: int, first: bool = True) -> TreeOp:
    return EndsFirst(node, n).start() if first else build_all(node, n)


@build_tree.register
def _(node: ir.Repeat, n: int, first: bool = True) -> TreeOp:
    return EndsFirst(node, n).start() if first else build_all(node, n)
