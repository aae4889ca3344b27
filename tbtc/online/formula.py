"""Incremental STL in *signal mode*: the robustness signal of the current prefix.

After k samples, an operator in signal mode holds ``sig[p] = ρ(φ, σ[p : k])`` for
every position p < k (positions ≥ k are the empty suffix, worth ``empty``).  A
formula's windows look forward only, so this is also ρ(φ, σ^{[p, k−1]}) — the
leaf of a tree on every segment that ends now.  When sample k arrives only the
last ``dirty`` positions can change (their windows reach the end)::

    atoms, true/false: 1        not/and/or/->/<->: max over the operands
    X φ: d(φ) + 1               F/G[a,b] φ: d(φ) + b        φ U[a,b] ψ: max(d(φ), d(ψ)) + b
    unbounded F/G/U: every position (dirty = None)

so signal mode costs, per sample and per stream (vectorized over the batch):
atoms and connectives O(d); X O(d); F/G[a,b] O(d·(b−a)); U[a,b] O(d·b);
unbounded F/G O(k) (a reversed running extremum); unbounded U O(k log k)
(a clamp-composition scan of U[p] = max(ψ[p], min(φ[p], U[p+1]))).  Position p is
final once p ≤ k − d, so ρ(φ, σ[0:k]) is final from k = d on (``settle``).

Operators that compute position 0 only (*first mode*, a leaf at the root) and the
construction that chooses between the two are in :mod:`tbtc.online.first`.
"""
from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from tbtc import ir
from tbtc.online import buffer
from tbtc.online.buffer import Buffer
from tbtc.semantics import FORMULAS, IDENTITY, Combine, empty_robustness
from tbtc.online.compile import LOGIC, compile_atom, connective
from tbtc.online.future import ARRAYS, next_rows, until_fold, until_rows, until_tail, window_rows

__all__ = ["FormulaOp", "combine", "Atom", "Connective", "NextOp", "Window", "UnboundedWindow",
           "BoundedUntil", "UnboundedUntil", "ext", "max_dirty", "reducer"]

INF = math.inf
Row = Mapping[str, np.ndarray]


class FormulaOp:
    """One operator of one formula occurrence, over a cohort of ``n`` streams."""

    node: ir.Formula
    children: tuple["FormulaOp", ...] = ()
    empty: float = -INF
    dirty: int | None = 1
    has_sig: bool = True

    @property
    def settle(self) -> int | None:
        """The prefix length from which ρ(φ, σ[0:k]) is final (``None``: never)."""
        return self.dirty if self.has_sig else None

    def __init__(self, node: ir.Formula, n: int, children: tuple["FormulaOp", ...] = ()):
        self.node, self.n, self.children = node, n, children
        self.sig = Buffer(n)

    reach: int = 0          # the tail of position p reads the operands from p + reach on
    # its signal may drop released positions: it writes and reads ``sig`` through
    # put/set/get/at (an operator that indexes ``sig.a`` by position keeps this False)
    releasable: bool = False

    def step(self, k: int, row: Row) -> None:
        """Sample k − 1 has arrived: bring the operator to the prefix of length k."""
        for c in self.children:
            c.step(k, row)
        start = 0 if self.dirty is None else max(0, k - self.dirty)
        self.sig.put(start, k, self.tail(start, k, row))
        if self.dirty is not None and not k % buffer.EVERY:    # the next tail: k + 1 − dirty
            for c in self.children:
                c.release(k + 1 - self.dirty + self.reach)

    def release(self, p: int) -> None:
        """The one reader of this operator will not read positions below ``p`` again."""
        if self.releasable:
            self.sig.release(p)

    def tail(self, start: int, k: int, row: Row) -> np.ndarray:
        """Positions ``start … k−1`` of the signal, shape ``(k − start, n)``."""
        raise NotImplementedError

    def values(self, lo: int, hi: int) -> np.ndarray:
        """Positions ``lo … hi − 1`` of the signal (a view; lo ≥ its ``base``)."""
        return self.sig.get(lo, hi)

    def at(self, p: int) -> np.ndarray:
        return self.sig.at(p)

    def first(self, k: int) -> np.ndarray:
        """ρ(φ, σ[0:k]) for every stream, shape ``(n,)``."""
        if k == 0:
            return np.full(self.n, self.empty)
        return self.sig.a[0].copy()


def ext(op: FormulaOp, lo: int, hi: int, k: int) -> np.ndarray:
    """Positions ``lo … hi`` of ``op``'s signal, those ≥ k being the empty suffix."""
    return ARRAYS.padded(op, lo, hi + 1, k)


def max_dirty(ops: tuple[FormulaOp, ...]) -> int | None:
    ds = [c.dirty for c in ops]
    return None if any(d is None for d in ds) else max(ds)


# --------------------------------------------------------------------- atoms, connectives
class Atom(FormulaOp):
    releasable = True

    def __init__(self, node: ir.Formula, n: int) -> None:
        super().__init__(node, n)
        self.empty = float(empty_robustness(node))
        self.value = compile_atom(node, n)

    def step(self, k: int, row: Row) -> None:
        self.sig.set(k - 1, self.value(row))


_COMBINE = {kind: connective(kind, np.minimum, np.maximum) for kind in LOGIC}


def combine(node: ir.Formula, *xs):
    """The boolean connective ``node`` on operand values (floats or arrays)."""
    return _COMBINE[type(node)](*xs)


class Connective(FormulaOp):
    """not, and, or, ->, <->: pointwise; in first mode only position 0."""

    releasable = True

    def __init__(self, node: ir.Formula, n: int, children: tuple[FormulaOp, ...]) -> None:
        super().__init__(node, n, children)
        self.empty = float(combine(node, *(c.empty for c in children)))
        self.has_sig = all(c.has_sig for c in children)
        self.dirty = max_dirty(children)

    def step(self, k: int, row: Row) -> None:
        if self.has_sig:
            super().step(k, row)
        else:
            for c in self.children:
                c.step(k, row)

    def tail(self, start: int, k: int, row: Row) -> np.ndarray:
        return combine(self.node, *(c.sig.get(start, k) for c in self.children))

    def first(self, k: int) -> np.ndarray:
        if self.has_sig:
            return super().first(k)
        return combine(self.node, *(c.first(k) for c in self.children))

    @property
    def settle(self) -> int | None:
        if self.has_sig:
            return self.dirty
        ds = [c.settle for c in self.children]
        return None if None in ds else max(ds)


# --------------------------------------------------------------------- temporal, signal mode
class NextOp(FormulaOp):
    """ρ(X φ)[p] = φ[p + 1]."""

    releasable = True

    def __init__(self, node: ir.Next, n: int, child: FormulaOp) -> None:
        super().__init__(node, n, (child,))
        self.empty = child.empty
        self.dirty = None if child.dirty is None else child.dirty + 1

    def tail(self, start: int, k: int, row: Row) -> np.ndarray:
        return _rows(k - start, self.n, self.empty, next_rows(ARRAYS, self.children[0], start, k),
                     ARRAYS.none)


def reducer(node: ir.Eventually | ir.Always) -> tuple[np.ufunc, float]:
    """The operator's combine rule as a ufunc and its identity (tbtc.semantics)."""
    combine = FORMULAS[type(node)].combine
    return _UFUNC[combine], IDENTITY[combine]


_UFUNC = {Combine.MAX: np.maximum, Combine.MIN: np.minimum}


class Window(FormulaOp):
    """F/G[a,b]: ρ[p] = max/min_{a ≤ i ≤ b} φ[p + i] (past the end: ρ(φ, ε))."""

    releasable = True

    def __init__(self, node: ir.Eventually | ir.Always, n: int, child: FormulaOp) -> None:
        super().__init__(node, n, (child,))
        self.op, unit = reducer(node)
        self.empty = child.empty
        self.dirty = None if child.dirty is None else child.dirty + node.hi
        self.reach = node.lo
        self.absorbing = child.empty == -unit           # ρ(φ, ε) absorbs the window

    def tail(self, start: int, k: int, row: Row) -> np.ndarray:
        """:func:`~tbtc.online.future.window_rows` (its first row the position that settles):
        O(d·(b − a) + b) rather than O(d·b·(b − a))."""
        inner, outer = window_rows(ARRAYS, self.children[0], start, k, self.node.lo,
                                   self.node.hi, self.op, self.absorbing)
        return _rows(k - start, self.n, self.empty, inner, outer)


def _rows(count: int, n: int, empty: float, inner: np.ndarray, outer: np.ndarray):
    """``count`` rows: ``inner``, ``outer``, then ``empty``."""
    out = np.empty((count, n))
    i, j = len(inner), len(inner) + len(outer)
    if i:
        out[:i] = inner
    if j > i:
        out[i:j] = outer
    out[j:] = empty
    return out


class UnboundedWindow(FormulaOp):
    """F/G[a,∞): ρ[p] = max/min_{p+a ≤ i < k} φ[i], a reversed running extremum."""

    dirty = None

    def __init__(self, node: ir.Eventually | ir.Always, n: int, child: FormulaOp) -> None:
        super().__init__(node, n, (child,))
        self.op, self.empty = reducer(node)

    def tail(self, start: int, k: int, row: Row) -> np.ndarray:
        inner, outer = window_rows(ARRAYS, self.children[0], 0, k, self.node.lo, None, self.op,
                                   False)
        return _rows(k, self.n, self.empty, inner, outer)


def _until_empty(node: ir.Until, left: FormulaOp, right: FormulaOp) -> float:
    if node.hi is None:
        return -INF
    return min(right.empty, left.empty) if node.lo > 0 else right.empty


class BoundedUntil(FormulaOp):
    """ρ[p] = max_{a ≤ i ≤ b} min(ψ[p+i], min_{j < i} φ[p+j]).

    Over operands that settle, the open positions keep their running terms
    (:func:`~tbtc.online.future.until_fold`, O(b) a sample) and the tail continues them
    (:func:`~tbtc.online.future.until_tail`); over operands whose tails are longer than
    the window (or never settle) the tail is every term of every position (``until_rows``)."""

    releasable = True

    def __init__(self, node: ir.Until, n: int, left: FormulaOp, right: FormulaOp) -> None:
        super().__init__(node, n, (left, right))
        self.empty = _until_empty(node, left, right)
        d = max_dirty((left, right))
        self.dirty = None if d is None else d + node.hi
        self.best = np.empty((0, n))         # the open positions' running terms
        self.left = np.empty((0, n))
        self.folded = 0                      # the operand positions below are folded in

    def step(self, k: int, row: Row) -> None:
        if self.dirty is None:
            return super().step(k, row)
        phi, psi = self.children
        phi.step(k, row)
        psi.step(k, row)
        a, b = self.node.lo, self.node.hi
        lo = max(0, self.folded - b)         # the first open position
        fin = max(0, k + b - self.dirty + 1)  # the operands' final positions
        while self.folded < fin:             # one operand position a sample
            q = self.folded
            self.best, self.left, done = until_fold(ARRAYS, self.best, self.left, lo, q,
                                                    phi.at(q), psi.at(q), a, b)
            lo += len(done)
            if len(done):
                self.sig.put(lo - len(done), lo, done)
            self.folded = q + 1
        if k - fin > b + 1:
            rows = until_rows(ARRAYS, phi, psi, lo, k - lo, k, a, b)
        else:
            rows = until_tail(ARRAYS, self.best, self.left, lo, fin, k, phi.values(fin, k),
                              psi.values(fin, k), a, b, phi.empty, psi.empty)
        self.sig.put(lo, k, rows)
        if not k % buffer.EVERY:
            phi.release(lo)
            psi.release(lo)

    def tail(self, start: int, k: int, row: Row) -> np.ndarray:
        left, right = self.children
        return until_rows(ARRAYS, left, right, start, k - start, k, self.node.lo, self.node.hi)


def until_scan(phi: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """V[p] = max(ψ[p], min(φ[p], V[p+1])), V[len] = −∞, in O(log len) vectorized rounds.

    Each step is the clamp f_p(x) = clip(x, ψ[p], max(φ[p], ψ[p])); clamps compose
    into clamps, so a Hillis–Steele suffix scan of (lo, hi) pairs gives V = lo.
    """
    lo, hi = psi.copy(), np.maximum(phi, psi)
    m, s = lo.shape[0], 1
    while s < m:
        l_, h_ = lo[: m - s].copy(), hi[: m - s].copy()
        lo[: m - s] = np.minimum(np.maximum(lo[s:], l_), h_)
        hi[: m - s] = np.minimum(np.maximum(hi[s:], l_), h_)
        s *= 2
    return lo


class UnboundedUntil(FormulaOp):
    """ρ[p] = min(min_{p ≤ j < p+a} φ[j], V[p+a]) for p + a < k, else −∞."""

    dirty = None

    def __init__(self, node: ir.Until, n: int, left: FormulaOp, right: FormulaOp) -> None:
        super().__init__(node, n, (left, right))
        self.empty = -INF

    def tail(self, start: int, k: int, row: Row) -> np.ndarray:
        a = self.node.lo
        out = np.full((k, self.n), -INF)
        if a >= k:
            return out
        phi, psi = self.children[0].sig.a[:k], self.children[1].sig.a[:k]
        v = until_scan(phi, psi)
        if a == 0:
            return v
        head = np.minimum.reduce(sliding_window_view(phi, a, axis=0)[: k - a], axis=-1)
        out[: k - a] = np.minimum(head, v[a:])
        return out
