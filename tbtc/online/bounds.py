"""Sound bounds on the robustness of every completion of a prefix.

A *completion* of σ_0 … σ_{k−1} is the prefix itself or any longer trace whose
new samples lie in the box of declared signal bounds.  ``root_interval``
returns, per stream, [lo, hi] containing ρ(T, [0, m−1]) of every completion of
length m ≥ k + 1.  The monitor computes it only when asked, adds "stopping now"
(the current value) and intersects it with the intervals it gave before, which is
sound because a longer prefix has fewer completions — so a verdict never flips.

The rules, at position 0 of the root (where completions are non-empty):

* an operator that has settled (k ≥ ``settle``, e.g. signal mode of finite ``dirty`` d
  with k ≥ d): position 0 is final, the interval is the value itself (bounded STL gets
  an exact verdict after its horizon; the monitor then skips this computation);
* ``G[a,b] φ`` in first mode (b may be ∞): [min(acc, J⁺(φ).lo), acc] with acc the min
  over final positions (more samples only add terms; for finite b, J⁺ also holds
  ρ(φ, ε)); ``F`` dually; ``φ U[a,∞) ψ``: [acc, max(acc, J⁺(ψ).hi)];
* not/and/or/->/<->: interval arithmetic of the operands; par[M]: M-th largest of
  the bounds; timeout: exact once its t samples are in, else the child's;
* ``φ U[a,b] ψ`` on floats (:mod:`tbtc.online.scalar_root`): [acc, max(acc, J⁺(ψ).hi,
  ρ(ψ, ε))], acc the max of the final terms;
* anything else: the static range J⁺(φ) of φ over all non-empty traces in the box
  (from :func:`tbtc.online.expr.atom_range`), and (−∞, +∞) for seq, fallback, repeat.

So the bounds are tight for bounded STL past its horizon and for the unbounded
safety/reachability shapes (``G avoid`` is violated as soon as avoid is, ``F reach``
satisfied as soon as reach is), and loose (often infinite) for undecided sequences.
"""
from __future__ import annotations

import functools
import math

import numpy as np

from tbtc import ir
from tbtc.online.expr import Box, atom_range
from tbtc.online.first import FirstUntil, FirstWindow
from tbtc.online.formula import Connective, FormulaOp, Window, combine
from tbtc.online.past_fused import FoldPastRoot
from tbtc.online.scalar_root import (ConnectiveRoot, ParallelRoot, Root, TimeoutRoot,
                                     UntilRoot, WindowRoot)
from tbtc.online.share import Shared
from tbtc.online.tree import LeafOp, ParallelOp, TimeoutOp, TreeOp
from tbtc.online.past_bounds import past_range
from tbtc.semantics import empty_robustness, has_past

__all__ = ["static_range", "root_interval", "float_interval"]

INF = math.inf
Pair = tuple[np.ndarray, np.ndarray]


def _hull(*ivs: tuple[float, float]) -> tuple[float, float]:
    return (min(i[0] for i in ivs), max(i[1] for i in ivs))


def static_range(node: ir.Formula, box: Box) -> tuple[float, float, float]:
    """``(lo, hi, e)``: ρ(φ, s) ∈ [lo, hi] for every non-empty s in the box; e = ρ(φ, ε).

    Memoised per node when the box is a :class:`~tbtc.online.expr.RangeBox` (the
    monitors' box), so a verdict does not redo the interval arithmetic."""
    cache = getattr(box, "ranges", None)
    if has_past(node):              # every position's range (tbtc.online.past_bounds)
        return past_range(node, box, static_range, _connective_bounds)
    if cache is None:
        return _static_range(node, box)
    hit = cache.get(id(node))
    if hit is None:
        hit = cache[id(node)] = (_static_range(node, box), node)
    return hit[0]


@functools.singledispatch
def _static_range(node: ir.Formula, box: Box) -> tuple[float, float, float]:
    raise TypeError(f"not a formula node: {type(node).__name__}")


@_static_range.register
def _(node: ir.BoolConst, box: Box) -> tuple[float, float, float]:
    v = INF if node.value else -INF
    return (v, v, v)


@_static_range.register(ir.Compare)
@_static_range.register(ir.BoolVar)
def _(node: ir.Formula, box: Box) -> tuple[float, float, float]:
    return (*atom_range(node, box), -INF)


def _connective(node: ir.Formula, parts: list[tuple[float, float, float]]):
    """Interval arithmetic of a connective: monotone in its operands, anti-monotone under not."""
    e = float(combine(node, *(p[2] for p in parts)))
    out = _connective_bounds(node, [p[:2] for p in parts], min, max)
    return (*(out if out is not None else (-INF, INF)), e)


@_static_range.register(ir.Not)
def _(node: ir.Not, box: Box):
    return _connective(node, [static_range(node.arg, box)])


@_static_range.register(ir.And)
@_static_range.register(ir.Or)
@_static_range.register(ir.Implies)
@_static_range.register(ir.Iff)
def _(node: ir.Formula, box: Box):
    return _connective(node, [static_range(node.left, box), static_range(node.right, box)])


@_static_range.register
def _(node: ir.Next, box: Box):
    lo, hi, e = static_range(node.arg, box)
    return (*_hull((lo, hi), (e, e)), e)


@_static_range.register(ir.Eventually)
@_static_range.register(ir.Always)
def _(node: ir.Eventually | ir.Always, box: Box):
    lo, hi, e = static_range(node.arg, box)
    f, unit = (max, -INF) if isinstance(node, ir.Eventually) else (min, INF)
    if node.hi is None:
        if node.lo == 0:
            return (lo, hi, unit)
        return (*_hull((lo, hi), (unit, unit)), unit)
    # terms i ∈ [a, b]: i = 0 is a non-empty suffix, i ≥ 1 may be empty
    terms = ([(lo, hi)] if node.lo == 0 else []) + \
        ([_hull((lo, hi), (e, e))] if node.hi >= max(node.lo, 1) else [])
    return (f(t[0] for t in terms), f(t[1] for t in terms), e)


@_static_range.register
def _(node: ir.Until, box: Box):
    lo, hi, e = static_range(node.right, box)
    _, _, el = static_range(node.left, box)
    return (-INF, max(hi, e), empty_robustness(node))


# --------------------------------------------------------------------- runtime, position 0
# One set of rules for both engines: the numpy operators give arrays over their n streams,
# the float roots of one stream (tbtc.online.scalar_root) floats; np.minimum and
# np.maximum take either.
def _settled(op, k: int) -> bool:
    return op.settle is not None and k >= op.settle


def _final(rule):
    """``rule``, or position 0's value itself once ``op`` has settled."""
    @functools.wraps(rule)
    def at0(op, k: int, box: Box) -> Pair:
        if _settled(op, k):
            v = op.first(k)
            return v, v
        return rule(op, k, box)
    return at0


def _fill(op, lo: float, hi: float) -> Pair:
    return (lo, hi) if isinstance(op, Root) else (np.full(op.n, lo), np.full(op.n, hi))


@functools.singledispatch
def _at0(op, k: int, box: Box) -> Pair:
    """seq, fallback, repeat: nothing is claimed."""
    return _fill(op, -INF, INF)


@_at0.register(FormulaOp)
@_at0.register(Root)
@_final
def _(op, k: int, box: Box) -> Pair:
    lo, hi, _ = static_range(op.node, box)
    return _fill(op, lo, hi)


@_at0.register
def _(op: Shared, k: int, box: Box) -> Pair:
    return _at0(op.op, k, box)


@_at0.register(Connective)
@_at0.register(ConnectiveRoot)
@_final
def _(op, k: int, box: Box) -> Pair:
    parts = [_at0(c, k, box) for c in op.children]
    out = _connective_bounds(op.node, parts, np.minimum, np.maximum)
    return out if out is not None else _fill(op, -INF, INF)


def _connective_bounds(node: ir.Formula, parts: list, lower, upper):
    """Interval arithmetic of not/and/or/-> on (lo, hi) pairs (min and max spelt by
    ``lower``/``upper``); None for iff (no useful bound)."""
    match node:
        case ir.Not():
            return -parts[0][1], -parts[0][0]
        case ir.And():
            return lower(parts[0][0], parts[1][0]), lower(parts[0][1], parts[1][1])
        case ir.Or():
            return upper(parts[0][0], parts[1][0]), upper(parts[0][1], parts[1][1])
        case ir.Implies():
            return upper(-parts[0][1], parts[1][0]), upper(-parts[0][0], parts[1][1])
    return None


@_at0.register(FirstWindow)
@_at0.register(WindowRoot)
@_at0.register(FoldPastRoot)
@_final
def _(op, k: int, box: Box) -> Pair:
    """F/G[a,b] (b may be ∞) from position 0, ``acc`` the extremum of the final terms: every
    other term lies in the operand's static range, or is ρ(∅) past a bounded end."""
    acc = np.copy(op.acc)
    lo, hi, e = static_range(op.node.arg, box)
    if op.hi is not None:
        lo, hi = min(lo, e), max(hi, e)
    if isinstance(op.node, ir.Always):
        return np.minimum(acc, lo), acc
    return acc, np.maximum(acc, hi)


@_at0.register
def _(op: Window, k: int, box: Box) -> Pair:
    """F/G[a,b] at 0: the final operand positions in [a, b] are fixed terms."""
    if op.dirty is not None and k >= op.dirty:
        v = op.first(k)
        return v, v
    child, a, b = op.children[0], op.node.lo, op.node.hi
    lo, hi, e = static_range(child.node, box)
    lo, hi = min(lo, e), max(hi, e)
    fixed = child.sig.get(a, max(a, min(b, k - child.dirty) + 1)) if child.dirty is not None \
        else child.sig.a[:0]
    if isinstance(op.node, ir.Eventually):
        got = fixed.max(axis=0) if fixed.shape[0] else np.full(op.n, -INF)
        return got, np.maximum(got, hi)
    got = fixed.min(axis=0) if fixed.shape[0] else np.full(op.n, INF)
    return np.minimum(got, lo), got


@_at0.register(FirstUntil)
@_at0.register(UntilRoot)
@_final
def _(op, k: int, box: Box) -> Pair:
    """Final terms stay; any other is at most ψ's value, in J⁺(ψ) (or ρ(ψ, ε) past the end)."""
    _, hi, e = static_range(op.node.right, box)
    if op.node.hi is not None:
        hi = max(hi, e)
    return np.copy(op.acc), np.maximum(op.acc, hi)


@_at0.register
def _(op: LeafOp, k: int, box: Box) -> Pair:
    return _at0(op.formula, k, box)


@_at0.register(ParallelOp)
@_at0.register(ParallelRoot)
def _(op, k: int, box: Box) -> Pair:
    parts = [_at0(c, k, box) for c in op.children]
    i = len(parts) - op.node.m
    return (np.sort(np.stack([p[0] for p in parts]), axis=0)[i],
            np.sort(np.stack([p[1] for p in parts]), axis=0)[i])


@_at0.register(TimeoutOp)
@_at0.register(TimeoutRoot)
def _(op, k: int, box: Box) -> Pair:
    if k >= op.node.t:
        return np.copy(op.out), np.copy(op.out)
    return _at0(op.children[0], k, box)


def root_interval(root: TreeOp | Root, k: int, box: Box) -> Pair:
    """Bounds, per stream, on ρ(T, [0, m−1]) of every completion of length m > k."""
    with np.errstate(all="ignore"):
        lo, hi = _at0(root, k, box)
    return np.where(np.isnan(lo), -INF, lo), np.where(np.isnan(hi), INF, hi)


def float_interval(root: Root, k: int, box: Box) -> tuple[float, float]:
    """:func:`root_interval` of a float root after k samples."""
    lo, hi = root_interval(root, k, box)
    return float(lo), float(hi)
