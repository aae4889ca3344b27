"""The generated step of ``G φ`` / ``F φ`` over a pure-past φ (tbtc.online.past_fused): on
every prefix the monitor's value is the reference evaluator's, exactly, the interval holds it,
a NaN predicate is the same error at the same sample, and a restored monitor goes on as the
live one does."""
from __future__ import annotations

import math

import numpy as np
import pytest
from budget import examples
from hypothesis import given, settings
from hypothesis import strategies as st
from outcome import agree, check_restore, outcome

import tbtc
from tbtc import ir
from tbtc.errors import TraceError
from tbtc.eval.reference import robustness
from tbtc.online import make_monitor
from tbtc.online.past_fused import FoldPastRoot, PastStep, past_step
from tbtc.samples import SampleReader
from tbtc.testing import formulas, signals, traces

_LO = st.integers(0, 3)
_IV = _LO.flatmap(lambda lo: st.tuples(st.just(lo), st.none() | st.integers(lo, lo + 4)))


def pure_past(atoms: st.SearchStrategy[ir.Formula]) -> st.SearchStrategy[ir.Formula]:
    """Past operators and connectives over atoms, at least one past operator at the top."""
    def extend(sub):
        binary = st.sampled_from([ir.And, ir.Or, ir.Implies, ir.Iff])
        return st.one_of(
            st.builds(ir.Not, sub),
            st.builds(lambda op, a, b: op(a, b), binary, sub, sub),
            st.builds(ir.Previous, sub),
            st.builds(lambda op, iv, a: op(iv[0], iv[1], a),
                      st.sampled_from([ir.Once, ir.Historically]), _IV, sub),
            st.builds(lambda iv, a, b: ir.Since(iv[0], iv[1], a, b), _IV, sub, sub))
    past = st.recursive(atoms, extend, max_leaves=6)
    top = st.one_of(
        st.builds(ir.Previous, past),
        st.builds(lambda op, iv, a: op(iv[0], iv[1], a),
                  st.sampled_from([ir.Once, ir.Historically]), _IV, past),
        st.builds(lambda iv, a, b: ir.Since(iv[0], iv[1], a, b), _IV, past, past))
    return st.one_of(top, st.builds(ir.Implies, atoms, top))    # G (request -> O ack)


def _case(nan_prone: bool):
    return signals(max_real=2, max_bool=1).flatmap(lambda s: st.tuples(
        st.builds(lambda op, lo, phi: ir.Spec(tuple(s), (ir.TreeDecl("main", ir.Leaf(
            op(lo, None, phi))),)), st.sampled_from([ir.Always, ir.Eventually]),
            st.integers(0, 2), pure_past(formulas(s, 0, nan_prone))),
        traces(s, min_len=0, max_len=14)))


CASES = st.one_of(_case(False), _case(True))


def _rows(spec: ir.Spec, cols: dict[str, np.ndarray]) -> np.ndarray:
    n = len(next(iter(cols.values())))
    return np.stack([cols[s] for s in spec.signal_names], axis=1).reshape(n, len(spec.signals))


def _want(spec: ir.Spec, cols: dict[str, np.ndarray], k: int) -> float:
    return robustness(spec.tree("main"), {name: v[:k] for name, v in cols.items()}, k)


@settings(max_examples=examples(125, 80), deadline=None)
@given(CASES)
def test_the_generated_past_step_equals_the_reference_on_every_prefix(case) -> None:
    spec, cols = case
    mon = make_monitor(spec)
    assert isinstance(mon._root, FoldPastRoot)
    assert mon.value == _want(spec, cols, 0)
    for k, row in enumerate(_rows(spec, cols), start=1):
        sample = dict(zip(spec.signal_names, row.tolist()))
        want = outcome(lambda: _want(spec, cols, k))
        got = outcome(lambda: mon.update(sample))
        assert agree(got, want, 0.0), (k, got, want, mon._root.source)
        if got[0] == "nan":
            return
        lo, hi = mon.interval()
        assert lo <= got[1] <= hi


@settings(max_examples=examples(100, 40), deadline=None)
@given(CASES, st.integers(0, 14))
def test_a_restored_generated_past_step_goes_on_as_the_live_one(case, cut) -> None:
    spec, cols = case
    data = _rows(spec, cols)
    cut = min(cut, len(data))
    check_restore(spec, data, cut, make_monitor(spec, keep_samples=False))


@pytest.mark.parametrize("bad", [{"x": 0.5}, {"x": math.nan, "y": 0.0}, {"x": "abc", "y": 0.0},
                                 {"x": np.float64(math.inf), "y": 0.0}, {"x": True, "y": 0.0},
                                 {"x": 0.5, "y": 10 ** 400}, {"x": 3.5, "y": 0.0}])
def test_a_bad_sample_is_refused_with_the_rules_message_and_the_state_kept(bad) -> None:
    """The hot path of Monitor.update reads a dict of numbers; anything else is the careful
    path's error, before anything steps."""
    spec = tbtc.loads("signal x, y : real in [-1, 2]\ntbt main = G (x > 0.5 -> O[0, 3] y > 0.5)")
    mon, good = make_monitor(spec), [{"x": 1.0, "y": 0.0}, {"x": np.float64(0.25), "y": 1}]
    for s in good:
        mon.update(s)
    value, k = mon.value, mon.length
    with pytest.raises(TraceError) as want:
        SampleReader(spec.signals).values(bad, k)
    with pytest.raises(TraceError) as got:
        mon.update(bad)
    assert str(got.value) == str(want.value)
    assert (mon.value, mon.length) == (value, k)
    cols = {"x": np.array([1.0, 0.25, 1.5]), "y": np.array([0.0, 1.0, 0.0])}
    assert mon.update({"x": 1.5, "y": 0.0}) == _want(spec, cols, 3)


# ------------------------------------------- one table, two spellings: floats and numpy arrays
STEP_CASES = signals(max_real=2, max_bool=1).flatmap(lambda s: st.tuples(
    st.just(tuple(s)), pure_past(formulas(s, 0)), traces(s, min_len=1, max_len=12)))


@settings(max_examples=examples(100, 30), deadline=None)
@given(STEP_CASES)
def test_the_float_and_numpy_steps_of_one_table_equal_the_reference_at_each_new_position(
        case) -> None:
    """The step printed from STEPS for floats (past_step, one stream) and for arrays
    (PastStep, a cohort of three streams and one of one) gives, as each sample arrives, the
    reference's value of the formula at that newest position, exactly."""
    sigs, phi, cols = case
    names = [s.name for s in sigs]
    data = np.stack([np.asarray(cols[n], dtype=np.float64) for n in names], axis=1)
    streams = [np.roll(data, j, axis=0) for j in range(3)]
    one, _, source = past_step(phi, {n: i for i, n in enumerate(names)})
    batch, single = PastStep(phi, 3), PastStep(phi, 1)
    for k in range(1, len(data) + 1):
        want = [outcome(lambda s=s: robustness(ir.Eventually(k - 1, k - 1, phi),
                                               {n: s[:k, i] for i, n in enumerate(names)}, k))
                for s in streams]
        if any(w[0] != "value" or math.isnan(w[1]) for w in want):
            return                                   # the NaN rule: the monitor's guard
        got = one(k, streams[0][k - 1].tolist())
        batch.step(k, {n: np.array([s[k - 1, i] for s in streams]) for i, n in enumerate(names)})
        single.step(k, dict(zip(names, streams[0][k - 1].tolist())))
        assert got == want[0][1], (k, got, want[0], source)
        assert batch.sig.at(k - 1).tolist() == [w[1] for w in want], (k, batch.source)
        assert single.sig.at(k - 1).tolist() == [want[0][1]], (k, single.source)
