"""tbtc.online: incremental monitors against the reference on every prefix."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from budget import examples
from outcome import agree, outcome
from hypothesis import given, settings
from hypothesis import strategies as st

import tbtc
from tbtc import ir
from tbtc.errors import EvaluationError, TraceError, UsageError
from tbtc.eval.offline import evaluate
from tbtc.eval.reference import robustness
from tbtc.online import BatchMonitor, Monitor, make_monitor
from tbtc.testing import signals, specs, traces

SPECS_DIR = Path(__file__).resolve().parents[1] / "specs"
SPECS = signals(max_real=2, max_bool=1).flatmap(
    lambda s: st.tuples(specs(s, max_depth=3, max_trees=1), traces(s, min_len=0, max_len=9)))
NAN_SPECS = signals(max_real=2, max_bool=1).flatmap(lambda s: st.tuples(
    specs(s, max_depth=3, max_trees=1, nan_prone=True), traces(s, min_len=0, max_len=9)))


def same(a: float, b: float) -> bool:
    if math.isinf(a) or math.isinf(b) or math.isnan(a) or math.isnan(b):
        return a == b or (math.isnan(a) and math.isnan(b))
    return abs(a - b) <= 1e-9 * max(1.0, abs(a), abs(b))


def rows(spec: ir.Spec, cols: dict[str, np.ndarray]) -> np.ndarray:
    n = len(next(iter(cols.values())))
    return np.stack([cols[s] for s in spec.signal_names], axis=1).reshape(n, len(spec.signals))


def expected(spec: ir.Spec, cols: dict[str, np.ndarray], k: int) -> float:
    return robustness(spec.tree("main"), {name: v[:k] for name, v in cols.items()}, k)


# --------------------------------------------------------------------- the law
@settings(max_examples=examples(700, 60), deadline=None)
@given(st.one_of(SPECS, NAN_SPECS))
def test_online_equals_offline_on_every_prefix(case) -> None:
    """Values, and the NaN rule's error: at exactly the first sample where the
    reference on that prefix raises it, the same error, the sample refused."""
    spec, cols = case
    mon = make_monitor(spec)
    assert same(mon.value, expected(spec, cols, 0))
    for k, row in enumerate(rows(spec, cols), start=1):
        want = outcome(lambda: expected(spec, cols, k))
        got = outcome(lambda: mon.update(row))
        assert agree(got, want, 1e-9), (k, got, want)
        if got[0] == "nan":
            assert mon.length == k - 1
            return
        assert got[1] == mon.value


@settings(max_examples=examples(100, 30), deadline=None)
@given(signals(max_real=2, max_bool=1).flatmap(lambda s: st.tuples(
    specs(s, max_depth=3, max_trees=1, nan_prone=True),
    st.lists(traces(s, min_len=6, max_len=6), min_size=1, max_size=4))))
def test_online_batched_equals_single_streams_on_every_prefix(case) -> None:
    """A NaN predicate on a stream's sample: the error names the lowest such stream."""
    spec, batch = case
    mon = make_monitor(spec, batch=len(batch))
    data = np.stack([rows(spec, c) for c in batch], axis=1)       # (k, N, signals)
    for k in range(data.shape[1 - 1]):
        want = [outcome(lambda: expected(spec, cols, k + 1)) for cols in batch]
        nan = [j for j, w in enumerate(want) if w[0] == "nan"]
        if nan:
            j = nan[0]
            with pytest.raises(EvaluationError) as err:
                mon.update(data[k])
            named = j if len(batch) > 1 else None
            assert (err.value.sample, err.value.stream) == (k, named)
            stream = f" of stream {j}" if named is not None else ""
            assert str(err.value) == want[j][3].replace(f"sample {k}:", f"sample {k}{stream}:")
            return
        got = mon.update(data[k])
        for j, cols in enumerate(batch):
            assert same(got[j], want[j][1])


# --------------------------------------------------------------------- sound verdicts
@settings(max_examples=examples(120, 40), deadline=None)
@given(signals(max_real=2, max_bool=1).flatmap(lambda s: st.tuples(
    specs(s, max_depth=3, max_trees=1), traces(s, min_len=0, max_len=6),
    st.lists(traces(s, min_len=0, max_len=5), min_size=1, max_size=3))))
def test_online_interval_contains_every_completion(case) -> None:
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
        assert a <= c and d <= b                       # intervals only shrink


@settings(max_examples=examples(100, 30), deadline=None)
@given(SPECS)
def test_online_verdicts_never_flip_once_decided(case) -> None:
    spec, cols = case
    mon = make_monitor(spec)
    decided = None
    for row in rows(spec, cols):
        mon.update(row)
        if decided is not None:
            assert mon.verdict == decided
        elif mon.verdict != "undecided":
            decided = mon.verdict


SAFE = tbtc.loads("signal x : real in [0, 10]\nsignal y : real in [0, 10]\n"
                  "tbt main = par[2](F G x > 5, G y < 8)")


def test_online_safety_violation_is_decided_at_once() -> None:
    mon = make_monitor(SAFE)
    mon.update({"x": 6.0, "y": 1.0})
    assert mon.verdict == "undecided"
    mon.update({"x": 6.0, "y": 9.0})
    assert mon.verdict == "violated" and mon.interval()[1] < 0


def test_online_bounded_formula_is_exact_after_its_horizon() -> None:
    spec = tbtc.loads("signal x : real in [0, 1]\ntbt main = G[0, 2] x > 0.25")
    mon = make_monitor(spec)
    for v in (0.5, 0.75, 0.375):
        mon.update({"x": v})
    assert mon.interval() == (0.125, 0.125) and mon.verdict == "satisfied"


def test_online_unbounded_signals_give_the_whole_line() -> None:
    spec = tbtc.loads("signal x : real\ntbt main = F x > 0")
    mon = make_monitor(spec)
    mon.update({"x": -1.0})
    assert mon.interval() == (-1.0, math.inf) and mon.verdict == "undecided"


# --------------------------------------------------------------------- reset
@settings(max_examples=examples(60, 20), deadline=None)
@given(SPECS, SPECS)
def test_online_reset_restores_the_fresh_state(case, other) -> None:
    spec, cols = case
    used = make_monitor(spec)
    for row in rows(spec, cols):
        used.update(row)
    used.reset()
    fresh = make_monitor(spec)
    assert same(used.value, fresh.value) and used.interval() == fresh.interval()
    for row in rows(spec, cols):
        assert same(used.update(row), fresh.update(row))
        assert used.interval() == fresh.interval()


@settings(max_examples=examples(100, 20), deadline=None)
@given(SPECS, st.lists(st.booleans(), min_size=3, max_size=3), st.integers(0, 6))
def test_online_batched_reset_restarts_only_masked_streams(case, mask, when) -> None:
    spec, cols = case
    data = rows(spec, cols)
    mon = make_monitor(spec, batch=3)
    for k, row in enumerate(data):
        if k == when:
            mon.reset(np.array(mask))
        got = mon.update(np.repeat(row[None], 3, axis=0))
        for j in range(3):
            start = when if (mask[j] and when <= k) else 0
            sub = {n: v[start:k + 1] for n, v in cols.items()}
            assert same(got[j], robustness(spec.tree("main"), sub, k + 1 - start))


@settings(max_examples=examples(100, 25), deadline=None)
@given(SPECS, st.lists(st.tuples(st.lists(st.booleans(), min_size=3, max_size=3),
                                 st.booleans()), min_size=1, max_size=8))
def test_online_batched_masked_update_advances_only_masked_streams(case, steps) -> None:
    spec, cols = case
    data = rows(spec, cols)
    mon = make_monitor(spec, batch=3)
    seen: list[list[np.ndarray]] = [[], [], []]            # each stream's samples
    for t, (mask, restart) in enumerate(steps):
        mask = np.array(mask)
        if restart:
            mon.reset(mask)
            for j in np.flatnonzero(mask):
                seen[j] = []
        row = data[t % len(data)] if len(data) else np.zeros(len(spec.signals))
        got = mon.update(np.repeat(row[None], 3, axis=0), mask)
        for j in range(3):
            if mask[j]:
                seen[j].append(row)
            sub = np.array(seen[j]).reshape(len(seen[j]), len(spec.signals))
            want = robustness(spec.tree("main"), {n: sub[:, i] for i, n in
                                                  enumerate(spec.signal_names)}, len(sub))
            assert same(got[j], want), (t, j)
        assert mon.lengths.tolist() == [len(s) for s in seen]


def test_online_batched_masked_update_ignores_the_rows_it_masks_out() -> None:
    mon = make_monitor(XY, batch=2)
    got = mon.update(np.array([[1.0, 1.0], [math.nan, 0.5]]), np.array([True, False]))
    assert got[0] == 1.0 and got[1] == math.inf and mon.lengths.tolist() == [1, 0]
    with pytest.raises(UsageError, match="shape"):
        mon.update(np.ones((2, 2)), np.array([True]))


# --------------------------------------------------------------------- errors
XY = tbtc.loads("signal x : real\nsignal b : bool\ntbt main = G (x > 0 and b)")


@pytest.mark.parametrize("sample, match", [
    ({"x": 1.0}, "'b'"), ([1.0], "shape"), ({"x": math.nan, "b": 1.0}, "NaN is not allowed"),
    ({"x": 1.0, "b": 0.5}, "0.5 is not a bool"), (np.ones((2, 2)), "1-D"),
])
def test_online_bad_sample_is_a_trace_error(sample, match) -> None:
    mon = make_monitor(XY)
    mon.update({"x": 1.0, "b": 1.0})
    with pytest.raises(TraceError, match=match):
        mon.update(sample)


def test_online_bad_batch_is_a_trace_error_naming_the_stream() -> None:
    mon = make_monitor(XY, batch=2)
    with pytest.raises(TraceError, match="stream 1"):
        mon.update(np.array([[1.0, 1.0], [math.inf, 0.0]]))
    with pytest.raises(TraceError, match="shape"):
        mon.update(np.ones((3, 2)))


def test_online_make_monitor_types() -> None:
    assert isinstance(make_monitor(XY), Monitor)
    assert isinstance(make_monitor(XY, batch=4), BatchMonitor)


# --------------------------------------------------------------------- segments
@settings(max_examples=examples(150, 30), deadline=None)
@given(signals(max_real=2, max_bool=1).flatmap(
    lambda s: st.tuples(specs(s, max_depth=3, max_trees=1, labels=True),
                        traces(s, min_len=0, max_len=7))))
def test_online_segments_equal_offline_segments_on_every_prefix(case) -> None:
    spec, cols = case
    mon = make_monitor(spec)
    assert mon.segments() == evaluate(spec.tree("main"), {n: v[:0] for n, v in cols.items()},
                                      0, segments=True).segments
    for k, row in enumerate(rows(spec, cols), start=1):
        mon.update(row)
        prefix = {n: v[:k] for n, v in cols.items()}
        assert mon.segments() == evaluate(spec.tree("main"), prefix, k, segments=True).segments


def test_online_segments_follow_reset() -> None:
    spec = tbtc.loads("signal x : real\ntbt main = seq(x > 0, x < 0)")
    mon = make_monitor(spec)
    for v in (1.0, -1.0, 2.0):
        mon.update({"x": v})
    mon.reset()
    mon.update({"x": 1.0})
    assert [(s.lower, s.upper) for s in mon.segments()] == [(0, 0), (0, 0), (1, 0)]


# --------------------------------------------------------------------- constant-time shapes
def test_online_f_g_of_a_predicate_is_its_last_sample() -> None:
    spec = tbtc.loads("signal x : real\ntbt main = F G x > 0")
    mon = make_monitor(spec)
    for v in (3.0, -1.0, 2.0, 0.5):
        assert mon.update({"x": v}) == v


def test_online_bounded_root_settles_after_its_horizon() -> None:
    spec = tbtc.loads("signal x : real in [0, 1]\ntbt main = par[2](G[0, 2] x > 0.25, x < 1)")
    mon = make_monitor(spec)
    for v in (0.5, 0.75, 0.375):
        mon.update({"x": v})
    atom = mon._root.children[1].kid                 # the float x < 1
    assert mon._settled and len(atom.fin) == 3
    assert [mon.update({"x": v}) for v in (0.0, 1.0)] == [0.125, 0.125]
    assert len(atom.fin) == 3                        # the tree is not stepped any more
    assert mon.interval() == (0.125, 0.125) and mon.length == 5


def _ops(op, seen=None) -> list:
    """Every operator object reachable from ``op`` (tree, chain and formula operators)."""
    seen = [] if seen is None else seen
    seen.append(op)
    for name in ("children", "kids", "powers"):
        for c in getattr(op, name, ()):
            _ops(c, seen)
    for name in ("formula", "rest", "t1", "t2", "op", "psi", "ends", "star", "kid", "phi"):
        if getattr(op, name, None) is not None and not isinstance(getattr(op, name), np.ufunc):
            _ops(getattr(op, name), seen)
    return seen


@pytest.mark.parametrize("path", ["gridworld.tbt", "shipdeck.tbt"])
def test_online_paper_trees_keep_no_state_that_grows_per_step(path) -> None:
    from tbtc.online.chain import AllModeEnds
    from tbtc.online.formula import UnboundedUntil, UnboundedWindow
    from tbtc.online.tree import FallbackOp, RepeatOp, SequenceOp
    spec = tbtc.load(str(SPECS_DIR / path))
    mon = make_monitor(spec)
    kinds = {type(op) for op in _ops(mon._root or mon._cohort.root)}
    linear = {AllModeEnds, UnboundedWindow, UnboundedUntil, SequenceOp, FallbackOp, RepeatOp}
    assert not kinds & linear, kinds & linear


def test_online_mapping_that_is_not_a_dict_takes_the_checked_path() -> None:
    from types import MappingProxyType
    mon = make_monitor(XY)
    assert mon.update(MappingProxyType({"x": 2.0, "b": 1.0})) == 1.0
    with pytest.raises(TraceError, match="'b'"):
        mon.update(MappingProxyType({"x": 2.0}))


def test_online_out_of_bounds_sample_is_an_error_unless_allowed() -> None:
    spec = tbtc.loads("signal x : real in [0, 1]\ntbt main = G[0, 1] x > 0.5")
    mon = make_monitor(spec)
    mon.update({"x": 0.75})
    with pytest.raises(TraceError, match=r"5.0 is outside the bounds \[0, 1\]"):
        mon.update({"x": 5.0})


def test_online_allowed_out_of_bounds_sample_gives_the_whole_line() -> None:
    spec = tbtc.loads("signal x : real in [0, 1]\ntbt main = G[0, 1] x > 0.5")
    mon = make_monitor(spec, allow_out_of_bounds=True)
    mon.update({"x": 0.75})
    mon.update({"x": 5.0})
    assert mon.value == 0.25 and mon.interval() == (-math.inf, math.inf)


CELLS = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=64),
                  st.sampled_from([0.0, 1.0, -1.0, 2.0, 0.5, math.inf, -math.inf, math.nan]))


@settings(max_examples=examples(300, 40), deadline=None)
@given(st.sampled_from(["signal x, y : real", "signal x : real in [0, 1]\nsignal y : real",
                        "signal x, y : real in [-1, 1]"]),
       st.booleans(), st.integers(1, 4).flatmap(
           lambda n: st.lists(st.lists(CELLS, min_size=2, max_size=2), min_size=n,
                              max_size=n)))
def test_online_batched_block_check_takes_what_the_column_check_takes(decl, allow, block):
    """The whole-block input check of a float64 batch (real signals) accepts exactly what the
    column-by-column check accepts, with the same rows, and a bad cell gives its message."""
    spec = tbtc.loads(decl + "\ntbt main = G (x > 0.5 -> O[0, 3] y > 0.5)")
    fast = make_monitor(spec, batch=len(block), allow_out_of_bounds=allow)
    slow = make_monitor(spec, batch=len(block), allow_out_of_bounds=allow)

    def run(mon, sample):
        try:
            return ("rows", mon._rows(sample, None).tolist())
        except TraceError as err:
            return ("error", str(err))

    arr = np.array(block, dtype=np.float64)
    got, want = run(fast, arr), run(slow, arr.astype(object))   # object dtype: column by column
    assert got == want or (got[0] == want[0] == "rows" and np.array_equal(
        np.array(got[1]), np.array(want[1]), equal_nan=True))
