"""Online monitoring of formulas with past-time operators (LANGUAGE.md §11), numpy engine.

A formula without past operators is read by suffixes (:mod:`tbtc.online.formula`):
position p of its signal is ρ(φ, σ[p:k]) and every position past the end is ρ(φ, ε).
A past operator looks back to position 0 of the leaf's trace, so an operator here holds
the *position-wise* signal of its formula on the prefix, ``sig[p] = ρ(φ, σ^{[0,k−1]}, p)``,
for the k real positions and for the ``ext`` positions past the end that its parents
read (a bounded future window over a past operator reads past the end, where the past
operator still sees the real samples).  Positions p ≤ k − ``dirty`` are final (as in
:mod:`tbtc.online.formula`); each sample recomputes the dirty rows and the ``ext`` rows,
vectorized over the cohort's streams.  A past-free operand is the suffix operator of
:mod:`tbtc.online.first` (position-wise = suffix reading without past operators, and
ρ(φ, ε) past the end); the unbounded future operators, which read real positions only,
are those of :mod:`tbtc.online.formula`/:mod:`tbtc.online.first` over these signals.

Per sample and stream (d: the operand's dirty, e: ``ext``)::

    Y φ, O/H[a,b] φ        rows d + e, each one reduction over b − a + 1 operand rows
                            (one strided numpy call; for the usual d = 1, e = 0: one row)
    O/H[a,∞) φ             a running prefix extremum: O(d + e)
    φ S[a,∞) ψ             the recursion S[p] = max(ψ[p], min(φ[p], S[p−1])): O(d + e)
    φ S[a,b] ψ             min(H[0,a−1] φ, shift_a(min(φ S[0,∞) ψ, O[0,b−a] ψ))): the
                            window of a since is its unbounded recursion cut by a once of
                            ψ (max and min select, so the identity is exact)
    X, F/G[a,b], U[a,b]    the rows of :mod:`tbtc.online.formula`, reading past the end
    pure-past, no reader   one generated step at the newest position, final at once
    past the end           (:class:`tbtc.online.past_fused.PastStep`)

This engine serves one stream too (a cohort of one); the tree operators above a leaf
read its position 0 (first mode).  A leaf whose segment may start after the stream's
first sample (under ``seq`` after its first child, ``fallback``, ``repeat``) has one of
these operators per start, fed from that start on (:mod:`tbtc.online.clipped`).
"""
from __future__ import annotations

import math

import numpy as np

from tbtc import ir
from tbtc.errors import TbtCheckError
from tbtc.limits import MAX_PAST_LOOKAHEAD, too_large
from tbtc.online import buffer
from tbtc.online.buffer import Buffer
from tbtc.online.first import FirstUntil, FirstWindow, build_formula
from tbtc.online.formula import (Connective, FormulaOp, Row, UnboundedUntil, UnboundedWindow,
                                 combine, ext as _plain_ext, max_dirty, reducer)
from tbtc.online.past_fused import PastStep, pure_past
from tbtc.online.share import Shared, taps
from tbtc.semantics import empty_robustness, has_past

__all__ = ["build_leaf", "build_past", "build_positions", "rows", "PosOp"]

INF = math.inf


def _base(op):
    return op.op if isinstance(op, Shared) else op


def rows(op, lo: int, hi: int, k: int) -> np.ndarray:
    """Positions ``lo … hi − 1`` (lo ≥ 0) of ``op``'s position-wise signal after k samples:
    a :class:`PosOp`'s own rows, else (a suffix operator) its signal, ρ(φ, ε) from k on."""
    if hi <= k or isinstance(_base(op), PosOp):     # a view: no copy
        return op.sig.get(lo, hi)
    return _plain_ext(op, lo, hi - 1, k)


def _padded(op, lo: int, hi: int, k: int, fill: float) -> np.ndarray:
    """Positions ``lo … hi − 1`` with those below 0 set to ``fill`` (nothing is before 0)."""
    if lo >= 0:
        return rows(op, lo, hi, k)
    out = np.full((max(hi - lo, 0), op.n), fill)
    if hi > max(lo, 0):
        out[max(lo, 0) - lo:] = rows(op, max(lo, 0), hi, k)
    return out


def _clip(x: np.ndarray, lo: int, origin: np.ndarray | None, fill: float) -> np.ndarray:
    """Rows ``lo …`` of a signal with the positions before each column's ``origin`` (its
    segment's first position, :mod:`tbtc.online.clipped`) set to ``fill``."""
    if origin is None or origin.max() <= lo:
        return x
    return np.where(np.arange(lo, lo + x.shape[0])[:, None] < origin, fill, x)


def _windows(x: np.ndarray, w: int, ufunc: np.ufunc) -> np.ndarray:
    """``ufunc`` over each run of ``w`` consecutive rows of ``x`` (len(x) − w + 1 rows)."""
    count = x.shape[0] - w + 1
    if w == 1:
        return x.copy()
    if count == 1:
        return ufunc.reduce(x, axis=0)[None]
    x = np.ascontiguousarray(x)
    view = np.ndarray((count, w, x.shape[1]), x.dtype, x, 0,
                      (x.strides[0], x.strides[0], x.strides[1]))
    return ufunc.reduce(view, axis=1)


class PosOp(FormulaOp):
    """An operator holding rows ``0 … k − 1 + ext`` of its position-wise signal; the rows
    below ``k − dirty + reach`` that no reader will read again are dropped, as in
    :meth:`tbtc.online.formula.FormulaOp.step` (``reach``: where the tail of position p
    starts reading its operands, p + reach)."""

    ext = 0
    releasable = True
    # per column, the position a past operator looks back to at most (None: 0, the stream's
    # first sample); set on the operators of a leaf read from several starts at once
    origin: np.ndarray | None = None

    def __init__(self, node: ir.Formula, n: int, children: tuple = (), ext: int = 0) -> None:
        super().__init__(node, n, children)
        self.ext = ext
        self.empty = float(empty_robustness(node))

    def step(self, k: int, row: Row) -> None:
        for c in self.children:
            c.step(k, row)
        start = 0 if self.dirty is None else max(0, k - self.dirty)
        top = k + self.ext
        self.sig.put(start, top, self.tail(start, top, k))
        if self.dirty is not None and not k % buffer.EVERY:    # the next tail: k + 1 − dirty
            self.trim(k + 1 - self.dirty)
            for c in self.children:
                c.release(k + 1 - self.dirty + self.reach)

    def trim(self, start: int) -> None:
        """Drop what the operator itself no longer reads, the next tail being from ``start``."""


class PosConnective(PosOp):
    def __init__(self, node: ir.Formula, n: int, children: tuple, ext: int) -> None:
        super().__init__(node, n, children, ext)
        self.dirty = max_dirty(children)

    def tail(self, start: int, top: int, k: int) -> np.ndarray:
        return combine(self.node, *(rows(c, start, top, k) for c in self.children))


class PosMin(PosConnective):
    """min of two signals (the parts of a since); ``node`` is the since, for its bounds."""

    def tail(self, start: int, top: int, k: int) -> np.ndarray:
        return np.minimum(*(rows(c, start, top, k) for c in self.children))


class PosNext(PosOp):
    def __init__(self, node: ir.Next, n: int, child, ext: int) -> None:
        super().__init__(node, n, (child,), ext)
        self.dirty = None if child.dirty is None else child.dirty + 1
        self.reach = 1

    def tail(self, start: int, top: int, k: int) -> np.ndarray:
        return rows(self.children[0], start + 1, top + 1, k).copy()


class PosWindow(PosOp):
    """F/G[a,b]: ρ[p] = max/min of the operand at p + a … p + b (past the end included)."""

    def __init__(self, node: ir.Eventually | ir.Always, n: int, child, ext: int) -> None:
        super().__init__(node, n, (child,), ext)
        self.op, _ = reducer(node)
        self.dirty = None if child.dirty is None else child.dirty + node.hi
        self.reach = node.lo

    def tail(self, start: int, top: int, k: int) -> np.ndarray:
        a, b = self.node.lo, self.node.hi
        return _windows(rows(self.children[0], start + a, top + b, k), b - a + 1, self.op)


class PosUntil(PosOp):
    """φ U[a,b] ψ: ρ[p] = max_{a ≤ i ≤ b} min(ψ[p+i], min_{j < i} φ[p+j])."""

    def __init__(self, node: ir.Until, n: int, left, right, ext: int) -> None:
        super().__init__(node, n, (left, right), ext)
        d = max_dirty((left, right))
        self.dirty = None if d is None else d + node.hi

    def tail(self, start: int, top: int, k: int) -> np.ndarray:
        a, b = self.node.lo, self.node.hi
        m = top - start
        phi = rows(self.children[0], start, top + b, k)
        psi = rows(self.children[1], start, top + b, k)
        best, left = np.full((m, self.n), -INF), np.full((m, self.n), INF)
        for i in range(b + 1):
            if i >= a:
                best = np.maximum(best, np.minimum(psi[i:i + m], left))
            left = np.minimum(left, phi[i:i + m])
        return best


class PosShift(PosOp):
    """ρ[p] = operand[p − a] (−∞ for p < a): Y is the shift by 1."""

    def __init__(self, node: ir.Formula, n: int, child, ext: int, a: int = 1) -> None:
        super().__init__(node, n, (child,), ext)
        self.a, self.dirty, self.reach = a, child.dirty, -a

    def tail(self, start: int, top: int, k: int) -> np.ndarray:
        lo = start - self.a
        return _clip(_padded(self.children[0], lo, top - self.a, k, -INF), lo, self.origin, -INF)


class PosPastWindow(PosOp):
    """O/H[a,b]: ρ[p] = max/min of the operand at max(0, p − b) … p − a (∅: the identity)."""

    def __init__(self, node: ir.Formula, n: int, child, ext: int, lo: int, hi: int,
                 ufunc: np.ufunc) -> None:
        super().__init__(node, n, (child,), ext)
        self.lo, self.hi, self.op = lo, hi, ufunc
        self.unit = -INF if ufunc is np.maximum else INF
        self.dirty, self.reach = child.dirty, -hi

    def tail(self, start: int, top: int, k: int) -> np.ndarray:
        lo = start - self.hi
        x = _clip(_padded(self.children[0], lo, top - self.lo, k, self.unit), lo, self.origin,
                  self.unit)
        return _windows(x, self.hi - self.lo + 1, self.op)


class PosPastPrefix(PosOp):
    """O/H[a,∞): ρ[p] = max/min of the operand at 0 … p − a, from a running extremum."""

    def __init__(self, node: ir.Formula, n: int, child, ext: int, ufunc: np.ufunc) -> None:
        super().__init__(node, n, (child,), ext)
        self.op, self.unit = ufunc, (-INF if ufunc is np.maximum else INF)
        self.dirty, self.reach = child.dirty, -node.lo
        self.pre = Buffer(n)              # pre[q] = extremum of the operand at 0 … q

    def trim(self, start: int) -> None:
        self.pre.release(start - self.node.lo - 1)

    def tail(self, start: int, top: int, k: int) -> np.ndarray:
        a, c = self.node.lo, self.children[0]
        lo = start - a if start - a > 0 else 0
        hi = top - a
        out = np.full((top - start, self.n), self.unit)
        if hi > lo:
            pre, origin = self.pre, self.origin
            run = self.op.accumulate(_clip(rows(c, lo, hi, k), lo, origin, self.unit), axis=0)
            if lo:
                before = pre.at(lo - 1)
                if origin is not None:           # a column whose segment starts at lo on
                    before = np.where(lo - 1 < origin, self.unit, before)
                run = self.op(run, before)
            pre.put(lo, hi, run)
            out[max(a, start) - start:] = pre.get(max(a, start) - a, hi)
        return out


class PosSince0(PosOp):
    """φ S[0,∞) ψ by its recursion S[p] = max(ψ[p], min(φ[p], S[p − 1])), S[−1] = −∞."""

    def __init__(self, node: ir.Since, n: int, left, right, ext: int) -> None:
        super().__init__(node, n, (left, right), ext)
        self.dirty = max_dirty((left, right))

    def release(self, p: int) -> None:
        self.sig.release(p - 1)          # its own tail reads the row before its start

    def tail(self, start: int, top: int, k: int) -> np.ndarray:
        origin = self.origin
        phi = _clip(rows(self.children[0], start, top, k), start, origin, -INF)
        psi = _clip(rows(self.children[1], start, top, k), start, origin, -INF)
        out = np.empty((top - start, self.n))
        prev = self.sig.at(start - 1) if start > 0 else np.full(self.n, -INF)
        if origin is not None and start > 0:     # S[origin − 1] = −∞
            prev = np.where(start - 1 < origin, -INF, prev)
        for r in range(top - start):
            prev = out[r] = np.maximum(psi[r], np.minimum(phi[r], prev))
        return out


# --------------------------------------------------------------------- construction
def _since(node: ir.Since, n: int, ext: int, fuse: bool) -> FormulaOp:
    """φ S[a,b] ψ = min(H[0,a−1] φ, shift_a(min(φ S ψ, O[0,b−a] ψ))) (unbounded: no once);
    φ and ψ step once for their two readers, and keep what either still reads."""
    a, b = node.lo, node.hi
    phi = taps(_build(node.left, n, ext, fuse=fuse), 2 if a > 0 else 1)
    psi = taps(_build(node.right, n, ext, fuse=fuse), 2 if b is not None else 1)
    part: PosOp = PosSince0(node, n, phi[0], psi[0], ext)
    if b is not None:
        part = PosMin(node, n, (part, PosPastWindow(node, n, psi[1], ext, 0, b - a,
                                                    np.maximum)), ext)
    if a == 0:
        return part
    head = PosPastWindow(node, n, phi[1], ext, 0, a - 1, np.minimum)
    return PosMin(node, n, (head, PosShift(node, n, part, ext, a)), ext)


def _build(node: ir.Formula, n: int, ext: int, first: bool = False,
           fuse: bool = True) -> FormulaOp:
    """The operator of ``node`` holding ``ext`` positions past the end; ``first``: the
    leaf's root (position 0 read only); ``fuse``: a pure-past subformula read at real
    positions only is one :class:`~tbtc.online.past_fused.PastStep` (which looks back to
    sample 0: not for operators whose columns start later, ``PosOp.origin``)."""
    if not has_past(node):                 # at the root: its first-mode operator
        return build_formula(node, n, first)
    if ext > MAX_PAST_LOOKAHEAD:
        raise TbtCheckError([too_large(
            f"a past-time operator under bounded future windows would recompute {ext:,} "
            "positions past the newest sample at every sample online", MAX_PAST_LOOKAHEAD,
            node.span, "shorten the future windows above it, or evaluate the recorded "
            "trace offline (`tbtc eval`, spec.robustness)")])
    if fuse and ext == 0 and pure_past(node):   # read at real positions: one generated step
        return PastStep(node, n)
    match node:
        case ir.Not() | ir.And() | ir.Or() | ir.Implies() | ir.Iff():
            kids = (node.arg,) if isinstance(node, ir.Not) else (node.left, node.right)
            if first:                    # position 0: children may be first-mode roots
                return Connective(node, n, tuple(_build(c, n, 0, True, fuse) for c in kids))
            return PosConnective(node, n, tuple(_build(c, n, ext, fuse=fuse) for c in kids),
                                 ext)
        case ir.Next(arg=phi):
            return PosNext(node, n, _build(phi, n, ext + 1, fuse=fuse), ext)
        case ir.Eventually(hi=None) | ir.Always(hi=None):
            child = _build(node.arg, n, 0, fuse=fuse)
            if first and child.dirty is not None:
                return FirstWindow(node, n, child)
            return UnboundedWindow(node, n, child)
        case ir.Eventually() | ir.Always():
            return PosWindow(node, n, _build(node.arg, n, ext + node.hi, fuse=fuse), ext)
        case ir.Until(hi=None):
            left = _build(node.left, n, 0, fuse=fuse)
            right = _build(node.right, n, 0, fuse=fuse)
            if first and max_dirty((left, right)) is not None:
                return FirstUntil(node, n, left, right)
            return UnboundedUntil(node, n, left, right)
        case ir.Until():
            return PosUntil(node, n, _build(node.left, n, ext + node.hi, fuse=fuse),
                            _build(node.right, n, ext + node.hi, fuse=fuse), ext)
        case ir.Previous(arg=phi):
            return PosShift(node, n, _build(phi, n, ext, fuse=fuse), ext, 1)
        case ir.Once() | ir.Historically():
            ufunc = np.maximum if isinstance(node, ir.Once) else np.minimum
            child = _build(node.arg, n, ext, fuse=fuse)
            if node.hi is None:
                return PosPastPrefix(node, n, child, ext, ufunc)
            return PosPastWindow(node, n, child, ext, node.lo, node.hi, ufunc)
        case ir.Since():
            return _since(node, n, ext, fuse)
    raise TypeError(f"not a formula node: {type(node).__name__}")


def build_past(node: ir.Formula, n: int, first: bool) -> FormulaOp:
    """The first-mode operator of a leaf formula with past operators, over ``n`` streams:
    ρ(φ, σ^{[0, k−1]}) of a segment that starts at the stream's first sample.  Leaves
    read from every start are :mod:`tbtc.online.clipped`'s (one of these per start)."""
    if not first:
        raise TypeError("a past leaf read from every start is tbtc.online.clipped's")
    return _build(node, n, 0, True)


def build_positions(node: ir.Formula, n: int) -> FormulaOp:
    """The position-wise operator of a formula with past operators over ``n`` columns:
    every position of its signal, those past the end that nothing reads left out; its
    past operators can look back to a later origin per column (no fused steps)."""
    return _build(node, n, 0, fuse=False)


def build_leaf(node: ir.Formula, n: int, first: bool) -> FormulaOp:
    """A leaf's operator: position-wise (here) with past operators, else by suffixes
    (:func:`tbtc.online.first.build_formula`)."""
    return build_past(node, n, first) if has_past(node) else build_formula(node, n, first)
