"""tbtc.dag: the node caches are keyed by the node object, never by comparing nodes."""
from __future__ import annotations

import pickle

import numpy as np
from budget import examples
from hypothesis import given, settings
from hypothesis import strategies as st

import tbtc
from tbtc import ir
from tbtc.dag import by_node, children, shared, walk
from tbtc.eval.offline import evaluate
from tbtc.semantics import empty_robustness, has_past
from tbtc.testing import formulas, signals

SPEC = """
signal x : real in [-10, 10]
signal y : real in [-10, 10]
let d = sqrt((x - 1)^2 + (y - 2)^2)
tbt main = seq(F[0, 3] d < 1, G (d > 0.5 and d < 9))
"""


def _count_same(monkeypatch) -> list[int]:
    """Comparisons of two distinct nodes (every node type's ``__eq__``)."""
    calls = [0]
    real = ir.Node.__eq__

    def counted(a, b):
        if a is not b:
            calls[0] += 1
        return real(a, b)
    for cls in (*ir.EXPR_TYPES, *ir.FORMULA_TYPES, *ir.TREE_TYPES):
        monkeypatch.setattr(cls, "__eq__", counted)
    return calls


@settings(max_examples=examples(180, 60))
@given(st.data())
def test_equality_of_shallow_nodes_is_the_pair_walks(data):
    # Node.__eq__ compares nodes of depth <= ir._SMALL field by field, deeper ones with
    # the pair walk ir._same: both give the same answer, on equal-but-distinct copies too
    sigs = data.draw(signals())
    a, b = (data.draw(formulas(sigs, max_depth=3)) for _ in range(2))
    nodes = [n for root in (a, b, pickle.loads(pickle.dumps(a))) for n in walk(root)]
    for x in nodes:
        for y in nodes:
            if type(x) is type(y):
                assert (x == y) == ir._same(x, y)


def test_facts_of_a_spec_loaded_again_compare_no_nodes(monkeypatch):
    first, again = tbtc.loads(SPEC), tbtc.loads(SPEC)
    cols = {"x": np.array([0.0, 1.0, 1.2, 3.0]), "y": np.array([0.0, 2.0, 2.1, 2.5])}
    want = evaluate(first.tree("main"), cols).robustness
    calls = _count_same(monkeypatch)
    assert evaluate(again.tree("main"), cols).robustness == want
    assert calls[0] == 0


def test_shared_ids_are_the_roots_own_nodes():
    # a macro used twice is one node; an equal root loaded again has its own nodes
    text = "signal x : real in [0, 1]\nlet a = x > 0.5 and x < 0.9\ntbt main = a or F a"
    roots = [tbtc.loads(text).tree("main").formula for _ in range(2)]
    for root in roots:
        ids = {id(n) for n in walk(root)}
        assert shared(root) and shared(root) <= ids


def test_by_node_returns_what_the_function_does_and_drops_the_oldest():
    seen = []

    @by_node(2)
    def depth(node: ir.Node) -> int:
        seen.append(node)
        return node.depth

    nums = [ir.Num(1.0) for _ in range(3)]          # equal, distinct
    assert [depth(n) for n in nums] == [1, 1, 1] and len(seen) == 3
    assert depth(nums[2]) == 1 and len(seen) == 3     # cached
    assert depth(nums[0]) == 1 and len(seen) == 4     # dropped when the third came
    depth.cache_clear()
    assert depth(nums[2]) == 1 and len(seen) == 5


def test_a_fact_over_more_nodes_than_the_cap_computes_each_node_once():
    # f asks g of the same node (g walks the whole subtree, as has_past does) and f of
    # its children: while f computes, neither cache drops an entry, so g of a deep node
    # is not computed twice; afterwards, at most the cap is kept (the newest entries)
    counts = {"f": 0, "g": 0}

    @by_node(4)
    def g(node: ir.Node) -> int:
        counts["g"] += 1
        return max([node.depth, *(g(c) for c in children(node))])

    @by_node(4)
    def f(node: ir.Node) -> int:
        counts["f"] += 1
        return g(node) + sum(f(c) for c in children(node))

    atom = ir.Compare(ir.Cmp.GT, ir.Var("x"), ir.Num(0.0))
    chain = atom
    for _ in range(20):
        chain = ir.Not(chain)
    g(atom)                                           # g's oldest entry, before f starts
    assert f(chain) == sum(range(3, 23)) + 2 + 1 + 1  # the nots' depths, the atom's, x, 0
    assert counts["g"] == 23 and counts["f"] == 23    # 21 formula nodes, x, 0: once each
    f(chain)
    assert counts["f"] == 23                          # the root is among the kept newest
    f(atom)
    assert counts["f"] == 26                          # dropped: the atom, x and 0 again


def test_node_facts_agree_on_equal_nodes():
    a, b = (tbtc.loads(SPEC).tree("main") for _ in range(2))
    for x, y in zip(walk(a), walk(b)):
        assert x == y and x is not y
        if isinstance(x, ir.FORMULA_TYPES):
            assert has_past(x) == has_past(y)
            assert empty_robustness(x) == empty_robustness(y)
