"""Grid repair with tbtc's Grid: atoms decided on the free cells, landmarks by shortest path.

Both shortcuts are checked against what they replace: the MILP over every choice against
brute force over all obstacle-free paths, and the shortest path of a landmark against the
same landmark solved as a MILP by HiGHS.
"""
from __future__ import annotations

import copy
import itertools
import math

import numpy as np
import pytest
from budget import examples
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from test_repair import MOVES, _brute_force, _grid_signals, _grid_trees

import tbtc
from tbtc import ir
from tbtc.eval.offline import evaluate
from tbtc.milp.dynamics import Grid
from tbtc.milp.encode import DEFAULT_MARGIN, encode, solve_exact
from tbtc.milp.encode_landmark import fixings, witnesses
from tbtc.milp.paths import PathSolver, cheapest_path
from tbtc.milp.repair import CUSHION, _set_distance, distance, repair

SIZE = 3


@st.composite
def _cases(draw, max_len: int = 5):
    """(obstacles, tree, (xs, ys), metric): a recorded trace starting on a free cell."""
    obstacles = np.array(draw(st.lists(st.booleans(), min_size=SIZE * SIZE,
                                       max_size=SIZE * SIZE))).reshape(SIZE, SIZE)
    free = np.argwhere(~obstacles)
    assume(free.size)
    y0, x0 = free[draw(st.integers(0, len(free) - 1))]
    tree = draw(_grid_trees(SIZE))
    n = draw(st.integers(2, max_len))
    cell = st.integers(0, SIZE - 1).map(float)
    xs = [float(x0)] + draw(st.lists(cell, min_size=n - 1, max_size=n - 1))
    ys = [float(y0)] + draw(st.lists(cell, min_size=n - 1, max_size=n - 1))
    return obstacles, tree, (xs, ys), draw(st.sampled_from(["l1", "linf", "l2"]))


def _blocked(obstacles: np.ndarray) -> frozenset:
    return frozenset((float(x), float(y)) for y, x in np.argwhere(obstacles))


@settings(max_examples=examples(80, 20), deadline=None,
          suppress_health_check=[HealthCheck.filter_too_much])
@given(_cases())
def test_milp_on_a_grid_with_obstacles_is_the_brute_force_minimum(case):
    obstacles, tree, (xs, ys), metric = case
    spec = ir.Spec(_grid_signals(SIZE), (ir.TreeDecl("main", tree),))
    original = {"x": np.array(xs), "y": np.array(ys)}
    res = repair(spec, original, Grid(obstacles), metric=metric)   # l2 too: no MIQP needed
    want = _brute_force(tree, original, SIZE, metric, False, _blocked(obstacles))
    if res.status == "unchanged":
        return
    if math.isinf(want):
        assert res.status == "infeasible", res.message
    else:
        assert res.status == "repaired", res.message
        assert res.cost == pytest.approx(want)
    assert res.solver_stats["solver"] == "automaton"      # the exact shortest path, not HiGHS


def _landmark_both_ways(obstacles, tree, original, metric):
    """The first landmark (choices inside predicates free) by shortest path and by HiGHS."""
    spec = ir.Spec(_grid_signals(SIZE), (ir.TreeDecl("main", tree),))
    grid, n = Grid(obstacles), len(original["x"])
    enc = encode(tree, spec.signals, n, margin=DEFAULT_MARGIN + CUSHION, domain=grid.domain())
    assume(enc.static is None)
    grid.constrain(enc.model, enc.states, original, n, False)
    _set_distance(enc.model, enc.states, original, metric)
    segs = evaluate(tree, original, segments=True).segments
    fix = fixings(enc.groups, segs, witnesses(enc.groups, original, expressions=False))
    assume(fix is not None)
    found = PathSolver(enc.encoder, grid, original, ("x", "y"), metric,
                       DEFAULT_MARGIN + CUSHION, False).solve(fix)
    m = copy.copy(enc.model)
    if fix:
        m.fix(np.fromiter(fix, dtype=np.int64), np.fromiter(fix.values(), dtype=float))
    return found, solve_exact(m)


@settings(max_examples=examples(150, 30), deadline=None,
          suppress_health_check=[HealthCheck.filter_too_much])
@given(_cases())
def test_shortest_path_of_a_landmark_is_the_milp_optimum_of_that_landmark(case):
    obstacles, tree, (xs, ys), metric = case
    assume(metric != "l2")
    original = {"x": np.array(xs), "y": np.array(ys)}
    found, sol = _landmark_both_ways(obstacles, tree, original, metric)
    assert found is not NotImplemented
    if not sol.status.has_solution:
        assert found is None
        return
    assert found is not None
    assert distance(found, original, ("x", "y"), metric) == pytest.approx(sol.objective, abs=1e-6)
    assert evaluate(tree, found).robustness >= DEFAULT_MARGIN
    assert not any(obstacles[int(y), int(x)] for x, y in zip(found["x"], found["y"]))


@settings(max_examples=examples(80, 20), deadline=None,
          suppress_health_check=[HealthCheck.filter_too_much])
@given(_cases())
def test_landmark_repair_on_a_grid_is_verified_and_no_cheaper_than_milp(case):
    obstacles, tree, (xs, ys), metric = case
    spec = ir.Spec(_grid_signals(SIZE), (ir.TreeDecl("main", tree),))
    original = {"x": np.array(xs), "y": np.array(ys)}
    res = repair(spec, original, Grid(obstacles), method="landmark", metric=metric)
    assert res.status in ("unchanged", "repaired", "infeasible"), res.message
    if res.status != "repaired":
        return
    assert res.robustness_after >= DEFAULT_MARGIN
    assert not any(obstacles[int(y), int(x)] for x, y in zip(res.trace["x"], res.trace["y"]))
    best = repair(spec, original, Grid(obstacles), metric=metric)
    assert best.status == "repaired" and res.cost >= best.cost - 1e-6


@settings(max_examples=examples(100, 25), deadline=None)
@given(st.integers(1, 4), st.integers(1, 4), st.integers(1, 5), st.data())
def test_cheapest_path_is_the_minimum_over_all_walks(rows, cols, n, data):
    obstacles = np.array(data.draw(st.lists(st.booleans(), min_size=rows * cols,
                                            max_size=rows * cols))).reshape(rows, cols)
    assume(not obstacles.all())
    grid = Grid(obstacles, stay=data.draw(st.booleans()))
    dom, pred = grid.domain(), grid.steps()
    f = dom["x"].size
    cost = np.array(data.draw(st.lists(st.integers(0, 5), min_size=n * f, max_size=n * f)),
                    dtype=float).reshape(n, f)
    allowed = np.array(data.draw(st.lists(st.booleans(), min_size=n * f, max_size=n * f))
                       ).reshape(n, f)
    start = data.draw(st.one_of(st.none(), st.integers(0, f - 1)))
    moves = set(map(tuple, [(a, b) for b in range(f) for a in pred[b] if a < f]))
    best = math.inf
    for walk in itertools.product(range(f), repeat=n):
        if (start is not None and walk[0] != start) or not all(allowed[t, c] for t, c in
                                                              enumerate(walk)):
            continue
        if all((a, b) in moves for a, b in zip(walk, walk[1:])):
            best = min(best, sum(cost[t, c] for t, c in enumerate(walk)))
    path = cheapest_path(cost, allowed, pred, start)
    if math.isinf(best):
        assert path is None
    else:
        assert path is not None and cost[np.arange(n), path].sum() == best
        assert all((a, b) in moves for a, b in zip(path, path[1:]))


def test_grid_steps_are_the_four_neighbours_and_staying():
    grid = Grid(np.array([[0, 0], [1, 0]], dtype=bool))
    dom, pred = grid.domain(), grid.steps()
    cells = list(zip(dom["x"], dom["y"]))           # (0,0), (1,0), (1,1)
    assert cells == [(0, 0), (1, 0), (1, 1)]
    preds = [sorted(cells[a] for a in row if a < 3) for row in pred]
    assert preds == [[(0, 0), (1, 0)], [(0, 0), (1, 0), (1, 1)], [(1, 0), (1, 1)]]
    moving = Grid(grid.obstacles, stay=False).steps()
    assert [sorted(cells[a] for a in row if a < 3) for row in moving] == \
        [[(1, 0)], [(0, 0), (1, 1)], [(1, 0)]]


def test_obstacle_atoms_need_no_binaries_and_landmarks_no_solver():
    spec = tbtc.load("specs/gridworld.tbt")
    grid = Grid.from_file("examples/maps/grid10.txt")
    path = [(0, 0)] + [(x, 0) for x in range(1, 10)] + [(9, y) for y in range(1, 10)]
    path = path + [path[-1]] * (30 - len(path))
    original = {"x": np.array([p[0] for p in path], float),
                "y": np.array([p[1] for p in path], float)}
    original["x"][12], original["y"][12] = 8.0, 7.0            # through the obstacle (8, 7)
    pruned = encode(spec.tree(), spec.signals, 30, domain=grid.domain())
    full = encode(spec.tree(), spec.signals, 30)
    assert pruned.model.num_integer < full.model.num_integer / 4
    res = repair(spec, original, grid, method="landmark")
    assert res.status == "repaired" and res.solver_stats["solver"] == "paths"
    assert res.cost == repair(spec, original, grid).cost
