"""Named reference problems with known optima, solved by every installed solver adapter."""
from __future__ import annotations

import sys
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Callable

import numpy as np
import pytest

from tbtc.errors import SolverUnavailable
from tbtc.milp.model import INF, Model, Status, VarType
from tbtc.milp.solvers import SOLVERS, available, solve
from tbtc.milp.solvers.gurobi import GurobiSolver
from tbtc.milp.solvers.highs import HighsSolver


@dataclass(frozen=True)
class Reference:
    model: Model
    status: Status
    objective: float | None = None
    x: tuple[float, ...] | None = None


def lp_0() -> Reference:
    """max x + y  s.t.  x + 2y <= 4, 3x + y <= 6, x, y >= 0  ->  (1.6, 1.2)."""
    m = Model("lp_0")
    x = m.add_vars(2, lb=0, name="x")
    m.add_rows([0, 0, 1, 1], [x[0], x[1], x[0], x[1]], [1, 2, 3, 1], [-INF, -INF], [4, 6])
    m.set_objective(x, [-1, -1])
    return Reference(m, Status.OPTIMAL, -2.8, (1.6, 1.2))


def lp_eq_free() -> Reference:
    """Free variables, an equality row, a ranged row and an objective constant."""
    m = Model("lp_eq_free")
    x = m.add_vars(2, lb=-INF, ub=INF, name="x")
    m.add_rows([0, 0], x, [1, 1], [3], [3], name="sum")              # x0 + x1 = 3
    m.add_rows([0, 0], x, [1, -1], [-1], [INF], name="gap")          # x0 - x1 >= -1
    m.add_rows([0], [x[1]], [1], [-5], [10], name="range")           # -5 <= x1 <= 10
    m.set_objective(x, [1, 2], constant=1.5)
    return Reference(m, Status.OPTIMAL, -0.5, (8.0, -5.0))


def milp_knapsack() -> Reference:
    """0/1 knapsack: values 10, 13, 7, 8, weights 3, 4, 2, 3, capacity 7 -> items 0 and 1."""
    m = Model("milp_knapsack")
    z = m.add_vars(4, vtype=VarType.BINARY, name="take")
    m.add_rows(np.zeros(4, int), z, [3, 4, 2, 3], [-INF], [7], name="capacity")
    m.set_objective(z, [-10, -13, -7, -8])
    return Reference(m, Status.OPTIMAL, -23.0, (1, 1, 0, 0))


def milp_integer() -> Reference:
    """General integers whose LP relaxation (1, 2.5) is not integral -> (1, 2)."""
    m = Model("milp_integer")
    x = m.add_vars(2, lb=0, ub=10, vtype=VarType.INTEGER, name="n")
    m.add_rows([0, 0, 1, 1], [x[0], x[1], x[0], x[1]], [2, 2, -2, 2], [-INF, -INF], [7, 3])
    m.set_objective(x, [-1, -1.1])
    return Reference(m, Status.OPTIMAL, -3.2, (1, 2))


def milp_fixed() -> Reference:
    """The knapsack with every item fixed (a landmark's binaries): an LP -> items 0 and 2."""
    m = milp_knapsack().model
    m.fix([0, 1, 2, 3], [1, 0, 1, 0])
    return Reference(m, Status.OPTIMAL, -17.0, (1, 0, 1, 0))


def milp_fixed_fractional() -> Reference:
    """An integer variable fixed to 0.5 has no integral value: infeasible, not an LP."""
    m = Model("milp_fixed_fractional")
    n = m.add_vars(1, lb=0, ub=3, vtype=VarType.INTEGER, name="n")
    m.fix(n, 0.5)
    m.set_objective(n, [1.0])
    return Reference(m, Status.INFEASIBLE)


def lp_infeasible() -> Reference:
    m = Model("lp_infeasible")
    x = m.add_vars(2, lb=0, ub=1, name="x")
    m.add_rows([0, 0], x, [1, 1], [5], [INF])
    m.set_objective(x, [1, 1])
    return Reference(m, Status.INFEASIBLE)


def lp_unbounded() -> Reference:
    m = Model("lp_unbounded")
    x = m.add_vars(2, lb=0, name="x")
    m.add_rows([0, 0], x, [1, -1], [-INF], [1])
    m.set_objective(x, [-1, 0])
    return Reference(m, Status.UNBOUNDED)


def qp_projection() -> Reference:
    """min (x-1)^2 + (y-2)^2  s.t.  x + y <= 2  ->  (0.5, 1.5), as ½xᵀ(2I)x - 2x - 4y + 5."""
    m = Model("qp_projection")
    x = m.add_vars(2, lb=-INF, name="p")
    m.add_rows([0, 0], x, [1, 1], [-INF], [2])
    m.set_objective(x, [-2, -4], constant=5.0)
    m.set_quadratic(x, x, [2, 2])
    return Reference(m, Status.OPTIMAL, 0.5, (0.5, 1.5))


def miqp_rounding() -> Reference:
    """min (x-0.6)^2 + (y-1.4)^2 over integers -> (1, 1)."""
    m = Model("miqp_rounding")
    x = m.add_vars(2, lb=-5, ub=5, vtype=VarType.INTEGER, name="n")
    m.set_objective(x, [-1.2, -2.8], constant=0.36 + 1.96)
    m.set_quadratic(x, x, [2, 2])
    return Reference(m, Status.OPTIMAL, 0.32, (1, 1))


def empty() -> Reference:
    m = Model("empty")
    m.set_objective([], [], constant=4.0)
    return Reference(m, Status.OPTIMAL, 4.0, ())


LINEAR: dict[str, Callable[[], Reference]] = {
    f.__name__: f for f in (lp_0, lp_eq_free, milp_knapsack, milp_integer, milp_fixed,
                            milp_fixed_fractional, lp_infeasible, lp_unbounded, empty)}
ADAPTERS = {"highs": HighsSolver, "gurobi": GurobiSolver}


def _solve_or_skip(ref: Reference, solver: str):
    if not available(solver):
        pytest.skip(f"{solver} is not installed (pip install 'tbtc[{solver}]')")
    try:
        return solve(ref.model, solver)
    except SolverUnavailable as e:
        if "licence" in str(e):
            pytest.skip(f"{solver}: {e}")
        raise


def _check(ref: Reference, sol) -> None:
    assert sol.status is ref.status, sol.stats
    if ref.status.has_solution:
        assert sol.objective == pytest.approx(ref.objective, abs=1e-6)
        np.testing.assert_allclose(sol.x, ref.x, atol=1e-6)
        assert ref.model.violation(sol.x) == []
    else:
        assert sol.x is None and sol.objective is None


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("problem", sorted(LINEAR))
def test_reference_problem_reaches_its_known_optimum(problem: str, solver: str) -> None:
    ref = LINEAR[problem]()
    sol = _solve_or_skip(ref, solver)
    _check(ref, sol)
    assert sol.solver == solver


@pytest.mark.parametrize("solver", [s for s in SOLVERS if ADAPTERS[s].QP_CAPABLE])
def test_convex_qp_reaches_its_known_optimum(solver: str) -> None:
    ref = qp_projection()
    _check(ref, _solve_or_skip(ref, solver))


@pytest.mark.parametrize("solver", SOLVERS)
def test_miqp_is_solved_or_refused_by_capability(solver: str) -> None:
    ref = miqp_rounding()
    if ADAPTERS[solver].MIQP_CAPABLE:
        _check(ref, _solve_or_skip(ref, solver))
    else:
        with pytest.raises(SolverUnavailable, match="mixed-integer quadratic"):
            solve(ref.model, solver)


@pytest.mark.parametrize("solver", [s for s in SOLVERS if ADAPTERS[s].QP_CAPABLE])
def test_qp_with_every_integer_fixed_is_solved_by_a_qp_solver(solver: str) -> None:
    ref = miqp_rounding()
    ref.model.fix([0, 1], [1, 2])        # (1-0.6)^2 + (2-1.4)^2
    _check(Reference(ref.model, Status.OPTIMAL, 0.52, (1, 2)), _solve_or_skip(ref, solver))


def test_only_free_or_fractional_integers_make_a_model_integral() -> None:
    assert not milp_fixed().model.has_free_integers and not lp_0().model.has_free_integers
    assert milp_knapsack().model.has_free_integers
    assert milp_fixed_fractional().model.has_free_integers


@pytest.mark.parametrize("solver", SOLVERS)
def test_solving_prints_nothing(solver: str, capfd) -> None:
    _solve_or_skip(milp_knapsack(), solver)
    out, err = capfd.readouterr()
    assert out == "" and err == ""


@pytest.mark.parametrize("solver", SOLVERS)
def test_options_are_accepted(solver: str) -> None:
    ref = milp_knapsack()
    if not available(solver):
        pytest.skip(f"{solver} is not installed")
    _check(ref, solve(ref.model, solver, time_limit=10, mip_gap=0.0, threads=1))


def test_adapters_declare_capabilities() -> None:
    for name, cls in ADAPTERS.items():
        assert cls.NAME == name
        assert isinstance(cls.importable(), bool)
        for flag in ("MIP_CAPABLE", "QP_CAPABLE", "MIQP_CAPABLE"):
            assert isinstance(getattr(cls, flag), bool)
    assert not HighsSolver.MIQP_CAPABLE and GurobiSolver.MIQP_CAPABLE


def test_unknown_solver_is_refused() -> None:
    assert not available("cplex")
    with pytest.raises(SolverUnavailable, match="unknown solver"):
        solve(lp_0().model, "cplex")


def test_missing_gurobipy_says_how_to_install(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "gurobipy", None)      # import gurobipy -> ImportError
    assert not GurobiSolver.importable()
    with pytest.raises(SolverUnavailable, match="gurobipy is not installed") as info:
        solve(lp_0().model, "gurobi")
    assert "tbtc[gurobi]" in info.value.hint and 'solver="highs"' in info.value.hint


def test_model_over_the_gurobi_licence_names_its_size() -> None:
    if not available("gurobi"):
        pytest.skip("gurobipy is not installed")
    m = Model("big")
    x = m.add_vars(3000, lb=0, ub=1, name="x")
    m.add_rows(np.zeros(3000, int), x, 1.0, [-INF], [10])
    m.set_objective(x, -np.ones(3000))
    try:
        sol = solve(m, "gurobi")
    except SolverUnavailable as e:
        assert "3000 variables" in str(e) and 'solver="highs"' in str(e)
    else:                                        # an unrestricted licence solves it
        assert sol.status is Status.OPTIMAL and sol.objective == pytest.approx(-10)


@pytest.mark.parametrize("code, count, expected", [
    (9, 0, Status.TIME_LIMIT), (9, 1, Status.FEASIBLE), (2, 1, Status.OPTIMAL),
    (3, 0, Status.INFEASIBLE), (5, 0, Status.UNBOUNDED), (12, 0, Status.ERROR),
    (99, 0, Status.ERROR)])
def test_gurobi_statuses_map_to_model_status(code: int, count: int, expected: Status) -> None:
    m = milp_knapsack().model
    fake = SimpleNamespace(Status=code, SolCount=count, IterCount=3, NodeCount=1, MIPGap=0.1,
                           ObjVal=-20.0)
    x = SimpleNamespace(X=np.array([1.0, 1.0, 0.0, 0.0]))
    sol = GurobiSolver()._solution(fake, x, m, 0.0)
    assert sol.status is expected
    assert (sol.x is not None) == expected.has_solution
