"""Formulas with past-time operators as one-sided MILP terms, position-wise (LANGUAGE.md §11).

L(φ, base, e, q) ≤ ρ(φ, σ^{[base, e]}, q − base), attainable: φ at position q of the trace
that starts at ``base`` (a leaf's segment start) and ends at e.  A subformula without
past operators reads the suffix term of :mod:`tbtc.milp.encode_stl` at q (ρ(ψ, s, i) =
ρ(ψ, s[i:])); the others combine their operands' terms at positions by the same rows::

    and, G, H              t ≤ L_k for each operand / position          (no binaries)
    or, F, O               t ≤ L_k + M_k(1 − z_k), Σ z_k = 1             (a binary per option)
    U, S                   max over k of min(ψ at k, φ between)         (one binary per k)
    not U, not S           min over k of max(¬ψ at k, ¬φ between)
    Y φ, not Y φ           φ (¬φ) at q − 1; −∞ (+∞) at the first position

Future windows keep every position of a bounded window (positions past the end differ
once a past operator looks back from them), and unbounded ones run to e; past windows
run from max(base, q − b) (base when unbounded) to q − a.  Terms are memoized by
(φ, base, e, q), e normalised to n − 1 when q + H(φ) ≤ e (nothing past q + H is read).
"""
from __future__ import annotations

import functools
import math
from collections.abc import Mapping

import numpy as np

from tbtc import ir
from tbtc.eval.stl import position_robustness
from tbtc.passes import negate, nnf

__all__ = ["past_term", "robustness_at"]

INF = math.inf
Item = tuple[ir.Formula, int, int, int]      # (φ, base, e, q)


def robustness_at(phi: ir.Formula, columns: Mapping[str, np.ndarray], base: int, e: int,
                  q: int) -> float:
    """ρ(φ, σ^{[base, e]}, q − base) on a known trace (the values of a choice's options)."""
    return position_robustness(phi, columns, base, e, q)


def past_term(phi: ir.Formula, enc, base: int, e: int, q: int):
    """L(φ, base, e, q) for a φ with past operators (``enc`` an :class:`Encoder`)."""
    return _at(phi, enc, base, e, q)


def _neg(enc, f: ir.Formula) -> ir.Formula:
    """not f in NNF, one object per operand (so its terms are shared)."""
    key = ("not", id(f))
    got = enc._negations.get(key)
    if got is None:
        got = enc._negations[key] = (negate(f), f)
    return got[0]


def _max(enc, options: list[list[Item]], key: tuple):
    """L ≤ max over options of the min of their items; binaries per option."""
    terms = [enc.min_below([enc.term_at(*item) for item in opt]) for opt in options]
    frozen = tuple(tuple(opt) for opt in options)

    def values(columns: Mapping[str, np.ndarray]) -> np.ndarray:
        return np.array([min((robustness_at(f, columns, b, end, k) for f, b, end, k in opt),
                             default=INF) for opt in frozen])

    return enc.max_below(terms, key, values)


def _future(node, base: int, e: int, q: int) -> range:
    return range(q + node.lo, (e if node.hi is None else q + node.hi) + 1)


def _past(node, base: int, q: int) -> range:
    return range(base if node.hi is None else max(base, q - node.hi), q - node.lo + 1)


@functools.singledispatch
def _at(phi: ir.Formula, enc, base: int, e: int, q: int):
    raise TypeError(f"not a formula node in NNF: {type(phi).__name__}")


@_at.register(ir.Implies)
@_at.register(ir.Iff)
@_at.register(ir.Release)
def _(phi, enc, base: int, e: int, q: int):
    return enc.term_at(nnf(phi), base, e, q)


@_at.register
def _(phi: ir.Not, enc, base: int, e: int, q: int):
    arg = phi.arg
    match arg:
        case ir.Previous(arg=a):
            return enc.term_at(_neg(enc, a), base, e, q - 1) if q - 1 >= base else INF
        case ir.Until() | ir.Since():
            left, right = _neg(enc, arg.left), _neg(enc, arg.right)
            if isinstance(arg, ir.Until):
                spans = [(k, range(q, k)) for k in _future(arg, base, e, q)]
            else:
                spans = [(k, range(k + 1, q + 1)) for k in _past(arg, base, q)]
            return enc.min_below([
                _max(enc, [[(right, base, e, k)]] + [[(left, base, e, j)] for j in js],
                     ("not" + type(arg).__name__, id(arg), base, e, q, k))
                for k, js in spans])
    return enc.term_at(nnf(phi), base, e, q)


@_at.register
def _(phi: ir.And, enc, base: int, e: int, q: int):
    return enc.min_below([enc.term_at(phi.left, base, e, q), enc.term_at(phi.right, base, e, q)])


@_at.register
def _(phi: ir.Or, enc, base: int, e: int, q: int):
    return _max(enc, [[(phi.left, base, e, q)], [(phi.right, base, e, q)]],
                ("or@", id(phi), base, e, q))


@_at.register
def _(phi: ir.Next, enc, base: int, e: int, q: int):
    return enc.term_at(phi.arg, base, e, q + 1)


@_at.register
def _(phi: ir.Previous, enc, base: int, e: int, q: int):
    return enc.term_at(phi.arg, base, e, q - 1) if q - 1 >= base else -INF


@_at.register(ir.Eventually)
@_at.register(ir.Once)
def _(phi, enc, base: int, e: int, q: int):
    ks = _future(phi, base, e, q) if isinstance(phi, ir.Eventually) else _past(phi, base, q)
    return _max(enc, [[(phi.arg, base, e, k)] for k in ks], ("F@", id(phi), base, e, q))


@_at.register(ir.Always)
@_at.register(ir.Historically)
def _(phi, enc, base: int, e: int, q: int):
    ks = _future(phi, base, e, q) if isinstance(phi, ir.Always) else _past(phi, base, q)
    return enc.min_below([enc.term_at(phi.arg, base, e, k) for k in ks])


@_at.register
def _(phi: ir.Until, enc, base: int, e: int, q: int):
    options = [[(phi.right, base, e, k)] + [(phi.left, base, e, j) for j in range(q, k)]
               for k in _future(phi, base, e, q)]
    return _max(enc, options, ("U@", id(phi), base, e, q))


@_at.register
def _(phi: ir.Since, enc, base: int, e: int, q: int):
    options = [[(phi.right, base, e, k)] + [(phi.left, base, e, j) for j in range(k + 1, q + 1)]
               for k in _past(phi, base, q)]
    return _max(enc, options, ("S@", id(phi), base, e, q))
