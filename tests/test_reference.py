"""Hand-computed values for every rule of LANGUAGE.md §6 in tbtc.eval.reference."""
from __future__ import annotations

import math

import numpy as np
import pytest

from tbtc import ir
from tbtc.errors import EvaluationError, TraceError
from tbtc.eval.offline import evaluate
from tbtc.eval.reference import formula_robustness, robustness, tree_robustness

INF = math.inf
x, y = ir.Var("x"), ir.Var("y")


def num(v: float) -> ir.Num:
    return ir.Num(float(v))


def gt(e: ir.Expr, v: float) -> ir.Compare:
    return ir.Compare(ir.Cmp.GT, e, num(v))


def lt(e: ir.Expr, v: float) -> ir.Compare:
    return ir.Compare(ir.Cmp.LT, e, num(v))


def cols(**kw: list[float]) -> dict[str, np.ndarray]:
    return {k: np.asarray(v, dtype=float) for k, v in kw.items()}


P = gt(x, 0)          # x > 0, robustness x
Q = lt(x, 0)          # x < 0, robustness -x
TRUE, FALSE = ir.BoolConst(True), ir.BoolConst(False)
EMPTY = cols(x=[], b=[])


# --------------------------------------------------------------------- predicates
@pytest.mark.parametrize("op, expected", [
    (ir.Cmp.GT, 2.0), (ir.Cmp.GE, 2.0), (ir.Cmp.LT, -2.0), (ir.Cmp.LE, -2.0),
    (ir.Cmp.EQ, -2.0), (ir.Cmp.NE, 2.0),
])
def test_comparison_values(op: ir.Cmp, expected: float) -> None:
    assert robustness(ir.Compare(op, x, num(1)), cols(x=[3.0, -7.0])) == expected


def test_equality_is_zero_on_a_tie() -> None:
    assert robustness(ir.Compare(ir.Cmp.EQ, x, num(3)), cols(x=[3.0])) == 0.0


@pytest.mark.parametrize("b, expected", [(1.0, 1.0), (0.0, -1.0)])
def test_bool_var_is_two_b_minus_one(b: float, expected: float) -> None:
    assert robustness(ir.BoolVar("b"), cols(b=[b])) == expected


@pytest.mark.parametrize("phi", [P, ir.Compare(ir.Cmp.EQ, x, x), ir.BoolVar("b")])
def test_every_predicate_is_minus_inf_on_the_empty_trace(phi: ir.Formula) -> None:
    assert robustness(phi, EMPTY) == -INF


def test_bool_constants_on_every_trace_including_empty() -> None:
    for trace in (EMPTY, cols(x=[1.0, 2.0])):
        assert robustness(TRUE, trace) == INF
        assert robustness(FALSE, trace) == -INF
        assert robustness(ir.Not(FALSE), trace) == INF


def test_expressions_use_float64_semantics() -> None:
    c = cols(x=[3.0], y=[4.0])
    hyp = ir.Call(ir.Func.HYPOT, (x, y))
    assert robustness(gt(hyp, 0), c) == 5.0
    assert robustness(gt(ir.Call(ir.Func.MIN, (x, y, num(-1))), 0), c) == -1.0
    assert robustness(gt(ir.Call(ir.Func.MAX, (x, y)), 0), c) == 4.0
    assert robustness(gt(ir.Call(ir.Func.ABS, (ir.Neg(x),)), 0), c) == 3.0
    assert robustness(gt(ir.BinOp(ir.ArithOp.POW, x, num(2)), 0), c) == 9.0
    assert robustness(gt(ir.BinOp(ir.ArithOp.SUB, x, ir.BinOp(ir.ArithOp.MUL, y, num(2))), 0),
                      c) == -5.0
    assert robustness(gt(ir.Call(ir.Func.DEG, (ir.Call(ir.Func.ATAN2, (num(1), num(1))),)), 0),
                      c) == pytest.approx(45.0)
    assert robustness(gt(ir.BinOp(ir.ArithOp.DIV, x, num(0)), 0), c) == INF
    with pytest.raises(EvaluationError, match="sample 0: predicate `0 / 0 > 0` is NaN"):
        robustness(gt(ir.BinOp(ir.ArithOp.DIV, num(0), num(0)), 0), c)
    with pytest.raises(EvaluationError, match="sqrt of a negative number"):
        robustness(gt(ir.Call(ir.Func.SQRT, (num(-1),)), 0), c)


def test_a_predicate_nan_at_any_sample_is_an_error_even_where_no_window_reads() -> None:
    root = gt(ir.Call(ir.Func.SQRT, (x,)), 0)
    log = gt(ir.Call(ir.Func.LOG, (y,)), 0)
    c = cols(x=[1.0, 4.0, -1.0], y=[1.0, -1.0, 1.0])
    with pytest.raises(EvaluationError) as err:          # G[0, 0] reads sample 0 only
        robustness(ir.Always(0, 0, ir.And(root, log)), c)
    assert (err.value.sample, err.value.predicate) == (1, "log(y) > 0")
    c = cols(x=[1.0, -1.0], y=[1.0, -1.0])               # both at 1: the first in order
    with pytest.raises(EvaluationError) as err:
        tree_robustness(ir.Sequence((ir.Leaf(log), ir.Leaf(root))), c, 0, 0)
    assert (err.value.sample, err.value.predicate) == (1, "log(y) > 0")
    assert robustness(gt(ir.Call(ir.Func.LOG, (num(0),)), 0), c) == -INF   # ±inf is a value


# --------------------------------------------------------------------- boolean operators
def test_not_and_or() -> None:
    c = cols(x=[2.0], y=[-5.0])
    assert robustness(ir.Not(P), c) == -2.0
    assert robustness(ir.And(P, gt(y, 0)), c) == -5.0
    assert robustness(ir.Or(P, gt(y, 0)), c) == 2.0


def test_implies_is_max_of_negated_left_and_right() -> None:
    c = cols(x=[2.0], y=[-5.0])
    assert robustness(ir.Implies(P, gt(y, 0)), c) == -2.0      # max(-2, -5)
    assert robustness(ir.Implies(gt(y, 0), P), c) == 5.0       # max(5, 2)
    assert robustness(ir.Implies(FALSE, FALSE), EMPTY) == INF


def test_iff_is_min_of_both_implications() -> None:
    c = cols(x=[2.0], y=[-5.0])
    assert robustness(ir.Iff(P, gt(y, 0)), c) == -2.0          # min(max(-2,-5), max(5,2))
    assert robustness(ir.Iff(P, gt(x, -1)), c) == 2.0          # min(max(-2,3), max(-3,2))


def test_a_nan_predicate_is_an_error_even_under_an_absorbing_constant() -> None:
    nan = gt(ir.BinOp(ir.ArithOp.DIV, num(0), num(0)), 0)
    c = cols(x=[1.0])
    for phi in (ir.And(FALSE, nan), ir.Or(nan, TRUE)):
        with pytest.raises(EvaluationError, match="0 / 0 or inf / inf"):
            robustness(phi, c)


# --------------------------------------------------------------------- temporal operators
def test_next_reads_the_following_sample() -> None:
    assert robustness(ir.Next(P), cols(x=[1.0, 4.0])) == 4.0


def test_next_at_the_end_sees_the_empty_trace() -> None:
    c = cols(x=[1.0])
    assert robustness(ir.Next(P), c) == -INF
    assert robustness(ir.Next(ir.Always(0, None, P)), c) == INF
    assert robustness(ir.Next(TRUE), c) == INF


def test_bounded_always_needs_every_position_of_its_window() -> None:
    g = ir.Always(0, 10, P)
    assert robustness(g, cols(x=[1.0] * 10)) == -INF
    assert robustness(g, cols(x=[1.0] * 11)) == 1.0
    assert robustness(g, cols(x=[3.0] * 5 + [2.0] * 6 + [-9.0])) == 2.0


def test_bounded_eventually_takes_the_best_position() -> None:
    c = cols(x=[-1.0, 5.0, 2.0, 9.0])
    assert robustness(ir.Eventually(0, 2, P), c) == 5.0
    assert robustness(ir.Eventually(2, 3, P), c) == 9.0
    assert robustness(ir.Eventually(5, 7, P), c) == -INF
    assert robustness(ir.Eventually(5, 7, ir.Always(0, None, P)), c) == INF   # G on ∅
    assert robustness(ir.Eventually(3, 100, P), c) == 9.0


def test_unbounded_operators_on_the_empty_trace() -> None:
    assert robustness(ir.Always(0, None, P), EMPTY) == INF
    assert robustness(ir.Eventually(0, None, P), EMPTY) == -INF
    assert robustness(ir.Until(0, None, P, P), EMPTY) == -INF


def test_unbounded_window_ranges_to_the_last_sample_only() -> None:
    c = cols(x=[4.0, 2.0, 3.0])
    assert robustness(ir.Always(0, None, P), c) == 2.0
    assert robustness(ir.Always(1, None, P), c) == 2.0
    assert robustness(ir.Always(3, None, P), c) == INF          # i ∈ [3, 2] = ∅
    assert robustness(ir.Eventually(3, None, P), c) == -INF
    assert robustness(ir.Eventually(0, None, Q), c) == -2.0


def test_one_sample_traces() -> None:
    c = cols(x=[2.0])
    assert robustness(ir.Always(0, None, P), c) == 2.0
    assert robustness(ir.Eventually(0, None, P), c) == 2.0
    assert robustness(ir.Always(0, 0, P), c) == 2.0
    assert robustness(ir.Always(1, 2, P), c) == -INF
    assert robustness(ir.Eventually(1, 2, P), c) == -INF
    assert robustness(ir.Always(1, 2, ir.Always(0, None, P)), c) == INF
    assert robustness(ir.Eventually(3, 4, TRUE), c) == INF          # past the end, true is +inf
    assert robustness(ir.Eventually(1, 1, TRUE), EMPTY) == INF


# x = [1, 2, 3, -1]: ρ(x > 0) = 1, 2, 3, -1 and ρ(x < 0) = -1, -2, -3, 1
UNTIL_TRACE = cols(x=[1.0, 2.0, 3.0, -1.0])


def test_unbounded_until() -> None:
    # i=0: min(-1, +inf); i=1: min(-2, 1); i=2: min(-3, 1); i=3: min(1, 1)
    assert robustness(ir.Until(0, None, P, Q), UNTIL_TRACE) == 1.0
    assert robustness(ir.Until(0, None, Q, P), UNTIL_TRACE) == 1.0     # i = 0 needs no left


@pytest.mark.parametrize("lo, hi, expected", [
    (0, 2, -1.0), (1, 1, -2.0), (3, 5, 1.0), (4, 6, -INF), (0, None, 1.0), (3, None, 1.0),
])
def test_until_with_an_interval(lo: int, hi: int | None, expected: float) -> None:
    assert robustness(ir.Until(lo, hi, P, Q), UNTIL_TRACE) == expected


def test_until_asks_the_left_operand_from_position_zero() -> None:
    # the left operand fails only at 0; the right holds at 2
    c = cols(x=[-4.0, 1.0, 5.0], y=[-1.0, -1.0, 7.0])
    assert robustness(ir.Until(2, 2, P, gt(y, 0)), c) == -4.0


def test_until_past_the_end_sees_empty_suffixes() -> None:
    c = cols(x=[1.0])
    assert robustness(ir.Until(0, 3, TRUE, P), c) == 1.0              # P on ∅ is -inf
    # i = 1 is the empty suffix: min(G P on ∅ = +inf, ρ(true, s) = +inf)
    assert robustness(ir.Until(0, 3, TRUE, ir.Always(0, None, P)), c) == INF
    assert robustness(ir.Until(1, 3, TRUE, ir.Always(0, None, P)), c) == INF
    # with false on the left, no i ≥ 1 counts
    assert robustness(ir.Until(1, 3, FALSE, ir.Always(0, None, P)), c) == -INF
    assert robustness(ir.Until(0, 3, FALSE, ir.Always(0, None, P)), c) == 1.0


def test_formula_on_a_sub_trace_is_re_indexed_from_zero() -> None:
    c = cols(x=[5.0, -1.0, 3.0, 8.0])
    assert formula_robustness(P, c, 1, 3) == -1.0
    assert formula_robustness(ir.Next(P), c, 1, 2) == 3.0
    assert formula_robustness(ir.Next(P), c, 2, 2) == -INF
    assert formula_robustness(ir.Always(0, None, P), c, 2, 3) == 3.0
    assert formula_robustness(ir.Always(0, 2, P), c, 2, 3) == -INF
    assert formula_robustness(ir.Always(0, None, P), c, 3, 2) == INF


# --------------------------------------------------------------------- trees
LP, LQ = ir.Leaf(P), ir.Leaf(Q)
GP, GQ = ir.Leaf(ir.Always(0, None, P)), ir.Leaf(ir.Always(0, None, Q))


def test_leaf_is_its_formula_on_the_segment() -> None:
    c = cols(x=[5.0, -1.0, 3.0])
    assert tree_robustness(GP, c, 0, 2) == -1.0
    assert tree_robustness(GP, c, 2, 2) == 3.0
    assert tree_robustness(GP, c, 3, 2) == INF


def test_sequence_splits_the_segment() -> None:
    # i=0: min(2, Q on [1,1] = 1); i=1: min(P on [0,1] = 2, Q on ∅ = -inf)
    assert robustness(ir.Sequence((LP, LQ)), cols(x=[2.0, -1.0])) == 1.0
    assert robustness(ir.Sequence((GP, GQ)), cols(x=[2.0, 3.0, -1.0, -4.0])) == 1.0


def test_sequence_second_child_may_get_the_empty_segment() -> None:
    assert robustness(ir.Sequence((LP, GQ)), cols(x=[2.0])) == 2.0
    assert robustness(ir.Sequence((LP, LQ)), cols(x=[2.0])) == -INF


def test_sequence_on_the_empty_segment_is_minus_inf() -> None:
    t = ir.Sequence((ir.Leaf(TRUE), ir.Leaf(TRUE)))
    assert robustness(t, EMPTY) == -INF
    assert tree_robustness(t, cols(x=[1.0]), 1, 0) == -INF


def test_sequence_of_three_is_right_nested() -> None:
    c = cols(x=[1.0, 2.0, -1.0, -3.0, 4.0, 5.0])
    flat = ir.Sequence((GP, GQ, GP))
    nested = ir.Sequence((GP, ir.Sequence((GQ, GP))))
    assert robustness(flat, c) == robustness(nested, c) == 1.0
    # the last child may take the empty segment, where G is +inf
    assert robustness(ir.Sequence((GP, GQ, GP, GQ)), c) == 1.0
    # a non-empty LQ must start at x = -3 (3) or later: best is [0,0] [1,1] [2,2] [3,5]
    assert robustness(ir.Sequence((GP, GQ, GP, LQ)), c) == -2.0


def test_fallback_takes_any_child_from_any_start() -> None:
    c = cols(x=[0.0, 6.0, 7.0])
    g5 = ir.Leaf(ir.Always(0, None, gt(x, 5)))
    assert robustness(ir.Fallback((g5,)), c) == 2.0                 # G on [2, 2]
    assert robustness(ir.Fallback((LQ, g5)), c) == 2.0
    assert robustness(ir.Fallback((ir.Leaf(gt(x, 9)),)), c) == -2.0  # best start: x=7
    assert robustness(ir.Fallback((ir.Leaf(TRUE),)), EMPTY) == -INF


@pytest.mark.parametrize("m, expected", [(1, 3.0), (2, 2.0), (3, -1.0)])
def test_parallel_is_the_m_th_largest(m: int, expected: float) -> None:
    c = cols(x=[3.0])
    kids = (ir.Leaf(gt(x, 0)), ir.Leaf(gt(x, 4)), ir.Leaf(gt(x, 1)))   # 3, -1, 2
    assert robustness(ir.Parallel(m, kids), c) == expected


def test_parallel_counts_ties_separately() -> None:
    c = cols(x=[3.0])
    kids = (LP, LP, ir.Leaf(gt(x, 4)))
    assert robustness(ir.Parallel(2, kids), c) == 3.0


def test_timeout_keeps_the_first_t_samples() -> None:
    c = cols(x=[1.0, 2.0, -3.0])
    assert robustness(ir.Timeout(2, GP), c) == 1.0
    assert robustness(ir.Timeout(5, GP), c) == -3.0
    assert tree_robustness(ir.Timeout(2, GP), c, 1, 2) == -3.0
    assert tree_robustness(ir.Timeout(1, GP), c, 1, 2) == 2.0
    assert robustness(ir.Timeout(3, GP), EMPTY) == INF


# A leaf that holds (with robustness x) only on one-sample segments: "x > 0 and G[1,inf] false"
ONE = ir.Leaf(ir.And(P, ir.Always(1, None, FALSE)))
REPEAT_TRACE = cols(x=[1.0, 2.0, 3.0])


@pytest.mark.parametrize("lo, hi, expected", [
    (0, None, 1.0), (3, 3, 1.0), (0, 2, -INF), (4, None, -INF), (3, None, 1.0), (2, 5, 1.0),
    (0, 0, -INF),
])
def test_repeat_counts_repetitions(lo: int, hi: int | None, expected: float) -> None:
    assert robustness(ir.Repeat(lo, hi, ONE), REPEAT_TRACE) == expected


def test_repeat_zero_times_holds_only_on_the_empty_segment() -> None:
    assert robustness(ir.Repeat(0, None, LP), EMPTY) == INF
    assert robustness(ir.Repeat(0, 3, LP), EMPTY) == INF
    assert robustness(ir.Repeat(1, None, LP), EMPTY) == -INF
    assert robustness(ir.Repeat(0, 0, LP), cols(x=[1.0])) == -INF


def test_repeat_gives_each_repetition_a_non_empty_segment() -> None:
    star = ir.Repeat(0, None, LQ)                 # +inf on the empty segment
    c = cols(x=[0.0])
    assert robustness(ir.Sequence((star, star)), c) == 0.0        # second child gets ∅
    assert robustness(ir.Repeat(2, 2, star), c) == -INF           # both need a sample


def test_repeat_picks_the_best_split() -> None:
    # G x > 0 on [1, 2, -5, 4]: every partition has a part containing -5
    c = cols(x=[1.0, 2.0, -5.0, 4.0])
    assert robustness(ir.Repeat(1, 2, GP), c) == -5.0
    inner = ir.Leaf(ir.Eventually(0, None, P))
    assert robustness(ir.Repeat(1, 1, inner), c) == 4.0       # F on [0, 3]
    assert robustness(ir.Repeat(2, 2, inner), c) == 2.0       # F on [0, 1], F on [2, 3]


def test_segment_of_a_tree_inside_a_longer_trace() -> None:
    c = cols(x=[-9.0, 2.0, -1.0, -9.0])
    assert tree_robustness(ir.Sequence((LP, LQ)), c, 1, 2) == 1.0


# --------------------------------------------------------------------- the API
def test_length_selects_a_prefix() -> None:
    c = cols(x=[1.0, 2.0, -3.0])
    assert robustness(ir.Always(0, None, P), c, length=2) == 1.0
    assert robustness(ir.Always(0, None, P), c, length=0) == INF
    assert robustness(TRUE, {}, length=4) == INF


def test_missing_column_is_a_trace_error() -> None:
    with pytest.raises(TraceError, match="'y'"):
        robustness(gt(y, 0), cols(x=[1.0]))


def test_unequal_columns_are_a_trace_error() -> None:
    with pytest.raises(TraceError, match="unequal"):
        robustness(P, cols(x=[1.0], y=[1.0, 2.0]))


def test_segment_outside_the_trace_is_rejected() -> None:
    with pytest.raises(ValueError):
        tree_robustness(LP, cols(x=[1.0]), 0, 1)


def test_memoization_keeps_deep_trees_fast() -> None:
    leaf = ir.Leaf(ir.Until(0, None, P, ir.Eventually(0, 3, Q)))
    tree = ir.Fallback((ir.Sequence((ir.Repeat(0, None, ir.Sequence((leaf, GP))),
                                     ir.Parallel(1, (leaf, ir.Timeout(3, GQ))), leaf)),))
    c = cols(x=[float((-1) ** k * k) for k in range(15)])
    value = robustness(tree, c)          # without the memo: minutes (repeat × seq splits)
    assert isinstance(value, float)
    assert value == evaluate(tree, c).robustness


# --------------------------------------------------------------------- laws (property tests)
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from tbtc.testing import formulas, signals, traces, trees  # noqa: E402

SIG_DECLS = (ir.SignalDecl("x", ir.SigType.REAL, -5.0, 5.0),
             ir.SignalDecl("b1", ir.SigType.BOOL))
FORMULAS = formulas(SIG_DECLS, max_depth=2)
TREES = trees(SIG_DECLS, max_depth=2, formula_depth=1)
TRACES = traces(SIG_DECLS, min_len=0, max_len=8)
INTERVALS = st.integers(0, 3).flatmap(
    lambda lo: st.tuples(st.just(lo), st.one_of(st.none(), st.integers(lo, lo + 3))))


@given(FORMULAS, INTERVALS, TRACES)
def test_always_is_dual_of_eventually(phi: ir.Formula, iv: tuple[int, int | None],
                                      c: dict[str, np.ndarray]) -> None:
    g = robustness(ir.Always(iv[0], iv[1], phi), c)
    assert g == -robustness(ir.Eventually(iv[0], iv[1], ir.Not(phi)), c)


@given(FORMULAS, INTERVALS, TRACES)
def test_eventually_is_true_until(phi: ir.Formula, iv: tuple[int, int | None],
                                  c: dict[str, np.ndarray]) -> None:
    assert robustness(ir.Eventually(iv[0], iv[1], phi), c) == \
        robustness(ir.Until(iv[0], iv[1], TRUE, phi), c)


@given(FORMULAS, TRACES)
def test_next_is_eventually_one_one(phi: ir.Formula, c: dict[str, np.ndarray]) -> None:
    assert robustness(ir.Next(phi), c) == robustness(ir.Eventually(1, 1, phi), c)


@given(FORMULAS, FORMULAS, TRACES)
def test_iff_is_symmetric_and_implies_is_not_or(phi: ir.Formula, psi: ir.Formula,
                                                c: dict[str, np.ndarray]) -> None:
    assert robustness(ir.Iff(phi, psi), c) == robustness(ir.Iff(psi, phi), c)
    assert robustness(ir.Implies(phi, psi), c) == robustness(ir.Or(ir.Not(phi), psi), c)


@given(FORMULAS, TRACES)
def test_leaf_on_the_whole_trace_is_its_formula(phi: ir.Formula,
                                                c: dict[str, np.ndarray]) -> None:
    assert robustness(ir.Leaf(phi), c) == robustness(phi, c)


@settings(deadline=None)
@given(st.lists(TREES, min_size=3, max_size=4), TRACES)
def test_sequence_is_right_nested(kids: list[ir.Tree], c: dict[str, np.ndarray]) -> None:
    nested = kids[-1]
    for k in reversed(kids[:-1]):
        nested = ir.Sequence((k, nested))
    assert robustness(ir.Sequence(tuple(kids)), c) == robustness(nested, c)


@settings(deadline=None)
@given(TREES, st.integers(2, 4), TRACES)
def test_repeat_k_times_is_a_sequence_of_k_copies_then_the_empty_segment(
        t: ir.Tree, k: int, c: dict[str, np.ndarray]) -> None:
    # T^0 is leaf(G false): +inf on the empty segment, -inf elsewhere; so every
    # repetition gets a non-empty segment, unlike the last child of a plain seq
    t0 = ir.Leaf(ir.Always(0, None, FALSE))
    assert robustness(ir.Repeat(k, k, t), c) == robustness(ir.Sequence((t,) * k + (t0,)), c)


@settings(deadline=None)
@given(TREES, TRACES.filter(lambda c: len(c["x"]) > 0))
def test_repeat_once_is_the_child_on_a_non_empty_segment(t: ir.Tree,
                                                         c: dict[str, np.ndarray]) -> None:
    assert robustness(ir.Repeat(1, 1, t), c) == robustness(t, c)


@settings(deadline=None)
@given(st.lists(TREES, min_size=1, max_size=3), TRACES)
def test_parallel_one_is_max_and_parallel_n_is_min(kids: list[ir.Tree],
                                                   c: dict[str, np.ndarray]) -> None:
    values = [robustness(k, c) for k in kids]
    assert robustness(ir.Parallel(1, tuple(kids)), c) == max(values)
    assert robustness(ir.Parallel(len(kids), tuple(kids)), c) == min(values)


@settings(deadline=None)
@given(TREES, TRACES)
def test_fallback_is_at_least_its_child_on_a_non_empty_trace(t: ir.Tree,
                                                             c: dict[str, np.ndarray]) -> None:
    if len(c["x"]) > 0:
        assert robustness(ir.Fallback((t,)), c) >= robustness(t, c)


@settings(deadline=None)
@given(TREES, TRACES)
def test_timeout_longer_than_the_trace_is_the_child(t: ir.Tree,
                                                    c: dict[str, np.ndarray]) -> None:
    assert robustness(ir.Timeout(max(1, len(c["x"])), t), c) == robustness(t, c)


@settings(deadline=None)
@given(signals().flatmap(lambda s: st.tuples(trees(s, max_depth=2), traces(s, max_len=6))))
def test_a_prefix_length_equals_the_truncated_trace(case: tuple) -> None:
    t, c = case
    n = len(next(iter(c.values())))
    for m in range(n + 1):
        assert robustness(t, c, length=m) == robustness(t, {k: v[:m] for k, v in c.items()})


@pytest.mark.parametrize("func, args, expected", [
    (ir.Func.SQRT, (4.0,), 2.0), (ir.Func.EXP, (0.0,), 1.0), (ir.Func.LOG, (1.0,), 0.0),
    (ir.Func.SIN, (0.0,), 0.0), (ir.Func.COS, (0.0,), 1.0), (ir.Func.TAN, (0.0,), 0.0),
    (ir.Func.RAD, (180.0,), math.pi), (ir.Func.DEG, (math.pi,), 180.0),
    (ir.Func.ATAN2, (0.0, 1.0), 0.0), (ir.Func.HYPOT, (2.0, 3.0, 6.0), 7.0),
    (ir.Func.ABS, (-2.0,), 2.0), (ir.Func.MIN, (3.0, 1.0, 2.0), 1.0),
    (ir.Func.MAX, (3.0, 1.0, 2.0), 3.0),
])
def test_every_builtin_function(func: ir.Func, args: tuple[float, ...], expected: float) -> None:
    e = ir.Call(func, tuple(num(a) for a in args))
    assert robustness(gt(e, 0), cols(x=[0.0])) == pytest.approx(expected)


def test_every_builtin_function_is_covered() -> None:
    from tbtc.eval.reference import _FUNCS

    assert set(_FUNCS) == set(ir.Func)
