"""Sequences and fallbacks online, by the max-min identity over candidate split points.

An *ends* operator of a tree T takes a weight stream w (w[s]: the best value of
whatever must precede a start at s, final when sample s arrives) and emits, for
each new end t = k − 1, the final value

    E[t] = max_{s ≤ t} min(w[s], ρ(T, [s, t])).

Because max distributes over min, sequences and fallbacks compose as streams
(DESIGN.md "Algorithms", the Viterbi-like chain DP, run forward in time)::

    seq(T1, T2):   E1 = T1 on w;  E2 = T2 on w2[s] = E1[s − 1];
                   E[t] = max(E2[t], min(E1[t], ρ(T2, ∅)))                O(E1 + E2)
    fallback:      every child on the running max W[s] = max_{s' ≤ s} w[s']   O(Σ children)
    par[1]:        the max of the children on w                           O(Σ children)
    leaf φ, φ of finite dirty d: settled starts s ≤ k − d fold into a running max,
                   the d newest are recomputed                           O(d)
    leaf F[a,∞) ψ, ψ of finite dirty d: E[t] = max_{a ≤ p ≤ t} min(ψ_t[p], W[p − a]),
                   the same fold over p                                  O(d)
    leaf G[a,∞) ψ: the settled starts share one running value,
                   M ← min(max(M, w[p − a]), ψ[p])                        O(d + a)
    leaf φ U[a,∞) ψ: the starts share one scan over p of
                   max_{s ≤ p − a} min(w[s], min φ[s … p − 1])             O(d · a)
    leaf F G φ, G F φ: the last sample's term (LANGUAGE.md §6 on finite
                   segments), F F and G G merged into one window         O(1), G F O(a)
    leaf with past operators: a history per start (:mod:`tbtc.online.clipped`): the open
                   starts of a bounded leaf side by side, O(d); F/G[a,∞) over bounded
                   past windows, a head per start and the leaves above, O((c + d)²)
    repeat[a,b]:   one copy of T per count j, T^j on w_j[s] = Q_{j−1}[s − 1]; b = ∞:
                   a last copy fed back on its own output                O(b · T)
    anything else: the all-mode operator of :mod:`tbtc.online.tree_ops`, then
                   max_s min(w[s], ρ(T, [s, t]))                         O(k) + its own

At the root (first mode) a seq is its second child on w2[s] = ρ(T1, [0, s − 1]) with
T1 in first mode, and a fallback or repeat is its ends stream on w = (+∞, −∞, −∞, …).
So a seq, fallback or repeat at the root whose leaves are bounded STL, or unbounded
F/G/U over bounded STL, costs O(Σ d) per sample, independent of k (the ship-deck tree);
par[M > 1], timeout, and leaves with an unbounded operator below their top, below a
seq/fallback/repeat fall back to all mode, O(k).
Costs are per sample, vectorized over streams.
"""
from __future__ import annotations

import functools
import math

import numpy as np

from tbtc import ir
from tbtc.online import buffer
from tbtc.online.buffer import Buffer
from tbtc.online.clipped import ClippedAlways, ClippedEventually, PastLeafEnds, unbounded_split
from tbtc.online.past import build_positions
from tbtc.online.first import build_formula
from tbtc.online.formula import FormulaOp, Row
from tbtc.online.tree_ops import build_all
from tbtc.semantics import has_past, tree_empty

__all__ = ["Ends", "build_ends"]

INF = math.inf


class Ends:
    """E[t] for each new end t; ``empty`` is ρ(T, ∅), which E never covers."""

    def __init__(self, node: ir.Tree, n: int) -> None:
        self.node, self.n = node, n
        self.empty = float(tree_empty(node))

    def step(self, k: int, row: Row, w: np.ndarray) -> np.ndarray:
        """Sample k − 1 has arrived with weight w = w[k − 1]; returns E[k − 1]."""
        raise NotImplementedError


class _Fold(Ends):
    """max over terms min(W[p − lo], x[p]), p ≥ lo, where x[p] is final for p ≤ k − d.

    One position settles per sample, so a step is one fold plus a tail of d − 1.
    """

    def __init__(self, node: ir.Tree, n: int, d: int, lo: int = 0) -> None:
        super().__init__(node, n)
        self.d, self.lo, self.done = d, lo, lo
        self.acc = np.full(n, -INF)
        self.weights = Buffer(n, -INF)

    def fold(self, k: int, op: FormulaOp) -> np.ndarray:
        """Fold the final terms of ``op``'s signal into acc; return max(acc, the unsettled
        tail).  The result is never written in place, so callers may keep it.  Positions
        below ``done`` are not read again: released."""
        W, x, lo, p = self.weights, op.sig, self.lo, self.done
        Wa, Wo, xa, xo = W.a, lo + W.base, x.a, x.base       # row of position p: p − offset
        while p <= k - self.d:
            self.acc = np.maximum(self.acc, np.minimum(Wa[p - Wo], xa[p - xo]))
            p += 1
        self.done = p
        out = self.acc if p >= k else \
            np.maximum(self.acc, np.minimum(Wa[p - Wo:k - Wo], xa[p - xo:k - xo]).max(axis=0))
        if not k % buffer.EVERY:            # after the reads: a release moves the rows
            W.release(p - lo)
            op.release(p)
        return out


class BoundedLeaf(_Fold):
    """A leaf φ of finite dirty d: ρ(φ, [s, t]) = sig[s] at step t + 1."""

    def __init__(self, node: ir.Leaf, n: int, formula: FormulaOp) -> None:
        super().__init__(node, n, formula.dirty)
        self.formula = formula

    def step(self, k: int, row: Row, w: np.ndarray) -> np.ndarray:
        self.formula.step(k, row)
        self.weights.set(k - 1, w)
        return self.fold(k, self.formula)


class EventuallyLeaf(_Fold):
    """A leaf F[a,∞) ψ, ψ of finite dirty d: terms min(ψ[p], max_{s ≤ p − a} w[s])."""

    def __init__(self, node: ir.Leaf, n: int, psi: FormulaOp) -> None:
        super().__init__(node, n, psi.dirty, node.formula.lo)
        self.psi, self.a = psi, node.formula.lo
        self.best = np.full(n, -INF)

    def step(self, k: int, row: Row, w: np.ndarray) -> np.ndarray:
        self.psi.step(k, row)
        self.best = np.maximum(self.best, w)
        self.weights.set(k - 1, self.best)            # W[q] = max_{s ≤ q} w[s]
        if k <= self.a:
            return np.full(self.n, -INF)
        return self.fold(k, self.psi)


class AlwaysLeaf(Ends):
    """A leaf G[a,∞) ψ, ψ of finite dirty d: ρ(G ψ, [s, t]) = min_{s+a ≤ p ≤ t} ψ_t[p].

    Starts whose window begins in the final part (s + a ≤ F = k − d) share the tail
    minimum, and min(·, v) distributes over their max, so settling position p gives
    M ← min(max(M, w[p − a]), ψ[p]): O(1).  The others: windows inside the O(d) tail
    (suffix minima) and the last a starts, whose window is empty (+∞): O(d + a).
    """

    def __init__(self, node: ir.Leaf, n: int, psi: FormulaOp) -> None:
        super().__init__(node, n)
        self.psi, self.a, self.d = psi, node.formula.lo, psi.dirty
        self.M = np.full(n, -INF)
        self.done = 0                                   # the next position to settle
        self.weights = Buffer(n, -INF)

    def step(self, k: int, row: Row, w: np.ndarray) -> np.ndarray:
        self.psi.step(k, row)
        W, x, a, t = self.weights, self.psi.sig, self.a, k - 1
        W.set(t, w)
        while self.done <= k - self.d:
            p = self.done
            self.M = np.minimum(np.maximum(self.M, W.at(p - a)) if p >= a else self.M, x.at(p))
            self.done += 1
        best, p0 = self.M, self.done
        if p0 < k:                                      # the unsettled tail p0 … t
            suf = np.minimum.accumulate(x.get(p0, k)[::-1], axis=0)[::-1]
            best = np.minimum(best, suf[0])
            lo = max(p0, a)                             # window starts p = s + a in the tail
            if lo <= t:
                best = np.maximum(best, np.minimum(W.get(lo - a, k - a), suf[lo - p0:]).max(axis=0))
        if a:
            best = np.maximum(best, W.get(max(0, k - a), k).max(axis=0))
        if not k % buffer.EVERY:
            W.release(self.done - a)
            self.psi.release(self.done)
        return best


class NestedLeaf(Ends):
    """A leaf F[a,∞) G[c,∞) φ (or G F), φ of finite dirty: on [s, t] it is the outer
    empty value while t − s < a, else (c > 0: the inner empty value) φ_t[t] — the last
    sample's term, as in first mode.  O(1) per sample (+ O(a) for G F)."""

    def __init__(self, node: ir.Leaf, n: int, phi: FormulaOp) -> None:
        super().__init__(node, n)
        f = node.formula
        self.phi, self.a, self.c = phi, f.lo, f.arg.lo
        self.always = isinstance(f, ir.Always)
        self.inner = np.full(n, -INF if self.always else INF)
        self.best = np.full(n, -INF)
        self.running = Buffer(n, -INF)                  # max_{s ≤ q} w[s]
        self.weights = Buffer(n, -INF)

    def step(self, k: int, row: Row, w: np.ndarray) -> np.ndarray:
        self.phi.step(k, row)
        self.best = np.maximum(self.best, w)
        self.running.set(k - 1, self.best)
        self.weights.set(k - 1, w)
        a, t = self.a, k - 1
        last = self.inner if self.c > 0 else self.phi.sig.at(t)
        out = np.minimum(self.running.at(t - a), last) if t >= a else np.full(self.n, -INF)
        if self.always and a:                           # G over fewer than a + 1 samples: +∞
            out = np.maximum(out, self.weights.get(max(0, k - a), k).max(axis=0))
        if not k % buffer.EVERY:                        # the next step reads k − a on
            self.running.release(k - a)
            self.weights.release(k - a)
            self.phi.release(k)
        return out


class UntilLeaf(Ends):
    """A leaf φ U[a,∞) ψ, φ and ψ of finite dirty: the starts share one scan,

        E[t] = max_{p ≤ t} min(ψ_t[p], B(p)),
        B(p) = max_{s ≤ p − a} min(w[s], min_{s ≤ j < p} φ_t[j])
             = max(min(B(p − 1), φ[p − 1]), min(w[p − a], min φ[p − a … p − 1])),

    since min(·, φ[p − 1]) distributes over the max of the older starts.  Positions
    p ≤ k − d fold into a running max; the d newest are rescanned: O(d · a) per sample
    (O(d) for a = 0)."""

    def __init__(self, node: ir.Leaf, n: int, phi: FormulaOp, psi: FormulaOp) -> None:
        super().__init__(node, n)
        self.phi, self.psi, self.a = phi, psi, node.formula.lo
        self.d = max(phi.dirty, psi.dirty)
        self.acc = np.full(n, -INF)                     # max of the settled terms
        self.scan = np.full(n, -INF)                    # B(done − 1)
        self.done = 0                                   # the next position to settle
        self.weights = Buffer(n, -INF)

    def _scan(self, before: np.ndarray, p: int, x: np.ndarray) -> np.ndarray:
        """B(p) from B(p − 1) = ``before``; x is φ's signal."""
        a = self.a
        out = np.minimum(before, x.at(p - 1)) if p else before
        if p >= a:
            start = self.weights.at(p - a)
            out = np.maximum(out, start if a == 0 else np.minimum(start, x.get(p - a, p).min(axis=0)))
        return out

    def step(self, k: int, row: Row, w: np.ndarray) -> np.ndarray:
        self.phi.step(k, row)
        self.psi.step(k, row)
        self.weights.set(k - 1, w)
        x, y = self.phi.sig, self.psi.sig
        while self.done <= k - self.d:
            p = self.done
            self.scan = self._scan(self.scan, p, x)
            self.acc = np.maximum(self.acc, np.minimum(y.at(p), self.scan))
            self.done += 1
        best, scan = self.acc, self.scan
        for p in range(self.done, k):                  # the unsettled tail
            scan = self._scan(scan, p, x)
            best = np.maximum(best, np.minimum(y.at(p), scan))
        done = self.done                               # the next scan reads from done − a
        if not k % buffer.EVERY:
            self.weights.release(done - self.a)
            self.phi.release(done - max(self.a, 1))
            self.psi.release(done)
        return best


def _unbounded_leaf(node: ir.Leaf, n: int) -> Ends | None:
    """F/G[a,∞) of a bounded ψ, or of an unbounded F/G of a bounded φ, in O(d)."""
    f = node.formula
    inner = f.arg
    kind = EventuallyLeaf if isinstance(f, ir.Eventually) else AlwaysLeaf
    if isinstance(inner, (ir.Eventually, ir.Always)) and inner.hi is None:
        phi = build_formula(inner.arg, n)
        if phi.dirty is None:
            return None
        if type(inner) is type(f):                      # F F = F[a+c,∞), G G = G[a+c,∞)
            return kind(ir.Leaf(type(f)(f.lo + inner.lo, None, inner.arg)), n, phi)
        return NestedLeaf(node, n, phi)
    psi = build_formula(inner, n)
    return kind(node, n, psi) if psi.dirty is not None else None


class AllModeEnds(Ends):
    """Any tree through its all-mode operator: max_{s < k} min(w[s], out[s]), O(k)."""

    def __init__(self, node: ir.Tree, n: int) -> None:
        super().__init__(node, n)
        self.op = build_all(node, n)
        self.weights = Buffer(n, -INF)

    def step(self, k: int, row: Row, w: np.ndarray) -> np.ndarray:
        self.op.step(k, row)
        W = self.weights.ensure(k)
        W[k - 1] = w
        return np.minimum(W[:k], self.op.out[:k]).max(axis=0)


class SequenceEnds(Ends):
    def __init__(self, node: ir.Sequence, n: int) -> None:
        super().__init__(node, n)
        kids = node.children
        self.t1 = build_ends(kids[0], n)
        self.t2 = build_ends(kids[1] if len(kids) == 2 else ir.Sequence(kids[1:]), n)
        self.last = np.full(n, -INF)                  # E1[k − 2]

    def step(self, k: int, row: Row, w: np.ndarray) -> np.ndarray:
        e1 = self.t1.step(k, row, w)
        e2 = self.t2.step(k, row, self.last)
        self.last = e1
        return np.maximum(e2, np.minimum(e1, self.t2.empty))


class FallbackEnds(Ends):
    def __init__(self, node: ir.Fallback | ir.Parallel, n: int) -> None:
        super().__init__(node, n)
        self.kids = [build_ends(c, n) for c in node.children]
        self.running = isinstance(node, ir.Fallback)  # a fallback's child may start later
        self.best = np.full(n, -INF)

    def step(self, k: int, row: Row, w: np.ndarray) -> np.ndarray:
        if self.running:
            w = self.best = np.maximum(self.best, w)
        return np.max([c.step(k, row, w) for c in self.kids], axis=0)


class RepeatEnds(Ends):
    """repeat[a,b](T): Q_j, T^j on nonempty segments (j ≥ 1 pieces), is T on
    w_j[s] = Q_{j−1}[s − 1] (Q_0[s − 1] = w[s]): one copy of T per count, and for
    b = ∞ a last copy Z fed back on max(Q_{a−1}[s − 1], Z[s − 1]) — at least a pieces.
    O(b · T) per sample (O(a · T) for b = ∞); T^0 only fits the empty segment.

    Copies are made as they are needed, so a bound far past the stream costs nothing
    (``repeat[0, 1e18]``): copy j + 1 is fed −∞ until copy j's output is first finite
    (T^j needs j samples), and an ends operator fed −∞ outputs −∞, so the copy is made
    then, replaying the rows seen so far with w = −∞ — the state it would have had."""

    def __init__(self, node: ir.Repeat, n: int) -> None:
        super().__init__(node, n)
        a, b = node.lo, node.hi
        self.low = max(a, 1)
        self.count = b if b is not None else self.low - 1     # copies T^1 … T^count
        self.powers: list[Ends] = []
        self.star: Ends | None = None
        self.last: list[np.ndarray] = []                     # Q_j[k − 2], then Z[k − 2]
        self.rows: list[Row] = []                            # kept while copies are due
        self._grow(0)

    def _copy(self, k: int) -> Ends:
        op = build_ends(self.node.child, self.n)
        never = np.full(self.n, -INF)
        for j, row in enumerate(self.rows, 1):
            op.step(j, row, never)
        return op

    def _grow(self, k: int) -> None:
        """Make the next copy (or the star) once the copy before it has a finite output."""
        while True:
            if len(self.powers) < self.count:
                if self.powers and not np.any(self.last[len(self.powers) - 1] > -INF):
                    return
                self.powers.append(self._copy(k))
                self.last.insert(len(self.powers) - 1, np.full(self.n, -INF))
                continue
            if self.node.hi is None and self.star is None:
                if self.low > 1 and not np.any(self.last[self.low - 2] > -INF):
                    return
                self.star = self._copy(k)
                self.last.append(np.full(self.n, -INF))
            self.rows = []                                   # every copy exists
            return

    def _state_shape(self) -> list[int]:
        """The copies made so far (:mod:`tbtc.online.state`)."""
        return [len(self.powers), int(self.star is not None)]

    def _restore_shape(self, shape: list[int]) -> None:
        while len(self.powers) < shape[0]:
            self.powers.append(build_ends(self.node.child, self.n))
        if shape[1] and self.star is None:
            self.star = build_ends(self.node.child, self.n)

    def step(self, k: int, row: Row, w: np.ndarray) -> np.ndarray:
        outs = [p.step(k, row, w if j == 0 else self.last[j - 1])
                for j, p in enumerate(self.powers)]
        best = functools.reduce(np.maximum, outs[self.low - 1:], np.full(self.n, -INF))
        if self.star is not None:
            feed = w if self.low == 1 else self.last[self.low - 2]
            z = self.star.step(k, row, np.maximum(feed, self.last[-1]))
            outs.append(z)
            best = z
        self.last = outs + self.last[len(outs):]
        if self.star is None and (len(self.powers) < self.count or self.node.hi is None):
            self.rows.append(row)
            self._grow(k)
        return best


def _past_leaf(node: ir.Leaf, n: int) -> Ends:
    """A leaf with past operators (:mod:`tbtc.online.clipped`): F/G[a,∞) ψ as a bounded head
    per start and the stream's F/G[c,∞) leaf, else a history per open start."""
    split = unbounded_split(node.formula)
    if split is None:
        return PastLeafEnds(node, n)
    c, psi = split
    f = node.formula
    kind, wrap = (EventuallyLeaf, ClippedEventually) if isinstance(f, ir.Eventually) else \
        (AlwaysLeaf, ClippedAlways)
    return wrap(node, n, c, kind(ir.Leaf(type(f)(c, None, psi)), n, build_positions(psi, n)))


def build_ends(node: ir.Tree, n: int) -> Ends:
    """The cheapest ends operator for ``node`` (see the module docstring)."""
    match node:
        case ir.Sequence():
            return SequenceEnds(node, n)
        case ir.Fallback():
            return FallbackEnds(node, n)
        case ir.Parallel(m=1):
            return FallbackEnds(node, n)
        case ir.Repeat():
            return RepeatEnds(node, n)
        case ir.Leaf(formula=phi) if has_past(phi):
            return _past_leaf(node, n)               # a history per start
        case ir.Leaf(formula=ir.Eventually(hi=None) | ir.Always(hi=None)):
            found = _unbounded_leaf(node, n)
            if found is not None:
                return found
        case ir.Leaf(formula=ir.Until(hi=None) as until):
            phi, psi = build_formula(until.left, n), build_formula(until.right, n)
            if phi.dirty is not None and psi.dirty is not None:
                return UntilLeaf(node, n, phi, psi)
        case ir.Leaf():
            phi = build_formula(node.formula, n)
            if phi.dirty is not None:
                return BoundedLeaf(node, n, phi)
    return AllModeEnds(node, n)
