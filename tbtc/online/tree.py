"""Incremental TBT operators over the family of segments that end at the newest sample.

After k samples a tree operator holds, for every stream of its cohort, either

* *first mode* (``out`` of shape ``(n,)``): ρ(T, [0, k−1]), the root's segment, or
* *all mode* (``out`` of shape ``(k+1, n)``): ``out[s] = ρ(T, [s, k−1])`` for every
  start s, ``out[k]`` being the empty segment.

What each operator asks of its children (LANGUAGE.md §6)::

    leaf φ            the formula's prefix signal: ρ(φ, σ^{[s,k−1]}) = sig[s]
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
from tbtc.online.buffer import Buffer, Table
from tbtc.online.chain import build_ends
from tbtc.online.first import build_formula
from tbtc.online.formula import FormulaOp, Row

__all__ = ["TreeOp", "build_tree"]

INF = math.inf


class TreeOp:
    """One tree operator occurrence over ``n`` streams; ``out`` is kept current."""

    node: ir.Tree
    children: tuple["TreeOp", ...] = ()

    def __init__(self, node: ir.Tree, n: int, first: bool,
                 children: tuple["TreeOp", ...] = ()) -> None:
        self.node, self.n, self.first, self.children = node, n, first, children

    def start(self) -> "TreeOp":
        self.out = self.compute(0)
        return self

    def step(self, k: int, row: Row) -> None:
        for c in self.children:
            c.step(k, row)
        self.out = self.compute(k)

    def compute(self, k: int) -> np.ndarray:
        raise NotImplementedError

    @property
    def settle(self) -> int | None:
        """The prefix length from which ``out`` (first mode) is final; ``None``: never."""
        return None


class LeafOp(TreeOp):
    def __init__(self, node: ir.Leaf, n: int, first: bool) -> None:
        super().__init__(node, n, first)
        self.formula: FormulaOp = build_formula(node.formula, n, first)

    def step(self, k: int, row: Row) -> None:
        self.formula.step(k, row)
        self.out = self.compute(k)

    def compute(self, k: int) -> np.ndarray:
        f = self.formula
        if self.first:
            return f.first(k)
        out = np.empty((k + 1, self.n))
        out[:k] = f.sig.a[:k]
        out[k] = f.empty
        return out

    @property
    def settle(self) -> int | None:
        return self.formula.settle if self.first else None


class ParallelOp(TreeOp):
    def compute(self, k: int) -> np.ndarray:
        outs, m = [c.out for c in self.children], self.node.m
        if m == 1 or m == len(outs):         # max / min: no sort
            return functools.reduce(np.maximum if m == 1 else np.minimum, outs)
        return np.sort(np.stack(outs), axis=0)[len(self.children) - self.node.m]

    @property
    def settle(self) -> int | None:
        ds = [c.settle for c in self.children]
        return None if not self.first or None in ds else max(ds)


class TimeoutOp(TreeOp):
    """ρ(timeout[t](T), [s, k−1]) = ρ(T, [s, min(k−1, s+t−1)])."""

    def __init__(self, node: ir.Timeout, n: int, first: bool, child: TreeOp) -> None:
        super().__init__(node, n, first, (child,))
        self.frozen = Buffer(n)

    def step(self, k: int, row: Row) -> None:
        if self.first and k > self.node.t:
            return                       # ρ(T, [0, t−1]) is final; the child is not needed
        super().step(k, row)

    def compute(self, k: int) -> np.ndarray:
        child = self.children[0].out
        if self.first:
            return child.copy()
        s = k - self.node.t              # the start whose t samples have just arrived
        out = child.copy()
        if s >= 0:
            a = self.frozen.ensure(s + 1)
            a[s] = child[s]
            out[: s + 1] = a[: s + 1]
        return out

    @property
    def settle(self) -> int | None:
        if not self.first:
            return None
        child = self.children[0].settle
        return self.node.t if child is None else min(self.node.t, child)


def _seq_all(table: np.ndarray, rest: np.ndarray, k: int) -> np.ndarray:
    """out[s] = max_{s ≤ i < k} min(H[s,i], rest[i+1]); out[k] = −∞ (H[s,i] = −∞ for i < s)."""
    out = np.full((k + 1,) + rest.shape[1:], -INF)
    if k:
        out[:k] = np.minimum(table[:k, :k], rest[None, 1:k + 1]).max(axis=1)
    return out


class History:
    """ρ(T, [s, i]) for every s ≤ i < k: column k−1 is the child's current all-mode ``out``."""

    def __init__(self, n: int) -> None:
        self.table = Table(n, -INF)

    def record(self, k: int, out: np.ndarray) -> np.ndarray:
        a = self.table.ensure(k)
        if k:
            a[:k, k - 1] = out[:k]
        return a


class SequenceOp(TreeOp):
    """All mode: out[s] = max_{s ≤ i < k} min(H[s,i], ρ(T2, [i+1, k−1]))."""

    def __init__(self, node: ir.Sequence, n: int, first: bool,
                 children: tuple[TreeOp, TreeOp]) -> None:
        super().__init__(node, n, first, children)
        self.history = History(n)

    def compute(self, k: int) -> np.ndarray:
        t1, t2 = (c.out for c in self.children)
        return _seq_all(self.history.record(k, t1), t2, k)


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


class FallbackOp(TreeOp):
    """All mode: out[s] = max_{i ≥ s} max_j ρ(Tj, [i, k−1])."""

    def compute(self, k: int) -> np.ndarray:
        w = np.max(np.stack([c.out[:k] for c in self.children]), axis=0)
        out = np.full((k + 1, self.n), -INF)
        out[:k] = np.maximum.accumulate(w[::-1], axis=0)[::-1]
        return out


class RepeatOp(TreeOp):
    """max_{j ∈ [a, b]} ρ(T^j), T^0 = +∞ on ∅ else −∞, T^j = seq(T, T^{j−1})."""

    def __init__(self, node: ir.Repeat, n: int, first: bool, child: TreeOp) -> None:
        super().__init__(node, n, first, (child,))
        self.history = History(n)

    def _star(self, table: np.ndarray, k: int) -> np.ndarray:
        star = np.full((k + 1, self.n), -INF)
        star[k] = INF
        for s in range(k - 1, -1, -1):
            star[s] = np.minimum(table[s, s:k], star[s + 1:k + 1]).max(axis=0)
        return star

    def compute(self, k: int) -> np.ndarray:
        table = self.history.record(k, self.children[0].out)
        a, b = self.node.lo, self.node.hi
        if b is None:
            power = self._star(table, k)
            for _ in range(a):
                power = _seq_all(table, power, k)
            best = power
        else:
            power = np.full((k + 1, self.n), -INF)
            power[k] = INF
            best = power if a == 0 else np.full((k + 1, self.n), -INF)
            for j in range(1, min(b, k) + 1):
                power = _seq_all(table, power, k)
                if j >= a:
                    best = np.maximum(best, power)
        return best


# --------------------------------------------------------------------- construction
@functools.singledispatch
def build_tree(node: ir.Tree, n: int, first: bool = True) -> TreeOp:
    """The incremental operator for ``node`` over ``n`` streams (started at k = 0)."""
    raise TypeError(f"not a tree node: {type(node).__name__}")


@build_tree.register
def _(node: ir.Leaf, n: int, first: bool = True) -> TreeOp:
    return LeafOp(node, n, first).start()


@build_tree.register
def _(node: ir.Parallel, n: int, first: bool = True) -> TreeOp:
    kids = tuple(build_tree(c, n, first) for c in node.children)
    return ParallelOp(node, n, first, kids).start()


@build_tree.register
def _(node: ir.Timeout, n: int, first: bool = True) -> TreeOp:
    return TimeoutOp(node, n, first, build_tree(node.child, n, first)).start()


@build_tree.register
def _(node: ir.Sequence, n: int, first: bool = True) -> TreeOp:
    if first:
        return SequenceFirst(node, n).start()
    kids = node.children
    rest = build_tree(ir.Sequence(kids[1:]), n, False) if len(kids) > 2 \
        else build_tree(kids[1], n, False)
    return SequenceOp(node, n, first, (build_tree(kids[0], n, first), rest)).start()


@build_tree.register
def _(node: ir.Fallback, n: int, first: bool = True) -> TreeOp:
    if first:
        return EndsFirst(node, n).start()
    kids = tuple(build_tree(c, n, False) for c in node.children)
    return FallbackOp(node, n, first, kids).start()


@build_tree.register
def _(node: ir.Repeat, n: int, first: bool = True) -> TreeOp:
    if first:
        return EndsFirst(node, n).start()
    return RepeatOp(node, n, first, build_tree(node.child, n, False)).start()
