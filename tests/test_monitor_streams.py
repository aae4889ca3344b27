"""One stream of a batch saved and restored on its own (BatchMonitor.stream_state,
restore_stream, from_streams: tbtc.online.streams), and what a state's spec hash covers."""
from __future__ import annotations

import math

import numpy as np
from outcome import through_npz
import pytest
from budget import examples
from hypothesis import given, settings
from hypothesis import strategies as st

import tbtc
from tbtc import ir
from tbtc.errors import UsageError
from tbtc.online import BatchMonitor, Monitor
from tbtc.online.batch import Cohort
from tbtc.online.state import dump
from tbtc.online.streams import columns_per_stream
from tbtc.passes import core
from tbtc.testing import formulas, signals, specs, traces, trees

LEN = 10


def _spec(decls, tree: ir.Tree) -> ir.Spec:
    return ir.Spec(tuple(decls), (ir.TreeDecl("main", tree),))


def _cases(spec_of):
    """(spec, N traces of LEN samples, LEN masks of N) for 2 ≤ N ≤ 3."""
    return signals(max_real=2, max_bool=1).flatmap(lambda s: st.tuples(
        spec_of(s), st.lists(traces(s, min_len=LEN, max_len=LEN), min_size=2, max_size=3),
        st.lists(st.lists(st.booleans(), min_size=3, max_size=3), min_size=LEN,
                 max_size=LEN)))


SPECS = st.one_of(
    _cases(lambda s: specs(s, max_depth=3, max_trees=1)),
    _cases(lambda s: formulas(s, 3, past=True).map(lambda f: _spec(s, ir.Leaf(f)))),
    _cases(lambda s: trees(s, max_depth=2, formula_depth=2, past=True).map(
        lambda t: _spec(s, t))))


def rows(spec, cols) -> np.ndarray:
    return np.stack([cols[s] for s in spec.signal_names], axis=1).reshape(LEN, -1)


def same(a, b) -> bool:
    return all(x == y or (math.isnan(x) and math.isnan(y)) for x, y in zip(a, b))


def feed(mon, block, mask):
    mon.update(block, mask=mask)
    lo, hi = mon.interval()
    return mon.value.tolist(), lo.tolist(), hi.tolist()


@settings(max_examples=examples(90, 40), deadline=None)
@given(SPECS, st.integers(0, LEN), st.data())
def test_streams_restored_one_by_one_go_on_as_the_uninterrupted_ones(case, cut, data) -> None:
    """Masked updates leave the streams at different lengths (several cohorts); after k
    samples each stream's state, restored into a new batch (any order, repeats allowed)
    or into one stream of another batch of any size, goes on with exactly the values and
    intervals of the uninterrupted stream, and the other streams of that batch with
    theirs, as if nothing had happened."""
    spec, batch, masks = case
    n = len(batch)
    block = np.stack([rows(spec, c) for c in batch], axis=1)          # (LEN, N, signals)
    masks = np.array(masks)[:, :n]
    live = BatchMonitor(spec, None, n)
    for k in range(cut):
        live.update(block[k], mask=masks[k])
    saved = [through_npz(s) for s in live.stream_states()]
    pick = data.draw(st.lists(st.integers(0, n - 1), min_size=1, max_size=4), label="pick")
    back = BatchMonitor.from_streams(spec, [saved[j] for j in pick])
    assert back.lengths.tolist() == live.lengths[pick].tolist()
    # another batch of m streams, of its own samples, gets stream `src` at `dst`
    m = data.draw(st.integers(1, 3), label="m")
    dst, src = data.draw(st.integers(0, m - 1), label="dst"), data.draw(st.integers(0, n - 1))
    own = np.flip(block, axis=1)[:, np.arange(m) % n]
    host, twin = BatchMonitor(spec, None, m), BatchMonitor(spec, None, m)
    for k in range(cut):
        host.update(own[k])
        twin.update(own[k])
    host.restore_stream(dst, saved[src])
    assert host.lengths[dst] == live.lengths[src]
    others = np.arange(m) != dst
    for k in range(cut, LEN):
        want = feed(live, block[k], masks[k])
        got = feed(back, block[k, pick], masks[k, pick])
        assert all(same(w, g) for w, g in zip([np.array(v)[pick] for v in want], got)), k
        mixed = own[k].copy()
        mixed[dst] = block[k, src]
        mask = others | masks[k, src]
        kept, got = feed(twin, own[k], others), feed(host, mixed, mask)
        assert all(same(np.array(t)[others], np.array(g)[others]) for t, g in zip(kept, got))
        assert all(same([w[src]], [g[dst]]) for w, g in zip(want, got)), k


@settings(max_examples=examples(100, 30), deadline=None)
@given(SPECS)
def test_operators_hold_their_streams_on_the_last_axis(case) -> None:
    """The rule a stream state rests on (tbtc.online.streams): column j of a cohort's
    dump is what a one-stream cohort of that stream dumps — the same fields, ``n`` apart,
    and every numpy array (alone, in a list, in row dicts) cut to its last axis (a
    one-stream cohort's row dicts hold floats; a past leaf's ring of D starts, D columns
    a stream); lists of numbers are one for all."""
    spec, batch, _ = case
    tree, names = core(spec.tree("main")), spec.signal_names
    three, one = Cohort(tree, np.arange(3)), Cohort(tree, np.arange(1))
    block = np.stack([rows(spec, batch[j % len(batch)]) for j in range(3)], axis=1)
    for k in range(LEN):
        with np.errstate(all="ignore"):
            three.advance({name: block[k, :, i] for i, name in enumerate(names)})
        one.advance({name: float(block[k, 1, i]) for i, name in enumerate(names)})
    (m3, a3), (m1, a1) = ({}, {}), ({}, {})
    dump(three, "c", m3, a3)
    dump(one, "c", m1, a1)
    assert set(m3) == set(m1) and set(a3) == set(a1)
    width = columns_per_stream(m1)
    for key in m3:
        if key.endswith(".n"):
            d = width(key)
            assert (m3[key], m1[key]) == (["i", 3 * d], ["i", d]), key
        elif str(m3[key][0]) == "a" or str(m3[key][0]).startswith(("la", "ld:")):
            assert m3[key][0] == m1[key][0], key        # arrays: compared below
        else:
            assert m3[key] == m1[key], key
    for key, arr in a3.items():
        kind = m1[key[2:]][0]
        d = width(key[2:])
        cut = arr[..., 1] if kind.startswith("ld:") else arr[..., d:2 * d] \
            if kind in ("a", "la") else arr           # a list of numbers: one for all
        if key not in ("a:c.streams", "a:c.live"):
            assert cut.shape == a1[key].shape and \
                np.array_equal(cut, a1[key], equal_nan=True), key


SPEC = tbtc.loads("signal x : real in [0, 1]\ntbt main = seq(F[0, 3] x > 0.7, G[0, 4] x < 0.9)")


def test_a_stream_state_is_refused_by_another_spec_or_place() -> None:
    mon = BatchMonitor(SPEC, None, 2)
    mon.update(np.array([[0.8], [0.1]]))
    state = mon.stream_state(1)
    assert str(state["kind"]) == "stream" and int(state["count"]) == 1
    other = tbtc.loads("signal x : real in [0, 1]\ntbt main = seq(F[0, 3] x > 0.7, "
                       "G[0, 5] x < 0.9)")
    with pytest.raises(UsageError, match="another spec or tree"):
        BatchMonitor(other, None, 3).restore_stream(0, state)
    with pytest.raises(UsageError, match="^stream state 1: the state was saved by a monitor "
                                         "of another spec"):
        BatchMonitor.from_streams(other, [BatchMonitor(other, None, 1).stream_state(0), state])
    with pytest.raises(UsageError, match="of a batch, not of one stream of a batch"):
        mon.restore_stream(0, mon.state())
    with pytest.raises(UsageError, match="of one stream of a batch, not of a monitor"):
        Monitor.restore(SPEC, state)
    with pytest.raises(UsageError, match=r"stream 2 is not one of this batch's \(0 … 1\)"):
        mon.stream_state(2)
    with pytest.raises(UsageError, match="at least one"):
        BatchMonitor.from_streams(SPEC, [])
    mon.restore_stream(0, state)                     # stream 1's past, now in stream 0 too
    assert mon.lengths.tolist() == [1, 1]
    want = SPEC.robustness({"x": [0.1, 0.75]})
    assert mon.update(np.array([[0.75], [0.75]])).tolist() == [want, want]


# ------------------------------------------------------------- what the spec hash covers
def test_a_state_restores_under_the_same_tree_written_otherwise_and_not_another() -> None:
    """The hash covers the tree the monitor runs (macros expanded, spans dropped), the
    signals and the params — not the text: a spec reformatted, commented, or with its
    macros written out restores; a changed bound, threshold or param does not."""
    text = ("signal x, y : real in [0, 1]\nparam lim = 0.9\nlet hold = G[0, 4] y < lim\n"
            "tbt main = seq(F[0, 3] x > 0.7, hold)\n")
    same_tree = ("# the same spec, reformatted\nsignal x, y : real in [0, 1]\n"
                 "param lim = 0.9\n\ntbt main =\n  seq(F[0,3] (x > 0.7),\n"
                 "      G[0, 4] (y < lim))   # hold, written out\n")
    mon = tbtc.loads(text).monitor(keep_samples=False)
    mon.update({"x": 0.8, "y": 0.5})
    back = Monitor.restore(tbtc.loads(same_tree), mon.state())
    assert back.update({"x": 0.1, "y": 0.2}) == mon.update({"x": 0.1, "y": 0.2})
    for changed in (text.replace("F[0, 3]", "F[0, 2]"), text.replace("0.7", "0.75"),
                    text.replace("lim = 0.9", "lim = 0.8"), text.replace("[0, 1]", "[0, 2]")):
        with pytest.raises(UsageError, match="another spec or tree"):
            Monitor.restore(tbtc.loads(changed), mon.state())
