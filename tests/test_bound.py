"""The separable lower bound (tbtc.milp.bound): never above the optimum, exact without
dynamics on box predicates, and infinite exactly when it proves infeasibility."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import tbtc
from budget import examples
from tbtc import ir
from tbtc.errors import EncodingError
from tbtc.milp.automaton import atoms_of
from tbtc.milp.bound import _affine, _halves, separable_bound
from tbtc.milp.encode_stl import atom_rho
from tbtc.milp.dynamics import SingleIntegrator
from tbtc.milp.repair import repair
from tbtc.testing import traces, trees

SIGS = (ir.SignalDecl("x", ir.SigType.REAL, -3.0, 3.0),
        ir.SignalDecl("y", ir.SigType.REAL, -3.0, 3.0))
MARGIN = 0.25


def spec_of(tree: ir.Tree) -> ir.Spec:
    return ir.Spec(SIGS, (ir.TreeDecl("main", tree),))


def bound(tree, columns, metric="l1", free_start=False):
    return separable_bound(tree, {d.name: d for d in SIGS}, columns, ("x", "y"), metric,
                           MARGIN, free_start)


def exact_atoms(tree: ir.Tree, columns) -> bool:
    """Every predicate of every atom is affine in exactly one signal: the bound is exact."""
    n = len(columns["x"])

    def exact(phi) -> bool:
        match phi:
            case ir.And(left=a, right=b) | ir.Or(left=a, right=b):
                return exact(a) and exact(b)
            case ir.BoolConst():
                return True
        got = _affine(atom_rho(phi), frozenset({"x", "y"}), {}, n)
        return got is not None and sum(v != 0 for v in got[0].values()) == 1

    return all(exact(a) and _halves(a, frozenset({"x", "y"}), {}, n) is not None
               for a in atoms_of(tree))


def milp(tree, columns, metric="l1", free_start=False, model=None):
    try:
        return repair(spec_of(tree), columns, model=model, method="milp", metric=metric,
                      margin=MARGIN, free_start=free_start, time_limit=20)
    except EncodingError:
        return None


@settings(max_examples=examples(120, 40), deadline=None)
@given(st.data())
def test_the_bound_never_exceeds_the_optimal_cost(data):
    tree = data.draw(trees(SIGS, max_depth=2, formula_depth=2))
    columns = data.draw(traces(SIGS, min_len=1, max_len=5))
    metric = data.draw(st.sampled_from(["l1", "linf"]))
    free = data.draw(st.booleans())
    model = data.draw(st.sampled_from([None, SingleIntegrator(v=1.0, dt=1.0,
                                                              signals=("x", "y"))]))
    res = milp(tree, columns, metric, free, model)
    assume(res is not None and res.status in ("repaired", "unchanged", "infeasible"))
    b = bound(tree, columns, metric, free)
    assume(b is not None)
    if res.status == "infeasible":
        return                               # any bound is below +∞
    assert res.status in ("repaired", "unchanged")
    assert b.value <= res.cost + 1e-4 * (1 + res.cost)
    if b.value == math.inf:
        pytest.fail("an infinite bound for a spec that has a repair")


@settings(max_examples=examples(100, 40), deadline=None)
@given(st.data())
def test_without_dynamics_the_bound_is_the_optimum_on_box_predicates(data):
    """No model, predicates x ~ c / y ~ c: every relaxation of the bound is exact."""
    tree = data.draw(trees(SIGS, max_depth=2, formula_depth=2))
    columns = data.draw(traces(SIGS, min_len=1, max_len=5))
    assume(exact_atoms(tree, columns))
    free = data.draw(st.booleans())
    res = milp(tree, columns, "l1", free)
    assume(res is not None and res.status in ("repaired", "unchanged", "infeasible"))
    b = bound(tree, columns, "l1", free)
    assume(b is not None)
    if res.status == "infeasible":
        assert b.value == math.inf
    else:
        assert b.value == pytest.approx(res.cost, abs=1e-4 * (1 + res.cost))


def test_an_unsatisfiable_leaf_is_named_before_any_solver_runs():
    spec = tbtc.loads("signal x : real in [-5, 10]\ntbt main = seq(F x > 0, fallback(x > 10))")
    res = tbtc.repair(spec, {"x": [0.0, 1.0, 2.0]})
    assert res.status == "infeasible"
    assert "the leaf at <string>:2:34" in res.message
    assert "declared bounds" in res.message
    assert res.solver_stats.get("solver") is None          # decided without a solver


def test_a_start_that_rules_out_every_repair_is_named():
    spec = tbtc.loads("signal x : real in [-5, 10]\ntbt main = G x > 3")
    res = tbtc.repair(spec, {"x": [0.0, 1.0, 2.0]})
    assert res.status == "infeasible"
    assert "starts as recorded (x = 0)" in res.message
    free = tbtc.repair(spec, {"x": [0.0, 1.0, 2.0]}, free_start=True)
    assert free.status == "repaired" and free.optimal       # the bound proves the optimum


def test_a_continuous_repair_prints_its_cost_next_to_a_proven_bound():
    spec = tbtc.load("specs/reach_avoid.tbt")
    t = np.linspace(0.0, 1.0, 40)
    demo = {"x": 1 + 6.5 * t, "y": 1 + 7.5 * t}                   # straight through the obstacle
    res = tbtc.repair(spec, demo, model=SingleIntegrator(v=1.0, dt=0.5))
    assert res.status == "repaired"
    assert res.bound is not None and 0 < res.bound <= res.cost + 1e-6
    assert res.optimal or "lower bound" in res.describe()
