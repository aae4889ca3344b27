"""tbtc.eval.stl (and its window primitives) against the reference evaluator and RTAMT."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from budget import examples
from tbtc import ir
from tbtc.eval import reference as ref
from tbtc.eval import stl
from tbtc.eval.windows import clamp_scan, reverse_clamp_scan, sliding
from tbtc.testing import formulas, signals, traces

INF = math.inf
X, Y = ir.Var("x"), ir.Var("y")


def same(a: float, b: float) -> bool:
    """Equal to 1e-9 relative, or the same infinity."""
    if math.isinf(a) or math.isinf(b):
        return a == b
    return abs(a - b) <= 1e-9 * max(1.0, abs(a), abs(b))


def gt(e, c):
    return ir.Compare(ir.Cmp.GT, e, ir.Num(c))


def lt(e, c):
    return ir.Compare(ir.Cmp.LT, e, ir.Num(c))


def length_of(cols):
    return len(next(iter(cols.values())))


cases = signals().flatmap(lambda s: st.tuples(formulas(s, 4), traces(s, 1, 12)))


# --------------------------------------------------------------------- vs the reference
@settings(max_examples=examples(360, 150))
@given(cases)
def test_robustness_signal_equals_reference_at_every_position(case):
    phi, cols = case
    n = length_of(cols)
    r = stl.robustness_signal(phi, cols)
    for i in range(n):
        assert same(r[i], ref.formula_robustness(phi, cols, i, n - 1)), (phi, i)


@settings(max_examples=examples(200, 100))
@given(cases)
def test_truncated_families_equal_reference_on_every_segment(case):
    phi, cols = case
    n = length_of(cols)
    sig = stl.Signals(cols, n)
    table = stl.robustness_table(phi, sig)
    for lo in range(n):
        prefix = stl.prefix_robustness(phi, sig, lo)
        for hi in range(n):
            want = ref.formula_robustness(phi, cols, lo, hi)
            assert same(table[lo, hi], want), (phi, lo, hi)
            if hi >= lo:
                assert same(prefix[hi - lo], want), (phi, lo, hi)
                assert same(stl.truncated_robustness(phi, sig, lo, hi), want)
    for hi in range(n):
        suffix = stl.suffix_robustness(phi, sig, hi)
        assert all(same(suffix[lo], table[lo, hi]) for lo in range(hi + 1))


@settings(max_examples=examples(200, 150))
@given(cases)
def test_empty_robustness_is_the_value_on_the_empty_trace(case):
    phi, cols = case
    assert same(stl.empty_robustness(phi), ref.formula_robustness(phi, cols, 1, 0))


@settings(max_examples=examples(200, 150))
@given(cases)
def test_truncation_changes_nothing_beyond_the_horizon(case):
    phi, cols = case
    h = stl.horizon(phi)
    n = length_of(cols)
    if h == math.inf:
        return
    r = stl.robustness_signal(phi, cols)
    for lo in range(n):
        for hi in range(lo + h, n):
            assert same(ref.formula_robustness(phi, cols, lo, hi), r[lo])


# --------------------------------------------------------------------- hand-written cases
def test_empty_trace_values_follow_the_definitions():
    p = gt(X, 0.0)
    assert stl.empty_robustness(ir.Always(0, None, p)) == INF
    assert stl.empty_robustness(ir.Eventually(0, None, p)) == -INF
    assert stl.empty_robustness(ir.Not(p)) == INF
    assert stl.empty_robustness(ir.BoolConst(True)) == INF
    assert stl.empty_robustness(ir.Always(0, 3, p)) == -INF
    assert stl.empty_robustness(ir.Until(0, None, p, p)) == -INF


def test_bounded_always_needs_every_sample_of_its_window():
    p = gt(X, 0.0)
    cols = {"x": np.ones(11)}
    assert stl.robustness_signal(ir.Always(0, 10, p), cols).tolist() == [1.0] + [-INF] * 10
    assert stl.robustness_signal(ir.Eventually(0, 10, p), cols).tolist() == [1.0] * 11


def test_one_sample_trace():
    cols = {"x": np.array([2.0]), "y": np.array([0.0])}
    p, q = gt(X, 0.0), gt(Y, -1.0)
    assert stl.robustness_signal(ir.Next(p), cols).tolist() == [-INF]
    assert stl.robustness_signal(ir.Until(0, 2, p, q), cols).tolist() == [1.0]
    assert stl.robustness_signal(ir.Until(1, 2, p, q), cols).tolist() == [-INF]
    assert stl.robustness_signal(ir.Always(0, None, p), cols).tolist() == [2.0]
    assert stl.truncated_robustness(ir.Always(0, None, p), cols, 1, 0) == INF


def test_long_windows_are_clamped_exactly():
    x = np.array([3.0, -1.0, 2.0, 5.0])
    p = gt(X, 0.0)
    assert stl.robustness_signal(ir.Eventually(2, 10**9, p), {"x": x}).tolist() == \
        [5.0, 5.0, -INF, -INF]
    phi = ir.Until(1, 10**9, ir.BoolConst(True), p)
    assert [ref.formula_robustness(phi, {"x": x}, i, 3) for i in range(4)] == \
        stl.robustness_signal(phi, {"x": x}).tolist()


# --------------------------------------------------------------------- the primitives
@settings(max_examples=examples(400, 200))
@given(st.lists(st.integers(-3, 3).map(float), min_size=1, max_size=30),
       st.integers(0, 35), st.integers(0, 35), st.sampled_from([-INF, INF, 0.0]))
def test_sliding_window_equals_a_direct_scan(xs, a, w, fill):
    x = np.array(xs)[:, None]
    b = a + w
    padded = list(xs) + [fill] * (b + 1)
    for op, red in ((np.maximum, max), (np.minimum, min)):
        got = sliding(x, a, b, fill, op)[:, 0].tolist()
        assert got == [red(padded[r + a:r + b + 1]) for r in range(len(xs))]


@settings(max_examples=examples(400, 200))
@given(st.lists(st.tuples(st.integers(-3, 3), st.integers(-3, 3)), min_size=1, max_size=40))
def test_clamp_scan_solves_the_max_min_recurrence(pairs):
    a = np.array([float(p) for p, _ in pairs])
    b = np.array([float(q) for _, q in pairs])
    x, want = -INF, []
    for ai, bi in zip(a, b):
        x = max(ai, min(bi, x))
        want.append(x)
    assert clamp_scan(a, b).tolist() == want
    x, back = -INF, []
    for ai, bi in zip(a[::-1], b[::-1]):
        x = max(ai, min(bi, x))
        back.append(x)
    assert reverse_clamp_scan(a, b).tolist() == back[::-1]


# --------------------------------------------------------------------- RTAMT
def _rtamt(text: str, cols: dict[str, np.ndarray]) -> np.ndarray:
    rtamt = pytest.importorskip("rtamt", reason="rtamt is not installed")
    spec = rtamt.StlDiscreteTimeOfflineSpecification()
    for name in (*cols, "out"):
        spec.declare_var(name, "float")
    spec.spec = "out = " + text
    spec.parse()
    data = {"time": list(range(length_of(cols)))} | {k: v.tolist() for k, v in cols.items()}
    return np.array([v for _, v in spec.evaluate(data)], dtype=float)


RTAMT_CASES = [
    ("always[0,4](x > 0.5)", ir.Always(0, 4, gt(X, 0.5)), 4),
    ("eventually[1,6](always[0,2]((x > 0) and (y < 1)))",
     ir.Eventually(1, 6, ir.Always(0, 2, ir.And(gt(X, 0.0), lt(Y, 1.0)))), 8),
    ("(x > 0) until[0,5] (y > 0.5)", ir.Until(0, 5, gt(X, 0.0), gt(Y, 0.5)), 5),
    ("(x > 0) until[2,5] (y > 0.5)", ir.Until(2, 5, gt(X, 0.0), gt(Y, 0.5)), 5),
    ("always((x > -1.5) or (y < 1))", ir.Always(0, None, ir.Or(gt(X, -1.5), lt(Y, 1.0))), 0),
    ("eventually[0,3](x > 0) implies always[0,2](y < 1)",
     ir.Implies(ir.Eventually(0, 3, gt(X, 0.0)), ir.Always(0, 2, lt(Y, 1.0))), 3),
]


@pytest.mark.parametrize("text, phi, fit", RTAMT_CASES, ids=[c[0] for c in RTAMT_CASES])
@settings(max_examples=examples(300, 30))
@given(st.integers(0, 10**6))
def test_rtamt_agrees_where_the_windows_fit(text, phi, fit, seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(fit + 2, 40))       # RTAMT needs two samples
    cols = {"x": np.round(rng.normal(size=n), 1), "y": np.round(rng.normal(size=n), 1)}
    ours = stl.robustness_signal(phi, cols)
    theirs = _rtamt(text, cols)
    # Unbounded operators reach the end of the trace, where RTAMT cuts windows;
    # compare an unbounded formula only when its operand has no window at all.
    check = n if fit == 0 else n - fit
    assert np.allclose(ours[:check], theirs[:check], rtol=1e-9, atol=1e-12)
