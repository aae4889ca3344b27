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

import time
from dataclasses import replace

import numpy as np

from tbtc.eval.expr import eval_expr
from tbtc.milp.encode import encode_atoms, solve_exact
from tbtc.milp.encode_landmark import witnesses
from tbtc.milp.deadline import TimeUp
from tbtc.milp.dynamics import EXPANSION_SPEED
from tbtc.milp.model import Model, Status as SolverStatus
from tbtc.milp.necessary import refuted
from tbtc.milp.problem import Declined, Outcome, RepairProblem, Status, constrain
from tbtc.milp.witness_rows import cluster_sides
from tbtc.trace import Trace

__all__ = ["convexified", "ROUNDS", "FLIPS"]

ROUNDS = 8
"""Linearizations tried before the landmark is given up (the first is the recording's)."""
GROWTH = 4.0
"""Factor on the slack's price per elastic round."""
STALL = 0.02
"""An elastic round that shrinks the total slack by less than this fraction ends the rounds."""
FAST = 0.25
"""A round that shrinks it by more than this fraction earns another, up to 2 × ROUNDS."""
FLIPS = 4
"""Restarts after a stall, each with one recorded pass through a disk on its other side."""
EXACT_ROUNDS = 4
"""An ``exact`` model's rounds go on, up to this many × ROUNDS, while each rollout's ρ rises."""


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
                near: bool = True, flips: int | None = None, refute: bool = True) -> Outcome:
    """The landmark of ``atoms`` (:func:`tbtc.milp.witness.witness_atoms`) repaired by
    sequential convexification (see the module).  REPAIRED with a verified trace,
    STALLED when the rounds stopped without one (the landmark, not the repair, failed),
    INFEASIBLE when even the elastic program has no solution (nothing follows the
    dynamics) or, with ``refute``, :func:`tbtc.milp.necessary.refuted` proves the tree
    unsatisfiable (``stats["refuted"]``), TIME_LIMIT at the deadline; :class:`Declined` when a program
    without slack solved but its trace did not verify (an encoding bug the full encoding
    avoids).  ``clusters``: one side per cluster of disks, and after a stall up to ``flips``
    (default :data:`FLIPS`) restarts, each while the time left is at least what the first
    rounds took, with one recorded pass on its other side; ``near``: rows only for the
    samples near an atom's level (``rounds=1, clusters=False, near=False``: the one LP at
    the recording)."""
    t0 = time.perf_counter()
    out, point, passes, sides = _rounds(p, atoms, rounds, clusters, near)
    if out.status is not Status.STALLED:
        return out
    took = time.perf_counter() - t0
    exact = getattr(p.model, "exact", False)     # refuted() reads the linearized model
    why = refuted(p, {g: np.asarray(point[g]) for g in p.governed}) \
        if refute and not exact else None
    if exact and (p.deadline is None or p.deadline - time.perf_counter() >= took):
        moving = replace(p, model=p.model.around(None, 1.0, EXPANSION_SPEED))
        again = _rounds(moving, atoms, rounds, clusters, near)[0]
        if again.status is not Status.STALLED:
            again.stats.update(expansion_speed=EXPANSION_SPEED)
            return again
    if why is not None:
        return Outcome(Status.INFEASIBLE, stats=dict(out.stats, refuted=True), tried=1,
                       message=why)
    tried, spent = 0, 0
    for key, side in _flips(atoms, point, p.level, passes, sides)[:FLIPS if flips is None
                                                                  else flips]:
        if p.deadline is not None and p.deadline - time.perf_counter() < took:
            break                       # a restart would not finish: stalled, not out of time
        tried += 1
        try:
            again = _rounds(p, atoms, rounds, clusters, near, {key: side})[0]
        except Declined:
            continue
        spent += again.stats.get("rounds", 0)
        if again.status is not Status.STALLED:
            again.stats.update(flips=tried, flipped=key[-1], flip_rounds=spent)
            return again
    out.stats.update(flips=tried, flip_rounds=spent)
    if tried:
        out.message += (f"; nor when {tried} of the recorded passes through a disk went round "
                        "its other side")
    return out


def _flips(atoms: dict, point: dict, level: float, passes: list, sides: dict) -> list:
    """The recorded passes to put on their other side, with that side: those whose atom
    the stalled iterate still violates around them, the most violated first."""
    need = _needs(atoms, point, level, all_of=True)
    out = []
    for q in passes:
        if q.key is None or q.key[0] not in need:
            continue
        span = q.last - q.first + 1
        s = atoms[q.key[0]][2]
        near = (s >= q.first - span) & (s <= q.last + span)
        short = float(np.clip(need[q.key[0]][near], 0.0, np.inf).sum())
        if short > 0:
            out.append((short, q.first, q.key, -sides.get(q.key, q.side)))
    return [(key, side) for _, _, key, side in sorted(out, key=lambda o: (-o[0], o[1]))]


def _rounds(p: RepairProblem, atoms: dict, rounds: int, clusters: bool, near: bool,
            flip: dict | None = None) -> tuple[Outcome, dict, list, dict]:
    """The rounds of :func:`convexified` (``flip``: recorded passes → the side to take):
    the outcome, the last iterate, the recorded passes and the sides given them."""
    n = p.trace.length
    point = p.columns
    exact = getattr(p.model, "exact", False)
    q = p                               # exact: p with its model linearized around the point
    trust, rollout, backoff = 1.0, [], 0.0   # exact: the step's trust region, the
    # rollouts' ρ, what the LP's level adds to the margin for the linearization's error
    need = _needs(atoms, point, p.level)
    band = 2.0 * max(float(g.max()) for g in need.values()) if near and need else np.inf
    active = {k: np.ones(s.size, dtype=bool) if not need else need[k] > -band
              for k, (_, _, s) in atoms.items()}
    weight = 10.0 * max(n, 1)
    elastic, spent, stats = False, 0.0, {}
    passes: list | None = [] if clusters else None
    recorded: list = []
    last_used, grown_last, violation, stalled = np.inf, False, [], "rounds"
    override: dict | None = None
    sides: dict = {}
    basis, shape = None, None
    k = -1
    while k + 1 < rounds or (k + 1 < 2 * rounds and len(violation) > 1 and
                             violation[-1] < (1.0 - FAST) * violation[-2]) or \
            (exact and k + 1 < EXACT_ROUNDS * rounds and len(rollout) > 1 and
             rollout[-1] > rollout[-2]):
        k += 1
        if p.expired():
            break
        slack: list | None = [] if elastic else None
        try:
            enc = encode_atoms(_subset(atoms, active), p.signals, n, margin=q.level, fixed=p.fixed,
                               sides=p.sides, recorded=point, deadline=p.deadline,
                               elastic=slack, passes=passes, override=override)
            if passes:                  # the recording's passes: one side per cluster
                recorded = passes
                override = sides = {**cluster_sides(passes), **(flip or {})}
                if override:
                    enc = encode_atoms(_subset(atoms, active), p.signals, n, margin=q.level, fixed=p.fixed,
                                       sides=p.sides, recorded=point, deadline=p.deadline,
                                       elastic=slack, override=override)
            passes = None
        except TimeUp as why:
            return Outcome(Status.TIME_LIMIT, stats=stats, tried=1, message=str(why)), \
                point, recorded, sides
        fix = witnesses(enc.groups, point)
        if fix:
            enc.model.fix(np.fromiter(fix, dtype=np.int64), np.fromiter(fix.values(), dtype=float))
        constrain(q, enc.model, enc.states)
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
                    "no landmark verified within the time limit (1 tried)")), point, recorded, sides
            if elastic:          # no trace under the dynamics at all, even with slack
                return Outcome(Status.STALLED if exact else Status.INFEASIBLE, stats=stats,
                               tried=1, message=(
                                   "the trace's own landmark is infeasible under the dynamics"
                                   + (" linearized around the rollout (exact=true)" if exact
                                      else ""))), point, recorded, sides
            elastic = True
            continue
        states = enc.trace(sol.x)
        out = q.with_columns({g: states[g] for g in p.governed})
        if p.verified(out):
            return Outcome(Status.REPAIRED, out, stats, tried=1), point, recorded, sides
        used = float(sol.x[priced].sum()) if elastic else 0.0
        if elastic:
            violation.append(used)
        point = dict(point, **{g: np.asarray(out[g]) for g in (out.names if exact
                                                                else p.governed)})
        if exact:                       # the next LP expands the car around its rollout
            rollout.append(p.robustness(out))
            lp = Trace({**p.columns, **{g: states[g] for g in p.governed}}, n)
            if p.verified(lp):          # the LP met the tree, its rollout did not: the
                trust *= 0.5            # linearization's error did; a smaller step, and a
                backoff += max(p.robustness(lp) - rollout[-1], 0.0)   # level above it
            q = replace(p, model=p.model.around(point, trust), margin=p.margin + backoff)
        if elastic and not grown_last and used > (1.0 - STALL) * last_used:
            stalled = "no progress"
            break                       # a local optimum of the violation, or a cycle
        last_used = used
        grown = _grow(active, _needs(atoms, point, p.level, all_of=True), band)
        if not grown and (not elastic or used <= 1e-9) and not exact:
            raise Declined("the witness program's trace did not verify")
        grown_last = grown
        override = None                 # the iterate's own passes from now on
        weight *= GROWTH
    if p.expired():
        return Outcome(Status.TIME_LIMIT, stats=stats, tried=1, message=(
            "no landmark verified within the time limit (1 tried)")), point, recorded, sides
    stats["stalled"] = stalled
    return Outcome(Status.STALLED, stats=stats, tried=1, message=_why_stalled(
        stalled, violation, last_used, stats.get("rounds", 0), elastic)), point, recorded, sides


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
