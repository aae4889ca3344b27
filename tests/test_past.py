"""Past-time operators (LANGUAGE.md §11): every backend against the reference evaluator.

The reference reads formulas position-wise (ρ(φ, s, i)); the laws below check the fast
offline evaluator (tbtc.eval.stl, tbtc.eval.tree) on random formulas and trees that mix
past and future operators, including positions past the end and leaves whose past
operators look back only within their segment.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from budget import examples
from tbtc import ir
from tbtc.check import check_text
from tbtc.codegen import generate_json, generate_python, spec_from_json
from tbtc.eval import reference as ref
from tbtc.eval import stl
from tbtc.eval.offline import robustness as fast_robustness
from tbtc.eval.reference import tree_robustness as ref_tree
from tbtc.milp.encode import encode, solve_exact
from tbtc.milp.model import Status
from tbtc.syntax.printer import print_spec
from tbtc.testing import formulas, signals, spec_and_trace, traces, trees

INF = math.inf
X = ir.Var("x")
P = ir.Compare(ir.Cmp.GT, X, ir.Num(0.0))          # x > 0
Q = ir.Compare(ir.Cmp.GT, X, ir.Num(-3.0))         # x > -3
COLS = {"x": np.array([1.0, -2.0, 3.0, -4.0, 5.0])}


def same(a: float, b: float) -> bool:
    if math.isinf(a) or math.isinf(b):
        return a == b
    return abs(a - b) <= 1e-9 * max(1.0, abs(a), abs(b))


def at(phi: ir.Formula, i: int) -> float:
    """ρ(φ, σ, i) by the reference: G[i, i] reads exactly position i."""
    return ref.formula_robustness(ir.Always(i, i, phi), COLS, 0, 4)


@pytest.mark.parametrize("phi, expected", [
    (ir.Previous(P), [-INF, 1, -2, 3, -4, 5, -INF]),
    (ir.Once(0, 1, P), [1, 1, 3, 3, 5, 5, -INF]),
    (ir.Once(1, 2, P), [-INF, 1, 1, 3, 3, 5, 5]),
    (ir.Historically(0, None, P), [1, -2, -2, -4, -4, -INF, -INF]),
    (ir.Historically(2, None, P), [INF, INF, 1, -2, -2, -4, -4]),
    (ir.Since(0, None, Q, P), [1, 1, 3, -1, 5, -INF, -INF]),
    (ir.Since(1, 2, Q, P), [-INF, 1, 1, -1, -1, -INF, -INF]),
])
def test_past_operators_read_positions_as_section_11_states(phi, expected):
    assert [at(phi, i) for i in range(7)] == [float(v) for v in expected]


def test_a_leaf_looks_back_only_within_its_segment():
    leaf = ir.Leaf(ir.Once(0, None, P))
    # on [1, 4] position 0 is sample 1 (x = -2): no earlier sample is seen
    assert ref_tree(leaf, COLS, 1, 4) == -2.0
    assert stl.truncated_robustness(leaf.formula, COLS, 1, 4) == -2.0
    # fallback starts its child anywhere: from 1 the leaf is -2, from 0 it is 1
    assert fast_robustness(ir.Fallback((leaf,)), COLS) == ref_tree(ir.Fallback((leaf,)), COLS,
                                                                   0, 4) == 5.0


def test_once_is_the_dual_of_historically_under_negation():
    from tbtc.passes import nnf
    phi = ir.Not(ir.Once(1, 3, P))
    assert nnf(phi) == ir.Historically(1, 3, ir.Not(P))
    assert [at(phi, i) for i in range(7)] == [at(nnf(phi), i) for i in range(7)]


_past_cases = signals().flatmap(
    lambda s: st.tuples(formulas(s, 4, past=True), traces(s, 1, 10)))


@settings(max_examples=examples(300, 150), deadline=None)
@given(_past_cases)
def test_position_signal_equals_reference_at_every_position(case):
    phi, cols = case
    n = len(next(iter(cols.values())))
    got = stl.position_signal(phi, cols, n)
    want = [ref.formula_robustness(ir.Always(i, i, phi), cols, 0, n - 1) for i in range(n)]
    assert all(same(g, w) for g, w in zip(got, want)), (got, want)


@settings(max_examples=examples(300, 150), deadline=None)
@given(_past_cases, st.data())
def test_truncated_and_suffix_families_equal_reference_with_past_operators(case, data):
    phi, cols = case
    n = len(next(iter(cols.values())))
    lo = data.draw(st.integers(0, n - 1))
    hi = data.draw(st.integers(lo - 1, n - 1))
    assert same(stl.truncated_robustness(phi, cols, lo, hi, n),
                ref.formula_robustness(phi, cols, lo, hi))
    got = stl.suffix_robustness(phi, cols, hi, n) if hi >= 0 else []
    for l, v in enumerate(got):
        assert same(v, ref.formula_robustness(phi, cols, l, hi))
    sig = stl.robustness_signal(phi, cols, n)
    for l in range(n):
        assert same(sig[l], ref.formula_robustness(phi, cols, l, n - 1))


_tree_cases = signals().flatmap(
    lambda s: st.tuples(trees(s, 3, 2, past=True), traces(s, 1, 8)))


@settings(max_examples=examples(180, 100), deadline=None)
@given(_tree_cases)
def test_fast_tree_equals_reference_on_trees_with_past_leaves(case):
    tree, cols = case
    n = len(next(iter(cols.values())))
    assert same(fast_robustness(tree, cols, n), ref_tree(tree, cols, 0, n - 1))


@pytest.mark.parametrize("text", [
    "G (x > 1 -> O[0, 5] x > 0.5)",
    "H[1, inf] x > 0 and Y Y x > 2",
    "x > 0 S[0, 3] x > 1 U x > 2 S x < 1",
    "historically once previous x > 0 since[2, 4] x < 1",
])
def test_past_formulas_print_back_to_the_same_spec(text):
    spec = check_text(f"signal x : real\ntbt main = {text}")
    assert check_text(print_spec(spec)) == spec


def test_the_online_monitor_follows_past_leaves_after_the_first_sample():
    """A leaf under a seq after its first child reads segments that start later, each with
    its own history (tests/test_online_clipped.py has the property tests)."""
    import tbtc
    spec = tbtc.loads("signal x : real\nlet ok = x > 0\ntbt main = seq(ok, G (ok -> O[0, 3] x > 1))")
    mon = spec.monitor()
    xs = [1.0, 2.0, -1.0, 3.0]
    assert [mon.update({"x": v}) for v in xs] == [spec.robustness({"x": xs[:k]})
                                                  for k in range(1, 5)]


# --------------------------------------------------------------------- generated code
def _module(source: str) -> dict:
    ns: dict = {"__name__": "generated"}
    exec(compile(source, "<generated>", "exec"), ns)
    return ns


@settings(max_examples=examples(90, 40), deadline=None)
@given(spec_and_trace(max_depth=3, max_len=8, past=True))
def test_generated_robustness_and_monitor_equal_reference_with_past_operators(case):
    spec, columns = case
    ns = _module(generate_python(spec))
    tree = spec.tree("main")
    n = len(next(iter(columns.values())))
    assert same(ns["robustness"](columns), ref_tree(tree, columns, 0, n - 1))
    mon = ns["Monitor"]()
    for k in range(n):
        got = mon.update({name: col[k] for name, col in columns.items()})
        assert same(got, ref_tree(tree, {c: v[: k + 1] for c, v in columns.items()}, 0, k))


@pytest.mark.parametrize("tree", ["x < 5 S[3, 5] true", "seq(x < 5 S[3, 5] true, false)",
                                  "fallback(x > 2 S[1, 2] x < 0, H[2, 4] x > 0)"])
def test_generated_monitor_before_a_past_window_opens(tree):
    """At positions before a since's window [i - b, i - a] reaches 0 it has no k (max ∅):
    the generated code read the left operand at negative positions (IndexError) there."""
    spec = check_text(f"signal x : real in [-5, 5]\ntbt main = {tree}\n", "<t>")
    ns = _module(generate_python(spec))
    mon = ns["Monitor"]()
    xs = [1.0, -1.0, 3.0, 0.5, -2.0, 4.0, 1.5]
    for k, v in enumerate(xs):
        got = mon.update({"x": v})
        assert same(got, ref_tree(spec.tree("main"), {"x": np.array(xs[: k + 1])}, 0, k))


@settings(max_examples=examples(100, 20), deadline=None)
@given(spec_and_trace(max_trees=2, labels=True, past=True))
def test_json_ir_round_trips_past_operators(case):
    spec, _ = case
    assert spec_from_json(generate_json(spec)) == spec


# --------------------------------------------------------------------- MILP
_MILP_SIGNALS = signals(max_real=2, max_int=1, max_bool=1)
_MILP_CASES = _MILP_SIGNALS.flatmap(lambda s: st.tuples(
    st.just(s), st.one_of(trees(s, max_depth=2, formula_depth=2, past=True),
                          formulas(s, max_depth=3, past=True)),
    traces(s, min_len=1, max_len=5)))


@settings(max_examples=examples(90, 40), deadline=None)
@given(_MILP_CASES)
def test_milp_robustness_mode_equals_reference_with_past_operators(case):
    sigs, node, cols = case
    n = len(next(iter(cols.values())))
    want = (ref_tree(node, cols, 0, n - 1) if isinstance(node, ir.TREE_TYPES)
            else ref.formula_robustness(node, cols, 0, n - 1))
    enc = encode(node, sigs, n, maximize=True)
    for name, idx in enc.states.items():
        enc.model.fix(idx, cols[name])
    sol = solve_exact(enc.model)
    assert sol.status in (Status.OPTIMAL, Status.INFEASIBLE)
    got = enc.value(sol.x)
    if math.isinf(want) or math.isinf(got):
        assert got == want
    else:
        assert got == pytest.approx(want, abs=1e-6)


def test_repair_makes_a_past_property_hold():
    import tbtc
    spec = tbtc.loads("signal x, y : real in [0, 1]\n"
                      "tbt main = G (x > 0.5 -> O[0, 2] y > 0.5)")
    trace = {"x": [0.0, 0.0, 0.0, 1.0, 0.0], "y": [1.0, 0.0, 0.0, 0.0, 0.0]}
    assert spec.robustness(trace) < 0
    res = spec.repair(trace, margin=0.25)
    assert spec.robustness(res.trace) >= 0.25 - 1e-6


# --------------------------------------------------------------------- RTAMT
def _rtamt(text: str, cols: dict[str, np.ndarray]) -> np.ndarray:
    rtamt = pytest.importorskip("rtamt", reason="rtamt is not installed")
    spec = rtamt.StlDiscreteTimeOfflineSpecification()
    for name in (*cols, "out"):
        spec.declare_var(name, "float")
    spec.spec = "out = " + text
    spec.parse()
    data = {"time": list(range(len(cols["x"])))} | {k: v.tolist() for k, v in cols.items()}
    return np.array([v for _, v in spec.evaluate(data)], dtype=float)


def _past_formula(rng: np.random.Generator, depth: int) -> tuple[str, str]:
    """A random pure-past formula, as (RTAMT text, tbtc text)."""
    if depth == 0 or rng.random() < 0.25:
        name, op, c = rng.choice(["x", "y"]), rng.choice([">", "<"]), rng.integers(-2, 3) / 2
        atom = f"({name} {op} {c})"
        return atom, atom
    kind = rng.integers(0, 6)
    a, b = _past_formula(rng, depth - 1)
    lo = int(rng.integers(0, 3))
    hi = lo + int(rng.integers(0, 4))
    bounded = rng.random() < 0.7
    iv = f"[{lo},{hi}]" if bounded else ""
    if kind == 0:
        return f"not({a})", f"not ({b})"
    if kind in (1, 2):
        c, d = _past_formula(rng, depth - 1)
        op = "and" if kind == 1 else "or"
        return f"({a}) {op} ({c})", f"({b}) {op} ({d})"
    if kind in (3, 4):
        word = "once" if kind == 3 else "historically"
        return f"{word}{iv}({a})", f"{word}{iv} ({b})"
    c, d = _past_formula(rng, depth - 1)
    return f"({a}) since{iv} ({c})", f"({b}) since{iv} ({d})"


@settings(max_examples=examples(300, 40), deadline=None)
@given(st.integers(0, 10**6))
def test_rtamt_past_time_monitor_agrees_at_every_position(seed):
    """RTAMT's discrete-time offline monitor and §11 coincide on once, historically and
    since (bounded or not), windows cut at position 0 the same way.  They differ on `Y` at
    the first position, where RTAMT's prev is +∞ and §11's −∞ (no previous sample: a strong
    previous, so that `O`'s max ∅ = −∞ and `Y` agree); Y is compared from position 1."""
    rng = np.random.default_rng(seed)
    theirs_text, ours_text = _past_formula(rng, 3)
    n = int(rng.integers(2, 25))
    cols = {"x": np.round(rng.normal(size=n), 1), "y": np.round(rng.normal(size=n), 1)}
    phi = check_text(f"signal x, y : real\ntbt main = {ours_text}").tree().formula
    assert np.array_equal(stl.position_signal(phi, cols), _rtamt(theirs_text, cols)), ours_text


def test_rtamt_previous_agrees_after_the_first_position():
    cols = {"x": np.array([0.5, -1.0, 2.0]), "y": np.zeros(3)}
    ours = stl.position_signal(ir.Previous(ir.Compare(ir.Cmp.GT, X, ir.Num(0.0))), cols)
    theirs = _rtamt("prev(x > 0)", cols)
    assert ours[0] == -INF and theirs[0] == INF
    assert ours[1:].tolist() == theirs[1:].tolist() == [0.5, -1.0]


def _rtamt_online(text: str, cols: dict[str, np.ndarray]) -> list[float]:
    """RTAMT's discrete-time online monitor, one update per sample: φ at the newest position."""
    rtamt = pytest.importorskip("rtamt", reason="rtamt is not installed")
    spec = rtamt.StlDiscreteTimeSpecification()
    for name in cols:
        spec.declare_var(name, "float")
    spec.spec = text
    spec.parse()
    return [float(spec.update(i, [(name, float(col[i])) for name, col in cols.items()]))
            for i in range(len(cols["x"]))]


@settings(max_examples=examples(200, 30), deadline=None)
@given(st.integers(0, 10**6))
def test_rtamt_online_monitor_agrees_with_ours_on_every_prefix(seed):
    """Both online: our monitor of `G φ` (`F φ`) after k samples is min (max) of φ over the
    positions 0 … k − 1, which is RTAMT's online `historically φ` (`once φ`) at time k − 1, φ
    a random pure-past formula as in the offline cross-check above (no `Y`: RTAMT's prev is +∞
    at the first position, ours −∞)."""
    rng = np.random.default_rng(seed)
    theirs_text, ours_text = _past_formula(rng, 3)
    n = int(rng.integers(1, 25))
    cols = {"x": np.round(rng.normal(size=n), 1), "y": np.round(rng.normal(size=n), 1)}
    for ours_op, theirs_op in (("G", "historically"), ("F", "once")):
        import tbtc
        spec = tbtc.loads(f"signal x, y : real\ntbt main = {ours_op} ({ours_text})")
        mon, batch = spec.monitor(), spec.monitor(batch=2)
        theirs = _rtamt_online(f"{theirs_op}({theirs_text})", cols)
        for k in range(n):
            sample = {"x": cols["x"][k], "y": cols["y"][k]}
            got = mon.update(sample)
            both = batch.update(np.array([[cols["x"][k], cols["y"][k]]] * 2))
            assert got == theirs[k] == both[0] == both[1], (ours_text, k)
