"""HiGHS through highspy: the whole model is passed at once as a column-wise sparse matrix."""
from __future__ import annotations

import dataclasses
import time

import numpy as np
import scipy.sparse as sp

from tbtc.errors import SolverUnavailable, optional_import
from tbtc.milp.solvers.base import SolverAdapter
from tbtc.milp.model import Model, Solution, Status, VarType

__all__ = ["HighsSolver"]

DEVEX = 1
"""HiGHS's ``simplex_dual_edge_weight_strategy`` for Devex."""


def _quiet_highs(highspy):
    """A Highs instance without the copyright banner that the first one prints on stdout."""
    import os
    import sys

    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            return highspy.Highs()
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def _run(h) -> None:
    """``h.run()``, stopped by Ctrl-C: the solve runs in highspy's thread while this one
    waits in Python, so KeyboardInterrupt arrives at once; HiGHS is asked to stop (its
    interrupt callbacks), waited for a second, and the KeyboardInterrupt goes on — a
    presolve, which has no callback, is left to finish in its daemon thread."""
    if not hasattr(h, "startSolve"):                  # highspy < 1.8: not interruptible
        h.run()
        return
    h.HandleUserInterrupt = True
    thread = h.startSolve()
    try:
        while not h.wait(0.05)[0]:
            pass
    except KeyboardInterrupt:
        h.cancelSolve()
        thread.join(1.0)
        raise
    thread.join()


class HighsSolver(SolverAdapter):
    """Adapter: translate the model, run, map the status.  LP, MILP and convex QP (no MIQP;
    a QP whose integer variables are all fixed, an l2 landmark repair, is a QP)."""

    REQUIRED_MODULES = ("highspy",)
    NAME = "highs"
    MIP_CAPABLE = True
    QP_CAPABLE = True
    MIQP_CAPABLE = False

    def solve(self, model: Model, time_limit: float | None = None, mip_gap: float | None = None,
              threads: int | None = None, verbose: bool = False) -> Solution:
        highspy = optional_import("highspy", "a HiGHS solve needs highspy", "pip install highspy",
                                  SolverUnavailable)
        mip = model.has_free_integers
        if model.quadratic is not None and mip:
            raise SolverUnavailable("HiGHS cannot solve a mixed-integer quadratic program", None,
                                    'use metric="l1" or metric="linf", or solver="gurobi" for l2')
        if model.num_vars == 0:
            return Solution(Status.OPTIMAL, np.zeros(0), model.objective_constant, self.NAME)
        if threads is not None:
            # the thread count is fixed when HiGHS's global scheduler starts; restart it
            highspy.Highs.resetGlobalScheduler(True)
        h = _quiet_highs(highspy) if not verbose else highspy.Highs()
        h.setOptionValue("output_flag", bool(verbose))
        if time_limit is not None:
            h.setOptionValue("time_limit", float(time_limit))
        if mip_gap is not None:
            h.setOptionValue("mip_rel_gap", float(mip_gap))
        if threads is not None:
            h.setOptionValue("threads", int(threads))
        lp = not mip and model.quadratic is None
        if lp:
            # Devex pricing in the dual simplex: a landmark LP (thousands of cheap iterations
            # on a banded matrix) solves in 20–30 % less time than with the default steepest
            # edge (benchmarks/README.md, repair_racecar.py)
            h.setOptionValue("simplex_dual_edge_weight_strategy", DEVEX)
        self._pass(h, highspy, model, self._lp(model, highspy, integrality=mip))
        start = getattr(model, "start", None)
        if lp and start is not None and len(start.col_status) == model.num_vars and \
                len(start.row_status) == model.num_rows:
            h.setBasis(start)
        t0 = time.perf_counter()
        _run(h)
        if h.getModelStatus() == highspy.HighsModelStatus.kUnboundedOrInfeasible:
            # presolve could not tell which; the simplex without it can
            h.setOptionValue("presolve", "off")
            _run(h)
        runtime = time.perf_counter() - t0
        sol = self._solution(h, highspy, mip, runtime)
        if lp and sol.x is not None:
            basis = h.getBasis()
            if basis.valid:
                sol = dataclasses.replace(sol, basis=basis)
        return sol

    @staticmethod
    def _pass(h, highspy, model: Model, lp) -> None:
        """Pass ``lp`` (:meth:`_lp`) to ``h``, and the model's quadratic term as HiGHS's
        lower-triangular Hessian when there is one."""
        h.passModel(lp)
        if model.quadratic is not None:
            q = model.quadratic.tocsc()
            q.sum_duplicates()
            lower = sp.tril(q).tocsc()
            h.passHessian(model.num_vars, lower.nnz, highspy.HessianFormat.kTriangular,
                          lower.indptr.astype(np.int32), lower.indices.astype(np.int32),
                          lower.data)

    @staticmethod
    def _lp(model: Model, highspy, integrality: bool = True):
        lp = highspy.HighsLp()
        lp.num_col_ = model.num_vars
        lp.num_row_ = model.num_rows
        lp.col_cost_ = model.cost()
        lb, ub = model.bounds()
        lp.col_lower_, lp.col_upper_ = lb, ub
        lo, hi = model.row_bounds()
        lp.row_lower_, lp.row_upper_ = lo, hi
        lp.offset_ = model.objective_constant
        a = model.csc()
        lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
        lp.a_matrix_.start_ = a.indptr.astype(np.int32)
        lp.a_matrix_.index_ = a.indices.astype(np.int32)
        lp.a_matrix_.value_ = a.data
        if integrality and model.is_mip:
            kinds = (highspy.HighsVarType.kContinuous, highspy.HighsVarType.kInteger)
            lp.integrality_ = [kinds[k] for k in (model.vtypes() != VarType.CONTINUOUS).tolist()]
        return lp

    @staticmethod
    def _solution(h, highspy, mip: bool, runtime: float) -> Solution:
        ms = h.getModelStatus()
        S = highspy.HighsModelStatus
        info = h.getInfo()
        has_primal = info.primal_solution_status == 2   # kSolutionStatusFeasible
        x = np.asarray(h.getSolution().col_value, dtype=np.float64) if has_primal else None
        stats = {"mip_gap": float(info.mip_gap) if mip else 0.0,
                 "nodes": int(info.mip_node_count) if mip else 0,
                 "iterations": int(info.simplex_iteration_count),
                 "status_text": h.modelStatusToString(ms)}
        if ms == S.kOptimal:
            status = Status.OPTIMAL
        elif ms == S.kInfeasible:
            status, x = Status.INFEASIBLE, None
        elif ms in (S.kUnbounded, S.kUnboundedOrInfeasible):
            status, x = Status.UNBOUNDED, None
        elif ms in (S.kTimeLimit, S.kIterationLimit, S.kSolutionLimit, S.kInterrupt):
            status = Status.FEASIBLE if x is not None else Status.TIME_LIMIT
        elif ms == S.kModelEmpty:
            status, x = Status.OPTIMAL, np.zeros(0)
        else:
            status = Status.ERROR
        obj = float(info.objective_function_value) if x is not None else None
        if mip and np.isfinite(info.mip_dual_bound):
            stats["bound"] = float(info.mip_dual_bound)     # proven lower bound (minimisation)
        elif status is Status.OPTIMAL and obj is not None:
            stats["bound"] = obj
        return Solution(status, x, obj, "highs", runtime, stats)
