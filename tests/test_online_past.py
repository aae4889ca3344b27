"""Online monitors of past-time operators (LANGUAGE.md §11, tbtc.online.past): the value is
the offline value of every prefix, single-stream and batched, and the interval is sound."""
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
from tbtc.eval.reference import robustness
from tbtc.online import make_monitor
from tbtc.testing import formulas, signals, trees, traces


def _spec(decls, tree: ir.Tree) -> ir.Spec:
    return ir.Spec(tuple(decls), (ir.TreeDecl("main", tree),))


def _leaf_specs(nan_prone: bool = False):
    """A leaf of a random formula mixing past and future operators."""
    return signals(max_real=2, max_bool=1).flatmap(lambda s: st.tuples(
        formulas(s, 3, nan_prone, past=True).map(lambda f: _spec(s, ir.Leaf(f))),
        traces(s, min_len=0, max_len=10)))


# trees with past leaves anywhere (those that may start later: tests/test_online_clipped.py)
TREE_SPECS = signals(max_real=2, max_bool=1).flatmap(lambda s: st.tuples(
    trees(s, max_depth=2, formula_depth=2, past=True).map(lambda t: _spec(s, t)),
    traces(s, min_len=0, max_len=8)))
SPECS = st.one_of(_leaf_specs(), _leaf_specs(nan_prone=True), TREE_SPECS)


def rows(spec: ir.Spec, cols: dict[str, np.ndarray]) -> np.ndarray:
    n = len(next(iter(cols.values())))
    return np.stack([cols[s] for s in spec.signal_names], axis=1).reshape(n, len(spec.signals))


def expected(spec: ir.Spec, cols: dict[str, np.ndarray], k: int) -> float:
    return robustness(spec.tree("main"), {name: v[:k] for name, v in cols.items()}, k)


def same(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))


@settings(max_examples=examples(180, 80), deadline=None)
@given(SPECS)
def test_online_equals_offline_on_every_prefix_with_past_operators(case) -> None:
    """Exactly (==): max and min select, so the online value is the offline one; a NaN
    predicate is the same error at the same sample."""
    spec, cols = case
    mon = make_monitor(spec)
    assert same(mon.value, expected(spec, cols, 0))
    for k, row in enumerate(rows(spec, cols), start=1):
        want = outcome(lambda: expected(spec, cols, k))
        got = outcome(lambda: mon.update(row))
        assert agree(got, want, 0.0), (k, got, want)
        if got[0] == "nan":
            return
        lo, hi = mon.interval()
        assert lo <= got[1] <= hi


@settings(max_examples=examples(120, 40), deadline=None)
@given(signals(max_real=2, max_bool=1).flatmap(lambda s: st.tuples(
    st.one_of(formulas(s, 3, past=True).map(lambda f: _spec(s, ir.Leaf(f))),
              trees(s, max_depth=2, formula_depth=2, past=True).map(lambda t: _spec(s, t))),
    st.lists(traces(s, min_len=7, max_len=7), min_size=1, max_size=4))))
def test_online_batched_equals_offline_on_every_prefix_with_past_operators(case) -> None:
    spec, batch = case
    mon = make_monitor(spec, batch=len(batch))
    data = np.stack([rows(spec, c) for c in batch], axis=1)       # (k, N, signals)
    for k in range(data.shape[0]):
        got = mon.update(data[k])
        for j, cols in enumerate(batch):
            assert same(got[j], expected(spec, cols, k + 1)), (k, j)


@settings(max_examples=examples(120, 50), deadline=None)
@given(signals(max_real=2, max_bool=1).flatmap(lambda s: st.tuples(
    formulas(s, 3, past=True).map(lambda f: _spec(s, ir.Leaf(f))),
    traces(s, min_len=0, max_len=7),
    st.lists(traces(s, min_len=0, max_len=5), min_size=1, max_size=3))))
def test_online_interval_contains_every_completion_with_past_operators(case) -> None:
    spec, prefix, completions = case
    mon = make_monitor(spec)
    seen = []
    for row in rows(spec, prefix):
        mon.update(row)
        seen.append(mon.interval())
    lo, hi = mon.interval()
    for extra in completions:
        full = {n: np.concatenate([prefix[n], extra[n]]) for n in prefix}
        r = robustness(spec.tree("main"), full, len(full[spec.signal_names[0]]))
        assert lo <= r <= hi or math.isnan(r)
    for (a, b), (c, d) in zip(seen, seen[1:]):
        assert a <= c and d <= b


def test_a_request_without_a_recent_acknowledgement_is_violated_at_once() -> None:
    spec = tbtc.loads("signal req, ack : bool\ntbt main = G (req -> O[0, 2] ack)")
    mon = spec.monitor()
    for req, ack in [(0, 0), (0, 1), (1, 0), (1, 0)]:
        mon.update({"req": req, "ack": ack})
    assert mon.verdict == "undecided"
    mon.update({"req": 1, "ack": 0})            # the ack at sample 1 is 3 samples back
    assert (mon.value, mon.verdict) == (-1.0, "violated")


def test_a_bounded_future_over_a_past_window_settles_after_its_horizon() -> None:
    spec = tbtc.loads("signal x : real in [-5, 5]\ntbt main = F[0, 3] H[0, 1] x > 0")
    mon = spec.monitor()
    for v in [1.0, -1.0, 2.0, 3.0]:
        mon.update({"x": v})
    assert mon.interval() == (2.0, 2.0) and mon.verdict == "satisfied"


def test_past_leaves_under_par_timeout_and_a_first_seq_child_are_monitored() -> None:
    spec = tbtc.loads("signal x : real\ntbt main = seq(par[1](H[0, 1] x > 0, timeout[3](O x > 2)), "
                      "F x > 5)")
    mon = spec.monitor()
    xs = [1.0, 3.0, -1.0, 6.0]
    for k, v in enumerate(xs, start=1):
        assert mon.update({"x": v}) == spec.robustness({"x": xs[:k]})


def test_masked_updates_and_resets_of_a_batch_follow_each_stream() -> None:
    """A split cohort copies the past operators' state (deques, running extrema, since)."""
    spec = tbtc.loads("signal x, y : real\ntbt main = G (x > 0 -> (y > 0 S[1, 3] x > 1)) and "
                      "F[0, 2] O[1, 2] y > 0")
    rng = np.random.default_rng(7)
    data = np.round(rng.normal(size=(12, 3, 2)), 1)
    mon = spec.monitor(batch=3)
    seen: list[list[np.ndarray]] = [[], [], []]
    for k in range(12):
        mask = np.array([True, k % 2 == 0, k % 3 != 1])
        if k == 6:
            mon.reset(np.array([False, False, True]))
            seen[2] = []
        got = mon.update(data[k], mask)
        for j in range(3):
            if mask[j]:
                seen[j].append(data[k, j])
            trace = {"x": np.array([r[0] for r in seen[j]]), "y": np.array([r[1] for r in seen[j]])}
            assert got[j] == robustness(spec.tree("main"), trace, len(seen[j])), (k, j)


@settings(max_examples=examples(150, 40), deadline=None)
@given(SPECS, st.integers(0, 10))
def test_a_restored_monitor_of_past_operators_goes_on_exactly_as_the_uninterrupted_one(
        case, cut) -> None:
    """Monitor.state()/restore (issue 19) with the past operators' deques, running extrema
    and shared rows: the restored monitor's values are the live one's on every later prefix."""

    spec, cols = case
    data = rows(spec, cols)
    cut = min(cut, len(data))
    check_restore(spec, data, cut, make_monitor(spec))


# ------------------------------------------------------------- memory of the numpy engine
# past formulas under an unbounded G or F, so that the root keeps stepping and releasing
STEPPING = signals(max_real=2, max_bool=1).flatmap(lambda s: st.tuples(
    st.tuples(formulas(s, 3, past=True), st.sampled_from([ir.Always, ir.Eventually])).map(
        lambda fo: _spec(s, ir.Leaf(fo[1](0, None, fo[0])))),
    traces(s, min_len=2, max_len=16)))


@settings(max_examples=examples(150, 40), deadline=None)
@given(st.one_of(STEPPING, _leaf_specs(), TREE_SPECS))
def test_past_operators_drop_what_no_reader_needs_without_changing_a_value(
        case) -> None:
    """With no slack every released row goes at once — in a batch (PosOp readers release
    by their reach, the two readers of a since's operands through their taps) and in one
    stream (the float operators keep what their readers look back) — and every prefix of
    every stream still has exactly its offline value."""
    import tbtc.online.buffer as buffer
    import tbtc.online.scalar as scalar
    spec, cols = case
    data = rows(spec, cols)
    streams = [np.roll(data, j, axis=0) for j in range(3)]
    old, buffer.SLACK, buffer.EVERY, scalar.SLACK = buffer.SLACK, 0, 1, 0
    try:
        mon = make_monitor(spec, batch=3)
        alone = make_monitor(spec, keep_samples=False)
        for k in range(1, len(data) + 1):
            got = mon.update(np.stack([s[k - 1] for s in streams]))
            one = alone.update(streams[0][k - 1])
            for j, s in enumerate(streams):
                trace = {name: s[:k, i] for i, name in enumerate(spec.signal_names)}
                assert same(got[j], robustness(spec.tree("main"), trace, k)), (k, j)
            assert same(one, got[0]), k
    finally:
        buffer.SLACK, buffer.EVERY, scalar.SLACK = old, 16, old


@pytest.mark.parametrize("body", [
    "O[0, 5] y > 0.5", "H[2, 4] y > 0.1", "(y > 0.2) S[1, 3] (x > 0.5)",
    "(y > 0.2) S[0, 3] (x > 0.5)", "(y > 0.2) S[2, inf] (x > 0.5)", "Y Y y > 0.5",
    "O y > 0.99", "H y > 0.01", "F[0, 2] O[1, 2] y > 0.5"])
def test_past_operators_keep_state_bounded_by_their_window(body) -> None:
    """Under G (so the root keeps stepping) a batch of past operators holds O(window)
    rows however long the stream (a structural check on state(), not a timing), and
    each stream's value is that of its one-stream monitor (the float engine, bounded as
    well) throughout."""
    spec = tbtc.loads(f"signal x, y : real in [0, 1]\ntbt main = G (x > 0.5 -> {body})")
    mon = spec.monitor(batch=3)
    alone = [spec.monitor(keep_samples=False) for _ in range(3)]
    rng = np.random.default_rng(5)
    sizes = []
    for k in range(1, 3001):
        block = rng.random((3, 2))
        got = mon.update(block).tolist()
        assert got == [m.update(row) for m, row in zip(alone, block)], k
        if k % 500 == 0:
            sizes.append([sum(v.size for key, v in m.state().items() if key.startswith("a:"))
                          for m in (mon, alone[0])])
    assert max(max(s) for s in sizes) < 3000, sizes        # a row a sample: 9000 (3000)
