"""Landmark repair on a finite-state model: a shortest path in the time-expanded graph.

Once a landmark fixes every tree, formula and temporal choice, a satisfaction
encoding asks only that certain atoms hold at certain samples
(:meth:`~tbtc.milp.encode_stl.Encoder.active_atoms`).  On a model whose states
per step are a finite set with fixed moves between them (a grid world:
:meth:`~tbtc.milp.dynamics.Grid.domain` and :meth:`~tbtc.milp.dynamics.Grid.steps`),
and a distance that is a sum over steps (l1, linf and l2 all are), the cheapest
repaired trace is then the cheapest path through the layers t = 0 … n−1 of
allowed states, found exactly by dynamic programming::

    V[0, c] = d_0(c)                        (c the recorded start unless free_start)
    V[t, c] = d_t(c) + min_{c' → c} V[t−1, c']        for c allowed at t, else +∞

O(n · |moves|) time, vectorised per step (a 50-step, 90-cell grid repair takes
well under a millisecond, against ~0.4 s for the same landmark as a MILP over
rectangle binaries, whose LP relaxation lets a path cut through obstacles).
It solves the landmark with the abs/min/max choices inside predicates left
free, i.e. the optimum of the relaxed landmark, never worse than the fully
fixed one; ties go to the lowest state index.  The offline evaluator still
checks every result before it is called repaired.
"""
from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from tbtc import ir
from tbtc.eval.expr import eval_expr
from tbtc.passes import signals_of

__all__ = ["PathSolver", "cheapest_path"]


def cheapest_path(cost: np.ndarray, allowed: np.ndarray, pred: np.ndarray,
                  start: int | None, like: tuple[np.ndarray, np.ndarray] | None = None,
                  keep: list | None = None, read: bool = True):
    """State indices of the cheapest path through the allowed layers, None if none.

    ``cost`` and ``allowed`` are (n, f); ``pred[c]`` lists the states that may
    precede c, padded with f; ``start`` pins the first state (None: any).  The
    forward pass keeps every layer's values; the path is read backwards from them
    (the first cheapest predecessor), so each step is three array operations.
    ``like`` = (allowed, values) of an earlier call with the same cost and start:
    the layers before the first one whose allowed states differ are reused (a
    branch that pins an eventually's witness at t recomputes only t … n−1).
    ``keep``, a list, receives (allowed, values) for such reuse.  ``read=False``
    returns the cheapest cost instead of the path (+∞ when there is none).
    """
    n, f = cost.shape
    if like is not None:
        differs = np.flatnonzero((like[0] != allowed).any(axis=1))
        first = int(differs[0]) if differs.size else n
    else:
        first = 0
    if first == 0:
        value = np.full((n, f + 1), np.inf)       # column f: the padding, always +∞
        layer0 = np.where(allowed[0], cost[0], np.inf)
        if start is None:
            value[0, :f] = layer0
        else:
            value[0, start] = layer0[start]
        first = 1
    else:
        value = like[1].copy()
    for t in range(first, n):
        value[t, :f] = np.where(allowed[t], cost[t], np.inf) + value[t - 1][pred].min(axis=1)
    if keep is not None:
        keep.append((allowed, value))
    end = int(np.argmin(value[-1, :f]))
    if not read:
        return float(value[-1, end])
    if not np.isfinite(value[-1, end]):
        return None
    path = np.empty(n, dtype=np.int64)
    path[-1] = end
    for t in range(n - 1, 0, -1):
        options = pred[path[t]]
        path[t - 1] = options[int(np.argmin(value[t - 1][options]))]
    return path


class PathSolver:
    """Landmark repairs by :func:`cheapest_path` on a model with ``domain()`` and ``steps()``.

    ``original`` is the recorded trace (every signal), ``governed`` the model's
    signals, ``fixed`` the others (read by atoms as recorded), ``margin`` the
    model's δ (atoms must reach it).  :meth:`solve` returns the repaired columns
    of the governed signals, None when the landmark is infeasible, or
    ``NotImplemented`` when its requirements are not a set of atoms (solve the
    model instead).
    """

    def __init__(self, encoder, model, original: Mapping[str, np.ndarray],
                 governed: tuple[str, ...], metric: str, margin: float,
                 free_start: bool) -> None:
        self.encoder, self.margin = encoder, margin
        self.domain = {k: np.asarray(v, dtype=np.float64) for k, v in model.domain().items()}
        self.pred = np.asarray(model.steps(), dtype=np.int64)
        self.size = len(next(iter(self.domain.values())))
        self.fixed = {k: np.asarray(v, dtype=np.float64) for k, v in original.items()
                      if k not in governed}
        self.n = len(next(iter(original.values())))
        keep = np.ones(self.size, dtype=bool)
        for name, col in self.domain.items():
            lo, hi = encoder.decls[name].bounds or (-np.inf, np.inf)
            keep &= (col >= lo) & (col <= hi)
        self.inside = keep
        delta = np.stack([self.domain[s][None, :] - np.asarray(original[s], float)[:, None]
                          for s in governed])                   # (k, n, f)
        self.cost = (delta ** 2).sum(axis=0) if metric == "l2" else \
            np.abs(delta).max(axis=0) if metric == "linf" else np.abs(delta).sum(axis=0)
        self.start = None
        if not free_start:
            at = np.ones(self.size, dtype=bool)
            for s in governed:
                at &= self.domain[s] == float(np.asarray(original[s])[0])
            hits = np.flatnonzero(at)
            self.start = int(hits[0]) if hits.size else -1
        self._static: dict[int, np.ndarray] = {}
        self._names: dict[int, frozenset[str]] = {}
        self._keep: list[ir.Expr] = []

    @staticmethod
    def applies(model) -> bool:
        return callable(getattr(model, "domain", None)) and callable(getattr(model, "steps", None))

    def _holds(self, rho: ir.Expr, p: int) -> np.ndarray | None:
        static = self._static.get(id(rho))
        if static is not None:
            return static
        names = self._names.get(id(rho))
        if names is None:
            names = self._names[id(rho)] = signals_of(rho)
            self._keep.append(rho)
        if not names <= self.domain.keys() | self.fixed.keys():
            return None
        reads_fixed = bool(names & self.fixed.keys())
        cols = dict(self.domain)
        cols.update({k: np.full(self.size, v[p]) for k, v in self.fixed.items() if k in names})
        ok = eval_expr(rho, cols, self.size) >= self.margin        # NaN: does not hold
        if not reads_fixed:
            self._static[id(rho)] = ok
        return ok

    def _allowed(self, active: Mapping[int, list[ir.Expr]]) -> np.ndarray | None:
        allowed = np.broadcast_to(self.inside, (self.n, self.size)).copy()
        for p, exprs in active.items():
            for rho in exprs:
                ok = self._holds(rho, p)
                if ok is None:
                    return None
                allowed[p] &= ok
        return allowed

    def solve(self, fix: Mapping[int, float]):
        """The cheapest path of a landmark (see the class docstring for the returns)."""
        if self.start == -1:
            return None
        try:
            active = self.encoder.active_atoms(fix)
        except ValueError:
            return None
        allowed = None if active is None else self._allowed(active)
        if allowed is None:
            return NotImplemented
        path = cheapest_path(self.cost, allowed, self.pred, self.start)
        if path is None:
            return None
        return {k: col[path] for k, col in self.domain.items()}
