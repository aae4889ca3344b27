"""A trace's landmark as atoms: what must hold once every choice follows the trace.

A landmark (:mod:`tbtc.milp.encode_landmark`) fixes every binary of the
satisfaction encoding: the tree's choices from a witness segmentation, each
disjunction, eventually and until from the argmax option on the recorded
trace (ties to the first).  What is left asks only that certain atoms hold
with margin at certain samples (:meth:`~tbtc.milp.encode_stl.Encoder.active_atoms`),
so the landmark program is those rows plus the dynamics and the distance.

:func:`witness_atoms` finds the same atoms without encoding the formulas: it
walks each active leaf with the trace's robustness vectors (the values the
encoder's witnesses read), one numpy step per subformula and set of positions::

    atom                  the positions themselves
    and, G[a, b], G       every operand, every position of the window
    or, F, U, release     the option with the largest value on the trace, per position
                          (ties: the first; for F the last)

and a requirement that is −∞ on the way (a window past the end, ``false``)
makes the landmark infeasible.  The encoder collapses a choice without a
binary when interval bounds show one option can never be below another
(``Builder.collapsed`` counts them); the walk always follows the trace,
so the two may then pick different (equally valued) options.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from tbtc import ir
from tbtc.eval.segments import Segment
from tbtc.eval.stl import Signals, suffix_robustness
from tbtc.milp import encode_tree
from tbtc.milp.encode_landmark import _latest_argmax, fixings
from tbtc.milp.encode_stl import Encoder, atom_rho, operands
from tbtc.milp.model import Model
from tbtc.passes import negate, nnf
from tbtc.semantics import empty_robustness

__all__ = ["Infeasible", "witness_atoms"]

INF = np.inf


class Infeasible(Exception):
    """The landmark asks for a formula that is false whatever the trace (−∞)."""


class _Leaves(Encoder):
    """An encoder of the tree only: leaf requirements are kept as (φ, l, u), not encoded."""

    def require(self, phi: ir.Formula, l: int, u: int, y: int | None) -> None:
        self.requirements.append(((phi, l, u), y))


def witness_atoms(tree: ir.Tree, signals: Sequence[ir.SignalDecl],
                  columns: Mapping[str, np.ndarray], segments: Sequence[Segment]
                  ) -> dict[int, tuple[ir.Formula, ir.Expr, np.ndarray]] | None:
    """The atoms the landmark of ``segments`` on ``columns`` requires: {id: (atom, ρ, samples)}.

    ``atom`` is the NNF atom (a predicate or its negation), ``ρ`` its robustness
    expression (one object per atom, as the encoder lowers it) and ``samples``
    the sorted positions where ρ ≥ δ must hold.  None when the segmentation does
    not fit the tree's encoding; :class:`Infeasible` when the landmark asks for
    something false.
    """
    n = len(next(iter(columns.values()))) if columns else 0
    known = {d.name: columns[d.name] for d in signals if d.name in columns}
    enc = _Leaves(Model("tree"), signals, n, known, margin=0.0)   # the tree needs no states
    encode_tree.encode_tree(tree, enc)
    fix = fixings(enc.groups, segments, {})
    if fix is None:
        return None
    try:
        active = enc.active_requirements(fix)
    except ValueError as why:
        raise Infeasible(str(why)) from None
    if active is None:
        return None
    walk = _Walk(Signals(columns, n))
    for phi, l, u in active:
        walk.formula(phi, np.array([l]), u)
    return walk.result()


class _Walk:
    def __init__(self, sig: Signals) -> None:
        self.sig = sig
        self.atoms: dict[int, tuple[ir.Formula, ir.Expr, list[np.ndarray]]] = {}
        self._vectors: dict[tuple[int, int], np.ndarray] = {}
        self._nnf: dict[int, ir.Formula] = {}
        self._keep: list[ir.Formula] = []           # ids above stay their formulas'

    def result(self) -> dict[int, tuple[ir.Formula, ir.Expr, np.ndarray]]:
        return {k: (phi, rho, np.unique(np.concatenate(parts)))
                for k, (phi, rho, parts) in self.atoms.items()}

    def values(self, phi: ir.Formula, e: int) -> np.ndarray:
        """v[q] = ρ(φ, σ^{[q, e]}) for q ∈ [0, e], and v[e + 1] = ρ(φ, ∅)."""
        key = (id(phi), e)
        v = self._vectors.get(key)
        if v is None:
            body = self.sig.signal(phi) if e == self.sig.n - 1 else \
                suffix_robustness(phi, self.sig, e)
            v = self._vectors[key] = np.append(body, empty_robustness(phi))
            self._keep.append(phi)
        return v

    def at(self, phi: ir.Formula, e: int, q: np.ndarray) -> np.ndarray:
        """ρ(φ, σ^{[q, e]}) at positions q (past e: the empty trace's value)."""
        return self.values(phi, e)[np.minimum(q, e + 1)]

    def normal(self, phi: ir.Formula, neg: bool = False) -> ir.Formula:
        """nnf(φ) (``neg``: of not φ), one object per formula, so vectors are shared."""
        key = id(phi) * 2 + neg
        out = self._nnf.get(key)
        if out is None:
            out = self._nnf[key] = negate(phi) if neg else nnf(phi)
            self._keep.append(phi)
        return out

    # ------------------------------------------------------------------ the walk
    def formula(self, phi: ir.Formula, P: np.ndarray, e: int) -> None:
        """Require ρ(φ, σ^{[p, e]}) ≥ δ for p ∈ P, choices as the trace makes them."""
        if P.size == 0:
            return
        past = P > e
        if past.any():              # the empty trace: a static ±∞
            if empty_robustness(phi) == -INF:
                raise Infeasible("the landmark requires a formula on the empty trace")
            P = P[~past]
            if P.size == 0:
                return
        match phi:
            case ir.BoolConst(value=v):
                if not v:
                    raise Infeasible("the landmark requires false")
            case ir.BoolVar() | ir.Compare() | ir.Not(arg=ir.BoolVar() | ir.Compare()):
                self._atom(phi, P)
            case ir.Not(arg=ir.Until() as u):
                self._release(u, P, e)
            case ir.Not() | ir.Implies() | ir.Iff():
                self.formula(self.normal(phi), P, e)
            case ir.And():
                for f in operands(phi, ir.And):
                    self.formula(f, P, e)
            case ir.Or():               # a chain at once: each operand's vector once
                ops = operands(phi, ir.Or)
                best = np.argmax(np.stack([self.at(f, e, P) for f in ops]), axis=0)
                for k, f in enumerate(ops):                     # ties to the first
                    self.formula(f, P[best == k], e)
            case ir.Next(arg=a):
                self.formula(a, P + 1, e)
            case ir.Always(lo=lo, hi=None, arg=a):
                first = int(P.min()) + lo
                self.formula(a, np.arange(first, e + 1), e)
            case ir.Always(lo=lo, hi=hi, arg=a):
                self.formula(a, _windows(P, lo, np.minimum(hi, np.maximum(lo, e - P + 1))), e)
            case ir.Eventually(lo=lo, hi=None, arg=a):
                if (P + lo > e).any():         # no option at all: F on ∅ is −∞
                    raise Infeasible("the landmark requires F past the end")
                self.formula(a, self._suffix_argmax(a, e)[P + lo], e)
            case ir.Eventually(lo=lo, hi=hi, arg=a):
                v = self.values(a, e)
                best = [p + lo + _latest_argmax(v[np.minimum(np.arange(
                    p + lo, p + min(hi, max(lo, e - p + 1)) + 1), e + 1)]) for p in P.tolist()]
                self.formula(a, np.unique(best), e)
            case ir.Until():
                self._until(phi, P, e)
            case _:
                raise TypeError(f"not a formula node: {type(phi).__name__}")

    def _atom(self, phi: ir.Formula, P: np.ndarray) -> None:
        entry = self.atoms.get(id(phi))
        if entry is None:
            entry = self.atoms[id(phi)] = (phi, atom_rho(phi), [])
            self._keep.append(phi)
        entry[2].append(P)

    def _suffix_argmax(self, phi: ir.Formula, e: int) -> np.ndarray:
        """best[q] = the last argmax of ρ(φ, σ^{[·, e]}) over [q, e], for q ∈ [0, e]
        (an eventually's witness: ties to the latest, as :func:`_latest_argmax`).

        The last argmax from q is the first "strict record from the right" (a value
        > every later one) at or after q: one reversed running minimum of indices.
        """
        v = self.values(phi, e)[: e + 1]
        later = np.append(np.maximum.accumulate(v[::-1])[::-1][1:], -INF)
        record = np.where(v > later, np.arange(e + 1), e + 1)
        return np.minimum.accumulate(record[::-1])[::-1]

    def _until(self, phi: ir.Until, P: np.ndarray, e: int) -> None:
        """max_i min(ψ at p+i, φ at p+j for j < i): the best i on the trace, per p."""
        right, left = [], []
        for p in P.tolist():
            m = e - p + 1
            top = m - 1 if phi.hi is None else min(phi.hi, max(phi.lo, m))
            if top < phi.lo:
                raise Infeasible("the landmark requires an until past the end")
            i = np.arange(phi.lo, top + 1)
            before = np.minimum.accumulate(self.at(phi.left, e, p + np.arange(top + 1)))
            value = self.at(phi.right, e, p + i)
            value = np.where(i > 0, np.minimum(value, before[np.maximum(i - 1, 0)]), value)
            k = int(i[int(np.argmax(value))])
            right.append(p + k)
            left.append(np.arange(p, p + k))
        self.formula(phi.right, np.unique(right), e)
        self.formula(phi.left, np.unique(np.concatenate(left)), e)

    def _release(self, phi: ir.Until, P: np.ndarray, e: int) -> None:
        """not (φ U ψ): min over i of max(¬ψ at p+i, ¬φ at p+j, j < i), the trace's picks."""
        right, left = self.normal(phi.right, True), self.normal(phi.left, True)
        need_r: list[int] = []
        need_l: list[int] = []
        if phi.hi is not None:
            for p in P.tolist():
                m = e - p + 1
                for i in range(phi.lo, min(phi.hi, max(phi.lo, m)) + 1):
                    v = self.at(left, e, np.arange(p, p + i))
                    r = self.at(right, e, np.array([p + i]))[0]
                    j = int(np.argmax(v)) if i else -1
                    if j < 0 or r >= v[j]:
                        need_r.append(p + i)
                    else:
                        need_l.append(p + j)
        else:
            whole = ir.Not(ir.Until(0, None, phi.left, phi.right, phi.span), phi.span)
            self._keep.append(whole)
            rest = self.values(whole, e)             # ρ(not (φ U ψ)) from each q, ∅ past e
            lv = self.values(left, e)
            starts = P.tolist()
            if phi.lo:                               # max(¬φ at p+j, j < lo; the rest at p+lo)
                starts = []
                for p in P.tolist():
                    v = lv[np.minimum(np.arange(p, p + phi.lo), e + 1)]
                    j = int(np.argmax(v))
                    if v[j] >= rest[min(p + phi.lo, e + 1)]:
                        need_l.append(p + j)
                    elif p + phi.lo <= e:
                        starts.append(p + phi.lo)
            seen: set[int] = set()
            for q in sorted(starts):               # min(¬ψ, max(¬φ, the rest from q + 1))
                while q <= e and q not in seen:
                    seen.add(q)
                    need_r.append(q)
                    if lv[q] >= rest[min(q + 1, e + 1)]:
                        need_l.append(q)
                        break
                    q += 1
        self.formula(right, np.unique(np.array(need_r, dtype=np.int64)), e)
        self.formula(left, np.unique(np.array(need_l, dtype=np.int64)), e)


def _windows(P: np.ndarray, lo: int, hi: np.ndarray) -> np.ndarray:
    """The union of [p + lo, p + hi_p] over p ∈ P (sorted positions)."""
    start, stop = P + lo, P + hi + 1
    keep = stop > start
    start, stop = start[keep], stop[keep]
    if start.size == 0:
        return np.empty(0, dtype=np.int64)
    mark = np.zeros(int(stop.max()) + 1, dtype=np.int64)
    np.add.at(mark, start, 1)
    np.add.at(mark, stop, -1)
    return np.flatnonzero(np.cumsum(mark) > 0)
