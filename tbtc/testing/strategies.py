"""Hypothesis strategies for specs and traces, public so that users test with them too.

Every recursive strategy lists its simplest alternatives first, so that
hypothesis shrinks a failing example towards a small spec and a short trace.
The generated IR is checked (intervals valid, 1 ≤ M ≤ n, ...) and its
expressions are mostly affine and never produce NaN: no division, no
``sqrt``/``log``/``^`` — unless asked for with ``nan_prone=True``, which adds
those operators, so that predicates are NaN on some samples (the NaN rule of
LANGUAGE.md §6: an error naming the sample).

>>> from hypothesis import given, settings
>>> from tbtc.eval.reference import robustness
>>> @settings(max_examples=5, deadline=None)
... @given(spec_and_trace())
... def test_robustness_is_a_float(case):
...     spec, columns = case
...     assert isinstance(robustness(spec.tree("main"), columns), float)
>>> test_robustness_is_a_float()
"""
from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Iterator, Sequence

import numpy as np
from hypothesis import strategies as st

from tbtc import ir
from tbtc.api import Spec

__all__ = [
    "REAL_NAMES", "INT_NAMES", "BOOL_NAMES",
    "signals", "expressions", "formulas", "trees", "specs", "traces", "spec_and_trace",
]

REAL_NAMES = ("x", "y", "z")
INT_NAMES = ("n",)
BOOL_NAMES = ("b1", "b2")
_DEFAULT_BOUNDS = (-5.0, 5.0)


# --------------------------------------------------------------------- signals
@st.composite
def signals(draw: st.DrawFn, max_real: int = 3, max_int: int = 1, max_bool: int = 2,
            bounds: tuple[float, float] = _DEFAULT_BOUNDS) -> tuple[ir.SignalDecl, ...]:
    """A tuple of signal declarations: 1..``max_real`` real signals (x, y, z),
    up to ``max_int`` int signals (n) and up to ``max_bool`` bool signals (b1, b2).

    Real and int signals get ``bounds``; bool signals are 0/1.

    >>> from hypothesis import given, settings
    >>> @settings(max_examples=5)
    ... @given(signals())
    ... def test_first_signal_is_real(sigs):
    ...     assert sigs[0].type is ir.SigType.REAL and sigs[0].bounds == (-5.0, 5.0)
    >>> test_first_signal_is_real()
    """
    lo, hi = bounds

    def pick(pool: Sequence[str], low: int, high: int) -> list[str]:
        chosen = draw(st.lists(st.sampled_from(pool[:high]), min_size=low,
                               max_size=min(high, len(pool)), unique=True))
        return sorted(chosen, key=pool.index)

    real = [ir.SignalDecl(n, ir.SigType.REAL, lo, hi) for n in pick(REAL_NAMES, 1, max_real)]
    ints = [ir.SignalDecl(n, ir.SigType.INT, lo, hi) for n in pick(INT_NAMES, 0, max_int)] \
        if max_int > 0 else []
    bools = [ir.SignalDecl(n, ir.SigType.BOOL) for n in pick(BOOL_NAMES, 0, max_bool)] \
        if max_bool > 0 else []
    return tuple(real + ints + bools)


_signal_decls = signals  # the parameter ``signals`` of the strategies below shadows it


def _numeric(signals: Sequence[ir.SignalDecl]) -> list[str]:
    return [s.name for s in signals if s.type is not ir.SigType.BOOL]


def _boolean(signals: Sequence[ir.SignalDecl]) -> list[str]:
    return [s.name for s in signals if s.type is ir.SigType.BOOL]


# --------------------------------------------------------------------- expressions
_CONSTANTS = st.integers(-6, 6).map(lambda k: ir.Num(k / 2))


def _negate(e: ir.Expr) -> ir.Expr:
    """``-e`` as the checker builds it: a negated literal is folded into the number."""
    return ir.Num(-e.value) if isinstance(e, ir.Num) else ir.Neg(e)


def expressions(signals: Sequence[ir.SignalDecl], max_leaves: int = 4,
                nan_prone: bool = False) -> st.SearchStrategy[ir.Expr]:
    """Mostly affine expressions over the real and int signals of ``signals``.

    Leaves are numbers (integers and halves in [-3, 3]) and signals; the
    operators are unary minus, ``+``, ``-``, ``number * e``, ``abs``, ``min``
    and ``max``.  Nothing here can produce NaN or ±inf on finite inputs.  With
    ``nan_prone=True`` also ``sqrt``, ``log``, ``/`` and ``^`` (by 0.5, 2, -1 or an
    expression), which give NaN (and ±inf) on some samples.
    """
    names = _numeric(signals)
    leaves = st.one_of(st.sampled_from(names).map(ir.Var), _CONSTANTS) if names else _CONSTANTS

    def extend(sub: st.SearchStrategy[ir.Expr]) -> st.SearchStrategy[ir.Expr]:
        options = [
            sub.map(_negate),
            st.builds(ir.BinOp, st.sampled_from([ir.ArithOp.ADD, ir.ArithOp.SUB]), sub, sub),
            st.builds(ir.BinOp, st.just(ir.ArithOp.MUL), _CONSTANTS, sub),
            st.builds(lambda e: ir.Call(ir.Func.ABS, (e,)), sub),
            st.builds(lambda f, a, b: ir.Call(f, (a, b)),
                      st.sampled_from([ir.Func.MIN, ir.Func.MAX]), sub, sub),
        ]
        if nan_prone:
            options += [
                st.builds(lambda f, e: ir.Call(f, (e,)),
                          st.sampled_from([ir.Func.SQRT, ir.Func.LOG]), sub),
                st.builds(ir.BinOp, st.just(ir.ArithOp.DIV), sub, sub),
                st.builds(ir.BinOp, st.just(ir.ArithOp.POW), sub,
                          st.one_of(st.sampled_from([0.5, 2.0, -1.0]).map(ir.Num), sub)),
            ]
        return st.one_of(*options)

    return st.recursive(leaves, extend, max_leaves=max_leaves)


# --------------------------------------------------------------------- formulas
def _intervals() -> st.SearchStrategy[tuple[int, int | None]]:
    """``(0, None)`` (no interval) first, then [lo, hi], lo ∈ 0..3, hi ∈ lo..lo+3 or inf."""
    bounded = st.integers(0, 3).flatmap(
        lambda lo: st.tuples(st.just(lo), st.one_of(st.integers(lo, lo + 3), st.none())))
    return st.one_of(st.just((0, None)), bounded)


def _atoms(signals: Sequence[ir.SignalDecl],
           nan_prone: bool = False) -> st.SearchStrategy[ir.Formula]:
    simple = st.builds(ir.Compare, st.sampled_from(list(ir.Cmp)),
                       st.sampled_from(_numeric(signals)).map(ir.Var) if _numeric(signals)
                       else _CONSTANTS, _CONSTANTS)
    general = st.builds(ir.Compare, st.sampled_from(list(ir.Cmp)),
                        expressions(signals, nan_prone=nan_prone),
                        expressions(signals, nan_prone=nan_prone))
    options = [simple, st.builds(ir.BoolConst, st.booleans())]
    if _boolean(signals):
        options.insert(1, st.sampled_from(_boolean(signals)).map(ir.BoolVar))
    return st.one_of(*options, general)


def formulas(signals: Sequence[ir.SignalDecl], max_depth: int = 3,
             nan_prone: bool = False, past: bool = False) -> st.SearchStrategy[ir.Formula]:
    """STL formulas over ``signals`` of operator depth at most ``max_depth``.

    Atoms: comparisons (every operator), bool signals, ``true``/``false``.
    Operators: not, and, or, implies, iff, X, F and G (with and without an
    interval), until and release (with and without an interval); with ``past=True`` also the
    past-time Y, O and H (with and without an interval) and since.  ``nan_prone``: see
    :func:`expressions`.
    """
    atoms = _atoms(signals, nan_prone)
    level: st.SearchStrategy[ir.Formula] = atoms
    for _ in range(max_depth):
        sub = level
        binary = st.sampled_from([ir.And, ir.Or, ir.Implies, ir.Iff])
        window = st.sampled_from([ir.Eventually, ir.Always])
        compound = st.one_of(
            st.builds(ir.Not, sub),
            st.builds(lambda op, a, b: op(a, b), binary, sub, sub),
            st.builds(ir.Next, sub),
            st.builds(lambda op, iv, a: op(iv[0], iv[1], a), window, _intervals(), sub),
            st.builds(lambda iv, a, b: ir.Until(iv[0], iv[1], a, b), _intervals(), sub, sub),
            st.builds(lambda iv, a, b: ir.Release(iv[0], iv[1], a, b), _intervals(), sub, sub),
        )
        if past:
            compound = st.one_of(
                compound,
                st.builds(ir.Previous, sub),
                st.builds(lambda op, iv, a: op(iv[0], iv[1], a),
                          st.sampled_from([ir.Once, ir.Historically]), _intervals(), sub),
                st.builds(lambda iv, a, b: ir.Since(iv[0], iv[1], a, b), _intervals(), sub, sub))
        level = st.one_of(atoms, compound)
    return level


# --------------------------------------------------------------------- trees
def _children(sub: st.SearchStrategy[ir.Tree], low: int, high: int):
    return st.lists(sub, min_size=low, max_size=high).map(tuple)


def _parallel(sub: st.SearchStrategy[ir.Tree]) -> st.SearchStrategy[ir.Parallel]:
    return _children(sub, 1, 3).flatmap(
        lambda kids: st.integers(1, len(kids)).map(lambda m: ir.Parallel(m, kids)))


def _repeat(sub: st.SearchStrategy[ir.Tree]) -> st.SearchStrategy[ir.Repeat]:
    counts = st.integers(0, 2).flatmap(
        lambda lo: st.tuples(st.just(lo), st.one_of(st.integers(lo, lo + 2), st.none())))
    return st.builds(lambda c, t: ir.Repeat(c[0], c[1], t), counts, sub)


def _unlabelled_trees(signals: Sequence[ir.SignalDecl], max_depth: int,
                      formula_depth: int, nan_prone: bool = False,
                      past: bool = False) -> st.SearchStrategy[ir.Tree]:
    leaves = st.builds(ir.Leaf, formulas(signals, formula_depth, nan_prone, past))
    level: st.SearchStrategy[ir.Tree] = leaves
    for _ in range(max_depth):
        sub = level
        compound = st.one_of(
            st.builds(ir.Sequence, _children(sub, 2, 3)),
            st.builds(ir.Fallback, _children(sub, 1, 3)),
            _parallel(sub),
            st.builds(ir.Timeout, st.integers(1, 4), sub),
            _repeat(sub),
        )
        level = st.one_of(leaves, compound)
    return level


def _subtrees(tree: ir.Tree) -> tuple[ir.Tree, ...]:
    match tree:
        case ir.Leaf():
            return ()
        case ir.Sequence(children=kids) | ir.Fallback(children=kids) | ir.Parallel(children=kids):
            return kids
        case ir.Timeout(child=kid) | ir.Repeat(child=kid):
            return (kid,)
    raise TypeError(f"not a tree node: {type(tree).__name__}")


def _size(tree: ir.Tree) -> int:
    return 1 + sum(_size(t) for t in _subtrees(tree))


def _relabel(tree: ir.Tree, flags: Iterator[bool], names: Iterator[str]) -> ir.Tree:
    """The tree with ``label`` set (pre-order) on the nodes whose flag is true."""
    label = next(names) if next(flags) else None
    match tree:
        case ir.Leaf():
            return dataclasses.replace(tree, label=label)
        case ir.Sequence() | ir.Fallback() | ir.Parallel():
            kids = tuple(_relabel(t, flags, names) for t in tree.children)
            return dataclasses.replace(tree, children=kids, label=label)
        case ir.Timeout() | ir.Repeat():
            return dataclasses.replace(tree, child=_relabel(tree.child, flags, names),
                                       label=label)
    raise TypeError(f"not a tree node: {type(tree).__name__}")


@st.composite
def _labelled(draw: st.DrawFn, trees_: st.SearchStrategy[tuple[ir.Tree, ...]],
              ) -> tuple[ir.Tree, ...]:
    """Trees whose nodes get labels n0, n1, ... (unique across all of them) at random."""
    names = (f"n{k}" for k in itertools.count())
    out = []
    for tree in draw(trees_):
        flags = draw(st.lists(st.booleans(), min_size=_size(tree), max_size=_size(tree)))
        out.append(_relabel(tree, iter(flags), names))
    return tuple(out)


def trees(signals: Sequence[ir.SignalDecl], max_depth: int = 4, formula_depth: int = 2,
          labels: bool = False, nan_prone: bool = False,
          past: bool = False) -> st.SearchStrategy[ir.Tree]:
    """Behaviour trees over ``signals`` of tree depth at most ``max_depth``.

    Leaves hold :func:`formulas` of depth ``formula_depth``.  Operators:
    seq (2–3 children), fallback (1–3), par[M] (1 ≤ M ≤ n ≤ 3), timeout[t]
    (t ∈ 1..4) and repeat[a, b] (a ∈ 0..2, b ∈ a..a+2 or inf).  With
    ``labels=True`` some nodes are labelled ``n0``, ``n1``, ... (unique);
    ``nan_prone``: see :func:`expressions`; ``past``: see :func:`formulas`.
    """
    plain = _unlabelled_trees(signals, max_depth, formula_depth, nan_prone, past)
    if not labels:
        return plain
    return _labelled(plain.map(lambda t: (t,))).map(lambda ts: ts[0])


@st.composite
def specs(draw: st.DrawFn, signals: Sequence[ir.SignalDecl] | None = None, max_depth: int = 4,
          max_trees: int = 2, labels: bool = False, formula_depth: int = 2,
          nan_prone: bool = False, past: bool = False) -> Spec:
    """A checked :class:`tbtc.Spec` with 1..``max_trees`` trees, the first called ``main``.

    ``signals`` defaults to a draw from :func:`signals`.  Labels, when asked for,
    are unique within the spec; ``nan_prone``: see :func:`expressions`; ``past``: see
    :func:`formulas`.
    """
    decls = tuple(signals) if signals is not None else draw(_signal_decls())
    plain = st.lists(_unlabelled_trees(decls, max_depth, formula_depth, nan_prone, past),
                     min_size=1,
                     max_size=max_trees).map(tuple)
    tree_list = draw(_labelled(plain) if labels else plain)
    names = ["main"] + [f"t{k}" for k in range(1, len(tree_list))]
    return Spec(decls, tuple(ir.TreeDecl(n, t) for n, t in zip(names, tree_list)))


# --------------------------------------------------------------------- traces
def _values(decl: ir.SignalDecl) -> st.SearchStrategy[float]:
    """Samples inside the bounds: integers mostly, a few halves, so that ties happen."""
    if decl.type is ir.SigType.BOOL:
        return st.sampled_from([0.0, 1.0])
    lo, hi = decl.bounds or _DEFAULT_BOUNDS
    ints = st.integers(math.ceil(lo), math.floor(hi)).map(float) \
        if math.ceil(lo) <= math.floor(hi) else st.floats(lo, hi)
    if decl.type is ir.SigType.INT:
        return ints
    halves = st.integers(math.ceil(2 * lo), math.floor(2 * hi)).map(lambda k: k / 2) \
        if math.ceil(2 * lo) <= math.floor(2 * hi) else st.floats(lo, hi)
    return st.one_of(ints, ints, halves)


@st.composite
def traces(draw: st.DrawFn, signals: Sequence[ir.SignalDecl], min_len: int = 1,
           max_len: int = 12) -> dict[str, np.ndarray]:
    """A trace: ``{name: float64 column}``, one column per signal, all of one drawn length.

    The length is in [``min_len``, ``max_len``] (pass ``min_len=0`` for the empty
    trace) and is ``len`` of any column; values respect the declared bounds
    (bool: 0.0/1.0; int: integers; real: integers and halves).
    """
    length = draw(st.integers(min_len, max_len))
    return {d.name: np.array(draw(st.lists(_values(d), min_size=length, max_size=length)),
                             dtype=np.float64)
            for d in signals}


@st.composite
def spec_and_trace(draw: st.DrawFn, max_depth: int = 4, min_len: int = 0, max_len: int = 12,
                   max_trees: int = 1, labels: bool = False, nan_prone: bool = False,
                   past: bool = False) -> tuple[ir.Spec, dict[str, np.ndarray]]:
    """``(spec, columns)``: a drawn spec and a trace of its signals, ``min_len..max_len`` long
    (``nan_prone``: see :func:`expressions`; ``past``: see :func:`formulas`)."""
    decls = draw(_signal_decls())
    spec = draw(specs(decls, max_depth=max_depth, max_trees=max_trees, labels=labels,
                      nan_prone=nan_prone, past=past))
    return spec, draw(traces(decls, min_len=min_len, max_len=max_len))
