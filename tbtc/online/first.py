"""Incremental STL in *first mode*: ρ(φ, σ[0:k]) only, for a leaf at the root.

A signal-mode operator (:mod:`tbtc.online.formula`) keeps every position; at the
root only position 0 is read, which the operators here exploit, per sample and
per stream (d: the operand's ``dirty``)::

    F/G[a,b] φ, d finite     running extremum of final positions + the d-tail    O(d)
    F/G[a,b] φ, d = None     one reduction over positions a … b                 O(b − a)
    φ U[a,b] ψ               one pass over positions 0 … b                      O(b)
    F/G[a,∞) φ, d finite     running extremum + tail                            O(d)
    F/G[a,∞) G/F[c,∞) φ      the last sample's term (see :class:`FirstNested`)   O(1)
    F F, G G                 one window F/G[a+c,∞)                              O(d)
    φ U[a,∞) ψ, d finite     running max of final terms + tail                  O(d)
    anything else            the signal-mode operator, read at position 0

``settle`` is the prefix length from which the value is final (bounded operators:
d + b); the monitor stops stepping a settled root.

    ρ(G[a,∞) φ, σ[0:k]) = min(min_{a ≤ i ≤ k−d} φ[i], min_{k−d < i < k, i ≥ a} φ[i])
"""
from __future__ import annotations

import functools
import math

import numpy as np

from tbtc import ir
from tbtc.dag import memo_walk
from tbtc.online import buffer
from tbtc.online.compile import is_state
from tbtc.online.share import Shared
from tbtc.online.formula import (Atom, BoundedUntil, Connective, FormulaOp, NextOp, Row,
                                 UnboundedUntil, UnboundedWindow, Window, ext, max_dirty,
                                 reducer)
from tbtc.online.future import ARRAYS, nested_first, until_terms, window_first
from tbtc.semantics import empty_robustness

__all__ = ["build_formula", "nested_windows", "FirstWindow", "FirstUntil", "FirstBoundedWindow",
           "FirstBoundedUntil", "FirstNested"]

INF = math.inf


class FirstWindow(FormulaOp):
    """F/G[a,b] (b may be ∞) at position 0, child of finite dirty d: a running extremum
    of the final positions a … min(b, k − d) plus the O(d) tail, and ρ(φ, ε) while
    positions of [a, b] are past the end.  O(d) per sample; final after d + b samples."""

    has_sig = False
    dirty = None

    def __init__(self, node: ir.Eventually | ir.Always, n: int, child: FormulaOp) -> None:
        super().__init__(node, n, (child,))
        self.op, unit = reducer(node)
        self.hi = node.hi
        self.empty = empty_robustness(node)
        self.acc = np.full(n, unit)
        self.past = np.full(n, child.empty)
        self.absorbs = child.empty == -unit
        self.done = node.lo              # the next position to fold into acc

    def step(self, k: int, row: Row) -> None:
        if self.hi is not None and self.done > self.hi:
            return                           # every position of [a, b] is folded: final
        child = self.children[0]
        child.step(k, row)
        final = min(k - child.dirty, k - 1)
        if self.hi is not None:
            final = min(final, self.hi)
        if final >= self.done:               # done … final have settled (usually one)
            self.acc = window_first(ARRAYS, self.acc, child, self.done, final + 1, k, self.op,
                                    False, None)
            self.done = final + 1
        if not k % buffer.EVERY:
            child.release(self.done)

    def first(self, k: int) -> np.ndarray:
        out = window_first(ARRAYS, self.acc, self.children[0], self.done,
                           k if self.hi is None else self.hi + 1, k, self.op, self.absorbs,
                           self.past)
        return out.copy() if out is self.acc or out is self.past else out

    @property
    def settle(self) -> int | None:
        return None if self.hi is None else self.children[0].dirty + self.hi


class FirstUntil(FormulaOp):
    """φ U[a,∞) ψ at position 0: max_{a ≤ i < k} min(ψ[i], min_{j<i} φ[j]), folded as final."""

    has_sig = False
    dirty = None

    def __init__(self, node: ir.Until, n: int, left: FormulaOp, right: FormulaOp) -> None:
        super().__init__(node, n, (left, right))
        self.empty = empty_robustness(node)
        self.acc = np.full(n, -INF)      # max of the folded terms
        self.prefix = np.full(n, INF)    # min φ[0 … done−1]
        self.done = 0

    def _terms(self, lo: int, hi: int) -> tuple[np.ndarray, np.ndarray]:
        """max of the terms i ∈ [lo, hi) with i ≥ a, and min φ[0 … hi−1]."""
        return until_terms(ARRAYS, self.acc, self.prefix, self.children[0].sig.get(lo, hi),
                           self.children[1].sig.get(lo, hi), max(0, self.node.lo - lo))

    def step(self, k: int, row: Row) -> None:
        for c in self.children:
            c.step(k, row)
        final = min(k - max_dirty(self.children), k - 1)
        if final >= self.done:
            self.acc, self.prefix = self._terms(self.done, final + 1)
            self.done = final + 1
        if not k % buffer.EVERY:
            for c in self.children:
                c.release(self.done)

    def first(self, k: int) -> np.ndarray:
        out = self._terms(self.done, k)[0] if k > self.done else self.acc
        return out.copy() if out is self.acc else out


class _AtZero:
    """A bounded operator read at position 0 only: no signal of its own (its children
    step), final after ``dirty`` samples."""

    has_sig = False

    def step(self, k: int, row: Row) -> None:
        for c in self.children:
            c.step(k, row)

    @property
    def settle(self) -> int | None:
        return self.dirty


class FirstBoundedWindow(_AtZero, Window):
    """F/G[a,b] at position 0 over a child that never settles: a reduction over the
    child's positions a … b, O(b − a) per sample."""

    def first(self, k: int) -> np.ndarray:
        child, unit = self.children[0], reducer(self.node)[1]
        return window_first(ARRAYS, np.full(self.n, unit), child, self.node.lo,
                            self.node.hi + 1, k, self.op, self.absorbing,
                            np.full(self.n, child.empty))


class FirstBoundedUntil(_AtZero, BoundedUntil):
    """φ U[a,b] ψ at position 0 only: O(b) per sample, final after d + b samples."""

    def first(self, k: int) -> np.ndarray:
        b, unit = self.node.hi, np.full(self.n, INF)
        return until_terms(ARRAYS, -unit, unit, ext(self.children[0], 0, b, k),
                           ext(self.children[1], 0, b, k), self.node.lo)[0]


class FirstNested(FormulaOp):
    """F[a,∞) G[c,∞) φ (or G F dually) at position 0, φ of finite ``dirty``: O(1), the
    last sample's term (:func:`~tbtc.online.future.nested_first`)."""

    has_sig = False
    dirty = None

    def __init__(self, node: ir.Eventually | ir.Always, n: int, child: FormulaOp) -> None:
        super().__init__(node, n, (child,))
        _, self.empty = reducer(node)
        _, inner = reducer(node.arg)
        self.none, self.inner = np.full(n, self.empty), np.full(n, inner)

    def step(self, k: int, row: Row) -> None:
        self.children[0].step(k, row)
        if not k % buffer.EVERY:
            self.children[0].release(k - 1)  # only the newest position is read

    def first(self, k: int) -> np.ndarray:
        return np.array(nested_first(self.node, self.children[0], k, self.none,
                                     self.inner))


def nested_windows(node: ir.Formula) -> tuple[ir.Formula, bool] | None:
    """F/G[a,∞) over F/G[c,∞) φ, read at position 0 (by both engines): F F and G G are the
    one window F/G[a+c,∞) φ, ``(that, False)``; F G and G F are read as their last
    sample's term (:class:`FirstNested`), ``(node, True)``; anything else ``None``."""
    if not isinstance(node, (ir.Eventually, ir.Always)) or node.hi is not None:
        return None
    inner = node.arg
    if not isinstance(inner, (ir.Eventually, ir.Always)) or inner.hi is not None:
        return None
    if type(inner) is type(node):
        return type(node)(node.lo + inner.lo, None, inner.arg), False
    return node, True


def _first_unbounded(node: ir.Eventually | ir.Always, n: int) -> FormulaOp | None:
    """O(1)-per-sample first mode for F/G[a,∞) over an unbounded F/G of a bounded φ."""
    pair = nested_windows(node)
    if pair is None:
        return None
    child = build_formula(node.arg.arg, n)
    if child.dirty is None:
        return None
    shape, nested = pair
    return (FirstNested if nested else FirstWindow)(shape, n, child)


# --------------------------------------------------------------------- construction
def build_formula(node: ir.Formula, n: int, first: bool = False) -> FormulaOp:
    """The incremental operator for ``node``; ``first``: only position 0 is read.

    A subformula with several parents gets one operator (see :mod:`tbtc.online.share`);
    a leaf with past operators is built by :func:`tbtc.online.past.build_leaf`."""
    return _build(node, n, first)


@functools.singledispatch
def _rule(node: ir.Formula, n: int, first: bool = False) -> FormulaOp:
    raise TypeError(f"not a formula node: {type(node).__name__}")


_build = memo_walk(_rule, Shared)


@_rule.register(ir.Previous)
@_rule.register(ir.Once)
@_rule.register(ir.Historically)
@_rule.register(ir.Since)
def _(node: ir.Formula, n: int, first: bool = False) -> FormulaOp:
    # suffix operators cannot look back: a leaf with past operators is built by
    # tbtc.online.past (from the first sample) or tbtc.online.clipped (from every start)
    raise TypeError(f"{type(node).__name__} is a past operator: build its leaf with "
                    "tbtc.online.past")


@_rule.register(ir.BoolConst)
@_rule.register(ir.BoolVar)
@_rule.register(ir.Compare)
def _(node: ir.Formula, n: int, first: bool = False) -> FormulaOp:
    return Atom(node, n)


@_rule.register
def _(node: ir.Not, n: int, first: bool = False) -> FormulaOp:
    if is_state(node):
        return Atom(node, n)
    return Connective(node, n, (_build(node.arg, n, first),))


@_rule.register(ir.And)
@_rule.register(ir.Or)
@_rule.register(ir.Implies)
@_rule.register(ir.Iff)
def _(node: ir.Formula, n: int, first: bool = False) -> FormulaOp:
    if is_state(node):                   # one compiled closure for the whole subtree
        return Atom(node, n)
    return Connective(node, n, (_build(node.left, n, first),
                                _build(node.right, n, first)))


@_rule.register
def _(node: ir.Next, n: int, first: bool = False) -> FormulaOp:
    return NextOp(node, n, _build(node.arg, n))


@_rule.register(ir.Eventually)
@_rule.register(ir.Always)
def _(node: ir.Eventually | ir.Always, n: int, first: bool = False) -> FormulaOp:
    if first and node.hi is None:
        nested = _first_unbounded(node, n)
        if nested is not None:
            return nested
    child = _build(node.arg, n)
    if node.hi is not None:
        if not first:
            return Window(node, n, child)
        return (FirstWindow if child.dirty is not None else FirstBoundedWindow)(node, n, child)
    if first and child.dirty is not None:
        return FirstWindow(node, n, child)
    return UnboundedWindow(node, n, child)


@_rule.register
def _(node: ir.Until, n: int, first: bool = False) -> FormulaOp:
    left, right = _build(node.left, n), _build(node.right, n)
    if node.hi is not None:
        return (FirstBoundedUntil if first else BoundedUntil)(node, n, left, right)
    if first and max_dirty((left, right)) is not None:
        return FirstUntil(node, n, left, right)
    return UnboundedUntil(node, n, left, right)
