"""MILP encoding of TBT and STL robustness, written once against :class:`Model`.

Given a tree (or a formula), state variables for n samples of every signal
(declared bounds; a signal in ``fixed`` is a known column instead) and a mode,
:func:`encode` builds rows such that

* satisfaction (``margin=δ``): the rows are feasible iff ρ(T, [0, n−1]) ≥ δ;
* robustness (``maximize=True``): a variable r with r ≤ ρ(T, [0, n−1]) and the
  objective "minimise −r", so the optimum is ρ (clipped to :attr:`Encoding.cap`;
  r ≥ cap means ρ = +∞, infeasible means ρ = −∞).

Both are exact for affine predicates with abs/min/max (LANGUAGE.md §6), and
sound — ρ of the model ≤ ρ of the trace — for Euclidean norms, which use
polygons (:mod:`tbtc.milp.encode_expr`).

Formulas (after :func:`tbtc.passes.nnf`) are one-sided terms
L(φ, p, e) ≤ ρ(φ, σ^{[p,e]}), attainable with equality, per position p and
sub-trace end e (:mod:`tbtc.milp.encode_stl`): conjunctions and G need no
binaries, disjunctions, F and U one per option, windows are cut at e as §6
says and ±∞ (empty suffixes, true/false) is decided statically.

Trees use segment indicators (:mod:`tbtc.milp.encode_tree`): a node is asked
for "ρ(node, [l, u]) ≥ r when y = 1" for the segments its parent may give it,
and r is the same variable everywhere, because ρ(T) is a max-min of leaf
values, so ρ(T) ≥ r iff some choice of splits, starts and children makes every
selected leaf ≥ r.  Binaries: one per candidate split (seq, repeat), start and
child (fallback), child (par[M], M < n) and repetition count; none for
timeout or par[n].  A leaf requirement is r ≤ L(φ, l, u) + M(1 − y) with
M = hi(r) − lo(L).

>>> from tbtc import ir
>>> x = ir.SignalDecl("x", ir.SigType.REAL, 0.0, 10.0)
>>> phi = ir.Eventually(0, None, ir.Compare(ir.Cmp.GE, ir.Var("x"), ir.Num(7.0)))
>>> enc = encode(phi, [x], 3, maximize=True)
>>> enc.value(solve_exact(enc.model).x)
3.0
"""
from __future__ import annotations

import gc
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from tbtc import ir
from tbtc.deep import deep_if
from tbtc.errors import EncodingError
from tbtc.limits import MILP_LENGTH, too_large
from tbtc.eval.reference import tree_robustness
from tbtc.milp import encode_tree
from tbtc.milp.encode_expr import DEFAULT_SIDES, Builder, Group, Lin
from tbtc.milp.encode_stl import Encoder
from tbtc.milp.deadline import TimeUp
from tbtc.milp.witness_rows import Context, add_at_least
from tbtc.milp.model import Model, Solution, Status, VarType
from tbtc.milp.solvers import solve

__all__ = ["encode", "encode_atoms", "solve_exact", "relaxed", "Encoding", "DEFAULT_MARGIN",
           "DEFAULT_SIDES"]

INF = math.inf

DEFAULT_MARGIN = 1e-3
"""δ of "ρ ≥ δ": small against signal scales, large against solver tolerances (1e-6)."""


@dataclass(frozen=True)
class Encoding:
    """The model and what its variables mean.

    ``states[name]`` are the n variable indices of a signal; ``robustness`` is
    the index of r (None in satisfaction mode, where r is the constant δ);
    ``static`` is ρ when it is known without solving (the empty trace), else
    None; ``groups`` are the discrete choices (for landmarks).
    """

    model: Model
    states: dict[str, np.ndarray]
    length: int
    margin: float | None
    robustness: int | None
    cap: float
    static: float | None
    groups: tuple[Group, ...]
    encoder: Encoder | None = field(default=None, compare=False, repr=False)

    def value(self, x: np.ndarray | None) -> float:
        """ρ read from a solution of the robustness mode (+∞ at the cap, −∞ if none)."""
        if self.static is not None:
            return self.static
        if x is None or self.robustness is None:
            return -INF
        r = float(x[self.robustness])
        return INF if r >= self.cap - 1e-7 else r

    def trace(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """The state columns of a solution (integer and bool signals rounded)."""
        lb, ub = self.model.bounds()
        kinds = self.model.vtypes()
        out = {}
        for name, idx in self.states.items():
            col = np.clip(np.asarray(x)[idx], lb[idx], ub[idx])
            out[name] = np.where(kinds[idx] != VarType.CONTINUOUS, np.round(col), col)
        return out


# --------------------------------------------------------------------- public API
def encode(node: ir.Tree | ir.Formula, signals: Sequence[ir.SignalDecl], length: int, *,
           margin: float = DEFAULT_MARGIN, maximize: bool = False,
           fixed: Mapping[str, np.ndarray] | None = None, model: Model | None = None,
           sides: int = DEFAULT_SIDES,
           domain: Mapping[str, np.ndarray] | None = None,
           deadline: float | None = None) -> Encoding:
    """Encode "ρ(node, [0, n−1]) ≥ margin" (or, with ``maximize``, max r ≤ ρ) into a model.

    ``signals`` are the declarations (bounds give big-M and state bounds);
    ``fixed`` maps signal names to known columns (not variables); ``model``
    is extended in place when given (e.g. after dynamics added rows).  A
    formula is read as ``leaf(φ)``.  ``domain`` (satisfaction mode) lists, as
    equal-length columns, every state some signals can take at any step (a grid's
    free cells, :meth:`~tbtc.milp.dynamics.Grid.domain`); an atom over those
    signals that holds with margin on all of them, or on none, is decided
    without rows or binaries (exact: see :meth:`Encoder.decided`).  Raises :class:`~tbtc.errors.EncodingError`
    for a non-linear predicate or a predicate over a signal without bounds.
    Past ``deadline`` (``time.perf_counter()`` seconds) the build stops with
    :class:`~tbtc.milp.finite.TimeUp`.
    """
    if length > MILP_LENGTH:
        raise EncodingError([too_large(f"a MILP over {length:,} steps", MILP_LENGTH, None,
                                       "repair or compile a shorter trace (split it)")])
    return deep_if(node.depth, _encode, node, signals, length, margin, maximize, fixed, model,
                   sides, domain, deadline)


def _encode(node, signals, length, margin, maximize, fixed, model, sides, domain,
            deadline=None) -> Encoding:
    tree = node if isinstance(node, ir.TREE_TYPES) else ir.Leaf(node)
    model = Model("tbt") if model is None else model
    enc = Encoder(model, signals, length, fixed or {}, sides,
                  margin=None if maximize else margin, domain=domain)
    enc.deadline = deadline
    if deadline is not None and time.perf_counter() >= deadline:
        raise TimeUp("the time limit passed before the tree was encoded")
    if length == 0:
        rho = tree_robustness(tree, {}, 0, -1)
        return Encoding(model, enc.states, 0, None if maximize else margin, None, INF,
                        rho, ())
    paused = gc.isenabled()
    gc.disable()        # the encoding allocates many small, long-lived tuples: no cycles
    try:
        encode_tree.encode_tree(tree, enc)
    finally:
        if paused:
            gc.enable()
    finite = enc.requirements
    if maximize:
        lo = min((t.lo for t, _ in finite), default=0.0)
        cap = max((t.hi for t, _ in finite), default=0.0) + 1.0
        r = enc.var(lo, cap, name="robustness")
        model.set_objective([r.cols[0]], [-1.0])
    else:
        cap, r = INF, Lin.constant(margin)
    for t, y in finite:
        enc.le_unless(r, t, y)
    enc.flush()
    if enc.impossible:     # a row without variables would not reach every solver
        j = enc.var(0.0, 0.0, name="impossible").cols[0]
        model.add_row([j], [1.0], 1.0, INF, name="impossible")
    return Encoding(model, enc.states, length, None if maximize else margin,
                    r.cols[0] if maximize else None, cap, None, tuple(enc.groups), enc)


def encode_atoms(atoms: Mapping[int, tuple[ir.Formula, ir.Expr, np.ndarray]],
                 signals: Sequence[ir.SignalDecl], length: int, *, margin: float,
                 fixed: Mapping[str, np.ndarray] | None = None,
                 sides: int = DEFAULT_SIDES,
                 recorded: Mapping[str, np.ndarray] | None = None,
                 deadline: float | None = None, elastic: list | None = None,
                 passes: list | None = None, override: Mapping | None = None) -> Encoding:
    """"ρ ≥ margin" for each atom at each of its samples: a landmark's program, without
    the formulas around the atoms (:func:`tbtc.milp.witness.witness_atoms` finds them).

    Affine predicates over state signals are one block of rows each.  With the
    ``recorded`` trace, abs/min/max and norm choices are taken from it while lowering
    (:mod:`tbtc.milp.witness_rows`: "outside a disk" is one tangent row, no binary);
    otherwise, and for what that cannot lower, atoms are lowered per sample and the
    choices that adds are the ``groups`` (for
    :func:`~tbtc.milp.encode_landmark.witnesses` to fix).  With ``elastic`` (a list),
    each row lowered from ``recorded`` gets a slack variable s ≥ 0 (ρ + s ≥ margin),
    whose index arrays are appended to it for the caller to price.  ``passes`` (a list)
    collects the recorded passes through disks the rows were tilted on, ``override`` sets
    their sides (:func:`tbtc.milp.witness_rows.cluster_sides`).  Raises
    :class:`~tbtc.milp.finite.TimeUp` once ``deadline`` (``time.perf_counter()``) passes.
    """
    model = Model("landmark")
    b = Builder(model, signals, length, fixed or {}, sides)
    bounded = frozenset(d.name for d in signals if d.bounds is not None)
    possible = True
    for key, (phi, rho, samples) in atoms.items():
        if deadline is not None and time.perf_counter() >= deadline:
            raise TimeUp("the time limit passed while building the landmark's atom rows")
        if not samples.size:
            continue
        done = None
        if recorded is not None:
            ctx = Context(model, samples, {k: v[samples] for k, v in b.states.items()},
                          bounded, {k: np.asarray(v)[samples] for k, v in recorded.items()},
                          sides, elastic=elastic, key=key, passes=passes, override=override)
            done = add_at_least(ctx, rho, margin)
        if done is None:
            done = _at_least(b, phi, rho, samples, margin, deadline)
        possible = done and possible
    b.flush()
    if not possible:
        j = b.var(0.0, 0.0, name="impossible").cols[0]
        model.add_row([j], [1.0], 1.0, INF, name="impossible")
    return Encoding(model, b.states, length, margin, None, INF, None, tuple(b.groups))


def _at_least(b: Builder, phi: ir.Formula, rho: ir.Expr, samples: np.ndarray,
              margin: float, deadline: float | None, chunk: int = 128) -> bool:
    """The Builder's rows for one atom, a chunk of samples at a time between deadline polls."""
    b.predicate = phi
    try:
        ok = True
        for start in range(0, samples.size, chunk):
            if deadline is not None and time.perf_counter() >= deadline:
                raise TimeUp("the time limit passed while building the landmark's atom rows")
            ok = b.at_least(rho, samples[start:start + chunk], margin) and ok
        return ok
    finally:
        b.predicate = None


def solve_exact(model: Model, solver: str = "highs", time_limit: float | None = None,
                **options) -> Solution:
    """Solve, then fix every integer variable to its rounded value and re-solve the rest.

    A MILP solver accepts a binary within its integrality tolerance (1e-6 in
    HiGHS) of 0 or 1, and through a big-M row that tolerance times M leaks
    into the continuous values (r = 0.500001 where ρ = 0.5).  The second solve
    is an LP (a QP for l2) with the integers fixed, so every row holds to the
    LP tolerance; its status replaces the first one's only when it has a
    solution.  The stats of both are kept.  A model whose integers are all fixed
    already (a landmark) is solved once.
    """
    first = solve(model, solver, time_limit=time_limit, **options)
    if not model.has_free_integers or first.x is None:   # fixed integers leak nothing
        return first
    second = solve(relaxed(model, first.x), solver, time_limit=time_limit, **options)
    stats = dict(first.stats, polish=second.status.value)
    if second.x is None:
        return Solution(first.status, first.x, first.objective, first.solver,
                        first.runtime + second.runtime, stats)
    status = first.status if first.status is Status.FEASIBLE else second.status
    return Solution(status, second.x, second.objective, first.solver,
                    first.runtime + second.runtime, stats)


def relaxed(model: Model, x: np.ndarray | None = None) -> Model:
    """A continuous copy of ``model``; with ``x``, its integer variables fixed to round(x)."""
    lb, ub = model.bounds()
    ints = np.flatnonzero(model.vtypes() != VarType.CONTINUOUS)
    if x is not None:
        lb, ub = lb.copy(), ub.copy()
        lb[ints] = ub[ints] = np.clip(np.round(np.asarray(x)[ints]), lb[ints], ub[ints])
    out = Model(model.name)
    out.add_vars(model.num_vars, lb, ub, name="x")
    a = model.coo()
    lo, hi = model.row_bounds()
    out.add_rows(a.row, a.col, a.data, lo, hi, name="rows")
    out.set_objective(np.arange(model.num_vars), model.cost(), model.objective_constant)
    if model.quadratic is not None:
        q = model.quadratic
        out.set_quadratic(q.row, q.col, q.data)
    return out
