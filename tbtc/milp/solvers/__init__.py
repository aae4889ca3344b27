"""Solver adapters.  Each translates a :class:`tbtc.milp.model.Model` and maps statuses;
the choice of solver is a name.  ``solve(model, "highs")`` is the default everywhere.
"""
from __future__ import annotations

from tbtc.errors import SolverUnavailable
from tbtc.milp.model import Model, Solution
from tbtc.milp.solvers.gurobi import GurobiSolver
from tbtc.milp.solvers.highs import HighsSolver

__all__ = ["solve", "SOLVERS", "available", "capabilities"]


def _adapter(name: str):
    if name == "highs":
        return HighsSolver
    if name == "gurobi":
        return GurobiSolver
    raise SolverUnavailable(f"unknown solver {name!r}", None, 'use solver="highs" or solver="gurobi"')


SOLVERS = ("highs", "gurobi")


def capabilities(name: str):
    """The adapter class of a solver, whose ``MIP_CAPABLE``, ``QP_CAPABLE`` and
    ``MIQP_CAPABLE`` say what it can solve (without importing the solver's package)."""
    return _adapter(name)


def available(name: str) -> bool:
    """Whether the solver's package imports (a licence is checked only when solving)."""
    try:
        return _adapter(name).importable()
    except SolverUnavailable:
        return False


def solve(model: Model, solver: str = "highs", time_limit: float | None = None,
          mip_gap: float | None = None, threads: int | None = None,
          verbose: bool = False) -> Solution:
    """Solve ``model`` with the named solver; raises :class:`SolverUnavailable` if it cannot."""
    return _adapter(solver)().solve(model, time_limit=time_limit, mip_gap=mip_gap,
                                    threads=threads, verbose=verbose)
