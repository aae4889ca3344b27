"""The public hypothesis strategies draw well-formed specs and traces that the oracle accepts."""
from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import pytest
from hypothesis import Phase, find, given, settings
from hypothesis import strategies as st

from tbtc import ir
from tbtc.eval.reference import robustness
from tbtc.testing import (expressions, formulas, signals, spec_and_trace, specs, traces,
                          trees)

SIGS = (ir.SignalDecl("x", ir.SigType.REAL, -5.0, 5.0),
        ir.SignalDecl("y", ir.SigType.REAL, -2.5, 3.5),
        ir.SignalDecl("n", ir.SigType.INT, -3.0, 3.0),
        ir.SignalDecl("b1", ir.SigType.BOOL))
NUMERIC = {"x", "y", "n"}
FOUND = settings(phases=[Phase.generate], max_examples=2000, database=None)


def walk(node: object) -> Iterator[object]:
    """Every IR node below ``node`` (itself included), pre-order."""
    yield node
    match node:
        case ir.Leaf(formula=f):
            yield from walk(f)
        case ir.Sequence(children=kids) | ir.Fallback(children=kids) | ir.Parallel(children=kids):
            for k in kids:
                yield from walk(k)
        case ir.Timeout(child=k) | ir.Repeat(child=k) | ir.Not(arg=k) | ir.Next(arg=k) | \
                ir.Eventually(arg=k) | ir.Always(arg=k) | ir.Neg(arg=k) | ir.Previous(arg=k) | \
                ir.Once(arg=k) | ir.Historically(arg=k):
            yield from walk(k)
        case ir.And(left=a, right=b) | ir.Or(left=a, right=b) | ir.Implies(left=a, right=b) | \
                ir.Iff(left=a, right=b) | ir.Until(left=a, right=b) | ir.Compare(left=a, right=b) | \
                ir.BinOp(left=a, right=b) | ir.Since(left=a, right=b):
            yield from walk(a)
            yield from walk(b)
        case ir.Call(args=args):
            for a in args:
                yield from walk(a)


def assert_well_formed(node: object, numeric: set[str], boolean: set[str]) -> None:
    """The invariants the checker guarantees of any IR, plus "no NaN-prone operator"."""
    for n in walk(node):
        match n:
            case ir.Sequence(children=kids):
                assert 2 <= len(kids) <= 3
            case ir.Fallback(children=kids):
                assert 1 <= len(kids) <= 3
            case ir.Parallel(m=m, children=kids):
                assert 1 <= m <= len(kids) <= 3
            case ir.Timeout(t=t):
                assert 1 <= t <= 4
            case ir.Repeat(lo=lo, hi=hi) | ir.Eventually(lo=lo, hi=hi) | ir.Always(lo=lo, hi=hi) | \
                    ir.Until(lo=lo, hi=hi):
                assert 0 <= lo and (hi is None or lo <= hi)
            case ir.Var(name=name):
                assert name in numeric
            case ir.BoolVar(name=name):
                assert name in boolean
            case ir.Neg(arg=arg):
                assert not isinstance(arg, ir.Num)      # the checker folds -3 into Num(-3)
            case ir.BinOp(op=op):
                assert op in (ir.ArithOp.ADD, ir.ArithOp.SUB, ir.ArithOp.MUL)
            case ir.Call(func=f, args=args):
                assert f in (ir.Func.ABS, ir.Func.MIN, ir.Func.MAX)
                assert len(args) == (1 if f is ir.Func.ABS else 2)


def labels_of(tree: ir.Tree) -> list[str]:
    return [n.label for n in walk(tree) if isinstance(n, ir.TREE_TYPES) and n.label is not None]


# --------------------------------------------------------------------- signals
@given(signals())
def test_signals_have_unique_names_and_bounds(sigs: tuple[ir.SignalDecl, ...]) -> None:
    names = [s.name for s in sigs]
    assert len(names) == len(set(names))
    assert any(s.type is ir.SigType.REAL for s in sigs)
    for s in sigs:
        assert s.bounds is not None and s.bounds[0] <= s.bounds[1]


# --------------------------------------------------------------------- well-formedness
@given(formulas(SIGS, max_depth=3))
def test_formulas_are_well_formed(phi: ir.Formula) -> None:
    assert isinstance(phi, ir.FORMULA_TYPES)
    assert_well_formed(phi, NUMERIC, {"b1"})


@given(expressions(SIGS))
def test_expressions_are_well_formed(e: ir.Expr) -> None:
    assert isinstance(e, ir.EXPR_TYPES)
    assert_well_formed(e, NUMERIC, {"b1"})


@given(trees(SIGS, max_depth=4))
def test_trees_are_well_formed(tree: ir.Tree) -> None:
    assert isinstance(tree, ir.TREE_TYPES)
    assert_well_formed(tree, NUMERIC, {"b1"})
    assert labels_of(tree) == []


@given(specs(labels=True, max_trees=3))
def test_specs_are_well_formed_with_unique_labels(spec: ir.Spec) -> None:
    assert spec.trees[0] == "main"
    assert len(set(spec.trees)) == len(spec.trees)
    numeric = {s.name for s in spec.signals if s.type is not ir.SigType.BOOL}
    boolean = {s.name for s in spec.signals if s.type is ir.SigType.BOOL}
    labels = []
    for decl in spec.tbts:
        assert_well_formed(decl.tree, numeric, boolean)
        labels += labels_of(decl.tree)
    assert len(labels) == len(set(labels))
    assert all(lab.startswith("n") and lab[1:].isdigit() for lab in labels)


def test_labels_are_drawn_at_all() -> None:
    spec = find(specs(labels=True), lambda s: len(labels_of(s.tree("main"))) >= 2,
                settings=FOUND)
    assert len(labels_of(spec.tree("main"))) >= 2


# --------------------------------------------------------------------- coverage
def _contains(kind: type):
    return lambda node: any(isinstance(n, kind) for n in walk(node))


@pytest.mark.parametrize("kind", [*ir.FORMULA_TYPES, *ir.EXPR_TYPES])
def test_every_formula_and_expression_node_is_drawn(kind: type) -> None:
    past = kind in ir.PAST_TYPES          # drawn only when asked for (past=True)
    assert find(formulas(SIGS, past=past), _contains(kind), settings=FOUND) is not None


@pytest.mark.parametrize("op", list(ir.Cmp))
def test_every_comparison_is_drawn(op: ir.Cmp) -> None:
    find(formulas(SIGS, max_depth=0), lambda f: isinstance(f, ir.Compare) and f.op is op,
         settings=FOUND)


@pytest.mark.parametrize("kind", [ir.Eventually, ir.Always, ir.Until, ir.Release])
@pytest.mark.parametrize("bounded", [True, False])
def test_temporal_operators_are_drawn_with_and_without_intervals(kind: type,
                                                                 bounded: bool) -> None:
    find(formulas(SIGS, max_depth=1),
         lambda f: isinstance(f, kind) and (f.hi is not None) == bounded, settings=FOUND)


@pytest.mark.parametrize("kind", ir.TREE_TYPES)
def test_every_tree_node_is_drawn(kind: type) -> None:
    find(trees(SIGS, max_depth=2), _contains(kind), settings=FOUND)


def test_unbounded_repeat_is_drawn() -> None:
    find(trees(SIGS, max_depth=1), lambda t: isinstance(t, ir.Repeat) and t.hi is None,
         settings=FOUND)


def test_the_smallest_sequence_is_drawn() -> None:
    # Found by generation alone (FOUND has no shrink phase and no database): a law about what
    # the strategy draws, not about how well hypothesis's shrinker does on a given release.
    atoms = (ir.Compare, ir.BoolVar, ir.BoolConst)
    tree = find(trees(SIGS),
                lambda t: isinstance(t, ir.Sequence) and len(t.children) == 2
                and all(isinstance(k, ir.Leaf) and isinstance(k.formula, atoms)
                        for k in t.children),
                settings=FOUND)
    assert len(tree.children) == 2


# --------------------------------------------------------------------- traces
@given(st.data())
def test_traces_respect_bounds_types_and_lengths(data: st.DataObject) -> None:
    columns = data.draw(traces(SIGS, min_len=0, max_len=7))
    assert set(columns) == {s.name for s in SIGS}
    lengths = {len(c) for c in columns.values()}
    assert len(lengths) == 1 and 0 <= lengths.pop() <= 7
    for s in SIGS:
        col = columns[s.name]
        assert col.dtype == np.float64 and col.ndim == 1
        lo, hi = s.bounds
        assert np.all((lo <= col) & (col <= hi))
        if s.type is not ir.SigType.REAL:
            assert np.all(col == np.round(col))
        if s.type is ir.SigType.BOOL:
            assert set(col.tolist()) <= {0.0, 1.0}
        else:
            assert np.all(col * 2 == np.round(col * 2))


def test_traces_draw_ties() -> None:
    find(traces(SIGS, min_len=2, max_len=4), lambda c: c["x"][0] == c["x"][1], settings=FOUND)


# --------------------------------------------------------------------- the oracle accepts them
@settings(deadline=None)
@given(spec_and_trace(max_trees=2))
def test_reference_evaluates_every_generated_case_to_a_non_nan_float(
        case: tuple[ir.Spec, dict[str, np.ndarray]]) -> None:
    spec, columns = case
    assert set(columns) == set(spec.signal_names)
    for name in spec.trees:
        value = robustness(spec.tree(name), columns)
        assert isinstance(value, float) and not math.isnan(value)


# --------------------------------------------------------------------- NaN-prone expressions
NAN_PRONE = [ir.ArithOp.DIV, ir.ArithOp.POW, ir.Func.SQRT, ir.Func.LOG]


@pytest.mark.parametrize("op", NAN_PRONE, ids=str)
def test_nan_prone_expressions_draw_every_nan_prone_operator(op) -> None:
    find(expressions(SIGS, nan_prone=True),
         lambda e: any(getattr(n, "op", None) is op or getattr(n, "func", None) is op
                       for n in walk(e)), settings=FOUND)


def test_nan_prone_specs_have_traces_on_which_a_predicate_is_nan() -> None:
    from tbtc.errors import EvaluationError

    def raises(case: tuple[ir.Spec, dict[str, np.ndarray]]) -> bool:
        try:
            robustness(case[0].tree("main"), case[1])
        except EvaluationError:
            return True
        return False

    find(spec_and_trace(nan_prone=True), raises, settings=FOUND)
