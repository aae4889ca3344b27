"""tbtc.online.scalar: float signal-mode operators hold ρ of every suffix of the prefix."""
from __future__ import annotations

import math

import numpy as np
from budget import examples
from hypothesis import given, settings
from hypothesis import strategies as st

from tbtc import ir
from tbtc.eval.offline import robustness
from tbtc.online.scalar import Signal, sliding
from tbtc.online.scalar_root import _signal

NAMES = ("x", "y")
VALUES = st.integers(-4, 4).map(lambda v: v / 2)


def atoms() -> st.SearchStrategy[ir.Formula]:
    compare = st.builds(ir.Compare, st.sampled_from(list(ir.Cmp)),
                        st.sampled_from(NAMES).map(ir.Var), VALUES.map(ir.Num))
    return st.one_of(compare, st.builds(ir.BoolConst, st.booleans()),
                     st.builds(ir.And, compare, compare))


def bounded(max_width: int = 3, max_leaves: int = 6) -> st.SearchStrategy[ir.Formula]:
    """Bounded STL over x, y: every operator, nested, intervals [a, a + w] with w ≤ max_width."""
    window = st.integers(0, 3).flatmap(
        lambda a: st.tuples(st.just(a), st.integers(a, a + max_width)))

    def extend(sub: st.SearchStrategy[ir.Formula]) -> st.SearchStrategy[ir.Formula]:
        return st.one_of(
            st.builds(ir.Not, sub),
            st.builds(lambda op, a, b: op(a, b),
                      st.sampled_from([ir.And, ir.Or, ir.Implies, ir.Iff]), sub, sub),
            st.builds(ir.Next, sub),
            st.builds(lambda op, iv, a: op(iv[0], iv[1], a),
                      st.sampled_from([ir.Eventually, ir.Always]), window, sub),
            st.builds(lambda iv, a, b: ir.Until(iv[0], iv[1], a, b), window, sub, sub))
    return st.recursive(atoms(), extend, max_leaves=max_leaves)


def samples(max_len: int, min_len: int = 0) -> st.SearchStrategy[list[list[float]]]:
    return st.lists(st.lists(VALUES, min_size=2, max_size=2), min_size=min_len, max_size=max_len)


def suffix(phi: ir.Formula, rows: list[list[float]], p: int, k: int) -> float:
    """ρ(φ, σ[p:k]) by the offline evaluator (tested against the reference)."""
    data = np.array(rows[p:k], dtype=np.float64).reshape(max(k - p, 0), 2)
    return robustness(phi, {n: data[:, j] for j, n in enumerate(NAMES)}, max(k - p, 0))


def check_every_suffix(phi: ir.Formula, rows: list[list[float]]) -> None:
    sig: Signal = _signal(phi, {n: j for j, n in enumerate(NAMES)})
    for k, row in enumerate(rows, start=1):
        sig.step(k, row)
        assert len(sig.fin) == max(0, k - sig.d + 1)          # the final part
        assert len(sig.fin) <= sig.end <= k
        for p in range(k + 2):
            assert sig.at(p) == suffix(phi, rows, p, k), (phi, k, p)
        assert sig.values(0, k + 2) == [sig.at(p) for p in range(k + 2)]


# --------------------------------------------------------------------- the law
@settings(max_examples=examples(1000, 200), deadline=None)
@given(bounded(), samples(10))
def test_float_signal_equals_offline_on_every_suffix_of_every_prefix(phi, rows) -> None:
    check_every_suffix(phi, rows)


@settings(max_examples=examples(100, 15), deadline=None)
@given(bounded(max_width=24, max_leaves=3), samples(40, min_len=20))
def test_float_signal_with_wide_windows_equals_offline(phi, rows) -> None:
    check_every_suffix(phi, rows)


def test_float_signal_nested_wide_windows_take_the_van_herk_path() -> None:
    phi = ir.Always(0, 3, ir.Eventually(0, 20, ir.Eventually(1, 21, ir.Compare(
        ir.Cmp.GT, ir.Var("x"), ir.Num(0.0)))))
    rng = np.random.default_rng(3)
    check_every_suffix(phi, (rng.integers(-4, 5, (60, 2)) / 2).tolist())


def test_float_window_over_an_atom_keeps_no_tail() -> None:
    """G[0,b] p: every window that reaches past the end holds ρ(p, ε) = −∞."""
    sig = _signal(ir.Always(0, 5, ir.Compare(ir.Cmp.GT, ir.Var("x"), ir.Num(0.0))),
                  {"x": 0, "y": 1})
    for k in range(1, 12):
        sig.step(k, [1.0, 0.0])
        assert sig.mid == () and sig.end == len(sig.fin) == max(0, k - 5)


# --------------------------------------------------------------------- sliding extrema
@settings(max_examples=examples(1000, 200), deadline=None)
@given(st.lists(st.one_of(VALUES, st.sampled_from([math.inf, -math.inf])), min_size=1,
                max_size=80).flatmap(lambda xs: st.tuples(st.just(xs),
                                                          st.integers(1, len(xs)))),
       st.sampled_from([min, max]))
def test_sliding_equals_the_extremum_of_every_window(case, op) -> None:
    xs, w = case
    assert sliding(list(xs), w, op) == [op(xs[i:i + w]) for i in range(len(xs) - w + 1)]
