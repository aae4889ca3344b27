"""Past-time leaves anywhere in a tree, online (tbtc.online.clipped, issue 17): a leaf under
fallback, repeat or a later seq child has a history per start, and the monitor's value is
the offline one on every prefix — single-stream, batched, restored mid-stream."""
from __future__ import annotations

import math

import numpy as np
import pytest
from budget import examples
from hypothesis import given, settings
from hypothesis import strategies as st
from outcome import agree, check_restore, outcome, through_npz

import tbtc
from tbtc import ir
from tbtc.eval.offline import evaluate
from tbtc.eval.reference import robustness
from tbtc.online import BatchMonitor, make_monitor
from tbtc.testing import formulas, signals, traces, trees


def _spec(decls, tree: ir.Tree) -> ir.Spec:
    return ir.Spec(tuple(decls), (ir.TreeDecl("main", tree),))


def _context(s, nan_prone: bool = False):
    """A past formula as a leaf under a random seq/fallback/repeat/par/timeout context; a
    third of the leaves are F/G[a,∞) over one (a bounded head per start and the stream's
    window, when its past windows are bounded)."""
    leaf = st.one_of(
        formulas(s, 3, nan_prone, past=True).map(ir.Leaf),
        st.tuples(formulas(s, 2, nan_prone, past=True), st.integers(0, 2),
                  st.sampled_from([ir.Always, ir.Eventually])).map(
            lambda f: ir.Leaf(f[2](f[1], None, f[0]))))
    other = trees(s, max_depth=1, formula_depth=2, past=True)
    return st.one_of(
        st.tuples(other, leaf).map(lambda p: ir.Sequence(p)),
        st.tuples(leaf, other).map(lambda p: ir.Fallback(p)),
        st.tuples(st.integers(0, 2), st.sampled_from([1, 2, None]), leaf).map(
            lambda r: ir.Repeat(r[0], None if r[1] is None else r[0] + r[1], r[2])),
        st.tuples(other, st.tuples(leaf, other).map(lambda p: ir.Parallel(1 + len(p) // 2, p))
                  ).map(lambda p: ir.Fallback(p)),
        st.tuples(other, st.integers(1, 4), leaf).map(
            lambda t: ir.Sequence((t[0], ir.Timeout(t[1], t[2])))))


def _specs(max_len: int = 8):
    return signals(max_real=2, max_bool=1).flatmap(lambda s: st.tuples(
        st.one_of(_context(s), _context(s, nan_prone=True),
                  st.tuples(*[trees(s, max_depth=2, formula_depth=2, past=True)] * 2).map(
                      lambda p: ir.Sequence(p)))     # random trees, the second one later
        .map(lambda t: _spec(s, t)),
        traces(s, min_len=0, max_len=max_len)))


def rows(spec: ir.Spec, cols: dict[str, np.ndarray]) -> np.ndarray:
    n = len(next(iter(cols.values())))
    return np.stack([cols[s] for s in spec.signal_names], axis=1).reshape(n, len(spec.signals))


def _prefix(cols: dict[str, np.ndarray], k: int) -> dict[str, np.ndarray]:
    return {name: v[:k] for name, v in cols.items()}


@settings(max_examples=examples(35, 30), deadline=None)
@given(_specs())
def test_online_equals_offline_and_reference_on_every_prefix_with_past_leaves_anywhere(
        case) -> None:
    """Exactly (==): the value after each sample is the fast offline evaluator's and the
    reference's on that prefix (a NaN predicate: the same error at the same sample), and
    every interval given holds the value of the whole trace."""
    spec, cols = case
    tree, n = spec.tree("main"), len(next(iter(cols.values())))
    mon = make_monitor(spec)
    seen = []
    for k, row in enumerate(rows(spec, cols), start=1):
        want = outcome(lambda: robustness(tree, _prefix(cols, k), k))
        got = outcome(lambda: mon.update(row))
        assert agree(got, want, 0.0), (k, got, want)
        if got[0] == "nan":
            return
        fast = evaluate(tree, _prefix(cols, k), k, segments=False).robustness
        assert got[1] == fast or (math.isnan(fast) and math.isnan(got[1])), (k, got, fast)
        seen.append(mon.interval())
    final = robustness(tree, cols, n)
    assert all(lo <= final <= hi for lo, hi in seen) or math.isnan(final)


@settings(max_examples=examples(70, 30), deadline=None)
@given(signals(max_real=2, max_bool=1).flatmap(lambda s: st.tuples(
    _context(s).map(lambda t: _spec(s, t)),
    st.lists(traces(s, min_len=7, max_len=7), min_size=2, max_size=3),
    st.lists(st.lists(st.booleans(), min_size=3, max_size=3), min_size=7, max_size=7))))
def test_batched_streams_with_masks_and_resets_equal_offline_on_every_prefix(case) -> None:
    """Masked updates split cohorts (their per-start operators copied), a reset starts a
    stream over: each stream's value is still the reference's on its own prefix."""
    spec, batch, masks = case
    n = len(batch)
    data = np.stack([rows(spec, c) for c in batch], axis=1)       # (k, N, signals)
    mon = make_monitor(spec, batch=n)
    seen: list[list[np.ndarray]] = [[] for _ in range(n)]
    for k in range(data.shape[0]):
        mask = np.array(masks[k][:n])
        if k == 4:
            mon.reset(np.arange(n) == n - 1)
            seen[n - 1] = []
        got = mon.update(data[k], mask)
        for j in range(n):
            if mask[j]:
                seen[j].append(data[k, j])
            m = len(seen[j])
            trace = {name: np.array([r[i] for r in seen[j]])
                     for i, name in enumerate(spec.signal_names)}
            want = robustness(spec.tree("main"), trace, m)
            assert got[j] == want or (math.isnan(want) and math.isnan(got[j])), (k, j)


@settings(max_examples=examples(35, 25), deadline=None)
@given(_specs(max_len=9), st.integers(0, 9))
def test_a_restored_monitor_of_past_leaves_anywhere_goes_on_exactly_as_the_live_one(
        case, cut) -> None:
    """Monitor.state()/restore with the open starts' operators (as many as were open), and
    one stream of a batch through stream_state/from_streams: the same values after."""
    spec, cols = case
    data = rows(spec, cols)
    cut = min(cut, len(data))
    check_restore(spec, data, cut, make_monitor(spec, keep_samples=False))
    if any(outcome(lambda: make_monitor(spec).update(r))[0] == "nan" for r in data):
        return                                   # the NaN rule is check_restore's
    live = make_monitor(spec, batch=2)
    pair = np.stack([data, np.roll(data, 1, axis=0)], axis=1)
    for row in pair[:cut]:
        live.update(row)
    back = BatchMonitor.from_streams(spec, [through_npz(s) for s in live.stream_states()])
    for row in pair[cut:]:
        assert live.update(row).tolist() == back.update(row).tolist()


@settings(max_examples=examples(20, 20), deadline=None)
@given(_specs(max_len=10))
def test_open_starts_drop_what_no_reader_needs_without_changing_a_value(case) -> None:
    """With no slack every released row goes at once (the ring's rows, the weights of the
    starts already folded, the heads of F/G[a,∞) leaves), in a batch of two streams, and
    every prefix of each still has exactly its reference value."""
    import tbtc.online.buffer as buffer
    spec, cols = case
    data = rows(spec, cols)
    pair = [data, np.roll(data, 1, axis=0)]
    old, buffer.SLACK, buffer.EVERY = buffer.SLACK, 0, 1
    try:
        mon = make_monitor(spec, batch=2)
        for k in range(1, len(data) + 1):
            got = outcome(lambda: mon.update(np.stack([d[k - 1] for d in pair]))[0])
            trace = {name: pair[0][:k, i] for i, name in enumerate(spec.signal_names)}
            want = outcome(lambda: robustness(spec.tree("main"), trace, k))
            if want[0] == "nan" or got[0] == "nan":
                return                       # the NaN rule: other tests check its sample
            got = mon.value
            for j in range(2):
                trace = {name: pair[j][:k, i] for i, name in enumerate(spec.signal_names)}
                want = robustness(spec.tree("main"), trace, k)
                assert got[j] == want or (math.isnan(want) and math.isnan(got[j])), (k, j)
    finally:
        buffer.SLACK, buffer.EVERY = old, 16


@pytest.mark.parametrize("tree, xs", [
    ("seq(ok, G (ok -> O[0, 3] x > 1))", [1, 2, -1, 3, 0.5, 2]),
    ("fallback(x > 9, H x > 0)", [1, -2, 3]),
    ("repeat[1, 2](Y x > 0)", [1, 2, 3]),
    ("seq(x > 0, F[0, 2] (x > 1 S[1, 3] x < 0))", [1, -1, 2, 3, -2, 4, 5]),
    ("repeat[0, inf](F[0, 1] O[1, 2] x > 0)", [0, 1, -1, 2, -3, 1, 1]),
    ("seq(x < 0, (x < 0) S not (sqrt(x) < x))", [0, 4, 1]),      # one block: floats
    ("fallback(x > 5, G[1, inf] (x > 0 -> Y x < 3))", [1, 2, 4, -1, 2, 6, 1, 2]),
    ("repeat[1, 2](F (x > 2 and O[0, 2] x < 0))", [1, -1, 3, 1, 1, 3, -2, 1, 1, 3])])
def test_past_leaves_that_start_after_the_first_sample_are_monitored(tree, xs) -> None:
    spec = tbtc.loads(f"signal x : real\nlet ok = x > 0\ntbt main = {tree}")
    mon = spec.monitor()
    for k in range(1, len(xs) + 1):
        assert mon.update({"x": xs[k - 1]}) == spec.robustness({"x": xs[:k]}), k


def test_a_later_past_leaf_looks_back_only_to_its_own_start() -> None:
    """seq(x > 0, O[0, 5] F[0, 1] y > 0): the second child starts at 1 at the earliest,
    so y's high value at sample 0 is never seen by it (its once is clipped there)."""
    spec = tbtc.loads("signal x, y : real\ntbt main = seq(x > 0, F[0, 1] O[0, 5] y > 0)")
    mon = spec.monitor()
    got = [mon.update({"x": x, "y": y}) for x, y in [(1, 9), (-1, -2), (-1, -3)]]
    assert got == [-math.inf, -2.0, -2.0]


@pytest.mark.parametrize("tree", [
    "fallback(x > 0.9, G[0, 3] (y > 0.5 -> O[1, 4] x > 0.2))",
    "repeat[1, inf](F[0, 2] (y > 0.3 S x > 0.6))",
    "seq(x > 0.5, H[0, 2] y > 0.1, fallback(Y x > 0.2, O y > 0.9))"])
def test_bounded_past_leaves_under_fallback_and_repeat_keep_bounded_state(tree) -> None:
    """A leaf of bounded future horizon has at most its settle + 1 starts open, whatever
    its past windows: the state of a monitor without samples stays the same size from
    1000 to 3000 samples (a structural check on state(), not a timing), in a batch too."""
    spec = tbtc.loads(f"signal x, y : real in [0, 1]\ntbt main = {tree}")
    mon = spec.monitor(keep_samples=False)
    batch = spec.monitor(batch=2)
    rng = np.random.default_rng(3)
    sizes = []
    for k in range(1, 3001):
        block = rng.random((2, 2))
        assert batch.update(block)[0] == mon.update(block[0]), k
        if k % 1000 == 0:
            sizes.append([sum(v.size for key, v in m.state().items() if key.startswith("a:"))
                          for m in (mon, batch)])
    assert sizes[-1][0] <= sizes[0][0] + 64 and sizes[-1][1] <= sizes[0][1] + 128, sizes


def test_a_later_past_leaf_with_a_huge_future_window_is_too_large_online() -> None:
    """Its open starts would each hold as many rows: "spec too large" at the leaf, in
    seconds (a past window as huge under G falls back to a copy per start instead)."""
    spec = tbtc.loads("signal x, y : real\ntbt main = seq(x > 0, F[0, 100000] O[0, 3] y > 0)")
    with pytest.raises(tbtc.TbtCheckError, match="spec too large: a leaf with past") as err:
        spec.monitor()
    assert (err.value.span.line, err.value.span.column) == (2, 23)
    assert spec.robustness({"x": [1.0, 2.0], "y": [0.5, -1.0]}) == -1.0
