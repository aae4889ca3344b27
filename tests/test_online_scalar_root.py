"""tbtc.online.scalar_root: the one-stream float monitor against the reference on every prefix."""
from __future__ import annotations

import numpy as np
import pytest
from budget import examples
from outcome import outcome
from hypothesis import given, settings
from hypothesis import strategies as st

import tbtc
from tbtc import ir
from tbtc.errors import EvaluationError
from tbtc.eval.reference import robustness
from tbtc.online import make_monitor
from tbtc.online.scalar_root import build_root
from tbtc.testing import expressions, traces

DECLS = (ir.SignalDecl("x", ir.SigType.REAL, -2.0, 2.0),
         ir.SignalDecl("y", ir.SigType.REAL, -2.0, 2.0), ir.SignalDecl("b", ir.SigType.BOOL))
BINARY = st.sampled_from([ir.And, ir.Or, ir.Implies, ir.Iff])
WINDOW = st.sampled_from([ir.Eventually, ir.Always])
LO = st.integers(0, 3)


def atoms() -> st.SearchStrategy[ir.Formula]:
    simple = st.builds(ir.Compare, st.sampled_from(list(ir.Cmp)),
                       st.sampled_from(["x", "y"]).map(ir.Var),
                       st.integers(-4, 4).map(lambda v: ir.Num(v / 2)))
    general = st.builds(ir.Compare, st.sampled_from(list(ir.Cmp)),
                        expressions(DECLS, 3, nan_prone=True), expressions(DECLS, 3))
    return st.one_of(simple, st.just(ir.BoolVar("b")), st.builds(ir.BoolConst, st.booleans()),
                     general)


def bounded() -> st.SearchStrategy[ir.Formula]:
    window = LO.flatmap(lambda a: st.tuples(st.just(a), st.integers(a, a + 3)))
    return st.recursive(atoms(), lambda sub: st.one_of(
        st.builds(ir.Not, sub), st.builds(lambda op, a, b: op(a, b), BINARY, sub, sub),
        st.builds(ir.Next, sub),
        st.builds(lambda op, iv, a: op(iv[0], iv[1], a), WINDOW, window, sub),
        st.builds(lambda iv, a, b: ir.Until(iv[0], iv[1], a, b), window, sub, sub)),
        max_leaves=4)


def at_the_root() -> st.SearchStrategy[ir.Formula]:
    """Bounded STL, or an unbounded F/G/U (F G, G F included) over it, under connectives."""
    phi = bounded()
    unbounded = st.one_of(
        st.builds(lambda op, a, f: op(a, None, f), WINDOW, LO, phi),
        st.builds(lambda a, f, g: ir.Until(a, None, f, g), LO, phi, phi),
        st.builds(lambda op, a, inner, c, f: op(a, None, inner(c, None, f)),
                  WINDOW, LO, WINDOW, LO, phi))
    return st.recursive(st.one_of(phi, unbounded), lambda sub: st.one_of(
        st.builds(ir.Not, sub), st.builds(lambda op, a, b: op(a, b), BINARY, sub, sub)),
        max_leaves=3)


def float_trees() -> st.SearchStrategy[ir.Tree]:
    def parallel(sub):
        return st.lists(sub, min_size=1, max_size=3).flatmap(
            lambda kids: st.integers(1, len(kids)).map(lambda m: ir.Parallel(m, tuple(kids))))
    return st.recursive(st.builds(ir.Leaf, at_the_root()), lambda sub: st.one_of(
        parallel(sub), st.builds(ir.Timeout, st.integers(1, 4), sub)), max_leaves=3)


CASES = st.tuples(float_trees().map(lambda t: ir.Spec(DECLS, (ir.TreeDecl("main", t),))),
                  traces(DECLS, min_len=0, max_len=12))


def rows(cols: dict[str, np.ndarray]) -> list[dict[str, float]]:
    return [dict(zip(cols, vs)) for vs in zip(*(c.tolist() for c in cols.values()))]


def prefix(spec: ir.Spec, cols: dict[str, np.ndarray], k: int) -> float:
    return robustness(spec.tree("main"), {n: v[:k] for n, v in cols.items()}, k)


# --------------------------------------------------------------------- the law
@settings(max_examples=examples(600, 150), deadline=None)
@given(CASES)
def test_float_monitor_equals_reference_on_every_prefix(case) -> None:
    spec, cols = case
    mon = make_monitor(spec)
    assert mon._root is not None                      # the float engine, not numpy
    assert mon.value == prefix(spec, cols, 0)
    for k, sample in enumerate(rows(cols), start=1):
        want = outcome(lambda: prefix(spec, cols, k))
        got = outcome(lambda: mon.update(sample))
        assert got == want, (k, got, want)
        if got[0] == "nan":
            return


@settings(max_examples=examples(200, 40), deadline=None)
@given(CASES, st.lists(traces(DECLS, min_len=0, max_len=5), min_size=1, max_size=3))
def test_float_monitor_interval_contains_every_completion(case, completions) -> None:
    spec, cols = case
    mon = make_monitor(spec)
    seen = [mon.interval()]
    for sample in rows(cols):
        if outcome(lambda: mon.update(sample))[0] == "nan":
            break                                      # refused: the prefix stays
        seen.append(mon.interval())
    lo, hi = seen[-1]
    k = mon.length
    for extra in completions:                          # those with a robustness (NaN rule)
        full = {n: np.concatenate([cols[n][:k], extra[n]]) for n in cols}
        got = outcome(lambda: robustness(spec.tree("main"), full, len(full["x"])))
        assert got[0] == "nan" or lo <= got[1] <= hi
    for (a, b), (c, d) in zip(seen, seen[1:]):
        assert a <= c and d <= b                       # intervals only shrink


@pytest.mark.parametrize("text", [
    "par[1](G[0, 1] x > 0, F[0, 1] x > 1, G[0, 6] y > -3)",
    "par[3](F[1, 2] G[0, 1] x > 0, x > 0 U[0, 1] y > 0, G[0, 8] y > -3)",
    "par[2](timeout[2](F[0, 5] x > 0), X X y > 0, F[0, 7] y > 1)",
    "par[1](x < 3 U[0, 1] y > 1, G[0, 8] y > -3)", "par[1](G[0, 1] X x > -1, G[0, 8] y > -3)",
])
def test_float_settled_children_of_par_keep_their_value_while_others_run(text) -> None:
    spec = tbtc.loads(f"signal x, y : real\ntbt main = {text}")
    cols = {"x": np.array([0, 0.5, 2, -2, 2, -2, 1.5, -1.5, 2, -2, 0, 1]),   # extremes late
            "y": np.array([0, 1, -1, 2, -2, 1.5, 0.5, 1, 2, -1, 1, 0])}
    mon = make_monitor(spec)
    for k, sample in enumerate(rows(cols), start=1):
        assert mon.update(sample) == prefix(spec, cols, k), k


# --------------------------------------------------------------------- which trees run on floats
@pytest.mark.parametrize("text, floats", [
    ("G[0, 10] x > 0.5", True), ("F[0, 100] G[0, 20] (x > 0 and y < 1)", True),
    ("(x > 0) U[0, 50] (y > 0.5)", True), ("G (x > 0.5 -> F[0, 10] y > 0.5)", True),
    ("par[2](F G x > 0, G y < 1, timeout[3](X y > 0))", True), ("not F x > 0", True),
    ("F[0, 2] G x > 0", False), ("G (F x > 0 and y > 0)", False),
    ("seq(x > 0, y > 0)", False), ("fallback(x > 0)", False), ("repeat[1, 2](x > 0)", False),
])
def test_float_root_takes_stl_whose_unbounded_operators_are_at_the_root(text, floats) -> None:
    spec = tbtc.loads(f"signal x, y : real\ntbt main = {text}")
    assert (build_root(spec.tree("main"), spec.signal_names) is not None) is floats


# --------------------------------------------------------------------- NaN: the sample is refused
NAN = tbtc.loads("signal x : real\ntbt main = F[0, 3] (G[0, 1] sqrt(x) > 1 or x > 5)")


def test_float_monitor_refuses_a_sample_whose_predicate_is_nan_and_keeps_its_state() -> None:
    mon = make_monitor(NAN)
    assert mon._root is not None                       # the float engine
    for x in (4.0, 9.0):
        mon.update({"x": x})
    with pytest.raises(EvaluationError, match="sample 2: predicate `sqrt.x. > 1` is NaN"):
        mon.update({"x": -1.0})
    with pytest.raises(EvaluationError) as offline:
        robustness(NAN.tree("main"), {"x": np.array([4.0, 9.0, -1.0])})
    assert str(offline.value) == "<string>:2:29: " + offline.value.message + \
        f" ({offline.value.hint})" and offline.value.sample == 2
    assert mon.length == 2 and mon._root is not None   # refused: nothing stepped
    want = robustness(NAN.tree("main"), {"x": np.array([4.0, 9.0, 16.0])})
    assert mon.update({"x": 16.0}) == want
