"""One stream of STL on Python floats, signal mode: no numpy call per sample.

A numpy call costs about a microsecond whatever its size, so a one-stream monitor that
steps the vectorized operators of :mod:`tbtc.online.formula` pays that a few times per
operator and sample; here the same operators run on plain floats and lists: each future
operator's step is the one of :mod:`tbtc.online.future` that the numpy operators call,
spelt for lists of floats (``FLOATS``); the classes here keep which positions are final.
The roots that read position 0 only, and the construction, are in
:mod:`tbtc.online.scalar_root`.

After k samples an operator holds ``fin[p] = ρ(φ, σ[p:k])`` for the final positions
p ≤ k − d (d: its ``dirty``, as in :mod:`tbtc.online.formula`), then the explicit tail
``mid``, then ``empty`` = ρ(φ, ε) at every position from ``end`` on.  The tail stops
where it meets ``empty``: ``G[0,b] p`` has none at all, since every window that reaches
past the end holds ρ(p, ε) = −∞.  ρ(φ, ε) is ±∞ for every φ, so it either absorbs a
window's min/max or is its neutral element.  Per sample (t: the operands' explicit
tails, t ≤ d − 1)::

    atoms (one generated function)     O(1)
    not/and/or/->/<->                  O(t); the tail stops at an operand whose ρ(·, ε)
                                       decides the connective (−∞ under and, +∞ under or)
    X φ                                O(t)
    F/G[a,b] φ                         O(1) amortized for the position that settles (a
                                       monotone deque, Lemire: the generated O/H[0,b−a]
                                       step of past_fused), O(t + b − a) for the tail:
                                       windows inside the operand's tail by van Herk/
                                       Gil-Werman, then suffix extrema up to its end; over
                                       an operand with no tail (t = 0) the windows slide
                                       one value on: O(log b) + those that change
    φ U[a,b] ψ                         O(b): one final operand position into the running
                                       terms of the open positions; O(b + t · (t + a))
                                       tail (every term of every position where t > b + 1)

min and max of floats select one of their arguments, so every value equals the offline
evaluator's exactly (==; a zero may differ in sign).  Python's comparisons do not
propagate NaN, but no atom is NaN here: the monitor refuses such a sample before it
steps (:mod:`tbtc.online.guard`).
"""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence

from tbtc import ir
from tbtc.semantics import empty_robustness
from tbtc.online import buffer
from tbtc.online.compile import LOGIC, compile_atom, connective
from tbtc.online.future import (FLOATS, next_rows, sliding, suffix_push, until_fold, until_rows,
                                until_tail, window_rows)
from tbtc.online.past_fused import window_step

__all__ = ["Signal", "AtomSignal", "ConnectiveSignal", "NextSignal", "WindowSignal",
           "UntilSignal",           "COMBINE", "sliding"]

INF = math.inf
SLACK = 32          # released positions kept before ``fin`` is trimmed (tests set 0)
Row = Sequence[float]
Index = Mapping[str, int]
Op = Callable[..., float]

# the connectives on floats: no NaN reaches a temporal operator (tbtc.online.guard)
COMBINE: dict[type, Callable[..., float]] = {kind: connective(kind, min, max) for kind in LOGIC}


def _trim(xs: list[float], empty: float) -> list[float] | tuple[()]:
    while xs and xs[-1] == empty:
        xs.pop()
    return xs or ()


def _absorbs(f: Callable[..., float], n: int, i: int, empty: float) -> bool:
    """Whether operand i at ``empty`` fixes the connective ``f`` of n operands: one value
    whatever the others (±∞ or finite) are."""
    others = [(-INF,), (INF,), (0.0,)]
    rows = [[]]
    for j in range(n):
        rows = [r + [empty] for r in rows] if j == i else \
            [r + [v] for r in rows for (v,) in others]
    return len({f(*r) for r in rows}) == 1


class Signal:
    """One operator in signal mode; ``fin``, ``mid``, ``end`` as in the module docstring
    (an empty tail is the shared ``()``: no allocation per sample)."""

    d: int = 1
    # ``fin`` may drop released positions: the operator reads and writes it offset by
    # ``base`` (one that indexes ``fin`` by position keeps this False)
    releasable: bool = False
    base: int = 0                        # positions below base are dropped (releasable only)

    def __init__(self, node: ir.Formula) -> None:
        self.node = node
        self.empty = float(empty_robustness(node))
        self.fin: list[float] = []           # final positions base … nfin − 1
        self.base = 0
        self.mid: list[float] | tuple[()] = ()
        self.end = 0

    @property
    def nfin(self) -> int:
        """The number of final positions (``fin`` holds the newest ``nfin − base``)."""
        return self.base + len(self.fin)

    def release(self, p: int) -> None:
        """Positions below ``p`` will not be read again (by the one operator that reads
        this one): drop them once they are over half of ``fin`` (amortized O(1))."""
        dead = min(p, self.base + len(self.fin)) - self.base
        if self.releasable and dead > SLACK and 2 * dead > len(self.fin):
            del self.fin[:dead]
            self.base += dead

    def step(self, k: int, row: Row) -> None:
        """Sample k − 1 has arrived: bring the operator to the prefix of length k."""
        raise NotImplementedError

    def at(self, p: int) -> float:
        n = self.base + len(self.fin)
        if p < n:
            return self.fin[p - self.base]
        return self.mid[p - n] if p < self.end else self.empty

    def values(self, lo: int, hi: int) -> list[float]:
        """Positions ``lo … hi − 1`` (lo ≥ ``base``)."""
        base = self.base
        n = base + len(self.fin)
        if lo >= n and hi <= self.end:
            return self.mid[lo - n:hi - n]          # inside the tail (a root's usual read)
        out = self.fin[lo - base:hi - base] if lo < n else []
        if hi > n:
            out += self.mid[max(lo - n, 0):hi - n]
        if len(out) < hi - lo:
            out += [self.empty] * (hi - lo - len(out))
        return out


class AtomSignal(Signal):
    """A state formula: one generated float function, every position final at once."""

    releasable = True

    def __init__(self, node: ir.Formula, index: Index) -> None:
        super().__init__(node)
        self.value = compile_atom(node, 1, index)

    def step(self, k: int, row: Row) -> None:
        self.fin.append(self.value(row))
        self.end = k


class ConnectiveSignal(Signal):
    """not/and/or/->/<-> over operands with a temporal operator: pointwise."""

    releasable = True

    def __init__(self, node: ir.Formula, kids: tuple[Signal, ...]) -> None:
        super().__init__(node)
        self.kids, self.f = kids, COMBINE[type(node)]
        self.d = max(c.d for c in kids)
        # the operands whose ρ(·, ε) decides the connective (−∞ under and, +∞ under or):
        # from their end on the value is ρ(·, ε) whatever the others hold, so the tail stops
        self.cuts = tuple(c for i, c in enumerate(kids) if _absorbs(self.f, len(kids), i, c.empty))

    def step(self, k: int, row: Row) -> None:
        kids = self.kids
        for c in kids:
            c.step(k, row)
        p = k - self.d
        if p >= 0:
            self.fin.append(self.f(*[c.fin[p - c.base] for c in kids]))
        lo, hi = self.nfin, max(c.end for c in kids)
        for c in self.cuts:
            hi = min(hi, c.end)
        self.mid = _trim(list(map(self.f, *[c.values(lo, hi) for c in kids])),
                         self.empty) if hi > lo else ()
        self.end = lo + len(self.mid)
        if not k % buffer.EVERY:
            for c in kids:
                c.release(lo)


class NextSignal(Signal):
    """ρ(X φ)[p] = φ[p + 1]."""

    releasable = True

    def __init__(self, node: ir.Next, kid: Signal) -> None:
        super().__init__(node)
        self.kid, self.d = kid, kid.d + 1

    def step(self, k: int, row: Row) -> None:
        c = self.kid
        c.step(k, row)
        if k >= self.d:
            self.fin.append(c.fin[k - self.d + 1 - c.base])
        lo = self.nfin
        self.mid = next_rows(FLOATS, c, lo, c.end) if c.end > lo + 1 else ()
        self.end = lo + len(self.mid)
        if not k % buffer.EVERY:
            c.release(lo + 1)


class WindowSignal(Signal):
    """F/G[a,b] φ: ρ[p] = max/min_{a ≤ i ≤ b} φ[p + i].

    The position p = q − b that settles with operand position q is the past step
    O/H[0, b − a] on the operand's final values (a monotone deque, generated by
    :func:`~tbtc.online.past_fused.window_step`); the tail is
    :func:`~tbtc.online.future.window_rows`."""

    releasable = True

    def __init__(self, node: ir.Eventually | ir.Always, kid: Signal) -> None:
        super().__init__(node)
        self.kid, self.a, self.b = kid, node.lo, node.hi
        self.d = kid.d + node.hi
        self.always = isinstance(node, ir.Always)
        self.op: Op = min if self.always else max
        self.absorbing = kid.empty == (-INF if self.always else INF)
        self.reach = node.hi if self.absorbing else node.lo    # window_rows's first read
        self.push, self.window = window_step(node.hi - node.lo + 1, not self.always)
        self.slid = -1                     # the operand end ``mid`` was slid to (-1: none)

    def step(self, k: int, row: Row) -> None:
        c, b = self.kid, self.b
        c.step(k, row)
        q = k - c.d
        if q >= 0:
            x = self.push(q, c.fin[q - c.base])
            if q >= b:
                self.fin.append(x)
        lo, end = self.nfin, c.end
        if end - self.reach > lo:          # else every window of the tail is ρ(φ, ε)
            if self.slid == end - 1 and end == c.nfin and self.end - len(self.mid) == lo - 1:
                suffix_push(self.mid, c.fin[end - 1 - c.base], not self.always)
            else:
                inner, outer = window_rows(FLOATS, c, lo, end, self.a, b, self.op,
                                           self.absorbing)
                self.mid = inner + outer if inner and outer else list(inner or outer)
            # an operand with no tail of its own: the next sample only slides the windows
            self.slid = end if end == c.nfin and not self.absorbing else -1
        else:
            self.mid, self.slid = (), -1
        self.end = lo + len(self.mid)
        if not k % buffer.EVERY:
            c.release(lo + self.a)        # the window of position lo starts there


class UntilSignal(Signal):
    """φ U[a,b] ψ: ρ[p] = max_{a ≤ i ≤ b} min(ψ[p+i], min_{j < i} φ[p+j]).

    The open positions keep their running terms over the operands' final positions
    (:func:`~tbtc.online.future.until_fold`: O(b) a sample); the tail continues them over
    the operands' tails (:func:`~tbtc.online.future.until_tail`), or, where those are
    longer than the window, is every term of every position (``until_rows``)."""

    releasable = True

    def __init__(self, node: ir.Until, phi: Signal, psi: Signal) -> None:
        super().__init__(node)
        self.phi, self.psi, self.a, self.b = phi, psi, node.lo, node.hi
        self.d = max(phi.d, psi.d) + node.hi
        self.best: list[float] = []        # the open positions nfin … folded − 1
        self.left: list[float] = []
        self.folded = 0                    # the operand positions below are folded in

    def step(self, k: int, row: Row) -> None:
        phi, psi, a, b = self.phi, self.psi, self.a, self.b
        phi.step(k, row)
        psi.step(k, row)
        fin = min(phi.nfin, psi.nfin)
        while self.folded < fin:           # one operand position a sample
            q = self.folded
            self.best, self.left, done = until_fold(FLOATS, self.best, self.left, self.nfin, q,
                                                    phi.fin[q - phi.base], psi.fin[q - psi.base],
                                                    a, b)
            self.fin += done
            self.folded = q + 1
        lo, hi = self.nfin, max(phi.end, psi.end)
        if hi <= lo:
            self.mid = ()
        elif hi - fin > b + 1:             # long operand tails: every term of every position
            self.mid = _trim(until_rows(FLOATS, phi, psi, lo, hi - lo, hi, a, b), self.empty)
        else:
            self.mid = _trim(until_tail(FLOATS, self.best, self.left, lo, fin, hi,
                                        phi.values(fin, hi), psi.values(fin, hi), a, b,
                                        phi.empty, psi.empty), self.empty)
        self.end = lo + len(self.mid)
        if not k % buffer.EVERY:
            phi.release(lo)
            psi.release(lo)
