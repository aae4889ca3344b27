"""tbtc.online.future: each future operator's definition, spelt for floats and for arrays,
equals the operator's definition on an operand explicit below ``end`` and ρ(φ, ε) past it;
the settling step of a float window (past_fused.window_step) equals its numpy step and the
extremum of the last positions."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from budget import examples
from hypothesis import given, settings
from hypothesis import strategies as st

import tbtc
from tbtc import ir
from tbtc.errors import UsageError
from tbtc.online import make_monitor
from tbtc.online.first import build_formula
from tbtc.online.formula import FormulaOp
from tbtc.online.future import (ARRAYS, FLOATS, next_rows, suffix_push, until_fold, until_rows,
                                until_tail, until_terms, window_first, window_rows)
from tbtc.online.past_fused import PastStep, window_step
from tbtc.online.scalar import Signal
from tbtc.online.scalar_root import _signal
from test_online_scalar import NAMES, bounded, samples, suffix

INF = math.inf
VALUES = st.integers(-4, 4).map(lambda v: v / 2)
STREAMS = 3


def operand(draw) -> tuple[list[float], float, int]:
    """Values of an operand's positions 0 … end − 1, its ρ(φ, ε), and end."""
    vals = draw(st.lists(VALUES, max_size=14))
    return vals, draw(st.sampled_from([-INF, INF])), len(vals)


def as_signal(vals: list[float], empty: float) -> Signal:
    s = Signal(ir.BoolConst(True))
    s.fin, s.empty, s.end = list(vals), empty, len(vals)
    return s


def as_op(vals: list[float], empty: float, end: int = 0) -> FormulaOp:
    """The same operand in STREAMS streams, stream j's values shifted by j (so a mix-up
    of streams shows), written up to ``end`` (with ρ(φ, ε) past its values: a numpy
    operand holds every position below k)."""
    op = FormulaOp(ir.BoolConst(True), STREAMS)
    op.empty = empty
    rows = np.array(vals, dtype=np.float64).reshape(-1, 1) + np.arange(STREAMS)
    rows = np.concatenate([rows, np.full((max(end - len(vals), 0), STREAMS), empty)])
    op.sig.put(0, len(rows), rows)
    return op


def rows_of(inner, outer, count: int, fill: float, streams: int) -> list[list[float]]:
    """Streams × positions of ``(inner, outer)`` padded with ``fill`` to ``count``."""
    parts = [np.asarray(x, dtype=np.float64).reshape(len(x), streams) for x in (inner, outer)
             if len(x)]
    got = np.concatenate(parts) if parts else np.empty((0, streams))
    out = np.full((count, streams), fill)
    out[:len(got)] = got
    return out.T.tolist()


def at(vals: list[float], empty: float, i: int, shift: int = 0) -> float:
    return vals[i] + shift if i < len(vals) else empty


@st.composite
def windows(draw):
    case = operand(draw)
    a = draw(st.integers(0, 3))
    b = draw(st.one_of(st.none(), st.integers(a, a + 5)))
    return case, a, b, draw(st.booleans()), draw(st.integers(0, 6))


@settings(max_examples=examples(400, 80), deadline=None)
@given(windows())
def test_window_rows_are_the_window_extremum_at_every_position(c) -> None:
    (vals, empty, end), a, b, is_max, lo = c
    op, unit = (max, -INF) if is_max else (min, INF)
    fill = unit if b is None else empty                 # the operator's ρ(φ, ε)
    absorbing = b is not None and empty == -unit
    count = end + (b or 0) + 2
    for lane, kid, ops, streams in ((FLOATS, as_signal(vals, empty), op, 1),
                                    (ARRAYS, as_op(vals, empty),
                                     np.maximum if is_max else np.minimum, STREAMS)):
        inner, outer = window_rows(lane, kid, lo, end, a, b, ops, absorbing)
        got = rows_of(inner, outer, count, fill, streams)
        for j in range(streams):
            want = [op([at(vals, empty, i, j) for i in range(p + a, end)], default=unit)
                    if b is None else op(at(vals, empty, i, j) for i in range(p + a, p + b + 1))
                    for p in range(lo, lo + count)]
            assert got[j] == want


@settings(max_examples=examples(400, 80), deadline=None)
@given(st.lists(VALUES, min_size=1, max_size=20), st.integers(1, 8), st.booleans(),
       st.lists(VALUES, min_size=1, max_size=10))
def test_suffix_push_is_the_windows_one_sample_on(vals, w, is_max, more) -> None:
    """Sliding the windows that reach past the end by one final value each time equals
    recomputing them: op of the values from each window's start to the end."""
    op = max if is_max else min
    w = min(w, len(vals))
    xs = [op(vals[p:]) for p in range(len(vals) - w, len(vals))]
    for x in more:
        vals.append(x)
        suffix_push(xs, x, is_max)
        assert xs == [op(vals[p:]) for p in range(len(vals) - w, len(vals))]


@settings(max_examples=examples(400, 80), deadline=None)
@given(windows(), st.integers(0, 8))
def test_window_first_is_the_extremum_of_the_window_at_zero(c, done) -> None:
    (vals, empty, end), a, b, is_max, _ = c
    op, unit = (max, -INF) if is_max else (min, INF)
    hi = end + 2 if b is None else b + 1
    done = min(a + done, hi)
    for lane, kid, ops, streams in ((FLOATS, as_signal(vals, empty), op, 1),
                                    (ARRAYS, as_op(vals, empty),
                                     np.maximum if is_max else np.minimum, STREAMS)):
        for j in range(streams):
            acc = op([at(vals, empty, i, j) for i in range(a, done)], default=unit)
            start = acc if lane is FLOATS else np.full(STREAMS, acc)
            got = window_first(lane, start, kid, done, hi, end, ops, empty == -unit,
                               empty if lane is FLOATS else np.full(STREAMS, empty))
            got = got if lane is FLOATS else got[j]
            assert got == op([at(vals, empty, i, j) for i in range(a, hi)], default=unit)


@st.composite
def untils(draw):
    phi, psi = operand(draw), operand(draw)
    a = draw(st.integers(0, 3))
    return phi, psi, a, draw(st.integers(a, a + 4)), draw(st.integers(0, 5))


def until_at(phi, psi, p: int, a: int, b: int, j: int = 0) -> float:
    """ρ(φ U[a,b] ψ) at p, by its definition."""
    return max(min([at(*psi[:2], p + i, j)] + [at(*phi[:2], p + q, j) for q in range(i)])
               for i in range(a, b + 1))


@settings(max_examples=examples(400, 80), deadline=None)
@given(untils())
def test_until_rows_and_terms_are_the_definition(c) -> None:
    phi, psi, a, b, lo = c
    end = max(phi[2], psi[2])
    count = end + 2
    for lane, make, streams in ((FLOATS, as_signal, 1),
                                (ARRAYS, lambda v, e: as_op(v, e, end), STREAMS)):
        x, y = make(*phi[:2]), make(*psi[:2])
        got = rows_of(until_rows(lane, x, y, lo, count, end, a, b), (), count, -INF, streams)
        for j in range(streams):
            assert got[j] == [until_at(phi, psi, p, a, b, j) for p in range(lo, lo + count)]
        # the terms of position 0 in two runs: 0 … lo − 1, then lo … b
        unit = INF if lane is FLOATS else np.full(STREAMS, INF)
        cut = min(lo, b + 1)
        best, left = until_terms(lane, -unit, unit, lane.padded(x, 0, cut, end),
                                 lane.padded(y, 0, cut, end), a)
        best, left = until_terms(lane, best, left, lane.padded(x, cut, b + 1, end),
                                 lane.padded(y, cut, b + 1, end), max(a - cut, 0))
        for j in range(streams):
            assert (best if lane is FLOATS else best[j]) == until_at(phi, psi, 0, a, b, j)
            want = min([at(*phi[:2], q, j) for q in range(b + 1)])
            assert (left if lane is FLOATS else left[j]) == want


@settings(max_examples=examples(400, 80), deadline=None)
@given(untils(), st.integers(0, 14))
def test_until_fold_then_tail_is_the_definition(c, fin) -> None:
    """The running terms of the open positions, folded over the operand positions below
    ``fin`` (those that settle on the way), then continued over the rest and ρ(·, ε),
    give every position its value."""
    phi, psi, a, b, _ = c
    end = max(phi[2], psi[2])
    fin = min(fin, end)
    pad = (lambda vals, empty: vals + [empty] * (end - len(vals)))
    for lane, streams in ((FLOATS, 1), (ARRAYS, STREAMS)):
        row = (lambda v, q: v[q]) if lane is FLOATS else \
            (lambda v, q: np.full(STREAMS, v[q]) + np.arange(STREAMS))
        x, y = pad(*phi[:2]), pad(*psi[:2])
        best = left = [] if lane is FLOATS else np.empty((0, STREAMS))
        settled, lo = [], 0
        for q in range(fin):
            best, left, done = until_fold(lane, best, left, lo, q, row(x, q), row(y, q), a, b)
            settled += list(done)
            lo += len(done)
        assert lo == max(0, fin - b)
        xs = [row(x, q) for q in range(fin, end)]
        ys = [row(y, q) for q in range(fin, end)]
        tail = until_tail(lane, best, left, lo, fin, end, xs, ys, a, b, phi[1], psi[1])
        got = np.asarray(settled + list(tail), dtype=np.float64).reshape(-1, streams).T.tolist()
        for j in range(streams):
            assert got[j] == [until_at(phi, psi, p, a, b, j) for p in range(end)]


@settings(max_examples=examples(200, 50), deadline=None)
@given(st.builds(lambda v, e: (v, e, len(v)), st.lists(VALUES, max_size=10),
                 st.sampled_from([-INF, INF])),
       st.integers(0, 4))
def test_next_rows_are_the_operand_one_on(case, lo) -> None:
    vals, empty, end = case
    for lane, make, streams in ((FLOATS, as_signal, 1), (ARRAYS, as_op, STREAMS)):
        got = rows_of(next_rows(lane, make(vals, empty), lo, end), (), end + 2, empty,
                      streams)
        for j in range(streams):
            assert got[j] == [at(vals, empty, p + 1, j) for p in range(lo, lo + end + 2)]


@settings(max_examples=examples(300, 60), deadline=None)
@given(st.lists(VALUES, min_size=1, max_size=30), st.integers(1, 6), st.booleans())
def test_the_window_step_equals_the_numpy_step_and_the_last_extremum(xs, width, is_max) -> None:
    """A future window's settling step (floats) is O/H[0, width − 1] on the final stream: the
    numpy step of the same table (PastStep) and the extremum of the last ``width``."""
    step, _ = window_step(width, is_max)
    node = (ir.Once if is_max else ir.Historically)(0, width - 1, ir.Compare(
        ir.Cmp.GE, ir.Var("x"), ir.Num(0.0)))
    numpy_step = PastStep(node, 1)
    op = max if is_max else min
    for p, x in enumerate(xs):
        numpy_step.step(p + 1, {"x": np.array([x])})
        want = op(xs[max(0, p - width + 1):p + 1])
        assert step(p, x) == want == float(numpy_step.sig.at(p)[0])


def test_a_state_of_the_hand_written_float_window_is_refused_not_misread() -> None:
    """Before its settling step was generated, a float window held its deque as ``pos`` and
    ``val``: such a state (made here by renaming the fields of today's) is refused with the
    message that says so, not restored into the generated step."""
    spec = tbtc.loads("signal x, y : real in [-1, 2]\n"
                      "tbt main = F[0, 100] G[0, 20] (x > 0 and y < 1)")
    mon = make_monitor(spec)
    for i in range(30):
        mon.update({"x": (i % 7) / 3 - 1, "y": (i % 5) / 2 - 1})
    state = dict(mon.state())
    saved = json.loads(str(state["meta"]))
    ops = saved["ops"]
    for key in [key for key in ops if ".window." in key]:
        del ops[key]
        state.pop("a:" + key, None)
    for name in ("pos", "val"):
        ops[f"root.kid.{name}"] = ["qf", None]
        state[f"a:root.kid.{name}"] = np.zeros(3)
    state["meta"] = np.array(json.dumps(saved))
    with pytest.raises(UsageError, match="does not fit this monitor"):
        type(mon).restore(spec, state)
    assert type(mon).restore(spec, mon.state()).update({"x": 0.5, "y": 0.0}) == \
        mon.update({"x": 0.5, "y": 0.0})


@settings(max_examples=examples(300, 60), deadline=None)
@given(bounded(), samples(10))
def test_float_and_numpy_signals_of_one_formula_agree_with_offline_on_every_prefix(phi,
                                                                                  rows) -> None:
    """The two engines, each over the definitions here: at every prefix, every position of
    the float signal (one stream) and of the numpy one (three streams: the samples rolled)
    equals the offline value of that suffix."""
    names = {n: j for j, n in enumerate(NAMES)}
    one = _signal(phi, names)
    batch = build_formula(phi, STREAMS)
    streams = [rows[j:] + rows[:j] for j in range(STREAMS)]
    for k in range(1, len(rows) + 1):
        one.step(k, rows[k - 1])
        batch.step(k, {n: np.array([s[k - 1][j] for s in streams]) for n, j in names.items()})
        for p in range(k):
            want = [suffix(phi, s, p, k) for s in streams]
            assert one.at(p) == want[0]
            assert batch.sig.at(p).tolist() == want, (phi, k, p)
