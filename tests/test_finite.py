"""The tree automaton accepts exactly the traces with ρ ≥ δ; the finite-state repair is optimal."""
from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from budget import examples
from tbtc import ir
from tbtc.eval.offline import evaluate
from tbtc.eval.reference import robustness
from tbtc.milp.automaton import TreeAutomaton, atoms_of
from tbtc.milp.dynamics import Grid
from tbtc.milp.finite import TooLarge, finite_repair, propositional_values, step_costs
from tbtc.testing import traces, trees

SIGS = (ir.SignalDecl("x", ir.SigType.REAL, -3.0, 3.0),
        ir.SignalDecl("y", ir.SigType.REAL, -3.0, 3.0),
        ir.SignalDecl("b1", ir.SigType.BOOL))
GRID_SIGS = (ir.SignalDecl("x", ir.SigType.INT, 0.0, 2.0),
             ir.SignalDecl("y", ir.SigType.INT, 0.0, 2.0))


def accepts(tree: ir.Tree, columns: dict[str, np.ndarray], delta: float) -> bool:
    """Run the automaton on the trace's letters by set simulation."""
    n = len(next(iter(columns.values())))
    atoms = atoms_of(tree)
    vals = np.array([[propositional_values(a, columns, n)[t] >= delta for a in atoms]
                     for t in range(n)], dtype=bool).reshape(n, len(atoms))
    table, letters = np.unique(vals, axis=0, return_inverse=True) if n else (vals, [])
    auto = TreeAutomaton(tree, n, atoms, table)
    root = auto.root
    if n == 0:
        return root.empty
    states = set(root.init())
    first = True
    for t in range(n):
        states = {u for s in states for u in root.step(s, int(np.ravel(letters)[t]))}
        first = False
    return not first and any(root.accept(s) for s in states)


@settings(max_examples=examples(200, 60))
@given(st.data())
def test_automaton_accepts_exactly_the_traces_with_robustness_at_least_delta(data):
    tree = data.draw(trees(SIGS, max_depth=3, formula_depth=2))
    columns = data.draw(traces(SIGS, min_len=1, max_len=7))
    delta = data.draw(st.sampled_from([-1.5, -0.5, 0.0, 0.25, 1.0, 2.0]))
    rho = robustness(tree, columns)
    assert accepts(tree, columns, delta) == (rho >= delta)


# --------------------------------------------------------------------- repair
def brute_force(tree, grid: Grid, original, metric: str, delta: float):
    """The least cost over every path from the recorded start (None: none satisfies)."""
    dom, pred = grid.domain(), grid.steps()
    f = len(dom["x"])
    n = len(original["x"])
    cost = step_costs(dom, original, ("x", "y"), metric)
    start = int(np.flatnonzero((dom["x"] == original["x"][0]) & (dom["y"] == original["y"][0]))[0])
    best = None
    for moves in itertools.product(range(pred.shape[1]), repeat=n - 1):
        path = [start]
        for mv in moves:
            nxt = int(pred[path[-1], mv])       # pred is symmetric on a grid: neighbours
            if nxt == f:
                break
            path.append(nxt)
        if len(path) < n:
            continue
        cols = {"x": dom["x"][path], "y": dom["y"][path]}
        if evaluate(tree, cols).robustness >= delta:
            c = float(cost[np.arange(n), path].sum())
            best = c if best is None else min(best, c)
    return best


@st.composite
def grid_walks(draw, n_max: int = 5):
    obstacles = np.zeros((3, 3), dtype=bool)
    for cell in draw(st.lists(st.tuples(st.integers(0, 2), st.integers(0, 2)), max_size=2)):
        if cell != (0, 0):
            obstacles[cell[1], cell[0]] = True
    n = draw(st.integers(1, n_max))
    xs, ys = [0.0], [0.0]
    for _ in range(n - 1):          # the recording ignores the obstacles and may jump
        xs.append(float(draw(st.integers(0, 2))))
        ys.append(float(draw(st.integers(0, 2))))
    return Grid(obstacles), {"x": np.array(xs), "y": np.array(ys)}


@settings(max_examples=examples(150, 30))
@given(st.data())
def test_finite_repair_equals_brute_force_over_every_path(data):
    tree = data.draw(trees(GRID_SIGS, max_depth=3, formula_depth=2))
    grid, original = data.draw(grid_walks())
    metric = data.draw(st.sampled_from(["l1", "linf", "l2"]))
    delta = 1e-3
    decls = {d.name: d for d in GRID_SIGS}
    try:
        got = finite_repair(tree, decls, original, grid.domain(), grid.steps(), ("x", "y"),
                            metric, delta)
    except TooLarge:
        return
    want = brute_force(tree, grid, original, metric, delta)
    if want is None:
        assert got.columns is None
        return
    assert got.columns is not None and got.cost == pytest.approx(want, abs=1e-9)
    assert evaluate(tree, got.columns).robustness >= delta
    # the path follows the grid: every step a move or a stay, never an obstacle
    pos = np.c_[got.columns["x"], got.columns["y"]].astype(int)
    assert not grid.obstacles[pos[:, 1], pos[:, 0]].any()
    assert (np.abs(np.diff(pos, axis=0)).sum(axis=1) <= 1).all()


def test_equality_obstacles_need_no_search():
    """The issue's shape: obstacles written with `==`, which the branch and bound found hard."""
    import tbtc

    spec = tbtc.loads("""
        signal x, y : int in [0, 4]
        let goal = abs(x - 4) + abs(y - 4) < 0.5
        let safe = not (x == 1 and y == 1) and not (x == 2 and y == 3) and not (x == 3 and y == 1)
        tbt main = par[2](F G goal, G safe)
    """)
    grid = Grid(np.zeros((5, 5), dtype=bool))
    original = {"x": np.array([0, 1, 1, 1, 2, 2, 2, 3, 3, 3, 4], float),
                "y": np.array([0, 0, 1, 1, 1, 2, 3, 3, 3, 4, 4], float)}
    got = finite_repair(spec.tree(), {d.name: d for d in spec.signals}, original,
                        grid.domain(), grid.steps(), ("x", "y"), "l1", 1e-3)
    assert got.cost == 5.0 and got.states <= 4
    assert spec.robustness({**original, **got.columns}) > 0


def test_a_repeat_bound_past_the_trace_costs_nothing_extra():
    """repeat[0, 10^18]: the piece count saturates; the automaton stays small."""
    tree = ir.Repeat(0, 10 ** 18, ir.Leaf(ir.Eventually(0, None, ir.Compare(
        ir.Cmp.GE, ir.Var("x"), ir.Num(1.5)))))
    grid = Grid(np.zeros((3, 3), dtype=bool))
    original = {"x": np.zeros(6), "y": np.zeros(6)}
    got = finite_repair(tree, {d.name: d for d in GRID_SIGS}, original, grid.domain(),
                        grid.steps(), ("x", "y"), "l1", 1e-3)
    assert got.states < 10
    assert got.cost == brute_force(tree, grid, original, "l1", 1e-3) == 3.0   # x = 1, 2 at the end


def test_obstacles_spelt_as_a_long_and_cost_what_obstacles_in_the_map_cost():
    """253 `not (x == c and y == r)` terms over a serpentine 24 × 24 map (the shape of a
    grid spec over a large map): repairing against them on a free grid costs exactly
    what repairing without them on the map that blocks those cells costs."""
    import tbtc
    from tbtc.milp.repair import repair

    n = 24
    walls = np.zeros((n, n), dtype=bool)
    for r in range(1, n - 1, 2):
        walls[r] = True
        walls[r, n - 1 if r % 4 == 1 else 0] = False
    head = f"signal x, y : int in [0, {n - 1}]\nlet goal = abs(x - {n - 1}) + abs(y - {n - 1}) < 0.5\n"
    safe = " and ".join(f"not (x == {c} and y == {r})" for r, c in np.argwhere(walls))
    in_spec = tbtc.loads(head + f"tbt main = par[2](F G goal, G ({safe}))")
    in_map = tbtc.loads(head + "tbt main = F G goal")
    steps = np.minimum(np.arange(n * n // 2 + 2 * n), n - 1).astype(float)
    demo = {"x": steps, "y": steps}
    a = repair(in_spec, demo, Grid(np.zeros((n, n), dtype=bool)))
    b = repair(in_map, demo, Grid(walls))
    assert a.status == b.status == "repaired" and a.optimal and b.optimal
    assert a.cost == b.cost
    assert evaluate(in_spec.tree(), a.trace).robustness > 0
