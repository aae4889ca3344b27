"""The repair chain: which strategy answers, time limits that hold, explanations, the API."""
from __future__ import annotations

import doctest

import numpy as np
import pytest

import tbtc
from tbtc.milp.dynamics import Grid, SingleIntegrator
from tbtc.milp.problem import Status
from tbtc.milp.repair import repair

GRID_SPEC = "specs/gridworld.tbt"
GRID_MAP = "examples/maps/grid10.txt"


def test_doctests_of_the_api_and_models_modules():
    import tbtc.api
    import tbtc.models

    for module in (tbtc.api, tbtc.models):
        assert doctest.testmod(module).failed == 0


def test_spec_repair_takes_a_model_string_and_is_the_library_repair():
    spec = tbtc.load(GRID_SPEC)
    trace = "examples/traces/gridworld_obstacle.csv"
    res = spec.repair(trace, model=f"grid:{GRID_MAP}")
    want = repair(spec, tbtc.api.as_trace(spec, trace), Grid.from_file(GRID_MAP))
    assert res.status is Status.REPAIRED and res.cost == want.cost == 14.0
    assert res.optimal and res.solver_stats["solver"] == "automaton"


def test_a_goal_farther_than_the_recording_is_long_is_explained():
    spec = tbtc.load(GRID_SPEC)
    res = spec.repair({"x": np.zeros(18), "y": np.zeros(18)}, model=f"grid:{GRID_MAP}")
    assert res.status is Status.INFEASIBLE
    assert "at least 19 samples" in res.message and "has 18" in res.message
    assert res.cost == 0 and res.trace["x"].tolist() == [0.0] * 18


def test_a_start_on_an_obstacle_and_an_unsatisfiable_tree_are_explained():
    spec = tbtc.load(GRID_SPEC)
    res = spec.repair({"x": np.r_[2.0, np.zeros(20)], "y": np.r_[2.0, np.zeros(20)]},
                      model=f"grid:{GRID_MAP}")
    assert res.status is Status.INFEASIBLE and "not a free cell" in res.message
    never = tbtc.loads("signal x, y : int in [0, 9]\ntbt main = F (x > 20)")
    res = never.repair({"x": np.zeros(5), "y": np.zeros(5)}, model=f"grid:{GRID_MAP}")
    assert res.status is Status.INFEASIBLE and "unsatisfiable" in res.message


def test_a_trace_that_jumps_on_the_grid_is_repaired_though_it_satisfies_the_tree():
    spec = tbtc.loads("signal x, y : int in [0, 9]\ntbt main = F (x > 1.5)")
    jump = {"x": np.array([0.0, 2.0, 2.0]), "y": np.zeros(3)}
    assert spec.robustness(jump) > 0
    res = spec.repair(jump, model=Grid(np.zeros((3, 3), dtype=bool)))
    assert res.status is Status.REPAIRED
    assert np.abs(np.diff(res.trace["x"])).max() <= 1 and res.robustness_after > 0


def test_the_default_method_on_a_grid_is_exact_and_equals_milp():
    spec = tbtc.load(GRID_SPEC)
    grid = Grid.from_file(GRID_MAP)
    trace = tbtc.api.as_trace(spec, "examples/traces/gridworld_obstacle.csv")
    auto, milp = repair(spec, trace, grid), repair(spec, trace, grid, method="milp")
    assert auto.cost == milp.cost and auto.optimal and auto.gap == 0.0
    assert "optimal" in auto.describe()


def test_continuous_default_is_a_verified_landmark_the_milp_can_only_improve():
    spec = tbtc.loads("signal x : real in [0, 10]\ntbt main = F[0, 3] x >= 5 and G x <= 8")
    trace = {"x": np.array([1.0, 2.0, 3.0, 4.0])}
    model = SingleIntegrator(v=2.0, dt=1.0, signals=("x",))
    auto = repair(spec, trace, model)
    milp = repair(spec, trace, model, method="milp")
    land = repair(spec, trace, model, method="landmark")
    assert auto.status is milp.status is land.status is Status.REPAIRED
    assert milp.cost <= auto.cost + 1e-6 and auto.cost <= land.cost + 1e-6
    assert auto.robustness_after >= 1e-3


def test_the_time_limit_holds_and_what_was_found_is_kept():
    """A 120-sample continuous repair whose MILP needs seconds: stopped at the limit with
    the landmark (verified) and the gap said."""
    spec = tbtc.load("specs/reach_avoid.tbt")
    rng = np.random.default_rng(3)
    n = 120
    t = np.linspace(0, 1, n)
    demo = {"x": 1 + 5.5 * t + 0.05 * rng.standard_normal(n),       # through the obstacle,
            "y": 2 + 4.0 * t + 0.05 * rng.standard_normal(n)}       # short of the goal
    model = SingleIntegrator(v=0.5, dt=1.0)
    res = repair(spec, demo, model, time_limit=1.0)
    assert res.status is Status.REPAIRED and res.robustness_after >= 1e-3
    if not res.optimal:
        assert "not proven optimal" in res.describe()


def test_bad_margins_and_time_limits_are_usage_errors():
    from tbtc.errors import UsageError

    spec = tbtc.load(GRID_SPEC)
    trace = {"x": np.zeros(3), "y": np.zeros(3)}
    for margin in (0.0, -5.0, float("inf"), float("nan")):
        with pytest.raises(UsageError, match="margin"):
            repair(spec, trace, margin=margin)
    with pytest.raises(UsageError, match="time_limit"):
        repair(spec, trace, time_limit=-1.0)


def test_the_finite_state_search_polls_the_deadline_every_layer():
    """A deadline already passed stops the search at its first layer (no wall-clock
    assertion: the layer it stopped at is reported)."""
    spec = tbtc.load(GRID_SPEC)
    rng = np.random.default_rng(0)
    steps = rng.integers(0, 2, 20000)
    xs = np.clip(np.cumsum(steps), 0, 9).astype(float)
    demo = {"x": np.r_[0.0, xs[:-1]], "y": np.zeros(20000)}
    res = repair(spec, demo, Grid.from_file(GRID_MAP), time_limit=0)
    assert res.status is Status.TIME_LIMIT and not res.ok
    assert "passed its deadline at step 0 of 20000" in res.message
