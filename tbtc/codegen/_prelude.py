"""The fixed part of every generated evaluator module (kept as text: the module is standalone).

Each helper is one rule of LANGUAGE.md §6 over absolute segment bounds, with
max ∅ = −∞ and min ∅ = +∞; no value is NaN (the NaN rule is checked on the atoms first).
"""
from __future__ import annotations

import inspect
import math
from collections.abc import Sequence

from tbtc import deep, ir, sample_rules
from tbtc.samples import rules

__all__ = ["PRELUDE", "RUNTIME", "sample_rules_source", "rules_source", "deep_source"]


def rules_source(signals: Sequence[ir.SignalDecl]) -> str:
    """The sample rule tuples of :func:`tbtc.samples.rules` as Python source (±∞ as INF)."""
    def bound(v: float | None) -> str:
        if v is None:
            return "None"
        return repr(float(v)) if math.isfinite(v) else ("INF" if v > 0 else "-INF")
    items = [f"({n!r}, {k!r}, {bound(lo)}, {bound(hi)})" for n, k, lo, hi in rules(signals)]
    return "(" + ", ".join(items) + ("," if len(items) == 1 else "") + ")"


def sample_rules_source() -> str:
    """The sample rules of :mod:`tbtc.sample_rules`, printed from their own source, so the
    generated module checks samples exactly as tbtc does (no copy kept by hand)."""
    parts = ["# the sample rules of LANGUAGE.md §7: the source of the sample_rules module"]
    for name in sample_rules.EMBEDDED:
        obj = getattr(sample_rules, name)
        parts.append(inspect.getsource(obj).rstrip() if callable(obj) else f"{name} = {obj!r}")
    return "\n\n\n".join(parts) + "\n"


def deep_source() -> str:
    """The source of :mod:`tbtc.deep` (stdlib only) past its ``__future__`` import, so the
    generated module runs a deep evaluation on a large stack exactly as tbtc does."""
    text = inspect.getsource(deep)
    marker = "from __future__ import annotations\n"
    return ("# the deep thread (LANGUAGE.md §10): the source of the deep module\n"
            + text[text.index(marker) + len(marker):])

PRELUDE = '''
import math
from collections.abc import Mapping

import numpy as np

INF = math.inf
NAN = math.nan


def _max(values):
    """max with max ∅ = −∞."""
    return max(values, default=-INF)


def _min(values):
    """min with min ∅ = +∞."""
    return min(values, default=INF)


def _max2(a, b):
    return b if b > a else a


def _min2(a, b):
    return b if b < a else a


def _fold(f, values):
    """((v0 f v1) f v2) …: a chain of one connective as one atom."""
    acc = values[0]
    for v in values[1:]:
        acc = f(acc, v)
    return acc


def _iff(a, b):
    """ρ(φ ↔ ψ) = min(max(−ρφ, ρψ), max(−ρψ, ρφ))."""
    return _min2(_max2(-a, b), _max2(-b, a))


def _positions(a, b, m):
    """The i of a temporal operator: [a, b] (cut at the first empty suffix), or [a, m−1]."""
    if b is None:
        return range(a, m)
    return range(a, min(b, max(a, m)) + 1)


def _until(left, right, ev, lo, hi, a, b):
    """max_i min(ρ(ψ, s[i:]), min_{j<i} ρ(φ, s[j:])), the inner min kept as a running min."""
    pos = _positions(a, b, hi - lo + 1)
    if not len(pos):
        return -INF
    run = _min(left(ev, lo + j, hi) for j in range(pos.start))
    best = -INF
    for i in pos:
        t = _min2(right(ev, lo + i, hi), run)
        best = t if t > best else best
        run = _min2(run, left(ev, lo + i, hi))
    return best


def _suffix(name, item, best, ev, lo, hi, empty):
    """v(l) = best(item(l), v(l + 1)) on [l, hi], v = ``empty`` for l > hi, memoized per l.

    ρ(F φ, [l,u]) = max(ρ(φ, [l,u]), ρ(F φ, [l+1,u])) (G: min; fallback: max over the
    children): iterative from the nearest start already known, so all the starts
    of one segment end cost O(hi − lo) together and no recursion depth is used.
    """
    if lo > hi:
        return empty
    memo = ev.memo
    j = lo
    while j <= hi and (name, j, hi) not in memo:
        j += 1
    acc = memo[(name, j, hi)] if j <= hi else empty
    for i in range(j - 1, lo - 1, -1):
        acc = memo[(name, i, hi)] = best(item(ev, i, hi), acc)
    return acc


def _until_suffix(name, left, right, ev, lo, hi):
    """ρ(φ U ψ, [l,u]) = max(ρ(ψ, [l,u]), min(ρ(φ, [l,u]), ρ(φ U ψ, [l+1,u]))), and
    ρ(ψ, [u,u]) at l = u (φ on the last sample is never read), as :func:`_suffix`."""
    if lo > hi:
        return -INF
    memo = ev.memo
    j = lo
    while j <= hi and (name, j, hi) not in memo:
        j += 1
    if j > hi:
        j = hi
        acc = memo[(name, hi, hi)] = right(ev, hi, hi)
    else:
        acc = memo[(name, j, hi)]
    for i in range(j - 1, lo - 1, -1):
        acc = memo[(name, i, hi)] = _max2(right(ev, i, hi), _min2(left(ev, i, hi), acc))
    return acc


def _until_from(left, tail, ev, lo, hi, a):
    """ρ(φ U[a, inf] ψ) = min(min_{j<a} ρ(φ, s[j:]), ρ(φ U ψ, s[a:])) when a < m, else −∞."""
    if lo + a > hi:
        return -INF
    return _min2(_min(left(ev, lo + j, hi) for j in range(a)), tail(ev, lo + a, hi))


def _seq(first, rest, ev, lo, hi):
    """ρ(seq(T1, T2), [l,u]) = max_{i∈[l,u]} min(ρ(T1, [l,i]), ρ(T2, [i+1,u]))."""
    return _max(_min2(first(ev, lo, i), rest(ev, i + 1, hi)) for i in range(lo, hi + 1))


def _seq_fixed(first, rest, k, name, ev, lo, hi):
    """_seq when ρ(T1, [l, i]) = ρ(T1, [l, l+k−1]) for every i ≥ l + k − 1 (T1 of bounded
    horizon): those splits give min(ρ(T1, [l, l+k−1]), max_{t ≥ l+k} ρ(T2, [t, u])), the
    max a recursion over t (``name``, as :func:`_suffix`; ρ(T2, ∅) past u), so a segment
    costs O(k) and not O(u − l)."""
    best = _max(_min2(first(ev, lo, i), rest(ev, i + 1, hi))
                for i in range(lo, min(hi, lo + k - 2) + 1))
    if lo + k - 1 <= hi:
        later = _suffix(name, rest, _max2, ev, lo + k, hi, rest(ev, hi + 1, hi))
        best = _max2(best, _min2(first(ev, lo, lo + k - 1), later))
    return best


def _fallback(children, ev, lo, hi):
    """ρ(fallback(T1..Tk), [l,u]) = max_{i∈[l,u]} max_j ρ(Tj, [i,u])."""
    return _max(c(ev, i, hi) for i in range(lo, hi + 1) for c in children)


def _par(m, values):
    """The m-th largest child value."""
    return sorted(values, reverse=True)[m - 1]


def _repeat_counts(a, b, lo, hi):
    length = hi - lo + 1
    if b is None:
        return range(a, length + 1)
    return range(a, min(b, max(length, 0)) + 1)


class _Eval:
    """One evaluation: per-atom sample values and the memos of (node, segment) values.

    A value on [lo, hi] reads only samples lo..hi, so both stay valid while samples
    are appended.  Every node reads its children on segments that end where its own
    ends, except seq (its first child on [l, i], i ≤ u), repeat and timeout: those
    reads go through ``keep``, which the online monitor keeps across updates; ``memo``
    holds the rest, whose segments all end at the newest sample, and is cleared at
    each update (nothing in it can be read again once the next sample is in).
    """

    __slots__ = ("p", "memo", "keep")

    def __init__(self, p):
        self.p = p
        self.memo = {}
        self.keep = {}
'''

RUNTIME = '''

def _root(ev, lo, hi):
    """ρ(ROOT, [lo, hi]); on the deep thread when the functions nest DEPTH > SHALLOW deep."""
    return deep_if(DEPTH, ROOT, ev, lo, hi)


def _columns(trace, length, allow_out_of_bounds):
    if not isinstance(trace, Mapping):
        raise TypeError(f"a trace is a mapping of signal names to 1-D arrays, not "
                        f"{type(trace).__name__}")
    cols = {}
    for rule in RULES:
        if rule[0] not in trace:
            raise MissingSignal(f"the trace has no column for signal {rule[0]!r}; it has: "
                                f"{', '.join(map(str, trace)) or 'no columns'}",
                                "every declared signal needs a column", rule[0])
        cols[rule[0]] = column_values(trace[rule[0]], rule, allow_out_of_bounds)
    lengths = {len(c) for c in cols.values()}
    if len(lengths) > 1:
        raise ValueError("columns have unequal lengths: " +
                         ", ".join(f"{k}={len(v)}" for k, v in cols.items()))
    available = lengths.pop() if lengths else 0
    n = available if length is None else int(length)
    if cols and not 0 <= n <= available:
        raise ValueError(f"length {n} is outside the columns' length [0, {available}]")
    return {k: v[:n] for k, v in cols.items()}, n


class NanPredicateError(ValueError):
    """A predicate is NaN at a sample (LANGUAGE.md §6: an error, whatever reads it)."""

    def __init__(self, message, sample):
        super().__init__(message)
        self.sample = sample


def _nan_error(check, sample):
    return NanPredicateError(check[1] + str(sample) + check[2], sample)


def robustness(trace, length=None, allow_out_of_bounds=False):
    """ρ of the tree on the whole trace [0, n−1]; ``trace`` maps signal names to 1-D arrays,
    checked by the rules of LANGUAGE.md §7 (a SampleError names the sample and signal).
    A predicate NaN at a sample raises NanPredicateError (the earliest sample, and there
    the first predicate in NAN_CHECKS order)."""
    cols, n = _columns(trace, length, allow_out_of_bounds)
    with np.errstate(all="ignore"):
        p = [np.broadcast_to(np.asarray(v, dtype=np.float64), (n,)) for v in _atoms(cols)]
    first = None
    for check in NAN_CHECKS:
        nan = np.isnan(p[check[0]])
        if nan.any() and (first is None or int(np.argmax(nan)) < first[0]):
            first = (int(np.argmax(nan)), check)
    if first is not None:
        raise _nan_error(first[1], first[0])
    return float(_root(_Eval([v.tolist() for v in p]), 0, n - 1))


class Monitor:
    """Online: after k updates, ``value`` is ρ of the prefix σ_0 … σ_{k−1} (exactly
    ``robustness`` of it).  Samples are mappings name → number or 1-D arrays in
    ``SIGNALS`` order, checked by the rules of LANGUAGE.md §7.  Once k ≥ FREEZE (a
    bounded horizon at the root), the value cannot change and updates cost O(1)."""

    def __init__(self, allow_out_of_bounds=False):
        self.allow_out_of_bounds = allow_out_of_bounds
        self.reset()

    def reset(self):
        """Forget every sample."""
        self._p = [[] for _ in range(N_ATOMS)]
        self._ev = _Eval(self._p)
        self.length = 0
        self._value = float(_root(self._ev, 0, -1))

    @property
    def value(self):
        """ρ of the prefix seen so far (ρ on the empty trace before any sample)."""
        return self._value

    def _row(self, sample):
        vals = sample_values(sample, RULES, self.allow_out_of_bounds, self.length)
        return {name: v for name, v in zip(SIGNALS, vals) if name in USED}

    def update(self, sample):
        """Append one sample; returns ρ of the prefix so far.  A predicate NaN on the
        sample raises NanPredicateError and the sample is not taken."""
        row = self._row(sample)
        with np.errstate(all="ignore"):
            vals = [float(v) for v in _atoms(row)]
        for check in NAN_CHECKS:
            if vals[check[0]] != vals[check[0]]:
                raise _nan_error(check, self.length)
        for values, v in zip(self._p, vals):
            values.append(v)
        self.length += 1
        if FREEZE is None or self.length <= FREEZE:
            self._ev.memo.clear()
            self._value = float(_root(self._ev, 0, self.length - 1))
        return self._value
'''
