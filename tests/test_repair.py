"""Tests of tbtc.milp.repair: optimal against brute force on tiny grids, verified, typed errors."""
from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from budget import examples
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import tbtc
from tbtc import ir
from tbtc.errors import EncodingError, RepairFailed, SolverUnavailable
from tbtc.eval.offline import evaluate
from tbtc.milp.encode import DEFAULT_MARGIN
from tbtc.milp.model import Model
from tbtc.milp.repair import CUSHION, RepairResult, distance, repair
from tbtc.testing import trees
from tbtc.trace import Trace

MOVES = ((0, 0), (1, 0), (-1, 0), (0, 1), (0, -1))


class Grid:
    """4-neighbour moves (or staying) on the cells of x, y: |Δx| + |Δy| ≤ 1."""

    signals = ("x", "y")

    def constrain(self, m: Model, states, original, length: int, free_start: bool) -> None:
        x, y = states["x"], states["y"]
        for t in range(length - 1):
            a = m.add_vars(2, 0.0, 1.0, name="step")
            for s, av in ((x, a[0]), (y, a[1])):
                m.add_row([av, s[t + 1], s[t]], [1, -1, 1], 0, np.inf)
                m.add_row([av, s[t + 1], s[t]], [1, 1, -1], 0, np.inf)
            m.add_row(a, [1, 1], -np.inf, 1)
        if not free_start:
            m.fix(np.array([x[0], y[0]]), [original["x"][0], original["y"][0]])


def _paths(size: int, length: int, starts):
    for start in starts:
        for moves in itertools.product(MOVES, repeat=length - 1):
            cells = [start]
            for dx, dy in moves:
                cx, cy = cells[-1][0] + dx, cells[-1][1] + dy
                if not (0 <= cx < size and 0 <= cy < size):
                    break
                cells.append((cx, cy))
            else:
                yield np.array(cells, dtype=float)


def _brute_force(tree, original, size: int, metric: str, free_start: bool,
                 blocked: frozenset = frozenset()) -> float:
    n = len(original["x"])
    starts = (itertools.product(range(size), repeat=2) if free_start
              else [(original["x"][0], original["y"][0])])
    best = math.inf
    for cells in _paths(size, n, starts):
        if blocked and any((cx, cy) in blocked for cx, cy in cells):
            continue
        cols = {"x": cells[:, 0], "y": cells[:, 1]}
        cost = distance(cols, original, ("x", "y"), metric)
        if cost < best and evaluate(tree, cols).robustness >= DEFAULT_MARGIN:
            best = cost
    return best


def _grid_signals(size: int) -> tuple[ir.SignalDecl, ...]:
    return tuple(ir.SignalDecl(n, ir.SigType.INT, 0.0, float(size - 1)) for n in ("x", "y"))


def _at(cx: int, cy: int) -> ir.Formula:
    dist = ir.BinOp(ir.ArithOp.ADD,
                    ir.Call(ir.Func.ABS, (ir.BinOp(ir.ArithOp.SUB, ir.Var("x"), ir.Num(cx)),)),
                    ir.Call(ir.Func.ABS, (ir.BinOp(ir.ArithOp.SUB, ir.Var("y"), ir.Num(cy)),)))
    return ir.Compare(ir.Cmp.LT, dist, ir.Num(0.5))


def _grid_trees(size: int):
    """Trees of grid tasks: reach / avoid cells, half-planes between cells, under F, G, and, or."""
    c = st.integers(0, size - 1)
    atoms = st.one_of(
        st.builds(_at, c, c),
        st.builds(lambda a, b: ir.Not(_at(a, b)), c, c),
        st.builds(lambda v, op, k: ir.Compare(op, ir.Var(v), ir.Num(k + 0.5)),
                  st.sampled_from("xy"), st.sampled_from([ir.Cmp.LE, ir.Cmp.GE]),
                  st.integers(0, size - 2)))
    window = st.one_of(st.just((0, None)), st.tuples(st.integers(0, 1), st.integers(1, 3)))
    formulas = st.recursive(atoms, lambda sub: st.one_of(
        st.builds(lambda w, a: ir.Eventually(w[0], w[1], a), window, sub),
        st.builds(lambda w, a: ir.Always(w[0], w[1], a), window, sub),
        st.builds(ir.And, sub, sub), st.builds(ir.Or, sub, sub)), max_leaves=3)
    # a bare atom reads only the first sample, which the dynamics fixes: mostly wrap it
    leaves = st.builds(ir.Leaf, st.one_of(
        st.builds(lambda w, a: ir.Eventually(w[0], w[1], a), window, formulas),
        st.builds(lambda w, a: ir.Always(w[0], w[1], a), window, formulas), formulas))
    return st.recursive(leaves, lambda sub: st.one_of(
        st.builds(lambda k: ir.Sequence(tuple(k)), st.lists(sub, min_size=2, max_size=2)),
        st.builds(lambda k: ir.Fallback(tuple(k)), st.lists(sub, min_size=1, max_size=2)),
        st.lists(sub, min_size=2, max_size=3).flatmap(lambda k: st.integers(1, len(k)).map(
            lambda m: ir.Parallel(m, tuple(k)))),
        st.builds(ir.Timeout, st.integers(1, 3), sub),
        st.builds(lambda a, t: ir.Repeat(a, a + 1, t), st.integers(0, 1), sub)), max_leaves=3)


def _grid_cases(size: int, max_len: int):
    cell = st.integers(0, size - 1).map(float)
    grid = _grid_trees(size)
    return st.tuples(st.one_of(grid, grid, grid,
                               trees(_grid_signals(size), max_depth=2, formula_depth=2)),
                     st.integers(2, max_len).flatmap(lambda n: st.tuples(
                         st.lists(cell, min_size=n, max_size=n),
                         st.lists(cell, min_size=n, max_size=n))),
                     st.sampled_from(["l1", "linf"]))


_FILTERS = [HealthCheck.filter_too_much]   # _repairable keeps about one draw in ten


@st.composite
def _repairable(draw, size: int, max_len: int):
    """(tree, (xs, ys), metric) where a model-feasible path from (xs[0], ys[0]) meets the tree."""
    tree = draw(_grid_trees(size))
    n = draw(st.integers(2, max_len))
    cell = st.integers(0, size - 1).map(float)
    path = [(draw(cell), draw(cell))]
    for dx, dy in draw(st.lists(st.sampled_from(MOVES), min_size=n - 1, max_size=n - 1)):
        cx, cy = path[-1][0] + dx, path[-1][1] + dy
        path.append((cx, cy) if 0 <= cx < size and 0 <= cy < size else path[-1])
    cells = np.array(path)
    assume(evaluate(tree, {"x": cells[:, 0], "y": cells[:, 1]}).robustness >= DEFAULT_MARGIN)
    xs = [path[0][0]] + draw(st.lists(cell, min_size=n - 1, max_size=n - 1))
    ys = [path[0][1]] + draw(st.lists(cell, min_size=n - 1, max_size=n - 1))
    if draw(st.integers(0, 3)):     # mostly a recorded trace that needs repair
        assume(evaluate(tree, {"x": np.array(xs), "y": np.array(ys)}).robustness
               < DEFAULT_MARGIN)
    return tree, (xs, ys), draw(st.sampled_from(["l1", "linf"]))


def _check_optimal(case, size: int, free_start: bool) -> None:
    tree, (xs, ys), metric = case
    spec = ir.Spec(_grid_signals(size), (ir.TreeDecl("main", tree),))
    original = {"x": np.array(xs), "y": np.array(ys)}
    res = repair(spec, original, Grid(), method="milp", metric=metric, free_start=free_start)
    want = _brute_force(tree, original, size, metric, free_start)
    if res.status == "unchanged":
        assert res.robustness_before >= DEFAULT_MARGIN and res.cost == 0
        return
    if math.isinf(want):
        assert res.status == "infeasible", res.message
        return
    assert res.status == "repaired", res.message
    assert res.robustness_after >= DEFAULT_MARGIN
    assert res.cost == pytest.approx(want)


@settings(max_examples=examples(60, 15), deadline=None, suppress_health_check=_FILTERS)
@given(_repairable(size=3, max_len=5))
def test_milp_repair_cost_is_the_brute_force_minimum(case):
    _check_optimal(case, 3, free_start=False)


@settings(max_examples=examples(40, 10), deadline=None)
@given(_grid_cases(size=3, max_len=5))
def test_milp_repair_is_infeasible_exactly_when_brute_force_finds_no_path(case):
    _check_optimal(case, 3, free_start=False)


@settings(max_examples=examples(30, 10), deadline=None)
@given(_grid_cases(size=2, max_len=4))
def test_milp_repair_with_free_start_is_the_brute_force_minimum(case):
    _check_optimal(case, 2, free_start=True)


@settings(max_examples=examples(60, 15), deadline=None, suppress_health_check=_FILTERS)
@given(_repairable(size=3, max_len=5))
def test_landmark_repair_is_verified_and_no_cheaper_than_milp(case):
    tree, (xs, ys), metric = case
    spec = ir.Spec(_grid_signals(3), (ir.TreeDecl("main", tree),))
    original = {"x": np.array(xs), "y": np.array(ys)}
    res = repair(spec, original, Grid(), method="landmark", metric=metric)
    assert res.status in ("unchanged", "repaired", "infeasible"), res.message
    if res.status == "repaired":
        assert res.robustness_after >= DEFAULT_MARGIN
        best = repair(spec, original, Grid(), method="milp", metric=metric)
        assert best.status == "repaired" and res.cost >= best.cost - 1e-6
    elif res.status == "infeasible":
        assert res.message and res.trace == Trace(original, len(xs))


# --------------------------------------------------------------------- examples
_GRID = """
signal x, y : int in [0, 3]
let at(cx, cy) = abs(x - cx) + abs(y - cy) < 0.5
tbt main = par[2](F G at(3, 3), G not at(1, 1))
tbt tour = seq(F at(0, 3), F at(3, 3))
"""
_DETOUR = {"x": np.array([0, 1, 1, 1, 2, 2, 3.]), "y": np.array([0, 0, 1, 2, 2, 3, 3.])}


@pytest.mark.parametrize("metric", ["l1", "linf"])
@pytest.mark.parametrize("tree", ["main", "tour"])
def test_grid_example_is_the_brute_force_minimum(tree, metric):
    spec = tbtc.loads(_GRID)
    res = repair(spec, _DETOUR, Grid(), tree=tree, method="milp", metric=metric)
    assert res.status == "repaired"
    assert res.cost == _brute_force(spec.tree(tree), _DETOUR, 4, metric, False)
    assert res.trace.names == ("x", "y") and res.trace["x"][0] == 0 and res.trace["y"][0] == 0
    assert res.solver_stats["solver"] == "highs"


def test_landmark_follows_the_recorded_detour():
    spec = tbtc.loads(_GRID)
    res = repair(spec, _DETOUR, Grid(), method="landmark")
    assert res.status == "repaired" and res.landmarks_tried >= 1
    assert res.robustness_after >= DEFAULT_MARGIN


def test_satisfied_trace_is_returned_unchanged():
    spec = tbtc.loads(_GRID)
    good = {"x": np.array([0, 0, 0, 0, 1, 2, 3, 3.]), "y": np.array([0, 1, 2, 3, 3, 3, 3, 3.])}
    res = repair(spec, good, Grid(), tree="tour")
    assert res.status == "unchanged" and res.cost == 0 and res.trace == Trace(good, 8)


def test_infeasible_repair_says_so_and_keeps_the_trace():
    spec = tbtc.loads(_GRID)
    short = {"x": np.array([0, 0.]), "y": np.array([0, 0.])}
    res = repair(spec, short, Grid(), tree="tour")
    assert res.status == "infeasible" and "satisfies" in res.message
    assert res.trace == Trace(short, 2) and not res.ok
    with pytest.raises(RepairFailed, match="infeasible"):
        res.raise_for_status()
    assert isinstance(repair(spec, short, Grid(), tree="tour", free_start=True), RepairResult)


def test_extra_columns_and_ungoverned_signals_stay_as_recorded():
    spec = tbtc.loads(_GRID + "signal b : bool\ntbt flag = G (b or x >= 0.5)\n")
    tr = {"x": np.array([0, 0, 1.]), "y": np.array([0, 0, 0.]), "b": np.array([1, 0, 0.]),
          "t": np.array([0.0, 0.1, 0.2])}
    res = repair(spec, tr, Grid(), tree="flag", method="milp")
    assert res.status == "repaired" and res.trace.names == ("x", "y", "b", "t")
    assert list(res.trace["b"]) == [1, 0, 0] and list(res.trace["t"]) == [0.0, 0.1, 0.2]
    assert list(res.trace["x"]) == [0, 1, 1] and res.cost == 1


_REAL = """
signal x, y : real in [0, 10]
signal w : real
tbt main = G[0, 3] (x >= 2 and y <= 5)
tbt weird = F x * y > 2
tbt loose = F w > 1
"""


@pytest.mark.parametrize("metric", ["l1", "linf", "l2"])
def test_metrics_on_real_signals_without_dynamics(metric):
    spec = tbtc.loads(_REAL)
    tr = {"x": np.array([1, 2.5, 1.5, 3]), "y": np.array([5, 6, 4, 4.5]), "w": np.zeros(4)}
    res = repair(spec, tr, free_start=True, metric=metric,
                 method="landmark" if metric == "l2" else "milp")
    d = DEFAULT_MARGIN + CUSHION     # x ≥ 2 + d and y ≤ 5 − d on the first four samples
    moves = {"x": [1 + d, 0, 0.5 + d, 0], "y": [d, 1 + d, 0, 0]}
    want = {"l1": sum(moves["x"]) + sum(moves["y"]),
            "linf": sum(max(a, b) for a, b in zip(moves["x"], moves["y"])),
            "l2": sum(a * a for a in moves["x"] + moves["y"])}[metric]
    assert res.status == "repaired" and res.cost == pytest.approx(want, abs=1e-5)
    assert list(res.trace["w"]) == [0, 0, 0, 0]


def test_l2_landmark_with_fixed_choices_is_a_qp_on_highs():
    """The landmark fixes the F witness (the last sample, closest to 5): what is left is
    a QP, which HiGHS solves although the model has binaries."""
    spec = tbtc.loads("signal x : real in [0, 10]\ntbt main = F[0, 3] x >= 5")
    res = repair(spec, {"x": np.array([1.0, 2.0, 3.0, 4.0])}, method="landmark", metric="l2")
    assert res.status == "repaired"
    assert res.cost == pytest.approx((1 + DEFAULT_MARGIN + CUSHION) ** 2, abs=1e-6)
    np.testing.assert_allclose(res.trace["x"][:3], [1.0, 2.0, 3.0], atol=1e-5)   # QP tolerance


def test_l2_milp_on_highs_is_unavailable_with_a_hint():
    spec = tbtc.loads(_GRID)
    with pytest.raises(SolverUnavailable, match="quadratic") as err:
        repair(spec, _DETOUR, Grid(), method="milp", metric="l2")
    assert "gurobi" in err.value.hint


def test_unbounded_signal_is_an_encoding_error_naming_it():
    spec = tbtc.loads(_REAL)
    tr = {"x": np.zeros(3), "y": np.zeros(3), "w": np.zeros(3)}
    with pytest.raises(EncodingError, match="'w'"):
        repair(spec, tr, tree="loose")


def test_non_linear_predicate_is_an_encoding_error_naming_its_span():
    spec = tbtc.loads(_REAL)
    tr = {"x": np.zeros(3), "y": np.zeros(3), "w": np.zeros(3)}
    with pytest.raises(EncodingError, match="not linear") as err:
        repair(spec, tr, tree="weird")
    assert err.value.span is not None and err.value.span.line == 5


def test_landmark_out_of_time_says_so():
    spec = tbtc.loads(_GRID)
    res = repair(spec, _DETOUR, Grid(), method="landmark", time_limit=0.0)
    assert res.status == "time limit" and res.landmarks_tried == 0 and not res.ok


def test_bad_metric_or_method_is_a_usage_error():
    from tbtc.errors import UsageError

    spec = tbtc.loads(_GRID)
    with pytest.raises(UsageError, match="metric"):
        repair(spec, _DETOUR, Grid(), metric="l3")
    with pytest.raises(UsageError, match="method"):
        repair(spec, _DETOUR, Grid(), method="beam")


def test_doctests_of_the_repair_module():
    import doctest

    from tbtc.milp import repair as repair_module

    assert doctest.testmod(repair_module).failed == 0


@pytest.mark.parametrize("tree", ["main", "tour"])
@pytest.mark.parametrize("method", ["milp", "landmark"])
def test_repair_with_the_grid_dynamics_of_tbtc_milp_dynamics(tree, method):
    dynamics = pytest.importorskip("tbtc.milp.dynamics")
    obstacles = np.zeros((4, 4), dtype=bool)
    obstacles[2, 1] = obstacles[1, 2] = True         # rows are y, columns x
    grid = dynamics.Grid(obstacles)
    spec = tbtc.loads(_GRID)
    res = repair(spec, _DETOUR, grid, tree=tree, method=method)
    want = _brute_force(spec.tree(tree), _DETOUR, 4, "l1", False, frozenset({(1, 2), (2, 1)}))
    assert res.status == "repaired" and res.robustness_after >= DEFAULT_MARGIN
    cells = set(zip(res.trace["x"], res.trace["y"]))
    assert not cells & {(1.0, 2.0), (2.0, 1.0)}
    if method == "milp":
        assert res.cost == want
    else:
        assert res.cost >= want


@pytest.mark.parametrize("margin", [0, 0.0, -5, math.inf, math.nan, "0.1", True])
def test_repair_refuses_a_margin_that_is_not_a_finite_number_above_0(margin):
    from tbtc.errors import UsageError

    spec = tbtc.loads("signal x : real in [0, 10]; tbt main = F[0, 2] x >= 5")
    with pytest.raises(UsageError, match="margin must be a finite number > 0"):
        repair(spec, {"x": [1.0, 2.0, 4.0]}, margin=margin)


@pytest.mark.parametrize("limit", [-1, math.inf, math.nan, "5"])
def test_repair_refuses_a_time_limit_that_is_not_a_finite_number_of_seconds(limit):
    from tbtc.errors import UsageError

    spec = tbtc.loads("signal x : real in [0, 10]; tbt main = F[0, 2] x >= 5")
    with pytest.raises(UsageError, match="time_limit must be a finite number of seconds"):
        repair(spec, {"x": [1.0, 2.0, 4.0]}, time_limit=limit)


@pytest.mark.parametrize("method", ["landmark", "auto", "milp"])
def test_an_or_chain_deeper_than_the_recursion_limit_is_repaired_and_verified(method):
    """600 terms nest past Python's default stack (a RecursionError before): the repair
    walks on the deep thread and the encoder takes the chain as one flat choice.  The
    cheapest repair lifts one sample to the weakest term, x > 0, with the margin."""
    chain = " or ".join(f"x > {i}" for i in range(600))
    spec = tbtc.loads(f"signal x : real in [-5, 5000]\ntbt main = F ({chain})")
    assert spec.tree().depth > 600
    res = repair(spec, {"x": np.full(4, -1.0)}, method=method, margin=0.5,
                 time_limit=2 if method == "milp" else 30)
    assert res.status == "repaired"
    assert evaluate(spec.tree(), res.trace).robustness >= 0.5 - CUSHION
    assert res.cost >= 1.5 - 1e-4
    if method != "milp":        # the MILP's relaxation bound is 0: it may stop at its limit
        assert res.cost == pytest.approx(1.5, abs=1e-4)
        assert sorted(np.round(res.trace["x"], 4)) == [-1.0, -1.0, -1.0, 0.5]
