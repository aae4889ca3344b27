"""The future operators' per-sample meaning, written once for both online engines.

An operator in signal mode holds, after k samples, its final positions, then an explicit
*tail* of positions that may still change, then ρ(φ, ε) (its ``empty``) from ``end`` on
(:mod:`tbtc.online.scalar`: ``fin``/``mid``; :mod:`tbtc.online.formula`: every position
below k in one buffer, ``end`` = k).  What the operators compute on those values is the
same in both engines; only how a run of consecutive positions is held differs — a list of
floats for one stream, an array of rows ``(positions, streams)`` for a cohort.  A *lane*
(:data:`FLOATS`, :data:`ARRAYS`) spells the few primitives the definitions use, and the
engines' operators call the definitions here, their combine rule ``op`` being ``min`` /
``max`` (floats) or ``np.minimum`` / ``np.maximum``::

    window_rows     F/G[a,b] φ and F/G[a,∞) φ at positions lo, lo + 1, …: windows inside
                    the operand's explicit values (slid), then those that reach past its
                    end (suffix extrema, or ρ(φ, ε) where that absorbs them)
    next_rows       X φ at positions lo, lo + 1, …: the operand one position on
    suffix_push     the same windows one sample on, over an operand whose values are all
                    final: the first dropped, the new value folded into the changed
                    end of the run (it is monotone: a bisection), O(log b) + what changed
    window_first    F/G[a,b] φ at position 0: the running extremum ``acc`` of the positions
                    folded so far, then the operand's explicit values up to b, then ρ(φ, ε)
    nested_first    F[a,∞) G[c,∞) φ and G F at position 0: the last sample's term
    until_terms     φ U ψ's terms min(ψ[i], min_{j < i} φ[j]) over a run of i, folded into
                    the best term so far and φ's running minimum (root mode, both engines;
                    one position of the float signal mode)
    until_rows      φ U[a,b] ψ at positions lo … lo + count − 1: every term i of every
                    position at once (the tail of both signal modes where the operands'
                    own tails are longer than the window)
    until_fold      φ U[a,b] ψ's open positions (those not yet final) as running terms:
                    one final operand position folded into all of them, O(b); the
                    positions whose last term it was settle
    until_tail      the open positions' values on the prefix: their running terms
                    continued over the operands' tails and ρ(·, ε), O(t · b + b)

The position of F/G[a,b] φ that settles with operand position q = p + b is the past step
O/H[0, b − a] on the operand's final stream, which the float engine takes from
:mod:`tbtc.online.past_fused` (:func:`~tbtc.online.past_fused.window_step`); the numpy
engine reads it in :func:`window_rows` with the tail (its first row).  min and max select
one of their arguments, so every spelling gives the reference's values exactly.
"""
from __future__ import annotations

import math
from bisect import bisect_right
from itertools import accumulate
from operator import neg

import numpy as np

__all__ = ["FLOATS", "ARRAYS", "sliding", "next_rows", "window_rows", "window_first",
           "nested_first", "until_terms", "until_rows", "until_fold", "until_tail",
           "suffix_push"]

INF = math.inf


def sliding(xs: list[float], w: int, op) -> list[float]:
    """``[op(xs[i:i + w]) for i in range(len(xs) − w + 1)]``: slices for short windows,
    else van Herk/Gil-Werman (block prefix and suffix extrema: O(len), three passes)."""
    count = len(xs) - w + 1
    if w == 1:
        return xs
    if count * w <= 8 * (count + w):
        return [op(xs[i:i + w]) for i in range(count)]
    pre: list[float] = []
    suf: list[float] = []
    for s in range(0, len(xs), w):
        block = xs[s:s + w]
        pre += accumulate(block, op)
        back = list(accumulate(reversed(block), op))
        back.reverse()
        suf += back
    return list(map(op, suf[:count], pre[w - 1:]))


def _suffix(xs: list[float], op) -> list[float]:
    out = list(accumulate(reversed(xs), op))
    out.reverse()
    return out


def _padded(kid, lo: int, hi: int, end: int) -> np.ndarray:
    """Positions lo … hi − 1 of a numpy operand, those from ``end`` on ρ(φ, ε) (a copy)."""
    out = np.full((max(hi - lo, 0), kid.n), kid.empty)
    top = min(hi, end)
    if top > lo:
        out[:top - lo] = kid.values(lo, top)
    return out


def _slide(xs: np.ndarray, w: int, op) -> np.ndarray:
    count = xs.shape[0] - w + 1
    if count == 1:
        return op.reduce(xs, axis=0, keepdims=True)
    # the (count, w, n) sliding view, built directly: sliding_window_view costs ~20 µs
    return op.reduce(np.ndarray((count, w, xs.shape[1]), xs.dtype, xs, 0,
                                (xs.strides[0], xs.strides[0], xs.strides[1])), axis=1)


class _Floats:
    """One stream: a run of positions is a list of floats (``()`` when empty), ``op`` the
    builtin ``min`` or ``max``; an operand is a :class:`~tbtc.online.scalar.Signal`.  The
    primitives, as a table (``term``: max(best, min(y, left)) position by position)."""

    none, min, max = (), min, max
    padded = staticmethod(lambda kid, lo, hi, end: kid.values(lo, hi))
    full = staticmethod(lambda count, x, kid: [x] * count)
    reduce = staticmethod(lambda xs, op: op(xs))
    sliding, suffix = staticmethod(sliding), staticmethod(_suffix)
    running = staticmethod(lambda xs, op, start: list(accumulate(xs, op, initial=start)))
    term = staticmethod(lambda best, y, left: list(map(max, best, map(min, y, left))))
    lower = staticmethod(lambda left, x: list(map(min, left, x)))
    grow = staticmethod(lambda xs, v, count: xs + [v] * count)      # a copy, as ARRAYS'

    @staticmethod
    def term_at(best, y, left, lo: int, hi: int) -> None:
        """best[j] = max(best[j], min(y, left[j])) for lo ≤ j < hi, in place (y: one value)."""
        if hi > lo:
            best[lo:hi] = [b if b > (t := y if y < m else m) else t
                           for b, m in zip(best[lo:hi], left[lo:hi])]

    @staticmethod
    def lower_at(left, x, lo: int, hi: int) -> None:
        """left[j] = min(left[j], x) for lo ≤ j < hi, in place."""
        if hi > lo:
            left[lo:hi] = [m if m < x else x for m in left[lo:hi]]

    @staticmethod
    def drop(xs, count: int):
        del xs[:count]
        return xs


class _Arrays:
    """A cohort: a run of positions is an array of rows ``(positions, n)``, ``op`` a ufunc;
    an operand is a :class:`~tbtc.online.formula.FormulaOp` (``values``: a view of its
    buffer).  The same primitives."""

    none, min, max = np.empty((0, 0)), np.minimum, np.maximum
    padded, sliding = staticmethod(_padded), staticmethod(_slide)
    full = staticmethod(lambda count, x, kid: np.full((count, kid.n), x))
    reduce = staticmethod(lambda xs, op: xs[0] if len(xs) == 1 else op.reduce(xs, axis=0))
    suffix = staticmethod(lambda xs, op: op.accumulate(xs[::-1], axis=0)[::-1])
    running = staticmethod(lambda xs, op, start: op.accumulate(np.concatenate([start[None], xs]),
                                                               axis=0))
    term = staticmethod(lambda best, y, left: np.maximum(best, np.minimum(y, left)))
    lower = np.minimum
    grow = staticmethod(lambda xs, v, count: np.concatenate([xs, np.full((count,) + xs.shape[1:],
                                                                         v)]))
    drop = staticmethod(lambda xs, count: xs[count:])

    @staticmethod
    def term_at(best, y, left, lo: int, hi: int) -> None:
        if hi > lo:
            np.maximum(best[lo:hi], np.minimum(y, left[lo:hi]), out=best[lo:hi])

    @staticmethod
    def lower_at(left, x, lo: int, hi: int) -> None:
        if hi > lo:
            np.minimum(left[lo:hi], x, out=left[lo:hi])


FLOATS, ARRAYS = _Floats(), _Arrays()


def window_rows(lane, kid, lo: int, end: int, a: int, b: int | None, op, absorbing: bool):
    """F/G[a,b] φ (``b`` None: ∞) at positions lo, lo + 1, … over the operand ``kid``,
    explicit below ``end``, ρ(φ, ε) from there: ``(inner, outer)``, the windows that end
    before ``end`` (slid over its values), then those that reach past it (suffix extrema of
    its values; none where ρ(φ, ε) absorbs the window).  Every later position is ρ(φ, ε),
    the operator's value on an empty window too."""
    cut = lo if b is None or end - b <= lo else end - b    # windows of p < cut end inside
    inner = lane.sliding(kid.values(lo + a, end), b - a + 1, op) if cut > lo else lane.none
    if absorbing or end - a <= cut:
        return inner, lane.none
    return inner, lane.suffix(kid.values(cut + a, end), op)


def suffix_push(xs: list[float], x: float, is_max: bool) -> None:
    """``xs`` the windows that reach past the end (:func:`window_rows`'s ``outer``: the
    extrema of the operand's values from each position's window start to the end), one
    final operand value ``x`` later, in place: the first window has left the run, x is
    folded into the others and is the new last one.  ``xs`` is monotone (non-increasing
    for max, non-decreasing for min), so the windows that x changes are a suffix, found by
    bisection: O(log len) comparisons and a slice of the changed ones (floats)."""
    del xs[:1]
    i = bisect_right(xs, -x, key=neg) if is_max else bisect_right(xs, x)
    if i < len(xs):
        xs[i:] = [x] * (len(xs) - i)
    xs.append(x)


def next_rows(lane, kid, lo: int, end: int):
    """X φ at positions lo, lo + 1, …: φ one position on, explicit below ``end`` − 1."""
    return kid.values(lo + 1, end) if end > lo + 1 else lane.none


def window_first(lane, acc, kid, done: int, hi: int, end: int, op, absorbs: bool, empty):
    """F/G[a,b] φ at position 0: ``acc`` (the extremum of the positions a … done − 1), then
    positions done … hi − 1 of the operand — its explicit values below ``end``, then
    ``empty`` = ρ(φ, ε), which either absorbs the window (``absorbs``) or is its identity."""
    if done < hi:
        if done < end:
            acc = op(acc, lane.reduce(kid.values(done, hi if hi < end else end), op))
        if hi > end and absorbs:
            return empty
    return acc


def nested_first(node, kid, k: int, none, inner):
    """F[a,∞) G[c,∞) φ (or G F) at position 0, ``kid`` φ: the inner value only improves
    with i, so the outer extremum is its last term — φ[k − 1] (c = 0) or the empty window
    ``inner`` (c > 0) — and ``none``, the empty outer range, while k ≤ a."""
    if k <= node.lo:
        return none
    return inner if node.arg.lo > 0 else kid.at(k - 1)


def until_terms(lane, best, left, phi, psi, skip: int):
    """φ U ψ's terms i over a run of positions (``phi``, ``psi`` their values, as long):
    each min(ψ[i], min φ before i), φ's minimum before the run being ``left``; the first
    ``skip`` terms lie before a and only lower ``left``.  ``(best, left)``: the larger of
    ``best`` and the run's terms, φ's minimum through the run."""
    lefts = lane.running(phi, lane.min, left)        # lefts[i]: min φ before i, i ≤ len
    if len(psi) > skip:
        terms = lane.lower(psi[skip:], lefts[skip:len(psi)])
        best = lane.max(best, lane.reduce(terms, lane.max))
    return best, lefts[-1]


def until_rows(lane, phi, psi, lo: int, count: int, end: int, a: int, b: int):
    """φ U[a,b] ψ at positions lo … lo + count − 1, explicit below ``end``: for each
    i ≤ b the term min(ψ[p + i], min φ[p … p + i − 1]) of every position at once."""
    x, y = lane.padded(phi, lo, lo + count + b, end), lane.padded(psi, lo, lo + count + b, end)
    best, left = lane.full(count, -INF, phi), lane.full(count, INF, phi)
    term, lower = lane.term, lane.lower
    for i in range(b + 1):
        if i >= a:
            best = term(best, y[i:i + count], left)
        left = lower(left, x[i:i + count])
    return best


def until_fold(lane, best, left, lo: int, q: int, x, y, a: int, b: int):
    """φ U[a,b] ψ's open positions lo, lo + 1, …, q − 1 as running terms — ``best[j]`` the
    max of position lo + j's terms so far, ``left[j]`` min φ over the positions it has
    folded, every one of them lo + j … q − 1 — with the final operand position q (φ x,
    ψ y) folded in: position q joins, the term min(ψ[q], min φ[p … q − 1]) counts for the
    positions p with q − p ≥ a, then φ[q] lowers them all.  ``(best, left, settled)``:
    the positions p ≤ q − b have seen their last term and leave, ``settled`` their values."""
    best, left = lane.grow(best, -INF, 1), lane.grow(left, INF, 1)
    j = q - lo
    lane.term_at(best, y, left, 0, j - a + 1)
    lane.lower_at(left, x, 0, j + 1)
    s = q - b - lo + 1
    if s <= 0:
        return best, left, lane.none
    settled = best[:s]
    return lane.drop(best, s), lane.drop(left, s), settled


def until_tail(lane, best, left, lo: int, fin: int, end: int, phi, psi, a: int, b: int,
               phi_empty: float, psi_empty: float):
    """φ U[a,b] ψ at its open positions lo … end − 1 on the prefix: the running terms
    ``best``, ``left`` of :func:`until_fold` (over the final operand positions, below
    ``fin``; positions fin … end − 1 have none yet) continued over the operands' values
    ``phi``, ``psi`` at fin … end − 1 (their tails, t of them), then over ρ(·, ε) from
    ``end`` on, where only the first term with i ≥ a can count (min φ only falls).  A copy.

    An *inner* position p (p ≤ fin − a, p < fin, its window reaching end − 1) counts every
    tail term, each min(ψ[q], left_p, min φ[fin … q − 1]); min with left_p distributes
    over the max, so its value is max(best_p, min(left_p, K)), K the tail's own best term
    (and the term past the end): one pass for all of them.  The others — at most t − 1
    before, a + t after — go term by term: O(b + t · (t + a)), not O(t · b)."""
    n = end - lo
    best, left = lane.grow(best, -INF, end - fin), lane.grow(left, INF, end - fin)
    i0 = min(max(0, end - 1 - b - lo), n)                # the inner positions: i0 … i1 − 1
    i1 = max(i0, min(fin - a + 1, fin) - lo)

    def terms(y, j0: int, j1: int) -> None:             # term_at on [j0, j1) less the inner
        lane.term_at(best, y, left, j0, min(j1, i0))
        lane.term_at(best, y, left, max(j0, i1), j1)

    def lows(x, j0: int, j1: int) -> None:
        lane.lower_at(left, x, j0, min(j1, i0))
        lane.lower_at(left, x, max(j0, i1), j1)

    tail, low = -INF, INF                                # K over the tail, min φ of it
    for q in range(fin, end):
        j, x, y = q - lo, phi[q - fin], psi[q - fin]
        j0 = j - b if j > b else 0
        terms(y, j0, j - a + 1)
        lows(x, j0, j + 1)
        tail, low = lane.max(tail, lane.min(y, low)), lane.min(low, x)
    j0 = max(0, end - b - lo)                            # positions with a term past the end
    j1 = min(max(j0, end - a - lo + 1), n)               # those reaching it at i ≥ a: ψ(ε), left
    terms(psi_empty, j0, j1)
    terms(min(psi_empty, phi_empty), j1, n)              # the rest: i = a, past it
    if i1 > i0:                                          # inner: the window ending at end − 1
        k = end - 1 - b - lo                             # has no term past the end
        if i0 <= k < i1:
            lane.term_at(best, tail, left, k, k + 1)
            i0 = k + 1
        lane.term_at(best, lane.max(tail, lane.min(psi_empty, low)), left, i0, i1)
    return best
