"""Monitors of long-running systems: timestamps and the period, saved and restored state."""
from __future__ import annotations

import json
import math
import re

import numpy as np
from outcome import through_npz
import pytest
from budget import examples
from hypothesis import given, settings
from hypothesis import strategies as st

import tbtc
from tbtc.errors import TraceError, UsageError
from tbtc.eval.reference import robustness
from tbtc.online import BatchMonitor, Monitor, make_monitor
from tbtc.testing import signals, specs, traces

CASES = signals(max_real=2, max_bool=1).flatmap(lambda s: st.tuples(
    specs(s, max_depth=3, max_trees=1), traces(s, min_len=1, max_len=12), st.integers(0, 12)))
PERIOD = tbtc.loads("period = 0.1 s\nsignal x : real in [0, 1]\n"
                    "tbt main = seq(F[0, 0.3 s] x > 0.5, G[0, 0.2 s] x < 0.9)")


def rows(spec, cols) -> np.ndarray:
    n = len(next(iter(cols.values())))
    return np.stack([cols[s] for s in spec.signal_names], axis=1).reshape(n, len(spec.signals))


def same(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))


# --------------------------------------------------------------------- save and restore
@settings(max_examples=examples(180, 40), deadline=None)
@given(CASES)
def test_a_restored_monitor_goes_on_exactly_as_the_uninterrupted_one(case) -> None:
    spec, cols, cut = case
    data = rows(spec, cols)
    cut = min(cut, len(data))
    live = make_monitor(spec)
    for row in data[:cut]:
        live.update(row)
    state = through_npz(live.state())
    assert all(isinstance(v, np.ndarray) for v in state.values())
    back = Monitor.restore(spec, state)
    assert back.length == live.length and same(back.value, live.value)
    for k, row in enumerate(data[cut:], cut + 1):
        a, b = live.update(row), back.update(row)
        assert same(a, b), (k, a, b)
        assert back.interval() == live.interval() and back.verdict == live.verdict
        want = robustness(spec.tree("main"), {n: v[:k] for n, v in cols.items()}, k)
        assert same(b, want) or abs(b - want) <= 1e-9 * max(1.0, abs(want))


@settings(max_examples=examples(120, 30), deadline=None)
@given(signals(max_real=2, max_bool=1).flatmap(lambda s: st.tuples(
    specs(s, max_depth=3, max_trees=1),
    st.lists(traces(s, min_len=8, max_len=8), min_size=2, max_size=3),
    st.lists(st.lists(st.booleans(), min_size=3, max_size=3), min_size=8, max_size=8),
    st.integers(0, 8))))
def test_batched_streams_are_restored_each_on_its_own(case) -> None:
    """Masked updates put the streams at different lengths (several cohorts); after a
    restore every stream goes on as the uninterrupted batch does, and as its own
    one-stream reference says."""
    spec, batch, masks, cut = case
    n = len(batch)
    data = np.stack([rows(spec, c) for c in batch], axis=1)       # (k, N, signals)
    live = make_monitor(spec, batch=n)
    fed = [[] for _ in range(n)]

    def feed(mon, k, mask, record):
        out = mon.update(data[k], mask=mask)
        if record:
            for j in np.flatnonzero(mask):
                fed[j].append(data[k, j])
        return out

    for k in range(cut):
        feed(live, k, np.array(masks[k][:n]), True)
    back = BatchMonitor.restore(spec, through_npz(live.state()))
    assert back.lengths.tolist() == live.lengths.tolist()
    for k in range(cut, 8):
        mask = np.array(masks[k][:n])
        a = feed(live, k, mask, True)
        b = feed(back, k, mask, False)
        assert [same(x, y) for x, y in zip(a, b)] == [True] * n
        lo_a, hi_a = live.interval()
        lo_b, hi_b = back.interval()
        assert lo_a.tolist() == lo_b.tolist() and hi_a.tolist() == hi_b.tolist()
    for j in range(n):
        got = float(back.value[j])
        seen = np.array(fed[j]).reshape(-1, len(spec.signals))
        want = robustness(spec.tree("main"), {name: seen[:, i] for i, name in
                                              enumerate(spec.signal_names)}, len(seen))
        assert same(got, want) or abs(got - want) <= 1e-9 * max(1.0, abs(want))


def test_a_state_is_versioned_and_tied_to_its_spec() -> None:
    spec = tbtc.loads("signal x : real\ntbt main = G[0, 5] x > 0")
    other = tbtc.loads("signal x : real\ntbt main = G[0, 6] x > 0")
    mon = spec.monitor()
    mon.update({"x": 1.0})
    state = mon.state()
    assert str(state["format"]) == "tbtc-monitor-state" and int(state["version"]) == 1
    with pytest.raises(UsageError, match="another spec or tree"):
        Monitor.restore(other, state)
    with pytest.raises(UsageError, match="format version 99"):
        Monitor.restore(spec, dict(state, version=np.array(99)))
    with pytest.raises(UsageError, match="not a saved monitor state"):
        Monitor.restore(spec, {"x": np.zeros(1)})
    with pytest.raises(UsageError, match="of a monitor, not of a batch"):
        BatchMonitor.restore(spec, state)
    assert Monitor.restore(spec, state).update({"x": 2.0}) == mon.update({"x": 2.0})


@pytest.mark.parametrize("batch", [None, 2])
def test_a_state_lacking_an_operator_field_is_refused_not_half_restored(batch) -> None:
    """A state whose operators are laid out otherwise (another build's: here one data field
    dropped from it) is an error naming the field, not a monitor going on with it fresh."""
    spec = tbtc.loads("signal x, y : real\ntbt main = G (x > 0 -> O[0, 3] y > 0)")
    mon = spec.monitor(batch=batch)
    mon.update({"x": 1.0, "y": 0.5} if batch is None else np.array([[1.0, 0.5], [0.5, -1.0]]))
    state = mon.state()
    saved = json.loads(str(state["meta"]))
    key = next(k for k, v in saved["ops"].items() if v[0] != "r")
    del saved["ops"][key]
    state = dict(state, meta=np.array(json.dumps(saved)))
    with pytest.raises(UsageError, match=f"holds no '{re.escape(key)}'"):
        (Monitor if batch is None else BatchMonitor).restore(spec, state)


def test_a_state_without_its_samples_cannot_feed_segments() -> None:
    spec = tbtc.loads("signal x : real\ntbt main = F x > 0")
    mon = spec.monitor(keep_samples=False)
    mon.update({"x": 1.0})
    with pytest.raises(UsageError, match="keep_samples"):
        mon.segments()
    with pytest.raises(UsageError, match="holds no samples"):
        Monitor.restore(spec, mon.state(), keep_samples=True)
    kept = spec.monitor()
    kept.update({"x": 1.0})
    assert Monitor.restore(spec, kept.state()).segments() == kept.segments()


# --------------------------------------------------------------------- timestamps
def test_time_must_step_by_the_period() -> None:
    mon = PERIOD.monitor()
    mon.update({"x": 0.25}, t=10.0)
    mon.update({"x": 0.25}, t=10.1)
    with pytest.raises(TraceError, match=r"sample 2: a gap in time, from 10.1 to 10.4: 2 "):
        mon.update({"x": 0.75}, t=10.4)
    with pytest.raises(TraceError, match="sample 2: time goes backwards, from 10.1 to 10"):
        mon.update({"x": 0.75}, t=10.0)
    with pytest.raises(TraceError, match="sample 2: time does not advance"):
        mon.update({"x": 0.75}, t=10.1)
    with pytest.raises(TraceError, match="less than the spec's period"):
        mon.update({"x": 0.75}, t=10.15)
    with pytest.raises(TraceError, match="not a whole number of periods"):
        mon.update({"x": 0.75}, t=10.35)
    with pytest.raises(TraceError, match="has no time"):
        mon.update({"x": 0.75})
    assert mon.length == 2 and mon.time == 10.1         # every refused sample left it as it was
    mon.update({"x": 0.75}, t=10.2)
    assert mon.length == 3


@settings(max_examples=examples(200, 40), deadline=None)
@given(st.lists(st.tuples(st.floats(0, 1), st.integers(1, 4)), min_size=1, max_size=10))
def test_hold_repeats_the_last_sample_at_each_missing_instant(steps) -> None:
    """Samples at whole numbers of periods apart under on_gap="hold" give what the same
    stream with the last sample written out at every missing instant gives."""
    held = PERIOD.monitor(on_gap="hold")
    plain = PERIOD.monitor()
    t, last = 0, None
    for x, gap in steps:
        if last is not None:
            for _ in range(gap - 1):
                plain.update({"x": last})
            t += gap
        value = held.update({"x": x}, t=0.1 * t)
        assert value == plain.update({"x": x}) and held.length == plain.length
        last = x
    assert held.interval() == plain.interval()


def test_without_a_period_time_must_only_advance() -> None:
    spec = tbtc.loads("signal x : real\ntbt main = F x > 0")
    mon = spec.monitor()
    assert mon.update({"x": 1.0}, t=0.0) == mon.update({"x": 1.0}, t=7.5)
    with pytest.raises(TraceError, match="goes backwards"):
        mon.update({"x": 1.0}, t=3.0)
    with pytest.raises(UsageError, match="on_gap must be one of error, hold"):
        spec.monitor(on_gap="skip")


def test_time_and_hold_survive_a_restore() -> None:
    mon = PERIOD.monitor(on_gap="hold")
    mon.update({"x": 0.25}, t=0.0)
    back = Monitor.restore(PERIOD, through_npz(mon.state()), on_gap="hold")
    assert back.time == 0.0
    assert back.update({"x": 0.75}, t=0.3) == mon.update({"x": 0.75}, t=0.3)
    assert back.length == mon.length == 4


# --------------------------------------------------------------------- the command line
def _cli(capsys, *argv) -> tuple[int, str, str]:
    from tbtc.cli import main
    code = main(["monitor", *map(str, argv)])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture
def period_spec(tmp_path):
    path = tmp_path / "s.tbt"
    path.write_text("period = 0.1 s\nsignal x : real in [0, 1]\n"
                    "tbt main = seq(F[0, 0.3 s] x > 0.5, G[0, 0.2 s] x < 0.9)\n")
    return path


def test_jsonl_output_and_summary(tmp_path, capsys, period_spec) -> None:
    import json
    trace = tmp_path / "t.csv"
    trace.write_text("t,x\n0,0.25\n0.1,0.75\n0.4,0.95\n0.5,0.5\n")
    code, out, err = _cli(capsys, period_spec, trace, "--output-format", "jsonl",
                          "--on-gap", "hold", "--summary")
    assert code == 0 and err == ""
    objs = [json.loads(line) for line in out.splitlines()]
    assert [o.get("k") for o in objs[:-1]] == [0, 1, 4, 5]
    assert objs[2]["held"] == 2 and objs[2]["t"] == 0.4
    mon = tbtc.load(period_spec).monitor()
    values = [mon.update({"x": x}) for x in (0.25, 0.75, 0.75, 0.75, 0.95, 0.5)]
    shown = [{"inf": math.inf, "-inf": -math.inf}.get(o["rho"], o["rho"]) for o in objs[:-1]]
    assert shown == [values[0], values[1], values[4], values[5]]
    assert set(objs[0]) == {"k", "t", "rho", "verdict", "interval"}
    summary = objs[-1]["summary"]
    assert summary["samples"] == 6 and summary["verdict"] == mon.verdict
    assert summary["min_rho"] == "-inf" == str(min(values))


def test_csv_summary_goes_to_stderr(tmp_path, capsys) -> None:
    spec = tmp_path / "g.tbt"
    spec.write_text("signal x : real in [0, 1]\ntbt main = G x < 0.9\n")
    trace = tmp_path / "t.csv"
    trace.write_text("x\n0.25\n0.75\n0.95\n0.5\n")
    code, out, err = _cli(capsys, spec, trace, "--summary", "--verdict")
    assert code == 0 and out.splitlines()[0] == "k,rho,verdict,lo,hi"
    assert err == "summary: 4 samples, verdict violated, first violated sample 2, " \
        "min rho -0.05\n"


def test_a_gap_or_backwards_time_names_its_row(tmp_path, capsys, period_spec) -> None:
    trace = tmp_path / "t.csv"
    trace.write_text("t,x\n0,0.25\n0.1,0.75\n0.4,0.95\n")
    code, out, err = _cli(capsys, period_spec, trace)
    assert code == 1 and out.splitlines() == ["k,t,rho", "0,0,-inf", "1,0.1,-inf"]
    assert "row 4, column 't': sample 2: a gap in time" in err and "--on-gap hold" in err
    trace.write_text("t,x\n0,0.25\n0.1,0.75\n0.05,0.95\n")
    code, out, err = _cli(capsys, period_spec, trace, "--on-gap", "hold")
    assert code == 1 and "row 4, column 't': sample 2: time goes backwards" in err
    trace.write_text("t,x\n0,0.25\nsoon,0.75\n")
    code, out, err = _cli(capsys, period_spec, trace)
    assert code == 1 and "row 3, column 't': the time 'soon' is not a finite number" in err


def test_a_checkpointed_run_resumes_where_it_stopped(tmp_path, capsys, period_spec) -> None:
    xs = np.random.default_rng(1).random(40)
    lines = [f"{0.1 * k!r},{float(x)!r}" for k, x in enumerate(xs)]
    whole = tmp_path / "whole.csv"
    whole.write_text("t,x\n" + "\n".join(lines) + "\n")
    _, want, want_err = _cli(capsys, period_spec, whole, "--verdict", "--summary")
    ckpt = tmp_path / "m.ckpt"
    first = tmp_path / "a.csv"
    first.write_text("t,x\n" + "\n".join(lines[:25]) + "\n")
    code, out_a, _ = _cli(capsys, period_spec, first, "--verdict", "--checkpoint", ckpt,
                          "--every", "10")
    assert code == 0 and ckpt.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv", "m.ckpt", "s.tbt",
                                                          "whole.csv"]   # no temporaries
    # the producer replays from an earlier row: rows at or before the saved time are skipped
    rest = tmp_path / "b.csv"
    rest.write_text("t,x\n" + "\n".join(lines[20:]) + "\n")
    code, out_b, err_b = _cli(capsys, period_spec, rest, "--verdict", "--checkpoint", ckpt,
                              "--summary")
    assert code == 0
    assert out_a.splitlines() + out_b.splitlines()[1:] == want.splitlines()
    assert err_b == want_err


def test_a_checkpoint_of_another_spec_is_refused(tmp_path, capsys, period_spec) -> None:
    trace = tmp_path / "t.csv"
    trace.write_text("x\n0.25\n")
    ckpt = tmp_path / "m.npz"
    assert _cli(capsys, period_spec, trace, "--checkpoint", ckpt)[0] == 0
    other = tmp_path / "o.tbt"
    other.write_text("signal x : real in [0, 1]\ntbt main = F x > 0.5\n")
    code, out, err = _cli(capsys, other, trace, "--checkpoint", ckpt)
    assert code == 2 and out == ""                   # a usage error: the wrong file
    assert f"{ckpt}: the state was saved by a monitor of another spec or tree" in err
    ckpt.write_text("not a zip")
    code, out, err = _cli(capsys, period_spec, trace, "--checkpoint", ckpt)
    assert code == 2 and f"{ckpt} is not a tbtc monitor state file" in err


# --------------------------------------------------------------------- memory
@settings(max_examples=examples(90, 60), deadline=None)
@given(signals(max_real=2, max_bool=1).flatmap(lambda s: st.tuples(
    specs(s, max_depth=3, max_trees=1), traces(s, min_len=1, max_len=20))))
def test_positions_no_reader_needs_are_dropped_without_changing_a_value(case) -> None:
    """With no slack every released position goes at once (``fin`` holds only what is
    still read), and every prefix's value is still the offline one; a state saved
    from a trimmed monitor restores."""
    import tbtc.online.buffer as buffer
    import tbtc.online.scalar as scalar
    spec, cols = case
    old, scalar.SLACK, buffer.SLACK, buffer.EVERY = scalar.SLACK, 0, 0, 1
    try:
        mon = make_monitor(spec)
        data = rows(spec, cols)
        for k, row in enumerate(data, 1):
            got = mon.update(row)
            want = robustness(spec.tree("main"), {n: v[:k] for n, v in cols.items()}, k)
            assert same(got, want) or abs(got - want) <= 1e-9 * max(1.0, abs(want)), k
            if k == len(data) // 2:
                mon = Monitor.restore(spec, through_npz(mon.state()))
    finally:
        scalar.SLACK = buffer.SLACK = old
        buffer.EVERY = 16


@pytest.mark.parametrize("text", [
    "G[0, 10] x > 0", "F G x > 0.6", "G F[0, 3] x > 0.5", "(x > 0.2) U (F[0, 2] x > 0.9)",
    "G (x > 0.5 -> F[0, 4] x < 0.3)", "seq(F[0, 5] x > 0.9, G[0, 10] x < 0.99)",
    "fallback(G[0, 3] x > 0.5, seq(x > 0.2, F x > 0.99))", "seq(x > 0.1, G (F[0, 2] x > 0.3))",
    "seq(x > 0.1, (x > 0.2) U (x > 0.95))", "seq(x > 0.1, F G x > 0.3)"])
def test_a_monitor_keeps_state_bounded_by_the_spec(text) -> None:
    """The operators' lists stay O(horizon + slack) however long the stream (a structural
    check, not a timing): the fields saved by state() hold a few dozen values, not
    one per sample."""
    spec = tbtc.loads(f"signal x : real in [0, 1]\ntbt main = {text}")
    mon = spec.monitor(keep_samples=False)
    xs = np.random.default_rng(3).random(3000)
    sizes = []
    for k, x in enumerate(xs, 1):
        mon.update({"x": float(x)})
        if k % 500 == 0:
            sizes.append(sum(v.size for key, v in mon.state().items() if key.startswith("a:")))
    assert max(sizes) < 1000, sizes                  # one value a sample would be 3000
