"""Repair strategies: each says what it accepts and returns a typed :class:`Outcome`.

In the order :func:`tbtc.milp.repair.repair` offers a problem to them:

* :class:`FiniteState` — a model with ``domain()`` and ``steps()`` (a grid): the
  exact optimum as a shortest path through cells × the tree's automaton
  (:mod:`tbtc.milp.finite`); declines a tree whose automaton is over budget.
* :class:`WitnessLandmark` — a continuous model: the trace's own choices (its
  witness segmentation and robustness witnesses) as an LP over just the atoms they
  require (:mod:`tbtc.milp.witness`), no formula encoded.
* :class:`Landmarks` — the full encoding with every choice fixed by a segmentation
  (the trace's, then the next-best ones, then with expression choices free); on a
  grid each landmark is a shortest path (:mod:`tbtc.milp.paths`).
* :class:`ExactMILP` — the full encoding, every choice free, on the solver; under a
  deadline the best verified solution so far, with the solver's gap.
"""
from __future__ import annotations

import copy
import time

import numpy as np

from tbtc import ir
from tbtc.errors import SolverUnavailable, UsageError
from tbtc.eval.offline import evaluate
from tbtc.milp.encode import Encoding, encode, solve_exact
from tbtc.milp.convexify import convexified
from tbtc.milp.dynamics import SingleIntegrator
from tbtc.milp.encode_landmark import fixings, witnesses
from tbtc.milp.finite import InstanceTooLarge, TimeUp, TooLarge, finite_repair
from tbtc.milp.model import Model, Solution, Status as SolverStatus, VarType
from tbtc.milp.paths import PathSolver
from tbtc.milp.problem import CUSHION, Declined, Outcome, RepairProblem, Status, constrain
from tbtc.milp.solvers import capabilities
from tbtc.milp.window import windowed
from tbtc.milp.witness import Infeasible, witness_atoms
from tbtc.semantics import tree_has_past

__all__ = ["FiniteState", "WitnessLandmark", "Landmarks", "ExactMILP", "full_encoding",
           "solver_stats"]


WINDOWS: bool | None = None
"""Whether the witness landmark is first solved on windows round its violations
(:mod:`tbtc.milp.window`).  ``None`` (the default): for the model where windows measured
faster, :class:`~tbtc.milp.dynamics.SingleIntegrator` (1.6–2.3× at equal cost on 1000- and
2000-step demos, benchmarks/repair_window.py), not for the steered Dubins car (0.75×: its
windows rarely solve in one linearization, so the full program runs after them; the Racecar
recordings do not follow the model at all) nor for models not measured.  ``True`` /
``False``: always / never."""


def _windows(p: RepairProblem) -> bool:
    return isinstance(p.model, SingleIntegrator) if WINDOWS is None else bool(WINDOWS)


def solver_stats(sol: Solution, m: Model) -> dict:
    return dict(sol.stats, solver=sol.solver, status_solver=sol.status.value,
                objective=sol.objective, solve_time=sol.runtime, num_vars=m.num_vars,
                num_rows=m.num_rows, num_integer=m.num_integer)


def _infeasible_message(p: RepairProblem) -> str:
    return f"no trace under the dynamics satisfies the tree with ρ ≥ {p.margin:g}"


class FiniteState:
    """Exact DP on a finite-state model; every metric, no solver."""

    name = "finite-state"

    @staticmethod
    def accepts(p: RepairProblem) -> bool:
        # its automaton reads the future only (LANGUAGE.md §11's past operators: the MILP)
        return p.finite and not tree_has_past(p.node)

    @staticmethod
    def apply(p: RepairProblem) -> Outcome:
        t0 = time.perf_counter()
        try:
            found = finite_repair(p.node, p.decls, p.columns, p.model.domain(), p.model.steps(),
                                  p.governed, p.metric, p.level, p.free_start, p.deadline)
        except InstanceTooLarge as why:
            raise UsageError(f"repair too large: {why}", None, "repair shorter pieces of the "
                             "trace, or a smaller map") from None
        except TooLarge as why:
            raise Declined(str(why)) from None
        except TimeUp as why:
            return Outcome(Status.TIME_LIMIT, stats={"solver": "automaton"}, message=str(why))
        stats = {"solver": "automaton", "status_solver": "optimal" if found.columns is not None
                 else "infeasible", "solve_time": time.perf_counter() - t0,
                 "automaton_states": found.states, "letters": found.letters}
        if found.columns is None:
            message = _infeasible_message(p) + (f": {found.reason}" if found.reason else "")
            return Outcome(Status.INFEASIBLE, stats=stats, message=message, bound=np.inf)
        out = p.with_columns(found.columns)
        if not p.verified(out):
            return Outcome(Status.FAILED, stats=stats, message=(
                f"the finite-state optimum has ρ = {p.robustness(out):g} < margin {p.margin:g} "
                "per the offline evaluator (a bug: please report it)"))
        return Outcome(Status.REPAIRED, out, stats, bound=found.cost)


def full_encoding(p: RepairProblem) -> Encoding:
    """The satisfaction encoding of the tree at the problem's level, with the dynamics;
    :class:`TimeUp` once the problem's deadline passes during the build."""
    domain = getattr(p.model, "domain", None)
    enc = encode(p.node, p.signals, p.trace.length, margin=p.level, fixed=p.fixed,
                 sides=p.sides, domain=domain() if domain is not None else None,
                 deadline=p.deadline)
    if enc.static is None:
        constrain(p, enc.model, enc.states)
    if p.expired():
        raise TimeUp("the time limit passed while the dynamics rows were added")
    return enc


def _timed_out(why: TimeUp, tried: int = 0, stats: dict | None = None) -> Outcome:
    return Outcome(Status.TIME_LIMIT, stats=dict(stats or {}, stopped=str(why)), tried=tried,
                   message=f"no verified trace within the time limit ({why})")


def _check_solver(enc: Encoding, p: RepairProblem, landmark: bool) -> None:
    """l2 with integers is a MIQP: say so before trying a solver whose adapter says it
    cannot solve one (HiGHS)."""
    if p.metric != "l2" or capabilities(p.solver).MIQP_CAPABLE:
        return
    kinds = enc.model.vtypes()
    choice = np.zeros(kinds.size, dtype=bool)
    for g in enc.groups:
        choice[np.asarray(g.binaries)] = True
    integer = kinds != VarType.CONTINUOUS
    if (not landmark and integer.any()) or (landmark and (integer & ~choice).any()):
        raise SolverUnavailable(
            f"solver=\"{p.solver}\" cannot solve the mixed-integer quadratic program of an "
            "l2 repair"
            + (" with integer signals" if landmark else ""), None,
            "use metric=\"l1\" or metric=\"linf\", method=\"landmark\" on real signals "
            "(an LP/QP), or solver=\"gurobi\"")


def _attempt(p: RepairProblem, enc: Encoding, m: Model) -> tuple[Solution, object, str, bool]:
    """Solve ``m`` within the time left; (solution, verified trace or None, why not, whether
    that is a bug).  Under an ``exact`` model the trace is the car's rollout of the solution,
    which the linearization around the recording need not bring to the margin: not a bug."""
    sol = solve_exact(m, p.solver, time_limit=p.left())
    if not sol.status.has_solution:
        return sol, None, "", False
    states = enc.trace(sol.x)
    out = p.with_columns({k: states[k] for k in p.governed})
    rho = p.robustness(out)
    if rho >= p.margin:
        return sol, out, "", False
    if getattr(p.model, "exact", False):
        return sol, None, (f"the car's rollout of the solver's trace has ρ = {rho:g} < margin "
                           f"{p.margin:g}: this program is the car linearized around the "
                           "recording (exact=true); the landmark's rounds re-linearize it"), False
    return sol, None, (f"the solver's trace has ρ = {rho:g} < margin {p.margin:g} per the "
                       "offline evaluator (an encoding bug: please report it)"), True


class ExactMILP:
    """Every choice free: optimal up to the solver's gap, or the best found in time."""

    name = "milp"

    @staticmethod
    def accepts(p: RepairProblem) -> bool:
        return True

    @staticmethod
    def apply(p: RepairProblem, enc: Encoding | None = None) -> Outcome:
        if p.expired():
            return _timed_out(TimeUp("before the full encoding was built"))
        try:
            enc = enc or full_encoding(p)
        except TimeUp as why:
            return _timed_out(why)
        if enc.static is not None:
            return Outcome(Status.INFEASIBLE, message=f"ρ = {enc.static:g} on the empty trace")
        _check_solver(enc, p, landmark=False)
        sol, out, why, bug = _attempt(p, enc, enc.model)
        stats = solver_stats(sol, enc.model)
        bound = sol.stats.get("bound")
        if out is not None:
            return Outcome(Status.REPAIRED, out, stats, bound=bound)
        if why and not bug:
            return Outcome(Status.STALLED, stats=stats, message=why, bound=bound)
        if sol.status is SolverStatus.INFEASIBLE and getattr(p.model, "exact", False):
            return Outcome(Status.STALLED, stats=stats, message=(
                "the car linearized around the recording admits no trace that satisfies the "
                "tree, which proves nothing for the car itself (exact=true); "
                "method=\"landmark\" re-linearizes around each rollout"))
        status = {SolverStatus.INFEASIBLE: Status.INFEASIBLE,
                  SolverStatus.TIME_LIMIT: Status.TIME_LIMIT}.get(sol.status, Status.FAILED)
        message = why or {Status.INFEASIBLE: _infeasible_message(p),
                          Status.TIME_LIMIT: "no solution within the time limit"}.get(
            status, f"the solver returned {sol.status.value}")
        return Outcome(Status.FAILED if why else status, stats=stats, message=message,
                       bound=bound)


class WitnessLandmark:
    """The first landmark as a program over just the atoms it requires."""

    name = "witness landmark"

    @staticmethod
    def accepts(p: RepairProblem) -> bool:
        if getattr(p.model, "domain", None) is not None:
            return False          # a domain decides atoms, which only the full encoding knows
        if tree_has_past(p.node):
            return False          # witnesses are read on suffixes, not past positions
        return not (p.metric == "l2" and not capabilities(p.solver).MIQP_CAPABLE and any(
            d.type is not ir.SigType.REAL for d in p.signals if d.name in p.governed))

    @staticmethod
    def apply(p: RepairProblem) -> Outcome:
        cols = p.columns
        ev = evaluate(p.node, cols, segments=True)
        try:
            atoms = witness_atoms(p.node, p.signals, cols, ev.segments)
        except Infeasible:
            return Outcome(Status.INFEASIBLE, tried=1, message="the trace's own landmark is "
                           "infeasible under the dynamics")
        if atoms is None:                 # the segmentation does not fit the encoding
            raise Declined("the witness segmentation does not fit the encoding")
        if _windows(p):
            out = windowed(p, atoms)
            if out is not None:
                return out
        return convexified(p, atoms)


class Landmarks:
    """Landmarks in order through the full encoding; the first verified trace wins.

    Each segmentation fully fixed, then with the expression choices free; ``skip_first``:
    the trace's own landmark already failed as a witness program.  On a finite-state
    model only the second round runs: a shortest path solves it exactly, and a landmark
    it cannot read as atoms falls back to the solver."""

    name = "landmarks"

    @staticmethod
    def accepts(p: RepairProblem) -> bool:
        return True

    @staticmethod
    def apply(p: RepairProblem, skip_first: bool = False) -> Outcome:
        tried = int(skip_first)
        if p.expired():
            return Outcome(Status.TIME_LIMIT, tried=tried, message=(
                f"no landmark verified within the time limit ({tried} tried)"))
        try:
            enc = full_encoding(p)
        except TimeUp as why:
            return _timed_out(why, tried)
        if enc.static is not None:
            return Outcome(Status.INFEASIBLE, message=f"ρ = {enc.static:g} on the empty trace")
        cols = p.columns
        paths = PathSolver(enc.encoder, p.model, cols, p.governed, p.metric, p.level,
                           p.free_start) if p.finite else None
        if paths is None:
            _check_solver(enc, p, landmark=True)
        ev = evaluate(p.node, cols, segments=True, alternatives=p.alternatives)
        segmentations = [ev.segments, *ev.alternatives]
        seen: set[frozenset] = set()
        last, bug, unverified, timed_out = None, "", "", False
        for full in (True, False) if paths is None else (False,):
            witness = witnesses(enc.groups, cols, expressions=full)
            for segs in segmentations:
                if p.expired():
                    return Outcome(Status.TIME_LIMIT, stats=last or {}, tried=tried, message=(
                        f"no landmark verified within the time limit ({tried} tried)"))
                fix = fixings(enc.groups, segs, witness)
                if fix is None or frozenset(fix.items()) in seen:
                    continue
                seen.add(frozenset(fix.items()))
                if skip_first and full and segs is ev.segments:
                    continue
                if paths is not None:
                    t1 = time.perf_counter()
                    found = paths.solve(fix)
                    if found is not NotImplemented:
                        tried += 1
                        last = {"solver": "paths", "status_solver": "optimal" if found
                                else "infeasible", "solve_time": time.perf_counter() - t1,
                                "num_vars": enc.model.num_vars, "num_rows": enc.model.num_rows,
                                "num_integer": enc.model.num_integer}
                        if found is None:
                            continue
                        out = p.with_columns(found)
                        if p.robustness(out) >= p.level - CUSHION:
                            return Outcome(Status.REPAIRED, out, last, tried)
                        bug = bug or (f"the shortest path has ρ = {p.robustness(out):g} < "
                                      f"margin {p.margin:g} per the offline evaluator (a bug: "
                                      "please report it)")
                        continue
                m = copy.copy(enc.model)
                if fix:
                    m.fix(np.fromiter(fix, dtype=np.int64), np.fromiter(fix.values(), dtype=float))
                tried += 1
                sol, out, why, is_bug = _attempt(p, enc, m)
                last = solver_stats(sol, m)
                if is_bug:
                    bug = bug or why
                else:
                    unverified = unverified or why
                timed_out = timed_out or sol.status is SolverStatus.TIME_LIMIT
                if out is not None:
                    return Outcome(Status.REPAIRED, out, last, tried)
        if not bug and (timed_out or p.expired()):
            return Outcome(Status.TIME_LIMIT, stats=last or {}, tried=tried, message=(
                f"no landmark verified within the time limit ({tried} tried)"))
        if not bug and unverified:
            return Outcome(Status.STALLED, stats=last or {}, tried=tried, message=unverified)
        exact = getattr(p.model, "exact", False)   # its programs: the car linearized
        status = Status.FAILED if bug else Status.STALLED if exact else Status.INFEASIBLE
        return Outcome(status, stats=last or {}, tried=tried, message=bug or (
            f"none of the {tried} landmarks gave a feasible program; method=\"milp\" searches "
            "every choice" + ("; linearized around the recording, which proves nothing for "
                              "the car itself (exact=true)" if exact else "")))
