"""Tests of tbtc.passes: NNF preserves robustness exactly; the horizon bounds truncation."""
from __future__ import annotations

import math

import numpy as np
from budget import examples
from hypothesis import given, settings
from hypothesis import strategies as st

from tbtc import ir
from tbtc.eval.reference import formula_robustness
from tbtc.passes import horizon, is_nnf, negate, nnf
from tbtc.testing import formulas, signals, traces

_CASES = signals(max_real=2, max_int=1, max_bool=1).flatmap(
    lambda s: st.tuples(formulas(s, max_depth=3), traces(s, min_len=0, max_len=6)))


def _same(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b)) or math.isclose(a, b, abs_tol=1e-12)


@settings(max_examples=examples(180, 60), deadline=None)
@given(_CASES)
def test_nnf_preserves_robustness_on_every_segment(case):
    phi, cols = case
    n = len(next(iter(cols.values())))
    psi, neg = nnf(phi), negate(phi)
    assert is_nnf(psi) and is_nnf(neg)
    for lo in range(0, n + 1):
        for hi in range(lo - 1, n):
            want = formula_robustness(phi, cols, lo, hi)
            assert _same(formula_robustness(psi, cols, lo, hi), want)
            assert _same(formula_robustness(neg, cols, lo, hi), -want)


@settings(max_examples=examples(120, 40), deadline=None)
@given(_CASES)
def test_truncation_past_the_horizon_changes_nothing(case):
    phi, cols = case
    n = len(next(iter(cols.values())))
    h = horizon(phi)
    for lo in range(n):
        for hi in range(lo, n):
            if hi - lo >= h:
                assert _same(formula_robustness(phi, cols, lo, hi),
                             formula_robustness(phi, cols, lo, n - 1))


def test_nnf_keeps_release_and_negated_atoms():
    p = ir.Compare(ir.Cmp.EQ, ir.Var("x"), ir.Num(0.0))
    u = ir.Until(0, 2, p, ir.BoolVar("b"))
    assert nnf(ir.Not(u)) == ir.Not(u)
    assert nnf(ir.Not(ir.Not(ir.Not(ir.BoolVar("b"))))) == ir.Not(ir.BoolVar("b"))
    assert nnf(ir.Not(ir.Not(ir.Not(p)))) == ir.Not(p)
    assert nnf(ir.Implies(ir.BoolConst(True), p)) == ir.Or(ir.BoolConst(False), p)


def test_negated_predicate_differs_from_the_flipped_comparison_only_on_the_empty_trace():
    p = ir.Compare(ir.Cmp.GT, ir.Var("x"), ir.Num(0.0))
    flipped = ir.Compare(ir.Cmp.LE, ir.Var("x"), ir.Num(0.0))
    cols = {"x": np.array([1.0, -2.0])}
    for phi in (ir.Not(p), flipped):
        assert formula_robustness(phi, cols, 0, 1) == -1.0
    assert formula_robustness(ir.Always(0, 3, nnf(ir.Not(p))), cols, 0, 1) == -1.0
    assert formula_robustness(ir.Always(0, 3, flipped), cols, 0, 1) == -math.inf


def test_horizon_of_unbounded_operators_is_infinite():
    p = ir.BoolVar("b")
    assert horizon(ir.Always(0, None, p)) == math.inf
    assert horizon(ir.Until(1, 3, ir.Next(p), p)) == 4
    assert horizon(p) == 0


def test_doctests_of_the_passes():
    import doctest

    from tbtc import passes

    assert doctest.testmod(passes).failed == 0


def test_signals_of_lists_every_signal_read():
    from tbtc.passes import signals_of

    tree = ir.Sequence((ir.Leaf(ir.Until(0, None, ir.BoolVar("b"), ir.Compare(
        ir.Cmp.GT, ir.Call(ir.Func.ABS, (ir.Var("x"),)), ir.Num(1.0)))),
        ir.Timeout(2, ir.Leaf(ir.BoolConst(True)))))
    assert signals_of(tree) == {"b", "x"}
