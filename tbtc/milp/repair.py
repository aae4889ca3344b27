"""Trace repair: the closest trace, under a dynamics model, that satisfies a TBT.

Given a spec, a trace σ^R that violates it and a dynamics model governing some
signals, :func:`repair` solves (seed paper, "trace repair via MILP/LP")

    σ* = argmin_σ Σ_t d(σ_t, σ^R_t)   s.t.  ρ(T, σ) ≥ δ,  σ follows the dynamics,

over the governed signals (the others stay as recorded).  Distances:
``l1`` Σ_t Σ_k |Δ_{t,k}| (Manhattan on a grid; auxiliary |·| variables),
``linf`` Σ_t max_k |Δ_{t,k}| (one max variable per step), ``l2`` Σ_t Σ_k Δ_{t,k}²
(a QP: HiGHS solves it only without integer variables, i.e. landmark repair of
real signals; otherwise :class:`~tbtc.errors.SolverUnavailable`).

``method="auto"`` (the default) takes the exact method where it is cheap and a
verified landmark with a proven lower bound where it is not: on a finite-state
model the exact shortest path (below); otherwise the landmark LP, then — with a
``time_limit`` — the full MILP improving on it until the limit (without one, for
a short budget), whose proven bound (``RepairResult.bound``) says how far from
the optimum the answer can be.  ``method="milp"`` searches every discrete choice (optimal up to the
solver's gap; on a continuous model that can take minutes).  ``method="landmark"`` fixes all of them from the recorded trace — its
witness segmentation and robustness witnesses (:mod:`tbtc.milp.encode_landmark`)
— which leaves an LP; when that LP is infeasible it tries the next-best
segmentations of the offline evaluator, then the same ones with only the tree
and temporal choices fixed, until the time limit.  The first landmark is built
without encoding the formulas: the witness walk (:mod:`tbtc.milp.witness`)
lists the atoms it requires, which become rows (or bounds) next to the
dynamics, so a 1000-step continuous repair costs about its LP
(``solver_stats["landmark"] == "witness atoms"``); when its LP is infeasible it is
re-solved elastic and re-linearized at each iterate (:mod:`tbtc.milp.convexify`,
``solver_stats["rounds"]``); the full encoding is built only when that landmark fails, and
when its rounds stalled (``"stalled"``, below) it gets :data:`FALLBACK` of the time limit.
For a single integrator (``tbtc.milp.strategies.WINDOWS``: where windows measured faster)
and a recording that follows the model, that landmark is first solved on windows round its
violations, the other samples kept as recorded (:mod:`tbtc.milp.window`,
``solver_stats["windows"]``): an upper bound on the full landmark's cost.  Every phase
polls the deadline (the full encoding's build too), and HiGHS gets the time left.

A model with finitely many states per step (``domain()`` and ``steps()``: the
grid) is searched without a MILP solver, whatever ``solver`` says: the exact
repair is a shortest path through cells × the tree's automaton
(:mod:`tbtc.milp.finite`; ``solver_stats["solver"] == "automaton"``), landmarks
are shortest paths in the time-expanded grid (:mod:`tbtc.milp.paths`); a tree
whose automaton is over budget is left to the solver.  The strategies, in the
order they are offered the problem, are in :mod:`tbtc.milp.strategies`.

Outcomes (``RepairResult.status``, a :class:`~tbtc.milp.problem.Status`):
``"unchanged"`` (the trace already has ρ ≥ margin and follows the model; a trace
off a grid's cells or moves is repaired even when it satisfies the tree),
``"repaired"`` (a trace that the offline evaluator confirmed has
ρ ≥ margin; integer and bool signals rounded first), ``"infeasible"``,
``"time limit"`` (no verified trace in time; a trace found before the limit is
"repaired" with ``optimal`` False and its ``gap`` to the proven bound), ``"stalled"``
(``method="landmark"``: the landmark's re-linearization stopped making progress, nothing
proved the tree unsatisfiable (:mod:`tbtc.milp.necessary`) and the full encoding's landmarks
found nothing in their budget or were skipped; the message says why, and
``solver_stats["stalled"]`` is ``"no progress"`` or ``"rounds"``; under an ``exact`` Dubins car
also a program linearized around the recording whose rollout missed the margin, or which had
no solution: neither proves anything for the car) and ``"failed"`` (the
solver erred, or its trace did not verify — a bug: the message says which).  A spec the encoding
cannot express raises :class:`~tbtc.errors.EncodingError`, a solver that
cannot take the model :class:`~tbtc.errors.SolverUnavailable`.  Only
"unchanged" and "repaired" carry a new trace; otherwise ``trace`` is the input.
:meth:`RepairResult.raise_for_status` turns the others into
:class:`~tbtc.errors.RepairFailed`.
"""
from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import numpy as np

from tbtc import ir
from tbtc.deep import deep_if
from tbtc.errors import RepairFailed, SolverUnavailable, UsageError
from tbtc.eval.offline import evaluate
from tbtc.milp.bound import describe_node, separable_bound, unsatisfiable_part
from tbtc.milp.dynamics import Dynamics
from tbtc.milp.necessary import predicates
from tbtc.milp.encode import DEFAULT_MARGIN, DEFAULT_SIDES
from tbtc.milp.problem import (CUSHION, METRICS, Declined, Outcome, RepairProblem, Status,
                               constrain, distance, set_distance)
from tbtc.milp.strategies import ExactMILP, FiniteState, Landmarks, WitnessLandmark
from tbtc.passes import signals_of
from tbtc.trace import Trace, validate

__all__ = ["repair", "RepairResult", "RepairProblem", "Status", "Dynamics", "METRICS",
           "METHODS", "CUSHION", "distance"]

METHODS = ("auto", "milp", "landmark")
AUTO_BUDGET = 0.1
"""Seconds the default method gives the MILP after a landmark, without a time limit."""
FALLBACK = 0.25
"""The share of the time limit that the full encoding's landmarks get once the witness
landmark's re-linearization stalled (:mod:`tbtc.milp.convexify`).  They rarely help there
(benchmarks/README.md, "Stalls"): none of 25 stalled Racecar demos repaired even with a
12 s limit, 1 of 13 stalled random disk fields (a partly fixed MILP), with this share of a
10 s limit as with all of it; with all of it most stalled demos cost the whole limit."""
ENCODE_SECONDS = 5e-4
"""About the full encoding's build time per predicate and sample (benchmarks/README.md,
"Stuck"); after a stall it is skipped when that exceeds its budget, not cut short."""
_set_distance = set_distance          # the names the tests and benchmarks have used


def _constrain(enc, model, governed, cols, length, free_start, metric) -> None:
    """:func:`tbtc.milp.problem.constrain` for callers that hold no problem."""
    states = {s: enc.states[s] for s in governed}
    if model is not None:
        model.constrain(enc.model, states, cols, length, free_start)
    elif not free_start:
        for s in governed:
            enc.model.fix(states[s][:1], np.asarray(cols[s])[:1])
    set_distance(enc.model, states, {s: cols[s] for s in governed}, metric)


@dataclass(frozen=True)
class RepairResult:
    """The repaired trace (or the input, when no repair was verified) and how it went.

    ``bound`` is a proven lower bound on the optimal cost (None: none known); a
    repaired trace is ``optimal`` when its cost meets it (within 1e-6, relative).
    """

    trace: Trace
    cost: float
    status: Status
    solver_stats: dict = field(default_factory=dict)
    landmarks_tried: int = 0
    robustness_before: float = float("nan")
    robustness_after: float = float("nan")
    runtime: float = 0.0
    message: str = ""
    bound: float | None = None

    @property
    def ok(self) -> bool:
        return self.status in (Status.REPAIRED, Status.UNCHANGED)

    @property
    def optimal(self) -> bool:
        """Whether the cost is proven optimal (``unchanged`` costs 0, the least there is)."""
        if self.status is Status.UNCHANGED:
            return True
        return self.status is Status.REPAIRED and self.bound is not None and \
            self.cost <= self.bound + 1e-6 * max(1.0, abs(self.bound))

    @property
    def gap(self) -> float | None:
        """(cost − bound) / cost of a repaired trace, None without a bound."""
        if self.status is not Status.REPAIRED or self.bound is None:
            return None
        return 0.0 if self.optimal else (self.cost - self.bound) / max(abs(self.cost), 1e-12)

    def describe(self) -> str:
        """The status in words: ``repaired (optimal)``, ``repaired (not proven optimal,
        gap 3.2%)``, ``infeasible: ...``."""
        if self.status is Status.REPAIRED:
            if self.optimal:
                return "repaired (optimal)"
            if self.bound is None:
                return "repaired (not proven optimal)"
            return f"repaired (not proven optimal, lower bound {self.bound:.6g}, gap " \
                   f"{100 * self.gap:.3g}%)"
        return f"{self.status.value}: {self.message}" if self.message else self.status.value

    def raise_for_status(self) -> "RepairResult":
        """Self when ok, else :class:`RepairFailed` with the message."""
        if not self.ok:
            raise RepairFailed(f"repair {self.status}: {self.message}")
        return self


def _problem(spec: ir.Spec, trace, model, tree, metric: str, solver: str,
             time_limit: float | None, margin: float, free_start: bool, sides: int,
             alternatives: int, t0: float) -> RepairProblem:
    if metric not in METRICS:
        raise UsageError(f"unknown metric {metric!r}", None, f"use one of {', '.join(METRICS)}")
    # a margin <= 0 would call a violated trace (ρ <= 0) repaired; inf or NaN break the model
    if not _number(margin) or not (math.isfinite(margin) and margin > 0):
        raise UsageError(f"margin must be a finite number > 0, not {margin!r}", None,
                         "e.g. margin=0.01")
    if time_limit is not None and not (_number(time_limit) and math.isfinite(time_limit)
                                       and time_limit >= 0):
        raise UsageError(f"time_limit must be a finite number of seconds >= 0 or None, not "
                         f"{time_limit!r}", None, "e.g. time_limit=60")
    node = tree if isinstance(tree, ir.TREE_TYPES) else spec.tree(tree)
    tr = trace if isinstance(trace, Trace) else validate(trace, spec.signals)
    used = signals_of(node)
    governed = tuple(model.signals) if model is not None else tuple(
        s for s in spec.signal_names if s in used)
    unknown = [s for s in governed if s not in spec.signal_names]
    if unknown:
        raise UsageError(f"the dynamics governs {', '.join(map(repr, unknown))}, which the "
                         "spec does not declare", None, "declare them as signals")
    return RepairProblem(node, tuple(spec.signals), tr, governed, model, metric, solver,
                         margin, free_start, sides, alternatives,
                         None if time_limit is None else t0 + time_limit, t0)


def _number(v: object) -> bool:
    return isinstance(v, (int, float, np.number)) and not isinstance(v, bool)


def _off_model(p: RepairProblem) -> str | None:
    """Why the recording does not follow a finite-state model (None: it does, or the
    model is not finite-state)."""
    if not p.finite or p.trace.length == 0:
        return None
    domain = p.model.domain()
    keys = np.stack([np.asarray(domain[s], float) for s in p.governed], axis=1)
    rec = np.stack([np.asarray(p.trace[s], float) for s in p.governed], axis=1)
    where = {tuple(k): i for i, k in enumerate(keys.tolist())}
    cells = [where.get(tuple(r)) for r in rec.tolist()]
    for t, c in enumerate(cells):
        if c is None:
            at = ", ".join(f"{v:g}" for v in rec[t])
            return f"sample {t} ({at}) is not a free cell of the model"
    pred = np.asarray(p.model.steps())
    for t in range(1, len(cells)):
        if cells[t - 1] not in pred[cells[t]]:
            return f"samples {t - 1} → {t} are not a move of the model"
    return None


def repair(spec: ir.Spec, trace: Trace | Mapping[str, np.ndarray], model: Dynamics | None = None,
           tree: str | ir.Tree | None = None, method: str = "auto", metric: str = "l1",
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
    >>> str(res.status), round(res.cost, 4), [round(float(v), 4) for v in res.trace["x"]]
    ('repaired', 1.5, [1.0, 2.0, 5.5])
    >>> res.describe()           # the landmark meets the LP relaxation's bound
    'repaired (optimal)'

    """
    t0 = time.perf_counter()
    node = tree if isinstance(tree, ir.TREE_TYPES) else spec.tree(tree)
    return deep_if(node.depth, _repair, spec, trace, model, node, method, metric, solver,
                   time_limit, margin, free_start, sides, alternatives, t0)


def _repair(spec, trace, model, tree, method, metric, solver, time_limit, margin, free_start,
            sides, alternatives, t0) -> RepairResult:
    if method not in METHODS:
        raise UsageError(f"unknown repair method {method!r}", None,
                         f"use one of {', '.join(METHODS)}")
    p = _problem(spec, trace, model, tree, metric, solver, time_limit, margin, free_start,
                 sides, alternatives, t0)
    before = evaluate(p.node, p.columns).robustness

    def result(out: Outcome) -> RepairResult:
        final = out.trace if out.trace is not None else p.trace
        after = p.robustness(final)
        cost = p.cost(final) if out.trace is not None else 0.0
        return RepairResult(final, cost, out.status, out.stats, out.tried, before, after,
                            time.perf_counter() - t0, out.message, out.bound)

    off = _off_model(p)
    if before >= margin and off is None:
        return result(Outcome(Status.UNCHANGED, p.trace, bound=0.0,
                              message=f"ρ = {before:g} ≥ margin {margin:g} already"))
    if p.finite:                       # exact without a solver; landmarks are shortest paths
        return result(_landmark_chain(p) if method == "landmark" else _exact_chain(p))
    sep = separable_bound(p.node, p.decls, p.columns, p.governed, p.metric, p.margin,
                          p.free_start, p.deadline)
    if sep is not None and sep.value == math.inf:
        return result(Outcome(Status.INFEASIBLE, stats={"bound_time": sep.seconds},
                              message=_unsatisfiable(p), bound=math.inf))
    if method == "auto":
        out = _auto_chain(p, sep.value if sep is not None else 0.0)
    else:
        out = _landmark_chain(p) if method == "landmark" else _exact_chain(p)
    if sep is not None:
        out.stats["separable_bound"] = sep.value
        out.stats["bound_time"] = sep.seconds
        if out.status is Status.REPAIRED:
            out.bound = max(sep.value, out.bound if out.bound is not None else 0.0)
    return result(out)


def _unsatisfiable(p: RepairProblem) -> str:
    """Why no trace can satisfy the tree, found without the dynamics: the part of the
    tree that no trace within the signals' bounds satisfies, or the recorded start."""
    free = separable_bound(p.node, p.decls, p.columns, p.governed, p.metric, p.margin,
                           True, p.deadline)
    if not p.free_start and free is not None and free.value < math.inf:
        at = ", ".join(f"{s} = {float(p.trace[s][0]):g}" for s in p.governed)
        return (f"no trace that starts as recorded ({at}) satisfies the tree with "
                f"ρ ≥ {p.margin:g}, whatever the dynamics; repair with a free start, or "
                "fix the first sample")
    part = unsatisfiable_part(p.node, p.decls, p.columns, p.governed, p.margin, p.deadline)
    where = "the tree" if part is p.node else describe_node(part)
    return (f"no trace within the signals' declared bounds satisfies {where} with "
            f"ρ ≥ {p.margin:g}, whatever the dynamics (check its predicates against the "
            "bounds)")


def _exact_chain(p: RepairProblem) -> Outcome:
    declined = []
    if FiniteState.accepts(p):
        try:
            return FiniteState.apply(p)
        except Declined as why:
            declined.append(f"{FiniteState.name}: {why}")
    out = ExactMILP.apply(p)
    if declined:
        out.stats["declined"] = declined
    return out


def _landmark_chain(p: RepairProblem) -> Outcome:
    skip = False
    if p.expired():
        return Outcome(Status.TIME_LIMIT, message="no landmark verified within the time "
                       "limit (0 tried)")
    if WitnessLandmark.accepts(p):
        try:
            out = WitnessLandmark.apply(p)
        except Declined:
            out = None
        if out is not None:
            if out.status is Status.REPAIRED:
                return out
            if out.status is Status.TIME_LIMIT or p.expired():
                return Outcome(Status.TIME_LIMIT, stats=out.stats, tried=out.tried, message=(
                    f"no landmark verified within the time limit ({out.tried} tried)"))
            if out.status is Status.STALLED:
                return _after_stall(p, out)
            if out.status is Status.INFEASIBLE and out.stats.get("refuted"):
                return out                 # proven: no landmark can do better
            skip = True
    return Landmarks.apply(p, skip_first=skip)


def _after_stall(p: RepairProblem, stalled: Outcome) -> Outcome:
    """The full encoding's landmarks after the witness landmark stalled, for
    :data:`FALLBACK` of the time limit (without one, to their end); STALLED when they
    found nothing in that budget, with the convexification's reason."""
    if FALLBACK <= 0:
        return stalled
    budget = None if p.deadline is None else min(
        p.deadline, time.perf_counter() + FALLBACK * (p.deadline - p.started))
    size = p.trace.length * predicates(p.node)
    if budget is not None and size * ENCODE_SECONDS > budget - time.perf_counter():
        return Outcome(Status.STALLED, stats=dict(stalled.stats, fallback="skipped"),
                       tried=stalled.tried, message=(
                           f"{stalled.message}; the full encoding was not tried: its "
                           f"{size:,} predicate samples would take longer to build than "
                           f"its {100 * FALLBACK:g} % of the time limit"))
    out = Landmarks.apply(replace(p, deadline=budget), skip_first=True)
    out.tried = max(out.tried, stalled.tried)
    if out.status is not Status.TIME_LIMIT or p.expired():
        return out
    return Outcome(Status.STALLED, stats=dict(stalled.stats, fallback=out.stats),
                   tried=out.tried, message=(
                       f"{stalled.message}; nor did the full encoding's landmarks in "
                       f"their {100 * FALLBACK:g} % of the time limit ({out.tried} tried)"))


def _auto_chain(p: RepairProblem, bound: float = 0.0) -> Outcome:
    """A verified landmark in LP time, then the MILP improving on it until the time limit
    (without one, for a short budget: 3× the landmark's time, at least 0.1 s), whose
    proven bound says how far from the optimum the answer can be."""
    first = _landmark_chain(p)
    if first.status is not Status.REPAIRED:
        if p.expired() or first.stats.get("refuted"):
            return first                   # out of time, or proven unsatisfiable
        return ExactMILP.apply(p)          # landmarks prove nothing: search every choice
    cost = p.cost(first.trace)
    if p.expired() or cost <= bound + 1e-6 * max(1.0, abs(bound)):   # proven optimal
        return first
    budget = p.deadline
    if budget is None:
        now = time.perf_counter()
        budget = now + max(AUTO_BUDGET, 3 * (now - p.started))
    try:
        better = ExactMILP.apply(replace(p, deadline=budget))
    except SolverUnavailable:               # l2 with integer choices on HiGHS: no MIQP
        return first
    if better.status is Status.REPAIRED and p.cost(better.trace) < p.cost(first.trace) - 1e-9:
        better.tried = first.tried
        better.stats["landmark_cost"] = p.cost(first.trace)
        return better
    first.bound = better.bound
    if better.status is Status.REPAIRED and better.stats.get("status_solver") == "optimal":
        first.bound = p.cost(better.trace)
    return first
