"""Tests of tbtc.milp.encode: the MILP encoding against the reference evaluator (LANGUAGE.md §6).

Laws: the robustness mode on a fixed trace returns ρ exactly; with the states
fixed, "ρ ≥ δ" is feasible iff the trace has ρ ≥ δ (completeness and soundness
on that trace); with free states every solution satisfies the spec (soundness).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from budget import examples
from hypothesis import given, note, settings
from hypothesis import strategies as st

import tbtc
from tbtc import ir
from tbtc.errors import EncodingError
from tbtc.eval.reference import formula_robustness, tree_robustness
from tbtc.milp.encode import encode, solve_exact
from tbtc.milp.model import Status
from tbtc.testing import formulas, signals, traces, trees

DELTA = 0.25      # the generated traces move in steps of 0.5, so ρ = δ ± 1e-6 never happens
TOL = 1e-6

_SIGNALS = signals(max_real=2, max_int=1, max_bool=1)
_TREE_CASES = _SIGNALS.flatmap(lambda s: st.tuples(
    st.just(s), trees(s, max_depth=3, formula_depth=2), traces(s, min_len=1, max_len=6)))
_FORMULA_CASES = _SIGNALS.flatmap(lambda s: st.tuples(
    st.just(s), formulas(s, max_depth=3), traces(s, min_len=1, max_len=6)))


def _length(cols) -> int:
    return len(next(iter(cols.values())))


def _fix_states(enc, cols) -> None:
    for name, idx in enc.states.items():
        enc.model.fix(idx, cols[name])


def _robustness(node, cols, n) -> float:
    if isinstance(node, ir.TREE_TYPES):
        return tree_robustness(node, cols, 0, n - 1)
    return formula_robustness(node, cols, 0, n - 1)


def _check_robustness_mode(case) -> None:
    sigs, node, cols = case
    n = _length(cols)
    want = _robustness(node, cols, n)
    enc = encode(node, sigs, n, maximize=True)
    _fix_states(enc, cols)
    sol = solve_exact(enc.model)
    assert sol.status in (Status.OPTIMAL, Status.INFEASIBLE)
    got = enc.value(sol.x)
    if math.isinf(want) or math.isinf(got):
        assert got == want
    else:
        assert got == pytest.approx(want, abs=TOL)


@settings(max_examples=examples(180, 40), deadline=None)
@given(_TREE_CASES)
def test_robustness_mode_on_a_fixed_trace_equals_the_reference(case):
    _check_robustness_mode(case)


@settings(max_examples=examples(180, 40), deadline=None)
@given(_FORMULA_CASES)
def test_robustness_mode_of_a_formula_equals_the_reference(case):
    _check_robustness_mode(case)


@settings(max_examples=examples(180, 40), deadline=None)
@given(_TREE_CASES)
def test_satisfaction_on_a_fixed_trace_is_feasible_iff_rho_reaches_the_margin(case):
    sigs, tree, cols = case
    n = _length(cols)
    want = tree_robustness(tree, cols, 0, n - 1)
    enc = encode(tree, sigs, n, margin=DELTA)
    _fix_states(enc, cols)
    sol = solve_exact(enc.model)
    assert sol.status in (Status.OPTIMAL, Status.INFEASIBLE)
    assert sol.status.has_solution == (want >= DELTA)


@settings(max_examples=examples(180, 40), deadline=None)
@given(_TREE_CASES, st.data())
def test_every_solution_with_free_states_satisfies_the_tree(case, data):
    sigs, tree, cols = case
    n = _length(cols)
    enc = encode(tree, sigs, n, margin=DELTA)
    # a drawn linear objective pushes the states to different corners of the box
    idx = np.concatenate(list(enc.states.values()))
    weights = data.draw(st.lists(st.integers(-2, 2), min_size=idx.size, max_size=idx.size))
    enc.model.set_objective(idx, np.asarray(weights, dtype=float))
    sol = solve_exact(enc.model)
    assert sol.status in (Status.OPTIMAL, Status.INFEASIBLE)
    if sol.status is Status.OPTIMAL:
        assert tree_robustness(tree, enc.trace(sol.x), 0, n - 1) >= DELTA - TOL
    else:   # then the drawn trace cannot satisfy it either (completeness, above)
        assert tree_robustness(tree, cols, 0, n - 1) < DELTA


# --------------------------------------------------------------------- examples
_SPEC = """
signal x, y : real in [0, 10]
signal free : real
signal b : bool
let goal = abs(x - 8) + abs(y - 8) <= 1
tbt main = seq(F[0, 2] x <= 1, G goal)
tbt round = hypot(x - 5, y - 5) <= 2
tbt ring = F (sqrt((x - 5)^2 + (y - 5)^2) >= 4)
tbt loose = F free > 0
tbt bent = F x * y > 3
tbt wave = G sin(x) > 0
"""


def _spec():
    return tbtc.loads(_SPEC)


def test_seq_example_finds_a_satisfying_trace():
    spec = _spec()
    enc = encode(spec.tree("main"), spec.signals, 6)
    sol = solve_exact(enc.model)
    assert sol.status is Status.OPTIMAL
    tr = enc.trace(sol.x)
    assert tree_robustness(spec.tree("main"), tr, 0, 5) >= 1e-3 - TOL


def test_inscribed_polygon_is_sound_for_distance_at_most():
    spec = _spec()
    enc = encode(spec.tree("round"), spec.signals, 1, maximize=True)
    enc.model.set_objective([enc.robustness], [-1.0])
    sol = solve_exact(enc.model)
    tr = enc.trace(sol.x)
    rho = tree_robustness(spec.tree("round"), tr, 0, 0)
    assert enc.value(sol.x) <= rho + TOL and enc.value(sol.x) == pytest.approx(2.0, abs=1e-6)
    # on a fixed point the model's value is below the true distance margin, within the polygon
    for px, py in [(6.0, 5.5), (5.0, 3.5), (6.2, 6.2)]:
        enc = encode(spec.tree("round"), spec.signals, 1, maximize=True)
        enc.model.fix(enc.states["x"], [px])
        enc.model.fix(enc.states["y"], [py])
        got = enc.value(solve_exact(enc.model).x)
        true = 2.0 - math.hypot(px - 5, py - 5)
        assert true - math.hypot(px - 5, py - 5) * (1 / math.cos(math.pi / 16) - 1) - TOL \
            <= got <= true + TOL


def test_circumscribed_polygon_is_sound_for_distance_at_least():
    spec = _spec()
    for px, py in [(9.0, 5.0), (8.0, 8.0), (5.0, 0.5)]:
        enc = encode(spec.tree("ring"), spec.signals, 1, maximize=True)
        enc.model.fix(enc.states["x"], [px])
        enc.model.fix(enc.states["y"], [py])
        got = enc.value(solve_exact(enc.model).x)
        d = math.hypot(px - 5, py - 5)
        assert d * math.cos(math.pi / 16) - 4 - TOL <= got <= d - 4 + TOL


def test_unbounded_signal_is_an_encoding_error_naming_it_and_the_predicate():
    spec = _spec()
    with pytest.raises(EncodingError, match="'free'") as err:
        encode(spec.tree("loose"), spec.signals, 3)
    assert err.value.span is not None and err.value.span.line == 9


def test_unbounded_signal_is_fine_when_fixed():
    spec = _spec()
    enc = encode(spec.tree("loose"), spec.signals, 3, fixed={"free": np.array([0, 0, 1.0])},
                 maximize=True)
    assert enc.value(solve_exact(enc.model).x) == pytest.approx(1.0)


@pytest.mark.parametrize("tree, line", [("bent", 10), ("wave", 11)])
def test_non_linear_predicate_is_an_encoding_error_with_its_span(tree, line):
    spec = _spec()
    with pytest.raises(EncodingError, match="not linear") as err:
        encode(spec.tree(tree), spec.signals, 3)
    assert err.value.span is not None and err.value.span.line == line


def test_product_with_a_fixed_signal_is_linear():
    spec = _spec()
    enc = encode(spec.tree("bent"), spec.signals, 2, fixed={"y": np.array([2.0, 0.5])},
                 maximize=True)
    assert enc.value(solve_exact(enc.model).x) == pytest.approx(10 * 2.0 - 3)


def test_empty_trace_is_decided_statically():
    spec = _spec()
    enc = encode(spec.tree("main"), spec.signals, 0, maximize=True)
    assert enc.static == -math.inf and enc.value(None) == -math.inf
    always = ir.Always(0, None, ir.BoolVar("b"))
    assert encode(always, spec.signals, 0).static == math.inf


def test_true_leaf_has_infinite_robustness_at_the_cap():
    spec = _spec()
    tree = ir.Fallback((ir.Leaf(ir.BoolConst(True)), ir.Leaf(ir.BoolVar("b"))))
    enc = encode(tree, spec.signals, 2, maximize=True)
    assert enc.value(solve_exact(enc.model).x) == math.inf


def test_conjunctions_windows_and_abs_below_a_bound_need_no_binaries():
    spec = tbtc.loads("signal x, y : real in [0, 10]\n"
                      "tbt main = G[0, 3] (x >= 1 and abs(y - 5) <= 2)\n"
                      "tbt pick = F[0, 3] x >= 1\n"
                      "tbt split = seq(F x >= 1, G y <= 2)\n")
    assert encode(spec.tree("main"), spec.signals, 5).model.num_integer == 0
    assert encode(spec.tree("pick"), spec.signals, 5).model.num_integer == 4
    # seq on [0, 4]: one binary per split point; its children are encoded per segment
    enc = encode(spec.tree("split"), spec.signals, 5)
    seq = [g for g in enc.groups if g.key[0] == "seq"]
    assert len(seq) == 1 and len(seq[0].binaries) == 5


def test_doctests_of_the_encoding_modules():
    import doctest

    from tbtc.milp import encode as encode_module
    from tbtc.milp import encode_expr, encode_landmark, encode_tree

    for module in (encode_module, encode_expr, encode_tree, encode_landmark):
        assert doctest.testmod(module).failed == 0


@settings(max_examples=examples(100, 30), deadline=None)
@given(_TREE_CASES)
def test_the_landmark_of_a_trace_admits_that_trace_with_its_robustness(case):
    from tbtc.eval.offline import evaluate
    from tbtc.milp.encode_landmark import fixings, witnesses

    sigs, tree, cols = case
    note(repr(tree))
    n = _length(cols)
    want = tree_robustness(tree, cols, 0, n - 1)
    enc = encode(tree, sigs, n, maximize=True)
    _fix_states(enc, cols)
    fix = fixings(enc.groups, evaluate(tree, cols, segments=True).segments,
                  witnesses(enc.groups, cols))
    if math.isinf(want) and want < 0:
        return      # no witness to speak of
    assert fix is not None
    if fix:
        enc.model.fix(np.fromiter(fix, dtype=np.int64), np.fromiter(fix.values(), dtype=float))
    sol = solve_exact(enc.model)
    assert sol.status is Status.OPTIMAL
    got = enc.value(sol.x)
    assert got == want if math.isinf(want) else got == pytest.approx(want, abs=TOL)


# --------------------------------------------------------------------- box bounds
_XY = [ir.SignalDecl("x", ir.SigType.REAL, -4.0, 4.0),
       ir.SignalDecl("y", ir.SigType.REAL, -4.0, 4.0)]


def _inside(x_lo: float, x_hi: float, y_lo: float, y_hi: float) -> ir.Formula:
    x, y = ir.Var("x"), ir.Var("y")
    sides = [ir.Compare(ir.Cmp.GE, x, ir.Num(x_lo)), ir.Compare(ir.Cmp.LE, x, ir.Num(x_hi)),
             ir.Compare(ir.Cmp.GE, y, ir.Num(y_lo)), ir.Compare(ir.Cmp.LE, y, ir.Num(y_hi))]
    out = sides[0]
    for s in sides[1:]:
        out = ir.And(out, s)
    return out


_BOXES = st.builds(lambda x, w, y, h: _inside(x / 2, (x + w) / 2, y / 2, (y + h) / 2),
                   st.integers(-10, 8), st.integers(0, 12), st.integers(-10, 8), st.integers(0, 12))
_BOX_FORMULAS = st.recursive(
    st.one_of(_BOXES, _BOXES.map(ir.Not)),
    lambda sub: st.one_of(st.builds(ir.And, sub, sub), st.builds(ir.Or, sub, sub),
                          sub.map(lambda f: ir.Eventually(0, None, f)),
                          sub.map(lambda f: ir.Always(0, None, f))),
    max_leaves=4)


@settings(max_examples=examples(300, 40), deadline=None)
@given(_BOX_FORMULAS, traces(_XY, min_len=1, max_len=5))
def test_box_bounds_never_cut_the_robustness_of_a_fixed_trace(phi, cols):
    """The sides of a box share a variable, so their min gets the bound of their mean
    (half the width, not the termwise bound): it must still never cut ρ off."""
    _check_robustness_mode((_XY, phi, cols))


@settings(max_examples=examples(100, 20), deadline=None)
@given(_BOXES, st.integers(1, 6))
def test_relaxation_of_reaching_a_box_is_its_half_width(box, n):
    """max ρ(F inside(box)) is min(half width, half height) clipped by the signal bounds,
    and the LP relaxation already says so: nothing is left to branch on."""
    from tbtc.milp.encode import relaxed
    from tbtc.milp.solvers import solve

    enc = encode(ir.Eventually(0, None, box), _XY, n, maximize=True)
    sides = [c.right.value for c in (box.left.left.left, box.left.left.right, box.left.right,
                                     box.right)]
    x_lo, x_hi, y_lo, y_hi = sides
    reach = [min(4.0 - x_lo, x_hi + 4.0, (x_hi - x_lo) / 2),
             min(4.0 - y_lo, y_hi + 4.0, (y_hi - y_lo) / 2)]
    want = min(reach)
    assert enc.value(solve_exact(enc.model).x) == pytest.approx(want, abs=TOL)
    root = solve(relaxed(enc.model))
    assert -root.objective == pytest.approx(want, abs=TOL)


def test_a_long_or_chain_is_one_flat_choice_with_the_evaluators_robustness():
    """1500 terms nest past the default stack; the encoder walks the chain once, as one
    k-way choice (nested pairs would read the rest of the chain at every level)."""
    from tbtc.eval.offline import evaluate

    k = 1500
    chain = " or ".join(f"x - {i} >= 2 * y" for i in range(k))
    spec = tbtc.loads(f"signal x, y : real in [0, 2000]\ntbt main = F[0, 1] ({chain})")
    groups = [g for g in encode(spec.tree(), spec.signals, 3).groups if g.key[0] == "or"]
    assert len(groups) == 2 and all(len(g.binaries) == k for g in groups)
    cols = {"x": np.array([3.0, 1500.5, 7.0]), "y": np.array([1.0, 700.0, 2.0])}
    enc = encode(spec.tree(), spec.signals, 3, maximize=True, fixed=cols)
    want = evaluate(spec.tree(), cols).robustness
    assert enc.value(solve_exact(enc.model).x) == pytest.approx(want, abs=TOL)
