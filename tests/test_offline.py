"""tbtc.eval.offline (with tbtc.eval.leaf, tree, segments) against the reference evaluator."""
from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings, strategies as st

from budget import examples
from outcome import agree, outcome
from tbtc import ir
from tbtc.eval import leaf, offline, stl
from tbtc.eval import reference as ref
from tbtc.eval import tree as tr
from tbtc.semantics import tree_empty
from tbtc.testing import formulas, signals, traces, trees

INF = math.inf
X = ir.Var("x")


def same(a: float, b: float) -> bool:
    if math.isinf(a) or math.isinf(b):
        return a == b
    return abs(a - b) <= 1e-9 * max(1.0, abs(a), abs(b))


def all_same(got: np.ndarray, want: np.ndarray) -> bool:
    return all(same(float(g), float(w)) for g, w in zip(got.ravel(), want.ravel()))


def length_of(cols):
    return len(next(iter(cols.values())))


def node_at(tree: ir.Tree, path: str) -> ir.Tree:
    """The node a segmentation path names (``seq.1.fallback.0.leaf`` → children[1].children[0])."""
    parts = path.split(".")
    node = tree
    for k in parts[1::2]:
        match node:
            case ir.Timeout(child=c) | ir.Repeat(child=c):
                node = c
            case _:
                node = node.children[int(k)]
    return node


def boundary_table(node, cols, n, formula: bool) -> np.ndarray:
    """M[b1, b2] = ρ(node, [b1, b2 − 1]) from the reference."""
    fn = ref.formula_robustness if formula else ref.tree_robustness
    M = np.full((n + 1, n + 1), -INF)
    for b1 in range(n + 1):
        for b2 in range(b1 + 1, n + 1):
            M[b1, b2] = fn(node, cols, b1, b2 - 1)
    return M


def product(M: np.ndarray, V: np.ndarray, forward: bool) -> np.ndarray:
    n = M.shape[0] - 1
    out = np.full(V.shape, -INF)
    for b1 in range(n + 1):
        for b2 in range(b1 + 1, n + 1):
            if forward:
                out[b2] = np.maximum(out[b2], np.minimum(V[b1], M[b1, b2]))
            else:
                out[b1] = np.maximum(out[b1], np.minimum(M[b1, b2], V[b2]))
    return out


VALUES = st.sampled_from([-INF, INF, -1.0, 0.0, 0.5, 2.0])


@st.composite
def vectors(draw, n: int):
    """(n + 1, K) query vectors: general ones, or unit-like ones (one finite entry per column)."""
    k = draw(st.integers(1, 3))
    if draw(st.booleans()):
        return np.array([draw(st.lists(VALUES, min_size=n + 1, max_size=n + 1))
                         for _ in range(k)]).T
    out = np.full((n + 1, k), -INF)
    for j in range(k):
        out[draw(st.integers(0, n)), j] = draw(VALUES)
    return out


# --------------------------------------------------------------------- products vs reference
@settings(max_examples=examples(240, 150))
@given(signals().flatmap(lambda s: st.tuples(formulas(s, 3), traces(s, 1, 10))), st.data())
def test_leaf_products_equal_the_reference_table_products(case, data):
    phi, cols = case
    n = length_of(cols)
    sig = stl.Signals(cols, n)
    M = boundary_table(phi, cols, n, formula=True)
    V = data.draw(vectors(n))
    assert all_same(leaf.forward(phi, sig, V), product(M, V, True)), phi
    assert all_same(leaf.backward(phi, sig, V), product(M, V, False)), phi


@settings(max_examples=examples(120, 100))
@given(signals().flatmap(lambda s: st.tuples(trees(s, 3), traces(s, 1, 8))), st.data())
def test_tree_products_equal_the_reference_table_products(case, data):
    tree, cols = case
    n = length_of(cols)
    sig = stl.Signals(cols, n)
    M = boundary_table(tree, cols, n, formula=False)
    V = data.draw(vectors(n))
    assert same(tree_empty(tree), ref.tree_robustness(tree, cols, 1, 0))
    assert all_same(tr.forward(tree, sig, V), product(M, V, True)), tree
    assert all_same(tr.backward(tree, sig, V), product(M, V, False)), tree


# --------------------------------------------------------------------- robustness
@settings(max_examples=examples(1200, 200))
@given(signals().flatmap(lambda s: st.tuples(trees(s, 4), traces(s, 0, 12))))
def test_fast_robustness_equals_reference(case):
    tree, cols = case
    n = length_of(cols)
    assert same(offline.robustness(tree, cols, n), ref.robustness(tree, cols, n)), tree


@settings(max_examples=examples(1000, 150))
@given(signals().flatmap(lambda s: st.tuples(trees(s, 4, nan_prone=True), traces(s, 0, 12))))
def test_fast_and_reference_raise_the_same_nan_error_or_agree(case):
    tree, cols = case
    n = length_of(cols)
    want = outcome(lambda: ref.robustness(tree, cols, n))
    assert agree(outcome(lambda: offline.robustness(tree, cols, n)), want, 1e-9), tree
    got = outcome(lambda: offline.evaluate(tree, cols, n, segments=True, alternatives=2)
                  .robustness)
    assert agree(got, want, 1e-9), tree


@settings(max_examples=examples(200, 200))
@given(signals().flatmap(lambda s: st.tuples(formulas(s, 4, nan_prone=True),
                                             traces(s, 0, 12))))
def test_formula_robustness_is_the_value_at_position_zero(case):
    phi, cols = case
    n = length_of(cols)
    assert agree(outcome(lambda: offline.robustness(phi, cols, n)),
                 outcome(lambda: ref.robustness(phi, cols, n)), 1e-9), phi


# --------------------------------------------------------------------- segmentation laws
@settings(max_examples=examples(150, 150))
@given(signals().flatmap(lambda s: st.tuples(trees(s, 4, labels=True), traces(s, 0, 10))))
def test_every_witness_segment_has_the_value_its_parent_combined(case):
    tree, cols = case
    n = length_of(cols)
    res = offline.evaluate(tree, cols, n, segments=True)
    root = res.segments[0]
    assert (root.lower, root.upper) == (0, n - 1)
    assert same(root.robustness, res.robustness)
    assert res.satisfied == (res.robustness > 0)
    for seg in res.segments:
        node = node_at(tree, seg.path)
        assert seg.node == (node.label or seg.path)
        assert same(ref.tree_robustness(node, cols, seg.lower, seg.upper), seg.robustness), seg
    _check_combination(tree, res.segments)


def _check_combination(tree: ir.Tree, segments) -> None:
    """Each node's value is its operator applied to its reported children."""
    by_path = {s.path: s for s in segments}
    for seg in segments:
        node = node_at(tree, seg.path)
        kids = [s for s in segments if s.path.rsplit(".", 2)[0] == seg.path and s.path != seg.path]
        match node:
            case ir.Sequence() | ir.Repeat() if kids:
                assert kids[0].lower == seg.lower and kids[-1].upper == seg.upper
                for a, b in zip(kids, kids[1:]):
                    assert b.lower == a.upper + 1
                if isinstance(node, ir.Sequence) and len(kids) < len(node.children):
                    assert seg.robustness == -INF     # the remainder got ∅: max over no split
                else:
                    assert same(min(k.robustness for k in kids), seg.robustness)
            case ir.Fallback() if kids:
                assert len(kids) == 1 and kids[0].upper == seg.upper
                assert same(kids[0].robustness, seg.robustness)
            case ir.Parallel():
                assert len(kids) == len(node.children)
                vals = sorted((k.robustness for k in kids), reverse=True)
                assert same(vals[node.m - 1], seg.robustness)
        assert seg.path in by_path


@settings(max_examples=examples(120, 100))
@given(signals().flatmap(lambda s: st.tuples(trees(s, 3), traces(s, 1, 10))))
def test_alternatives_are_distinct_and_no_better_than_the_witness(case):
    tree, cols = case
    n = length_of(cols)
    res = offline.evaluate(tree, cols, n, segments=True, alternatives=3)
    seen = {res.segments}
    for alt in res.alternatives:
        assert alt not in seen
        seen.add(alt)
        assert alt[0].robustness <= res.robustness or same(alt[0].robustness, res.robustness)


# --------------------------------------------------------------------- hand-written cases
def _leaf(phi):
    return ir.Leaf(phi)


P = _leaf(ir.Compare(ir.Cmp.GT, X, ir.Num(0.0)))
Q = _leaf(ir.Compare(ir.Cmp.LT, X, ir.Num(0.0)))


def test_seq_second_child_may_take_the_empty_segment():
    cols = {"x": np.array([1.0, 2.0])}
    tree = ir.Sequence((P, ir.Repeat(0, 1, Q)))   # repeat[0,1] is +∞ on ∅
    res = offline.evaluate(tree, cols, segments=True)
    assert res.robustness == 1.0
    last = res.segments[-1]
    assert (last.path, last.lower, last.upper, last.robustness) == ("seq.1.repeat", 2, 1, INF)


def test_seq_on_an_empty_trace_is_minus_infinity_and_repeat_zero_is_plus():
    cols = {"x": np.array([])}
    assert offline.robustness(ir.Sequence((P, Q)), cols) == -INF
    assert offline.robustness(ir.Repeat(0, None, P), cols) == INF
    assert offline.robustness(ir.Repeat(1, None, P), cols) == -INF
    assert offline.robustness(ir.Parallel(1, (P, ir.Repeat(0, 2, Q))), cols) == INF


def test_one_sample_trace_values():
    cols = {"x": np.array([3.0])}
    assert offline.robustness(ir.Sequence((P, Q)), cols) == -INF   # Q on ∅
    assert offline.robustness(ir.Fallback((Q, P)), cols) == 3.0
    assert offline.robustness(ir.Timeout(1, P), cols) == 3.0
    assert offline.robustness(ir.Repeat(2, None, P), cols) == -INF
    assert offline.robustness(_leaf(ir.Always(0, 1, P.formula)), cols) == -INF


def test_fallback_witness_is_the_earliest_start_then_the_first_child():
    cols = {"x": np.array([1.0, 1.0, 1.0])}
    res = offline.evaluate(ir.Fallback((P, _leaf(ir.Always(0, None, P.formula)))), cols,
                           segments=True)
    assert [(s.path, s.lower, s.upper) for s in res.segments] == \
        [("fallback", 0, 2), ("fallback.0.leaf", 0, 2)]


REPEAT_SIGS = (ir.SignalDecl("x", ir.SigType.REAL, -3.0, 3.0),)
bounds = st.integers(0, 3).flatmap(
    lambda a: st.tuples(st.just(a), st.one_of(st.none(), st.integers(max(a, 1), a + 3))))


@settings(max_examples=examples(300, 60), deadline=None)
@given(st.lists(bounds, min_size=2, max_size=4), trees(REPEAT_SIGS, 1, 1),
       traces(REPEAT_SIGS, 1, 9))
def test_nested_repeats_evaluated_as_one_equal_the_reference(nest, inner, cols):
    """repeat[a, b](repeat[c, d](T)) folded into one repeat (tr.flat_counts) where the
    counts form an interval, including nests with gaps (c ≥ 2) that must not fold."""
    tree = inner
    for lo, hi in nest:
        tree = ir.Repeat(lo, hi, tree)
    assert same(offline.robustness(tree, cols), ref.robustness(tree, cols))


def test_deeply_nested_repeats_cost_one_power_per_count():
    """40 nested repeat[0, 2] were 2^40 powers of the leaf before flat_counts."""
    leaf_ = ir.Leaf(ir.Eventually(0, None, ir.Compare(ir.Cmp.GT, ir.Var("x"), ir.Num(0.0))))
    tree = leaf_
    for _ in range(40):
        tree = ir.Repeat(0, 2, tree)
    assert tr.flat_counts(tree) == (1, 2 ** 40, leaf_)
    cols = {"x": np.array([-1.0, 2.0, -1.0, 3.0, 1.0, -2.0])}
    assert offline.robustness(tree, cols) == 3.0


def test_repeat_reports_every_repetition():
    cols = {"x": np.array([1.0, -1.0, 2.0, -2.0])}
    tree = ir.Repeat(2, None, ir.Sequence((P, Q)), label="loop")
    res = offline.evaluate(tree, cols, segments=True)
    assert res.robustness == 1.0
    reps = [(s.node, s.lower, s.upper) for s in res.segments if s.path.count(".") == 2]
    assert reps == [("repeat.0.seq", 0, 1), ("repeat.1.seq", 2, 3)]   # paths ignore labels
    assert res.segments[0].node == "loop"


def test_alternatives_of_a_sequence_move_its_split():
    cols = {"x": np.array([3.0, 2.0, -1.0, -4.0])}
    res = offline.evaluate(ir.Sequence((P, Q)), cols, segments=True, alternatives=2)
    splits = [[(s.lower, s.upper) for s in alt][1] for alt in (res.segments, *res.alternatives)]
    assert splits == [(0, 2), (0, 1), (0, 0)]
