"""A proven lower bound on the optimal repair cost, in milliseconds: the dynamics dropped.

Every metric of :mod:`tbtc.milp.problem` is a sum over samples, Σ_t d(σ_t, σ^R_t).
Dropping the dynamics only enlarges the feasible set, so the optimum of

    min Σ_t d(σ_t, σ^R_t)   s.t.  ρ(T, σ) ≥ δ,  σ_t within the signals' bounds

is a lower bound on the repair's.  Without dynamics the samples interact only
through the tree, and ρ ≥ δ is a regular property of the letters (atom
valuations, :mod:`tbtc.milp.automaton`), so this optimum is a shortest path
through the automaton with letters as moves:

    V_t(q) = min { V_{t−1}(q') + c_t(L) : q ∈ δ(q', L) },   c_t(L) = min d(x, σ^R_t) over
    the points x at which every atom of L reaches δ.

Any c_t(L) below the true minimum keeps the bound valid, which is what makes it
cheap and general: an atom is written in DNF over its predicates (at most
:data:`MAX_TERMS` terms per letter, atoms dropped past that); a term's distance
is exact for predicates affine in one governed signal (intervals per signal:
boxes, half-planes parallel to an axis) and, for the others, the distance to
each half-space alone (|ρ| over the dual norm); predicates that are not affine
in the governed signals are dropped.  Each dropped constraint only lowers c.
``c_t(L) = ∞`` for every L that an atom over recorded signals rules out, and the
first sample is the recording's unless the start is free.  An infinite bound
proves that no trace within the bounds satisfies the tree, whatever the model.
"""
from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from tbtc import ir
from tbtc.eval.expr import eval_expr
from tbtc.milp.automaton import TooLarge, TreeAutomaton, atoms_of
from tbtc.milp.encode_stl import atom_rho
from tbtc.milp.finite import propositional_values
from tbtc.passes import signals_of
from tbtc.semantics import tree_children, tree_has_past

__all__ = ["separable_bound", "unsatisfiable_part", "describe_node", "Bound", "MAX_ATOMS",
           "MAX_TERMS"]

MAX_ATOMS = 8
"""Atoms past which no bound is computed (2^atoms letters)."""
MAX_TERMS = 64
"""DNF terms of one letter's region past which atoms are dropped from it."""
MAX_STATES = 4000


@dataclass(frozen=True)
class Bound:
    """``value``: the lower bound (∞: no trace within the bounds satisfies the tree);
    ``seconds`` it took."""

    value: float
    seconds: float


# ------------------------------------------------------------- predicates as half-spaces
Affine = tuple[dict[str, float], np.ndarray]        # Σ_s a_s x_s + c_t


def _affine(e: ir.Expr, governed: frozenset[str], fixed: Mapping[str, np.ndarray],
            n: int) -> Affine | None:
    """e as an affine function of the governed signals with a per-sample constant
    (recorded signals are data), None when it is not affine in them."""
    if not (signals_of(e) & governed):
        with np.errstate(all="ignore"):
            return {}, np.broadcast_to(np.asarray(eval_expr(e, fixed, n), float), (n,))
    match e:
        case ir.Var(name=name):
            return {name: 1.0}, np.zeros(n)
        case ir.Neg(arg=a):
            got = _affine(a, governed, fixed, n)
            return None if got is None else ({k: -v for k, v in got[0].items()}, -got[1])
        case ir.BinOp(op=op, left=a, right=b):
            la, lb = _affine(a, governed, fixed, n), _affine(b, governed, fixed, n)
            if la is None or lb is None:
                return None
            if op in (ir.ArithOp.ADD, ir.ArithOp.SUB):
                s = 1.0 if op is ir.ArithOp.ADD else -1.0
                coef = dict(la[0])
                for k, v in lb[0].items():
                    coef[k] = coef.get(k, 0.0) + s * v
                return coef, la[1] + s * lb[1]
            if op is ir.ArithOp.MUL:
                k, form = (_scalar(la), lb) if not la[0] else (_scalar(lb), la)
                if k is not None and not (la[0] and lb[0]):
                    return {s: v * k for s, v in form[0].items()}, form[1] * k
            if op is ir.ArithOp.DIV and not lb[0]:
                k = _scalar(lb)
                if k not in (None, 0.0):
                    return {s: v / k for s, v in la[0].items()}, la[1] / k
    return None


def _scalar(a: Affine) -> float | None:
    """The constant of a coefficient-free affine form when it is one number."""
    if a[0]:
        return None
    c = np.asarray(a[1])
    return float(c[0]) if c.size and np.all(c == c[0]) else None


@dataclass(frozen=True)
class _Half:
    """a·x + c_t ≥ δ (``coef`` empty: a test on recorded data alone)."""

    coef: tuple[tuple[str, float], ...]
    const: np.ndarray


def _halves(atom: ir.Formula, governed, fixed, n) -> list[list[_Half]] | None:
    """The atom in DNF: a list of terms, each a list of half-spaces (an unusable
    predicate is left out of its term: a relaxation).  None past MAX_TERMS."""
    match atom:
        case ir.BoolConst(value=v):
            return [[]] if v else []
        case ir.And(left=a, right=b):
            x, y = _halves(a, governed, fixed, n), _halves(b, governed, fixed, n)
            if x is None or y is None:
                return x if y is None else y        # dropping a conjunct relaxes
            if len(x) * len(y) > MAX_TERMS:
                return x if len(x) <= len(y) else y
            return [s + t for s in x for t in y]
        case ir.Or(left=a, right=b):
            x, y = _halves(a, governed, fixed, n), _halves(b, governed, fixed, n)
            if x is None or y is None or len(x) + len(y) > MAX_TERMS:
                return None
            return x + y
    rho = atom_rho(atom)
    got = None if rho is None else _affine(rho, governed, fixed, n)
    if got is None:
        return [[]]                                  # not affine: no constraint
    coef = tuple((k, v) for k, v in sorted(got[0].items()) if v != 0.0)
    return [[_Half(coef, np.asarray(got[1], float))]]


# ------------------------------------------------------------- distances to a term
def _term_cost(term: list[_Half], level: float, original: Mapping[str, np.ndarray],
               bounds: Mapping[str, tuple[float, float]], metric: str, n: int) -> np.ndarray:
    """A lower bound on min d(x, σ^R_t) over the points of ``term``, per sample."""
    lo = {s: np.full(n, b[0]) for s, b in bounds.items()}
    hi = {s: np.full(n, b[1]) for s, b in bounds.items()}
    dead = np.zeros(n, dtype=bool)
    general = np.zeros(n)
    for h in term:
        if not h.coef:
            with np.errstate(invalid="ignore"):
                dead |= ~(h.const >= level)
        elif len(h.coef) == 1:
            (s, a), = h.coef
            edge = (level - h.const) / a                 # a x ≥ level − c
            if a > 0:
                lo[s] = np.maximum(lo.setdefault(s, np.full(n, -np.inf)), edge)
            else:
                hi[s] = np.minimum(hi.setdefault(s, np.full(n, np.inf)), edge)
        else:
            a = np.array([v for _, v in h.coef])
            x = sum(v * np.asarray(original[s], float) for s, v in h.coef)
            short = np.maximum(0.0, level - h.const - x)
            dual = {"l1": np.abs(a).max(), "linf": np.abs(a).sum(),
                    "l2": np.sqrt((a ** 2).sum())}[metric]
            d = short / dual
            general = np.maximum(general, d ** 2 if metric == "l2" else d)
    axis = []
    for s in lo.keys() | hi.keys():
        low = lo.get(s, np.full(n, -np.inf))
        high = hi.get(s, np.full(n, np.inf))
        dead |= low > high
        v = np.asarray(original[s], float)
        axis.append(np.maximum(0.0, np.maximum(low - v, v - high)))
    if axis:
        a = np.stack(axis)
        box = {"l1": a.sum(axis=0), "linf": a.max(axis=0), "l2": (a ** 2).sum(axis=0)}[metric]
    else:
        box = np.zeros(n)
    out = np.maximum(box, general)
    out[np.isnan(out)] = 0.0                         # NaN data: no constraint
    out[dead] = np.inf
    return out


def _letter_costs(atoms, governed, original, fixed, bounds, metric, level, n,
                  deadline) -> np.ndarray:
    """c_t(L) for every letter L (a subset of the atoms, as a bit mask): (n, 2^atoms)."""
    dnfs = [_halves(a, governed, fixed, n) for a in atoms]
    costs = np.zeros((n, 1 << len(atoms)))
    for mask in range(1 << len(atoms)):
        if deadline is not None and time.perf_counter() > deadline:
            raise TimeoutError
        terms: list[list[_Half]] = [[]]
        for j, dnf in enumerate(dnfs):
            if not mask >> j & 1 or dnf is None:
                continue
            if len(terms) * len(dnf) > MAX_TERMS:
                continue                             # dropping the atom relaxes
            terms = [s + t for s in terms for t in dnf]
        best = np.full(n, np.inf)
        for term in terms:
            np.minimum(best, _term_cost(term, level, original, bounds, metric, n), out=best)
        costs[:, mask] = best
    return costs


def _valuation(atoms, columns: Mapping[str, np.ndarray], level: float) -> int:
    """The letter of the recording's first sample."""
    mask = 0
    for j, a in enumerate(atoms):
        with np.errstate(invalid="ignore"):
            if propositional_values(a, {k: np.asarray(v)[:1] for k, v in columns.items()},
                                    1)[0] >= level:
                mask |= 1 << j
    return mask


def separable_bound(tree: ir.Tree, decls: Mapping[str, ir.SignalDecl],
                    columns: Mapping[str, np.ndarray], governed: tuple[str, ...], metric: str,
                    level: float, free_start: bool, deadline: float | None = None
                    ) -> Bound | None:
    """The optimal cost with the dynamics dropped, bounded from below as in the module
    docstring; None when the tree has too many atoms or states, or time ran out."""
    t0 = time.perf_counter()
    n = len(next(iter(columns.values()))) if columns else 0
    if n == 0 or tree_has_past(tree):     # the automaton reads the future only
        return None
    atoms = atoms_of(tree)
    if len(atoms) > MAX_ATOMS:
        return None
    gov = frozenset(governed)
    original = {k: np.asarray(v, float) for k, v in columns.items()}
    fixed = {k: v for k, v in original.items() if k not in gov}
    bounds = {}
    for s in governed:                 # the encoder's state bounds: both ends, or none
        b = decls[s].bounds if s in decls else None
        if b is not None:
            bounds[s] = b
    letters = 1 << len(atoms)
    table = np.array([[m >> j & 1 for j in range(len(atoms))] for m in range(letters)],
                     dtype=bool).reshape(letters, len(atoms))
    try:
        auto = TreeAutomaton(tree, n, atoms, table, MAX_STATES)
        edges, accepting = auto.explore(range(letters))
        cost = _letter_costs(atoms, gov, original, fixed, bounds, metric, level, n, deadline)
    except (TooLarge, TimeoutError):
        return None
    if not free_start:
        first = _valuation(atoms, original, level)
        cost[0, :] = np.inf
        cost[0, first] = 0.0
    moves = [(q, r, letter) for q, out in enumerate(edges) for letter, rs in out.items()
             for r in rs]
    src, dst, lab = np.array(moves, dtype=np.int64).reshape(-1, 3).T
    value = np.full(len(edges), np.inf)
    value[0] = 0.0
    for t in range(n):
        if deadline is not None and time.perf_counter() > deadline:
            return None
        nxt = np.full(len(edges), np.inf)
        np.minimum.at(nxt, dst, value[src] + cost[t, lab])
        value = nxt
    best = float(np.min(np.where(np.asarray(accepting), value, np.inf)))
    return Bound(max(0.0, best - 1e-9 * max(1.0, abs(best))) if np.isfinite(best) else best,
                 time.perf_counter() - t0)



def unsatisfiable_part(tree: ir.Tree, decls: Mapping[str, ir.SignalDecl],
                       columns: Mapping[str, np.ndarray], governed: tuple[str, ...],
                       level: float, deadline: float | None = None) -> ir.Tree:
    """The smallest subtree, found by descending from ``tree`` (whose bound is ∞) into a
    child whose own bound over the whole recording is ∞ too: what to show a user as the
    part that no trace within the bounds can satisfy."""
    node = tree
    while True:
        for kid in tree_children(node):
            b = separable_bound(kid, decls, columns, governed, "l1", level, True, deadline)
            if b is not None and b.value == np.inf:
                node = kid
                break
        else:
            return node


def describe_node(node: ir.Tree) -> str:
    """``the leaf at spec.tbt:3:9`` / ``the par[2] `main` at ...``: a tree node for a message."""
    kind = {ir.Leaf: "leaf", ir.Sequence: "seq", ir.Fallback: "fallback",
            ir.Parallel: "par", ir.Timeout: "timeout", ir.Repeat: "repeat"}.get(
        type(node), "tree")
    name = f" `{node.label}`" if getattr(node, "label", None) else ""
    at = f" at {node.span}" if getattr(node, "span", None) is not None else ""
    return f"the {kind}{name}{at}"
