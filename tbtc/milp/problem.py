"""What every repair strategy reads and returns: the problem, the outcome, the distance.

A :class:`RepairProblem` is built once by :func:`tbtc.milp.repair.repair`; the margin
the strategies must reach is :attr:`RepairProblem.level` (the user's margin plus a
cushion against solver tolerances, applied here and nowhere else).  A strategy returns
an :class:`Outcome` whose trace, if any, the offline evaluator has confirmed; or raises
:class:`Declined` when, having looked, it is not the method for this instance.
"""
from __future__ import annotations

import enum
import time
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from tbtc import ir
from tbtc.errors import UsageError
from tbtc.eval.offline import evaluate
from tbtc.milp.dynamics import Dynamics
from tbtc.milp.model import Model, VarType
from tbtc.trace import Trace

__all__ = ["Status", "RepairProblem", "Outcome", "Declined", "distance", "set_distance",
           "constrain", "METRICS", "CUSHION"]

METRICS = ("l1", "linf", "l2")
CUSHION = 1e-6
"""Added to the margin in every program, so that LP tolerances cannot undercut the check."""


class Status(str, enum.Enum):
    """How a repair ended (a ``str``, so ``status == "repaired"`` reads as before)."""

    UNCHANGED = "unchanged"       # the trace already reaches the margin (and follows the model)
    REPAIRED = "repaired"         # a verified trace; proven optimal unless stats say a gap
    INFEASIBLE = "infeasible"     # no trace under the model reaches the margin
    TIME_LIMIT = "time limit"     # no verified trace within the time limit
    STALLED = "stalled"           # the landmark's re-linearization stopped making progress
    FAILED = "failed"             # the solver erred or its trace did not verify (a bug)

    def __str__(self) -> str:
        return self.value


class Declined(Exception):
    """A strategy that, having looked at the instance, leaves it to the next one."""


@dataclass
class RepairProblem:
    """One repair: the tree, the recording, what the model governs, the metric, the level
    to reach and the deadline (``time.perf_counter()`` seconds, None: none)."""

    node: ir.Tree
    signals: tuple[ir.SignalDecl, ...]
    trace: Trace
    governed: tuple[str, ...]
    model: Dynamics | None
    metric: str
    solver: str
    margin: float
    free_start: bool
    sides: int
    alternatives: int
    deadline: float | None
    started: float = field(default_factory=time.perf_counter)

    @property
    def level(self) -> float:
        """The margin every program must reach (the user's plus :data:`CUSHION`)."""
        return self.margin + CUSHION

    @property
    def columns(self) -> dict[str, np.ndarray]:
        return {k: self.trace[k] for k in self.trace.names}

    @property
    def fixed(self) -> dict[str, np.ndarray]:
        """The recorded signals the model does not govern (read by atoms as data)."""
        return {d.name: self.trace[d.name] for d in self.signals if d.name not in self.governed}

    @property
    def decls(self) -> dict[str, ir.SignalDecl]:
        return {d.name: d for d in self.signals}

    @property
    def finite(self) -> bool:
        """A model with finitely many states per step and fixed moves (a grid)."""
        return callable(getattr(self.model, "domain", None)) and \
            callable(getattr(self.model, "steps", None))

    def left(self) -> float | None:
        """Seconds to the deadline (at least 1 ms), None without one."""
        return None if self.deadline is None else max(self.deadline - time.perf_counter(), 1e-3)

    def expired(self) -> bool:
        return self.deadline is not None and time.perf_counter() >= self.deadline

    def with_columns(self, found: Mapping[str, np.ndarray]) -> Trace:
        """The recording with the governed columns of a solution in place; under an
        ``exact`` model (:class:`~tbtc.milp.dynamics.Dubins`), the model's rollout of the
        solution (:meth:`~tbtc.milp.dynamics.Dubins.project`) with the columns it writes."""
        tr = self.trace
        if getattr(self.model, "exact", False):
            found = self.model.project(found, self.columns)
        return Trace({k: (np.asarray(found[k]) if k in found else tr[k]) for k in tr.names},
                     tr.length, tr.source)

    def robustness(self, out: Trace) -> float:
        return evaluate(self.node, {k: out[k] for k in out.names}).robustness

    def verified(self, out: Trace) -> bool:
        """Whether the offline evaluator confirms ρ ≥ margin (the user's, not the level)."""
        return self.robustness(out) >= self.margin

    def cost(self, out: Trace) -> float:
        return distance(out, self.trace, self.governed, self.metric)


@dataclass
class Outcome:
    """What a strategy found: a status, the trace (verified, for REPAIRED), its stats
    (``solver``, ``status_solver``, sizes, ...), the landmarks it tried, a message, and
    ``bound``, a proven lower bound on the optimal cost when one is known."""

    status: Status
    trace: Trace | None = None
    stats: dict = field(default_factory=dict)
    tried: int = 0
    message: str = ""
    bound: float | None = None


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


def set_distance(m: Model, states: Mapping[str, np.ndarray],
                 original: Mapping[str, np.ndarray], metric: str) -> None:
    """The objective Σ_t d(σ_t, σ^R_t) on ``m`` (auxiliary |·| variables for l1/linf)."""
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
    if metric == "l1" and not (m.vtypes()[x.ravel()] != VarType.CONTINUOUS).any():
        # x − v = p − q with p, q ≥ 0 priced 1: one equality row per sample where d ≥ |x − v|
        # takes two, and the dual simplex 30–40 % fewer iterations on a 1000-step landmark
        # (benchmarks/README.md, repair_racecar.py); integer signals keep the d rows, which
        # HiGHS's branch and bound does better with on the grid (benchmarks/repair.py)
        pq = m.add_vars(2 * k * n, 0.0, np.inf, name="distance")
        r = np.arange(k * n)
        m.add_rows(np.r_[r, r, r], np.r_[x.ravel(), pq[: k * n], pq[k * n:]],
                   np.r_[np.ones(k * n), -np.ones(k * n), np.ones(k * n)], v.ravel(),
                   v.ravel(), name="distance")
        m.set_objective(pq, np.ones(pq.size))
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


def constrain(p: RepairProblem, model: Model, states: Mapping[str, np.ndarray]) -> None:
    """The dynamics (or a fixed first sample) and the distance objective on ``model``."""
    cols = p.columns
    governed = {s: states[s] for s in p.governed}
    original = {s: cols[s] for s in p.governed}
    if p.model is not None:
        p.model.constrain(model, governed, cols, p.trace.length, p.free_start)  # every column:
        # a model may read more of the recording (Dubins: a heading column)
    elif not p.free_start:
        for s in p.governed:
            model.fix(governed[s][:1], original[s][:1])
    set_distance(model, governed, original, p.metric)
