"""A landmark's atom program by sequential convexification: re-linearize, re-solve.

The witness rows (:mod:`tbtc.milp.witness_rows`) restrict each non-convex atom ("outside a
disk", a max from below) to one convex piece chosen at a *linearization point*: the tangent
half-plane where the point looks at the disk, the max's option largest there.  At the
recorded trace that choice can be wrong — a recorded pass through a disk must be pushed to
one side, and the side the tilt picks may be blocked by a neighbouring disk — and the LP is
then infeasible although the landmark is not.  :func:`convexified` therefore iterates:

1. solve the LP linearized at the point (first the recording);
2. when it is infeasible, solve it *elastic*: every lowered atom row gets a slack
   s ≥ 0 (ρ + s ≥ δ) priced at ``weight`` per unit in the objective, so the LP always has
   a solution (when the dynamics has one) and it trades distance against violation;
3. a solution the offline evaluator verifies is the repair; otherwise it becomes the next
   linearization point (its tangents sweep round the side it took, consistently for
   clustered disks), the weight grows, and the LP is solved again.

Linearized at a point that satisfies an atom, its row keeps that point feasible (a tangent
at a point outside the disk holds at the point), so once the iterate is clear the rounds stop
at a verified trace.  They also stop, STALLED, when the elastic program's total violation
(Σ s) shrinks by less than :data:`STALL` from a round to the next on the same samples (the
iterate is at a local optimum of the violation, or cycles: a cycle has a round that does
not shrink it),
or when :data:`ROUNDS` linearizations are spent; ``stats["stalled"]`` says which and
``stats["violation"]`` lists Σ s per elastic round; the full encoding then gets only a
share of the time limit (:data:`tbtc.milp.repair.FALLBACK`).  Every solution is checked by
the offline evaluator: nothing is claimed that it does not confirm.  Rows are only added for
the samples an atom needs; the rest of the landmark (its atoms and samples) is what
:func:`tbtc.milp.witness.witness_atoms` chose.
"""
from __future__ import annotations

import numpy as np

from tbtc.eval.expr import eval_expr
from tbtc.milp.encode import encode_atoms, solve_exact
from tbtc.milp.encode_landmark import witnesses
from tbtc.milp.deadline import TimeUp
from tbtc.milp.model import Model, Status as SolverStatus
from tbtc.milp.problem import Declined, Outcome, RepairProblem, Status, constrain
from tbtc.milp.witness_rows import cluster_sides

__all__ = ["convexified", "ROUNDS"]

ROUNDS = 8
"""Linearizations tried before the landmark is given up (the first is the recording's)."""
GROWTH = 4.0
"""Factor on the slack's price per elastic round."""
STALL = 0.02
"""An elastic round that shrinks the total slack by less than this fraction ends the rounds."""


def _needs(atoms: dict, point: dict, level: float, all_of: bool = False) -> dict:
    """How far each atom's ρ is below ``level`` at ``point``, per sample of the atom (None
    where ρ reads something the evaluator cannot; those atoms keep every sample)."""
    n = len(next(iter(point.values())))
    out = {}
    for k, (phi, rho, samples) in atoms.items():
        try:
            v = eval_expr(rho, point, n)[samples]
        except Exception:                           # noqa: BLE001 — kept whole below
            v = np.full(samples.size, -np.inf)
        gap = level - np.asarray(v, dtype=float)
        out[k] = np.where(np.isnan(gap), np.inf, gap)
    if not all_of and not any((g > 0).any() for g in out.values()):
        return {}
    return out


def _subset(atoms: dict, active: dict) -> dict:
    return {k: (phi, rho, s[active[k]]) for k, (phi, rho, s) in atoms.items()}


def _grow(active: dict, need: dict, band: float) -> bool:
    """Add the samples that come within ``band`` of an atom's level; whether any did."""
    grown = False
    for k, g in need.items():
        more = (g > -band) & ~active[k]
        if more.any():
            active[k] = active[k] | more
            grown = True
    return grown


def _price(m: Model, slack: list[np.ndarray], weight: float) -> np.ndarray:
    idx = np.concatenate(slack) if slack else np.empty(0, dtype=np.int64)
    c = m.cost()
    c[idx] = weight
    nz = np.flatnonzero(c)
    m.set_objective(nz, c[nz], m.objective_constant)
    return idx


def _solver_stats(sol, m: Model) -> dict:
    return dict(sol.stats, solver=sol.solver, status_solver=sol.status.value,
                objective=sol.objective, solve_time=sol.runtime, num_vars=m.num_vars,
                num_rows=m.num_rows, num_integer=m.num_integer)


def convexified(p: RepairProblem, atoms: dict, rounds: int = ROUNDS, clusters: bool = True,
                near: bool = True) -> Outcome:
    """The landmark of ``atoms`` (:func:`tbtc.milp.witness.witness_atoms`) repaired by
    sequential convexification (see the module).  REPAIRED with a verified trace,
    STALLED when the rounds stopped without one (the landmark, not the repair, failed),
    INFEASIBLE when even the elastic program has no solution (nothing follows the
    dynamics), TIME_LIMIT at the deadline; :class:`Declined` when a program without
    slack solved but its trace did not verify (an encoding bug the full encoding avoids).
    ``clusters``: one side per cluster of disks; ``near``: rows only for the samples near
    an atom's level (``rounds=1, clusters=False, near=False``: the one LP at the recording)."""
    n = p.trace.length
    point = p.columns
    need = _needs(atoms, point, p.level)
    band = 2.0 * max(float(g.max()) for g in need.values()) if near and need else np.inf
    active = {k: np.ones(s.size, dtype=bool) if not need else need[k] > -band
              for k, (_, _, s) in atoms.items()}
    weight = 10.0 * max(n, 1)
    elastic, spent, stats = False, 0.0, {}
    passes: list | None = [] if clusters else None
    last_used, grown_last, violation, stalled = np.inf, False, [], "rounds"
    override: dict | None = None
    basis, shape = None, None
    for k in range(rounds):
        if p.expired():
            break
        slack: list | None = [] if elastic else None
        try:
            enc = encode_atoms(_subset(atoms, active), p.signals, n, margin=p.level, fixed=p.fixed,
                               sides=p.sides, recorded=point, deadline=p.deadline,
                               elastic=slack, passes=passes, override=override)
            if passes:                  # the recording's passes: one side per cluster
                override, passes = cluster_sides(passes), None
                if override:
                    enc = encode_atoms(_subset(atoms, active), p.signals, n, margin=p.level, fixed=p.fixed,
                                       sides=p.sides, recorded=point, deadline=p.deadline,
                                       elastic=slack, override=override)
            passes = None
        except TimeUp as why:
            return Outcome(Status.TIME_LIMIT, stats=stats, tried=1, message=str(why))
        fix = witnesses(enc.groups, point)
        if fix:
            enc.model.fix(np.fromiter(fix, dtype=np.int64), np.fromiter(fix.values(), dtype=float))
        constrain(p, enc.model, enc.states)
        priced = _price(enc.model, slack, weight) if elastic else None
        if basis is not None and shape == (enc.model.num_vars, enc.model.num_rows):
            enc.model.start = basis     # the last round's rows, re-linearized: warm start
        sol = solve_exact(enc.model, p.solver, time_limit=p.left())
        basis, shape = sol.basis, (enc.model.num_vars, enc.model.num_rows)
        spent += sol.runtime
        stats = dict(_solver_stats(sol, enc.model), landmark="witness atoms", rounds=k + 1,
                     solve_time_total=spent, violation=violation)
        if not sol.status.has_solution:
            if sol.status is SolverStatus.TIME_LIMIT:
                return Outcome(Status.TIME_LIMIT, stats=stats, tried=1, message=(
                    "no landmark verified within the time limit (1 tried)"))
            if elastic:          # no trace under the dynamics at all, even with slack
                return Outcome(Status.INFEASIBLE, stats=stats, tried=1, message=(
                    "the trace's own landmark is infeasible under the dynamics"))
            elastic = True
            continue
        states = enc.trace(sol.x)
        out = p.with_columns({g: states[g] for g in p.governed})
        if p.verified(out):
            return Outcome(Status.REPAIRED, out, stats, tried=1)
        used = float(sol.x[priced].sum()) if elastic else 0.0
        if elastic:
            violation.append(used)
        if elastic and not grown_last and used > (1.0 - STALL) * last_used:
            stalled = "no progress"
            break                       # a local optimum of the violation, or a cycle
        last_used = used
        point = dict(point, **{g: np.asarray(out[g]) for g in p.governed})
        grown = _grow(active, _needs(atoms, point, p.level, all_of=True), band)
        if not grown and (not elastic or used <= 1e-9):
            raise Declined("the witness program's trace did not verify")
        grown_last = grown
        override = None                 # the iterate's own passes from now on
        weight *= GROWTH
    if p.expired():
        return Outcome(Status.TIME_LIMIT, stats=stats, tried=1, message=(
            "no landmark verified within the time limit (1 tried)"))
    stats["stalled"] = stalled
    return Outcome(Status.STALLED, stats=stats, tried=1, message=_why_stalled(
        stalled, violation, last_used, stats.get("rounds", 0), elastic))


def _why_stalled(kind: str, violation: list[float], before: float, rounds: int,
                 elastic: bool) -> str:
    """The STALLED message: why the rounds stopped, with the violation's course (``before``:
    the last round's, to which the stalled one is compared)."""
    if not violation:
        why = (f"the LP at the recording is infeasible and its {rounds} round(s) left none "
               "to solve it elastic" if elastic else
               f"its {rounds} linearization(s) were spent, none verified")
    elif kind == "no progress":
        why = (f"its total violation stopped shrinking ({before:.3g} → "
               f"{violation[-1]:.3g} in round {rounds}, less than {100 * STALL:g} %)")
    else:
        why = (f"its {rounds} linearizations were spent (total violation {violation[0]:.3g} "
               f"→ {violation[-1]:.3g})")
    return f"the landmark LP's re-linearization stalled: {why}; no verified trace"
