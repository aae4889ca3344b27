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

import heapq
import time
from collections.abc import Callable, Mapping

import numpy as np

from tbtc import ir
from tbtc.eval.expr import eval_expr
from tbtc.passes import signals_of

__all__ = ["PathSolver", "cheapest_path"]


def cheapest_path(cost: np.ndarray, allowed: np.ndarray, pred: np.ndarray,
                  start: int | None) -> np.ndarray | None:
    """State indices of the cheapest path through the allowed layers, None if none.

    ``cost`` and ``allowed`` are (n, f); ``pred[c]`` lists the states that may
    precede c, padded with f; ``start`` pins the first state (None: any).
    """
    n, f = cost.shape
    inf = np.inf
    value = np.where(allowed[0], cost[0], inf)
    if start is not None:
        keep = value[start]
        value = np.full(f, inf)
        value[start] = keep
    back = np.empty((max(n - 1, 0), f), dtype=np.int64)
    for t in range(1, n):
        padded = np.append(value, inf)[pred]               # (f, d): values of predecessors
        k = np.argmin(padded, axis=1)
        best = padded[np.arange(f), k]
        back[t - 1] = pred[np.arange(f), k]
        value = np.where(allowed[t], cost[t] + best, inf)
    end = int(np.argmin(value))
    if not np.isfinite(value[end]):
        return None
    path = np.empty(n, dtype=np.int64)
    path[-1] = end
    for t in range(n - 1, 0, -1):
        path[t - 1] = back[t - 1, path[t]]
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
        self.cost = {"l1": np.abs(delta).sum(axis=0), "linf": np.abs(delta).max(axis=0),
                     "l2": (delta ** 2).sum(axis=0)}[metric]
        self.start = None
        if not free_start:
            at = np.ones(self.size, dtype=bool)
            for s in governed:
                at &= self.domain[s] == float(np.asarray(original[s])[0])
            hits = np.flatnonzero(at)
            self.start = int(hits[0]) if hits.size else -1
        self._static: dict[int, np.ndarray] = {}

    @staticmethod
    def applies(model) -> bool:
        return callable(getattr(model, "domain", None)) and callable(getattr(model, "steps", None))

    def _holds(self, rho: ir.Expr, p: int) -> np.ndarray | None:
        names = signals_of(rho)
        if not names <= self.domain.keys() | self.fixed.keys():
            return None
        reads_fixed = bool(names & self.fixed.keys())
        if not reads_fixed and id(rho) in self._static:
            return self._static[id(rho)]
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

    def optimal(self, holds: Callable[[dict[str, np.ndarray]], bool],
                deadline: float | None = None, max_nodes: int = 20000):
        """The optimal repair over every choice, by best-first branch and bound.

        A node fixes some binaries; its bound is the cheapest path meeting the atoms
        that every completion requires (:meth:`Encoder.relaxed_atoms`), a valid lower
        bound.  When that path satisfies the tree (``holds``: the offline evaluator,
        ρ ≥ the model's δ) the node is solved; otherwise it branches on the first
        free choice the walk met (:meth:`Encoder.branches`, which cover every
        completion).  Nodes are taken cheapest first, so the first bound at or above
        the best solved cost ends the search: the result is optimal.

        Returns ``(columns or None, nodes)`` — None when no path satisfies the tree
        — or ``NotImplemented`` (the model must be solved instead) when a bound
        cannot be read as atoms, a node's path fails ``holds`` with no free choice
        left, or ``max_nodes`` or the deadline is reached.
        """
        if self.start == -1:
            return None, 0
        rows = np.arange(self.n)

        def bound(fix: dict[int, float]):
            try:
                walked = self.encoder.relaxed_atoms(fix)
            except ValueError:
                return None
            if walked is None:
                return NotImplemented
            allowed = self._allowed(walked[0])
            if allowed is None:
                return NotImplemented
            path = cheapest_path(self.cost, allowed, self.pred, self.start)
            if path is None:
                return None
            return float(self.cost[rows, path].sum()), path, walked[1]

        best_cost, best, nodes, tick = np.inf, None, 0, 0
        heap: list = []
        first = bound({})
        if first is NotImplemented:
            return NotImplemented
        if first is not None:
            heap.append((first[0], tick, {}, first[1], first[2]))
        while heap:
            cost, _, fix, path, free = heapq.heappop(heap)
            if cost >= best_cost:
                break
            nodes += 1
            if nodes > max_nodes or (deadline is not None and time.perf_counter() > deadline):
                return NotImplemented
            cols = {k: col[path] for k, col in self.domain.items()}
            if holds(cols):
                best_cost, best = cost, cols
                continue
            if free is None:
                return NotImplemented
            for option in self.encoder.branches(fix, free):
                child = {**fix, **option}
                found = bound(child)
                if found is NotImplemented:
                    return NotImplemented
                if found is not None and found[0] < best_cost:
                    tick += 1
                    heapq.heappush(heap, (found[0], tick, child, found[1], found[2]))
        return best, nodes
