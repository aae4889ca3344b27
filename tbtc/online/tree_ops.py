"""The tree operators of :mod:`tbtc.online.tree`, and the all-mode construction.

All mode (``out[s] = ρ(T, [s, k−1])`` for every start s) needs no ends stream, so
:mod:`tbtc.online.chain` builds it from here (:class:`~tbtc.online.chain.AllModeEnds`)
and :mod:`tbtc.online.tree` adds the first-mode roots that read the chain.
"""
from __future__ import annotations

import functools
import math

import numpy as np

from tbtc import ir
from tbtc.online.buffer import Buffer, Table
from tbtc.online.clipped import open_starts
from tbtc.online.past import build_leaf
from tbtc.online.formula import FormulaOp, Row
from tbtc.semantics import empty_robustness, has_past

__all__ = ["TreeOp", "LeafOp", "PastLeafOp", "ParallelOp", "TimeoutOp", "SequenceOp",
           "FallbackOp", "RepeatOp", "History", "build_all"]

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
        self.formula: FormulaOp = build_leaf(node.formula, n, first)

    def step(self, k: int, row: Row) -> None:
        if self.first and self.formula.settle is not None and k > self.formula.settle:
            return                       # ρ(φ, σ[0:k]) is final (under a seq: still stepped)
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


class PastLeafOp(TreeOp):
    """All mode of a leaf with past operators: out[s] = ρ(φ, σ^{[s, k−1]}), the open starts'
    values (:mod:`tbtc.online.clipped`) and the closed ones' final values, kept.  O(k)
    values, as any all-mode operator."""

    def __init__(self, node: ir.Leaf, n: int) -> None:
        super().__init__(node, n, False)
        self.starts = open_starts(node.formula, n)
        self.final = Buffer(n)                  # the closed starts' values
        self.done = 0
        self.empty = float(empty_robustness(node.formula))

    def step(self, k: int, row: Row) -> None:
        closed, open_ = self.starts.step(k, row)
        done = self.done + closed.shape[0]
        self.final.put(self.done, done, closed)
        self.done = done
        self.out = np.empty((k + 1, self.n))
        self.out[:done] = self.final.get(0, done)
        self.out[done:k] = open_
        self.out[k] = self.empty

    def compute(self, k: int) -> np.ndarray:
        return np.full((1, self.n), self.empty)  # k = 0: the empty segment only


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
def build_all(node: ir.Tree, n: int) -> TreeOp:
    """The all-mode operator for ``node`` over ``n`` streams (started at k = 0)."""
    raise TypeError(f"not a tree node: {type(node).__name__}")


@build_all.register
def _(node: ir.Leaf, n: int) -> TreeOp:
    if has_past(node.formula):           # a history per start (tbtc.online.clipped)
        return PastLeafOp(node, n).start()
    return LeafOp(node, n, False).start()


@build_all.register
def _(node: ir.Parallel, n: int) -> TreeOp:
    kids = tuple(build_all(c, n) for c in node.children)
    return ParallelOp(node, n, False, kids).start()


@build_all.register
def _(node: ir.Timeout, n: int) -> TreeOp:
    return TimeoutOp(node, n, False, build_all(node.child, n)).start()


@build_all.register
def _(node: ir.Sequence, n: int) -> TreeOp:
    kids = node.children
    rest = build_all(ir.Sequence(kids[1:]), n) if len(kids) > 2 else build_all(kids[1], n)
    return SequenceOp(node, n, False, (build_all(kids[0], n), rest)).start()


@build_all.register
def _(node: ir.Fallback, n: int) -> TreeOp:
    kids = tuple(build_all(c, n) for c in node.children)
    return FallbackOp(node, n, False, kids).start()


@build_all.register
def _(node: ir.Repeat, n: int) -> TreeOp:
    return RepeatOp(node, n, False, build_all(node.child, n)).start()
