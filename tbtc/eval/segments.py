"""The top-down witness walk: a tree's value on one segment and its segmentation.

A node on a known segment [b1, b2) asks its children only for the families
that segment needs — a seq's first child the prefixes [b1, ·) (one forward
product), the remainder the suffixes [·, b2) (one backward product), a
fallback's children the suffixes, par and timeout the segment itself — and
picks its witness: the earliest split (seq, each repetition of a repeat), the
earliest start and then the first child (fallback), the fewest repetitions
(repeat).  The walk then descends into the children on their witness segments,
so computing ρ and the segmentation cost the same as the products involved.

Segment labels: a node's ``label`` if it has one, else its *path*: the root's
operator name (``seq``, ``fallback``, ``par``, ``timeout``, ``repeat``, ``leaf``)
and, for child k, the parent's path + ``.k.`` + the child's operator name, e.g.
``seq.0.fallback.2.seq.1.leaf``.  A repeat's r-th repetition (from 0) is child r.
Segments are listed in pre-order; a node appears when it has a witness segment
under its parent's witness: every child of a par (all on the par's segment),
the winning child of a fallback, every child of a seq, every repetition of a
repeat.  Nodes under a seq or fallback on an empty segment (value −∞) do not
appear; an empty segment is reported as [b, b − 1].
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from tbtc import ir
from tbtc.eval import tree as tr
from tbtc.eval.stl import Signals, truncated_robustness
from tbtc.semantics import tree_empty

__all__ = ["Segment", "Walk", "OPERATOR_NAMES", "choices", "choice_node"]

INF = np.inf

OPERATOR_NAMES: dict[type, str] = {
    ir.Leaf: "leaf", ir.Sequence: "seq", ir.Fallback: "fallback",
    ir.Parallel: "par", ir.Timeout: "timeout", ir.Repeat: "repeat",
}


@dataclass(frozen=True, slots=True)
class Segment:
    """A node's witness segment [lower, upper] (inclusive) and its value there."""

    node: str
    lower: int
    upper: int
    robustness: float
    path: str


def child_path(path: str, k: int, child: ir.Tree) -> str:
    return f"{path}.{k}.{OPERATOR_NAMES[type(child)]}"


class Walk:
    """One top-down pass; ``force`` maps a path to the choice it must take there."""

    def __init__(self, sig: Signals, record: bool, force: dict[str, tuple] | None = None):
        self.sig, self.record, self.force = sig, record, force or {}
        self.segments: list[Segment | None] = []
        self.offset = 0                           # of self.sig's samples in the trace's

    def visit(self, node: ir.Tree, b1: int, b2: int, path: str) -> float:
        """ρ(node, [b1, b2 − 1]), recording the node's segment and its children's."""
        slot = len(self.segments)
        if self.record:
            self.segments.append(None)
        value = float(self._narrowed(node, b1, b2, path))
        if self.record:
            self.segments[slot] = Segment(node.label or path, b1 + self.offset,
                                          b2 - 1 + self.offset, value, path)
        return value

    def _narrowed(self, node: ir.Tree, b1: int, b2: int, path: str) -> float:
        """The node on a segment of at most half the trace is walked on that segment's
        samples alone (its value and choices read no others, LANGUAGE.md §6), so a
        subtree under a timeout costs its segment's length, not the trace's, per level."""
        if isinstance(node, ir.Leaf) or not 0 < 2 * (b2 - b1) <= self.sig.n or any(
                p == path or p.startswith(path + ".") for p in self.force):
            return _visit(node, self, b1, b2, path)
        sig, offset = self.sig, self.offset
        self.sig, self.offset = sig.window(b1, b2), offset + b1
        try:
            return _visit(node, self, 0, b2 - b1, path)
        finally:
            self.sig, self.offset = sig, offset


# --------------------------------------------------------------------- the choices
def _seq_values(children: tuple[ir.Tree, ...], sig: Signals, b1: int, b2: int) -> np.ndarray:
    """v[j − b1 − 1] = min(ρ(T1, [b1, j)), ρ(rest, [j, b2))) for j ∈ (b1, b2]."""
    prefix = tr.forward(children[0], sig, tr.unit(sig.n, b1))[:, 0]
    suffix = tr.backward_incl_empty(tr.chain(children[1:]), sig, tr.unit(sig.n, b2))[:, 0]
    return np.minimum(prefix, suffix)[b1 + 1:b2 + 1]


def _fallback_values(node: ir.Fallback, sig: Signals, b1: int, b2: int) -> np.ndarray:
    """v[i − b1, j] = ρ(T_j, [i, b2)) for i ∈ [b1, b2)."""
    unit = tr.unit(sig.n, b2)
    return np.stack([tr.backward(c, sig, unit)[b1:b2, 0] for c in node.children], axis=1)


def _powers(node: ir.Repeat, sig: Signals, b1: int, b2: int) -> dict[int, float]:
    """ρ(T^k, [b1, b2)) for k from max(a, 1) until no larger k can raise any value."""
    lo, hi = tr.repeat_counts(node)
    top = b2 - b1 if hi is None else min(hi, b2 - b1)
    values: dict[int, float] = {}
    F, acc = tr.unit(sig.n, b1), None
    for k in range(1, top + 1):
        F = tr.forward(node.child, sig, F)
        if k >= lo:
            values[k] = float(F[b2, 0])
            if acc is not None and np.all(F <= acc):
                break
            acc = F if acc is None else np.maximum(acc, F)
        if not np.any(F > -INF):
            break
    return values


def _tails(node: ir.Repeat, sig: Signals, b2: int, count: int) -> list[np.ndarray]:
    """B[m][j] = ρ(T^m, [j, b2)) for m = 0 … count (B[0] is T^0: +∞ only at j = b2)."""
    out = [tr.unit(sig.n, b2)[:, 0]]
    for _ in range(count):
        out.append(tr.backward(node.child, sig, out[-1][:, None])[:, 0])
    return out


def choices(node: ir.Tree, sig: Signals, b1: int, b2: int) -> list[tuple[float, tuple]]:
    """Every choice of a seq, fallback or repeat on [b1, b2) with its value, best first.

    seq: (j,) the first split boundary; fallback: (i, j) start and child;
    repeat: (k, j) the count and the end of the first repetition.  Ties are
    broken by the earliest choice (lexicographically smallest tuple).
    """
    if b1 >= b2:
        return []
    match node:
        case ir.Sequence(children=kids):
            vals = _seq_values(kids, sig, b1, b2)
            found = [(float(v), (b1 + 1 + j,)) for j, v in enumerate(vals)]
        case ir.Fallback():
            vals = _fallback_values(node, sig, b1, b2)
            found = [(float(vals[i, j]), (b1 + i, j))
                     for i in range(vals.shape[0]) for j in range(vals.shape[1])]
        case ir.Repeat():
            powers = _powers(node, sig, b1, b2)
            tails = _tails(node, sig, b2, max(powers, default=1) - 1)
            first = tr.forward(node.child, sig, tr.unit(sig.n, b1))[:, 0]
            found = []
            for k in powers:
                if k == 1:
                    found.append((float(first[b2]), (1, b2)))
                    continue
                vals = np.minimum(first, tails[k - 1])[b1 + 1:b2]
                found += [(float(v), (k, b1 + 1 + j)) for j, v in enumerate(vals)]
        case _:
            return []
    found.sort(key=lambda c: (-c[0], c[1]))
    return found


def choice_node(root: ir.Tree, path: str) -> tuple[ir.Tree, str] | None:
    """The first node with a choice (seq, fallback, repeat) reached through par and timeout."""
    match root:
        case ir.Sequence() | ir.Fallback() | ir.Repeat():
            return root, path
        case ir.Timeout(child=child):
            return choice_node(child, child_path(path, 0, child))
        case ir.Parallel(children=kids):
            for k, child in enumerate(kids):
                found = choice_node(child, child_path(path, k, child))
                if found is not None:
                    return found
    return None


# --------------------------------------------------------------------- the walk per operator
@functools.singledispatch
def _visit(node: ir.Tree, walk: Walk, b1: int, b2: int, path: str) -> float:
    raise TypeError(f"not a tree node: {type(node).__name__}")


@_visit.register
def _(node: ir.Leaf, walk: Walk, b1: int, b2: int, path: str) -> float:
    return truncated_robustness(node.formula, walk.sig, b1, b2 - 1)


@_visit.register
def _(node: ir.Sequence, walk: Walk, b1: int, b2: int, path: str) -> float:
    return _visit_chain(node.children, 0, walk, b1, b2, path)


def _visit_chain(kids: tuple[ir.Tree, ...], offset: int, walk: Walk, b1: int, b2: int,
                 path: str) -> float:
    """seq(kids) on [b1, b2): split at the earliest best j, then the remainder."""
    if b1 >= b2:
        return -INF
    forced = walk.force.get(path) if offset == 0 else None
    j = forced[0] if forced else b1 + 1 + int(np.argmax(_seq_values(kids, walk.sig, b1, b2)))
    first = walk.visit(kids[0], b1, j, child_path(path, offset, kids[0]))
    if len(kids) == 2:
        rest = walk.visit(kids[1], j, b2, child_path(path, offset + 1, kids[1]))
    else:
        rest = _visit_chain(kids[1:], offset + 1, walk, j, b2, path)
    return min(first, rest)


@_visit.register
def _(node: ir.Fallback, walk: Walk, b1: int, b2: int, path: str) -> float:
    if b1 >= b2:
        return -INF
    forced = walk.force.get(path)
    if forced:
        i, k = forced
    else:
        vals = _fallback_values(node, walk.sig, b1, b2)
        flat = int(np.argmax(vals))               # row-major: earliest start, then child
        i, k = b1 + flat // vals.shape[1], flat % vals.shape[1]
    child = node.children[k]
    return walk.visit(child, i, b2, child_path(path, k, child))


@_visit.register
def _(node: ir.Parallel, walk: Walk, b1: int, b2: int, path: str) -> float:
    values = [walk.visit(c, b1, b2, child_path(path, k, c)) for k, c in enumerate(node.children)]
    return sorted(values, reverse=True)[node.m - 1]


@_visit.register
def _(node: ir.Timeout, walk: Walk, b1: int, b2: int, path: str) -> float:
    return walk.visit(node.child, b1, min(b2, b1 + node.t), child_path(path, 0, node.child))


@_visit.register
def _(node: ir.Repeat, walk: Walk, b1: int, b2: int, path: str) -> float:
    if b1 >= b2:
        return tree_empty(node)
    forced = walk.force.get(path)
    if forced:
        count, first_end = forced
    else:
        powers = _powers(node, walk.sig, b1, b2)
        if not powers:
            return -INF                           # no count in [a, b] fits the segment
        best = max(powers.values())
        count, first_end = min(k for k, v in powers.items() if v == best), None
    tails = _tails(node, walk.sig, b2, count - 1)
    sig, pos, values = walk.sig, b1, []
    for r in range(count - 1):
        if r == 0 and first_end is not None:
            j = first_end
        else:
            head = tr.forward(node.child, sig, tr.unit(sig.n, pos))[:, 0]
            comb = np.minimum(head, tails[count - 1 - r])[pos + 1:b2]
            j = pos + 1 + int(np.argmax(comb)) if comb.size else b2
        values.append(walk.visit(node.child, pos, j, child_path(path, r, node.child)))
        pos = j
    values.append(walk.visit(node.child, pos, b2, child_path(path, count - 1, node.child)))
    return min(values)
