"""Trace repair: the closest trace, under a dynamics model, that satisfies a TBT.

Given a spec, a trace σ^R that violates it and a dynamics model governing some
signals, :func:`repair` solves (seed paper, "trace repair via MILP/LP")

    σ* = argmin_σ Σ_t d(σ_t, σ^R_t)   s.t.  ρ(T, σ) ≥ δ,  σ follows the dynamics,

over the governed signals (the others stay as recorded).  Distances:
``l1`` Σ_t Σ_k |Δ_{t,k}| (Manhattan on a grid; auxiliary |·| variables),
``linf`` Σ_t max_k |Δ_{t,k}| (one max variable per step), ``l2`` Σ_t Σ_k Δ_{t,k}²
(a QP: HiGHS solves it only without integer variables, i.e. landmark repair of
real signals; otherwise :class:`~tbtc.errors.SolverUnavailable`).

``method="milp"`` searches every discrete choice (optimal up to the solver's
gap).  ``method="landmark"`` fixes all of them from the recorded trace — its
witness segmentation and robustness witnesses (:mod:`tbtc.milp.encode_landmark`)
— which leaves an LP; when that LP is infeasible it tries the next-best
segmentations of the offline evaluator, then the same ones with only the tree
and temporal choices fixed, until the time limit.  The first landmark is built
without encoding the formulas: the witness walk (:mod:`tbtc.milp.witness`)
lists the atoms it requires, which become rows (or bounds) next to the
dynamics, so a 1000-step continuous repair costs about its LP
(``solver_stats["landmark"] == "witness atoms"``); the full encoding is built
only when that landmark fails.

A model with finitely many states per step (``domain()`` and ``steps()``: the
grid) is searched without a MILP solver, whatever ``solver`` says: landmarks by
shortest path, the MILP method by branch and bound over the tree's choices
(:mod:`tbtc.milp.paths`; ``solver_stats["solver"] == "paths"``); the solver is
used only where that search cannot read a bound as atoms.

Outcomes (``RepairResult.status``): ``"unchanged"`` (the trace already has
ρ ≥ margin), ``"repaired"`` (a trace that the offline evaluator confirmed has
ρ ≥ margin; integer and bool signals rounded first), ``"infeasible"``,
``"time limit"`` (no verified trace in time; a trace found before the MILP's
limit is "repaired", with ``solver_stats["status_solver"] == "feasible"``:
verified, not proven optimal) and ``"failed"`` (the solver erred, or its
trace did not verify — a bug: the message says which).  A spec the encoding
cannot express raises :class:`~tbtc.errors.EncodingError`, a solver that
cannot take the model :class:`~tbtc.errors.SolverUnavailable`.  Only
"unchanged" and "repaired" carry a new trace; otherwise ``trace`` is the input.
:meth:`RepairResult.raise_for_status` turns the others into
:class:`~tbtc.errors.RepairFailed`.
"""
from __future__ import annotations

import copy
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from tbtc import ir
from tbtc.errors import RepairFailed, SolverUnavailable, UsageError
from tbtc.eval.offline import evaluate
from tbtc.milp.encode import (DEFAULT_MARGIN, DEFAULT_SIDES, Encoding, encode, encode_atoms,
                              solve_exact)
from tbtc.milp.dynamics import Dynamics
from tbtc.milp.encode_landmark import fixings, witnesses
from tbtc.milp.model import Model, Solution, Status, VarType
from tbtc.milp.paths import PathSolver
from tbtc.milp.witness import Infeasible, witness_atoms
from tbtc.passes import signals_of
from tbtc.trace import Trace, validate

__all__ = ["repair", "RepairResult", "Dynamics", "METRICS", "METHODS", "CUSHION"]

METRICS = ("l1", "linf", "l2")
METHODS = ("milp", "landmark")
CUSHION = 1e-6
"""Added to the margin in the model, so that LP tolerances cannot undercut the check."""


@dataclass(frozen=True)
class RepairResult:
    """The repaired trace (or the input, when no repair was verified) and how it went."""

    trace: Trace
    cost: float
    status: str
    solver_stats: dict = field(default_factory=dict)
    landmarks_tried: int = 0
    robustness_before: float = float("nan")
    robustness_after: float = float("nan")
    runtime: float = 0.0
    message: str = ""

    @property
    def ok(self) -> bool:
        return self.status in ("repaired", "unchanged")

    def raise_for_status(self) -> "RepairResult":
        """Self when ok, else :class:`RepairFailed` with the message."""
        if not self.ok:
            raise RepairFailed(f"repair {self.status}: {self.message}")
        return self


def distance(repaired: Mapping[str, np.ndarray], original: Mapping[str, np.ndarray],
             names: tuple[str, ...], metric: str) -> float:
    """Σ_t d(σ_t, σ^R_t) over ``names``: l1, linf (Σ_t max_k) or l2 (Σ of squares)."""
    if not names:
        return 0.0
    delta = np.stack([np.asarray(repaired[k], float) - np.asarray(original[k], float)
                      for k in names])
    if delta.size == 0:
        return 0.0
    match metric:
        case "l1":
            return float(np.abs(delta).sum())
        case "linf":
            return float(np.abs(delta).max(axis=0).sum())
        case "l2":
            return float((delta ** 2).sum())
    raise UsageError(f"unknown metric {metric!r}", None, f"use one of {', '.join(METRICS)}")


def _set_distance(m: Model, states: Mapping[str, np.ndarray],
                  original: Mapping[str, np.ndarray], metric: str) -> None:
    if not states:
        m.set_objective([], [])
        return
    x = np.stack([np.asarray(states[k]) for k in states])           # k × n indices
    v = np.stack([np.asarray(original[k], float) for k in states])
    k, n = x.shape
    if metric == "l2":
        idx = x.ravel()
        m.set_quadratic(idx, idx, np.full(idx.size, 2.0))
        m.set_objective(idx, -2.0 * v.ravel(), float((v ** 2).sum()))
        return
    # |x − v| ≤ d as d − x ≥ −v and d + x ≥ v; linf shares one d per step
    d = m.add_vars(k * n if metric == "l1" else n, 0.0, np.inf, name="distance")
    dd = d.reshape(k, n) if metric == "l1" else np.broadcast_to(d, (k, n))
    rows = np.repeat(np.arange(2 * k * n), 2)
    cols = np.stack([np.concatenate([dd.ravel(), dd.ravel()]),
                     np.concatenate([x.ravel(), x.ravel()])], axis=1).ravel()
    vals = np.tile([1.0, -1.0], k * n).tolist() + np.tile([1.0, 1.0], k * n).tolist()
    lo = np.concatenate([-v.ravel(), v.ravel()])
    m.add_rows(rows, cols, vals, lo, np.inf, name="distance")
    m.set_objective(d, np.ones(d.size))


def _prepare(spec: ir.Spec, trace, tree) -> tuple[ir.Tree, Trace]:
    node = tree if isinstance(tree, ir.TREE_TYPES) else spec.tree(tree)
    tr = trace if isinstance(trace, Trace) else validate(trace, spec.signals)
    return node, tr


def _candidate(enc: Encoding, x: np.ndarray, tr: Trace, governed: tuple[str, ...]) -> Trace:
    states = enc.trace(x)
    cols = {name: (states[name] if name in governed else tr[name]) for name in tr.names}
    return Trace(cols, tr.length, tr.source)


def _with(tr: Trace, found: Mapping[str, np.ndarray]) -> Trace:
    """The recorded trace with the columns of a shortest-path solution in place."""
    return Trace({k: (found[k] if k in found else tr[k]) for k in tr.names}, tr.length,
                 tr.source)


def _path_stats(enc: Encoding, found, since: float, **extra) -> dict:
    return {"solver": "paths", "status_solver": "optimal" if found else "infeasible",
            "solve_time": time.perf_counter() - since, **extra, "num_vars": enc.model.num_vars,
            "num_rows": enc.model.num_rows, "num_integer": enc.model.num_integer}


def repair(spec: ir.Spec, trace: Trace | Mapping[str, np.ndarray], model: Dynamics | None = None,
           tree: str | ir.Tree | None = None, method: str = "milp", metric: str = "l1",
           solver: str = "highs", time_limit: float | None = None,
           margin: float = DEFAULT_MARGIN, free_start: bool = False,
           sides: int = DEFAULT_SIDES, alternatives: int = 8) -> RepairResult:
    """The cheapest trace that satisfies ``tree`` with ρ ≥ ``margin`` under ``model``.

    ``model`` is a :class:`Dynamics`; without one every signal the tree
    reads is free within its bounds (the first sample still fixed unless
    ``free_start``) and the others stay as recorded.  ``tree`` is a tree
    name (default: the spec's default tree) or a tree.  See the module
    docstring for methods, metrics and statuses; ``alternatives`` bounds the
    next-best segmentations a landmark repair tries.

    >>> import tbtc
    >>> spec = tbtc.loads("signal x : real in [0, 10]; tbt main = F[0, 2] x >= 5")
    >>> res = repair(spec, {"x": [1.0, 2.0, 4.0]}, margin=0.5)
    >>> res.status, round(res.cost, 4), [round(float(v), 4) for v in res.trace["x"]]
    ('repaired', 1.5, [1.0, 2.0, 5.5])
    """
    t0 = time.perf_counter()
    _check_options(method, metric, margin, time_limit)
    node, tr = _prepare(spec, trace, tree)
    cols = {name: tr[name] for name in tr.names}
    before = evaluate(node, cols).robustness
    used = signals_of(node)
    governed = tuple(model.signals) if model is not None else tuple(
        s for s in spec.signal_names if s in used)
    unknown = [s for s in governed if s not in spec.signal_names]
    if unknown:
        raise UsageError(f"the dynamics governs {', '.join(map(repr, unknown))}, which the "
                         "spec does not declare", None, "declare them as signals")

    def result(out: Trace, status: str, stats: dict, tried: int, message: str = ""):
        after = evaluate(node, {k: out[k] for k in out.names}).robustness
        return RepairResult(out, distance(out, tr, governed, metric), status, stats, tried,
                            before, after, time.perf_counter() - t0, message)

    if before >= margin:
        return result(tr, "unchanged", {}, 0, f"ρ = {before:g} ≥ margin {margin:g} already")
    fixed = {s: cols[s] for s in spec.signal_names if s not in governed}
    deadline = None if time_limit is None else t0 + time_limit
    quick = 0
    domain = getattr(model, "domain", None)
    # the first landmark as a witness program, unless a domain decides atoms (only the
    # full encoding knows which)
    if method == "landmark" and domain is None and (
            deadline is None or time.perf_counter() < deadline):
        found = _witness_landmark(node, spec.signals, tr, cols, fixed, governed, model, metric,
                                  solver, margin, sides, free_start, deadline)
        if found:
            return result(found[0], "repaired", found[1], 1)
        quick = int(found is not None)
    if method == "landmark" and deadline is not None and time.perf_counter() >= deadline:
        return result(tr, "time limit", {}, quick, "no landmark verified within the time "
                      f"limit ({quick} tried)")        # not worth the full encoding
    enc = encode(node, spec.signals, tr.length, margin=margin + CUSHION, fixed=fixed,
                 sides=sides, domain=domain() if domain is not None else None)
    if enc.static is not None:
        return result(tr, "infeasible", {}, 0, f"ρ = {enc.static:g} on the empty trace")
    _constrain(enc, model, governed, cols, tr.length, free_start, metric)
    paths = PathSolver(enc.encoder, model, cols, governed, metric, margin + CUSHION,
                       free_start) if PathSolver.applies(model) else None
    if paths is None:      # shortest paths need no QP for l2
        _check_solver(enc, metric, method, solver)

    def attempt(m: Model) -> tuple[Solution, Trace | None, str]:
        left = None if deadline is None else max(deadline - time.perf_counter(), 1e-3)
        sol = solve_exact(m, solver, time_limit=left)
        if not sol.status.has_solution:
            return sol, None, ""
        out = _candidate(enc, sol.x, tr, governed)
        rho = evaluate(node, {k: out[k] for k in out.names}).robustness
        if rho >= margin:
            return sol, out, ""
        return sol, None, (f"the solver's trace has ρ = {rho:g} < margin {margin:g} per the "
                           "offline evaluator (an encoding bug: please report it)")

    if method == "milp" and paths is not None:
        t1 = time.perf_counter()

        def holds(found: dict[str, np.ndarray]) -> bool:
            return evaluate(node, {**cols, **found}).robustness >= margin + CUSHION

        searched = paths.optimal(holds, deadline)
        if searched is not NotImplemented:
            found, nodes = searched
            info = _path_stats(enc, found, t1, nodes=nodes)
            if found is None:
                return result(tr, "infeasible", info, 0, "no trace under the dynamics "
                              f"satisfies the tree with ρ ≥ {margin:g}")
            return result(_with(tr, found), "repaired", info, 0)
    if method == "milp":
        sol, out, why = attempt(enc.model)
        if out is not None:
            return result(out, "repaired", _solver_stats(sol, enc.model), 0)
        status = {Status.INFEASIBLE: "infeasible", Status.TIME_LIMIT: "time limit"}.get(
            sol.status, "failed")
        message = why or {"infeasible": "no trace under the dynamics satisfies the tree with "
                          f"ρ ≥ {margin:g}", "time limit": "no solution within the time limit"
                          }.get(status, f"the solver returned {sol.status.value}")
        return result(tr, status, _solver_stats(sol, enc.model), 0, message)
    return _landmark(enc, node, tr, cols, alternatives, attempt, result, deadline, paths, quick)


def _check_options(method: str, metric: str, margin: float, time_limit: float | None) -> None:
    if metric not in METRICS:
        raise UsageError(f"unknown metric {metric!r}", None, f"use one of {', '.join(METRICS)}")
    if method not in METHODS:
        raise UsageError(f"unknown repair method {method!r}", None,
                         f"use one of {', '.join(METHODS)}")
    # a margin <= 0 would call a violated trace (ρ <= 0) repaired; inf or NaN break the model
    if not _number(margin) or not (math.isfinite(margin) and margin > 0):
        raise UsageError(f"margin must be a finite number > 0, not {margin!r}", None,
                         "e.g. margin=0.01")
    if time_limit is not None and not (_number(time_limit) and math.isfinite(time_limit)
                                       and time_limit >= 0):
        raise UsageError(f"time_limit must be a finite number of seconds >= 0 or None, not "
                         f"{time_limit!r}", None, "e.g. time_limit=60")


def _number(v: object) -> bool:
    return isinstance(v, (int, float, np.number)) and not isinstance(v, bool)


def _constrain(enc: Encoding, model: Dynamics | None, governed: tuple[str, ...],
               cols: Mapping[str, np.ndarray], length: int, free_start: bool,
               metric: str) -> None:
    """The dynamics (or a fixed first sample) and the distance objective on ``enc``."""
    states = {s: enc.states[s] for s in governed}
    original = {s: cols[s] for s in governed}
    if model is not None:
        model.constrain(enc.model, states, cols, length, free_start)   # every column:
        # a model may read more of the recording (Dubins: a heading column)
    elif not free_start:
        for s in governed:
            enc.model.fix(states[s][:1], original[s][:1])
    _set_distance(enc.model, states, original, metric)


def _solver_stats(sol: Solution, m: Model) -> dict:
    return dict(sol.stats, solver=sol.solver, status_solver=sol.status.value,
                objective=sol.objective, solve_time=sol.runtime, num_vars=m.num_vars,
                num_rows=m.num_rows, num_integer=m.num_integer)


def _witness_landmark(node: ir.Tree, signals, tr: Trace, cols: dict[str, np.ndarray],
                      fixed: dict[str, np.ndarray], governed: tuple[str, ...],
                      model: Dynamics | None, metric: str, solver: str, margin: float,
                      sides: int, free_start: bool, deadline: float | None
                      ) -> tuple[Trace, dict] | bool | None:
    """The first landmark — the trace's witness segmentation, every choice as the trace
    makes it — as a program over just the atoms it requires (:mod:`tbtc.milp.witness`):
    no formula is encoded, so a long trace costs little more than its LP.  The verified
    trace and the solver's stats; False when the landmark is infeasible or out of time;
    None when it was not tried or did not verify (:func:`_landmark` then goes through
    every landmark, this one included)."""
    if metric == "l2" and solver == "highs" and any(
            d.type is not ir.SigType.REAL for d in signals if d.name in governed):
        return None                       # integer states: a MIQP; the full path says so
    ev = evaluate(node, cols, segments=True)
    try:
        atoms = witness_atoms(node, signals, cols, ev.segments)
    except Infeasible:
        return False
    if atoms is None:                     # the segmentation does not fit the encoding
        return None
    enc = encode_atoms(atoms, signals, tr.length, margin=margin + CUSHION, fixed=fixed,
                       sides=sides)
    fix = witnesses(enc.groups, cols)
    if fix:
        enc.model.fix(np.fromiter(fix, dtype=np.int64), np.fromiter(fix.values(), dtype=float))
    _constrain(enc, model, governed, cols, tr.length, free_start, metric)
    left = None if deadline is None else max(deadline - time.perf_counter(), 1e-3)
    sol = solve_exact(enc.model, solver, time_limit=left)
    if not sol.status.has_solution:
        return False
    out = _candidate(enc, sol.x, tr, governed)
    if evaluate(node, {k: out[k] for k in out.names}).robustness < margin:
        return None       # a bug: the full encoding solves this landmark again and says so
    return out, dict(_solver_stats(sol, enc.model), landmark="witness atoms")


def _check_solver(enc: Encoding, metric: str, method: str, solver: str) -> None:
    if metric != "l2" or solver != "highs":
        return
    kinds = enc.model.vtypes()
    choice = np.zeros(kinds.size, dtype=bool)
    for g in enc.groups:
        choice[np.asarray(g.binaries)] = True
    integer = kinds != VarType.CONTINUOUS
    if (method == "milp" and integer.any()) or (method == "landmark" and (integer & ~choice).any()):
        raise SolverUnavailable(
            "HiGHS cannot solve the mixed-integer quadratic program of an l2 repair"
            + (" with integer signals" if method == "landmark" else ""), None,
            "use metric=\"l1\" or metric=\"linf\", method=\"landmark\" on real signals "
            "(an LP/QP), or solver=\"gurobi\"")


def _landmark(enc: Encoding, node: ir.Tree, tr: Trace, cols: dict[str, np.ndarray],
              alternatives: int, attempt: Callable, result: Callable,
              deadline: float | None, paths: PathSolver | None, tried: int = 0) -> RepairResult:
    """Landmarks in order: each segmentation fully fixed, then with the expression
    choices free; the first verified trace wins.  ``tried`` = 1: the first of them
    already failed as a witness program, and is not solved again.  With ``paths`` (a finite-state
    model) only the second round runs: a shortest path solves it exactly, and a
    landmark it cannot read as atoms falls back to the solver."""
    ev = evaluate(node, cols, segments=True, alternatives=alternatives)
    segmentations = [ev.segments, *ev.alternatives]
    seen: set[frozenset] = set()
    last, bug, timed_out = None, "", False
    for full in (True, False) if paths is None else (False,):
        witness = witnesses(enc.groups, cols, expressions=full)
        for segs in segmentations:
            if deadline is not None and time.perf_counter() >= deadline:
                return result(tr, "time limit", last or {}, tried,
                              f"no landmark verified within the time limit ({tried} tried)")
            fix = fixings(enc.groups, segs, witness)
            if fix is None or frozenset(fix.items()) in seen:
                continue
            seen.add(frozenset(fix.items()))
            if tried and full and segs is ev.segments:
                continue        # the witness program (:func:`_witness_landmark`) failed it
            if paths is not None:
                t1 = time.perf_counter()
                found = paths.solve(fix)
                if found is not NotImplemented:
                    tried += 1
                    last = _path_stats(enc, found, t1)
                    if found is None:
                        continue
                    out = _with(tr, found)
                    rho = evaluate(node, {**cols, **found}).robustness
                    if rho >= enc.margin - CUSHION:
                        return result(out, "repaired", last, tried)
                    bug = bug or (f"the shortest path has ρ = {rho:g} < margin "
                                  f"{enc.margin - CUSHION:g} per the offline evaluator (a "
                                  "bug: please report it)")
                    continue
            m = copy.copy(enc.model)
            if fix:
                m.fix(np.fromiter(fix, dtype=np.int64), np.fromiter(fix.values(), dtype=float))
            tried += 1
            sol, out, why = attempt(m)
            last, bug = _solver_stats(sol, m), bug or why
            timed_out = timed_out or sol.status is Status.TIME_LIMIT
            if out is not None:
                return result(out, "repaired", last, tried)
    if not bug and (timed_out or (deadline is not None and time.perf_counter() >= deadline)):
        return result(tr, "time limit", last or {}, tried,
                      f"no landmark verified within the time limit ({tried} tried)")
    status = "failed" if bug else "infeasible"
    return result(tr, status, last or {}, tried, bug or (
        f"none of the {tried} landmarks gave a feasible program; method=\"milp\" searches "
        "every choice"))
