"""The landmark LP's speed-ups (benchmarks/README.md, repair_racecar.py) against references:
the l1 distance as x − v = p − q on real signals (its optimum is scipy's on the two-row
form d ≥ |x − v|), and a warm start from another round's basis (``Model.start``: the
same optimum as a cold solve, every row held)."""
from __future__ import annotations

import numpy as np
import pytest
from budget import examples
from hypothesis import given, settings
from hypothesis import strategies as st

from tbtc.milp.model import Model, VarType
from tbtc.milp.problem import set_distance
from tbtc.milp.solvers import available, solve

pytestmark = pytest.mark.skipif(not available("highs"), reason="highspy not installed")
scipy_optimize = pytest.importorskip("scipy.optimize")


def _program(seed: int, k: int, n: int, shift: float = 0.0):
    """States x (k × n) in a box, a chain x_{t+1} − x_t ∈ [−s, s], and a few random
    "ρ ≥ 0" rows a·x ≥ b; the recording v; ``shift`` tilts the rows (a re-linearization)."""
    rng = np.random.default_rng(seed)
    v = rng.uniform(-2, 2, (k, n))
    rows = [(rng.normal(size=(k, n)) + shift, rng.uniform(-1, 1)) for _ in range(3)]
    return v, rows, 0.5


def _model(v, rows, step, vtype=VarType.CONTINUOUS) -> tuple[Model, np.ndarray]:
    k, n = v.shape
    m = Model()
    x = m.add_vars(k * n, -3.0, 3.0, vtype=vtype, name="x").reshape(k, n)
    for i in range(k):
        t = np.arange(n - 1)
        m.add_rows(np.r_[t, t], np.r_[x[i, 1:], x[i, :-1]], np.r_[np.ones(n - 1),
                   -np.ones(n - 1)], np.full(n - 1, -step), np.full(n - 1, step), name="step")
    for a, b in rows:
        m.add_row(x.ravel(), a.ravel(), b, np.inf, name="atom")
    set_distance(m, {f"s{i}": x[i] for i in range(k)}, {f"s{i}": v[i] for i in range(k)}, "l1")
    return m, x


def _reference(v, rows, step) -> float | None:
    """min Σ d, d ≥ x − v, d ≥ v − x with the same rows, by scipy (HiGHS inside, but the
    two-row form built here independently)."""
    k, n = v.shape
    nx = k * n
    c = np.r_[np.zeros(nx), np.ones(nx)]
    a_ub, b_ub = [], []
    eye = np.eye(nx)
    a_ub += [np.c_[eye, -eye], np.c_[-eye, -eye]]
    b_ub += [v.ravel(), -v.ravel()]
    for i in range(k):
        for t in range(n - 1):
            r = np.zeros(2 * nx)
            r[i * n + t + 1], r[i * n + t] = 1.0, -1.0
            a_ub += [r[None], -r[None]]
            b_ub += [[step], [step]]
    for a, b in rows:
        a_ub.append(np.r_[-a.ravel(), np.zeros(nx)][None])
        b_ub.append([-b])
    res = scipy_optimize.linprog(c, A_ub=np.vstack(a_ub), b_ub=np.concatenate(b_ub),
                                 bounds=[(-3, 3)] * nx + [(0, None)] * nx, method="highs")
    return float(res.fun) if res.status == 0 else None


@settings(max_examples=examples(200), deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 2), st.integers(2, 12))
def test_the_split_l1_distance_has_the_two_row_optimum(seed, k, n):
    v, rows, step = _program(seed, k, n)
    m, _ = _model(v, rows, step)
    assert m.num_rows == k * (n - 1) + len(rows) + k * n      # one distance row per sample
    sol = solve(m, "highs")
    want = _reference(v, rows, step)
    if want is None:
        assert not sol.status.has_solution
        return
    assert sol.status.has_solution
    assert sol.objective == pytest.approx(want, abs=1e-6, rel=1e-7)
    assert m.violation(sol.x) == []


def test_integer_signals_keep_two_distance_rows_per_sample():
    v, rows, step = _program(0, 1, 5)
    m, _ = _model(np.round(v), [], step, vtype=VarType.INTEGER)
    assert m.num_rows == 4 + 2 * 5


@settings(max_examples=examples(200), deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 2), st.integers(2, 12),
       st.floats(-0.5, 0.5))
def test_a_warm_start_from_another_rounds_basis_solves_to_the_cold_optimum(seed, k, n, shift):
    v, rows, step = _program(seed, k, n)
    first, _ = _model(v, rows, step)
    before = solve(first, "highs")
    v2, rows2, _ = _program(seed, k, n, shift)
    cold, _ = _model(v, rows2, step)
    warm, _ = _model(v, rows2, step)
    warm.start = before.basis
    a, b = solve(cold, "highs"), solve(warm, "highs")
    assert a.status == b.status
    if a.status.has_solution:
        assert b.objective == pytest.approx(a.objective, abs=1e-6, rel=1e-7)
        assert warm.violation(b.x) == []
        assert b.basis is not None


def test_a_basis_of_another_shape_is_ignored():
    v, rows, step = _program(1, 1, 6)
    small, _ = _model(v[:, :4], [(a[:, :4], b) for a, b in rows], step)
    basis = solve(small, "highs").basis
    m, _ = _model(v, rows, step)
    m.start = basis
    sol, cold = solve(m, "highs"), solve(_model(v, rows, step)[0], "highs")
    assert sol.status == cold.status
    if cold.status.has_solution:
        assert sol.objective == pytest.approx(cold.objective, abs=1e-6)
