"""``φ R[a,b] ψ``, the dual of until: one definition (the reference), every backend equal to it.

The operator was added as the issue-13 example of "an operator is its grammar, its IR node,
its row in tbtc.semantics, and a rule only where a backend's algorithm differs": the reference
evaluates it directly; the others read ``passes.core`` / ``passes.nnf``.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from budget import examples
from hypothesis import given, settings
from hypothesis import strategies as st

import tbtc
from tbtc import ir
from tbtc.codegen import generate_json, generate_python, spec_from_json
from tbtc.eval.offline import robustness as fast
from tbtc.eval.reference import formula_robustness, robustness as reference
from tbtc.milp.encode import encode, solve_exact
from tbtc.milp.model import Status
from tbtc.online import make_monitor
from tbtc.passes import core, is_nnf, negate, nnf
from tbtc.semantics import FORMULAS, empty_robustness, horizon
from tbtc.syntax.fastparse import fast_parse
from tbtc.syntax.parser import lark_parser, parse
from tbtc.syntax.printer import print_spec
from tbtc.testing import formulas, signals, traces

_INTERVALS = st.one_of(
    st.just((0, None)), st.integers(0, 2).map(lambda a: (a, None)),
    st.tuples(st.integers(0, 2), st.integers(0, 3)).map(lambda t: (t[0], t[0] + t[1])))


def _releases(sigs) -> st.SearchStrategy[ir.Formula]:
    """Formulas with a release at the root or under another operator (or holding one)."""
    sub = formulas(sigs, max_depth=2)
    rel = st.builds(lambda iv, a, b: ir.Release(iv[0], iv[1], a, b), _INTERVALS, sub, sub)
    return st.one_of(
        rel, rel.map(ir.Not), st.builds(ir.And, rel, sub), st.builds(ir.Next, rel),
        st.builds(lambda iv, r: ir.Eventually(iv[0], iv[1], r), _INTERVALS, rel),
        st.builds(lambda iv, a, r: ir.Until(iv[0], iv[1], a, r), _INTERVALS, sub, rel),
        st.builds(lambda iv, r, a: ir.Release(iv[0], iv[1], r, a), _INTERVALS, rel, sub))


def _tree(phi: ir.Formula, other: ir.Formula, shape: int) -> ir.Tree:
    leaf = ir.Leaf(phi)
    return (leaf, ir.Sequence((ir.Leaf(other), leaf)), ir.Fallback((leaf, ir.Leaf(other))))[shape]


_SIGNALS = signals(max_real=2, max_int=1, max_bool=1)
CASES = _SIGNALS.flatmap(lambda s: st.tuples(
    st.just(s), _releases(s), formulas(s, max_depth=1), st.integers(0, 2),
    traces(s, min_len=0, max_len=8)))


def _spec(sigs, tree: ir.Tree) -> tbtc.Spec:
    return tbtc.api.as_spec(ir.Spec(tuple(sigs), (ir.TreeDecl("main", tree),)))


def _n(cols) -> int:
    return len(next(iter(cols.values())))


def _same(a: float, b: float) -> bool:
    if math.isinf(a) or math.isinf(b):
        return a == b
    return abs(a - b) <= 1e-9 * max(1.0, abs(a), abs(b))


# --------------------------------------------------------------------- the definition
@settings(max_examples=examples(90, 60), deadline=None)
@given(CASES)
def test_release_equals_the_negated_until_of_the_negations_on_every_segment(case):
    sigs, phi, _, _, cols = case
    n = _n(cols)
    dual = core(phi)
    assert not any(isinstance(x, ir.Release) for x in tbtc.dag.walk(dual))
    for lo in range(n + 1):
        for hi in range(lo - 1, n):
            assert formula_robustness(phi, cols, lo, hi) == formula_robustness(dual, cols, lo, hi)


@settings(max_examples=examples(180, 60), deadline=None)
@given(CASES)
def test_nnf_and_negation_of_release_keep_robustness_exactly(case):
    sigs, phi, _, _, cols = case
    n = _n(cols)
    assert is_nnf(nnf(phi)) and is_nnf(negate(phi)) and not is_nnf(phi)
    want = formula_robustness(phi, cols, 0, n - 1)
    assert formula_robustness(nnf(phi), cols, 0, n - 1) == want
    assert formula_robustness(negate(phi), cols, 0, n - 1) == -want


@settings(max_examples=examples(120, 40), deadline=None)
@given(CASES)
def test_the_table_gives_release_its_empty_value_and_horizon(case):
    sigs, phi, _, _, cols = case
    empty = {k: v[:0] for k, v in cols.items()}
    assert empty_robustness(phi) == formula_robustness(phi, empty, 0, -1)
    h, n = horizon(phi), _n(cols)
    if h < n:       # ρ on [0, h] equals ρ on the whole trace: φ reads no further
        assert formula_robustness(phi, cols, 0, int(h)) == formula_robustness(phi, cols, 0, n - 1)


def test_the_ir_flags_exactly_the_operators_the_table_defines_by_others():
    for cls in ir.FORMULA_TYPES:
        assert cls.DEFINED == (FORMULAS[cls].definition is not None), cls.__name__
    p = ir.BoolVar("p")
    assert ir.Leaf(ir.Not(ir.Release(0, None, p, p))).sugared and not ir.Leaf(p).sugared
    plain = ir.Leaf(ir.Until(0, None, p, p))
    assert core(plain) is plain


# --------------------------------------------------------------------- the backends
@settings(max_examples=examples(90, 40), deadline=None)
@given(CASES)
def test_fast_evaluator_equals_the_reference_on_release(case):
    sigs, phi, other, shape, cols = case
    tree, n = _tree(phi, other, shape), _n(cols)
    assert _same(fast(tree, cols, n), reference(tree, cols, n))
    assert _same(fast(phi, cols, n), formula_robustness(phi, cols, 0, n - 1))


@settings(max_examples=examples(150, 40), deadline=None)
@given(CASES, st.booleans())
def test_online_release_equals_the_reference_on_every_prefix(case, batched):
    sigs, phi, other, shape, cols = case
    spec = _spec(sigs, _tree(phi, other, shape))
    mon = make_monitor(spec, batch=1 if batched else None)
    names = spec.signal_names
    for k in range(_n(cols) + 1):
        want = reference(spec.tree(), {s: v[:k] for s, v in cols.items()}, k)
        if k:
            row = np.array([cols[s][k - 1] for s in names], dtype=float)
            mon.update(row[None, :] if batched else row)
        got = float(np.asarray(mon.value).reshape(-1)[0])
        assert _same(got, want), k


@settings(max_examples=examples(100, 30), deadline=None)
@given(CASES)
def test_generated_code_of_release_equals_the_reference_on_every_prefix(case):
    sigs, phi, other, shape, cols = case
    spec = _spec(sigs, _tree(phi, other, shape))
    ns: dict = {}
    exec(compile(generate_python(spec), "<generated>", "exec"), ns)
    n = _n(cols)
    assert _same(ns["robustness"](cols), reference(spec.tree(), cols, n))
    mon = ns["Monitor"]()
    for k in range(n):
        got = mon.update({s: v[k] for s, v in cols.items()})
        assert _same(got, reference(spec.tree(), {s: v[:k + 1] for s, v in cols.items()}, k + 1))


@settings(max_examples=examples(120, 30), deadline=None)
@given(CASES)
def test_milp_robustness_mode_of_release_equals_the_reference(case):
    sigs, phi, other, shape, cols = case
    n = _n(cols)
    if n == 0:
        return
    tree = _tree(phi, other, shape)
    want = reference(tree, cols, n)
    enc = encode(tree, sigs, n, maximize=True)
    for name, idx in enc.states.items():
        enc.model.fix(idx, cols[name])
    sol = solve_exact(enc.model)
    assert sol.status in (Status.OPTIMAL, Status.INFEASIBLE)
    got = enc.value(sol.x)
    assert got == want if math.isinf(want) or math.isinf(got) else got == pytest.approx(want,
                                                                                       abs=1e-6)


# --------------------------------------------------------------------- the front end
TEXT = """signal x : real in [0, 10]
signal b : bool
tbt main = x > 1 R[0, 3] b U[1, 2] x < 2 release not b
"""


def test_both_parsers_read_release_alike_with_the_precedence_of_until():
    lark_tree = lark_parser().parse(TEXT)
    assert lark_tree is not None
    assert tuple(fast_parse(TEXT, "<t>")) == parse(TEXT, "<t>").stmts
    rho = tbtc.loads(TEXT).tree().formula
    assert isinstance(rho, ir.Release) and (rho.lo, rho.hi) == (0, 3)
    assert isinstance(rho.right, ir.Until) and isinstance(rho.right.right, ir.Release)
    assert rho.right.right.hi is None


def test_printer_and_json_round_trip_release():
    spec = tbtc.loads(TEXT)
    assert "x > 1 R[0, 3] b U[1, 2] x < 2 R not b" in print_spec(spec)
    assert tbtc.loads(print_spec(spec)) == spec
    assert spec_from_json(generate_json(spec)) == spec


def test_release_is_a_keyword_not_a_name():
    with pytest.raises(tbtc.errors.TbtSyntaxError):
        tbtc.loads("signal R : real\ntbt main = R > 0")


def test_release_holds_until_released_on_a_worked_example():
    spec = tbtc.loads("signal x : real\nsignal b : bool\ntbt main = b R x > 0")
    # x stays positive until (and including) the step where b comes true
    assert spec.robustness({"x": [1.0, 2.0, -5.0], "b": [0, 1, 0]}) == 1.0
    assert spec.robustness({"x": [1.0, -2.0, 5.0], "b": [0, 0, 1]}) == -1.0
