"""Gurobi through gurobipy's matrix API: one ``addMVar``, one ``addMConstr`` per row sense.

The model's ranged rows ``lo <= A x <= hi`` become equality rows where ``lo == hi`` and a
``>=`` and/or a ``<=`` row otherwise, so one model row may be two Gurobi rows.  The
½xᵀQx term is passed as xᵀ(Q/2)x, Gurobi's convention.  gurobipy is imported only when
a model is solved; the environment is created empty with ``OutputFlag = 0`` before it
starts, so neither the licence banner nor the log prints unless ``verbose``.
"""
from __future__ import annotations

import time
from typing import Any, ClassVar

import numpy as np
import scipy.sparse as sp

from tbtc.errors import SolverUnavailable, optional_import
from tbtc.milp.solvers.base import SolverAdapter
from tbtc.milp.model import Model, Solution, Status, VarType

__all__ = ["GurobiSolver"]

_INSTALL_HINT = "pip install 'tbtc[gurobi]' or use solver=\"highs\""
_LICENCE_ERRORS = {10009, 10010, 10030, 10032}   # no licence, size limit, expired, ...
_env_cache: dict[str, Any] = {}


def _env(gp) -> Any:
    """One quiet environment per process: starting one checks the licence, which is slow."""
    import os

    if _env_cache.get("pid") != os.getpid():      # a forked batch worker needs its own
        _env_cache.clear()
    if "env" not in _env_cache:
        env = gp.Env(empty=True)
        env.setParam("OutputFlag", 0)
        try:
            env.start()
        except gp.GurobiError as e:
            raise SolverUnavailable(f"Gurobi could not start: {e}", None,
                                    "check the Gurobi licence or use solver=\"highs\"") from None
        _env_cache["env"], _env_cache["pid"] = env, os.getpid()
    return _env_cache["env"]


class GurobiSolver(SolverAdapter):
    """Adapter: translate the model, run, map the status.  LP, MILP, convex QP and MIQP."""

    NAME: ClassVar[str] = "gurobi"
    MIP_CAPABLE: ClassVar[bool] = True
    QP_CAPABLE: ClassVar[bool] = True
    MIQP_CAPABLE: ClassVar[bool] = True
    REQUIRED_MODULES: ClassVar[tuple[str, ...]] = ("gurobipy",)
    # GRB status code -> (status with a solution, status without one)
    _INTERRUPTED: ClassVar[int] = 11
    STATUS_MAP: ClassVar[dict[int, tuple[Status, Status]]] = {
        2: (Status.OPTIMAL, Status.ERROR),            # OPTIMAL
        3: (Status.INFEASIBLE, Status.INFEASIBLE),    # INFEASIBLE
        5: (Status.UNBOUNDED, Status.UNBOUNDED),      # UNBOUNDED
        7: (Status.FEASIBLE, Status.TIME_LIMIT),      # ITERATION_LIMIT
        8: (Status.FEASIBLE, Status.TIME_LIMIT),      # NODE_LIMIT
        9: (Status.FEASIBLE, Status.TIME_LIMIT),      # TIME_LIMIT
        10: (Status.FEASIBLE, Status.TIME_LIMIT),     # SOLUTION_LIMIT
        11: (Status.FEASIBLE, Status.TIME_LIMIT),     # INTERRUPTED
        12: (Status.FEASIBLE, Status.ERROR),          # NUMERIC
        13: (Status.FEASIBLE, Status.ERROR),          # SUBOPTIMAL
        16: (Status.FEASIBLE, Status.TIME_LIMIT),     # WORK_LIMIT
        17: (Status.FEASIBLE, Status.TIME_LIMIT),     # MEM_LIMIT
    }
    _INF_OR_UNBD: ClassVar[int] = 4

    def solve(self, model: Model, time_limit: float | None = None, mip_gap: float | None = None,
              threads: int | None = None, verbose: bool = False) -> Solution:
        gp = optional_import("gurobipy", "a Gurobi solve needs gurobipy", _INSTALL_HINT,
                             SolverUnavailable)
        if model.num_vars == 0:
            return Solution(Status.OPTIMAL, np.zeros(0), model.objective_constant, self.NAME)
        try:
            g, x = self._build(model, gp)
            if verbose:
                g.Params.OutputFlag = 1
            if time_limit is not None:
                g.Params.TimeLimit = float(time_limit)
            if mip_gap is not None:
                g.Params.MIPGap = float(mip_gap)
            if threads is not None:
                g.Params.Threads = int(threads)
            t0 = time.perf_counter()
            g.optimize()
            if g.Status == self._INF_OR_UNBD:
                # presolve could not tell which; without dual reductions it can
                g.Params.DualReductions = 0
                g.optimize()
            if g.Status == self._INTERRUPTED:     # Gurobi catches Ctrl-C itself: pass it on
                raise KeyboardInterrupt
            runtime = time.perf_counter() - t0
            return self._solution(g, x, model, runtime)
        except gp.GurobiError as e:
            if getattr(e, "errno", None) in _LICENCE_ERRORS:
                raise SolverUnavailable(
                    f"the Gurobi licence cannot solve this model ({model.num_vars} variables, "
                    f"{model.num_rows} rows): {e}", None,
                    "use solver=\"highs\", or install a full Gurobi licence") from None
            raise SolverUnavailable(f"Gurobi failed: {e}", None, "use solver=\"highs\"") from None

    @staticmethod
    def _build(model: Model, gp) -> tuple[Any, Any]:
        GRB = gp.GRB
        g = gp.Model(model.name, env=_env(gp))
        lb, ub = model.bounds()
        kinds = model.vtypes()
        vtype = np.where(kinds == VarType.BINARY, GRB.BINARY,
                         np.where(kinds == VarType.INTEGER, GRB.INTEGER, GRB.CONTINUOUS))
        x = g.addMVar(model.num_vars, lb=np.clip(lb, -GRB.INFINITY, GRB.INFINITY),
                      ub=np.clip(ub, -GRB.INFINITY, GRB.INFINITY), vtype=vtype, name="x")
        if model.num_rows:
            a = model.csr()
            lo, hi = model.row_bounds()
            eq = lo == hi
            ge = ~eq & np.isfinite(lo)
            le = ~eq & np.isfinite(hi)
            for mask, sense, rhs in ((eq, GRB.EQUAL, lo), (ge, GRB.GREATER_EQUAL, lo),
                                     (le, GRB.LESS_EQUAL, hi)):
                if mask.any():
                    g.addMConstr(a[mask], x, sense, rhs[mask])
        q = None
        if model.quadratic is not None:
            q = sp.csr_matrix(model.quadratic) * 0.5
            q.sum_duplicates()
        g.setMObjective(q, model.cost(), model.objective_constant, sense=GRB.MINIMIZE)
        return g, x

    def _solution(self, g, x, model: Model, runtime: float) -> Solution:
        with_sol, without = self.STATUS_MAP.get(int(g.Status), (Status.ERROR, Status.ERROR))
        has_x = g.SolCount > 0 and with_sol.has_solution
        values = np.asarray(x.X, dtype=np.float64) if has_x else None
        status = with_sol if has_x else without
        stats: dict = {"status_code": int(g.Status), "iterations": int(g.IterCount)}
        if model.is_mip:
            stats["nodes"] = int(g.NodeCount)
            stats["mip_gap"] = float(g.MIPGap) if has_x else float("inf")
            try:
                stats["bound"] = float(g.ObjBound)     # proven lower bound (minimisation)
            except Exception:                          # noqa: BLE001 — no bound: none known
                pass
        else:
            stats["mip_gap"] = 0.0
        obj = float(g.ObjVal) if has_x else None
        if obj is not None and "bound" not in stats and status is Status.OPTIMAL:
            stats["bound"] = obj
        return Solution(status, values, obj, self.NAME, runtime, stats)
