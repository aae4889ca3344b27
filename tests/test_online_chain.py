"""tbtc.online.chain: sequences and fallbacks as ends streams, against the reference."""
from __future__ import annotations

import math

import numpy as np
import pytest
from budget import examples
from hypothesis import given, settings
from hypothesis import strategies as st

import tbtc
from tbtc.eval.reference import robustness
from tbtc.online import make_monitor
from tbtc.online.chain import (AllModeEnds, AlwaysLeaf, BoundedLeaf, EventuallyLeaf, NestedLeaf,
                               UntilLeaf, build_ends)

HEADER = "signal x, y : real in [-2, 2]\n"
# leaves of every ends kind: bounded (BoundedLeaf), F over bounded (EventuallyLeaf), the rest
LEAVES = ["x > 0", "y < 0.5", "G[0, 2] x > -0.5", "F[1, 3] y > 0", "X x > 0",
          "F x > 1", "F[2, inf] (x > 0 and y < 1)", "G y > -1", "x > 0 U[0, 2] y > 0",
          "F G x > 0", "true", "false", "G[1, inf] x > -1", "G F y > 0",
          "F[1, inf] G[2, inf] x > 0", "G[2, inf] F y > 1", "G G[1, inf] (y > 0 or x < 0)",
          "F F[1, inf] x > 0.5", "G (F[0, 1] x > 0)", "G[0, 1] F y > 0", "x > -1 U y > 1",
          "F[0, 1] x > 0 U[2, inf] X y > 0"]


def _trees() -> st.SearchStrategy[str]:
    def extend(inner: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
        two = st.lists(inner, min_size=2, max_size=3).map(", ".join)
        return st.one_of(
            two.map(lambda s: f"seq({s})"), two.map(lambda s: f"fallback({s})"),
            inner.map(lambda s: f"fallback({s})"),
            two.map(lambda s: f"par[1]({s})"), two.map(lambda s: f"par[2]({s})"),
            inner.map(lambda s: f"timeout[2]({s})"), inner.map(lambda s: f"repeat[0, 2]({s})"),
            inner.map(lambda s: f"repeat[2, 3]({s})"), inner.map(lambda s: f"repeat[1, inf]({s})"),
            inner.map(lambda s: f"repeat[2, inf]({s})"))
    return st.recursive(st.sampled_from(LEAVES), extend, max_leaves=5)


def _trace(length: int, least: int = 0) -> st.SearchStrategy[list[tuple[float, float]]]:
    value = st.integers(-4, 4).map(lambda v: v / 2)
    return st.lists(st.tuples(value, value), min_size=least, max_size=length)


def same(a: float, b: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return a == b or abs(a - b) <= 1e-9 * max(1.0, abs(a), abs(b))


@settings(max_examples=examples(1000, 100), deadline=None)
@given(_trees(), _trace(10))
def test_online_seq_and_fallback_trees_equal_offline_on_every_prefix(text, trace) -> None:
    spec = tbtc.loads(HEADER + f"tbt main = {text}")
    mon = make_monitor(spec)
    xs = np.array([s[0] for s in trace])
    ys = np.array([s[1] for s in trace])
    for k, (x, y) in enumerate(trace, start=1):
        got = mon.update({"x": x, "y": y})
        want = robustness(spec.tree("main"), {"x": xs[:k], "y": ys[:k]}, k)
        assert same(got, want), (text, k, got, want)


@settings(max_examples=examples(200, 30), deadline=None)
@given(_trees(), st.lists(_trace(6, least=6), min_size=2, max_size=3))
def test_online_batched_chains_equal_single_streams(text, traces) -> None:
    spec = tbtc.loads(HEADER + f"tbt main = {text}")
    batch = make_monitor(spec, batch=len(traces))
    singles = [make_monitor(spec) for _ in traces]
    data = np.array(traces)                            # (N, 6, 2)
    for k in range(6):
        got = batch.update(data[:, k])
        for j, mon in enumerate(singles):
            assert same(got[j], mon.update(data[j, k]))


def test_online_ends_kind_follows_the_leaf() -> None:
    def kind(text: str) -> type:
        return type(build_ends(tbtc.loads(HEADER + f"tbt main = {text}").tree("main"), 1))
    assert kind("G[0, 3] x > 0") is BoundedLeaf
    assert kind("F[1, inf] G[0, 2] x > 0") is EventuallyLeaf
    assert kind("G[1, inf] F[0, 2] x > 0") is AlwaysLeaf
    assert kind("G G[1, inf] x > 0") is AlwaysLeaf
    assert kind("F F x > 0") is EventuallyLeaf
    assert kind("F G x > 0") is NestedLeaf and kind("G[2, inf] F x > 0") is NestedLeaf
    assert kind("x > 0 U y > 0") is UntilLeaf and kind("x > 0 U[1, inf] F[0, 2] y > 0") is UntilLeaf
    assert kind("G (F x > 0 and y > 0)") is AllModeEnds and kind("x > 0 U F y > 0") is AllModeEnds


def test_online_seq_at_the_root_reaches_then_stays() -> None:
    spec = tbtc.loads(HEADER + "tbt main = seq(x > 1, F y > 1)")
    mon = make_monitor(spec)
    got = [mon.update({"x": x, "y": y}) for x, y in [(2, 0), (0, 0), (0, 1.5), (0, 0)]]
    assert got == [-math.inf, -1.0, 0.5, 0.5]


def test_online_repeat_and_unbounded_leaves_keep_no_state_that_grows_per_step() -> None:
    from test_online import _ops
    from tbtc.online.tree import RepeatOp, SequenceOp
    for text in ("repeat[1, inf](seq(x > 0, F[0, 2] y > 0))", "repeat[2, 4](fallback(x > 0, y < 0))",
                 "seq(x > 1, G y > 0)", "fallback(seq(x > 0, F G y > 0), G[1, inf] F y > 1)",
                 "seq(x > 1, x > 0 U[2, inf] y > 0)"):
        mon = make_monitor(tbtc.loads(HEADER + f"tbt main = {text}"))
        kinds = {type(op) for op in _ops(mon._cohort.root)}
        assert not kinds & {AllModeEnds, RepeatOp, SequenceOp}, (text, kinds)


@pytest.mark.parametrize("text", ["seq(G x > 1, x > -1 U y > 1)",
                                  "seq(G x > 1, x > -1 U[1, inf] y > 1)",
                                  "seq(x > 1, fallback(y > 5, x > -1 U X y > 1))"])
def test_online_until_leaf_asks_its_left_operand_from_each_start(text) -> None:
    spec = tbtc.loads(HEADER + f"tbt main = {text}")
    xs = np.array([2.0, 2.0, -2.0, 0.0, 0.0, 2.0, -2.0, 0.0])   # φ fails between the starts
    ys = np.array([0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 2.0])     # and ψ's peaks
    mon = make_monitor(spec)
    for k in range(1, len(xs) + 1):
        got = mon.update({"x": xs[k - 1], "y": ys[k - 1]})
        assert got == robustness(spec.tree("main"), {"x": xs[:k], "y": ys[:k]}, k), k
