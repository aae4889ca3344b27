"""tbtc.eval.nan and tbtc.online.guard: the NaN rule (LANGUAGE.md §6), one error everywhere.

A predicate whose value is NaN at any sample of the trace is an error naming the sample
and the predicate; every backend raises the same one (the earliest sample, there the
first predicate in :func:`predicates` order), or all agree on the value.
"""
from __future__ import annotations

import doctest
import math
import pickle

import numpy as np
import pytest
from budget import examples
from hypothesis import given, settings
from hypothesis import strategies as st
from outcome import agree, outcome

import tbtc
from tbtc import ir
from tbtc.codegen import generate_python
from tbtc.errors import EvaluationError
from tbtc.eval import nan, offline
from tbtc.eval.expr import atom_values
from tbtc.eval.reference import robustness as reference
from tbtc.online import guard, make_monitor
from tbtc.testing import expressions, spec_and_trace

X, Y = ir.Var("x"), ir.Var("y")
SIGS = (ir.SignalDecl("x", ir.SigType.REAL, -5.0, 5.0), ir.SignalDecl("y", ir.SigType.REAL))


def gt(e: ir.Expr, v: float = 0.0) -> ir.Compare:
    return ir.Compare(ir.Cmp.GT, e, ir.Num(v))


def sqrt(e: ir.Expr) -> ir.Expr:
    return ir.Call(ir.Func.SQRT, (e,))


def test_doctests_of_the_nan_rule_modules():
    for module in (nan, guard):
        assert doctest.testmod(module).failed == 0


# --------------------------------------------------------------------- order and text
def test_predicates_are_distinct_in_first_occurrence_pre_order():
    p, q, b = gt(X), gt(sqrt(Y)), ir.BoolVar("b")
    tree = ir.Sequence((ir.Leaf(ir.Until(0, None, q, ir.Not(p))),
                        ir.Repeat(0, 1, ir.Leaf(ir.And(b, p))), ir.Leaf(ir.BoolConst(True))))
    assert nan.predicates(tree) == (q, p, b)


def test_predicates_of_a_deep_formula_need_no_recursion():
    phi: ir.Formula = gt(X)
    for _ in range(5000):
        phi = ir.Not(phi)
    assert nan.predicates(phi) == (gt(X),)


@pytest.mark.parametrize("expr, hint", [
    (sqrt(X), "sqrt of a negative number? guard it, e.g. sqrt(max(x, 0))"),
    (ir.Call(ir.Func.LOG, (ir.BinOp(ir.ArithOp.SUB, X, Y),)),
     "log of a negative number? guard it, e.g. log(max(x - y, 1e-9))"),
    (ir.BinOp(ir.ArithOp.POW, X, ir.Num(0.5)),
     "a negative number to a fractional power? guard it, e.g. max(x, 0) ^ 0.5"),
    (ir.BinOp(ir.ArithOp.DIV, X, Y), "0 / 0 or inf / inf? keep the divisor away from 0"),
    (ir.BinOp(ir.ArithOp.SUB, ir.BinOp(ir.ArithOp.MUL, X, Y), ir.BinOp(ir.ArithOp.MUL, Y, X)),
     "an overflow to inf, then inf - inf, 0 * inf or sin(inf)?"),
    (X, "a NaN in the trace? samples must be numbers"),
])
def test_the_error_names_sample_predicate_span_and_a_guard(expr, hint):
    span = ir.Span("s.tbt", 4, 12, 4, 23)
    atom = ir.Compare(ir.Cmp.GT, expr, ir.Num(0.0), span)
    err = nan.nan_error(atom, 3)
    assert isinstance(err, tbtc.errors.TraceError)
    assert (err.sample, err.row, err.stream, err.span, err.hint) == (3, 3, None, span, hint)
    assert err.message == f"sample 3: predicate `{err.predicate}` is NaN"
    assert str(err) == f"s.tbt:4:12: {err.message} ({hint})"
    before, after = nan.message_parts(atom)
    assert before + "3" + after == str(err)
    assert nan.message_parts(ir.Compare(ir.Cmp.GT, expr, ir.Num(0.0)))[0] == "sample "
    assert str(nan.nan_error(atom, 3, stream=2)).startswith("s.tbt:4:12: sample 3 of stream 2: ")


def test_a_long_predicate_is_cut_in_the_message():
    e: ir.Expr = X
    for _ in range(60):
        e = ir.BinOp(ir.ArithOp.ADD, e, Y)
    err = nan.nan_error(gt(sqrt(e)), 0)
    assert err.predicate.endswith("...") and len(err.predicate) <= 72


def test_the_error_survives_a_process_boundary():
    err = nan.nan_error(ir.Compare(ir.Cmp.LT, sqrt(X), Y, ir.Span("a.tbt", 1, 2)), 5, 1)
    back = pickle.loads(pickle.dumps(err))
    assert (str(back), back.sample, back.stream, back.span) == (str(err), 5, 1, err.span)


# --------------------------------------------------------------------- nan_prone
@settings(max_examples=examples(500, 100))
@given(st.sampled_from(list(ir.Cmp)), expressions(SIGS), expressions(SIGS),
       st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=2, max_size=2))
def test_a_predicate_that_is_not_nan_prone_is_never_nan_on_finite_samples(op, a, b, xy):
    atom = ir.Compare(op, a, b)
    if not nan.nan_prone(atom):
        value = atom_values(atom, {"x": np.array([xy[0]]), "y": np.array([xy[1]])}, 1)
        assert not np.isnan(value).any()


def _add(*es: ir.Expr) -> ir.Expr:
    out = es[0]
    for e in es[1:]:
        out = ir.BinOp(ir.ArithOp.ADD, out, e)
    return out


def test_nan_prone_predicates():
    mul = ir.BinOp(ir.ArithOp.MUL, X, Y)
    safe = [ir.Compare(ir.Cmp.EQ, ir.Call(ir.Func.MAX, (X, ir.Neg(Y))),
                       ir.Call(ir.Func.SIN, (X,))),
            gt(_add(X, Y, X)), gt(ir.Call(ir.Func.EXP, (_add(X, Y),))), gt(mul),
            gt(ir.BinOp(ir.ArithOp.MUL, ir.Num(2.0), _add(X, Y))), ir.BoolVar("b")]
    assert not any(nan.nan_prone(a) for a in safe)
    prone = [gt(sqrt(X)), ir.Compare(ir.Cmp.GT, _add(X, Y), _add(Y, X)),
             gt(ir.BinOp(ir.ArithOp.MUL, ir.Num(0.0), ir.Call(ir.Func.EXP, (X,)))),
             gt(ir.BinOp(ir.ArithOp.MUL, mul, X)), gt(ir.Call(ir.Func.SIN, (mul,))),
             gt(ir.BinOp(ir.ArithOp.DIV, X, ir.Num(2.0))),
             ir.Compare(ir.Cmp.GT, ir.BinOp(ir.ArithOp.SUB, ir.Num(math.inf), X),
                        ir.Num(math.inf))]
    assert not nan.nan_prone(gt(ir.Num(math.inf)))          # ∞ − 0 is a value
    assert all(nan.nan_prone(a) for a in prone)


@settings(max_examples=examples(500, 200))
@given(st.sampled_from(list(ir.Cmp)), expressions(SIGS, nan_prone=True),
       expressions(SIGS, nan_prone=True),
       st.lists(st.sampled_from([0.0, -1.0, 1.0, 1e300, -1e300, 2.5]), min_size=2, max_size=2))
def test_nan_prone_is_sound_on_extreme_samples(op, a, b, xy):
    atom = ir.Compare(op, a, b)
    value = atom_values(atom, {"x": np.array([xy[0]]), "y": np.array([xy[1]])}, 1)
    assert nan.nan_prone(atom) or not np.isnan(value).any()


# --------------------------------------------------------------------- every backend alike
def _spec(text: str) -> ir.Spec:
    return tbtc.loads(f"signal x : real\ntbt main = {text}")


def backends(spec: ir.Spec, cols: dict[str, np.ndarray]) -> dict[str, tuple]:
    """The outcome of every backend on the whole trace; monitors on every prefix (the first
    error, or the last value)."""
    tree, n = spec.tree("main"), len(next(iter(cols.values())))
    ns: dict = {}
    exec(generate_python(spec), ns)
    out = {"reference": outcome(lambda: reference(tree, cols, n)),
           "robustness": outcome(lambda: offline.robustness(tree, cols, n)),
           "evaluate": outcome(lambda: offline.evaluate(tree, cols, n, segments=True,
                                                          alternatives=2).robustness),
           "generated": outcome(lambda: ns["robustness"](cols))}
    monitors = {"monitor": make_monitor(spec), "batch": make_monitor(spec, batch=1),
                "generated monitor": ns["Monitor"]()}
    for name, mon in monitors.items():
        got = ("value", mon.value if name != "batch" else float(mon.value[0]))
        for k in range(n):
            row = {s: float(cols[s][k]) for s in spec.signal_names}
            sample = np.array([[row[s] for s in spec.signal_names]]) if name == "batch" else row
            got = outcome(lambda: np.ravel(mon.update(sample))[0])
            if got[0] == "nan":
                break
        out[name] = got
    return out


@pytest.mark.parametrize("text, xs, sample", [
    ("repeat[0, 1](sqrt(x) > 0)", [-1.0], 0),              # crashed in eval/segments.py
    ("seq(x > 0, sqrt(x) > 0)", [1.0, -4.0], 1),           # "satisfied" in eval, nan in ref
    ("G[0, 0] (x > 0 and log(x + 3) > 0)", [1.0, 2.0, -4.0], 2),   # no window reads it
    ("par[1](timeout[1](sqrt(x) > 1), F x > 3)", [4.0, 2.0, -4.0], 2),   # past the timeout
    ("repeat[0, 0](x ^ 0.5 > 1)", [4.0, -4.0], 1),         # a child that is never stepped
    ("F[0, 1] (x / (x - 1) > 0 and x / x > 0)", [2.0, 1.0, 0.0], 2),   # 1 / 0 is inf; 0 / 0
])
def test_issue_examples_raise_the_same_error_in_every_backend(text, xs, sample):
    out = backends(_spec(text), {"x": np.array(xs)})
    first = out["reference"]
    assert first[0] == "nan" and first[1] == sample, first
    assert all(o == first for o in out.values()), out


@pytest.mark.parametrize("text, xs", [
    ("log(x) > 0", [0.0, 1.0]),                # −∞ is a value
    ("x / x > 0 or x > 5", [3.0]),             # 1
    ("G sqrt(max(x, 0)) > 0", [4.0, -1.0]),    # the guard the hint suggests
])
def test_infinite_predicates_and_guarded_ones_are_values(text, xs):
    out = backends(_spec(text), {"x": np.array(xs)})
    assert all(agree(o, out["reference"]) for o in out.values()) and \
        out["reference"][0] == "value", out


@settings(max_examples=examples(120, 40), deadline=None)
@given(spec_and_trace(max_depth=3, max_len=8, nan_prone=True))
def test_every_backend_raises_the_same_nan_error_or_agrees(case):
    spec, cols = case
    if not cols:
        return
    out = backends(spec, cols)
    want = out["reference"]
    for name, got in out.items():
        assert agree(got, want, 1e-9), (name, got, want)


# --------------------------------------------------------------------- online specifics
def test_a_spec_whose_predicates_cannot_be_nan_has_no_guard():
    spec = tbtc.loads("signal x, y : real\nsignal b : bool\n"
                      "tbt main = G (x > 0.5 and abs(x - y) < 1 or b)")
    assert make_monitor(spec)._guard is None and make_monitor(spec, batch=3)._guard is None
    assert make_monitor(_spec("G sqrt(x) > 1"))._guard is not None


def test_a_refused_sample_leaves_the_monitor_as_it_was():
    spec = _spec("F[0, 3] (sqrt(x) > 1)")
    mon = make_monitor(spec)
    assert mon.update({"x": 0.25}) == -0.5
    with pytest.raises(EvaluationError, match="sample 1"):
        mon.update({"x": -1.0})
    assert mon.length == 1 and mon.update({"x": 9.0}) == 2.0
    assert [s.robustness for s in mon.segments()] == [2.0]


def test_a_batch_names_the_lowest_stream_and_ignores_masked_rows():
    spec = _spec("G (sqrt(x) > 1)")
    mon = make_monitor(spec, batch=3)
    mon.update(np.array([[4.0], [9.0], [16.0]]))
    with pytest.raises(EvaluationError) as err:
        mon.update(np.array([[4.0], [-1.0], [-1.0]]))
    assert (err.value.sample, err.value.stream) == (1, 1)
    assert "sample 1 of stream 1: predicate `sqrt(x) > 1` is NaN" in str(err.value)
    assert mon.lengths.tolist() == [1, 1, 1]            # refused: no stream moved
    mask = np.array([True, False, True])
    mon.update(np.array([[4.0], [-1.0], [25.0]]), mask)  # the masked-out NaN is not read
    assert mon.lengths.tolist() == [2, 1, 2] and mon.value.tolist() == [1.0, 2.0, 3.0]


def test_repair_reads_the_trace_robustness_under_the_same_rule():
    from tbtc.milp.repair import repair

    spec = tbtc.loads("signal x : real in [-5, 5]\nsignal d : real\n"
                      "tbt main = G (x > sqrt(d))")
    with pytest.raises(EvaluationError, match="sample 1: predicate `x > sqrt.d.` is NaN"):
        repair(spec, {"x": np.array([1.0, 2.0]), "d": np.array([0.0, -1.0])})


def test_the_encoder_names_a_predicate_that_fixed_data_make_nan():
    from tbtc.milp.encode import encode

    spec = tbtc.loads("signal x : real in [-5, 5]\nsignal d : real\n"
                      "tbt main = G (x > sqrt(d) + 1)")
    with pytest.raises(EvaluationError, match="sample 2: predicate `x > sqrt.d. . 1` is NaN"):
        encode(spec.tree("main"), spec.signals, 3, fixed={"d": np.array([1.0, 4.0, -1.0])})


def test_the_nan_message_of_a_doubling_macro_is_short():
    """e_i = e_{i-1} + e_{i-1}: 2^39 terms written out; the message shows its first ones."""
    lines = ["signal x : real", "let e0 = sqrt(x)"]
    lines += [f"let e{i} = e{i - 1} + e{i - 1}" for i in range(1, 40)]
    spec = tbtc.loads("\n".join(lines + ["tbt main = F e39 > 0"]))
    with pytest.raises(EvaluationError) as err:
        spec.robustness({"x": np.array([1.0, -1.0])})
    text = str(err.value)
    assert "sample 1" in text and "sqrt(x) + sqrt(x)" in text and len(text) < 400
