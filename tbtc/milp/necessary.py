"""A proof that no trace under the model satisfies the tree: a necessary condition, one LP.

When a landmark's re-linearization stalls (:mod:`tbtc.milp.convexify`) the landmark may be
blocked, or the tree may be unsatisfiable under the dynamics altogether (a goal the car,
its headings within ``steer`` of the recording's, cannot reach from the fixed start).  This
module tells the second case cheaply and soundly:

1. *necessary atoms*: on the tree's automaton at level δ (:mod:`tbtc.milp.automaton`,
   letters = the truth values of its atoms, :func:`~tbtc.milp.automaton.atoms_of`), the
   letters that lie on some accepting run at sample t are those between a state reachable
   in t letters and one that accepts after n − t − 1 more.  An atom true in every such
   letter holds at t on every trace with ρ(T) ≥ δ (``F G goal`` on n samples: the goal at
   the last sample, whatever the witness time);
2. *their convex relaxation*: each such atom's conjuncts bounded from **above** by
   affine rows (:func:`~tbtc.milp.witness_rows.add_at_least` with ``Sense.UPPER``: a norm
   from below by its tangent, ⟨u, v⟩ ≤ ‖v‖, so "inside a disk" becomes a half-plane that
   holds the disk); conjuncts with no such bound ("outside a disk", a disjunction) are
   dropped, which only relaxes further;
3. the LP of the dynamics (start as recorded unless free) and those rows, by Kelley's
   cutting planes: a solution whose atoms fall short gets the tangents at itself, for at
   most :data:`CUTS` rounds.  Infeasible: no trace under the model (within the declared
   bounds, as every program here) satisfies the tree.

Every step only enlarges the feasible set, so an infeasible LP is a proof (up to the LP
solver's tolerances; the rows ask for half the margin, to leave room for them); a feasible
one proves nothing and nothing is claimed.  None of it runs on a tree with past operators,
more than :data:`~tbtc.milp.bound.MAX_ATOMS` atoms or a larger automaton than
:data:`MAX_STATES`.
"""
from __future__ import annotations

import time
from collections.abc import Mapping

import numpy as np

from tbtc import ir
from tbtc.eval.expr import eval_expr
from tbtc.milp.automaton import TooLarge, TreeAutomaton, atoms_of
from tbtc.milp.bound import MAX_ATOMS, describe_node
from tbtc.milp.encode import encode_atoms, solve_exact
from tbtc.milp.encode_expr import Sense
from tbtc.milp.encode_stl import atom_rho
from tbtc.milp.model import Status as SolverStatus
from tbtc.milp.problem import RepairProblem
from tbtc.milp.witness_rows import Context, add_at_least
from tbtc.semantics import tree_has_past

__all__ = ["necessary_atoms", "refuted", "predicates", "CUTS", "MAX_STATES", "MAX_WORK"]

CUTS = 3
"""Cutting-plane rounds (LPs) at most."""
MAX_STATES = 4000
"""Automaton states past which no proof is tried."""
MAX_WORK = 20_000_000
"""Transitions × samples past which the necessary atoms are not computed."""


def necessary_atoms(tree: ir.Tree, n: int, deadline: float | None = None
                    ) -> tuple[list[ir.Formula], np.ndarray] | None:
    """The tree's atoms and ``need[t, j]``: whether atom j holds at sample t on every
    trace of ``n`` samples that satisfies the tree (all True where none does); None when
    the automaton is out of reach (past operators, too many atoms or states, more than
    :data:`MAX_WORK` transitions × samples) or ``deadline`` (``time.perf_counter()``)
    passed."""
    if n == 0 or tree_has_past(tree):
        return None
    atoms = atoms_of(tree)
    if not atoms or len(atoms) > MAX_ATOMS:
        return None
    letters = 1 << len(atoms)
    table = np.array([[m >> j & 1 for j in range(len(atoms))] for m in range(letters)],
                     dtype=bool).reshape(letters, len(atoms))
    try:
        edges, accepting = TreeAutomaton(tree, n, atoms, table, MAX_STATES).explore(
            range(letters))
    except TooLarge:
        return None
    moves = [(q, r, a) for q, out in enumerate(edges) for a, rs in out.items() for r in rs]
    if len(moves) * n > MAX_WORK:
        return None
    src, dst, lab = np.array(moves, dtype=np.int64).reshape(-1, 3).T
    states = len(edges)
    ahead = np.zeros((n + 1, states), dtype=bool)      # reachable after t letters
    ahead[0, 0] = True
    behind = np.zeros((n + 1, states), dtype=bool)     # accepts after the n − t letters left
    behind[n] = np.asarray(accepting, dtype=bool)
    for t in range(n):
        if t % 256 == 0 and deadline is not None and time.perf_counter() > deadline:
            return None
        np.logical_or.at(ahead[t + 1], dst, ahead[t, src])
        u = n - 1 - t
        np.logical_or.at(behind[u], src, behind[u + 1, dst])
    need = np.ones((n, len(atoms)), dtype=bool)
    for t in range(n):
        on = ahead[t, src] & behind[t + 1, dst]
        if on.any():
            need[t] = table[lab[on]].all(axis=0)
    return atoms, need


def predicates(node: ir.Tree) -> int:
    """How many predicates (comparisons, bool signals) the tree's atoms hold."""
    def count(phi: ir.Formula) -> int:
        match phi:
            case ir.Compare() | ir.BoolVar():
                return 1
            case ir.Not(arg=a):
                return count(a)
            case ir.And(left=a, right=b) | ir.Or(left=a, right=b):
                return count(a) + count(b)
        return 0
    return sum(count(a) for a in atoms_of(node))


def _literals(phi: ir.Formula) -> list[ir.Formula]:
    """The conjuncts of a propositional NNF atom that are predicates (or their negation);
    a disjunction is dropped (a relaxation)."""
    match phi:
        case ir.And(left=a, right=b):
            return _literals(a) + _literals(b)
        case ir.Or() | ir.BoolConst():
            return []
    return [phi] if atom_rho(phi) is not None else []


def refuted(p: RepairProblem, near: Mapping[str, np.ndarray] | None = None) -> str | None:
    """Why no trace under ``p.model`` satisfies ``p.node`` with ρ ≥ margin (see the
    module), or None when the necessary condition does not prove it in time.  ``near``: a
    trace under the model (a stalled landmark's last iterate), the first point to cut at;
    when it meets every necessary atom's relaxation, nothing is solved (it is feasible)."""
    n = p.trace.length
    found = necessary_atoms(p.node, n, p.deadline)
    if found is None or p.expired():
        return None
    atoms, need = found
    wanted = [(lit, atom_rho(lit), np.flatnonzero(need[:, j])) for j, a in enumerate(atoms)
              for lit in _literals(a) if need[:, j].any()]
    level = 0.5 * p.margin
    enc = encode_atoms({}, p.signals, n, margin=level, fixed=p.fixed, sides=p.sides)
    _dynamics(p, enc)                               # no objective: feasibility only
    bounded = frozenset(d.name for d in p.signals if d.bounds is not None)
    point = dict(p.columns) if near is None else dict(p.columns, **near)
    cut = [s for _, _, s in wanted]                 # the samples to cut at, per literal
    used: list = []
    for k in range(CUTS):
        for (lit, rho, samples), at in zip(wanted, cut):
            if at.size == 0:
                continue
            ctx = Context(enc.model, at, {g: v[at] for g, v in enc.states.items()}, bounded,
                          {g: np.asarray(v)[at] for g, v in point.items()}, p.sides,
                          polygons=False)
            done = add_at_least(ctx, rho, level, Sense.UPPER)
            if done is False:
                return _message(p, [(lit, at)])
            if done and k == 0:
                used.append((lit, rho, samples))
        if not used:
            return None                             # nothing convex is necessary
        if k == 0 and near is not None and not _short(used, point, n, level):
            return None                             # ``near`` meets the relaxation
        if p.expired():
            return None
        sol = solve_exact(enc.model, p.solver, time_limit=p.left())
        if sol.status is SolverStatus.INFEASIBLE:
            return _message(p, [(lit, s) for lit, _, s in used])
        if not sol.status.has_solution:
            return None
        states = enc.trace(sol.x)
        point = dict(point, **{g: states[g] for g in p.governed})
        cut = _short(used, point, n, level)
        if not cut:
            return None                             # the relaxation holds: no proof
        wanted = used
    return None


def _short(used: list, point: Mapping[str, np.ndarray], n: int, level: float) -> list:
    """Per literal, the samples where ``point`` falls short of ``level`` ([] when none do)."""
    out = [s[~(np.asarray(eval_expr(rho, point, n), dtype=float)[s] >= level)]
           for _, rho, s in used]
    return out if any(c.size for c in out) else []


def _dynamics(p: RepairProblem, enc) -> None:
    governed = {s: enc.states[s] for s in p.governed}
    if p.model is not None:
        p.model.constrain(enc.model, governed, p.columns, p.trace.length, p.free_start)
    elif not p.free_start:
        for s, idx in governed.items():
            enc.model.fix(idx[:1], np.asarray(p.trace[s], dtype=float)[:1])


def _message(p: RepairProblem, needs: list) -> str:
    where = "; ".join(f"{_where(lit)} at {_samples(s)}" for lit, s in needs)
    start = "" if p.free_start else " from the recorded start"
    return (f"no trace under the model, within the signals' declared bounds, satisfies "
            f"{describe_node(p.node)} with ρ ≥ "
            f"{p.margin:g}: every way of satisfying it needs {where}, and the dynamics"
            f"{start} cannot meet even a convex relaxation of that (an infeasible LP)")


def _where(lit: ir.Formula) -> str:
    span = getattr(lit, "span", None)
    return f"the predicate at {span}" if span is not None else "a predicate"


def _samples(s: np.ndarray) -> str:
    if s.size == 1:
        return f"sample {int(s[0])}"
    return f"samples {int(s[0])}–{int(s[-1])} ({s.size})"
