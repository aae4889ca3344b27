"""Past-time leaves whose segment may start after the stream's first sample (LANGUAGE.md §11).

Under a ``fallback``, a ``repeat`` or a ``seq`` after its first child, a leaf φ is read on
the segments [s, t] for every start s, and a past operator of φ looks back only to s (never
before its segment's position 0): each start has a history of its own.  A start is *open*
until ρ(φ, σ^{[s, t]}) is final (once t ≥ s + d − 1, d the leaf's ``dirty``: its future
horizon, past windows included); then its value is handed to the reader, which folds it
into one running value (:class:`PastLeafEnds`, in a chain) or keeps it
(:class:`tbtc.online.tree_ops.PastLeafOp`, in all mode), and the start is dropped.

* φ with bounded future operators (d finite): :class:`Ring`, one position-wise operator of
  φ (:func:`tbtc.online.past.build_positions`) over d column blocks per stream; block
  s mod d is the segment from s, whose past operators (Y, O, H, S, bounded or not) treat
  the positions before s as outside the trace (:attr:`tbtc.online.past.PosOp.origin`),
  while future operators and atoms, which never look back, are the same in every block.
  Position p < s of a block is never read for the segment from s, so a block is reused
  as soon as its start has closed.
* φ = F/G[a,∞) ψ, ψ of bounded future operators and bounded past windows (clip reach R,
  :func:`clip_reach`): from a start s, ψ's positions p ≥ s + c (c = max(a, R, 1)) are the
  stream's, so ρ = op(A_s, op_{s+c ≤ p ≤ t} ψ[p]) — a head A_s over c positions, kept per
  start in a :class:`Ring` of ψ until final, and the chain's own F/G[c,∞) leaf over the
  stream's ψ (:class:`ClippedEventually`, :class:`ClippedAlways`).
* any other φ with an unbounded F/G/U above a past operator (d = ∞): :class:`Starts`, one
  first-mode operator per start (the one a leaf at the root uses,
  :func:`tbtc.online.past.build_past`), fed from that start on; no start ever closes.

Per sample and stream (C(φ): one step of φ's position-wise operators, O(d) rows each)::

    d finite     one step over d blocks: O(d · C(φ)) numbers, one numpy call per operator;
                 memory O(d · state(φ)), whatever the past windows (O/H/S[a,∞) included)
    F/G[a,∞) ψ   D = c − 1 + d(ψ) blocks of ψ, O(D · C(ψ) + D²), memory O(D · state(ψ)),
                 + the chain's F/G[c,∞) leaf over ψ (O(d(ψ) + c))
    d = ∞        k first-mode steps after k samples: O(k · C(φ)) time and O(k · state(φ))
                 memory (each start's history differs for ever), plus one copy of a
                 never-stepped operator per new start

Both give, for each start, the value of φ on a trace that begins there, so the monitor's
values equal the offline evaluator's exactly (max and min select).
"""
from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np

from tbtc import ir
from tbtc.dag import node_fact
from tbtc.errors import TbtCheckError
from tbtc.limits import MAX_OPEN_STARTS, too_large
from tbtc.online.buffer import Buffer
from tbtc.online.formula import FormulaOp, Row
from tbtc.online.past import PosOp, build_past, build_positions, rows
from tbtc.online.share import Shared
from tbtc.semantics import formula_children, tree_empty

__all__ = ["Ring", "Starts", "open_starts", "PastLeafEnds", "clip_reach", "unbounded_split",
           "ClippedEventually", "ClippedAlways"]

INF = math.inf


def _structure(root: ir.Formula) -> dict[int, object]:
    """A deepcopy memo holding every IR node under ``root`` as itself: the copies of an
    operator share the (frozen) spec nodes and copy only their data.  Iterative."""
    memo: dict[int, object] = {}
    stack: list = [root]
    while stack:
        x = stack.pop()
        if id(x) in memo:
            continue
        if dataclasses.is_dataclass(x) and not isinstance(x, type):
            memo[id(x)] = x
            stack.extend(getattr(x, f.name) for f in dataclasses.fields(x))
        elif isinstance(x, tuple):
            stack.extend(x)
    return memo


class Ring:
    """The open starts of a leaf φ without unbounded future operators, in one operator of
    φ over n·D columns (D ≥ its ``dirty``, column i·D + b: stream i, block b): the segment
    that starts at s is block s mod D, whose past operators look back to s at most
    (:attr:`tbtc.online.past.PosOp.origin`); its value is row s of the operator, final
    once s ≤ k − dirty; the block is free for the start s + D.  One vectorized step per
    sample, O(D) rows per operator."""

    def __init__(self, engine: FormulaOp, n: int, blocks: int | None = None) -> None:
        self.n, self.blocks = n, engine.dirty if blocks is None else blocks
        self.engine = engine
        origin = np.zeros(engine.n, dtype=np.int64)    # the engine's, shared
        for op in _operators(engine):
            if isinstance(op, PosOp):
                op.origin = origin

    def advance(self, k: int, row: Row) -> None:
        """Sample k − 1 has arrived: block (k − 1) mod D starts there, every block steps."""
        d, s = self.blocks, k - 1
        self.engine.origin.reshape(self.n, d)[:, s % d] = s
        if d > 1:                                      # the cohort's row for each block
            row = {name: np.repeat(np.asarray(v, dtype=np.float64).reshape(-1), d)
                   for name, v in row.items()}
        self.engine.step(k, row)
        self.engine.release(max(0, k - d))             # this step reads from k − D on

    def blocks_of(self, lo: int, k: int) -> np.ndarray:
        """Rows lo … k − 1 of every block, shape (k − lo, n, D); lo ≥ k − D."""
        return rows(self.engine, lo, k, k).reshape(k - lo, self.n, self.blocks)

    def step(self, k: int, row: Row) -> tuple[np.ndarray, np.ndarray]:
        """As :meth:`Starts.step`, as arrays of shape (starts, n)."""
        self.advance(k, row)
        d = self.blocks
        lo = max(0, k - d)                             # k − d: closes now
        starts = np.arange(lo, k)
        vals = self.blocks_of(lo, k)[np.arange(k - lo), :, starts % d]
        closed = 1 if k >= d else 0
        return vals[:closed], vals[closed:]


def _operators(root) -> list:
    """Every operator under ``root`` (through shared wrappers), each once.  Iterative."""
    seen, out, stack = set(), [], [root]
    while stack:
        op = stack.pop()
        if isinstance(op, Shared):                     # or a Tap: the operator itself
            op = op.op
        if id(op) in seen:
            continue
        seen.add(id(op))
        out.append(op)
        stack.extend(op.children)
    return out


class Starts:
    """The open starts of a leaf φ with an unbounded future operator above a past one, over
    ``n`` streams: ``ops[i]`` is the first-mode operator of the segment that starts at
    sample ``first + i``, copied from a never-stepped one when the start opens."""

    def __init__(self, formula: ir.Formula, n: int) -> None:
        self.n = n
        self.blank = build_past(formula, n, True)
        self.keep = _structure(formula)
        self.settle = self.blank.settle
        self.ops: list[FormulaOp] = []
        self.first = 0

    def _state_shape(self) -> list[int]:
        """The open starts (:mod:`tbtc.online.state`)."""
        return [len(self.ops)]

    def _restore_shape(self, shape: list[int]) -> None:
        self.ops = [self._fresh() for _ in range(shape[0])]

    def _fresh(self) -> FormulaOp:
        return copy.deepcopy(self.blank, dict(self.keep))

    def step(self, k: int, row: Row) -> tuple[np.ndarray, np.ndarray]:
        """Sample k − 1 has arrived (a new start s = k − 1 opens): ρ(φ, σ^{[s, k−1]}) of the
        starts that close now (final, oldest first) and of those still open, each of shape
        (starts, n)."""
        self.ops.append(self._fresh())
        values = np.empty((len(self.ops), self.n))
        for i, op in enumerate(self.ops):
            local = k - self.first - i                 # samples since its start
            op.step(local, row)
            values[i] = op.first(local)
        closed = 0
        if self.settle is not None:
            closed = sum(1 for i in range(len(self.ops)) if k - self.first - i >= self.settle)
        del self.ops[:closed]
        self.first += closed
        return values[:closed], values[closed:]


def open_starts(formula: ir.Formula, n: int) -> Ring | Starts:
    """A :class:`Ring` for ``formula``, or :class:`Starts` where an unbounded future
    operator keeps a start's value changing for ever (no finite ``dirty``); "spec too
    large" for a ring of more than :data:`~tbtc.limits.MAX_OPEN_STARTS` blocks."""
    d = build_positions(formula, 1).dirty
    if d is None:
        return Starts(formula, n)
    if d > MAX_OPEN_STARTS:
        raise TbtCheckError([too_large(
            f"a leaf with past operators that may start after the stream's first sample "
            f"keeps {d:,} starts open online, each with as many rows", MAX_OPEN_STARTS,
            formula.span, "shorten its future windows, or evaluate the recorded trace "
            "offline (`tbtc eval`, spec.robustness)")])
    return Ring(build_positions(formula, n * d), n)


class PastLeafEnds:
    """The ends stream (:class:`tbtc.online.chain.Ends`) of a leaf with past operators:
    E[t] = max_{s ≤ t} min(w[s], ρ(φ, σ^{[s, t]})); a closed start's term is final, so it
    folds into ``acc`` and only the open starts are recomputed (see the module doc)."""

    def __init__(self, node: ir.Leaf, n: int) -> None:
        self.node, self.n = node, n
        self.empty = float(tree_empty(node))
        self.starts = open_starts(node.formula, n)
        self.acc = np.full(n, -INF)
        self.weights = Buffer(n, -INF)                 # w[s] of the open starts
        self.done = 0                                  # starts closed so far

    def step(self, k: int, row: Row, w: np.ndarray) -> np.ndarray:
        W, done = self.weights, self.done
        W.set(k - 1, w)
        closed, open_ = self.starts.step(k, row)
        c = closed.shape[0]
        if c:
            self.acc = np.maximum(self.acc, np.minimum(W.get(done, done + c), closed).max(axis=0))
            self.done = done = done + c
        out = np.maximum(self.acc, np.minimum(W.get(done, k), open_).max(axis=0)) \
            if open_.shape[0] else self.acc.copy()
        W.release(done)
        return out


# --------------------------------------------------------------------- F/G[a,∞) over past
@node_fact
def clip_reach(phi: ir.Formula) -> int | None:
    """A bound r on how far a position's value depends on the segment's start: at p ≥ s + r
    the value from a segment that starts at s is the stream's (from 0).  +1 for Y, + b
    for O/H/S[a,b]; the operands' max for the others, which read forward (``None``: an
    unbounded past window, whose value may depend on the start for ever)."""
    kids = [clip_reach(c) for c in formula_children(phi)]
    if None in kids:
        return None
    base = max(kids, default=0)
    match phi:
        case ir.Previous():
            return base + 1
        case ir.Once() | ir.Historically() | ir.Since():
            return None if phi.hi is None else base + phi.hi
    return base


def unbounded_split(phi: ir.Formula) -> tuple[int, ir.Formula] | None:
    """``(c, ψ)`` for a leaf F/G[a,∞) ψ whose ψ has bounded future operators and a finite
    clip reach R (c = max(a, R, 1)): from a start s, the positions p ≥ s + c of ψ are the
    stream's, so ρ = op(A_s, op_{s+c ≤ p ≤ t} ψ_0[p]) with A_s the positions before, a
    bounded window (:class:`ClippedEventually`, :class:`ClippedAlways`); else ``None``."""
    if not isinstance(phi, (ir.Eventually, ir.Always)) or phi.hi is not None:
        return None
    reach, d = clip_reach(phi.arg), build_positions(phi.arg, 1).dirty
    if reach is None or d is None or max(phi.lo, reach, 1) - 1 + d > MAX_OPEN_STARTS:
        return None
    return max(phi.lo, reach, 1), phi.arg


class _Head:
    """A_s = op of ψ_s[p] over the real p ∈ [s + a, s + c − 1] (ψ_s: ψ from start s), for
    the open starts s ∈ [k − D, k − 1], D = c − 1 + d(ψ): A_s is final once s = k − D.
    One :class:`Ring` of ψ with D blocks; O(D²) numbers per sample and stream."""

    def __init__(self, psi: ir.Formula, n: int, a: int, c: int, ufunc: np.ufunc) -> None:
        self.D = c - 1 + build_positions(psi, 1).dirty
        self.ring = Ring(build_positions(psi, n * self.D), n, self.D)
        self.a, self.c, self.op = a, c, ufunc
        self.unit = -INF if ufunc is np.maximum else INF

    def step(self, k: int, row: Row) -> tuple[int, np.ndarray]:
        """(lo, A_s for s = lo … k − 1), lo = max(0, k − D)."""
        self.ring.advance(k, row)
        lo = max(0, k - self.D)
        starts = np.arange(lo, k)
        blocks = self.ring.blocks_of(lo, k)[:, :, starts % self.D]       # (p, n, s)
        p = starts[:, None]
        inside = (p >= starts + self.a) & (p <= starts + self.c - 1)     # (p, s)
        vals = self.op.reduce(np.where(inside[:, None, :], blocks, self.unit), axis=0)
        return lo, vals.T


class ClippedEventually:
    """The ends stream of a leaf F[a,∞) ψ (:func:`unbounded_split`): max distributes over
    min, so E = max(max_s min(w[s], A_s), ``tail``), the tail being the chain's F[c,∞) leaf
    over the stream's ψ; a final A_s folds into ``acc``.  O(D²) + the tail's O(d)."""

    def __init__(self, node: ir.Leaf, n: int, c: int, tail) -> None:
        self.node, self.n, self.tail = node, n, tail
        self.empty = float(tree_empty(node))
        self.head = _Head(node.formula.arg, n, node.formula.lo, c, np.maximum)
        self.acc = np.full(n, -INF)
        self.weights = Buffer(n, -INF)

    def step(self, k: int, row: Row, w: np.ndarray) -> np.ndarray:
        W = self.weights
        W.set(k - 1, w)
        lo, vals = self.head.step(k, row)
        if k >= self.head.D:                             # start lo is final now
            self.acc = np.maximum(self.acc, np.minimum(W.at(lo), vals[0]))
            lo, vals = lo + 1, vals[1:]
        out = np.maximum(self.acc, np.minimum(W.get(lo, k), vals).max(axis=0)) \
            if vals.shape[0] else self.acc
        W.release(lo)
        return np.maximum(out, self.tail.step(k, row, w))


class ClippedAlways:
    """The ends stream of a leaf G[a,∞) ψ (:func:`unbounded_split`): ρ from s is
    min(A_s, min_{s+c ≤ p ≤ t} ψ_0[p]), which is the chain's G[c,∞) leaf over the stream's
    ψ (``tail``) on the weights w'[s] = min(w[s], A_s): rewritten for the open starts at
    every sample, final by the time the tail folds them.  O(D²) + the tail's O(d + c)."""

    def __init__(self, node: ir.Leaf, n: int, c: int, tail) -> None:
        self.node, self.n, self.tail = node, n, tail
        self.empty = float(tree_empty(node))
        self.head = _Head(node.formula.arg, n, node.formula.lo, c, np.minimum)
        self.raw = Buffer(n, -INF)                       # w of the open starts

    def step(self, k: int, row: Row, w: np.ndarray) -> np.ndarray:
        self.raw.set(k - 1, w)
        lo, vals = self.head.step(k, row)
        if k - 1 > lo:
            self.tail.weights.put(lo, k - 1, np.minimum(self.raw.get(lo, k - 1), vals[:-1]))
        self.raw.release(lo)
        return self.tail.step(k, row, np.minimum(w, vals[-1]))
