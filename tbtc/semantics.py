"""What each operator means, written once: every backend reads this table.

LANGUAGE.md §6 defines robustness by one rule per operator.  The parts of those
rules that do not depend on how a backend computes (vectors, a stream, a MILP,
generated code) live here, keyed by IR type:

* ρ(e1 ~ e2), the value of a comparison, as a combination of a difference, an
  absolute value and a sign (:data:`PREDICATES`); :func:`predicate` applies it
  in any algebra — numbers, numpy vectors, IR expressions, source text;
* per formula operator (:data:`FORMULAS`): how it combines its operands
  (:class:`Combine`), its value on the empty trace ρ(φ, ε) from theirs (what
  every position past the end of a trace contributes, for a formula without
  past operators; with them, the value at the first position of the empty trace), its horizon H(φ) — how
  many samples past the first it may read, ``math.inf`` when unbounded — and its
  dual under negation, used by negation normal form (:mod:`tbtc.passes`); an
  operator defined by others (release) has its ``definition``, which
  :func:`tbtc.passes.core` writes out for the backends that have no rule of their own;
* per tree operator (:data:`TREES`): its value on an empty segment from its
  children's (what ``seq``'s last child and the segment ends of §6 read).

>>> from tbtc import ir
>>> p = ir.Compare(ir.Cmp.GT, ir.Var("x"), ir.Num(1.0))
>>> horizon(ir.Eventually(0, 3, ir.Next(p))), empty_robustness(ir.Always(0, None, p))
(4, inf)
>>> predicate(ir.Cmp.EQ, 3.0, 5.0, sub=lambda a, b: a - b, absolute=abs, neg=lambda v: -v)
-2.0
"""
from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

from tbtc import ir
from tbtc.dag import node_fact
from tbtc.errors import Diagnostic, TbtCheckError

__all__ = ["Predicate", "PREDICATES", "predicate", "Combine", "IDENTITY", "FormulaRule",
           "FORMULAS", "DUAL", "TREES", "has_past", "past_reach", "read_reach",
           "tree_has_past", "empty_robustness", "horizon", "formula_children",
           "tree_empty", "tree_children"]

INF = math.inf
V = TypeVar("V")


# --------------------------------------------------------------------- predicates
@dataclass(frozen=True)
class Predicate:
    """ρ(a ~ b) = sign · f(d), d = a − b (b − a when ``swap``), f = |·| when ``absolute``."""

    swap: bool
    absolute: bool
    negative: bool


PREDICATES: dict[ir.Cmp, Predicate] = {
    ir.Cmp.GT: Predicate(swap=False, absolute=False, negative=False),     # a − b
    ir.Cmp.GE: Predicate(swap=False, absolute=False, negative=False),     # a − b
    ir.Cmp.LT: Predicate(swap=True, absolute=False, negative=False),      # b − a
    ir.Cmp.LE: Predicate(swap=True, absolute=False, negative=False),      # b − a
    ir.Cmp.EQ: Predicate(swap=False, absolute=True, negative=True),       # −|a − b|
    ir.Cmp.NE: Predicate(swap=False, absolute=True, negative=False),      # |a − b|
}


def predicate(op: ir.Cmp, a: V, b: V, *, sub: Callable[[V, V], V], absolute: Callable[[V], V],
              neg: Callable[[V], V]) -> V:
    """ρ(a ~ b) in the algebra given by ``sub``, ``absolute`` and ``neg``."""
    rule = PREDICATES[op]
    d = sub(b, a) if rule.swap else sub(a, b)
    if rule.absolute:
        d = absolute(d)
    return neg(d) if rule.negative else d


# --------------------------------------------------------------------- formula operators
class Combine(enum.Enum):
    """How an operator combines the values it reads."""

    LEAF = "leaf"        # reads the trace (an atom, a constant)
    NEGATE = "negate"    # −ρ
    MIN = "min"          # and, G: the least
    MAX = "max"          # or, F: the greatest
    SHIFT = "shift"      # X: the operand one sample later
    UNTIL = "until"      # max over i of min(ψ at i, φ before i)
    PREVIOUS = "previous"  # Y: the operand one sample earlier (−∞ at the first)
    SINCE = "since"      # max over past k of min(ψ at k, φ after k up to now)
    DERIVED = "derived"  # implies, iff, release: written with the others (nnf removes them)


IDENTITY: dict[Combine, float] = {Combine.MIN: INF, Combine.MAX: -INF}
"""The value of min ∅ and max ∅: a window with no position left."""


@dataclass(frozen=True)
class FormulaRule:
    """One row of :data:`FORMULAS`; ``empty`` and ``horizon`` get the node and its
    children's values (in :func:`formula_children` order); ``definition``, when
    set, is the node written with other operators (the same ρ on every trace)."""

    combine: Combine
    empty: Callable[[ir.Formula, tuple[float, ...]], float]
    horizon: Callable[[ir.Formula, tuple[float, ...]], float]
    definition: Callable[[ir.Formula], ir.Formula] | None = None


def _window(phi, h: tuple[float, ...]) -> float:
    return INF if phi.hi is None else phi.hi + max(h)


def _past_empty(phi, e: tuple[float, ...], none: float, now: float) -> float:
    """A past window on the empty trace, at its first position: it holds position 0 (whose
    value is ``now``) when it starts at lag 0, else no position at all (``none``)."""
    return now if phi.lo == 0 else none


def _until_empty(phi: ir.Until, e: tuple[float, float]) -> float:
    left, right = e
    if phi.hi is None:
        return -INF
    return right if phi.lo == 0 else min(right, left)


def _release_empty(phi: ir.Release, e: tuple[float, float]) -> float:
    return -_until_empty(phi, (-e[0], -e[1]))


def _release(phi: ir.Release) -> ir.Formula:
    """φ R[a,b] ψ = not (not φ U[a,b] not ψ)."""
    return ir.Not(ir.Until(phi.lo, phi.hi, ir.Not(phi.left, phi.span),
                           ir.Not(phi.right, phi.span), phi.span), phi.span)


_LEAF_H = (lambda phi, h: 0)
FORMULAS: dict[type, FormulaRule] = {
    ir.BoolConst: FormulaRule(Combine.LEAF, lambda phi, e: INF if phi.value else -INF, _LEAF_H),
    ir.BoolVar: FormulaRule(Combine.LEAF, lambda phi, e: -INF, _LEAF_H),
    ir.Compare: FormulaRule(Combine.LEAF, lambda phi, e: -INF, _LEAF_H),
    ir.Not: FormulaRule(Combine.NEGATE, lambda phi, e: -e[0], lambda phi, h: h[0]),
    ir.And: FormulaRule(Combine.MIN, lambda phi, e: min(e), lambda phi, h: max(h)),
    ir.Or: FormulaRule(Combine.MAX, lambda phi, e: max(e), lambda phi, h: max(h)),
    ir.Implies: FormulaRule(Combine.DERIVED, lambda phi, e: max(-e[0], e[1]),
                            lambda phi, h: max(h)),
    ir.Iff: FormulaRule(Combine.DERIVED, lambda phi, e: min(max(-e[0], e[1]), max(-e[1], e[0])),
                        lambda phi, h: max(h)),
    ir.Next: FormulaRule(Combine.SHIFT, lambda phi, e: e[0], lambda phi, h: 1 + h[0]),
    # i ∈ [a, −1] on the empty trace: max ∅ = −∞, min ∅ = +∞ when unbounded
    ir.Eventually: FormulaRule(Combine.MAX, lambda phi, e: -INF if phi.hi is None else e[0],
                               _window),
    ir.Always: FormulaRule(Combine.MIN, lambda phi, e: INF if phi.hi is None else e[0], _window),
    ir.Until: FormulaRule(Combine.UNTIL, _until_empty, _window),
    ir.Release: FormulaRule(Combine.DERIVED, _release_empty, _window, _release),
    # past operators read no position after the current one: the horizon is the operands'
    ir.Previous: FormulaRule(Combine.PREVIOUS, lambda phi, e: -INF, lambda phi, h: h[0]),
    ir.Once: FormulaRule(Combine.MAX, lambda phi, e: _past_empty(phi, e, -INF, e[0]),
                         lambda phi, h: h[0]),
    ir.Historically: FormulaRule(Combine.MIN, lambda phi, e: _past_empty(phi, e, INF, e[0]),
                                 lambda phi, h: h[0]),
    ir.Since: FormulaRule(Combine.SINCE, lambda phi, e: _past_empty(phi, e, -INF, e[1]),
                          lambda phi, h: max(h)),
}

DUAL: dict[type, type] = {ir.And: ir.Or, ir.Or: ir.And, ir.Eventually: ir.Always,
                          ir.Always: ir.Eventually, ir.Until: ir.Release, ir.Release: ir.Until,
                          ir.Once: ir.Historically, ir.Historically: ir.Once}
"""The operator that ``not`` turns each into (same operands negated, same interval).
``X`` needs none (the position after the end exists); ``Y`` and ``S`` have none in
the language (no past release) (``not Y φ`` is +∞ at the first position, ``Y not φ`` −∞), so negation
normal form keeps ``not`` above them."""


@node_fact
def has_past(phi: ir.Formula) -> bool:
    """Whether φ has a past-time operator (LANGUAGE.md §11) anywhere inside.

    Without one, ρ(φ, s, i) = ρ(φ, s[i:]): a position is the start of a suffix, every
    position past the end holds ρ(φ, ε), and backends may read suffixes instead of positions.
    """
    return isinstance(phi, ir.PAST_TYPES) or any(has_past(c) for c in formula_children(phi))


@node_fact
def past_reach(phi: ir.Formula) -> int:
    """A bound on how many positions past the end φ's value may still change: from position
    m + past_reach(φ) on, it is the same at every position (a grid padded by that many rows
    past every end reads the rest as its last row).

    0 for atoms; the operands' max for connectives and future operators (they read forward
    into the constant part); + 1 for Y; + b for a bounded past window [a, b]; + a (+ 1 for
    since) for an unbounded one, whose running max/min is constant once its operand is.
    """
    kids = tuple(past_reach(c) for c in formula_children(phi))
    base = max(kids, default=0)
    match phi:
        case ir.Previous():
            return base + 1
        case ir.Once() | ir.Historically() | ir.Since():
            extra = phi.lo if phi.hi is None else phi.hi
            return base + extra + (1 if isinstance(phi, ir.Since) and phi.hi is None else 0)
    return base


@node_fact
def read_reach(phi: ir.Formula) -> int:
    """A bound on how far past max(i, m − 1) evaluating φ at position i reads: a bounded
    future window adds its upper bound, X adds 1, an unbounded future window stops at the
    last sample (m − 1) and past operators read backwards, so they add nothing.

    With :func:`past_reach`, a grid needs min(past_reach, read_reach) rows past its last
    sample: either the rest is constant, or nothing reads it.  That keeps a huge past
    bound (``H[0, 10¹⁸]``) as cheap as a huge future one.
    """
    kids = tuple(read_reach(c) for c in formula_children(phi))
    base = max(kids, default=0)
    match phi:
        case ir.Next():
            return base + 1
        case ir.Eventually() | ir.Always() | ir.Until() | ir.Release():
            return base + (0 if phi.hi is None else phi.hi)
    return base


_UNARY = (ir.Not, ir.Next, ir.Eventually, ir.Always, ir.Previous, ir.Once, ir.Historically)
_BINARY = (ir.And, ir.Or, ir.Implies, ir.Iff, ir.Until, ir.Release, ir.Since)
# a dict by exact type, not a match over 14 class patterns: walks of 10^5-node specs call it
# per node, several times
_CHILDREN: dict[type, Callable[[ir.Formula], tuple[ir.Formula, ...]]] = {
    **{t: (lambda phi: (phi.arg,)) for t in _UNARY},
    **{t: (lambda phi: (phi.left, phi.right)) for t in _BINARY}}


def formula_children(phi: ir.Formula) -> tuple[ir.Formula, ...]:
    """The formula operands of φ (an atom has none: its expressions are not formulas)."""
    kids = _CHILDREN.get(type(phi))
    return () if kids is None else kids(phi)


def _rule(phi: ir.Formula) -> FormulaRule:
    rule = FORMULAS.get(type(phi))
    if rule is None:
        raise TypeError(f"not a formula node: {type(phi).__name__}")
    return rule


@node_fact          # a DAG: each shared node once (tbtc.dag)
def empty_robustness(phi: ir.Formula) -> float:
    """ρ(φ, ε): the value on the empty trace (and, without past operators, at every
    position past the end).  With one, the value depends on the position (``Y true`` is
    −∞ at 0 and +∞ after), so it is read position by position, as §11 states."""
    if has_past(phi):
        return _empty_at(phi, 0, {})
    return _rule(phi).empty(phi, tuple(empty_robustness(c) for c in formula_children(phi)))


def _empty_at(phi: ir.Formula, i: int, memo: dict) -> float:
    """ρ(φ, ε, i): every position is past the end; unbounded future windows stop at the
    last sample (none), bounded ones read positions past it, past ones look back to 0."""
    key = (id(phi), i)
    if key in memo:
        return memo[key]
    at = lambda c, j: _empty_at(c, j, memo)  # noqa: E731
    match phi:
        case ir.Next(arg=a):
            v = at(a, i + 1)
        case ir.Eventually() | ir.Always():
            big = isinstance(phi, ir.Eventually)
            js = () if phi.hi is None else _window(phi, i, past_reach(phi.arg))
            vals = [at(phi.arg, j) for j in js]
            v = (max(vals) if big else min(vals)) if vals else (-INF if big else INF)
        case ir.Until() | ir.Release():
            sign = 1.0 if isinstance(phi, ir.Until) else -1.0
            best, run, j = -INF, INF, i
            ks = () if phi.hi is None else \
                _window(phi, i, max(past_reach(phi.left), past_reach(phi.right)) + 2)
            for k in ks:
                for j in range(j, k):           # run = min of left over [i, k - 1]
                    run = min(run, sign * at(phi.left, j))
                j = max(j, k)
                best = max(best, min(sign * at(phi.right, k), run))
            v = sign * best
        case ir.Previous(arg=a):
            v = at(a, i - 1) if i >= 1 else -INF
        case ir.Once() | ir.Historically() | ir.Since():
            ks = range(0 if phi.hi is None else max(0, i - phi.hi), i - phi.lo + 1)
            _refuse_positions(phi, len(ks))
            if isinstance(phi, ir.Since):
                v = max((min(at(phi.right, k), min((at(phi.left, j) for j in range(k + 1, i + 1)),
                                                   default=INF)) for k in ks), default=-INF)
            elif isinstance(phi, ir.Once):
                v = max((at(phi.arg, k) for k in ks), default=-INF)
            else:
                v = min((at(phi.arg, k) for k in ks), default=INF)
        case _:
            kids = formula_children(phi)
            v = _rule(phi).empty(phi, tuple(at(c, i) for c in kids)) if kids else \
                _rule(phi).empty(phi, ())
    memo[key] = v
    return v


EMPTY_POSITIONS = 100_000
"""Positions of one window that ρ(φ, ε) may read one by one (past operators inside)."""


def _window(phi: ir.Formula, i: int, constant_from: int) -> range:
    """The positions i + lo … i + hi of a bounded future window on ε, cut where its operands
    are constant (from ``constant_from`` on, :func:`past_reach`): exact, and short."""
    end = min(i + phi.hi, max(i + phi.lo, constant_from))
    _refuse_positions(phi, end - i - phi.lo + 1)
    return range(i + phi.lo, end + 1)


def _refuse_positions(phi: ir.Formula, count: int) -> None:
    if count > EMPTY_POSITIONS:
        # limits.too_large's wording (limits imports this module, so it is not imported here)
        raise TbtCheckError([Diagnostic(
            f"spec too large: on an empty segment, a window around a past operator spans "
            f"{count:,} positions (limit {EMPTY_POSITIONS:,})", phi.span,
            "bound the past operators (Y, O, H, S) and the windows around them by the "
            "trace's length, or leave their intervals out")])


@node_fact
def horizon(phi: ir.Formula) -> float:
    """H(φ): how many samples past the first φ may read, ``math.inf`` when unbounded.

    H(atom) = 0, H(X φ) = 1 + H(φ), H(F[a,b] φ) = H(G[a,b] φ) = b + H(φ),
    H(φ U[a,b] ψ) = H(φ R[a,b] ψ) = b + max(H(φ), H(ψ)), boolean connectives take the max.
    So ρ(φ, σ^{[l,u]}) = ρ(φ, σ^{[l, n−1]}) whenever u − l ≥ H(φ): every
    position φ reads, and every window it scans, lies inside the segment.
    """
    return _rule(phi).horizon(phi, tuple(horizon(c) for c in formula_children(phi)))


# --------------------------------------------------------------------- tree operators
def _kth_largest(node: ir.Parallel, e: tuple[float, ...]) -> float:
    return sorted(e, reverse=True)[node.m - 1]


TREES: dict[type, Callable[[ir.Tree, tuple[float, ...]], float]] = {
    ir.Leaf: lambda node, e: float(empty_robustness(node.formula)),
    ir.Sequence: lambda node, e: -INF,             # max over the empty set of split points
    ir.Fallback: lambda node, e: -INF,
    ir.Parallel: _kth_largest,                      # the M-th best child
    ir.Timeout: lambda node, e: e[0],
    ir.Repeat: lambda node, e: INF if node.lo == 0 else -INF,   # only T^0 fits ∅
}
"""ρ(T, ∅) of each tree operator from its children's."""


def tree_children(node: ir.Tree) -> tuple[ir.Tree, ...]:
    """The tree operands of a tree node (a leaf has none: its formula is not a tree)."""
    match node:
        case ir.Sequence(children=k) | ir.Fallback(children=k) | ir.Parallel(children=k):
            return k
        case ir.Timeout(child=c) | ir.Repeat(child=c):
            return (c,)
    return ()


@node_fact
def tree_empty(node: ir.Tree) -> float:
    """ρ(T, ∅): the node on an empty segment (the same for every empty segment)."""
    rule = TREES.get(type(node))
    if rule is None:
        raise TypeError(f"not a tree node: {type(node).__name__}")
    return rule(node, tuple(tree_empty(c) for c in tree_children(node)))


@node_fact
def tree_has_past(node: ir.Tree) -> bool:
    """Whether a leaf of the tree has a past-time operator (:func:`has_past`)."""
    if isinstance(node, ir.Leaf):
        return has_past(node.formula)
    return any(tree_has_past(c) for c in tree_children(node))
