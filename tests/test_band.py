"""tbtc.eval.band (timeout and par[M] products from a band) against the reference evaluator.

Traces are long relative to the timeouts, and the window sizes of ``tree._band`` are
drawn small, so that the windows, the nested-window fallback and the chunking all run.
"""
from __future__ import annotations

import contextlib

import numpy as np
from hypothesis import given, settings, strategies as st

from budget import examples
from test_offline import all_same, boundary_table, length_of, node_at, product, same, vectors
from tbtc import ir
from tbtc.eval import band as bd
from tbtc.eval import offline, stl
from tbtc.eval import reference as ref
from tbtc.eval import tree as tr
from tbtc.testing import signals, traces, trees

SIZES = st.fixed_dictionaries({"_GROUP": st.sampled_from([1, 2, 5, 128]),
                               "_LEAF_BAND": st.sampled_from([0, 64]),
                               "_BLOCK": st.sampled_from([24, 1 << 22])})


@contextlib.contextmanager
def window_sizes(sizes: dict[str, int]):
    old = [(m, k, getattr(m, k)) for m in (tr, bd) for k in sizes if hasattr(m, k)]
    for m, k, _ in old:
        setattr(m, k, sizes[k])
    try:
        yield
    finally:
        for m, k, v in old:
            setattr(m, k, v)


def short(sub: st.SearchStrategy[ir.Tree]) -> st.SearchStrategy[ir.Tree]:
    """timeout[t](T) with t ≤ 3, and par[M] over such timeouts and plain subtrees."""
    timeout = st.builds(ir.Timeout, st.integers(1, 3), sub)
    kids = st.lists(st.one_of(timeout, timeout, sub), min_size=2, max_size=3).map(tuple)
    par = kids.flatmap(lambda ks: st.integers(1, len(ks)).map(lambda m: ir.Parallel(m, ks)))
    nested = st.builds(lambda t, u, k: ir.Fallback((k, ir.Timeout(t, ir.Sequence((k, u))))),
                       st.integers(1, 3), timeout, sub)
    return st.one_of(timeout, par, nested, st.builds(ir.Timeout, st.integers(1, 3), par))


def inner(s) -> st.SearchStrategy[ir.Tree]:
    """Subtrees whose value keeps changing with the segment's end (seq, repeat) as often as not."""
    one = trees(s, 1)
    return st.one_of(trees(s, 2), st.builds(lambda a, b: ir.Sequence((a, b)), one, one),
                     st.builds(lambda a: ir.Repeat(1, None, a), one))


CASES = signals().flatmap(lambda s: st.tuples(short(inner(s)), traces(s, 8, 24)))


@settings(max_examples=examples(60, 60), deadline=None)
@given(CASES, SIZES, st.data())
def test_banded_products_equal_the_reference_table_products(case, sizes, data):
    tree, cols = case
    n = length_of(cols)
    M = boundary_table(tree, cols, n, formula=False)
    V = data.draw(vectors(n))
    with window_sizes(sizes):
        sig = stl.Signals(cols, n)
        assert all_same(tr.forward(tree, sig, V), product(M, V, True)), tree
        assert all_same(tr.backward(tree, sig, V), product(M, V, False)), tree
        starts = np.array(data.draw(st.lists(st.integers(0, n), min_size=1, max_size=4,
                                             unique=True)))
        assert all_same(tr.rows(tree, sig, starts).T, M[starts]), tree


@settings(max_examples=examples(90, 60), deadline=None)
@given(CASES, SIZES)
def test_banded_robustness_and_segments_equal_the_reference(case, sizes):
    tree, cols = case
    n = length_of(cols)
    with window_sizes(sizes):
        res = offline.evaluate(tree, cols, n, segments=True)
    assert same(res.robustness, ref.robustness(tree, cols, n)), tree
    for seg in res.segments:
        node = node_at(tree, seg.path)
        assert same(ref.tree_robustness(node, cols, seg.lower, seg.upper), seg.robustness), seg


def test_reach_of_timeouts_par_and_bounded_leaves():
    x = ir.Compare(ir.Cmp.GT, ir.Var("x"), ir.Num(0.0))
    leaf = ir.Leaf(ir.Always(0, 4, x))
    assert bd.reach(leaf) == 5
    assert bd.reach(ir.Timeout(3, leaf)) == 3
    assert bd.reach(ir.Parallel(2, (ir.Timeout(3, leaf), ir.Timeout(7, leaf)))) == 5
    assert bd.reach(ir.Timeout(3, ir.Sequence((leaf, leaf)))) == 3
    assert bd.reach(ir.Sequence((leaf, leaf))) == np.inf


def test_band_rows_repeat_the_last_column_past_the_reach():
    B = np.array([[1.0, 2.0], [3.0, -np.inf]])
    assert bd.rows(B, np.array([0, 1]), 2).T.tolist() == [[-np.inf, 1.0, 2.0],
                                                           [-np.inf, -np.inf, 3.0]]
