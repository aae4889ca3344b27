"""The definitional reference evaluator: LANGUAGE.md §6, transcribed line by line.

Slow on purpose and the oracle of every other backend (offline, online,
generated code, MILP).  Each rule below is one small function; the only
liberty taken is memoization on ``(node, segment)`` within one top-level call.

A trace is σ = σ_0 … σ_{n-1}; a segment [l, u] is inclusive, empty when
l > u; σ^{[l,u]} is σ_l … σ_u re-indexed from 0.  max ∅ = −∞, min ∅ = +∞.

Predicates on a trace s of length m, the expression evaluated at s_0::

    ρ(e1 > e2) = ρ(e1 >= e2) = e1 − e2        ρ(e1 < e2) = ρ(e1 <= e2) = e2 − e1
    ρ(e1 == e2) = −|e1 − e2|                  ρ(e1 != e2) = |e1 − e2|
    ρ(b) = 2b − 1                             every predicate is −∞ when m = 0
    ρ(true) = +∞, ρ(false) = −∞               on every trace, the empty one included

Formulas on s (s[i:] is the suffix from i, empty when i ≥ m)::

    ρ(not φ) = −ρ(φ)      ρ(φ and ψ) = min      ρ(φ or ψ) = max
    ρ(φ -> ψ) = max(−ρ(φ), ρ(ψ))                ρ(φ iff ψ) = min(ρ(φ -> ψ), ρ(ψ -> φ))
    ρ(X φ, s) = ρ(φ, s[1:])
    ρ(F[a,b] φ, s) = max_{i∈[a,b]} ρ(φ, s[i:])  ρ(G[a,b] φ, s) = min_{i∈[a,b]} ρ(φ, s[i:])
    ρ(φ U[a,b] ψ, s) = max_{i∈[a,b]} min(ρ(ψ, s[i:]), min_{j∈[0,i−1]} ρ(φ, s[j:]))
    unbounded (b = inf): i ranges over [a, m−1] only

Position-wise (§11; ρ(φ, s) = ρ(φ, s, 0), future operators read i + a … i + b, and
positions i ≥ m follow the same rules, predicates being −∞ there)::

    ρ(Y φ, s, i) = ρ(φ, s, i − 1) for i ≥ 1, −∞ at i = 0
    ρ(O[a,b] φ, s, i) = max_{k∈[i−b, i−a], k≥0} ρ(φ, s, k)    H: the min
    ρ(φ S[a,b] ψ, s, i) = max_{k∈[i−b, i−a], k≥0} min(ρ(ψ, s, k), min_{j∈[k+1,i]} ρ(φ, s, j))
    unbounded (b = inf): k from 0

Trees on [l, u]::

    ρ(leaf φ, [l,u]) = ρ(φ, σ^{[l,u]})
    ρ(seq(T1, T2), [l,u]) = max_{i∈[l,u]} min(ρ(T1, [l,i]), ρ(T2, [i+1,u]))
    seq(T1, ..., Tn) = seq(T1, seq(T2, ... seq(Tn-1, Tn)))
    ρ(fallback(T1..Tk), [l,u]) = max_{i∈[l,u]} max_j ρ(Tj, [i,u])
    ρ(par[M](T1..Tk), [l,u]) = the M-th largest of ρ(Tj, [l,u])
    ρ(timeout[t](T), [l,u]) = ρ(T, [l, min(u, l+t−1)])
    ρ(repeat[a,b](T), [l,u]) = max_{k∈[a,b]} ρ(T^k, [l,u]),
        T^0 = +∞ on the empty segment and −∞ otherwise, T^k = seq(T, T^{k−1}),
        for b = inf, k ranges up to u−l+1

Arithmetic follows numpy float64 semantics (division by zero gives ±inf or
NaN, no exception).  A predicate that is NaN at any sample of the trace is an
error (:class:`~tbtc.errors.EvaluationError`), checked before evaluating: the
earliest such sample, and there the first such predicate in
:func:`tbtc.eval.nan.predicates` order.  So no robustness is ever NaN.
"""
from __future__ import annotations

import functools
import math
import operator
from collections.abc import Iterable, Mapping
from typing import Callable

import numpy as np

from tbtc import ir
from tbtc.deep import deep_if
from tbtc.errors import TraceError
from tbtc.eval.expr import ARITH, FUNCS
from tbtc.eval.nan import nan_error, predicates
from tbtc.semantics import formula_children, has_past, predicate

__all__ = ["formula_robustness", "tree_robustness", "robustness"]

INF = math.inf


# --------------------------------------------------------------------- helpers
def _max(values: Iterable[float]) -> float:
    """max with max ∅ = −∞ (no value is NaN: the NaN rule is checked first)."""
    return max(values, default=-INF)


def _min(values: Iterable[float]) -> float:
    """min with min ∅ = +∞."""
    return min(values, default=INF)


class _Context:
    """One top-level evaluation: the columns, the trace length and the memo table."""

    def __init__(self, columns: Mapping[str, np.ndarray], length: int) -> None:
        self.columns = columns
        self.n = length
        self.memo: dict[tuple, float] = {}     # by id: the IR is a DAG of shared nodes

    def column(self, name: str) -> np.ndarray:
        try:
            return self.columns[name]
        except KeyError:
            raise TraceError(f"no column for signal {name!r}; the trace has: "
                             f"{', '.join(sorted(self.columns)) or 'no columns'}",
                             column=name) from None

    def formula(self, phi: ir.Formula, lo: int, hi: int) -> float:
        """ρ(φ, σ^{[lo,hi]}) = ρ(φ, σ^{[lo,hi]}, 0)."""
        return self.at(phi, lo, hi, lo)

    def at(self, phi: ir.Formula, base: int, hi: int, p: int) -> float:
        """ρ(φ, σ^{[base,hi]}, p − base); every empty sub-trace is the same trace."""
        if base > hi:
            base, hi, p = 0, -1, p - base
        key = ("f", id(phi), base, hi, p)
        if key not in self.memo:
            self.memo[key] = float(_formula(phi, self, base, hi, p))
        return self.memo[key]

    def tree(self, tree: ir.Tree, lo: int, hi: int) -> float:
        """ρ(T, [lo, hi])."""
        key = ("t", id(tree), lo, hi)
        if key not in self.memo:
            self.memo[key] = float(_tree(tree, self, lo, hi))
        return self.memo[key]


# --------------------------------------------------------------------- expressions
# the numpy meaning of each operator and function is shared with every backend
_ARITH, _FUNCS = ARITH, FUNCS


def _expr(node: ir.Expr, ctx: _Context, k: int) -> np.float64:
    """The value of an expression at sample k (memoized: an expression macro used twice
    is one shared node)."""
    key = ("e", id(node), k)
    if key not in ctx.memo:
        ctx.memo[key] = _expr_rule(node, ctx, k)
    return ctx.memo[key]  # type: ignore[return-value]


@functools.singledispatch
def _expr_rule(node: ir.Expr, ctx: _Context, k: int) -> np.float64:
    raise TypeError(f"not an expression node: {type(node).__name__}")


@_expr_rule.register
def _(node: ir.Num, ctx: _Context, k: int) -> np.float64:
    return np.float64(node.value)


@_expr_rule.register
def _(node: ir.Var, ctx: _Context, k: int) -> np.float64:
    return np.float64(ctx.column(node.name)[k])


@_expr_rule.register
def _(node: ir.Neg, ctx: _Context, k: int) -> np.float64:
    return np.negative(_expr(node.arg, ctx, k))


@_expr_rule.register
def _(node: ir.BinOp, ctx: _Context, k: int) -> np.float64:
    return _ARITH[node.op](_expr(node.left, ctx, k), _expr(node.right, ctx, k))


@_expr_rule.register
def _(node: ir.Call, ctx: _Context, k: int) -> np.float64:
    return _FUNCS[node.func](*(_expr(a, ctx, k) for a in node.args))


# --------------------------------------------------------------------- formulas
# LANGUAGE.md §11 reads formulas position-wise: ρ(φ, s, i) is φ at position i of the
# trace s = σ^{[base, hi]} (length m = hi − base + 1), and ρ(φ, s) = ρ(φ, s, 0).  Each rule
# gets s as absolute bounds and the position as the absolute p = base + i, which may lie
# past the end (p > hi, where predicates are −∞); past operators never look before base.
# Without past operators ρ(φ, s, i) = ρ(φ, s[i:]), the suffix reading of §6.
_PREDICATE: dict[ir.Cmp, Callable[[np.float64, np.float64], np.float64]] = {
    op: functools.partial(predicate, op, sub=operator.sub, absolute=np.abs, neg=operator.neg)
    for op in ir.Cmp}                     # the rule itself: tbtc.semantics.PREDICATES


@functools.singledispatch
def _formula(node: ir.Formula, ctx: _Context, base: int, hi: int, p: int) -> float:
    raise TypeError(f"not a formula node: {type(node).__name__}")


@_formula.register
def _(node: ir.BoolConst, ctx: _Context, base: int, hi: int, p: int) -> float:
    return INF if node.value else -INF


@_formula.register
def _(node: ir.BoolVar, ctx: _Context, base: int, hi: int, p: int) -> float:
    if p > hi:
        return -INF
    return float(2.0 * np.float64(ctx.column(node.name)[p]) - 1.0)


@_formula.register
def _(node: ir.Compare, ctx: _Context, base: int, hi: int, p: int) -> float:
    if p > hi:
        return -INF
    return float(_PREDICATE[node.op](_expr(node.left, ctx, p), _expr(node.right, ctx, p)))


@_formula.register
def _(node: ir.Not, ctx: _Context, base: int, hi: int, p: int) -> float:
    return -ctx.at(node.arg, base, hi, p)


@_formula.register
def _(node: ir.And, ctx: _Context, base: int, hi: int, p: int) -> float:
    return _min([ctx.at(node.left, base, hi, p), ctx.at(node.right, base, hi, p)])


@_formula.register
def _(node: ir.Or, ctx: _Context, base: int, hi: int, p: int) -> float:
    return _max([ctx.at(node.left, base, hi, p), ctx.at(node.right, base, hi, p)])


def _implies(a: float, b: float) -> float:
    """ρ(φ -> ψ) = max(−ρ(φ), ρ(ψ))."""
    return _max([-a, b])


@_formula.register
def _(node: ir.Implies, ctx: _Context, base: int, hi: int, p: int) -> float:
    return _implies(ctx.at(node.left, base, hi, p), ctx.at(node.right, base, hi, p))


@_formula.register
def _(node: ir.Iff, ctx: _Context, base: int, hi: int, p: int) -> float:
    a, b = ctx.at(node.left, base, hi, p), ctx.at(node.right, base, hi, p)
    return _min([_implies(a, b), _implies(b, a)])


@_formula.register
def _(node: ir.Next, ctx: _Context, base: int, hi: int, p: int) -> float:
    return ctx.at(node.arg, base, hi, p + 1)


def _positions(node, p: int, hi: int) -> range:
    """The positions k a future operator at p reads: [p + a, p + b], or [p + a, m − 1]
    (absolute: up to hi) when unbounded.

    Without past operators in the operand every position past the end is the empty
    suffix, so a bounded window keeps only the first of them, max(p + a, hi + 1): the
    others repeat its term in a max or min (for until, a later k only adds terms to the
    inner min, which cannot raise it).  With them, positions past the end differ.
    """
    a, b = node.lo, node.hi
    if b is None:
        return range(p + a, hi + 1)
    if any(has_past(c) for c in formula_children(node)):
        return range(p + a, p + b + 1)
    return range(p + a, min(p + b, max(p + a, hi + 1)) + 1)


@_formula.register
def _(node: ir.Eventually, ctx: _Context, base: int, hi: int, p: int) -> float:
    return _max(ctx.at(node.arg, base, hi, k) for k in _positions(node, p, hi))


@_formula.register
def _(node: ir.Always, ctx: _Context, base: int, hi: int, p: int) -> float:
    return _min(ctx.at(node.arg, base, hi, k) for k in _positions(node, p, hi))


@_formula.register
def _(node: ir.Until, ctx: _Context, base: int, hi: int, p: int) -> float:
    def term(k: int) -> float:
        left = _min(ctx.at(node.left, base, hi, j) for j in range(p, k))
        return _min([ctx.at(node.right, base, hi, k), left])

    return _max(term(k) for k in _positions(node, p, hi))


def _past(node, base: int, p: int) -> range:
    """The positions k a past operator at p reads: [p − b, p − a] with k ≥ base (the first
    position of the trace), or [base, p − a] when unbounded."""
    first = base if node.hi is None else max(base, p - node.hi)
    return range(first, p - node.lo + 1)


@_formula.register
def _(node: ir.Previous, ctx: _Context, base: int, hi: int, p: int) -> float:
    return ctx.at(node.arg, base, hi, p - 1) if p - 1 >= base else -INF


@_formula.register
def _(node: ir.Once, ctx: _Context, base: int, hi: int, p: int) -> float:
    return _max(ctx.at(node.arg, base, hi, k) for k in _past(node, base, p))


@_formula.register
def _(node: ir.Historically, ctx: _Context, base: int, hi: int, p: int) -> float:
    return _min(ctx.at(node.arg, base, hi, k) for k in _past(node, base, p))


@_formula.register
def _(node: ir.Since, ctx: _Context, base: int, hi: int, p: int) -> float:
    def term(k: int) -> float:
        left = _min(ctx.at(node.left, base, hi, j) for j in range(k + 1, p + 1))
        return _min([ctx.at(node.right, base, hi, k), left])

    return _max(term(k) for k in _past(node, base, p))


@_formula.register
def _(node: ir.Release, ctx: _Context, base: int, hi: int, p: int) -> float:
    """ρ(φ R ψ) = min over k of max(ρ(ψ) at k, max over j ∈ [p, k) of ρ(φ) at j): ψ holds
    until φ releases it, the dual of until (−ρ(not φ U not ψ) term by term)."""
    def term(k: int) -> float:
        left = _max(ctx.at(node.left, base, hi, j) for j in range(p, k))
        return _max([ctx.at(node.right, base, hi, k), left])

    return _min(term(k) for k in _positions(node, p, hi))


# --------------------------------------------------------------------- trees
@functools.singledispatch
def _tree(node: ir.Tree, ctx: _Context, lo: int, hi: int) -> float:
    raise TypeError(f"not a tree node: {type(node).__name__}")


@_tree.register
def _(node: ir.Leaf, ctx: _Context, lo: int, hi: int) -> float:
    return ctx.formula(node.formula, lo, hi)


def _seq(first: Callable[[int, int], float], rest: Callable[[int, int], float],
         lo: int, hi: int) -> float:
    """ρ(seq(T1, T2), [l,u]) = max_{i∈[l,u]} min(ρ(T1, [l,i]), ρ(T2, [i+1,u]))."""
    return _max(_min([first(lo, i), rest(i + 1, hi)]) for i in range(lo, hi + 1))


def _seq_suffix(ctx: _Context, node: ir.Sequence, start: int, lo: int, hi: int) -> float:
    """ρ(seq(T_start, ..., T_n), [lo, hi]), right-nested, memoized per suffix."""
    children = node.children
    if start == len(children) - 1:
        return ctx.tree(children[start], lo, hi)
    key = ("seq", id(node), start, lo, hi)
    if key not in ctx.memo:
        ctx.memo[key] = _seq(lambda l, u: ctx.tree(children[start], l, u),
                             lambda l, u: _seq_suffix(ctx, node, start + 1, l, u), lo, hi)
    return ctx.memo[key]


@_tree.register
def _(node: ir.Sequence, ctx: _Context, lo: int, hi: int) -> float:
    return _seq_suffix(ctx, node, 0, lo, hi)


@_tree.register
def _(node: ir.Fallback, ctx: _Context, lo: int, hi: int) -> float:
    return _max(ctx.tree(child, i, hi) for i in range(lo, hi + 1) for child in node.children)


@_tree.register
def _(node: ir.Parallel, ctx: _Context, lo: int, hi: int) -> float:
    values = [ctx.tree(child, lo, hi) for child in node.children]
    return sorted(values, reverse=True)[node.m - 1]


@_tree.register
def _(node: ir.Timeout, ctx: _Context, lo: int, hi: int) -> float:
    return ctx.tree(node.child, lo, min(hi, lo + node.t - 1))


def _power(ctx: _Context, node: ir.Repeat, k: int, lo: int, hi: int) -> float:
    """ρ(T^k, [lo, hi]): T^0 = +∞ on ∅ and −∞ otherwise; T^k = seq(T, T^{k−1})."""
    if k == 0:
        return INF if lo > hi else -INF
    key = ("pow", id(node), k, lo, hi)
    if key not in ctx.memo:
        ctx.memo[key] = _seq(lambda l, u: ctx.tree(node.child, l, u),
                             lambda l, u: _power(ctx, node, k - 1, l, u), lo, hi)
    return ctx.memo[key]


@_tree.register
def _(node: ir.Repeat, ctx: _Context, lo: int, hi: int) -> float:
    length = hi - lo + 1
    if node.hi is None:
        ks = range(node.lo, length + 1)
    else:
        # T^k needs k non-empty segments, so every k > max(length, 0) gives −∞,
        # a term that cannot change a max over a set that keeps at least one
        # term; when none is kept, the max is −∞ either way.
        ks = range(node.lo, min(node.hi, max(length, 0)) + 1)
    return _max(_power(ctx, node, k, lo, hi) for k in ks)


# --------------------------------------------------------------------- public API
def _columns(columns: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {name: np.asarray(col, dtype=np.float64) for name, col in columns.items()}


def _common_length(columns: Mapping[str, np.ndarray]) -> int:
    lengths = {name: len(col) for name, col in columns.items()}
    if len(set(lengths.values())) > 1:
        raise TraceError("columns have unequal lengths: " +
                         ", ".join(f"{k}={v}" for k, v in lengths.items()))
    return next(iter(lengths.values()), 0)


def _check_segment(lo: int, hi: int, n: int) -> None:
    if lo <= hi and (lo < 0 or hi >= n):
        raise ValueError(f"segment [{lo}, {hi}] is outside the trace [0, {n - 1}]")


def _check_nan(node: ir.Formula | ir.Tree, ctx: _Context) -> None:
    """The NaN rule, sample by sample with the predicate rule above."""
    atoms = predicates(node)
    for k in range(ctx.n):
        for atom in atoms:
            if math.isnan(_formula(atom, ctx, 0, ctx.n - 1, k)):
                raise nan_error(atom, k)


def _evaluate(node: ir.Formula | ir.Tree, cols: dict[str, np.ndarray], n: int,
              lo: int, hi: int) -> float:
    ctx = _Context(cols, n)
    with np.errstate(all="ignore"):
        _check_nan(node, ctx)
        if isinstance(node, ir.TREE_TYPES):
            return deep_if(node.depth, ctx.tree, node, lo, hi)
        return deep_if(node.depth, ctx.formula, node, lo, hi)


def formula_robustness(phi: ir.Formula, columns: Mapping[str, np.ndarray],
                       lo: int, hi: int) -> float:
    """ρ(φ, σ^{[lo,hi]}): the formula on the sub-trace σ_lo … σ_hi re-indexed from 0.

    The sub-trace is empty when lo > hi.

    >>> p = ir.Compare(ir.Cmp.GT, ir.Var("x"), ir.Num(0.0))
    >>> formula_robustness(ir.Always(0, None, p), {"x": np.array([3.0, 1.0, 2.0])}, 0, 2)
    1.0
    >>> formula_robustness(ir.Always(0, None, p), {"x": np.array([3.0])}, 1, 0)
    inf
    """
    cols = _columns(columns)
    n = _common_length(cols)
    _check_segment(lo, hi, n)
    return _evaluate(phi, cols, n, lo, hi)


def tree_robustness(tree: ir.Tree, columns: Mapping[str, np.ndarray],
                    lo: int, hi: int) -> float:
    """ρ(T, [lo, hi]): the tree on the segment [lo, hi] of σ (empty when lo > hi).

    >>> p = ir.Leaf(ir.Compare(ir.Cmp.GT, ir.Var("x"), ir.Num(0.0)))
    >>> q = ir.Leaf(ir.Compare(ir.Cmp.LT, ir.Var("x"), ir.Num(0.0)))
    >>> tree_robustness(ir.Sequence((p, q)), {"x": np.array([2.0, -1.0])}, 0, 1)
    1.0
    """
    cols = _columns(columns)
    n = _common_length(cols)
    _check_segment(lo, hi, n)
    return _evaluate(tree, cols, n, lo, hi)


def robustness(node: ir.Formula | ir.Tree, columns: Mapping[str, np.ndarray],
               length: int | None = None) -> float:
    """ρ of a formula or tree on the whole trace, i.e. on the segment [0, n−1].

    ``length`` is n; by default the common length of the columns (0 if there
    are none, e.g. for a spec whose formulas use only ``true``/``false``).

    >>> robustness(ir.Eventually(0, None, ir.BoolVar("b")), {"b": np.array([0.0, 1.0])})
    1.0
    """
    cols = _columns(columns)
    available = _common_length(cols)
    n = available if length is None else length
    if cols and n > available:
        raise TraceError(f"length {n} exceeds the columns' length {available}")
    return _evaluate(node, cols, n, 0, n - 1)
